"""The supervisor's side of the run protocol, without ROS: which states count, when each input goes out.

The supervisor node is an adapter around :class:`InputScheduler`: it hands over every message on a vehicle's
state topic and records and publishes the messages the scheduler returns (the leader's state and /clock, the
disturbance segments, the poses). ``tests/core/protocol/test_input_scheduler.py`` drives it, and whole platoons of
:class:`~platoon_core.protocol.vehicle_stepper.VehicleStepper` with it, with no DDS in between.

Lockstep flow control: the leader's state of step k goes out once every vehicle has reported step
k - window; a disturbance known in advance goes out in the blocks :meth:`RunConfig.disturbance_blocks` cuts
(the reference bag writer cuts the same ones), a state-dependent one step by step once every vehicle has
reported that step. Realtime: the inputs follow the wall clock, and a late tick catches up every step it missed.
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from platoon_core.common.run_rules import Mode, collision_message
from platoon_core.graph.authentication import UNTAGGED, RunKey
from platoon_core.graph.cdr import DisturbanceCodec, StateCodec, encode_clock, encode_poses
from platoon_core.graph.streams import DEFAULT_WINDOW, is_pose_step
from platoon_core.model.dynamics import DEFAULT_DYNAMICS
from platoon_core.model.fallback import DEFAULT_AFTER
from platoon_core.model.laws import DEFAULT_LAW
from platoon_core.model.params import FloatArray
from platoon_core.run.config import RunConfig, disturbance_segments
from platoon_core.run.simulate import DIVERGENCE_LIMIT, first_collision

#: The supervisor node's parameters and their defaults: the run's recorded config, where to record, how long to wait.
SUPERVISOR_PARAMETERS: dict[str, Any] = {
    "num_vehicles": 1,
    "hp": 0.0,
    "hd": 0.0,
    "r": [1.0],
    "a": [1.0],
    "m": [1.0],
    "spacing": [0.0],
    "law": DEFAULT_LAW,
    "dynamics": DEFAULT_DYNAMICS,
    "topology": "",  # the law's own
    "mode": Mode.LOCKSTEP.value,
    "dt": 0.05,
    "duration": 30.0,
    "num_steps": 600,
    "leader": "step:speed=1",
    "disturbance": "none",
    "seed": 0,
    "run_id": "",
    "window": DEFAULT_WINDOW,
    "delay_ms": 0.0,
    "loss": 0.0,
    "delay_steps": 0,
    "link": "none",
    "sensor_noise": "none",
    "fallback": "",
    "fallback_after": DEFAULT_AFTER,
    "on_collision": "continue",
    "manoeuvres": "",  # the recorded form: ";"-joined
    "bag": "",
    "liveness_timeout": 10.0,
    "startup_timeout": 120.0,
    "foxglove_port": 0,  # > 0: serve the run live to Foxglove on localhost at this port
}


class Channel(enum.Enum):
    """Where a message the scheduler sends goes."""

    CLOCK = "clock"
    LEADER = "leader"
    DISTURBANCE = "disturbance"
    POSES = "poses"


class Send(NamedTuple):
    """A message to record at ``stamp_ns`` and publish: ``vehicle`` is the vehicle of a disturbance, else 0."""

    channel: Channel
    vehicle: int
    stamp_ns: int
    data: bytes


class Receipt(NamedTuple):
    """What a message on a vehicle's state topic (vehicle ``vehicle``'s) is to the run.

    ``stamp_ns`` is the time to log it at: its step's time if it is this run's next state of that vehicle,
    None (when it came) for anything else. ``rejection`` says why it is not used, if it is not. (A named
    tuple, as :class:`Send`: one is made for every state the recorder receives.)
    """

    vehicle: int
    state: tuple[int, int, float, float] | None
    stamp_ns: int | None
    rejection: str | None


@dataclass
class InputScheduler:
    """Leader, disturbances, poses and completion of one run, from the states its vehicles report."""

    config: RunConfig
    key: RunKey
    wall_ns: Callable[[], int] = time.time_ns
    inputs_started: bool = field(init=False, default=False)

    def __post_init__(self) -> None:
        c = self.config
        N, K = c.vehicles, c.num_steps  # every vehicle of the run, those that enter too
        self.realtime = c.mode == Mode.REALTIME
        self.codec = StateCodec(c.run_id, self.key)
        self.disturbance_codec = DisturbanceCodec(c.run_id, self.key)
        self.leader_states = np.array([c.leader.state(k * c.dt) for k in range(K + 1)])
        # a table the disturbances need (the gramian worst case: seconds for N = 30) is built now, before the run,
        # not at the first block, where it would stop the run's callbacks (and the watchdog's clock) mid-run
        c.disturbance.prepare()
        self.blocks = dict(c.disturbance_blocks())  # lockstep: first step -> end (exclusive) of each block
        # where manoeuvres change the platoon: who is in it over each step's inputs, who has a state at each step (from
        # the step a vehicle enters to the step it leaves); how many states make a step complete
        roster = c.roster
        self._members = None if roster is None else roster.members()
        self._present = None if roster is None else roster.recorded()
        self.expected = [N] * (K + 1) if self._present is None else self._present.sum(axis=1).tolist()
        self.expected.append(N + 1)  # after the last step: never complete
        # last step received from each vehicle (a list: read and written for every state), before its first; its last
        self._last_steps = [-1] * N if self._present is None else (self._present.argmax(axis=0) - 1).tolist()
        self._before_first = list(self._last_steps)
        self._final_steps = [K] * N if self._present is None else (K - self._present[::-1].argmax(axis=0)).tolist()
        self.untagged = [0] * N  # states of the run's ID refused for their tag, by vehicle: another host's key?
        self._leader_positions = self.leader_states[:, 0].tolist()  # the divergence check's reference, as Python floats
        self._pose_step = (-1, False)  # the last step asked about, and whether it is a pose step (N states ask in turn)
        self.step_counts = [0] * (K + 2)  # vehicles that reported each step
        self.complete = -1  # every vehicle has reported every step up to this one
        self.next_input = 0  # next step whose leader state is not yet sent
        self.disturbance_until = -1  # last step covered by the disturbances sent
        self.velocity_error: dict[int, FloatArray] = {}  # lockstep: step -> v - v0, for state-dependent disturbances
        self.pose_positions: dict[int, FloatArray] = {}  # lockstep: step -> the vehicles' positions at a pose step
        self.latest_velocity = np.zeros(N)
        self.latest_position = np.full(N, np.nan)  # those outside the platoon: none
        self.latest_position[: c.params.N] = c.initial_state()[0]
        self.last_forces: FloatArray | None = None  # realtime: the disturbance last sent
        self.realtime_origin: float | None = None  # realtime: monotonic time of the leader's step 0
        self.clock_ns = 0  # lockstep: the simulation clock, as last sent on /clock
        self.diverged: str | None = None  # why the run diverged, once it has
        self.collided: str | None = None  # --on-collision stop: where a vehicle reached the one ahead, once one has
        # --on-collision stop: step -> the vehicles' positions, until the step is complete and judged
        self._positions: dict[int, FloatArray] | None = {} if c.on_collision == "stop" else None

    # ------------------------------------------------------------------ states

    @property
    def last_step(self) -> npt.NDArray[np.int64]:
        """The last step received from each vehicle."""
        return np.array(self._last_steps, dtype=np.int64)

    @property
    def final_steps(self) -> list[int]:
        """Each vehicle's last step: the run's, or the step it leaves the platoon at."""
        return self._final_steps

    @property
    def reported(self) -> list[bool]:
        """Whether each vehicle has sent a state of this run (one that enters: from the step it enters at)."""
        return [last > before for last, before in zip(self._last_steps, self._before_first, strict=True)]

    def lagging(self) -> int:
        """The vehicle that holds the run up: the first one in the platoon at the next step that has not reported it."""
        k = self.complete + 1
        for i, last in enumerate(self._last_steps):
            if last < k and (self._present is None or (k < len(self._present) and self._present[k, i])):
                return i + 1
        return int(np.argmin(self._last_steps)) + 1

    def now_ns(self) -> int:
        """The run's clock: simulated time in lockstep (as on /clock), the wall clock in realtime mode."""
        return self.wall_ns() if self.realtime else self.clock_ns

    def receive(self, index: int, data: bytes) -> Receipt:
        """Decode and judge a message on vehicle ``index``'s state topic (nothing changes yet: see :meth:`accept`)."""
        c = self.config
        if not self.codec.belongs(data):
            return Receipt(index, None, None, f"a {len(data)}-byte message that is not a state of run {c.run_id!r}")
        if not self.codec.authentic(data):
            if 1 <= index <= len(self.untagged):
                self.untagged[index - 1] += 1
            return Receipt(index, None, None, f"a state of run {c.run_id!r} {UNTAGGED}")
        state = self.codec.decode(data)
        sender, step, position, velocity = state
        last = self._last_steps[index - 1]
        in_sequence = step == last + 1 and step <= self._final_steps[index - 1]
        stamp = round(step * c.dt * 1e9) if in_sequence else None
        if sender != index or not (math.isfinite(position) and math.isfinite(velocity)):
            return Receipt(index, state, stamp, f"a state claiming vehicle {sender} step {step} (position {position}, velocity {velocity})")
        if not in_sequence and (not self.realtime or step <= last):  # realtime: steps may be skipped, never repeated
            return Receipt(index, state, stamp, f"step {step} of vehicle {index} after step {last} (a duplicate, a replay or out of order)")
        return Receipt(index, state, stamp, None)

    def accept(self, receipt: Receipt) -> list[Send]:
        """Take a state :meth:`receive` found good; what the steps it completes let out."""
        assert receipt.state is not None and receipt.rejection is None, "accept() takes good states only"
        c, i = self.config, receipt.vehicle - 1
        _, step, position, velocity = receipt.state
        self._last_steps[i] = step
        k = min(step, c.num_steps)
        if not abs(position - self._leader_positions[k]) < DIVERGENCE_LIMIT:
            self.diverged = f"states diverged: vehicle {receipt.vehicle} at step {step} has position {position:.3g} m (unstable settings?)"
            return []
        self.latest_velocity[i] = velocity
        self.latest_position[i] = position
        if self._positions is not None:
            row = self._positions.get(k)
            if row is None:
                row = self._positions[k] = self._row()
            row[i] = position
        if not self.realtime:
            if c.disturbance.state_dependent:
                self.velocity_error.setdefault(step, np.zeros(c.params.N))[i] = velocity - self.leader_states[k, 1]
            if self._is_pose_step(k):
                row = self.pose_positions.get(k)
                if row is None:
                    row = self.pose_positions[k] = self._row()
                row[i] = position
        self.step_counts[k] += 1
        expected = self.expected
        if k != self.complete + 1 or self.step_counts[k] < expected[k] or self.collided is not None:
            return []
        before = self.complete
        while self.step_counts[self.complete + 1] >= expected[self.complete + 1]:
            self.complete += 1
            if self._positions is not None and self._collision(self.complete):
                return []
        if self.realtime:
            return []
        return self._completed_poses(before + 1, self.complete) + self.due()

    def _row(self) -> FloatArray:
        """A row of every vehicle's positions at one step, to fill: NaN for those outside the platoon, where it changes."""
        N = self.config.vehicles
        return np.zeros(N) if self._present is None else np.full(N, np.nan)  # zeros: 0.1 µs, full: 0.8

    def _collision(self, k: int) -> bool:
        """--on-collision stop: judge complete step k as the reference engine does (:func:`first_collision`)."""
        assert self._positions is not None
        positions, roster = self._positions.pop(k), self.config.roster
        if roster is None or k == 0:
            vehicle = first_collision(self._leader_positions[k], positions[: self.config.params.N])
        else:  # the platoon as it stood over the step that led to this state
            order = roster.standing(k)
            place = first_collision(self._leader_positions[k], positions[np.asarray(order) - 1])
            vehicle = order[place - 1] if place else 0
        if vehicle and k > 0:
            self.collided = collision_message(k, vehicle, self.config.dt, None if roster is None else roster.ahead_of(vehicle, k))
        return self.collided is not None

    def _is_pose_step(self, k: int) -> bool:
        """:func:`is_pose_step` of step k, worked out once for the N states of that step."""
        if self._pose_step[0] != k:
            self._pose_step = (k, is_pose_step(k, self.config.dt))
        return self._pose_step[1]

    @property
    def all_reported_start(self) -> bool:
        """Every vehicle has sent its step 0 (the inputs may start once the graph is matched too)."""
        return self.step_counts[0] >= self.expected[0]

    @property
    def completed(self) -> bool:
        """Every vehicle and the leader have reached the last step."""
        return self.complete >= self.config.num_steps and self.next_input > self.config.num_steps

    # ------------------------------------------------------------------ inputs

    def start(self) -> list[Send]:
        """The inputs may go out: in lockstep, those the window allows now."""
        self.inputs_started = True
        return [] if self.realtime else self.due()

    def due(self) -> list[Send]:
        """Lockstep flow control: every input the window allows."""
        if not self.inputs_started:
            return []
        c = self.config
        K = c.num_steps
        profile = c.disturbance
        out: list[Send] = []
        while self.next_input <= K and self.next_input <= self.complete + c.window:
            k = self.next_input
            if k < K and k > self.disturbance_until:
                if profile.state_dependent:
                    if k > self.complete:
                        return out  # needs every vehicle's state at step k
                    errors = self.velocity_error.pop(k)
                    out += self._disturbances(k, profile.forces(k, lambda: errors)[None, :])  # noqa: B023 - called right here
                else:
                    out += self._disturbances(k, self._block(k, self.blocks[k]))
            out += self._leader(k)
            self.next_input += 1
        return out

    def _block(self, first: int, end: int) -> FloatArray:
        """The disturbances of steps first..end-1, (steps, vehicles): on vehicles 1..N while they are in the platoon,
        none on any other (as the reference engine applies them, and its bag records them)."""
        forces = np.array([self.config.disturbance.forces(j) for j in range(first, end)])
        if self._members is None:
            return forces
        inside = self._members[first:end]
        block = np.zeros(inside.shape)
        block[:, : forces.shape[1]] = forces
        return np.where(inside, block, 0.0)

    def realtime_due(self, now: float) -> list[Send]:
        """Realtime: the inputs of every step the wall clock (monotonic ``now``) has reached."""
        c = self.config
        if not self.inputs_started:
            return []
        if self.realtime_origin is None:
            self.realtime_origin = now
        due = min(int((now - self.realtime_origin) / c.dt + 1e-6), c.num_steps)
        out: list[Send] = []
        while self.next_input <= due:
            k = self.next_input
            if k < c.num_steps:
                forces = c.disturbance.forces(k, lambda: self.latest_velocity - self.leader_states[k, 1])  # noqa: B023
                if self.last_forces is None or np.any(forces != self.last_forces):
                    out += self._disturbances(k, forces[None, :])
                    self.last_forces = forces
            out += self._leader(k)
            self.next_input += 1
        return out

    def _leader(self, k: int) -> list[Send]:
        """/clock and the leader's state of step k."""
        if not self.realtime:
            self.clock_ns = round(k * self.config.dt * 1e9)
        stamp = self.now_ns()
        position, velocity, acceleration = self.leader_states[k].tolist()
        state = self.codec.encode(stamp, 0, k, (position, velocity, acceleration, 0.0, 0.0, 0.0))
        return [Send(Channel.CLOCK, 0, stamp, encode_clock(stamp)), Send(Channel.LEADER, 0, stamp, state)]

    def _disturbances(self, first: int, forces: FloatArray) -> list[Send]:
        """The (steps, N) block of forces from step ``first`` on, as run-length segments."""
        out = []
        for index, step, last, force in disturbance_segments(forces, first):
            stamp = self.now_ns() if self.realtime else round(step * self.config.dt * 1e9)  # the time of its first step
            out.append(Send(Channel.DISTURBANCE, index, stamp, self.disturbance_codec.encode(stamp, index, step, last, force)))
        self.disturbance_until = first + forces.shape[0] - 1
        return out

    # ------------------------------------------------------------------ poses

    def poses(self, stamp_ns: int, leader_position: float, positions: FloatArray) -> Send:
        """The platoon for viewers (RViz, Foxglove): leader first, x along the lane (REP 103), frame "platoon"."""
        stamps = np.array([stamp_ns], dtype=np.int64)
        data = encode_poses(stamps, np.concatenate(([leader_position], positions))[None, :])[0].tobytes()
        return Send(Channel.POSES, 0, stamp_ns, data)

    def latest_poses(self) -> Send:
        """Realtime: the newest positions, now."""
        return self.poses(self.now_ns(), float(self.leader_states[max(self.next_input - 1, 0), 0]), self.latest_position)

    def _completed_poses(self, first: int, last: int) -> list[Send]:
        """Lockstep: the poses of the steps in [first, last] every vehicle has now reached, on the simulation clock."""
        dt = self.config.dt
        return [
            self.poses(round(k * dt * 1e9), self._leader_positions[k], self.pose_positions.pop(k))
            for k in range(max(first, 0), last + 1)  # mostly one step: plain Python beats building arrays
            if self._is_pose_step(k)
        ]


