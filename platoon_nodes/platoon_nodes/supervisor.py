"""Supervisor node: drives the virtual leader and the disturbances, keeps time, watches, records.

In lockstep mode it publishes the leader state and the disturbances of step k
only when every vehicle has reported step k - window (k for disturbances that
depend on the state), so no node runs more than a bounded window ahead; it
ends the run at num_steps, when the states diverge, or when a vehicle stops
reporting, and it always closes the bag with how the run ended.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import sys
import time
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import PoseArray
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from platoon_core.bag import CONFIG_TYPE, DISTURBANCE_TYPE, POSES_TYPE, STATE_TYPE, BagWriter
from platoon_core.cdr import FRAME_ID
from platoon_core.contract import POSES_RATE_HZ
from platoon_core.foxglove_layout import write_layout
from platoon_core.input_scheduler import Channel, InputScheduler, Send, stall_diagnosis
from platoon_core.params import ParameterError
from platoon_core.run import EXIT, RunConfig
from platoon_msgs.msg import Disturbance, PlatoonConfig, VehicleState
from platoon_nodes import diagnostics, topics
from platoon_nodes.foxglove_bridge import FoxgloveBridge
from platoon_nodes.lean import declare, lean_node
from platoon_nodes.process import MATCH_POLL, Stop, spin_until_shutdown
from platoon_nodes.rejections import Rejections

#: What rmw reports for an endpoint whose node's name has not been discovered yet.
UNKNOWN_NODE = ("_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_")
#: How long another supervisor's config may take to arrive before this one yields [s].
CONFIG_WAIT = 3.0


PARAMETERS: dict[str, Any] = {
    "num_vehicles": 1,
    "hp": 0.0,
    "hd": 0.0,
    "r": [1.0],
    "a": [1.0],
    "m": [1.0],
    "spacing": [0.0],
    "mode": "lockstep",
    "dt": 0.05,
    "duration": 30.0,
    "num_steps": 600,
    "leader": "step:speed=1",
    "disturbance": "none",
    "seed": 0,
    "run_id": "",
    "window": 8,
    "delay_ms": 0.0,
    "loss": 0.0,
    "bag": "",
    "liveness_timeout": 10.0,
    "startup_timeout": 120.0,
    "foxglove_port": 0,  # > 0: serve the run live to Foxglove on localhost at this port
}


class Supervisor:
    """Leader, disturbances, /clock, liveness, divergence and the recorder of one run."""

    def __init__(self, namespace: str = topics.DEFAULT_NAMESPACE) -> None:
        self.node = lean_node("supervisor", namespace)
        p = declare(self.node, PARAMETERS)
        self.config = RunConfig.from_message_fields(p)
        self.liveness_timeout = float(p["liveness_timeout"])
        self.startup_timeout = float(p["startup_timeout"])
        c = self.config
        N, K = c.params.N, c.num_steps
        self.realtime = c.mode == "realtime"
        self.contract = c.contract
        states_qos = topics.stream_qos(self.contract.state_depth)
        disturbances_qos = topics.stream_qos(self.contract.disturbance_depth)
        self.bag = BagWriter(p["bag"])
        self.bag.custom.update({"engine": "ros", "run_id": c.run_id, "mode": c.mode, "num_vehicles": str(N), "num_steps": str(K)})
        write_layout(self.bag.directory, N, namespace)

        # in lockstep the live view runs on the simulation clock, as the bag does
        self.bridge = FoxgloveBridge(int(p["foxglove_port"]), sim_time=not self.realtime) if p["foxglove_port"] else None

        def advertise(topic: str, msgtype: str, qos: Any) -> None:
            self.bag.add_topic(topic, msgtype, topics.recorded_qos(qos))
            if self.bridge is not None:
                self.bridge.add_topic(topic, msgtype)

        self.config_topic = topics.config_topic(namespace)
        self.leader_topic = topics.state_topic(0, namespace)
        self.config_pub = self.node.create_publisher(PlatoonConfig, self.config_topic, topics.config_qos())
        # another supervisor's latched config says another platoon shares this namespace and domain
        self.node.create_subscription(PlatoonConfig, self.config_topic, self.on_config, topics.guarded(topics.config_qos()), raw=True)
        self.own_config = b""
        self.own_claim: tuple[int, int, str] = (0, 0, "")
        self.newer_platoons: set[str] = set()  # run IDs of supervisors here that started after this one (they yield)
        self.other_supervisor_since: float | None = None  # when another config writer was first seen, unexplained
        self.leader_pub = self.node.create_publisher(VehicleState, self.leader_topic, states_qos)
        self.clock_pub = self.node.create_publisher(Clock, topics.CLOCK_TOPIC, topics.clock_qos())
        self.disturbance_topics = [topics.disturbance_topic(i, namespace) for i in range(1, N + 1)]
        self.disturbance_pubs = [self.node.create_publisher(Disturbance, t, disturbances_qos) for t in self.disturbance_topics]
        advertise(self.config_topic, CONFIG_TYPE, topics.config_qos())
        advertise(topics.CLOCK_TOPIC, "rosgraph_msgs/msg/Clock", topics.clock_qos())
        advertise(self.leader_topic, STATE_TYPE, states_qos)
        self.state_topics = [topics.state_topic(i, namespace) for i in range(1, N + 1)]
        self.state_subscriptions: list[Any] = []
        for i, topic in enumerate(self.state_topics, start=1):
            advertise(topic, STATE_TYPE, states_qos)
            advertise(self.disturbance_topics[i - 1], DISTURBANCE_TYPE, disturbances_qos)
            self.state_subscriptions.append(
                self.node.create_subscription(VehicleState, topic, self._state_callback(i, topic), topics.guarded(states_qos), raw=True)
            )
        advertise(diagnostics.TOPIC, diagnostics.TYPE, diagnostics.qos())
        # KEEP_ALL: at depth 10 the burst of N = 30 final reports lost some, and a flood of garbage evicts them all
        reports_qos = topics.guarded(diagnostics.qos())
        self.node.create_subscription(diagnostics.DiagnosticArray, diagnostics.TOPIC, self.on_diagnostics, reports_qos, raw=True)
        self.reports: dict[str, tuple[float, dict[str, str]]] = {}  # node name -> (arrival, values) of its latest diagnostics
        self.namespace = namespace
        self.drain_until = math.inf  # after the run ends: wait this long for the vehicles' final diagnostics

        self._reject = Rejections(self.node.get_logger())
        self.scheduler = InputScheduler(c)
        self.status: str | None = None
        self.message = ""
        self.started = time.monotonic()
        self.last_progress = self.started
        self.last_advance = self.started
        self.progress_min = -1
        self.first_step_at: float | None = None  # monotonic time when every vehicle had reported step 1
        self.ended_at = math.inf  # monotonic time the run ended (finish())
        self.parent = os.getppid()
        self.seen_publishers = np.zeros(N, dtype=bool)
        self.poses_topic = topics.poses_topic(namespace)
        self.poses_pub = self.node.create_publisher(PoseArray, self.poses_topic, topics.poses_qos())
        advertise(self.poses_topic, POSES_TYPE, topics.poses_qos())
        # where each of the scheduler's messages goes: (publisher, topic) by channel, a disturbance's by vehicle
        self.outputs: dict[Channel, list[tuple[Any, str]]] = {
            Channel.CLOCK: [(self.clock_pub, topics.CLOCK_TOPIC)],
            Channel.LEADER: [(self.leader_pub, self.leader_topic)],
            Channel.POSES: [(self.poses_pub, self.poses_topic)],
            Channel.DISTURBANCE: [(None, ""), *zip(self.disturbance_pubs, self.disturbance_topics, strict=True)],
        }
        if self.realtime:  # lockstep poses go out as steps complete, at POSES_RATE_HZ of simulated time
            self.node.create_timer(1.0 / POSES_RATE_HZ, self.publish_latest_poses)
        self.node.create_timer(0.5, self.watch)
        self.start_timer = self.node.create_timer(MATCH_POLL, self.start_inputs_when_matched)
        if self.realtime:
            self.node.create_timer(c.dt, self.realtime_tick)

    # ------------------------------------------------------------------ output

    @property
    def inputs_started(self) -> bool:
        return self.scheduler.inputs_started

    @property
    def complete(self) -> int:
        """Every vehicle has reported every step up to this one."""
        return self.scheduler.complete

    def now_ns(self) -> int:
        """The run's clock: simulated time in lockstep (as on /clock), the wall clock in realtime mode."""
        return self.scheduler.now_ns()

    def send(self, messages: list[Send]) -> None:
        """Record and publish the scheduler's messages."""
        for channel, index, stamp_ns, data in messages:
            publisher, topic = self.outputs[channel][index]
            self._send(publisher, topic, data, stamp_ns)

    def _send(self, publisher: Any, topic: str, msg: Any, stamp_ns: int) -> None:
        """Serialize once, record at ``stamp_ns``, publish the same bytes."""
        data = msg if isinstance(msg, bytes) else serialize_message(msg)
        self._record(topic, data, stamp_ns)
        publisher.publish(data)

    def _record(self, topic: str, data: bytes, stamp_ns: int | None = None) -> None:
        """Into the bag (and to a live Foxglove view, if one is open), logged at ``stamp_ns`` or now on the run's clock.

        In lockstep, as ``ros2 bag record --use-sim-time`` would, on the simulation clock: a message is logged at
        the time it stands for (its header stamp), so the bag's log times span the simulated duration.
        """
        stamp = self.now_ns() if stamp_ns is None or self.realtime else stamp_ns
        try:
            self.bag.write(topic, stamp, data)
        except OSError as error:  # the space check in watch() should have stopped the run before this
            self.finish("disk_full", f"the recorder cannot write {self.bag.directory}: {error.strerror}")
            return
        if self.bridge is not None:
            self.bridge.forward(topic, stamp, data)

    def start(self) -> None:
        """Publish the config (latched: for the tools and the record); the inputs wait for discovery."""
        msg = PlatoonConfig(**self.config.to_message_fields())
        started = time.time_ns()
        msg.started.sec, msg.started.nanosec = divmod(started, 1_000_000_000)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.now_ns(), 1_000_000_000)  # the run's start
        msg.header.frame_id = FRAME_ID
        self.own_config = serialize_message(msg)
        self.own_claim = (msg.started.sec, msg.started.nanosec, self.config.run_id)
        self._send(self.config_pub, self.config_topic, self.own_config, self.now_ns())

    def on_config(self, data: bytes) -> None:
        """Another supervisor in this namespace and domain: the platoon that started later is refused.

        Two platoons on one graph would take each other's recorder and leader for their own (a stall, in the end);
        the config's start time orders them, and the run ID breaks a tie, so exactly one of the two goes on.
        """
        if data == self.own_config or not self.own_config or self.status is not None:
            return
        try:
            other = deserialize_message(data, PlatoonConfig)
        except RuntimeError:  # rclpy's RMWError: bytes that are no PlatoonConfig
            return self._reject(f"{len(data)} bytes on {self.config_topic} that are not a PlatoonConfig")
        claim = (other.started.sec, other.started.nanosec, other.run_id)
        if claim == self.own_claim:
            return
        if claim < self.own_claim and not self.inputs_started:
            self.finish("refused", self.refusal(f"another platoon (run {other.run_id!r})"))
        elif claim > self.own_claim:
            self.newer_platoons.add(other.run_id)
            self.node.get_logger().warning(f"another platoon (run {other.run_id!r}) started in {self.namespace}: it is refused")

    def unmatched(self) -> list[str]:
        """The supervisor's endpoints that discovery has not matched with a vehicle yet.

        Leader and disturbances go out only to matched readers, as live data (see VehicleNode.unmatched).
        """
        missing = [
            f"a reader of {pub.topic_name}" for pub in [self.leader_pub, *self.disturbance_pubs] if pub.get_subscription_count() == 0
        ]
        missing += [f"a writer of {sub.topic_name}" for sub in self.state_subscriptions if sub.get_publisher_count() == 0]
        return missing

    def another_platoon_unexplained(self) -> bool:
        """Another supervisor node in this namespace whose config has not (yet) shown that it started later.

        Its latched config normally arrives within a discovery round; a late joiner's history is not always
        delivered (Fast DDS), so the graph is what counts, and the config only says who yields. Without it for
        CONFIG_WAIT seconds, this one yields: the other platoon was there first, or both are refused.
        """
        writers = self.node.get_publishers_info_by_topic(self.config_topic)
        name, namespace = self.node.get_name(), self.node.get_namespace()
        # supervisors, not anyone; a writer whose node is not known yet (ROS names travel on their own topic, later
        # than DDS discovery: 1 in 3 second platoons was missed without this) counts until it is known
        others = sum((w.node_name, w.node_namespace) in ((name, namespace), UNKNOWN_NODE) for w in writers) - 1
        if others <= len(self.newer_platoons):
            self.other_supervisor_since = None
            return False
        now = time.monotonic()
        self.other_supervisor_since = self.other_supervisor_since or now
        if now - self.other_supervisor_since > CONFIG_WAIT:
            self.finish("refused", f"{self.refusal('another platoon')} (its config never reached this one)")
        return True

    def refusal(self, other: str) -> str:
        domain = os.environ.get("ROS_DOMAIN_ID", "0") or "0"
        return (
            f"{other} is running in namespace {self.namespace} on ROS_DOMAIN_ID {domain}; give this one another --namespace or --domain-id"
        )

    def start_inputs_when_matched(self) -> None:
        """The inputs go out once every vehicle of this run has sent its step 0 and every endpoint is matched.

        Matched alone is not enough: another platoon's vehicles in this namespace match every endpoint at once, so a
        second platoon's supervisor started before discovery showed it the other supervisor (2 of 4 tries). Its own
        vehicles' step 0 (this run's ID) comes only once they are up, by when discovery has shown the other one.
        """
        if not self.scheduler.all_reported_start:
            return
        if self.status is None and self.another_platoon_unexplained():
            return
        if self.status is None and not self.unmatched():
            self.start_timer.cancel()
            self.send(self.scheduler.start())

    def publish_latest_poses(self) -> None:
        """Realtime: the newest positions, at POSES_RATE_HZ of the wall clock."""
        if self.status is None:
            self.send([self.scheduler.latest_poses()])

    def realtime_tick(self) -> None:
        """Realtime: leader and disturbances follow the wall clock."""
        if self.status is None:
            self.send(self.scheduler.realtime_due(time.monotonic()))
            self._check_completed()

    # ------------------------------------------------------------------ input

    def _state_callback(self, index: int, topic: str) -> Any:
        def callback(data: bytes) -> None:
            self.on_state(index, topic, data)

        return callback

    def on_state(self, index: int, topic: str, data: bytes) -> None:
        """Record every message on a state topic; act only on this run's well-formed, in-sequence ones."""
        if self.bag.closed:
            return
        receipt = self.scheduler.receive(index, data)
        # an in-sequence state at the time of its step; anything else when it came, on the run's clock
        self._record(topic, data, receipt.stamp_ns)
        if self.status is not None:
            return
        if receipt.rejection is not None:
            return self._reject(f"{receipt.rejection} on {topic}")
        self.send(self.scheduler.accept(receipt))
        if self.scheduler.diverged is not None:
            return self.finish("diverged", self.scheduler.diverged)
        if self.first_step_at is None and self.complete >= 1:
            self.first_step_at = time.monotonic()
        self._check_completed()

    def _check_completed(self) -> None:
        if self.scheduler.completed:
            self.finish("completed", f"all {self.config.params.N} vehicles reached step {self.config.num_steps}", drain=2.0)

    @property
    def rejected(self) -> int:
        """Messages rejected so far."""
        return self._reject.count

    def on_diagnostics(self, data: bytes) -> None:
        """Record vehicle diagnostics of this run; keep each node's latest (the final one ends its drain)."""
        if self.bag.closed:
            return
        try:
            array = deserialize_message(data, diagnostics.DiagnosticArray)
        except RuntimeError:  # rclpy's RMWError: bytes that are no DiagnosticArray
            return self._reject(f"{len(data)} bytes on {diagnostics.TOPIC} that are not a DiagnosticArray")
        if not any(status.hardware_id == self.config.run_id for status in array.status):
            return  # another node's or another run's diagnostics: /diagnostics is shared, and they are not ours to count
        self._record(diagnostics.TOPIC, data, array.header.stamp.sec * 1_000_000_000 + array.header.stamp.nanosec)
        for status in array.status:
            self.reports[status.name] = (time.monotonic(), {kv.key: kv.value for kv in status.values})

    # ------------------------------------------------------------------ watching

    def watch(self) -> None:
        """Liveness, progress and periodic metadata."""
        if self.status is not None:
            return
        # first: a launcher killed outright takes its children with it, and their going is not the cause (seen once
        # under load: a vehicle's publisher was gone before this check, and the run ended "vehicle_lost")
        if self.launcher_gone(wait=0.0):
            return self.finish("launcher_lost", "the process that started the supervisor (spawn_platoon.py) is gone")
        now = time.monotonic()
        slowest = self.complete
        if slowest > self.progress_min:
            self.progress_min = slowest
            self.last_advance = now
        for i, topic in enumerate(self.state_topics):
            alive = self.node.count_publishers(topic) > 0
            if alive:
                self.seen_publishers[i] = True
            elif self.seen_publishers[i] and self.scheduler.last_step[i] < self.config.num_steps:
                return self.finish(
                    "vehicle_lost", f"vehicle {i + 1} is not alive: its publisher is gone (last step {self.scheduler.last_step[i]})"
                )
        limit = self.startup_timeout if slowest < 0 else self.liveness_timeout
        if now - self.last_advance > limit:
            return self.finish("vehicle_lost", self.stall_message(limit, now))
        if self.bag.low_on_space:
            return self.finish(
                "disk_full",
                f"only {self.bag.free_bytes() // 1024} KiB left on the disk of {self.bag.directory}: stopped at step {self.complete}"
                " while the bag can still be finished",
            )
        self.report_progress()
        self.bag.maybe_write_metadata()

    def stall_message(self, limit: float, now: float) -> str:
        """Why the run stopped moving: discovery, or the lagging vehicle (see :func:`stall_diagnosis`)."""
        if not self.inputs_started:
            return f"the run could not start: in {limit:.0f} s discovery did not match {', '.join(self.unmatched())}"
        last_steps = self.scheduler.last_step
        report = self.reports.get(f"{self.namespace}/vehicle_{int(np.argmin(last_steps)) + 1}")
        return stall_diagnosis(last_steps, limit, report, self.last_advance, now)

    def launcher_gone(self, wait: float = 1.0) -> bool:
        """True if the process that started this one has died (it is reparented), polling up to ``wait`` s."""
        deadline = time.monotonic() + wait
        while os.getppid() == self.parent:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)
        return True

    def report_progress(self, final: bool = False) -> None:
        c = self.config
        elapsed = time.monotonic() - self.started
        done = max(self.complete, 0)
        line: dict[str, Any] = {
            "step": done,
            "num_steps": c.num_steps,
            "sim_time": done * c.dt,
            "wall_time": elapsed,
            "steps_per_s": done / elapsed if elapsed > 0 else 0.0,
        }
        if final:
            line.update(status=self.status, message=self.message, messages=self.bag.message_count)
            if self.first_step_at is not None:
                running = self.ended_at - self.first_step_at  # the run, not the wait for its final reports
                line["first_step_monotonic"] = self.first_step_at
                line["running_steps_per_s"] = (done - 1) / running if running > 0 else 0.0
        with contextlib.suppress(BrokenPipeError, ValueError):  # the launcher reading this is gone; the bag tells
            print(json.dumps(line), flush=True)

    def finish(self, status: str, message: str, drain: float = 0.0) -> None:
        """End the run; keep recording diagnostics for up to ``drain`` seconds, then close."""
        if self.status is not None:
            return
        self.status, self.message = status, message
        self.ended_at = time.monotonic()
        self.drain_until = self.ended_at + drain
        if not drain:
            self.close()

    def close(self) -> None:
        if self.bag.closed:
            return
        details = {"message": self.message, "last_steps": str(self.complete), "rejected_messages": str(self.rejected)}
        self.bag.close(self.status or "error", details)
        if self.status == "refused":  # a run that never ran leaves nothing behind
            shutil.rmtree(self.bag.directory, ignore_errors=True)
        if self.bridge is not None:
            self.bridge.close()
        self.report_progress(final=True)

    @property
    def done(self) -> bool:
        """The run has ended and the final diagnostics are in (or did not come in time)."""
        if self.status is None:
            return False
        final_reports = sum(values.get("final") == "True" for _, values in self.reports.values())
        if final_reports < self.config.params.N and time.monotonic() < self.drain_until:
            return False
        self.close()
        return True


