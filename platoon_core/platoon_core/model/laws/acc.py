"""Rajamani's adaptive cruise control with a constant time headway, following the predecessor only.

    a_des,i = -(1/h) (eps_dot_i + lambda delta_i),   eps_i = x_i - x_{i-1} + delta_ref_i,   delta_i = eps_i + h v_i,

u_i = m_i a_des,i (Rajamani, *Vehicle Dynamics and Control*, 2nd ed., section 5.3). Its equilibrium keeps the gap
delta_ref_i + h v; on an actuator lag tau it is string stable exactly when h >= 2 tau. The spacing error it
reports is the time-headway one, e_i = x_{i-1} - x_i - delta_ref_i - h v_i = -delta_i.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from platoon_core.model.control import LocalGains
from platoon_core.model.laws.base import Law, NeighbourState, StringState, VehicleControl, sensed_predecessor
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.topologies import Topology

Number = TypeVar("Number", float, FloatArray)


def acc_kernel(
    h: float, lam: float, m: Number, spacing: Number, x: Number, v: Number, x_pred: Number, v_pred: Number
) -> tuple[Number, Number]:
    """(u_i, e_i) from the vehicle's and its predecessor's state: one expression for a vehicle and for the string."""
    eps = x - x_pred + spacing
    eps_dot = v - v_pred
    delta = eps + h * v
    return m * (-(eps_dot + lam * delta) / h), -delta


@dataclass(frozen=True, kw_only=True)
class Acc(Law):
    """``acc:h=,lambda=``: the time headway h [s] > 0 and the gain lambda [1/s] > 0."""

    kind = "acc"
    topologies = ("pf",)

    h: float = 1.2
    lambda_: float = 0.5

    def __post_init__(self) -> None:
        if not self.h > 0:
            self._refuse(f"h must be > 0 s, got {self.h}")
        if not self.lambda_ > 0:
            self._refuse(f"lambda must be > 0, got {self.lambda_}")

    def gaps(self, params: PlatoonParams, speed: float) -> FloatArray:
        return np.asarray(params.spacing + self.h * speed, dtype=float)

    def string_control(self, params: PlatoonParams, topology: Topology, state: StringState) -> tuple[FloatArray, FloatArray]:
        x_pred, v_pred = sensed_predecessor(state)
        return acc_kernel(self.h, self.lambda_, params.m, params.spacing, state.position, state.velocity, x_pred, v_pred)

    def vehicle_form(self, gains: LocalGains, index: int, neighbours: tuple[int, ...], dt: float) -> VehicleControl:
        h, lam, m, spacing = self.h, self.lambda_, gains.m, gains.spacing

        def control(x: float, v: float, _a: float, states: Sequence[NeighbourState]) -> tuple[float, float]:
            (predecessor,) = states
            return acc_kernel(h, lam, m, spacing, x, v, predecessor.position, predecessor.velocity)

        return control
