"""Vehicle node: one vehicle of the string, a thin shell around platoon_core's local law.

Lockstep: state k+1 is computed from the neighbours' step-k states and the
step-k disturbance, and from nothing else; messages are buffered by step.
Realtime: a wall-clock timer at 1/dt uses the latest state of each neighbour
(optionally delayed and dropped, seeded, to emulate a V2V link). A period the
timer misses is still integrated, with the last force held as an actuator
would, so that step k stays the k-th period of the wall clock.

Run several vehicles in one process with ``vehicle --indices 1-15``; their
parameters come from ``--ros-args --params-file`` (keyed by node name) or -p.
"""

from __future__ import annotations

import argparse
import math
import random
import sys
import time
from collections import deque
from dataclasses import dataclass

import rclpy
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from platoon_core.cdr import DisturbanceCodec, StateCodec
from platoon_core.contract import StreamContract
from platoon_core.control import LocalGains, hold_step, local_control_force
from platoon_core.params import ParameterError
from platoon_msgs.msg import Disturbance, VehicleState
from platoon_nodes import diagnostics, topics
from platoon_nodes.lean import declare, lean_node
from platoon_nodes.process import MATCH_POLL, Stop, parse_indices, spin_until_shutdown
from platoon_nodes.rejections import Rejections


@dataclass
class Neighbour:
    """Position and velocity a neighbour published for one step."""

    step: int
    position: float
    velocity: float
    received: float = 0.0  # realtime: monotonic time [s] it arrives over the emulated link


#: How long a process whose vehicles are all finished waits for the supervisor to end the run [s].
RUN_END_WAIT = 30.0

PARAMETERS = {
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
    "initial_position": 0.0,
    "initial_velocity": 0.0,
    "dt": 0.05,
    "num_steps": 600,
    "mode": "lockstep",
    "run_id": "",
    "window": 8,
    "delay_ms": 0.0,
    "loss": 0.0,
    "seed": 0,
}


def check_gains(values: dict[str, float]) -> None:
    """Fail fast on gains outside their range (ParameterError names the parameter)."""
    for name in ("r", "a", "m", "dt"):
        if not (math.isfinite(values[name]) and values[name] > 0):
            raise ParameterError(name, f"must be finite and > 0, got {values[name]}")
    for name in ("r_follower", "a_follower"):
        if not (math.isfinite(values[name]) and values[name] >= 0):
            raise ParameterError(name, f"must be finite and >= 0, got {values[name]}")
    for name in ("hp", "hd", "spacing", "spacing_follower", "initial_position", "initial_velocity"):
        if not math.isfinite(values[name]):
            raise ParameterError(name, f"must be finite, got {values[name]}")
    if values["mode"] not in ("lockstep", "realtime"):
        raise ParameterError("mode", f"must be lockstep or realtime, got {values['mode']!r}")
    if not 0 <= values["loss"] < 1:
        raise ParameterError("loss", f"must be in [0, 1), got {values['loss']}")


