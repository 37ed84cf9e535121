"""The PATH CACC (Rajamani, *Vehicle Dynamics and Control*, section 7.7): predecessor and leader, constant spacing.

    a_des,i = (1 - C1) a_{i-1} + C1 a_0 - (2 xi - C1 (xi + sqrt(xi^2 - 1))) wn eps_dot_i
              - (xi + sqrt(xi^2 - 1)) wn C1 (v_i - v_0) - wn^2 eps_i,          eps_i = x_i - x_{i-1} + delta_ref_i,

u_i = m_i a_des,i. It reads the predecessor's and the leader's acceleration as they publish it (the lag's state;
on the double integrator the last period's (u + d) / m). Options and defaults are Plexe's (C1 = 0.5, xi = 1,
wn = 0.2, which Plexe applies as rad/s). Its equilibrium keeps the gaps delta_ref_i; the spacing error it reports
is x_{i-1} - x_i - delta_ref_i = -eps_i.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from platoon_core.model.control import LocalGains
from platoon_core.model.laws.base import Law, NeighbourState, StringState, VehicleControl, sensed_predecessor
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.topologies import Topology

Number = TypeVar("Number", float, FloatArray)


def path_kernel(
    gains: tuple[float, float, float, float, float],
    m: Number,
    spacing: Number,
    own: tuple[Number, Number],
    predecessor: tuple[Number, Number, Number],
    leader: tuple[Number, Number],
) -> tuple[Number, Number]:
    """(u_i, e_i) from the vehicle's (x, v), its predecessor's (x, v, a) and the leader's (v, a): one expression for
    a vehicle and for the string. ``gains``: 1 - C1, C1, the speed-error, leader-speed and gap gains (positive)."""
    x, v = own
    x_pred, v_pred, a_pred = predecessor
    v0, a0 = leader
    own_weight, leader_weight, rate_gain, leader_speed_gain, gap_gain = gains
    eps = x - x_pred + spacing
    a_des = own_weight * a_pred + leader_weight * a0 - rate_gain * (v - v_pred) - leader_speed_gain * (v - v0) - gap_gain * eps
    return m * a_des, -eps


@dataclass(frozen=True, kw_only=True)
class PathCacc(Law):
    """``path:c1=,xi=,wn=``: the leader's weight C1 in [0, 1], the damping ratio xi >= 1, the bandwidth wn [rad/s] > 0."""

    kind = "path"
    topologies = ("plf",)

    c1: float = 0.5
    xi: float = 1.0
    wn: float = 0.2

    def __post_init__(self) -> None:
        if not 0 <= self.c1 <= 1:
            self._refuse(f"c1 must be in [0, 1], got {self.c1}")
        if not self.xi >= 1:
            self._refuse(f"xi must be >= 1 (an overdamped or critically damped gap), got {self.xi}")
        if not self.wn > 0:
            self._refuse(f"wn must be > 0 rad/s, got {self.wn}")

    @property
    def gains(self) -> tuple[float, float, float, float, float]:
        root = self.xi + math.sqrt(self.xi * self.xi - 1.0)
        rate = (2.0 * self.xi - self.c1 * root) * self.wn
        return 1.0 - self.c1, self.c1, rate, root * self.wn * self.c1, self.wn * self.wn

    def string_control(self, params: PlatoonParams, topology: Topology, state: StringState) -> tuple[FloatArray, FloatArray]:
        x, v = state.position, state.velocity
        table = topology.table(params.N)
        heard, rows = state.hearing(table), np.arange(params.N)
        leader = table.present.sum(axis=1) - 1  # the leader's slot: last; vehicle 1 reads it once, as its predecessor
        predecessor = (*sensed_predecessor(state), heard.acceleration[:, 0])
        # vehicle 1 senses the leader's speed; the others hear of it over the link
        return path_kernel(
            self.gains, params.m, params.spacing, (x, v), predecessor, (heard.velocity[rows, leader], heard.acceleration[rows, leader])
        )

    def vehicle_form(self, gains: LocalGains, index: int, neighbours: tuple[int, ...], dt: float) -> VehicleControl:
        weights, m, spacing = self.gains, gains.m, gains.spacing

        def control(x: float, v: float, _a: float, states: Sequence[NeighbourState]) -> tuple[float, float]:
            predecessor, leader = states[0], states[-1]  # vehicle 1 reads the leader once, as its predecessor
            ahead = (predecessor.position, predecessor.velocity, predecessor.acceleration)
            return path_kernel(weights, m, spacing, (x, v), ahead, (leader.velocity, leader.acceleration))

        return control
