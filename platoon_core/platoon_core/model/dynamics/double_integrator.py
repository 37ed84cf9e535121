"""The paper's vehicle: m_i x_i'' = u_i + d_i, a double integrator whose acceleration is the force over its mass."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from platoon_core.model.control import hold_step
from platoon_core.model.dynamics.base import Dynamics, VehicleStates, VehicleStep
from platoon_core.model.params import FloatArray, PlatoonParams


@dataclass(frozen=True, kw_only=True)
class DoubleIntegrator(Dynamics):
    """No options: the masses are the run's ``--m``."""

    kind = "double-integrator"
    states = ("position", "velocity")

    def step(self, params: PlatoonParams, state: VehicleStates, force: FloatArray, dt: float) -> VehicleStates:
        acceleration = force / params.m
        position, velocity = hold_step(state.position, state.velocity, acceleration, dt)
        return VehicleStates(position, velocity, acceleration)

    def linear_model(self) -> tuple[FloatArray, FloatArray]:
        return np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 1.0])

    def vehicle_form(self, m: float, dt: float) -> VehicleStep:
        def step(x: float, v: float, _a: float, force: float) -> tuple[float, float, float]:
            acceleration = force / m
            position, velocity = hold_step(x, v, acceleration, dt)
            return position, velocity, acceleration

        return step

    def rhs(self, params: PlatoonParams, state: VehicleStates, force: FloatArray) -> VehicleStates:
        acceleration = force / params.m
        return VehicleStates(state.velocity, acceleration, acceleration * 0.0)
