"""The disturbance forces d_k, one class per kind; their options are the dataclass fields after the run's context."""

from __future__ import annotations

import abc
import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, NoReturn, Self

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.spec import Spec, number

#: Memory the gramian worst case may take for its lifted map (2N x N per step of its horizon) [bytes].
GRAMIAN_MEMORY = 8 * 2**30

#: State a disturbance may depend on: the vehicles' velocity errors v_i - v0 at step k.
StateFn = Callable[[], FloatArray]

#: Half a nanosecond-scale tolerance on t = k dt, so that an edge at a multiple of dt falls on its step.
EDGE = 1e-12


@dataclass(frozen=True, kw_only=True)
class DisturbanceProfile(abc.ABC):
    """Disturbance forces d_k (N values) for each control step k of a run.

    ``state_dependent`` profiles (the paper's worst case) need the platoon's
    state at step k, so a supervisor cannot publish them ahead of the vehicles.
    """

    kind: ClassVar[str]
    state_dependent: ClassVar[bool] = False

    params: PlatoonParams
    dt: float
    num_steps: int
    seed: int = 0

    @classmethod
    def option_names(cls) -> list[str]:
        return [f.name for f in dataclasses.fields(cls) if f.name not in _CONTEXT]

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """The kind's options and their defaults, in the order the canonical spelling lists them."""
        return {f.name: f.default for f in dataclasses.fields(cls) if f.name not in _CONTEXT}

    @classmethod
    def from_spec(cls, spec: Spec, params: PlatoonParams, dt: float, num_steps: int, seed: int = 0) -> Self:
        return cls(params=params, dt=dt, num_steps=num_steps, seed=seed, **spec.options)

    @property
    def spec(self) -> Spec:
        """What the run records (``str(spec)``), and parses back to an equal profile."""
        return Spec(self.kind, {name: getattr(self, name) for name in self.option_names()})

    def memory(self) -> int:
        """Bytes building its tables takes, beyond the run's own (for the memory check before a run)."""
        return 0

    def prepare(self) -> None:  # noqa: B027 - most kinds have nothing to prepare
        """Do the heavy work now (a table), so that a run refuses what cannot be built before it starts."""

    @abc.abstractmethod
    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        """d at step k (held over [t_k, t_k+1)); ``velocity_error`` is needed for a state-dependent kind."""

    def _refuse(self, message: str) -> NoReturn:
        raise ParameterError("disturbance", f"{self.kind}: {message}")

    def _check_vehicle(self, value: float, every: bool) -> None:
        """Option ``vehicle``, parsed as a float, made the index 1..N it must be (or 0 for every vehicle, if ``every``)."""
        low, N = 0 if every else 1, self.params.N
        if not (float(value).is_integer() and low <= value <= N):
            self._refuse(f"vehicle must be an integer in 1..{N}{' or 0 for all' if every else ''}, got {number(value)}")
        object.__setattr__(self, "vehicle", int(value))  # frozen: set once, here

    def _on(self, vehicle: int, value: float) -> FloatArray:
        """``value`` on ``vehicle`` (1-based; 0: every vehicle), 0 elsewhere."""
        d = np.zeros(self.params.N)
        if vehicle == 0:
            d[:] = value
        else:
            d[vehicle - 1] = value
        return d


_CONTEXT = {f.name for f in dataclasses.fields(DisturbanceProfile)}


@dataclass(frozen=True, kw_only=True)
class NoDisturbance(DisturbanceProfile):
    kind = "none"

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        return np.zeros(self.params.N)


@dataclass(frozen=True, kw_only=True)
class Pulse(DisturbanceProfile):
    """``force`` on one vehicle over [start, start + width)."""

    kind = "pulse"
    vehicle: int = 1
    force: float = 1.0
    start: float = 0.0
    width: float = 1.0

    def __post_init__(self) -> None:
        self._check_vehicle(self.vehicle, every=False)
        if self.width <= 0:
            self._refuse(f"width must be > 0, got {self.width}")

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        t = step * self.dt
        on = self.start <= t + EDGE and t + EDGE < self.start + self.width
        return self._on(self.vehicle, self.force if on else 0.0)


@dataclass(frozen=True, kw_only=True)
class Impulse(DisturbanceProfile):
    """An ``impulse`` [N s] on one vehicle: impulse / dt over the step at ``time``."""

    kind = "impulse"
    vehicle: int = 1
    impulse: float = 1.0
    time: float = 0.0

    def __post_init__(self) -> None:
        self._check_vehicle(self.vehicle, every=False)

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        on = step == int(round(self.time / self.dt))
        return self._on(self.vehicle, self.impulse / self.dt if on else 0.0)


@dataclass(frozen=True, kw_only=True)
class StepForce(DisturbanceProfile):
    """``force`` on one vehicle from ``start`` on."""

    kind = "step"
    vehicle: int = 1
    force: float = 1.0
    start: float = 0.0

    def __post_init__(self) -> None:
        self._check_vehicle(self.vehicle, every=False)

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        return self._on(self.vehicle, self.force if step * self.dt + EDGE >= self.start else 0.0)


@dataclass(frozen=True, kw_only=True)
class SineForce(DisturbanceProfile):
    """``amplitude sin(2 pi frequency t)`` on one vehicle, or on every vehicle (``vehicle=0``)."""

    kind = "sine"
    vehicle: int = 0
    amplitude: float = 1.0
    frequency: float = 0.1

    def __post_init__(self) -> None:
        self._check_vehicle(self.vehicle, every=True)

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        return self._on(self.vehicle, self.amplitude * math.sin(2.0 * math.pi * self.frequency * step * self.dt))