def another_key(untagged: list[int], reported: list[bool]) -> str | None:
    """Why vehicles never reported, where each of their states was refused for its tag: another host's key."""
    vehicles = [i + 1 for i, (n, seen) in enumerate(zip(untagged, reported, strict=True)) if n and not seen]
    if not vehicles:
        return None
    named = f"vehicle {vehicles[0]}" if len(vehicles) == 1 else f"vehicles {vehicles[0]}..{vehicles[-1]}"
    count = sum(untagged[i - 1] for i in vehicles)
    return f"every state of {named} ({count}) has the tag of another key: give every host of the run the same --run-key"


@dataclass
class StallClock:
    """How long a run may go without moving on: ``startup`` seconds until its inputs go out, ``liveness`` for each step after.

    Start-up ends when the inputs start (every vehicle has sent its step 0 and the supervisor's endpoints are
    matched), not at the step 0s: over a discovery server the supervisor's writers match the vehicles' readers
    later than the vehicles see them (seen with 100 processes: every step 0 in, and 44 disturbance readers
    still unmatched 10 s on), and the run is still starting. The liveness clock starts with the inputs.
    """

    startup: float
    liveness: float
    last_advance: float  # monotonic: when the run last moved on (made at its start)
    progress: tuple[bool, int] = (False, -1)  # (inputs started, every vehicle has reported up to this step)

    def expired(self, inputs_started: bool, complete: int, now: float) -> float | None:
        """The limit that has run out without the run moving on, or None."""
        progress = (inputs_started, complete)
        if progress > self.progress:
            self.progress, self.last_advance = progress, now
        limit = self.liveness if inputs_started else self.startup
        return limit if now - self.last_advance > limit else None


