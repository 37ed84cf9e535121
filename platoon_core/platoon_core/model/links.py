"""Imperfect links as plug-ins: which samples a directed link j -> i loses, seeded, the same in both engines.

A link carries what vehicle i reads of vehicle j over the radio: every communicated input of its law (accelerations,
control forces, the state of a vehicle it does not see; :mod:`platoon_core.model.laws.base`). What a vehicle senses
is never lost. ``--link MODEL[,from=J][,to=I]`` applies a model to every link, to the links from vehicle J (0: the
leader) or to vehicle I, or to the one link J -> I; of several ``--link`` flags, the last that names a link is its
model. A run records them joined by ``;``.

The samples of a link are numbered by the step they were published for, n = 1, 2, ...; the formation of step 0 is
known before the run and never lost. Whether sample n is lost is a function of (seed, j, i, n) alone: each link draws
two uniforms per sample, in order, from its own PCG64 stream, so a vehicle node and the reference engine, which both
ask for n = 1, 2, ... in turn, lose the same samples. A reader that loses a sample keeps the last one it has.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from platoon_core.common.errors import ParameterError
from platoon_core.model.laws.base import Heard, StringState, gather
from platoon_core.model.sensors import NoisePattern, SensorModel
from platoon_core.model.spec import Written, parse_written, split_items
from platoon_core.model.topologies import NeighbourTable

#: A run's links when nothing is said: every sample arrives.
PERFECT = "none"

#: Samples a loss pattern draws at once (a vehicle asks for one a step).
BLOCK = 1024


@dataclass(frozen=True, kw_only=True)
class LinkModel(Written):
    """A link's loss process; options as fields."""

    kind: ClassVar[str]

    def losses(self, uniforms: npt.NDArray[np.float64], bad: bool) -> tuple[npt.NDArray[np.bool_], bool]:
        """Which of a block of samples are lost, from two uniforms a sample, and the channel's state after it."""
        return np.zeros(len(uniforms), dtype=bool), bad

    def _probability(self, name: str, value: float) -> None:
        if not 0.0 <= value <= 1.0:
            raise ParameterError("link", f"{self.kind}: {name} must be a probability in [0, 1], got {value}")


@dataclass(frozen=True, kw_only=True)
class Perfect(LinkModel):
    """``none``: every sample arrives."""

    kind = PERFECT


@dataclass(frozen=True, kw_only=True)
class Independent(LinkModel):
    """``iid:p=``: each sample is lost with probability p, independently of the others (Plexe's frame error rate)."""

    kind = "iid"
    p: float = 0.1

    def __post_init__(self) -> None:
        self._probability("p", self.p)

    def losses(self, uniforms: npt.NDArray[np.float64], bad: bool) -> tuple[npt.NDArray[np.bool_], bool]:
        return uniforms[:, 1] < self.p, bad


@dataclass(frozen=True, kw_only=True)
class GilbertElliott(LinkModel):
    """``ge:p=,r=,loss_good=,loss_bad=``: a two-state channel (Gilbert 1960, Elliott 1963) for bursts of loss.

    Before each sample the channel moves from good to bad with probability p and from bad to good with probability r
    (so a burst lasts 1/r samples on average); the sample is then lost with probability loss_good or loss_bad. The
    channel starts good.
    """

    kind = "ge"
    p: float = 0.01
    r: float = 0.2
    loss_good: float = 0.0
    loss_bad: float = 1.0

    def __post_init__(self) -> None:
        for name in ("p", "r", "loss_good", "loss_bad"):
            self._probability(name, getattr(self, name))

    def losses(self, uniforms: npt.NDArray[np.float64], bad: bool) -> tuple[npt.NDArray[np.bool_], bool]:
        states = np.empty(len(uniforms), dtype=bool)
        p, r = self.p, self.r
        for n, u in enumerate(uniforms[:, 0].tolist()):  # a Markov chain: each state from the one before
            bad = u >= r if bad else u < p
            states[n] = bad
        return uniforms[:, 1] < np.where(states, self.loss_bad, self.loss_good), bad


