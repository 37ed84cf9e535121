"""One vehicle's side of the run protocol, without ROS: what it accepts, when it steps, what it publishes.

The vehicle node is an adapter around :class:`VehicleStepper`: it hands over the bytes its subscriptions
receive and publishes the states the stepper returns. Keeping the protocol here lets unit tests drive it,
message by message, with no DDS in between (``tests/core/protocol/test_vehicle_stepper.py``).

Lockstep: state k + 1 is computed from the neighbours' step-k states and the step-k disturbance, and from
nothing else; inputs are buffered by step, and one that is stale, duplicate or further ahead than the stream
contract allows is rejected. Realtime: each control period uses the latest state of each neighbour (optionally
delayed and dropped, seeded, to emulate a V2V link). A period the timer misses is still integrated, with the
last force held as an actuator would, so that step k stays the k-th period of the wall clock.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import random
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from platoon_core.common import run_rules
from platoon_core.common.errors import ParameterError
from platoon_core.common.run_rules import Mode
from platoon_core.graph.authentication import UNTAGGED, RunKey
from platoon_core.graph.cdr import DisturbanceCodec, StateCodec
from platoon_core.graph.streams import DEFAULT_WINDOW, REALTIME_BACKLOG, StreamContract
from platoon_core.model.combination import combine
from platoon_core.model.control import LocalGains
from platoon_core.model.dynamics import DEFAULT_DYNAMICS, DoubleIntegrator, Dynamics
from platoon_core.model.fallback import DEFAULT_AFTER, Fallback
from platoon_core.model.laws import DEFAULT_LAW, Bidirectional, Law, NeighbourState, VehicleControl, received, sees
from platoon_core.model.links import PERFECT, LinkPlan, patterns
from platoon_core.model.manoeuvres import Entry, Roster, VehicleStage, parse_roster
from platoon_core.model.params import PlatoonParams
from platoon_core.model.sensors import EXACT, Exact, NoisePattern, SensorModel, parse_sensor_noise
from platoon_core.model.topologies import BidirectionalTopology, Topology
from platoon_core.run.config import RunConfig

#: The vehicle node's parameters and their defaults (a params file or ``-p`` sets them; types as here).
VEHICLE_PARAMETERS: dict[str, Any] = {
    "num_vehicles": 1,
    "hp": 0.0,
    "hd": 0.0,
    "r": 1.0,
    "a": 1.0,
    "m": 1.0,
    "spacing": 0.0,
    "r_follower": 0.0,
    "a_follower": 0.0,
    "spacing_follower": 0.0,
    "place": 0.0,  # in the formation, and the places of the vehicles it reads (LocalGains)
    "neighbour_places": [0.0],
    "neighbour_masses": [1.0],
    "law": DEFAULT_LAW,
    "dynamics": DEFAULT_DYNAMICS,
    "topology": "",  # the law's own
    "initial_position": 0.0,
    "initial_velocity": 0.0,
    "dt": 0.05,
    "num_steps": 600,
    "mode": Mode.LOCKSTEP.value,
    "run_id": "",
    "window": DEFAULT_WINDOW,
    "delay_ms": 0.0,
    "loss": 0.0,
    "delay_steps": 0,
    "link": PERFECT,
    "sensor_noise": EXACT,
    "fallback": "",  # none
    "fallback_after": DEFAULT_AFTER,
    "seed": 0,
    # where manoeuvres change the platoon: the recorded manoeuvres, and the parameters of the platoon it starts as, from
    # which every vehicle plans the same stages (:class:`~platoon_core.model.manoeuvres.Roster`)
    "manoeuvres": "",
    "platoon_r": [1.0],
    "platoon_a": [1.0],
    "platoon_m": [1.0],
    "platoon_spacing": [0.0],
}


def vehicle_parameters(config: RunConfig) -> list[dict[str, Any]]:
    """Every vehicle's node parameters for ``config`` (vehicle 1 first): what the launcher's params file holds."""
    p, fields = config.params, config.to_message_fields()
    names = (
        "hp",
        "hd",
        "law",
        "topology",
        "dt",
        "num_steps",
        "mode",
        "run_id",
        "window",
        "delay_ms",
        "loss",
        "delay_steps",
        "link",
        "sensor_noise",
        "fallback",
        "fallback_after",
        "seed",
        "manoeuvres",
    )
    common = {k: fields[k] for k in names}
    roster = config.roster
    if roster is not None:
        for name in ("r", "a", "m", "spacing"):
            common[f"platoon_{name}"] = [float(value) for value in getattr(p, name)]
    positions, velocities = config.initial_state()
    parameters = []
    for index in range(1, p.N + 1 if roster is None else roster.size + 1):
        if roster is None:
            gains = LocalGains.of_vehicle(p, index, config.topology.neighbours(index, p.N))
        else:  # its gains as it enters, from the vehicle it is modelled on (the stepper plans the rest)
            gains = roster.vehicle_stages(index, p, config.topology)[0].gains
        own = dataclasses.asdict(gains)  # hp and hd as in common, the rest its own
        own["neighbour_places"], own["neighbour_masses"] = list(own["neighbour_places"]), list(own["neighbour_masses"])
        starts = index <= p.N  # one that enters starts where it enters
        initial = {
            "initial_position": float(positions[index - 1]) if starts else 0.0,
            "initial_velocity": float(velocities[index - 1]) if starts else 0.0,
        }
        model = index if roster is None else roster.model[index - 1]
        dynamics = str(config.dynamics.of_vehicle(model).spec)  # its own entry of a per-vehicle list
        parameters.append({**common, "num_vehicles": p.N, "dynamics": dynamics, **own, **initial})
    return parameters


class Input(NamedTuple):
    """An input a vehicle's step waits for: the state of ``vehicle`` (0: the leader's), or its disturbance."""

    kind: str  # STATE or DISTURBANCE
    vehicle: int


STATE, DISTURBANCE = "state", "disturbance"


@dataclass(frozen=True)
class VehicleSettings:
    """Vehicle ``index``'s parameters, checked."""

    index: int
    num_vehicles: int
    gains: LocalGains
    dt: float
    num_steps: int
    realtime: bool
    run_id: str
    window: int
    initial_position: float = 0.0
    initial_velocity: float = 0.0
    delay: float = 0.0  # realtime: the emulated link's delay [s]
    loss: float = 0.0  # realtime: the emulated link's loss probability
    delay_steps: int = 0  # lockstep: the link's delay K [steps] on what the law receives
    links: LinkPlan = field(default_factory=LinkPlan)  # which samples each link loses
    sensor_noise: SensorModel = field(default_factory=Exact)  # how its radar errs
    fallback: Fallback | None = None  # the law it drives by while its samples are too old
    seed: int = 0
    law: Law = field(default_factory=Bidirectional)
    dynamics: Dynamics = field(default_factory=DoubleIntegrator)
    topology: Topology = field(default_factory=BidirectionalTopology)
    roster: Roster | None = None  # where manoeuvres change the platoon: who is in it at each step
    platoon: PlatoonParams | None = None  # with a roster: the parameters of the platoon the run starts as

    @classmethod
    def from_parameters(cls, index: int, values: dict[str, Any]) -> VehicleSettings:
        """Check the node's parameters; a :class:`ParameterError` names the first bad one."""
        for name in ("r", "a", "m"):
            run_rules.finite(name, values[name], 0.0, low_open=True)
        for name in ("r_follower", "a_follower", "delay_ms"):
            run_rules.finite(name, values[name], 0.0)
        for name in ("hp", "hd", "spacing", "spacing_follower", "place", "initial_position", "initial_velocity"):
            run_rules.finite(name, values[name])
        mode, period, loss = run_rules.mode(values["mode"]), run_rules.dt(values["dt"]), run_rules.loss(values["loss"])
        run_rules.integer("window", values["window"], 1, run_rules.MAX_WINDOW)
        run_rules.seed(values["seed"])
        num_vehicles = run_rules.run_vehicles(values["num_vehicles"])
        run_rules.integer("num_steps", values["num_steps"], 1, run_rules.MAX_STEPS)
        law, dynamics, topology = combine(str(values["law"]), str(values["dynamics"]), str(values["topology"]), num_vehicles)
        roster, platoon = None, None
        if str(values["manoeuvres"]):
            if mode == Mode.REALTIME:
                raise ParameterError("manoeuvres", "a platoon changes at a step boundary: lockstep mode only")
            platoon = _platoon(values, num_vehicles)
            roster = parse_roster(str(values["manoeuvres"]), num_vehicles, period, int(values["num_steps"]))
        size = num_vehicles if roster is None else roster.size
        if not 1 <= index <= size:
            raise ParameterError("index", f"must be in 1..{size} (the run's vehicles), got {index}")
        last = index == num_vehicles and roster is None  # no follower: its terms vanish
        gains = LocalGains(
            hp=values["hp"],
            hd=values["hd"],
            r=values["r"],
            a=values["a"],
            m=values["m"],
            spacing=values["spacing"],
            r_follower=0.0 if last else values["r_follower"],
            a_follower=0.0 if last else values["a_follower"],
            spacing_follower=0.0 if last else values["spacing_follower"],
            place=values["place"],
            neighbour_places=tuple(run_rules.finite("neighbour_places", value) for value in values["neighbour_places"]),
            neighbour_masses=tuple(run_rules.finite("neighbour_masses", value, 0.0, low_open=True) for value in values["neighbour_masses"]),
        )
        return cls(
            index=index,
            num_vehicles=num_vehicles,
            gains=gains,
            dt=period,
            num_steps=int(values["num_steps"]),
            realtime=mode == Mode.REALTIME,
            run_id=str(values["run_id"]),
            window=int(values["window"]),
            initial_position=float(values["initial_position"]),
            initial_velocity=float(values["initial_velocity"]),
            delay=float(values["delay_ms"]) / 1000.0,
            loss=loss,
            delay_steps=run_rules.delay_steps(values["delay_steps"], mode),
            links=LinkPlan.parse(str(values["link"])),
            sensor_noise=parse_sensor_noise(str(values["sensor_noise"])),
            fallback=Fallback.parse(str(values["fallback"]), values["fallback_after"], num_vehicles, dynamics),
            seed=int(values["seed"]),
            law=law,
            dynamics=dynamics.of_vehicle(index if roster is None else roster.model[index - 1]),  # its own, or its model's
            topology=topology,
            roster=roster,
            platoon=platoon,
        )

    @functools.cached_property
    def stages(self) -> tuple[VehicleStage, ...]:
        """Where it is in the platoon, stage by stage (one stage where no manoeuvre changes the platoon)."""
        if self.roster is None or self.platoon is None:
            read = self.topology.neighbours(self.index, self.num_vehicles)
            return (VehicleStage(0, self.num_steps, self.index, self.num_vehicles, read, read, self.gains),)
        return self.roster.vehicle_stages(self.index, self.platoon, self.topology)

    @property
    def entry(self) -> Entry | None:
        """How it enters the platoon, if it is a vehicle that enters: beside whom, and where."""
        return None if self.roster is None else self.roster.entry_of(self.index)

    @property
    def neighbours(self) -> tuple[int, ...]:
        """The vehicles whose states it subscribes to: those its law reads, in its order (0: the leader), then those
        it reads only in later stages and the one it enters beside."""
        return _read_by(self.stages, self.entry)

    @property
    def readers(self) -> int:
        """The vehicles that read this vehicle's state (subscribe to it)."""
        if self.roster is None or self.platoon is None:
            return self.topology.readers(self.num_vehicles)[self.index]
        return sum(self.index in read for read in _subscribed(self.topology, self.roster, self.platoon))

    @property
    def contract(self) -> StreamContract:
        size = self.num_vehicles if self.roster is None else self.roster.size  # how long a chain of readers may be
        return StreamContract(size, self.window, realtime_dt=self.dt if self.realtime else None)


