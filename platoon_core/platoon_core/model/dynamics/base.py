"""What a vehicle model is to the rest of the testbed: its state, its exact sampled-data step, its right-hand side.

A model is a frozen dataclass of its options, registered by its ``kind`` and written ``kind:key=value,...`` as the
laws and scenarios are. Its step is exact for an input held over dt (zero-order hold), written elementwise over
the string's arrays, so that one vehicle's step (the same expression on floats) agrees with it to the last bit.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.spec import Written

#: A vehicle's step with its mass and period bound (:meth:`Dynamics.vehicle_form`).
VehicleStep = Callable[[float, float, float, float], tuple[float, float, float]]


class VehicleStates(NamedTuple):
    """Every vehicle's state (arrays of N): the acceleration is a state of the model where it has one."""

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray


@dataclass(frozen=True, kw_only=True)
class Dynamics(Written, abc.ABC):
    """A vehicle model m_i-scaled by the input: options as fields, its state fields, its exact step and its rhs."""

    kind: ClassVar[str]
    #: The state it integrates, of position, velocity and acceleration.
    states: ClassVar[tuple[str, ...]]

    def check(self, num_vehicles: int) -> None:
        """Refuse options that do not fit a string of ``num_vehicles`` (a per-vehicle list of another length)."""

    def of_vehicle(self, index: int) -> Dynamics:
        """The model of vehicle ``index`` alone (its own entry of each per-vehicle list): what its node runs."""
        return self

    def at_rest(self, position: FloatArray, velocity: FloatArray) -> VehicleStates:
        """The state at an equilibrium of constant speed: no acceleration."""
        return VehicleStates(position, velocity, np.zeros_like(position))

    @abc.abstractmethod
    def step(self, params: PlatoonParams, state: VehicleStates, force: FloatArray, dt: float) -> VehicleStates:
        """The state one period dt later, the total force ``force`` (u + d) [N] held over it."""

    @abc.abstractmethod
    def vehicle_form(self, m: float, dt: float) -> VehicleStep:
        """One vehicle's step, its mass and period bound: (x, v, a, force) -> (x, v, a) a period later, bit for bit
        :meth:`step`'s for it (a vehicle node calls it every step)."""

    @abc.abstractmethod
    def linear_model(self) -> tuple[FloatArray, FloatArray]:
        """(A, B) of one vehicle in continuous time: its state' = A state + B w, the input per unit mass
        w = (u + d) / m, the state in the order of :attr:`states` (one vehicle's model: ``of_vehicle`` first)."""

    @abc.abstractmethod
    def rhs(self, params: PlatoonParams, state: VehicleStates, force: FloatArray) -> VehicleStates:
        """The state's time derivative under the total force ``force`` [N]."""

    def _refuse(self, message: str) -> None:
        raise ParameterError("dynamics", f"{self.kind}: {message}")
