"""A first-order actuator lag: tau a_i' = -a_i + (u_i + d_i) / m_i, the acceleration a state (x, v, a).

The step is the 3-state model's matrix exponential under a held input w = (u + d) / m, in closed form:
with E = exp(-dt/tau),

    a' = w + (a - w) E,   v' = v + w dt + (a - w) tau (1 - E),   x' = x + v dt + w dt^2/2 + (a - w) tau (dt - tau (1 - E)),

its coefficients computed once per (tau, dt) (1 - E by expm1, exact to the last bit where dt << tau).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from platoon_core.dynamics.base import Dynamics, VehicleStates
from platoon_core.params import FloatArray, PlatoonParams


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
        e, c_v, c_x = self.coefficients(dt)
        w = force / params.m
        lead = state.acceleration - w
        position = state.position + state.velocity * dt + 0.5 * w * dt * dt + lead * c_x
        velocity = state.velocity + w * dt + lead * c_v
        return VehicleStates(position, velocity, w + lead * e)

    def rhs(self, params: PlatoonParams, state: VehicleStates, force: FloatArray) -> VehicleStates:
        return VehicleStates(state.velocity, state.acceleration, (force / params.m - state.acceleration) / self.tau)