def _platoon(values: dict[str, Any], num_vehicles: int) -> PlatoonParams:
    """The ``platoon_*`` parameters: those of the platoon a run whose platoon changes starts as."""
    lists = {name: values[f"platoon_{name}"] for name in ("r", "a", "m", "spacing")}
    try:
        return PlatoonParams.create(num_vehicles, values["hp"], values["hd"], **lists, warn=False)
    except ParameterError as error:
        raise ParameterError(f"platoon_{error.name}", error.reason) from None


def subscribed(config: RunConfig) -> list[tuple[int, ...]]:
    """The vehicles each vehicle of ``config``'s run subscribes to (vehicle 1's first; 0 is the leader): those its
    law reads, in every stage it is in, and the one it enters beside (:attr:`VehicleSettings.neighbours`)."""
    if config.roster is None:
        return [config.topology.neighbours(i, config.params.N) for i in range(1, config.params.N + 1)]
    return _subscribed(config.topology, config.roster, config.params)


def _subscribed(topology: Topology, roster: Roster, platoon: PlatoonParams) -> list[tuple[int, ...]]:
    return [_read_by(roster.vehicle_stages(j, platoon, topology), roster.entry_of(j)) for j in range(1, roster.size + 1)]


def _read_by(stages: Sequence[VehicleStage], entry: Entry | None) -> tuple[int, ...]:
    """The vehicles a vehicle of these stages reads, in the order they come to it (the first stage's in its order)."""
    read = dict.fromkeys(j for stage in stages for j in stage.neighbours)
    if entry is not None:
        read.setdefault(entry.beside)
    return tuple(read)


