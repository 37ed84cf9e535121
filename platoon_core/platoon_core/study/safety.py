"""Safety of a run, from its recorded states: the gaps between the vehicles, the time to collision, collisions.

The vehicles are points on the lane (REP 103's x along it), so the gap of vehicle i is x_{i-1} − x_i, the leader's
position for vehicle 1; a gap at or below 0 is a collision. The time to collision is the gap over the closing speed,
g_i / (v_i − v_{i−1}), where vehicle i is closing in on the one ahead (and infinite where it is not). The minima are
over every recorded state of every vehicle; a run its vehicles crash through goes on (the model has no contact) unless
it was started with ``--on-collision stop``, so the report says which vehicles collided and when each did first.

A run whose formation starts with a gap at or below 0 has no safety figures: it places its vehicles on top of each
other by design, as the paper's relative coordinates (zero spacing, zero initial state) do.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from platoon_core.model.trajectory import Trajectory


def gaps_and_closing_speeds(trajectory: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(gap, closing speed) of every vehicle at every recorded state: arrays (samples, N), NaN where a vehicle is not
    in the platoon."""
    ahead_x, ahead_v = trajectory.ahead()
    return ahead_x - trajectory.position, trajectory.velocity - ahead_v


def safety(trajectory: Trajectory) -> dict[str, Any] | None:
    """The run's minimum gap and time to collision (with the vehicle and time of each) and its collisions; None for
    a formation that starts with a gap at or below 0."""
    gap, closing = gaps_and_closing_speeds(trajectory)
    if not gap.size or not ((gap[0] > 0) | np.isnan(gap[0])).all():
        return None
    time = trajectory.time
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where((closing > 0) & (gap > 0), gap / closing, math.inf)
    k, i = np.unravel_index(int(np.nanargmin(gap)), gap.shape)
    result: dict[str, Any] = {"min_gap": float(gap[k, i]), "min_gap_vehicle": int(i) + 1, "min_gap_time": float(time[k])}
    finite = np.isfinite(ttc)
    result |= {"min_time_to_collision": None, "min_time_to_collision_vehicle": None, "min_time_to_collision_time": None}
    if finite.any():
        k, i = np.unravel_index(int(np.argmin(np.where(finite, ttc, math.inf))), ttc.shape)
        result |= {"min_time_to_collision": float(ttc[k, i]), "min_time_to_collision_vehicle": int(i) + 1}
        result["min_time_to_collision_time"] = float(time[k])
    crashed = gap <= 0
    collided = np.flatnonzero(crashed.any(axis=0))
    first = crashed.argmax(axis=0)
    result["collisions"] = [{"vehicle": int(i) + 1, "time": float(time[first[i]])} for i in collided]
    return result