def main(argv: list[str] | None = None) -> int:
    args_in = sys.argv if argv is None else argv
    rclpy.init(args=args_in, signal_handler_options=SignalHandlerOptions.NO)
    stop = Stop()  # from here on, Ctrl-C ends the run through close(): the bag always gets its config and status
    supervisor: Supervisor | None = None
    try:
        parser = argparse.ArgumentParser(prog="supervisor", description="Drive, watch and record a platoon run.")
        parser.add_argument("--namespace", default=topics.DEFAULT_NAMESPACE)
        args = parser.parse_args(rclpy.utilities.remove_ros_args(args_in)[1:])
        try:
            supervisor = Supervisor(args.namespace)
        except (ParameterError, FileExistsError) as error:
            print(f"supervisor: error: {error}", file=sys.stderr)
            return 2
        supervisor.start()
        sup = supervisor

        def finish() -> int:
            """How the run ended, and the bag closed, before the DDS entities go."""
            if sup.status is None and sup.launcher_gone():
                sup.finish("launcher_lost", "the process that started the supervisor (spawn_platoon.py) is gone")
            if sup.status is None:
                sup.finish("interrupted", "stopped by a signal")
            sup.close()
            return EXIT.get(sup.status or "error", 1)

        return spin_until_shutdown([sup.node], done=lambda: sup.done, stop=stop, finish=finish)
    finally:
        if supervisor is not None and supervisor.status is None:
            supervisor.finish("error", "the supervisor failed")
        if supervisor is not None:
            supervisor.close()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
