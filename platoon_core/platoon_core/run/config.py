"""A run's configuration, checked once: :meth:`RunConfig.create` is the one validation of a run.

The command line (:mod:`platoon_core.cli.run_flags`), a recorded config (:meth:`RunConfig.from_message_fields`,
which the supervisor's node parameters are too) all go through it; :meth:`RunConfig.check_runnable` adds what
only a run about to start needs (disk space, readable ``bag:`` sources, the worst case's table).
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from platoon_core import __version__
from platoon_core.common import run_rules
from platoon_core.common.errors import ParameterError
from platoon_core.common.paths import check_name
from platoon_core.common.run_rules import Mode
from platoon_core.graph.streams import DEFAULT_WINDOW, StreamContract
from platoon_core.model.combination import combine
from platoon_core.model.dynamics import DEFAULT_DYNAMICS, DoubleIntegrator, Dynamics
from platoon_core.model.fallback import DEFAULT_AFTER, Fallback
from platoon_core.model.laws import DEFAULT_LAW, Bidirectional, Law
from platoon_core.model.links import PERFECT, LinkPlan
from platoon_core.model.manoeuvres import FLAG as MANOEUVRE
from platoon_core.model.manoeuvres import Roster, parse_roster
from platoon_core.model.params import FloatArray, PlatoonParams
from platoon_core.model.sensors import EXACT, Exact, SensorModel, parse_sensor_noise
from platoon_core.model.topologies import BidirectionalTopology, Topology
from platoon_core.run.simulate import initial_state
from platoon_core.scenarios import BAG, DisturbanceProfile, LeaderProfile, check_recorded, parse_disturbance, parse_leader


def is_paper_model(law: Law, dynamics: Dynamics) -> bool:
    """The paper's law on the paper's double integrator, without actuator limits: the linear system its theory,
    the Gramian worst case and the continuous-time integrator are about."""
    return isinstance(law, Bidirectional) and isinstance(dynamics, DoubleIntegrator) and not dynamics.limited


def check_formation_apart(params: PlatoonParams, leader: LeaderProfile, law: Law) -> None:
    """Refuse ``--on-collision stop`` for a formation that starts with a gap at or below 0 (zero spacing under a
    constant-spacing law: the paper's relative coordinates), where every run would stop at its first step."""
    position, _ = initial_state(params, leader, law)
    gaps = np.concatenate(([leader.state(0.0)[0]], position[:-1])) - position
    if not (gaps > 0).all():
        first = int(np.flatnonzero(gaps <= 0)[0]) + 1
        raise ParameterError(
            "on_collision",
            f"stop needs a formation whose vehicles start apart; vehicle {first} starts {gaps[first - 1]:g} m behind the one ahead "
            "(give --spacing, or a time-headway law)",
        )


def check_manoeuvrable(roster: Roster, disturbance: DisturbanceProfile, topology: Topology) -> None:
    """Refuse what a run whose platoon changes cannot carry over a change: a disturbance computed from the string's
    state, and a topology drawn for fixed vehicles."""
    if disturbance.state_dependent:
        raise ParameterError(MANOEUVRE, f"--disturbance {disturbance.kind} is computed from the string's state, which a manoeuvre changes")
    if topology.kind == "graph":
        raise ParameterError(MANOEUVRE, "--topology graph (or FILE.yaml) names the neighbours of fixed vehicles; give a kind such as pf")
    for stage in roster.stages:
        topology.check(len(stage.order))


@dataclass(frozen=True)
class RunConfig:
    """Everything a run is made of; ``to_message_fields`` is what gets recorded. Build it with :meth:`create`."""

    params: PlatoonParams
    leader: LeaderProfile
    disturbance: DisturbanceProfile
    mode: Mode
    dt: float
    duration: float
    num_steps: int
    seed: int
    run_id: str
    name: str
    window: int = DEFAULT_WINDOW
    delay_ms: float = 0.0
    loss: float = 0.0
    delay_steps: int = 0  # lockstep: the communicated inputs a vehicle uses at step k are those of step k - K
    links: LinkPlan = field(default_factory=LinkPlan)  # which samples each link loses (both modes)
    sensor_noise: SensorModel = field(default_factory=Exact)  # how the radars err
    fallback: Fallback | None = None  # the law a vehicle drives by while its samples are too old
    on_collision: str = "continue"  # or "stop": the run ends (collided) at the first step a gap reaches 0
    law: Law = field(default_factory=Bidirectional)
    dynamics: Dynamics = field(default_factory=DoubleIntegrator)
    topology: Topology = field(default_factory=BidirectionalTopology)
    roster: Roster | None = None  # who is in the platoon at each step, where manoeuvres change it

    @classmethod
    def create(
        cls,
        params: PlatoonParams,
        leader: str = "step:speed=1",
        disturbance: str = "none",
        mode: str = Mode.LOCKSTEP,
        dt: float = 0.05,
        duration: float = 30.0,
        seed: int = 0,
        name: str | None = None,
        run_id: str | None = None,
        num_steps: int | None = None,
        window: int = DEFAULT_WINDOW,
        delay_ms: float = 0.0,
        loss: float = 0.0,
        delay_steps: int = 0,
        link: str | Sequence[str] = PERFECT,
        sensor_noise: str = EXACT,
        fallback: str = "",
        fallback_after: float = DEFAULT_AFTER,
        on_collision: str = "continue",
        law: str = DEFAULT_LAW,
        dynamics: str = DEFAULT_DYNAMICS,
        topology: str | None = None,
        manoeuvres: str | Sequence[str] = (),
    ) -> RunConfig:
        """Check every field; raise :class:`ParameterError` naming the first bad one.

        ``num_steps`` is derived from ``duration`` and ``dt`` unless given (a recorded run says it); ``name``
        defaults to a time stamp and the parameters, ``run_id`` to a fresh one; ``topology`` to the law's default.
        ``manoeuvres``: the ``--manoeuvre`` values, or a recorded run's ";"-joined field.
        """
        run_rules.run_vehicles(params.N)
        checked_mode = run_rules.mode(mode)
        period = run_rules.dt(dt)
        length = run_rules.finite("duration", duration, 0.0, low_open=True)
        steps = (
            run_rules.num_steps(length, period) if num_steps is None else run_rules.integer("num_steps", num_steps, 1, run_rules.MAX_STEPS)
        )
        checked_seed = run_rules.seed(seed)
        run_rules.integer("window", window, 1, run_rules.MAX_WINDOW)
        run_rules.finite("delay_ms", delay_ms, 0.0)
        run_rules.loss(loss)
        checked_delay = run_rules.delay_steps(delay_steps, checked_mode)
        if run_id is None:
            run_id = uuid.uuid4().hex[:12]
        elif not (isinstance(run_id, str) and run_rules.RUN_ID.fullmatch(run_id)):
            raise ParameterError("run_id", f"must be 1 to 64 letters, digits, '-' or '_', got {run_id!r}")
        if name is None:
            name = f"{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}-N{params.N}-hp{params.hp:g}-hd{params.hd:g}"
        profile = parse_disturbance(disturbance, params, period, steps, checked_seed)
        roster = parse_roster(manoeuvres, params.N, period, steps)
        run_rules.memory(roster.size, steps, profile.memory())
        chosen_law, model, wiring = combine(law, dynamics, topology, params.N)
        links = LinkPlan.parse(link)
        links.check({(j, i) for i in range(1, params.N + 1) for j in wiring.neighbours(i, params.N)})
        radars = parse_sensor_noise(sensor_noise)
        degraded = Fallback.parse(fallback, fallback_after, params.N, model)
        if degraded is not None:
            degraded.check(params, wiring, period)
        leader_profile = parse_leader(leader)
        if run_rules.on_collision(on_collision) == "stop":
            check_formation_apart(params, leader_profile, chosen_law)
        if profile.spec.kind == "gramian-worst" and not is_paper_model(chosen_law, model):
            raise ParameterError(
                "disturbance",
                f"gramian-worst is the exact worst case of the paper's law on the double integrator, not of {law} on {dynamics}",
            )
        if roster.changes:
            check_manoeuvrable(roster, profile, wiring)
        return cls(
            params=params,
            leader=leader_profile,
            disturbance=profile,
            mode=checked_mode,
            dt=period,
            duration=length,
            num_steps=steps,
            seed=checked_seed,
            run_id=run_id,
            name=name,
            window=int(window),
            delay_ms=float(delay_ms),
            loss=float(loss),
            delay_steps=checked_delay,
            links=links,
            sensor_noise=radars,
            fallback=degraded,
            on_collision=str(on_collision),
            law=chosen_law,
            dynamics=model,
            topology=wiring,
            roster=roster if roster.changes else None,
        )

    @property
    def vehicles(self) -> int:
        """How many vehicles the run has: N, and one more for each that cuts in or joins."""
        return self.params.N if self.roster is None else self.roster.size

    @property
    def paper_model(self) -> bool:
        """The paper's law on the paper's vehicles (linear: no actuator limits), what its theory is about."""
        return is_paper_model(self.law, self.dynamics)

    def continuous_refusal(self) -> str | None:
        """Why the continuous-time integrator cannot run this (None: it can): it integrates the paper's law on the
        double integrator, over a fixed string."""
        if not self.paper_model:
            return "the continuous-time platoon is the paper's law on the double integrator; use sampled"
        if self.roster is not None:
            return "the continuous-time platoon is a fixed string; a run with --manoeuvre is sampled"
        return None

    def check_runnable(self, out: str | Path | None = None) -> None:
        """What a run about to start needs beyond valid fields: its bag's directory name and disk space under
        ``out``, ``bag:`` sources that can drive it, and the worst case's table (built now, kept)."""
        check_name(self.name)
        if out is not None:
            run_rules.disk(self.vehicles, self.num_steps, out)
        if self.leader.spec.kind == BAG:
            check_recorded("leader", self.leader.spec.source, self.dt, self.num_steps)
        if self.disturbance.spec.kind == BAG:
            check_recorded("disturbance", self.disturbance.spec.source, self.dt, self.num_steps, self.params.N)
        self.disturbance.prepare()

    def to_message_fields(self) -> dict[str, Any]:
        """Field values of platoon_msgs/PlatoonConfig (header excluded)."""
        p = self.params
        return {
            "run_id": self.run_id,
            "software_version": f"platoon {__version__}",
            "num_vehicles": p.N,
            "hp": p.hp,
            "hd": p.hd,
            "r": p.r.tolist(),
            "a": p.a.tolist(),
            "m": p.m.tolist(),
            "spacing": p.spacing.tolist(),
            "mode": str(self.mode),
            "dt": self.dt,
            "duration": self.duration,
            "num_steps": self.num_steps,
            "law": str(self.law.spec),
            "dynamics": str(self.dynamics.spec),
            "topology": str(self.topology.spec),
            "leader": str(self.leader.spec),
            "disturbance": str(self.disturbance.spec),
            "seed": self.seed,
            "window": self.window,
            "delay_ms": self.delay_ms,
            "loss": self.loss,
            "delay_steps": self.delay_steps,
            "link": str(self.links),
            "sensor_noise": str(self.sensor_noise.spec),
            "fallback": "" if self.fallback is None else str(self.fallback),
            "fallback_after": DEFAULT_AFTER if self.fallback is None else self.fallback.after,
            "on_collision": self.on_collision,
            "manoeuvres": "" if self.roster is None else str(self.roster),
        }

    @classmethod
    def from_message_fields(cls, fields: dict[str, Any], name: str = "") -> RunConfig:
        """Rebuild a run from a recorded config (the bag is self-describing), checked as :meth:`create` checks."""
        run_rules.run_vehicles(fields["num_vehicles"])  # before any per-vehicle array is made
        params = PlatoonParams.create(
            int(fields["num_vehicles"]),
            fields["hp"],
            fields["hd"],
            np.asarray(fields["r"]),
            np.asarray(fields["a"]),
            np.asarray(fields["m"]),
            np.asarray(fields["spacing"]),
            warn=False,
        )
        return cls.create(
            params,
            leader=fields["leader"],
            disturbance=fields["disturbance"],
            mode=fields["mode"],
            dt=fields["dt"],
            duration=fields["duration"],
            seed=fields["seed"],
            name=name,
            run_id=fields["run_id"],
            num_steps=fields["num_steps"],
            window=fields["window"],
            delay_ms=fields["delay_ms"],
            loss=fields["loss"],
            delay_steps=fields.get("delay_steps", 0),  # a bag recorded before the field: no delay
            link=fields.get("link") or PERFECT,  # a bag recorded before the field: perfect links
            sensor_noise=fields.get("sensor_noise") or EXACT,  # a bag recorded before the field: exact radars
            fallback=fields.get("fallback") or "",  # a bag recorded before the field: none
            fallback_after=fields.get("fallback_after") or DEFAULT_AFTER,
            on_collision=fields.get("on_collision") or "continue",  # a bag recorded before the field: the run went on
            law=fields.get("law") or DEFAULT_LAW,  # a bag recorded before the field: the paper's law
            dynamics=fields.get("dynamics") or DEFAULT_DYNAMICS,
            topology=fields.get("topology") or None,  # a bag recorded before the field: the law's own
            manoeuvres=fields.get("manoeuvres") or "",  # a bag recorded before the field: none
        )

    @property
    def contract(self) -> StreamContract:
        """Flow-control window, disturbance horizon and history depths of this run's stream topics."""
        return StreamContract(self.vehicles, self.window, realtime_dt=self.dt if self.mode == Mode.REALTIME else None)

    def disturbance_blocks(self) -> list[tuple[int, int]]:
        """The (first, end) blocks of steps whose disturbances the supervisor publishes together (lockstep)."""
        blocks, first, K = [], 0, self.num_steps
        while first < K:
            end = self.contract.disturbance_block(first, K, self.disturbance.state_dependent)
            blocks.append((first, end))
            first = end
        return blocks

    def initial_state(self) -> tuple[FloatArray, FloatArray]:
        return initial_state(self.params, self.leader, self.law)


#: A run of equal forces on one vehicle: vehicle (1-based), first and last step, force.
SEGMENT_DTYPE = np.dtype([("index", "<u4"), ("step", "<u8"), ("last_step", "<u8"), ("force", "<f8")])


def segment_array(forces: FloatArray, first_step: int) -> np.ndarray:
    """Run-length encode a (steps, N) block of forces into SEGMENT_DTYPE records, vehicle by vehicle, in one pass."""
    steps, N = forces.shape
    if steps == 0 or N == 0:
        return np.zeros(0, dtype=SEGMENT_DTYPE)
    begins = np.ones((N, steps), dtype=bool)
    with np.errstate(invalid="ignore"):  # inf - inf: a change, as NaN is
        begins[:, 1:] = (np.diff(forces, axis=0) != 0).T  # a new segment where the force changes
    vehicle, start = np.nonzero(begins)  # row-major: by vehicle, then in time
    end = np.full(start.size, steps - 1)
    same_vehicle = vehicle[1:] == vehicle[:-1]
    end[:-1][same_vehicle] = start[1:][same_vehicle] - 1
    segments = np.empty(start.size, dtype=SEGMENT_DTYPE)
    segments["index"], segments["force"] = vehicle + 1, forces[start, vehicle]
    segments["step"], segments["last_step"] = start + first_step, end + first_step
    return segments


def disturbance_segments(forces: FloatArray, first_step: int) -> list[tuple[int, int, int, float]]:
    """Run-length encode a (steps, N) block of forces into (vehicle, first, last, force) segments."""
    segments = segment_array(forces, first_step)
    return list(zip(segments["index"].tolist(), segments["step"].tolist(), segments["last_step"].tolist(), segments["force"].tolist()))