#: Every link model, by its kind.
LINK_MODELS: dict[str, type[LinkModel]] = {model.kind: model for model in (Perfect, Independent, GilbertElliott)}

SELECTORS = ("from", "to")


@dataclass(frozen=True)
class LinkRule:
    """A model and the links it applies to: from ``writer`` (None: any) to ``reader`` (None: any)."""

    model: LinkModel
    writer: int | None = None
    reader: int | None = None

    def applies(self, writer: int, reader: int) -> bool:
        return self.writer in (None, writer) and self.reader in (None, reader)

    def __str__(self) -> str:
        chosen = [f"{name}={value}" for name, value in zip(SELECTORS, (self.writer, self.reader), strict=True) if value is not None]
        model = str(self.model.spec)
        if not chosen:
            return model
        return model + ("," if ":" in model else ":") + ",".join(chosen)


def parse_rule(text: str) -> LinkRule:
    """One ``--link`` value: a model with an optional ``from=J`` and ``to=I`` (a ParameterError names --link)."""
    kind, colon, rest = text.strip().partition(":")
    options, chosen = [], {}
    for item in split_items("link", rest):
        key, _, value = (part.strip() for part in item.partition("="))
        if key in SELECTORS:
            if not (value.isascii() and value.isdigit()):
                raise ParameterError("link", f"{key}= takes a vehicle's index (0 for the leader), got {value!r}")
            chosen[key] = int(value)
        else:
            options.append(item)
    model = parse_written("link", f"{kind}{colon}{','.join(options)}", LINK_MODELS, what="link model")
    return LinkRule(model, chosen.get("from"), chosen.get("to"))


@dataclass(frozen=True)
class LinkPlan:
    """Every link's model for one run, from its ``--link`` rules (the last that names a link wins)."""

    rules: tuple[LinkRule, ...] = ()

    @classmethod
    def parse(cls, text: str | Sequence[str]) -> LinkPlan:
        """From the recorded ``;``-joined form or a list of ``--link`` values; ``none`` or nothing: perfect links. A
        rule for every link replaces the rules before it (it names every link they name)."""
        items = text.split(";") if isinstance(text, str) else [part for value in text for part in value.split(";")]
        rules: list[LinkRule] = []
        for rule in (parse_rule(item) for item in items if item.strip()):
            if rule.writer is rule.reader is None:
                rules.clear()
                if rule.model.kind == PERFECT:
                    continue
            rules.append(rule)
        return cls(tuple(rules))

    def __str__(self) -> str:
        return ";".join(map(str, self.rules)) or PERFECT

    @property
    def perfect(self) -> bool:
        return all(rule.model.kind == PERFECT for rule in self.rules)

    def model(self, writer: int, reader: int) -> LinkModel | None:
        """The model of link ``writer`` -> ``reader``; None where every sample arrives."""
        chosen = next((rule.model for rule in reversed(self.rules) if rule.applies(writer, reader)), None)
        return None if chosen is None or chosen.kind == PERFECT else chosen

    def check(self, links: set[tuple[int, int]]) -> None:
        """Refuse a rule that names no link of the run (``links``: its (writer, reader) pairs)."""
        for rule in self.rules:
            if not any(rule.applies(writer, reader) for writer, reader in links):
                named = " -> ".join(("any" if v is None else str(v)) for v in (rule.writer, rule.reader))
                raise ParameterError("link", f"{rule} names no link of this run ({named}); a link runs from a vehicle to one that reads it")


