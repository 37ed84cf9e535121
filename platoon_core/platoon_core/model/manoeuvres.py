"""Manoeuvres: a vehicle cuts in, leaves or joins while the run goes on, written ``--manoeuvre kind:key=value,...``.

A run's vehicles are its roster: the N it starts with, vehicles 1..N from the front, and one more for each cut-in
or join, numbered N + 1, N + 2, ... in the order they enter. A vehicle keeps its number for the whole run; what a
manoeuvre changes is the platoon: who is in it, in which order, and so whom each vehicle reads. The topology is
applied to the platoon as it stands (its k-th vehicle reads as vehicle k of a string that long would). Each
manoeuvre happens at the step boundary nearest its time, ``at``: the states of that step are the old platoon's, the
inputs from that step on the new one's. So a run is a sequence of fixed platoons, each started from the state the
previous one left, and a vehicle is in the bag from the step it enters to the step it leaves.

A vehicle that enters is modelled on the vehicle next to it (cut-in: the one it cuts in ahead of; join: the last):
it takes that vehicle's parameters (r, a, m, spacing, its own vehicle-model options) and its speed and
acceleration, ``gap`` metres ahead of it (cut-in) or behind the last (join); it publishes that vehicle's force with
its first state, and a law's controller state starts from what that force commands
(:meth:`~platoon_core.model.laws.base.Law.entering_controller_state`), as a vehicle node can (it reads that state).
Disturbances act on vehicles 1..N by their numbers; a vehicle that has left feels none, and one that entered feels none.

On the network every vehicle of the roster has its node from the start; one that enters publishes its first state at
the step it enters at, once it has that of the vehicle it enters beside, and one that leaves publishes up to the step
it leaves at and then nothing (:class:`~platoon_core.protocol.vehicle_stepper.VehicleStepper`).
"""

from __future__ import annotations

import abc
import dataclasses
import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from platoon_core.common.errors import ParameterError
from platoon_core.model.control import LocalGains, places
from platoon_core.model.dynamics import Dynamics
from platoon_core.model.params import PlatoonParams
from platoon_core.model.spec import Written, number, parse_written
from platoon_core.model.topologies import Topology

#: The flag every manoeuvre error names.
FLAG = "manoeuvre"


@dataclass(frozen=True, kw_only=True)
class Manoeuvre(Written, abc.ABC):
    """One change of the platoon at time ``at`` [s]; options as fields."""

    kind: ClassVar[str]

    at: float = math.nan

    def __post_init__(self) -> None:
        self._positive("at", self.at, "s")

    def _positive(self, option: str, value: float, unit: str) -> None:
        """Refuse an option that is not > 0 (NaN: not given; none of them is optional)."""
        if not value > 0:
            self._refuse(f"{option} must be > 0 {unit}, got {number(value) if math.isfinite(value) else 'none'}")

    @abc.abstractmethod
    def change(self, order: tuple[int, ...], entering: int) -> tuple[tuple[int, ...], Entry | None]:
        """The platoon after it, from ``order`` (the vehicles front to back), and the vehicle it brings in (numbered
        ``entering``), if any; a ParameterError names the flag where it does not fit that platoon."""

    def _given(self, option: str, value: float) -> None:
        """Refuse a vehicle option left out (NaN: its default)."""
        if math.isnan(value):
            self._refuse(f"give {option}=I, the vehicle it is about")

    def _vehicle(self, value: float, order: tuple[int, ...], option: str) -> int:
        """Option ``option``, a vehicle that must be in the platoon at this manoeuvre's time."""
        if not (float(value).is_integer() and int(value) in order):
            in_it = ", ".join(map(str, order))
            self._refuse(f"{option}={number(value)}: no such vehicle in the platoon at t = {number(self.at)} s (it holds {in_it})")
        return int(value)

    def _refuse(self, message: str) -> None:
        raise ParameterError(FLAG, f"{self.kind}: {message}")


class Entry(NamedTuple):
    """A vehicle that enters: its number, the vehicle it is modelled on, and its position relative to that one [m]."""

    vehicle: int
    beside: int
    offset: float  # + ahead of ``beside``, - behind it


@dataclass(frozen=True, kw_only=True)
class CutIn(Manoeuvre):
    """``cut-in:at=T,ahead-of=I,gap=G``: a vehicle enters G m ahead of vehicle I, which then reads it as its
    predecessor; its spacing error jumps."""

    kind = "cut-in"
    spelled: ClassVar[Mapping[str, str]] = {"ahead_of": "ahead-of"}

    ahead_of: float = math.nan
    gap: float = math.nan

    def __post_init__(self) -> None:
        super().__post_init__()
        self._given("ahead-of", self.ahead_of)
        self._positive("gap", self.gap, "m")

    def change(self, order: tuple[int, ...], entering: int) -> tuple[tuple[int, ...], Entry | None]:
        behind = self._vehicle(self.ahead_of, order, "ahead-of")
        at = order.index(behind)
        return (*order[:at], entering, *order[at:]), Entry(entering, behind, self.gap)


