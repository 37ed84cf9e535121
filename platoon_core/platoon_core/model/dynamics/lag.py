"""A first-order actuator lag: tau a_i' = -a_i + (u_i + d_i) / m_i, the acceleration a state (x, v, a).

The step is the 3-state model's matrix exponential under a held input w = (u + d) / m, in closed form:
with E = exp(-dt/tau),

    a' = w + (a - w) E,   v' = v + w dt + (a - w) tau (1 - E),   x' = x + v dt + w dt^2/2 + (a - w) tau (dt - tau (1 - E)),

its coefficients computed once per (tau, dt) (1 - E by expm1, exact to the last bit where dt << tau).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, TypeVar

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
    """``lag:tau=``: the actuator's time constant tau [s] > 0, or one a vehicle (``tau=[0.4,0.5,...]``)."""

    kind = "lag"
    states = ("position", "velocity", "acceleration")
    per_vehicle = Dynamics.per_vehicle | {"tau"}

    tau: float | tuple[float, ...] = 0.5

    def __post_init__(self) -> None:
        super().__post_init__()
        taus = self.tau if isinstance(self.tau, tuple) else (self.tau,)
        if not all(tau > 0 for tau in taus):
            self._refuse(f"tau must be > 0 s, got {self.tau}")

    @functools.cache  # noqa: B019 - frozen and hashable: one entry per (model, dt)
    def coefficients(self, dt: float) -> tuple[Any, Any, Any]:
        """E, tau (1 - E) and tau (dt - tau (1 - E)) for a step of dt: floats, or arrays of N for a list of tau."""
        tau: Any = np.asarray(self.tau) if isinstance(self.tau, tuple) else self.tau
        one_minus_e: Any = -np.expm1(-dt / tau)
        if not isinstance(self.tau, tuple):
            one_minus_e = float(one_minus_e)  # a vehicle's: Python floats on its hot path
        return 1.0 - one_minus_e, tau * one_minus_e, tau * (dt - tau * one_minus_e)

    def step(self, params: PlatoonParams, state: VehicleStates, force: FloatArray, dt: float) -> VehicleStates:
        return VehicleStates(*lag_kernel(self.coefficients(dt), params.m, *state, force, dt))

    def vehicle_form(self, m: float, dt: float) -> VehicleStep:
        if isinstance(self.tau, tuple):
            raise ValueError("a vehicle's step is of its own model: take of_vehicle(index) first")
        coefficients = self.coefficients(dt)

        def step(x: float, v: float, a: float, force: float) -> tuple[float, float, float]:
            return lag_kernel(coefficients, m, x, v, a, force, dt)

        return step

    def linear_model(self) -> tuple[FloatArray, FloatArray]:
        if isinstance(self.tau, tuple):
            raise ValueError("a vehicle's linear model is of its own model: take of_vehicle(index) first")
        return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0 / self.tau]]), np.array([0.0, 0.0, 1.0 / self.tau])

    def rhs(self, params: PlatoonParams, state: VehicleStates, force: FloatArray) -> VehicleStates:
        tau = np.asarray(self.tau) if isinstance(self.tau, tuple) else self.tau
        return VehicleStates(state.velocity, state.acceleration, (force / params.m - state.acceleration) / tau)
