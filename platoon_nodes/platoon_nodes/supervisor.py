"""Supervisor node: an rclpy adapter that drives, watches and records one run.

The protocol is platoon_core's :class:`~platoon_core.protocol.input_scheduler.InputScheduler` (which states count, when
the leader's state and the disturbances go out); the bag and the live view are the :class:`Recorder`'s, the
liveness checks the :class:`Watchdog`'s, and another platoon in the namespace the :class:`Rivals`'. This node
wires them to the graph: it ends the run at num_steps, when the states diverge, or when a vehicle stops
reporting, and it always closes the bag with how the run ended.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import shutil
import sys
import time
from typing import Any

from rclpy.serialization import deserialize_message, serialize_message

from platoon_core.common.run_rules import Mode, Status
from platoon_core.graph.authentication import TAG_SIZE
from platoon_core.graph.cdr import FRAME_ID
from platoon_core.graph.contract import bag_topics
from platoon_core.graph.streams import POSES_RATE_HZ
from platoon_core.protocol.input_scheduler import SUPERVISOR_PARAMETERS, InputScheduler, Send
from platoon_core.protocol.progress import ProgressMeter
from platoon_core.run.config import RunConfig
from platoon_msgs.msg import PlatoonConfig
from platoon_nodes import diagnostics, environment, topics
from platoon_nodes.lean import declare, lean_node
from platoon_nodes.process import MATCH_POLL, Hosted, poll_until, run_node_process
from platoon_nodes.recorder import Recorder
from platoon_nodes.rejections import Rejections
from platoon_nodes.rivals import Rivals
from platoon_nodes.supervisor_endpoints import SupervisorEndpoints
from platoon_nodes.watchdog import CHECK_PERIOD, Watchdog


class Supervisor:
    """Leader, disturbances, /clock, liveness, divergence and the recorder of one run."""

    def __init__(self, namespace: str = topics.DEFAULT_NAMESPACE) -> None:
        self.node = lean_node("supervisor", namespace)
        p = declare(self.node, SUPERVISOR_PARAMETERS)
        self.config = c = RunConfig.from_message_fields(p)
        N, K = c.params.N, c.num_steps
        self.realtime = c.mode == Mode.REALTIME
        self.key = environment.run_key(os.environ)
        self.scheduler = InputScheduler(c, self.key)
        custom = {"engine": "ros", "run_id": c.run_id, "mode": str(c.mode), "num_vehicles": str(N), "num_steps": str(K)}
        # another supervisor's latched config says another platoon shares this namespace and domain
        self.rivals = Rivals(self.node, topics.config_topic(namespace))
        self.endpoints = SupervisorEndpoints(self.node, c, namespace, self.on_config, self.on_state, self.on_diagnostics)
        self.recorder = Recorder(
            p["bag"], custom, bag_topics(c.contract, namespace), (c.vehicles, namespace), int(p["foxglove_port"]), not self.realtime
        )
        self.bag = self.recorder.bag
        self._reject = Rejections(self.node.get_logger())
        self.status: Status | None = None
        self.message = ""
        self.progress = ProgressMeter(K, c.dt)
        self.drain_until = math.inf  # after the run ends: wait this long for the vehicles' final diagnostics
        self.reports = diagnostics.Reports(c.run_id, self.key)
        self.watchdog = Watchdog(
            self.node,
            self.scheduler,
            self.endpoints.state_topics,
            self.reports,
            self.endpoints.unmatched,
            float(p["startup_timeout"]),
            float(p["liveness_timeout"]),
        )
        self.node.create_timer(CHECK_PERIOD, self.watch)
        poll_until(self.node, self.start_inputs_when_matched, longest=MATCH_POLL)  # one process: no back-off
        if self.realtime:  # lockstep poses go out as steps complete, at POSES_RATE_HZ of simulated time
            self.node.create_timer(1.0 / POSES_RATE_HZ, self.publish_latest_poses)
            self.node.create_timer(c.dt, self.realtime_tick)

    # ------------------------------------------------------------------ output

    @property
    def complete(self) -> int:
        """Every vehicle has reported every step up to this one."""
        return self.scheduler.complete

    def send(self, messages: list[Send]) -> None:
        """Record and publish the scheduler's messages."""
        for channel, vehicle, stamp_ns, data in messages:
            publisher, topic = self.endpoints.outputs[channel, vehicle]
            self._send(publisher, topic, data, stamp_ns)

    def _send(self, publisher: Any, topic: str, data: bytes, stamp_ns: int) -> None:
        """Record at ``stamp_ns``, publish the same bytes."""
        self._record(topic, data, stamp_ns)
        publisher.publish(data)

    def _record(self, topic: str, data: bytes, stamp_ns: int | None = None) -> None:
        """Into the bag (and to a live Foxglove view, if one is open), logged at ``stamp_ns`` or now on the run's clock.

        In lockstep, as ``ros2 bag record --use-sim-time`` would, on the simulation clock: a message is logged at
        the time it stands for (its header stamp), so the bag's log times span the simulated duration.
        """
        stamp = self.scheduler.now_ns() if stamp_ns is None or self.realtime else stamp_ns
        self._recorded(self.recorder.write(topic, stamp, data))

    def _quarantine(self, topic: str, data: bytes, reason: str, counted: bool = True) -> None:
        """Keep a refused message in the bag's quarantine, logged now on the run's clock; ``counted``: a rejection."""
        self._recorded(self.recorder.quarantine(topic, self.scheduler.now_ns(), data, reason))
        if counted and self.status is None:
            self._reject(f"{reason} on {topic}")

    def _recorded(self, failure: str | None) -> None:
        if failure is not None:  # the space check in watch() should have stopped the run before this
            self.finish(Status.DISK_FULL, failure)

    def start(self) -> None:
        """Publish the config (latched: for the tools and the record); the inputs wait for discovery."""
        msg = PlatoonConfig(**self.config.to_message_fields())
        msg.started.sec, msg.started.nanosec = divmod(time.time_ns(), 1_000_000_000)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.scheduler.now_ns(), 1_000_000_000)  # the run's start
        msg.header.frame_id = FRAME_ID
        data = self.key.sign(serialize_message(msg)[:-TAG_SIZE])  # the tag is the message's last field
        self.rivals.claim(data, (msg.started.sec, msg.started.nanosec, self.config.run_id))
        self._send(self.endpoints.config_pub, self.endpoints.config_topic, data, self.scheduler.now_ns())

    def on_config(self, data: bytes) -> None:
        """Another supervisor in this namespace and domain: the platoon that started later is refused."""
        if data == self.rivals.own_config or self.recorder.closed:
            return
        topic = self.endpoints.config_topic
        try:
            refusal = None if self.status is not None else self.rivals.on_config(data, self.scheduler.inputs_started)
        except RuntimeError:  # rclpy's RMWError: bytes that are no PlatoonConfig
            return self._quarantine(topic, data, f"{len(data)} bytes that are not a PlatoonConfig")
        # another platoon's, or a forgery: not this run's either way (another platoon's is not counted as refused)
        self._quarantine(topic, data, "a config that is not this run's", counted=False)
        if refusal is not None:
            self.finish(Status.REFUSED, refusal)

    def start_inputs_when_matched(self) -> bool:
        """The inputs go out once every vehicle of this run has sent its step 0 and every endpoint is matched; whether they went.

        Matched alone is not enough: another platoon's vehicles in this namespace match every endpoint at once, so a
        second platoon's supervisor could start before discovery has shown it the other supervisor. Its own
        vehicles' step 0 (this run's ID) comes only once they are up, by when discovery has shown the other one.
        """
        if not self.scheduler.all_reported_start or self.status is not None:
            return False
        rival, refusal = self.rivals.unexplained()
        if refusal is not None:
            self.finish(Status.REFUSED, refusal)
        if rival or self.endpoints.unmatched():
            return False
        self.send(self.scheduler.start())
        return True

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

    def on_state(self, index: int, topic: str, data: bytes) -> None:
        """Record every message on a state topic; act only on this run's well-formed, in-sequence ones."""
        if self.recorder.closed:
            return
        receipt = self.scheduler.receive(index, data)
        if receipt.rejection is not None:
            return self._quarantine(topic, data, receipt.rejection)
        # an in-sequence state at the time of its step; a realtime state after a gap when it came, on the run's clock
        self._record(topic, data, receipt.stamp_ns)
        if self.status is not None:
            return
        self.send(self.scheduler.accept(receipt))
        if self.scheduler.diverged is not None:
            return self.finish(Status.DIVERGED, self.scheduler.diverged)
        if self.scheduler.collided is not None:
            return self.finish(Status.COLLIDED, self.scheduler.collided)
        self.progress.reached(self.complete)
        self._check_completed()

    def _check_completed(self) -> None:
        if self.scheduler.completed:
            self.finish(Status.COMPLETED, completion_message(self.config), drain=2.0)

    def on_diagnostics(self, data: bytes) -> None:
        """Record vehicle diagnostics of this run; keep each node's latest (the final one ends its drain)."""
        if self.recorder.closed:
            return
        try:
            array = deserialize_message(data, diagnostics.DiagnosticArray)
        except RuntimeError:  # rclpy's RMWError: bytes that are no DiagnosticArray
            return self._quarantine(diagnostics.TOPIC, data, f"{len(data)} bytes that are not a DiagnosticArray")
        refusal = self.reports.take(array)
        if refusal is None:
            self._record(diagnostics.TOPIC, data, array.header.stamp.sec * 1_000_000_000 + array.header.stamp.nanosec)
        else:  # another node's or run's diagnostics are not refused, only not the run's to record
            self._quarantine(diagnostics.TOPIC, data, refusal, counted=refusal != diagnostics.NOT_OURS)

    # ------------------------------------------------------------------ watching

    def watch(self) -> None:
        """Liveness, disk space, progress and periodic metadata."""
        if self.status is not None:
            return
        ended = self.watchdog.check()
        if ended is not None:
            return self.finish(*ended)
        if self.bag.low_on_space:
            return self.finish(
                Status.DISK_FULL,
                f"only {self.bag.free_bytes() // 1024} KiB left on the disk of {self.bag.directory}: stopped at step {self.complete}"
                " while the bag can still be finished",
            )
        self.report_progress()
        self.bag.maybe_write_metadata()

    def report_progress(self, final: bool = False) -> None:
        """A progress line for the launcher (see platoon_core.protocol.progress)."""
        ending = {"status": self.status, "message": self.message, "messages": self.bag.message_count} if final else None
        with contextlib.suppress(BrokenPipeError, ValueError):  # the launcher reading this is gone; the bag tells
            print(self.progress.line(self.complete, ending), flush=True)

    def finish(self, status: Status, message: str, drain: float = 0.0) -> None:
        """End the run; keep recording diagnostics for up to ``drain`` seconds, then close."""
        if self.status is not None:
            return
        self.status, self.message = status, message
        self.drain_until = self.progress.end() + drain
        if not drain:
            self.close()

    def close(self) -> None:
        if self.bag.closed:
            return
        details = {"message": self.message, "last_steps": str(self.complete), "rejected_messages": str(self._reject.count)}
        details["quarantined_messages"] = str(self.recorder.quarantined)
        self.recorder.close(self.status or Status.ERROR, details)
        if self.status == Status.REFUSED:  # a run that never ran leaves nothing behind
            shutil.rmtree(self.bag.directory, ignore_errors=True)
        self.report_progress(final=True)

    @property
    def done(self) -> bool:
        """The run has ended and the final diagnostics are in (or did not come in time)."""
        if self.status is None:
            return False
        if self.reports.finals < self.config.vehicles and time.monotonic() < self.drain_until:
            return False
        self.close()
        return True