@dataclass(frozen=True, kw_only=True)
class Leave(Manoeuvre):
    """``leave:vehicle=I,at=T``: vehicle I leaves; its follower reads I's predecessor from then on."""

    kind = "leave"

    vehicle: float = math.nan

    def __post_init__(self) -> None:
        super().__post_init__()
        self._given("vehicle", self.vehicle)

    def change(self, order: tuple[int, ...], entering: int) -> tuple[tuple[int, ...], Entry | None]:
        leaving = self._vehicle(self.vehicle, order, "vehicle")
        if len(order) == 1:
            self._refuse(f"vehicle {leaving} is the platoon's last vehicle: a platoon keeps one")
        return tuple(i for i in order if i != leaving), None


@dataclass(frozen=True, kw_only=True)
class Join(Manoeuvre):
    """``join:at=T,gap=G``: a vehicle enters G m behind the last one and closes up to its spacing."""

    kind = "join"

    gap: float = math.nan

    def __post_init__(self) -> None:
        super().__post_init__()
        self._positive("gap", self.gap, "m")

    def change(self, order: tuple[int, ...], entering: int) -> tuple[tuple[int, ...], Entry | None]:
        return (*order, entering), Entry(entering, order[-1], -self.gap)


MANOEUVRES: dict[str, type[Manoeuvre]] = {kind.kind: kind for kind in (CutIn, Leave, Join)}


def parse_manoeuvre(text: str) -> Manoeuvre:
    """Check one ``--manoeuvre`` value such as ``leave:vehicle=3,at=10`` and build it."""
    return parse_written(FLAG, text, MANOEUVRES, what="manoeuvre")


class Stage(NamedTuple):
    """The platoon over the inputs of steps first..end-1: its vehicles front to back, and who entered at ``first``."""

    first: int
    end: int
    order: tuple[int, ...]
    entry: Entry | None


class VehicleStage(NamedTuple):
    """One vehicle over the inputs of steps first..end-1: its place in the platoon as it stands (1 the front) and
    that platoon's length, whom it reads in its law's order (their numbers, 0 the leader, and their places), and its
    gains there (its own parameters, and those of the vehicles it reads and of its follower as they stand)."""

    first: int
    end: int
    place: int
    size: int
    neighbours: tuple[int, ...]
    places: tuple[int, ...]
    gains: LocalGains


