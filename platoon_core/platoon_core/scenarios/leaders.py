"""The virtual leader's motions, one class per kind; their options are the dataclass fields, with their defaults."""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import Any, ClassVar

from platoon_core.common.errors import ParameterError
from platoon_core.model.spec import Written


@dataclass(frozen=True)
class LeaderProfile(Written, abc.ABC):
    """Motion of the virtual leader: position, velocity and acceleration at time t."""

    kind: ClassVar[str]

    @abc.abstractmethod
    def state(self, t: float) -> tuple[float, float, float]:
        """(x0, v0, a0) at time t >= 0; at a speed step, t = time is already after it."""

    @abc.abstractmethod
    def initial_velocity(self) -> float:
        """Speed the platoon is in equilibrium with before t = 0 (the step's 'before')."""

    def _refuse(self, message: str) -> None:
        raise ParameterError("leader", f"{self.kind}: {message}")


@dataclass(frozen=True)
class Constant(LeaderProfile):
    kind = "constant"
    speed: float = 1.0

    def state(self, t: float) -> tuple[float, float, float]:
        return self.speed * t, self.speed, 0.0

    def initial_velocity(self) -> float:
        return self.speed


@dataclass(frozen=True)
class Step(LeaderProfile):
    """The speed steps from ``initial`` to ``speed`` at ``time``."""

    kind = "step"
    speed: float = 1.0
    initial: float = 0.0
    time: float = 0.0

    def state(self, t: float) -> tuple[float, float, float]:
        if t < self.time:
            return self.initial * t, self.initial, 0.0
        return self.initial * self.time + self.speed * (t - self.time), self.speed, 0.0

    def initial_velocity(self) -> float:
        return self.initial


@dataclass(frozen=True)
class Ramp(LeaderProfile):
    """Constant acceleration ``accel`` from ``start`` to ``end``, from the speed ``initial``."""

    kind = "ramp"
    accel: float = 0.5
    initial: float = 0.0
    start: float = 0.0
    end: float = 10.0

    def __post_init__(self) -> None:
        if self.end < self.start:
            self._refuse(f"end ({self.end}) must be >= start ({self.start})")

    def state(self, t: float) -> tuple[float, float, float]:
        tc = min(max(t, self.start), self.end)
        a, start, end = self.accel, self.start, self.end
        position = self.initial * t + 0.5 * a * (tc - start) ** 2 + a * (end - start) * max(t - end, 0.0)
        accelerating = start <= t < end
        return position, self.initial + self.accel * (tc - self.start), self.accel if accelerating else 0.0

    def initial_velocity(self) -> float:
        return self.initial


@dataclass(frozen=True)
class Sine(LeaderProfile):
    """Speed ``speed + amplitude sin(2 pi frequency t)``."""

    kind = "sine"
    speed: float = 1.0
    amplitude: float = 0.5
    frequency: float = 0.05

    def __post_init__(self) -> None:
        if self.frequency < 0:
            self._refuse(f"frequency must be >= 0, got {self.frequency}")

    def state(self, t: float) -> tuple[float, float, float]:
        w = 2.0 * math.pi * self.frequency
        if w == 0.0:
            return self.speed * t, self.speed, 0.0
        position = self.speed * t + self.amplitude * (1.0 - math.cos(w * t)) / w
        return position, self.speed + self.amplitude * math.sin(w * t), self.amplitude * w * math.cos(w * t)

    def initial_velocity(self) -> float:
        return self.speed


@dataclass(frozen=True)
class Brake(LeaderProfile):
    """Constant speed, then from ``time`` a constant deceleration to standstill."""

    kind = "brake"
    speed: float = 1.0
    decel: float = 1.0
    time: float = 5.0

    def __post_init__(self) -> None:
        if self.decel <= 0:
            self._refuse(f"decel must be > 0, got {self.decel}")

    def state(self, t: float) -> tuple[float, float, float]:
        return braking(self.speed, self.decel, self.time, t)

    def initial_velocity(self) -> float:
        return self.speed


#: Standard gravity [m/s²]: a tyre's limit deceleration is its friction coefficient times g.
GRAVITY = 9.80665


@dataclass(frozen=True)
class Emergency(LeaderProfile):
    """Emergency braking at the tyre limit: ``speed`` [m/s] (90 km/h), then from ``time`` the full deceleration
    ``friction`` × g (0.8: dry asphalt, 7.8 m/s²) to standstill."""

    kind = "emergency"
    speed: float = 25.0
    friction: float = 0.8
    time: float = 5.0

    def __post_init__(self) -> None:
        if not 0 < self.friction <= 1.5:
            self._refuse(f"friction must be in (0, 1.5] (a tyre's peak coefficient), got {self.friction}")

    def state(self, t: float) -> tuple[float, float, float]:
        return braking(self.speed, self.friction * GRAVITY, self.time, t)

    def initial_velocity(self) -> float:
        return self.speed


def braking(speed: float, decel: float, time: float, t: float) -> tuple[float, float, float]:
    """(x, v, a) at ``t`` of a leader at ``speed`` that brakes from ``time`` on at ``decel`` to standstill."""
    if t < time:
        return speed * t, speed, 0.0
    stop = speed / decel
    tau = min(t - time, stop)
    moving = t - time < stop
    position = speed * time + speed * tau - 0.5 * decel * tau**2
    return position, speed - decel * tau, -decel if moving else 0.0


#: Every leader kind with options, by name (``bag:`` is :class:`platoon_core.scenarios.recorded.RecordedLeader`).
LEADERS: dict[str, type[LeaderProfile]] = {c.kind: c for c in (Constant, Step, Ramp, Sine, Brake, Emergency)}

#: Each kind's options and their defaults, for the parser and ``--help``.
LEADER_KINDS: dict[str, dict[str, Any]] = {kind: c.defaults() for kind, c in LEADERS.items()}
