"""What a vehicle model is to the rest of the testbed: its state, its exact sampled-data step, its right-hand side.

A model is a frozen dataclass of its options, registered by its ``kind`` and written ``kind:key=value,...`` as the
laws and scenarios are. Its step is exact for an input held over dt (zero-order hold), written elementwise over
the string's arrays, so that one vehicle's step (the same expression on floats) agrees with it to the last bit.

Every model takes actuator limits, ``accel_min`` and ``accel_max`` [m/s²] (one value, or one a vehicle): the
control force a vehicle applies is its law's, clipped to [m accel_min, m accel_max] (:meth:`Dynamics.clip`,
:meth:`Dynamics.vehicle_clip`), before the disturbance is added; it is what the vehicle publishes. Without them
(the default) nothing is clipped and the spelling of the model leaves them out.
"""

from __future__ import annotations

import abc
import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.spec import Spec, Written

#: A vehicle's step with its mass and period bound (:meth:`Dynamics.vehicle_form`).
VehicleStep = Callable[[float, float, float, float], tuple[float, float, float]]
#: A vehicle's actuator limits with its mass bound (:meth:`Dynamics.vehicle_clip`): its law's force -> the applied one.
VehicleClip = Callable[[float], float]
#: The options every model takes: its actuator's acceleration limits [m/s²].
LIMITS = ("accel_min", "accel_max")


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
    per_vehicle: ClassVar[frozenset[str]] = frozenset(LIMITS)

    accel_min: float | tuple[float, ...] = -math.inf
    accel_max: float | tuple[float, ...] = math.inf

    def __post_init__(self) -> None:
        for name, sign in (("accel_min", -1.0), ("accel_max", 1.0)):
            value = getattr(self, name)
            if not all(limit * sign > 0 for limit in (value if isinstance(value, tuple) else (value,))):
                side = "< 0" if sign < 0 else "> 0"  # a vehicle must be able to both brake and drive, and hold its speed
                self._refuse(f"{name} must be {side} m/s², got {written(value)}")

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """The model's own options first, then the limits."""
        options = super().defaults()
        return {key: options[key] for key in sorted(options, key=lambda key: key in LIMITS)}

    @property
    def spec(self) -> Spec:
        """The written form, its own options first, without the limits it does not have (an unlimited model is spelt
        as one without limits always was)."""
        options = super().spec.options
        kept = [key for key in self.defaults() if not (key in LIMITS and getattr(self, key) in (-math.inf, math.inf))]
        return Spec(self.kind, {key: options[key] for key in kept})

    @property
    def limited(self) -> bool:
        """Whether it has actuator limits."""
        return any(getattr(self, name) not in (-math.inf, math.inf) for name in LIMITS)

    def check(self, num_vehicles: int) -> None:
        """Refuse options that do not fit a string of ``num_vehicles`` (a per-vehicle list of another length)."""
        for name in sorted(self.per_vehicle):
            value = getattr(self, name)
            if isinstance(value, tuple) and len(value) != num_vehicles:
                self._refuse(f"{name} must be one value or a list of N = {num_vehicles} values, got {len(value)}")

    def of_vehicle(self, index: int) -> Dynamics:
        """The model of vehicle ``index`` alone (its own entry of each per-vehicle list): what its node runs."""
        own = {name: value[index - 1] for name in self.per_vehicle if isinstance(value := getattr(self, name), tuple)}
        return dataclasses.replace(self, **own) if own else self

    def clip(self, params: PlatoonParams, force: FloatArray) -> FloatArray:
        """The forces the actuators apply when the laws ask for ``force`` (every vehicle's; no copy when unlimited)."""
        if not self.limited:
            return force
        low, high = params.m * np.asarray(self.accel_min), params.m * np.asarray(self.accel_max)
        return np.where(force > high, high, np.where(force < low, low, force))

    def vehicle_clip(self, m: float) -> VehicleClip | None:
        """One vehicle's :meth:`clip`, bit for bit, its mass bound (of its own model: ``of_vehicle`` first); None
        when it has no limits."""
        if not self.limited:
            return None
        if isinstance(self.accel_min, tuple) or isinstance(self.accel_max, tuple):
            raise ValueError("a vehicle's limits are of its own model: take of_vehicle(index) first")
        low, high = m * self.accel_min, m * self.accel_max

        def clip(force: float) -> float:
            return high if force > high else low if force < low else force

        return clip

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


def written(value: float | tuple[float, ...]) -> str:
    return f"[{', '.join(map(str, value))}]" if isinstance(value, tuple) else str(value)