@dataclass(frozen=True)
class Roster:
    """Every vehicle of a run and the platoon at every step: what the reference engine steps and the bag records.

    ``model[j - 1]`` is the vehicle 1..N whose parameters vehicle j has (itself for 1..N).
    """

    num_vehicles: int  # the platoon the run starts with
    manoeuvres: tuple[Manoeuvre, ...]
    stages: tuple[Stage, ...]
    model: tuple[int, ...]

    @classmethod
    def plan(cls, num_vehicles: int, manoeuvres: Sequence[Manoeuvre], dt: float, num_steps: int) -> Roster:
        """The stages of a run of ``num_steps`` periods ``dt`` from vehicles 1..``num_vehicles``; a ParameterError
        names the flag for a manoeuvre outside the run, two at one step, or one that does not fit the platoon then."""
        timed = sorted(((_step_of(m, dt, num_steps), m) for m in manoeuvres), key=lambda pair: pair[0])
        for (step, earlier), (again, later) in itertools.pairwise(timed):
            if step == again:
                raise ParameterError(FLAG, f"{earlier.spec} and {later.spec} overlap: both fall on step {step} (dt = {number(dt)} s)")
        order, model = tuple(range(1, num_vehicles + 1)), list(range(1, num_vehicles + 1))
        stages, first, entry = [], 0, None
        for step, manoeuvre in timed:
            stages.append(Stage(first, step, order, entry))
            order, entry = manoeuvre.change(order, len(model) + 1)
            if entry is not None:
                model.append(model[entry.beside - 1])
            first = step
        stages.append(Stage(first, num_steps, order, entry))
        return cls(num_vehicles, tuple(m for _, m in timed), tuple(stages), tuple(model))

    @property
    def size(self) -> int:
        """How many vehicles the run has, the entering ones too."""
        return len(self.model)

    @property
    def changes(self) -> bool:
        return bool(self.manoeuvres)

    def members(self) -> np.ndarray:
        """(K, size): whether each vehicle is in the platoon over the inputs of step k (k = 0..K-1)."""
        inside = np.zeros((self.stages[-1].end, self.size), dtype=bool)
        for stage in self.stages:
            inside[stage.first : stage.end, np.asarray(stage.order) - 1] = True
        return inside

    def recorded(self) -> np.ndarray:
        """(K + 1, size): whether each vehicle has a state at step k: from the step it enters to the step it leaves."""
        inside = self.members()
        present = np.zeros((inside.shape[0] + 1, self.size), dtype=bool)
        present[:-1] |= inside
        present[1:] |= inside
        return present

    def state_rows(self, num_rows: int) -> list[tuple[slice, np.ndarray]]:
        """The state rows each stage's platoon holds (its inputs' steps; the last stage also the last row), and its
        vehicles' columns front to back: for what is computed from who is ahead of whom."""
        spans = [(slice(s.first, min(s.end, num_rows)), np.asarray(s.order) - 1) for s in self.stages if s.first < num_rows]
        last, order = spans[-1]
        spans[-1] = (slice(last.start, num_rows), order)
        return spans

    def params(self, params: PlatoonParams) -> PlatoonParams:
        """Every vehicle's parameters, the entering ones' from the vehicles they are modelled on (in roster order)."""
        picked = np.asarray(self.model) - 1
        return _params(params, picked)

    def stage_params(self, params: PlatoonParams, stage: Stage) -> PlatoonParams:
        """The parameters of the string the platoon is over ``stage``, front to back."""
        return _params(params, np.asarray(self.model)[np.asarray(stage.order) - 1] - 1)

    def stage_dynamics(self, dynamics: Dynamics, stage: Stage) -> Dynamics:
        """The vehicle model of that string: each per-vehicle option's entries of its vehicles, in order."""
        picked = [self.model[j - 1] - 1 for j in stage.order]
        own = {
            name: tuple(value[i] for i in picked) for name in dynamics.per_vehicle if isinstance(value := getattr(dynamics, name), tuple)
        }
        return dataclasses.replace(dynamics, **own) if own else dynamics

    def standing(self, step: int) -> tuple[int, ...]:
        """The platoon at the state of step ``step`` >= 1, front to back: as it stood over the step that led to it,
        as the reference engine and the supervisor judge a collision."""
        return next(stage.order for stage in self.stages if stage.first < step <= stage.end)

    def ahead_of(self, vehicle: int, step: int) -> int:
        """The vehicle ahead of ``vehicle`` at the state of step ``step`` >= 1 (0: the leader)."""
        order = self.standing(step)
        place = order.index(vehicle)
        return order[place - 1] if place else 0

    def vehicle_stages(self, number: int, params: PlatoonParams, topology: Topology) -> tuple[VehicleStage, ...]:
        """Vehicle ``number``'s stages, from the one it enters in (or the first) to the one it leaves after (or the
        last): what its node steps by (:class:`~platoon_core.protocol.vehicle_stepper.VehicleStepper`)."""
        out = []
        for stage in self.stages:
            if number not in stage.order:
                continue
            place, size = stage.order.index(number) + 1, len(stage.order)
            read = topology.neighbours(place, size)
            string = self.stage_params(params, stage)
            gains = LocalGains.of_vehicle(string, place, read, places(string))
            numbers = tuple(stage.order[j - 1] if j else 0 for j in read)
            out.append(VehicleStage(stage.first, stage.end, place, size, numbers, read, gains))
        return tuple(out)

    def entry_of(self, number: int) -> Entry | None:
        """How vehicle ``number`` enters, if it is one that enters: beside whom, and where."""
        return next((stage.entry for stage in self.stages if stage.entry is not None and stage.entry.vehicle == number), None)

    def __str__(self) -> str:
        """What a run records: the manoeuvres in time order, joined by ";" ("" for none)."""
        return ";".join(str(m.spec) for m in self.manoeuvres)


def parse_roster(manoeuvres: str | Sequence[str], num_vehicles: int, dt: float, num_steps: int) -> Roster:
    """The roster of ``--manoeuvre`` values (repeatable), or of a recorded run's ";"-joined field."""
    texts = [part for part in manoeuvres.split(";") if part.strip()] if isinstance(manoeuvres, str) else list(manoeuvres)
    return Roster.plan(num_vehicles, [parse_manoeuvre(text) for text in texts], dt, num_steps)


def _step_of(manoeuvre: Manoeuvre, dt: float, num_steps: int) -> int:
    """The step boundary a manoeuvre falls on; it must leave a step of the run before and after it."""
    step = int(round(manoeuvre.at / dt)) if manoeuvre.at / dt < num_steps + 1 else num_steps + 1
    if not 1 <= step <= num_steps - 1:
        duration = num_steps * dt
        raise ParameterError(FLAG, f"{manoeuvre.spec}: at must fall within the run, between {dt:g} and {duration - dt:g} s")
    return step


def _params(params: PlatoonParams, picked: np.ndarray) -> PlatoonParams:
    return PlatoonParams(
        N=int(picked.size),
        hp=params.hp,
        hd=params.hd,
        r=params.r[picked],
        a=params.a[picked],
        m=params.m[picked],
        spacing=params.spacing[picked],
    )