class LossPattern:
    """Which samples n = 1, 2, ... of link ``writer`` -> ``reader`` are lost, asked for in order."""

    def __init__(self, model: LinkModel, seed: int, writer: int, reader: int) -> None:
        self.model = model
        self.generator = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, writer, reader])))
        self.bad = False
        self.block: list[bool] = []
        self.first = 1  # the sample the block starts with

    def lost(self, sample: int) -> bool:
        """Whether sample ``sample`` (1, 2, ...) is lost; asked for in increasing order, the samples between skipped
        (a realtime reader never sees some)."""
        while sample - self.first >= len(self.block):
            self.first += len(self.block)
            lost, self.bad = self.model.losses(self.generator.random((BLOCK, 2)), self.bad)
            self.block = lost.tolist()
        return self.block[sample - self.first]


def patterns(plan: LinkPlan, seed: int, reader: int, writers: Sequence[int]) -> tuple[LossPattern | None, ...]:
    """The loss patterns of the links into ``reader`` from each of ``writers`` (None: a perfect link)."""
    out = []
    for writer in writers:
        model = plan.model(writer, reader)
        out.append(None if model is None else LossPattern(model, seed, writer, reader))
    return tuple(out)


def mean_loss(model: LinkModel) -> float:
    """The long-run share of samples a model loses (the Gilbert-Elliott chain's stationary mix)."""
    if isinstance(model, Independent):
        return model.p
    if isinstance(model, GilbertElliott):
        total = model.p + model.r
        bad = 0.0 if total == 0 else model.p / total  # p = r = 0: the channel stays good, as it starts
        return bad * model.loss_bad + (1 - bad) * model.loss_good
    return 0.0