class VehicleNode:
    """Vehicle ``index`` of ``num_vehicles``; owns its rclpy node."""

    def __init__(self, index: int, namespace: str = topics.DEFAULT_NAMESPACE) -> None:
        self.index = index
        self.node: Node = lean_node(f"vehicle_{index}", namespace)
        p = declare(self.node, PARAMETERS)
        check_gains(p)
        self.num_vehicles = int(p["num_vehicles"])
        if not 1 <= index <= self.num_vehicles:
            raise ParameterError("index", f"must be in 1..num_vehicles = {self.num_vehicles}, got {index}")
        self.is_last = index == self.num_vehicles
        self.gains = LocalGains(
            hp=p["hp"],
            hd=p["hd"],
            r=p["r"],
            a=p["a"],
            m=p["m"],
            spacing=p["spacing"],
            r_follower=0.0 if self.is_last else p["r_follower"],
            a_follower=0.0 if self.is_last else p["a_follower"],
            spacing_follower=0.0 if self.is_last else p["spacing_follower"],
        )
        self.dt = float(p["dt"])
        self.num_steps = int(p["num_steps"])
        self.realtime = p["mode"] == "realtime"
        self.run_id = str(p["run_id"])
        self.delay = float(p["delay_ms"]) / 1000.0
        self.loss = float(p["loss"])
        self.random = random.Random(int(p["seed"]) * 1_000_003 + index)
        self.step = 0
        self.position = float(p["initial_position"])
        self.velocity = float(p["initial_velocity"])
        self.predecessor: dict[int, Neighbour] = {}
        self.follower: dict[int, Neighbour] = {}
        self.disturbances: deque[tuple[int, int, float]] = deque()  # (first, last, force), in order
        self.disturbance_next = 0  # lockstep: the segments received cover every step before this one
        self._reject = Rejections(self.node.get_logger())
        self.latest_force = 0.0
        # realtime accounting: a period is missed when its timer callback did not run in it,
        # held when the callback ran but a neighbour's state had not arrived
        self.periods = 0
        self.missed_periods = 0
        self.held_periods = 0
        self.max_interval = 0.0  # longest time between two control callbacks [s]
        self.max_age = 0.0
        self.age_sum, self.age_count = 0.0, 0
        self.last_callback = 0.0  # monotonic time of the last control callback
        self.held = (0.0, 0.0, 0.0)  # force, disturbance and spacing error of the last control period

        self.contract = StreamContract(self.num_vehicles, int(p["window"]), realtime_dt=self.dt if self.realtime else None)
        qos = topics.stream_qos(self.contract.state_depth)
        reader_qos = topics.guarded(qos)
        self.codec = StateCodec(self.run_id)
        self.disturbance_codec = DisturbanceCodec(self.run_id)
        self.publisher = self.node.create_publisher(VehicleState, topics.state_topic(index, namespace), qos)
        # (what each input waits for: its buffer, and the subscription whose matched writers say if anyone sends it)
        self.inputs = [
            (
                self.predecessor,
                self.node.create_subscription(
                    VehicleState, topics.state_topic(index - 1, namespace), self.on_predecessor, reader_qos, raw=True
                ),
            )
        ]
        if not self.is_last:
            self.inputs.append(
                (
                    self.follower,
                    self.node.create_subscription(
                        VehicleState, topics.state_topic(index + 1, namespace), self.on_follower, reader_qos, raw=True
                    ),
                )
            )
        self.disturbance_subscription = self.node.create_subscription(
            Disturbance,
            topics.disturbance_topic(index, namespace),
            self.on_disturbance,
            topics.guarded(topics.stream_qos(self.contract.disturbance_depth)),
            raw=True,
        )
        self.diagnostics = self.node.create_publisher(diagnostics.DiagnosticArray, diagnostics.TOPIC, diagnostics.qos())
        self.node.create_timer(1.0, self.report)
        self.reported_final = False
        self.started = False
        self.start_timer = self.node.create_timer(MATCH_POLL, self.start_when_matched)
        if self.realtime:
            self.node.create_timer(self.dt, self.on_timer)

    # ------------------------------------------------------------------ input

    @property
    def rejected(self) -> int:
        """Messages rejected so far."""
        return self._reject.count

    def _decode(self, data: bytes, expected_index: int) -> tuple[int, Neighbour] | None:
        """Reject what a lockstep run must never use: foreign runs, wrong senders, non-finite states."""
        if not self.codec.belongs(data):
            self._reject(f"a {len(data)}-byte state that is not of run {self.run_id!r}")
            return None
        index, step, position, velocity = self.codec.decode(data)
        if index != expected_index or not (math.isfinite(position) and math.isfinite(velocity)):
            self._reject(f"a state claiming vehicle {index} step {step} (position {position}, velocity {velocity})")
            return None
        return step, Neighbour(step, position, velocity)

    def _store(self, buffer: dict[int, Neighbour], data: bytes, expected_index: int) -> None:
        decoded = self._decode(data, expected_index)
        if decoded is None:
            return
        step, state = decoded
        if self.realtime:
            # the emulated link loses live states only: the initial formation (step 0) is known before the
            # run starts, and a lost step 0 would leave both neighbours waiting for each other for ever
            if step > 0 and self.loss and self.random.random() < self.loss:
                return
            state.received = time.monotonic() + self.delay  # when it "arrives" over the emulated link
            buffer[step] = state
            return
        if step < self.step or step in buffer or step > self.step + self.contract.state_lead:
            self._reject(f"step {step} from vehicle {expected_index} at step {self.step} (duplicate, stale or too far ahead)")
            return
        buffer[step] = state
        self.advance()

    def on_predecessor(self, data: bytes) -> None:
        self._store(self.predecessor, data, self.index - 1)

    def on_follower(self, data: bytes) -> None:
        self._store(self.follower, data, self.index + 1)

    def on_disturbance(self, data: bytes) -> None:
        if not self.disturbance_codec.belongs(data):
            self._reject(f"a {len(data)}-byte message on the disturbance topic that is not a disturbance of run {self.run_id!r}")
            return
        index, first, last, force = self.disturbance_codec.decode(data)
        if index != self.index or not math.isfinite(force) or last < first:
            self._reject(f"a disturbance for vehicle {index} steps {first}..{last} (force {force})")
            return
        if not self.realtime:
            # lockstep segments come in order and cover every step once; any other is not of this run
            if first != self.disturbance_next or last >= self.num_steps:
                limit = f"starting at step {self.disturbance_next} and ending before step {self.num_steps}"
                self._reject(f"a disturbance for steps {first}..{last}: segments are contiguous, {limit}")
                return
            self.disturbance_next = last + 1
            self.disturbances.append((first, last, force))
        self.latest_force = force
        if not self.realtime:
            self.advance()

    # ------------------------------------------------------------------ stepping

    def unmatched(self) -> list[str]:
        """The endpoints of this vehicle that discovery has not matched yet.

        Its state has readers in the recorder and in each neighbour; each input has a writer. Until all are
        matched the vehicle publishes nothing, so that its step 0 and its neighbours' reach matched readers
        as live data rather than as the history a late-joining reader is sent (which Fast DDS occasionally
        fails to deliver: a run that waited for ever at its first step).
        """
        readers = 1 + (self.index > 1) + (not self.is_last)  # the recorder, vehicle i - 1, vehicle i + 1
        missing = []
        if self.publisher.get_subscription_count() < readers:
            missing.append(f"{readers - self.publisher.get_subscription_count()} reader(s) of {self.publisher.topic_name}")
        subscriptions = [subscription for _, subscription in self.inputs] + [self.disturbance_subscription]
        missing += [f"a writer of {sub.topic_name}" for sub in subscriptions if sub.get_publisher_count() == 0]
        return missing

    def start_when_matched(self) -> None:
        if not self.unmatched():
            self.start_timer.cancel()
            self.start()

    def start(self) -> None:
        """Publish the initial state (step 0)."""
        self.started = True
        self.publish(0.0, 0.0, 0.0, 0.0)
        if not self.realtime:
            self.advance()  # inputs that came while discovery was still matching

    def publish(self, acceleration: float, force: float, disturbance: float, spacing_error: float) -> None:
        values = (self.position, self.velocity, acceleration, force, disturbance, spacing_error)
        if self.step == self.num_steps:
            self.report()  # the final report goes out before the final state, which ends the run
        self.publisher.publish(self.codec.encode(self.stamp_ns(), self.index, self.step, values))

    def stamp_ns(self) -> int:
        """The time of this vehicle's step on the run's clock: simulated (step * dt) in lockstep, the wall clock in realtime."""
        return time.time_ns() if self.realtime else round(self.step * self.dt * 1e9)

    def report(self) -> None:
        """Publish this vehicle's diagnostics (once a second, and once more at the last step)."""
        if self.reported_final:
            return
        final = self.step >= self.num_steps
        self.reported_final = final
        values: dict[str, object] = {"step": self.step, "num_steps": self.num_steps, "rejected": self.rejected, "final": final}
        problems = self.rejected > 0
        text = f"step {self.step}/{self.num_steps}, {self.rejected} messages rejected"
        if not self.realtime and not final:
            values["waiting_for"] = self.waiting_for()
        if self.realtime:
            values.update(
                periods=self.periods,
                missed_periods=self.missed_periods,
                held_periods=self.held_periods,
                max_interval_ms=round(self.max_interval * 1e3, 3),
                max_neighbour_age_ms=round(self.max_age * 1e3, 3),
                mean_neighbour_age_ms=round(self.age_sum / max(self.age_count, 1) * 1e3, 3),
            )
            problems = problems or self.missed_periods > 0
            text += f", {self.missed_periods} of {self.periods} control periods missed"
        sec, nanosec = divmod(self.stamp_ns(), 1_000_000_000)
        stamp = Time(sec=sec, nanosec=nanosec)
        self.diagnostics.publish(diagnostics.status_array(self.node.get_fully_qualified_name(), self.run_id, text, values, problems, stamp))

    def waiting_for(self) -> str:
        """Lockstep: the inputs of the next step that have not arrived, and whether anyone is matched to send them.

        The supervisor names a stalled vehicle; this says why, from that vehicle's side.
        """
        if not self.started:
            return "discovery to match " + ", ".join(self.unmatched())
        k = self.step
        missing = [(subscription, f"{subscription.topic_name} step {k}") for buffer, subscription in self.inputs if k not in buffer]
        if self._disturbance_at(k) is None:
            missing.append((self.disturbance_subscription, f"{self.disturbance_subscription.topic_name} step {k}"))
        unmatched = " (no publisher matched)"
        return ", ".join(what + ("" if sub.get_publisher_count() else unmatched) for sub, what in missing) or "nothing"

    def _disturbance_at(self, step: int) -> float | None:
        while self.disturbances and self.disturbances[0][1] < step:
            self.disturbances.popleft()
        if self.disturbances and self.disturbances[0][0] <= step:
            return self.disturbances[0][2]
        return None

    def _integrate(self, predecessor: Neighbour, follower: Neighbour | None, disturbance: float) -> None:
        force, spacing_error = local_control_force(
            self.gains,
            self.position,
            self.velocity,
            predecessor.position,
            predecessor.velocity,
            None if follower is None else follower.position,
            None if follower is None else follower.velocity,
        )
        self._hold(force, disturbance, spacing_error)

    def _hold(self, force: float, disturbance: float, spacing_error: float) -> None:
        """One period with the force and disturbance held (zero-order hold), then publish the state."""
        acceleration = (force + disturbance) / self.gains.m
        self.position, self.velocity = hold_step(self.position, self.velocity, acceleration, self.dt)
        self.step += 1
        self.held = (force, disturbance, spacing_error)
        self.publish(acceleration, force, disturbance, spacing_error)

    def advance(self) -> None:
        """Lockstep: compute every step whose inputs are all here."""
        while self.started and self.step < self.num_steps:
            k = self.step
            predecessor = self.predecessor.get(k)
            follower = None if self.is_last else self.follower.get(k)
            disturbance = self._disturbance_at(k)
            if predecessor is None or disturbance is None or (follower is None and not self.is_last):
                return
            del self.predecessor[k]
            if follower is not None:
                del self.follower[k]
            self._integrate(predecessor, follower, disturbance)

    @property
    def finished(self) -> bool:
        """The last step and the final diagnostics are published."""
        return self.step >= self.num_steps and self.reported_final

    def flush(self, timeout: float = 5.0) -> None:
        """Wait until every reliable reader has acknowledged what this vehicle published.

        A process whose vehicles are all finished exits by itself (a host that
        runs only vehicles ends with its run); waiting for the acknowledgements
        keeps the last states from dying with their writer.
        """
        for publisher in (self.publisher, self.diagnostics):
            publisher.wait_for_all_acked(Duration(seconds=timeout))

    @staticmethod
    def _latest_arrived(buffer: dict[int, Neighbour], now: float) -> Neighbour | None:
        """The newest state that has arrived over the (delayed) link; older ones are dropped."""
        arrived = [step for step, state in buffer.items() if state.received <= now]
        for step in arrived[:-1]:
            del buffer[step]
        return buffer[arrived[-1]] if arrived else None

    def on_timer(self) -> None:
        """Realtime: one control period with the latest neighbour states that have arrived.

        The period accounting starts with the first step, so that the time the
        other vehicles take to come up is not counted as missed periods.
        """
        if not self.started or self.step >= self.num_steps:
            return
        now = time.monotonic()
        if self.step > 0:
            interval = now - self.last_callback  # one period when on time; a missed period makes it two
            periods = max(round(interval / self.dt), 1)
            self.periods += periods
            self.missed_periods += periods - 1
            self.max_interval = max(self.max_interval, interval)
            # the vehicle moves on while its controller misses periods: the actuator holds the last force
            for _ in range(min(periods - 1, self.num_steps - self.step - 1)):
                self._hold(*self.held)
        self.last_callback = now
        predecessor = self._latest_arrived(self.predecessor, now)
        follower = None if self.is_last else self._latest_arrived(self.follower, now)
        if predecessor is None or (follower is None and not self.is_last):
            self.held_periods += self.step > 0
            return  # nothing (yet) from a neighbour: hold, do not guess
        # age of live data: a neighbour's initial state waits for the run to start, and is not counted
        ages = [now - state.received + self.delay for state in (predecessor, follower) if state is not None and state.step > 0]
        self.max_age = max(self.max_age, *ages, 0.0)
        self.age_sum += sum(ages)
        self.age_count += len(ages)
        self._integrate(predecessor, follower, self.latest_force)