@dataclass(frozen=True, kw_only=True)
class Tabulated(DisturbanceProfile):
    """Forces read from a (steps, N) table; zero after its end."""

    @functools.cached_property
    def table(self) -> FloatArray:
        return self.build_table()

    @abc.abstractmethod
    def build_table(self) -> FloatArray: ...

    def prepare(self) -> None:
        self.table  # noqa: B018 - computed and kept

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        if step < len(self.table):
            return self.table[step].copy()
        return np.zeros(self.params.N)


@dataclass(frozen=True, kw_only=True)
class Noise(Tabulated):
    """Seeded white noise on one vehicle or all (``vehicle=0``), scaled to the energy ``norm`` over the run."""

    kind = "noise"
    vehicle: int = 0
    norm: float = 1.0

    def __post_init__(self) -> None:
        self._check_vehicle(self.vehicle, every=True)

    def build_table(self) -> FloatArray:
        rng = np.random.default_rng(self.seed)
        table = np.zeros((self.num_steps, self.params.N))
        columns = slice(None) if self.vehicle == 0 else self.vehicle - 1
        table[:, columns] = rng.standard_normal(table[:, columns].shape)
        energy = float(np.sum(table**2) * self.dt)
        return table * (self.norm / math.sqrt(energy)) if energy > 0 else table


@dataclass(frozen=True, kw_only=True)
class Worst(DisturbanceProfile):
    """The paper's worst case: unit energy over ``tf``, along the momentum m (v - v0) at each step.

    Where the momentum is zero (from rest, at the start) it has no direction, and the paper gives none: the
    force then points along the uniform 1/sqrt(N), or, with ``seeded=1``, along a unit vector drawn from the
    run's seed (to see how much the outcome depends on that choice).
    """

    kind = "worst"
    state_dependent = True
    tf: float = 200.0
    seeded: float = 0.0

    def __post_init__(self) -> None:
        if self.tf <= 0:
            self._refuse(f"tf must be > 0, got {self.tf}")
        if self.seeded not in (0.0, 1.0):
            self._refuse(f"seeded must be 0 (start along 1/sqrt(N)) or 1 (a direction from the seed), got {number(self.seeded)}")

    @functools.cached_property
    def start_direction(self) -> FloatArray:
        """The unit force direction where the momentum is zero."""
        N = self.params.N
        if not self.seeded:
            return np.full(N, 1.0 / math.sqrt(N))
        draw = np.random.default_rng(self.seed).standard_normal(N)
        return draw / float(np.linalg.norm(draw))

    def forces(self, step: int, velocity_error: StateFn | None = None) -> FloatArray:
        N = self.params.N
        if step * self.dt + EDGE >= self.tf:
            return np.zeros(N)
        if velocity_error is None:
            raise ValueError("the 'worst' disturbance needs the platoon's state")
        momentum = self.params.m * velocity_error()
        norm = float(np.linalg.norm(momentum))
        direction = momentum / norm if norm > 0 else self.start_direction
        return direction / math.sqrt(self.tf)


@dataclass(frozen=True, kw_only=True)
class GramianWorst(Tabulated):
    """The exact worst input of unit energy over ``tf`` (0: the whole run) of the sampled platoon (its Gramian)."""

    kind = "gramian-worst"
    tf: float = 0.0

    @property
    def horizon(self) -> int:
        """Steps of the worst case's horizon."""
        return max(1, int(round((self.tf if self.tf > 0 else self.num_steps * self.dt) / self.dt)))

    def __post_init__(self) -> None:
        if self.tf < 0:
            self._refuse(f"tf must be >= 0 (0: the whole run), got {self.tf}")
        if self.memory() > GRAMIAN_MEMORY:  # its lifted map, before it is made
            self._refuse(f"tf = {self.tf} s needs its lifted map over {self.horizon} steps; too large")

    def memory(self) -> int:
        return 2 * self.horizon * 2 * self.params.N**2 * 8  # the lifted map: 2N x N per step of its horizon, twice

    def build_table(self) -> FloatArray:
        # here: scipy's linear algebra costs every vehicle process 0.31 s to import, and only this kind needs it
        from platoon_core.model.theory import sampled_worst_case

        try:
            worst = sampled_worst_case(self.params, self.dt, self.horizon)
        except (OverflowError, np.linalg.LinAlgError) as error:
            self._refuse(f"no worst case for these gains and dt = {self.dt} s ({error})")
        assert worst.signal is not None
        if not np.isfinite(worst.signal).all():
            self._refuse(f"the worst case over tf = {self.horizon * self.dt:g} s is not finite for these gains and dt")
        return worst.signal


#: Every disturbance kind with options, by name (``bag:`` is :class:`platoon_core.scenarios.recorded.RecordedDisturbance`).
DISTURBANCES: dict[str, type[DisturbanceProfile]] = {
    c.kind: c for c in (NoDisturbance, Pulse, Impulse, StepForce, SineForce, Noise, Worst, GramianWorst)
}

#: Each kind's options and their defaults, for the parser and ``--help``.
DISTURBANCE_KINDS: dict[str, dict[str, Any]] = {kind: c.defaults() for kind, c in DISTURBANCES.items()}
