"""A first-order actuator lag: tau a_i' = -a_i + (u_i + d_i) / m_i, the acceleration a state (x, v, a).

The step is the 3-state model's matrix exponential under a held input w = (u + d) / m, in closed form:
with E = exp(-dt/tau),

    a' = w + (a - w) E,   v' = v + w dt + (a - w) tau (1 - E),   x' = x + v dt + w dt^2/2 + (a - w) tau (dt - tau (1 - E)),

its coefficients computed once per (tau, dt) (1 - E by expm1, exact to the last bit where dt << tau).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from platoon_core.model.dynamics.base import Dynamics, VehicleStates, VehicleStep
from platoon_core.model.params import FloatArray, PlatoonParams

Number = TypeVar("Number", float, FloatArray)


def lag_kernel(
    coefficients: tuple[float, float, float], m: Number, x: Number, v: Number, a: Number, force: Number, dt: float
) -> tuple[Number, Number, Number]:
    """The exact step of the lag under a held force: one expression for a vehicle and for the string."""
    e, c_v, c_x = coefficients
    w = force / m
    lead = a - w
    return x + v * dt + 0.5 * w * dt * dt + lead * c_x, v + w * dt + lead * c_v, w + lead * e


@dataclass(frozen=True, kw_only=True)
class Lag(Dynamics):
    """``lag:tau=``: the actuator's time constant tau [s] > 0."""

    kind = "lag"
    states = ("position", "velocity", "acceleration")

    tau: float = 0.5

    def __post_init__(self) -> None:
        if not self.tau > 0:
            self._refuse(f"tau must be > 0 s, got {self.tau}")

    @functools.cache  # noqa: B019 - frozen and hashable: one entry per (model, dt)
    def coefficients(self, dt: float) -> tuple[float, float, float]:
        """E, tau (1 - E) and tau (dt - tau (1 - E)) for a step of dt."""
        one_minus_e = -float(np.expm1(-dt / self.tau))
        return 1.0 - one_minus_e, self.tau * one_minus_e, self.tau * (dt - self.tau * one_minus_e)

    def step(self, params: PlatoonParams, state: VehicleStates, force: FloatArray, dt: float) -> VehicleStates:
        return VehicleStates(*lag_kernel(self.coefficients(dt), params.m, *state, force, dt))

    def vehicle_form(self, m: float, dt: float) -> VehicleStep:
        coefficients = self.coefficients(dt)

        def step(x: float, v: float, a: float, force: float) -> tuple[float, float, float]:
            return lag_kernel(coefficients, m, x, v, a, force, dt)

        return step

    def rhs(self, params: PlatoonParams, state: VehicleStates, force: FloatArray) -> VehicleStates:
        return VehicleStates(state.velocity, state.acceleration, (force / params.m - state.acceleration) / self.tau)