def main(argv: list[str] | None = None) -> int:
    args_in = sys.argv if argv is None else argv
    rclpy.init(args=args_in, signal_handler_options=SignalHandlerOptions.NO)
    stop = Stop()
    try:
        parser = argparse.ArgumentParser(prog="vehicle", description="Run one or several platoon vehicle nodes.")
        group = parser.add_mutually_exclusive_group(required=True)
        group.add_argument("--index", type=int, help="vehicle index (1..N)")
        group.add_argument("--indices", type=str, help="range A-B of vehicles to host in this process")
        parser.add_argument("--namespace", default=topics.DEFAULT_NAMESPACE)
        args = parser.parse_args(rclpy.utilities.remove_ros_args(args_in)[1:])
        indices = [args.index] if args.index is not None else parse_indices(args.indices)
        try:
            vehicles = [VehicleNode(i, args.namespace) for i in indices]
        except ParameterError as error:
            print(f"vehicle: error: {error}", file=sys.stderr)
            return 2

        def flush_all() -> None:
            for vehicle in vehicles:
                vehicle.flush()
            # Acknowledged is not yet read: a reader may drop what it has not taken from a writer that goes
            # away. Stay until the run's supervisor is gone (its config publisher), or RUN_END_WAIT seconds.
            config = topics.config_topic(args.namespace)
            deadline = time.monotonic() + RUN_END_WAIT
            while vehicles[0].node.count_publishers(config) > 0 and time.monotonic() < deadline:
                time.sleep(0.1)

        return spin_until_shutdown([v.node for v in vehicles], done=lambda: all(v.finished for v in vehicles), drain=flush_all, stop=stop)
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