def stall_diagnosis(
    last_steps: npt.NDArray[np.int64],
    limit: float,
    report: tuple[float, dict[str, str]] | None,
    last_advance: float,
    now: float,
    lagging: int | None = None,
) -> str:
    """Who holds a lockstep platoon up, and, from its latest diagnostics, why: dead (silent) or waiting for an input.

    ``report`` is the (monotonic arrival, values) of the lagging vehicle's latest diagnostics, if any came;
    ``last_advance`` is when the slowest vehicle last moved on; ``lagging`` the vehicle that holds it up
    (:meth:`InputScheduler.lagging`), by default the one with the fewest steps.
    """
    lagging = int(np.argmin(last_steps)) + 1 if lagging is None else lagging
    stalled = f"no step after {last_steps[lagging - 1]} for {limit:.0f} s"
    arrival, values = report or (-math.inf, {})
    # it reports once a second: a report since the platoon stopped, and a recent one, is a vehicle alive and stuck
    # on an input; a report from before is no proof (a vehicle stopped just after it still has a fresh-looking one)
    reported_since = arrival > last_advance + 0.5 and now - arrival <= 2.5
    if reported_since and "waiting_for" in values:
        return f"vehicle {lagging} is stalled: {stalled}; it is waiting for {values['waiting_for']}"
    return f"vehicle {lagging} is not alive: {stalled}" + ("" if math.isinf(arrival) else f", nor a report for {now - arrival:.0f} s")