def completion_message(config: RunConfig) -> str:
    """How a completed run says so: every vehicle reached the last step, or, where the platoon changed, its own."""
    K, roster = config.num_steps, config.roster
    if roster is None:
        return f"all {config.params.N} vehicles reached step {K}"
    return f"all {roster.size} vehicles reached their last step: step {K} for the {len(roster.stages[-1].order)} in the platoon at the end"


def host_supervisor(args: argparse.Namespace) -> Hosted:
    """The supervisor node, and how its run ends: the bag always gets its config and its status."""
    supervisor = Supervisor(args.namespace)

    def finish() -> int:
        """How the run ended, and the bag closed, before the DDS entities go."""
        if supervisor.status is None and supervisor.watchdog.launcher_gone():
            supervisor.finish(Status.LAUNCHER_LOST, "the process that started the supervisor (spawn_platoon.py) is gone")
        if supervisor.status is None:
            supervisor.finish(Status.INTERRUPTED, "stopped by a signal")
        supervisor.close()
        return (supervisor.status or Status.ERROR).exit_code

    def cleanup() -> None:
        if supervisor.status is None:
            supervisor.finish(Status.ERROR, "the supervisor failed")
        supervisor.close()

    return Hosted([supervisor.node], done=lambda: supervisor.done, start=supervisor.start, finish=finish, cleanup=cleanup)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="supervisor", description="Drive, watch and record a platoon run.")
    parser.add_argument("--namespace", default=topics.DEFAULT_NAMESPACE)
    return run_node_process("supervisor", parser, host_supervisor, argv)


if __name__ == "__main__":
    sys.exit(main())
