"""The paper's bidirectional law over predecessor and follower: its gains are the run's hp, hd, r and a.

F_i = (1+hp) r_i (v_{i-1}-v_i) - (1-hp) r_{i+1} (v_i-v_{i+1}) + (1+hd) a_i Delta_i - (1-hd) a_{i+1} Delta_{i+1}.
Both forms are :mod:`platoon_core.model.control`'s, which share one kernel (``control._law``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

from platoon_core.model.control import LocalGains, control_forces, local_control_force, sensed_control_forces
from platoon_core.model.laws.base import Law, StringState, VehicleControl
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.topologies import Topology


@dataclass(frozen=True, kw_only=True)
class Bidirectional(Law):
    """No options of its own: hp, hd, r and a are the run's parameters (``--hp --hd --r --a``)."""

    kind = "bidirectional"
    topologies = ("bd",)

    def string_control(self, params: PlatoonParams, topology: Topology, state: StringState) -> tuple[FloatArray, FloatArray]:
        if state.heard is None:  # exact radars: the string's own states
            x0, v0, _ = state.leader
            return control_forces(params, x0, v0, state.position, state.velocity)
        heard, present = state.heard, topology.table(params.N).present  # (predecessor, follower) in its slots
        follower = (heard.position[:, 1], heard.velocity[:, 1]) if present.shape[1] > 1 else None
        predecessor = (heard.position[:, 0], heard.velocity[:, 0])
        return sensed_control_forces(params, state.position, state.velocity, predecessor, follower, present[:, -1] if follower else None)

    def vehicle_form(self, gains: LocalGains, index: int, neighbours: tuple[int, ...], dt: float) -> VehicleControl:
        return functools.partial(local_control_force, gains)  # (predecessor, follower), or the last vehicle's (predecessor,)