@dataclass
class PeriodAccounting:
    """Realtime: how the control periods went.

    A period is missed when its timer callback did not run in it, held when the callback ran but a neighbour's
    state had not arrived.
    """

    periods: int = 0
    missed: int = 0
    held: int = 0
    max_interval: float = 0.0  # longest time between two control callbacks [s]
    max_age: float = 0.0  # oldest live neighbour state used [s]
    age_sum: float = 0.0
    age_count: int = 0

    def values(self) -> dict[str, object]:
        """As the vehicle's diagnostics report them (milliseconds)."""
        return {
            "periods": self.periods,
            "missed_periods": self.missed,
            "held_periods": self.held,
            "max_interval_ms": round(self.max_interval * 1e3, 3),
            "max_neighbour_age_ms": round(self.max_age * 1e3, 3),
            "mean_neighbour_age_ms": round(self.age_sum / max(self.age_count, 1) * 1e3, 3),
        }


@dataclass
class SafetyWatch:
    """The gap to the vehicle ahead, step by step: the smallest, the smallest time to collision, and the first step at
    which the gap reached 0 (:mod:`platoon_core.study.safety` computes the same from the bag). The true gap, before any
    radar error (``--sensor-noise``): what happened, not what the law believed. Only for a vehicle that reads the one
    ahead, in a formation that starts with it ahead."""

    min_gap: float = math.inf
    min_time_to_collision: float = math.inf
    collided_at: int | None = None

    def see(self, step: int, gap: float, closing: float) -> None:
        if gap < self.min_gap:
            self.min_gap = gap
        if gap <= 0.0:
            if self.collided_at is None:
                self.collided_at = step
        elif closing > 0.0 and gap / closing < self.min_time_to_collision:
            self.min_time_to_collision = gap / closing

    def values(self) -> dict[str, object]:
        """As the vehicle's diagnostics report them."""
        return {
            "min_gap_m": round(self.min_gap, 6),
            "min_time_to_collision_s": round(self.min_time_to_collision, 6) if math.isfinite(self.min_time_to_collision) else "none",
            "first_collision_step": "none" if self.collided_at is None else self.collided_at,
        }