class StringLink:
    """The reference engine's links: what every vehicle holds of each vehicle it reads, step by step, as the vehicle
    nodes keep it (:class:`platoon_core.protocol.vehicle_stepper.VehicleStepper`): over a link K steps late the sample
    of step k - K is offered at step k, and a lost one leaves the last delivered in place; what a vehicle senses, with
    its radar's errors (:mod:`platoon_core.model.sensors`)."""

    def __init__(
        self,
        plan: LinkPlan,
        seed: int,
        table: NeighbourTable,
        delay_steps: int,
        noise: SensorModel | None = None,
        numbers: Sequence[int] | None = None,
        first_step: int = 0,
    ) -> None:
        """``numbers``: each row's vehicle number, where a platoon's vehicles are not 1..N front to back (a stage of
        a run whose platoon changes, from ``first_step``): a link's losses and a radar's errors are those of the
        vehicles' numbers, whatever their places."""
        self.table, self.delay_steps = table, delay_steps
        rows, slots = table.vehicle.shape
        index = np.arange(1, rows + 1)[:, None]
        self.seen = np.abs(table.vehicle - index) == 1  # next to it in the platoon as it stands
        self.ids = np.arange(rows + 1) if numbers is None else np.concatenate(([0], np.asarray(numbers, dtype=np.intp)))
        ids = self.ids
        # what each link offered at steps k - K..k, the oldest first: the samples, and the step each is of
        self.past: deque[tuple[Heard, npt.NDArray[np.int64]]] = deque(maxlen=delay_steps + 1)
        self.lossy = [
            (row, slot, pattern)
            for row in range(rows)
            for slot, pattern in enumerate(
                patterns(plan, seed, int(ids[row + 1]), ids[table.vehicle[row, : int(table.present[row].sum())]].tolist())
            )
            if pattern is not None
        ]
        sensed = [(int(row), int(slot)) for row, slot in zip(*np.nonzero(self.seen & table.present), strict=True)]
        self.noisy = (
            []
            if noise is None or noise.exact
            else [NoisePattern(noise, seed, int(ids[row + 1]), int(ids[table.vehicle[row, slot]])) for row, slot in sensed]
        )
        self.sensed = (np.array([row for row, _ in sensed], dtype=np.intp), np.array([slot for _, slot in sensed], dtype=np.intp))
        self.active = bool(delay_steps or self.lossy or self.noisy)
        self.step = first_step
        self.held: Heard | None = None
        self.held_step = np.zeros((rows, slots), dtype=np.int64)  # the step of the sample each slot holds
        self.before: StringLink | None = None  # the links of the platoon before a change, which this one goes on from

    def carry(self, before: StringLink) -> None:
        """Go on from the links of the platoon before a change: a link between the same two vehicles keeps what it
        held (and its age), and the samples in flight over a delayed one; a new one delivers its first sample, its
        writer's state at the change, and is heard from it until it has older ones (as every link delivers step 0)."""
        self.before, self.active = before, self.active or before.active

    def _kept(self) -> dict[tuple[int, int], tuple[int, int]]:
        """The links of the platoon before the change, by their (reader, writer) numbers: (row, slot) there."""
        before = self.before
        assert before is not None
        return {
            (int(before.ids[row + 1]), int(before.ids[before.table.vehicle[row, slot]])): (int(row), int(slot))
            for row, slot in zip(*np.nonzero(before.table.present), strict=True)
        }

    def _relinked(
        self, kept: dict[tuple[int, int], tuple[int, int]], values: Heard, steps: npt.NDArray[np.int64], new: Heard, new_step: int
    ) -> tuple[Heard, npt.NDArray[np.int64]]:
        """Samples of the links before the change (``values``, of ``steps``), in this platoon's layout: a kept link's,
        and a new link's ``new`` (of ``new_step``)."""
        out, out_steps = [np.array(field) for field in new], np.full(self.held_step.shape, new_step, dtype=np.int64)
        for row, slot in zip(*np.nonzero(self.table.present), strict=True):
            pair = kept.get((int(self.ids[row + 1]), int(self.ids[self.table.vehicle[row, slot]])))
            if pair is not None:
                for field, old in zip(out, values, strict=True):
                    field[row, slot] = old[pair]
                out_steps[row, slot] = steps[pair]
        return Heard(*out), out_steps

    def hear(self, now: StringState) -> StringState:
        """``now`` (the state of step ``self.step``) with what each vehicle holds over its links; then the next step."""
        if not self.active:
            return now
        current = gather(now, self.table)
        fresh = None
        before = self.before if self.held is None else None  # the links before a change, at the first step after it
        kept = {} if before is None else self._kept()
        if before is not None:
            for values, steps in before.past:  # the samples in flight go on
                self.past.append(self._relinked(kept, values, steps, current, self.step))
        self.past.append((current, np.full(self.held_step.shape, self.step, dtype=np.int64)))
        offered, offered_step = self.past[0]
        if before is not None and before.held is not None:
            self.held, self.held_step = self._relinked(kept, before.held, before.held_step, offered, -1)
            fresh = self.held_step < 0  # a new link: it delivers what it is offered
            self.held_step = np.where(fresh, offered_step, self.held_step)
        if self.held is None:
            held, self.held_step = offered, offered_step
        else:
            delivered = np.ones(self.held_step.shape, dtype=bool)
            for row, slot, pattern in self.lossy:  # a link new after a change delivers its first sample
                sample = int(offered_step[row, slot])
                if sample > 0 and (fresh is None or not fresh[row, slot]) and pattern.lost(sample):
                    delivered[row, slot] = False
            held = Heard(*(np.where(delivered, new, old) for new, old in zip(offered, self.held, strict=True)))
            self.held_step = np.where(delivered, offered_step, self.held_step)
        self.held, self.step = held, self.step + 1
        sensed = gather(now, self.table)
        position, velocity = np.where(self.seen, sensed.position, held.position), np.where(self.seen, sensed.velocity, held.velocity)
        if self.noisy:  # the radars' errors of this step, added as a vehicle node adds them
            errors = np.array([pattern.errors(self.step - 1) for pattern in self.noisy])
            position[self.sensed] += errors[:, 0]
            velocity[self.sensed] += errors[:, 1]
        return now._replace(heard=held._replace(position=position, velocity=velocity))

    def ages(self) -> npt.NDArray[np.int64]:
        """Each vehicle's age [steps] of the oldest sample it holds, at the step :meth:`hear` last gave."""
        return np.where(self.table.present, self.step - 1 - self.held_step, 0).max(axis=1)