@dataclass
class LinkWatch:
    """What its links gave a vehicle over the run: the oldest sample its law used, and its time on its fallback law
    (the bag has both step by step; the vehicle's diagnostics report these)."""

    max_age: float = 0.0  # [s]
    fallback_steps: int = 0
    switches: int = 0
    fallen: bool = False

    def see(self, age: float, fallen: bool | None) -> None:
        """One step's age [s] and, where the vehicle has a fallback, whether it drove by it."""
        if age > self.max_age:
            self.max_age = age
        if fallen is not None:
            self.fallback_steps += fallen
            if fallen != self.fallen:
                self.fallen, self.switches = fallen, self.switches + 1

    def values(self) -> dict[str, object]:
        """As the vehicle's diagnostics report them."""
        return {
            "max_link_age_s": round(self.max_age, 6),
            "on_fallback": self.fallen,
            "fallback_steps": self.fallback_steps,
            "fallback_switches": self.switches,
        }


_new_tuple = tuple.__new__

#: A state to publish: its step and its serialized VehicleState.
Outgoing = tuple[int, bytes]


@dataclass
class VehicleStepper:
    """Vehicle ``settings.index``'s protocol: feed it what arrives, publish what it returns.

    ``reject`` is told why each refused message was refused. ``monotonic`` and ``wall_ns`` are the clocks
    (realtime periods, the emulated link and the stamps of realtime states); tests pass their own.
    """

    settings: VehicleSettings
    key: RunKey
    reject: Callable[[str], None]
    monotonic: Callable[[], float] = time.monotonic
    wall_ns: Callable[[], int] = time.time_ns
    step: int = field(init=False, default=0)
    started: bool = field(init=False, default=False)
    accounting: PeriodAccounting = field(init=False, default_factory=PeriodAccounting)

    def __post_init__(self) -> None:
        s = self.settings
        self.position, self.velocity = s.initial_position, s.initial_velocity
        self.acceleration = 0.0  # at rest in its equilibrium; the model's state where it has one
        self.contract = s.contract
        self.codec = StateCodec(s.run_id, self.key)
        self.disturbance_codec = DisturbanceCodec(s.run_id, self.key)
        # realtime: the last step taken from each neighbour, and the first step of the last disturbance; an older
        # one is a replay (lockstep refuses it as stale)
        self.latest_steps = [-1] * len(s.neighbours)
        self.latest_disturbance = -1
        # realtime: the first state taken from each neighbour, (step, when); a neighbour steps once a period, so a
        # later state is at most the periods since then ahead of it, plus a history's worth (the first may come from
        # the topic's history, the newest with it) and the backlog's periods (jitter, bursts of held periods)
        self.first_heard: list[tuple[int, float] | None] = [None] * len(s.neighbours)
        self._realtime_lead = self.contract.state_depth + math.ceil(REALTIME_BACKLOG / s.dt)
        self.random = random.Random(s.seed * 1_000_003 + s.index)
        self.neighbours = s.neighbours
        # lockstep: by step, the states of each neighbour (in the order of ``neighbours``) that have come for it; one
        # row a step, so that a step's readiness is one lookup (bench/hot_path.py)
        self.rows: dict[int, list[NeighbourState | None]] = {}
        # realtime: each neighbour's states by step, the latest of which a period uses
        self.inputs: tuple[dict[int, NeighbourState], ...] = tuple({} for _ in self.neighbours)
        #: what each of the vehicle's state subscriptions is fed to, in the order of ``neighbours``
        self.feeds = tuple(functools.partial(self._store, slot) for slot in range(len(self.neighbours)))
        self.disturbances: deque[tuple[int, int, float]] = deque()  # (first, last, force), in order
        # its stages: from the one it enters in to the one it leaves after (one where the platoon does not change)
        self._stages, self._stage = s.stages, 0
        self.step, self._end, self._entry = self._stages[0].first, self._stages[-1].end, s.entry
        self.disturbance_next = 0  # lockstep: the segments received cover every step before this one (from step 0)
        # where the platoon changes: the steps at which each subscription is read (a state of another is not needed)
        whole = len(self._stages) == 1 and (self.step, self._end) == (0, s.num_steps)
        self._read_at = None if whole else tuple(self._read_steps(j) for j in self.neighbours)
        self.heard = -1  # where the platoon changes: the latest step of a state it got but does not read
        self.latest_force = 0.0  # realtime: the disturbance last received
        self.held = (0.0, 0.0, 0.0)  # force, disturbance and spacing error of the last control period
        self.last_callback = 0.0  # realtime: monotonic time of the last control period
        # read every step: plain attributes, not the settings' properties
        self._lead, self._width = self.contract.state_lead, len(self.neighbours)
        # a late or lossy link: the rows of steps k - K..k, the oldest first, and what each link last delivered
        lossy = any(pattern is not None for stage in self._stages for pattern in patterns(s.links, s.seed, s.index, stage.neighbours))
        self._past: deque[Sequence[NeighbourState]] | None = deque(maxlen=s.delay_steps + 1) if s.delay_steps or lossy else None
        self._held: list[NeighbourState] = []
        self._fresh: tuple[int, ...] = ()  # the slots of links new at this step (the platoon changed)
        self._carried_from: tuple[int, ...] | None = None  # the vehicles it read before the platoon changed, once it has
        self.link_age = 0.0  # [s]: of the oldest sample the law read over a link at the last step
        self._age_steps = 0  # lockstep: the same, in steps
        self._fallback: VehicleControl | None = None
        self._fallback_slots: tuple[int, ...] = ()
        self._limit = 0 if s.fallback is None else s.fallback.limit(s.dt)
        self.fallen = False
        #: what its links gave it, where they are late or lossy or it has a fallback; None: perfect links
        self.links: LinkWatch | None = LinkWatch() if self._past is not None or s.fallback is not None else None
        self._move = s.dynamics.vehicle_form(s.gains.m, s.dt)
        self._clip = s.dynamics.vehicle_clip(s.gains.m)  # the actuator's limits, where the model has them
        self.safety: SafetyWatch | None = None
        self._bind(self._stages[0], None)

    def _read_steps(self, neighbour: int) -> tuple[tuple[int, int], ...]:
        """The steps (first, end) at which it reads ``neighbour``'s state: as a neighbour, or to enter beside it."""
        steps = tuple((stage.first, stage.end) for stage in self._stages if neighbour in stage.neighbours)
        entry = self._entry
        return (*steps, (self.step, self.step + 1)) if entry is not None and entry.beside == neighbour else steps

    def _bind(self, stage: VehicleStage, controller_state: float | None) -> None:
        """Its law, fallback, links and radar for its place in ``stage``'s platoon (its whole run where that does not change)."""
        s = self.settings
        self._stage_end, self._stage_neighbours = stage.end, stage.neighbours
        # the slots of ``neighbours`` this stage reads, in its law's order; None: all of them, in order
        self._slots = None if stage.neighbours == self.neighbours else tuple(self.neighbours.index(j) for j in stage.neighbours)
        self._control = s.law.resumed_vehicle_form(stage.gains, stage.place, stage.places, s.dt, controller_state)
        if s.fallback is not None:  # its fallback law and the slots it reads
            self._fallback, self._fallback_slots = s.fallback.vehicle_form(stage.gains, stage.place, stage.places, stage.size, s.dt)
        self._patterns = patterns(s.links, s.seed, s.index, stage.neighbours)  # a link's losses: of its two vehicles' numbers
        self._seen = tuple(sees(stage.place, j) for j in stage.places)  # next to it in the platoon: sensed
        noisy = not s.sensor_noise.exact  # its radar's errors on each vehicle it senses, by slot
        self._noise = tuple(
            (slot, NoisePattern(s.sensor_noise, s.seed, s.index, j))
            for slot, j in enumerate(stage.neighbours)
            if noisy and self._seen[slot]
        )
        # the vehicle ahead, where this vehicle reads it: its gap and closing speed, watched from the first step on
        self._ahead = stage.places.index(stage.place - 1) if stage.place - 1 in stage.places else None

    def _next_stage(self) -> None:
        """The platoon changes at this step: its law goes on from its controller state at its new place, its links
        from what they hold."""
        before = self._stage_neighbours
        controller_state = self.settings.law.vehicle_controller_state(self._control)
        self._stage += 1
        self._bind(self._stages[self._stage], controller_state)
        if self._past is not None:
            self._carried_from = before

    @property
    def last_step(self) -> int:
        """The step of its last state: the run's last, or the step it leaves at."""
        return self._end

    @property
    def finished(self) -> bool:
        """The last state has been returned for publication."""
        return self.step >= self._end

    @property
    def leaves(self) -> bool:
        """It leaves the platoon before the run ends."""
        return self._end < self.settings.num_steps

    @property
    def departed(self) -> bool:
        """It has left, and the supervisor has taken its last state: a neighbour has a state of step k + window + 2
        or later, k the step it left at, so the supervisor has had every state of step k (it sends the leader's state
        of step j once every vehicle has reported step j - window, and a vehicle's state of step j + 1 follows from
        the leader's of step j through the vehicles it reads). Its node may go."""
        return self.leaves and self.finished and self.heard >= self._end + self.settings.window + 2

    # ------------------------------------------------------------------ input

    def start(self) -> list[Outgoing]:
        """The initial state (step 0), once the vehicle's endpoints are matched; in lockstep, any step now due. A
        vehicle that enters publishes its first state once it has that of the vehicle it enters beside."""
        self.started = True
        out = [] if self._entry is not None else [self._state(0.0, 0.0, 0.0, 0.0)]
        if not self.settings.realtime:
            out += self.advance()  # inputs that came while discovery was still matching
        return out

    def on_neighbour(self, slot: int, data: bytes) -> list[Outgoing]:
        """A message on the state topic of ``self.neighbours[slot]`` (what ``self.feeds[slot]`` does)."""
        return self._store(slot, data)

    def on_disturbance(self, data: bytes) -> list[Outgoing]:
        s = self.settings
        if not self.disturbance_codec.belongs(data):
            self.reject(f"a {len(data)}-byte message on the disturbance topic that is not a disturbance of run {s.run_id!r}")
            return []
        if not self.disturbance_codec.authentic(data):
            self.reject(f"a disturbance of run {s.run_id!r} {UNTAGGED}")
            return []
        index, first, last, force = self.disturbance_codec.decode(data)
        if index != s.index or not math.isfinite(force) or last < first:
            self.reject(f"a disturbance for vehicle {index} steps {first}..{last} (force {force})")
            return []
        if s.realtime:
            if first <= self.latest_disturbance:
                self.reject(f"a disturbance from step {first} after one from step {self.latest_disturbance} (a replay)")
                return []
            self.latest_disturbance, self.latest_force = first, force
            return []
        self.latest_force = force
        if first >= self._end:
            return []  # for the steps after it has left
        # lockstep segments come in order and cover every step once; any other is not of this run
        if first != self.disturbance_next or last >= s.num_steps:
            limit = f"starting at step {self.disturbance_next} and ending before step {s.num_steps}"
            self.reject(f"a disturbance for steps {first}..{last}: segments are contiguous, {limit}")
            return []
        self.disturbance_next = last + 1
        self.disturbances.append((first, last, force))
        return self.advance()

    def _decode(self, data: bytes, expected_index: int) -> NeighbourState | None:
        """Reject what a run must never use: foreign runs, wrong senders, non-finite states."""
        if not self.codec.belongs(data):
            self.reject(f"a {len(data)}-byte state that is not of run {self.settings.run_id!r}")
            return None
        if not self.codec.authentic(data):
            self.reject(f"a state of run {self.settings.run_id!r} {UNTAGGED}")
            return None
        index, step, position, velocity, acceleration, force = self.codec.decode_motion(data)
        isfinite = math.isfinite  # a chain of calls: all(map(...)) over a tuple costs 0.2 us more a state
        if index != expected_index or not (isfinite(position) and isfinite(velocity) and isfinite(acceleration) and isfinite(force)):
            motion = f"position {position}, velocity {velocity}, acceleration {acceleration}, control force {force}"
            self.reject(f"a state claiming vehicle {index} step {step} ({motion})")
            return None
        # tuple.__new__ skips the named tuple's Python-level __new__: 0.06 us a state, two a step (bench/hot_path.py)
        return _new_tuple(NeighbourState, (step, position, velocity, acceleration, force, 0.0))

    def _store(self, slot: int, data: bytes) -> list[Outgoing]:
        expected_index = self.neighbours[slot]
        state = self._decode(data, expected_index)
        if state is None:
            return []
        s = self.settings
        if s.realtime:
            if state.step <= self.latest_steps[slot]:
                self.reject(f"step {state.step} from vehicle {expected_index} after step {self.latest_steps[slot]} (a replay)")
                return []
            now, first = self.monotonic(), self.first_heard[slot]
            if first is None:
                self.first_heard[slot] = (state.step, now)
            elif state.step > (bound := first[0] + math.floor((now - first[1]) / s.dt) + self._realtime_lead):
                since = f"{now - first[1]:.1f} s after its step {first[0]}"
                self.reject(f"step {state.step} from vehicle {expected_index} {since}: at most step {bound} (too far ahead)")
                return []
            self.latest_steps[slot] = state.step
            # the emulated link loses live states only: the initial formation (step 0) is known before the
            # run starts, and a lost step 0 would leave both neighbours waiting for each other for ever
            if state.step > 0 and s.loss and self.random.random() < s.loss:
                return []
            pattern = self._patterns[slot]
            if pattern is not None and state.step > 0 and pattern.lost(state.step):
                return []
            # when it "arrives" over the emulated link
            self.inputs[slot][state.step] = state._replace(received=now + s.delay)
            return []
        step = state.step
        if self._read_at is not None and not any(first <= step < end for first, end in self._read_at[slot]):
            self.heard = max(self.heard, step)
            return []  # a step at which it does not read that vehicle (the platoon has changed, or not yet)
        row = self.rows.get(step)
        if step < self.step or step > self.step + self._lead or (row is not None and row[slot] is not None):
            self.reject(f"step {step} from vehicle {expected_index} at step {self.step} (duplicate, stale or too far ahead)")
            return []
        if row is None:
            row = self.rows[step] = [None] * self._width
        row[slot] = state
        return self.advance() if step == self.step else []  # a later step waits for this one

    # ------------------------------------------------------------------ stepping

    def missing(self) -> list[Input]:
        """Lockstep: the inputs of the next step that have not arrived."""
        k = self.step
        row = self.rows.get(k) or [None] * self._width
        read = self._stage_neighbours  # advance() has moved on to the stage of step k
        if self._entry is not None and self._entry.beside not in read:
            read = (*read, self._entry.beside)
        missing = [Input(STATE, index) for index, state in zip(self.neighbours, row, strict=True) if state is None and index in read]
        if self._disturbance_at(k) is None:
            missing.append(Input(DISTURBANCE, self.settings.index))
        return missing

    def _disturbance_at(self, step: int) -> float | None:
        while self.disturbances and self.disturbances[0][1] < step:
            self.disturbances.popleft()
        if self.disturbances and self.disturbances[0][0] <= step:
            return self.disturbances[0][2]
        return None

    def advance(self) -> list[Outgoing]:
        """Lockstep: compute every step whose inputs are all here."""
        out: list[Outgoing] = []
        rows = self.rows
        while self.started and self.step < self._end:
            k = self.step
            if k == self._stage_end:
                self._next_stage()
            states = rows.get(k)
            if states is None:
                break
            if self._entry is not None:
                beside = states[self.neighbours.index(self._entry.beside)]
                if beside is None:
                    break
                out.append(self._enter(beside))
            if self._slots is not None:
                states = [states[slot] for slot in self._slots]
            if None in states:
                break
            disturbance = self._disturbance_at(k)
            if disturbance is None:
                break
            del rows[k]
            ready: Sequence[NeighbourState] = states  # type: ignore[assignment]  # no None in it
            if self._past is not None:
                ready = self._received(ready)
            out.append(self._integrate(ready, disturbance))
        return out

    def _enter(self, beside: NeighbourState) -> Outgoing:
        """Enter the platoon beside that vehicle: at its offset, speed and acceleration, publishing its force, the law
        picking up what that force commands (:mod:`platoon_core.model.manoeuvres`). Its first state."""
        s, entry = self.settings, self._entry
        assert entry is not None
        self._entry = None
        self.position, self.velocity, self.acceleration = beside.position + entry.offset, beside.velocity, beside.acceleration
        stage = self._stages[self._stage]
        controller_state = s.law.entering_controller_state(beside.control_force, s.gains.m)
        self._control = s.law.resumed_vehicle_form(stage.gains, stage.place, stage.places, s.dt, controller_state)
        return self._state(beside.acceleration, beside.control_force, 0.0, 0.0)

    def _received(self, states: Sequence[NeighbourState]) -> list[NeighbourState]:
        """This step's neighbour states as the law reads them over a link K steps late and lossy: what it senses now,
        the rest as published for step max(k - K, 0), or the last sample the link delivered where that one is lost
        (:mod:`platoon_core.model.links`; the reference engine's :class:`~platoon_core.model.links.StringLink`)."""
        assert self._past is not None
        if self._carried_from is not None:
            self._carry(states)
        self._past.append(states)
        then, held, fresh = self._past[0], self._held, self._fresh
        if not held:
            held.extend(then)
        else:
            self._fresh = ()
            for slot, (offered, pattern) in enumerate(zip(then, self._patterns, strict=True)):
                if pattern is None or offered.step == 0 or slot in fresh or not pattern.lost(offered.step):
                    held[slot] = offered
        self._age_steps = age = self.step - min(state.step for state in held)
        self.link_age = age * self.settings.dt
        return [received(*pair) for pair in zip(states, held, self._seen, strict=True)]

    def _carry(self, states: Sequence[NeighbourState]) -> None:
        """The first step after the platoon changed: a link from a vehicle it read before keeps what it held and its
        samples in flight; a new one delivers its first sample, this step's, and is heard from it until it has older
        ones (the reference engine's :meth:`~platoon_core.model.links.StringLink.carry`)."""
        assert self._past is not None and self._carried_from is not None
        slot_before = {j: slot for slot, j in enumerate(self._carried_from)}
        self._carried_from = None
        now = self._stage_neighbours
        past = [[row[slot_before[j]] if j in slot_before else states[slot] for slot, j in enumerate(now)] for row in self._past]
        self._past.clear()
        self._past.extend(past)
        if self._held:  # a new link holds nothing yet: it delivers what it is offered
            self._held = [self._held[slot_before[j]] if j in slot_before else states[slot] for slot, j in enumerate(now)]
            self._fresh = tuple(slot for slot, j in enumerate(now) if j not in slot_before)

    def _integrate(self, states: Sequence[NeighbourState], disturbance: float) -> Outgoing:
        if self._ahead is not None:
            self._watch(states[self._ahead])
        if self._noise:
            states = self._sensed(states)
        force, spacing_error = self._control(self.position, self.velocity, self.acceleration, states)
        if self._fallback is not None:
            force, spacing_error = self._fall_back(states, force, spacing_error)
        if self.links is not None:
            self.links.see(self.link_age, self.fallen if self._fallback is not None else None)
        if self._clip is not None:
            force = self._clip(force)
        return self._hold(force, disturbance, spacing_error)

    def _sensed(self, states: Sequence[NeighbourState]) -> list[NeighbourState]:
        """What its radar measures of the vehicles next to it this step: their position and speed with its errors (the
        reference engine's :class:`~platoon_core.model.links.StringLink` adds the same)."""
        measured = list(states)
        for slot, pattern in self._noise:
            state, (position_error, speed_error) = measured[slot], pattern.errors(self.step)
            measured[slot] = state._replace(position=state.position + position_error, velocity=state.velocity + speed_error)
        return measured

    def _fall_back(self, states: Sequence[NeighbourState], force: float, spacing_error: float) -> tuple[float, float]:
        """The input of its own law, or of its fallback while the oldest sample it holds is too old; both computed,
        so that a law's own controller state goes on."""
        s = self.settings
        assert self._fallback is not None and s.fallback is not None
        fallback = self._fallback(self.position, self.velocity, self.acceleration, [states[slot] for slot in self._fallback_slots])
        self.fallen = fallen = self.link_age > s.fallback.after if s.realtime else self._age_steps > self._limit
        return fallback if fallen else (force, spacing_error)

    def _watch(self, ahead: NeighbourState) -> None:
        """The gap to the vehicle ahead at this step (its sensed position and speed); the watch starts at the first
        step, and only where the vehicles start apart (not in the paper's relative coordinates, all at one place)."""
        gap = ahead.position - self.position
        if self.safety is None:
            if self.step != self._stages[0].first or not gap > 0.0:
                self._ahead = None  # a formation at zero gap: nothing to watch
                return
            self.safety = SafetyWatch()
        self.safety.see(self.step, gap, self.velocity - ahead.velocity)

    def _hold(self, force: float, disturbance: float, spacing_error: float) -> Outgoing:
        """One period with the force and disturbance held (zero-order hold): the next state."""
        self.position, self.velocity, self.acceleration = self._move(self.position, self.velocity, self.acceleration, force + disturbance)
        self.step += 1
        self.held = (force, disturbance, spacing_error)
        return self._state(self.acceleration, force, disturbance, spacing_error)

    def _state(self, acceleration: float, force: float, disturbance: float, spacing_error: float) -> Outgoing:
        values = (self.position, self.velocity, acceleration, force, disturbance, spacing_error)
        return self.step, self.codec.encode(self.stamp_ns(), self.settings.index, self.step, values, self.link_age, self.fallen)

    def stamp_ns(self) -> int:
        """The time of this vehicle's step on the run's clock: simulated (step * dt) in lockstep, the wall clock in realtime."""
        s = self.settings
        return self.wall_ns() if s.realtime else round(self.step * s.dt * 1e9)

    # ------------------------------------------------------------------ realtime

    def _latest_arrived(self, buffer: dict[int, NeighbourState], now: float) -> NeighbourState | None:
        """The newest state that has arrived over the (delayed) link; older ones are dropped."""
        arrived = [step for step, state in buffer.items() if state.received <= now]
        for step in arrived[:-1]:
            del buffer[step]
        return buffer[arrived[-1]] if arrived else None

    def on_period(self) -> list[Outgoing]:
        """Realtime: one control period with the latest neighbour states that have arrived.

        The period accounting starts with the first step, so that the time the other vehicles take to come up
        is not counted as missed periods.
        """
        s, acc = self.settings, self.accounting
        if not self.started or self.step >= s.num_steps:
            return []
        now = self.monotonic()
        out: list[Outgoing] = []
        if self.step > 0:
            interval = now - self.last_callback  # one period when on time; a missed period makes it two
            periods = max(round(interval / s.dt), 1)
            acc.periods += periods
            acc.missed += periods - 1
            acc.max_interval = max(acc.max_interval, interval)
            # the vehicle moves on while its controller misses periods: the actuator holds the last force
            for _ in range(min(periods - 1, s.num_steps - self.step - 1)):
                out.append(self._hold(*self.held))
        self.last_callback = now
        latest = [self._latest_arrived(buffer, now) for buffer in self.inputs]
        states = [state for state in latest if state is not None]
        if len(states) < len(latest):
            acc.held += self.step > 0
            return out  # nothing (yet) from a neighbour: hold, do not guess
        # age of live data: a neighbour's initial state waits for the run to start, and is not counted
        ages = [now - state.received + s.delay for state in states if state.step > 0]
        self.link_age = max(ages, default=0.0)
        acc.max_age = max(acc.max_age, self.link_age)
        acc.age_sum += sum(ages)
        acc.age_count += len(ages)
        out.append(self._integrate(states, self.latest_force))
        return out
