"""Vehicle node: one vehicle of the string, an rclpy adapter around platoon_core's VehicleStepper.

The stepper owns the protocol (what is accepted, when a step is computed, what is published); this node
subscribes to the neighbours' states and its disturbance, hands the bytes over, publishes the states it gets
back, waits for discovery before the first one and reports its diagnostics once a second.

Run several vehicles in one process with ``vehicle --indices 1-15``; their
parameters come from ``--ros-args --params-file`` (keyed by node name) or -p.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node

from platoon_core.protocol.vehicle_stepper import DISTURBANCE, STATE, VEHICLE_PARAMETERS, Input, Outgoing, VehicleSettings, VehicleStepper
from platoon_msgs.msg import Disturbance, PlatoonConfig, VehicleState
from platoon_nodes import diagnostics, environment, topics
from platoon_nodes.control_loop import ControlLoop
from platoon_nodes.lean import declare, lean_node
from platoon_nodes.process import (
    DEFAULT_THREAD_PRIORITY,
    Hosted,
    check_thread_priority,
    parse_indices,
    poll_until,
    run_node_process,
)
from platoon_nodes.rejections import Rejections

#: How long a process whose vehicles are all finished waits for the supervisor to end the run [s].
RUN_END_WAIT = 30.0
#: How long a process whose vehicles have all left the platoon stays once the supervisor has their last states, for
#: their final diagnostics (published just before) to be taken too [s].
LEAVE_GRACE = 1.0


class VehicleNode:
    """Vehicle ``index`` of ``num_vehicles``; owns its rclpy node."""

    def __init__(self, index: int, namespace: str = topics.DEFAULT_NAMESPACE) -> None:
        self.index = index
        self.node: Node = lean_node(f"vehicle_{index}", namespace)
        self.settings = settings = VehicleSettings.from_parameters(index, declare(self.node, VEHICLE_PARAMETERS))
        self._reject = Rejections(self.node.get_logger())
        self.stepper = VehicleStepper(settings, environment.run_key(os.environ), self._reject)
        contract = self.stepper.contract
        qos = topics.stream_qos(contract.state_depth)
        self.publisher = self.node.create_publisher(VehicleState, topics.state_topic(index, namespace), qos)
        # each input and the subscription whose matched writers say if anyone sends it
        # the topology's: a subscription to the state of each vehicle its law reads, the leader's included
        inputs: list[tuple[Input, Any, str, Callable[[bytes], list[Outgoing]], Any]] = [
            (Input(STATE, j), VehicleState, topics.state_topic(j, namespace), self.stepper.feeds[slot], qos)
            for slot, j in enumerate(settings.neighbours)
        ]
        disturbance_qos = topics.stream_qos(contract.disturbance_depth)
        disturbance = (Input(DISTURBANCE, index), Disturbance, topics.disturbance_topic(index, namespace), self.stepper.on_disturbance)
        inputs.append((*disturbance, disturbance_qos))
        # The stepper is fed on the executor thread and, in realtime mode, stepped on the control loop's. The
        # lock covers a call and the publication of what it returns, so that states go out in the stepper's order
        # (reentrant: the final state's publication makes the final report).
        self.lock = threading.RLock()
        self.subscriptions = {what: self._subscribe(*how) for what, *how in inputs}
        self.diagnostics = self.node.create_publisher(diagnostics.DiagnosticArray, diagnostics.TOPIC, diagnostics.qos())
        self.node.create_timer(1.0, self.report)
        self.reported_final = False
        self.reports_sent = 0
        self.control_loop: ControlLoop | None = None  # realtime: the loop that runs this vehicle's periods (main sets it)
        poll_until(self.node, self.start_when_matched)

    def _subscribe(self, msg_class: Any, topic: str, feed: Callable[[bytes], list[Outgoing]], qos: Any) -> Any:
        """A raw, KEEP_ALL (topics.guarded) subscription whose bytes go to ``feed``; what it returns is published."""

        def receive(data: bytes) -> None:
            with self.lock:
                self.send(feed(data))

        return self.node.create_subscription(msg_class, topic, receive, topics.guarded(qos), raw=True)

    def on_period(self) -> None:
        """Realtime: one control period (on the control loop's thread)."""
        with self.lock:
            self.send(self.stepper.on_period())

    def send(self, states: list[Outgoing]) -> None:
        """Publish the stepper's states; the final report goes out before the final state, which ends the run."""
        for step, data in states:
            if step == self.stepper.last_step:  # the run's last, or the step it leaves the platoon at
                self.report()
            self.publisher.publish(data)

    @property
    def rejected(self) -> int:
        """Messages rejected so far."""
        return self._reject.count

    def unmatched(self) -> list[str]:
        """The endpoints of this vehicle that discovery has not matched yet.

        Its state has readers in the recorder and in each vehicle that reads it (the topology's); each input has a
        writer. Until all are matched the vehicle publishes nothing, so that its step 0 and its neighbours' reach
        matched readers as live data rather than as the history a late-joining reader is sent, which Fast DDS does
        not always deliver (RELIABILITY.md): a lockstep run would wait for ever at its first step.
        """
        readers = 1 + self.settings.readers  # the recorder, and the vehicles that read it
        missing = []
        if self.publisher.get_subscription_count() < readers:
            missing.append(f"{readers - self.publisher.get_subscription_count()} reader(s) of {self.publisher.topic_name}")
        missing += [f"a writer of {sub.topic_name}" for sub in self.subscriptions.values() if sub.get_publisher_count() == 0]
        return missing

    def start_when_matched(self) -> bool:
        """Send step 0 once every endpoint is matched; whether it went."""
        if self.unmatched():
            return False
        with self.lock:
            self.send(self.stepper.start())
        return True

    def report(self) -> None:
        """Publish this vehicle's diagnostics (once a second, and once more at the last step)."""
        with self.lock:
            if not self.reported_final:
                self._report()

    def _report(self) -> None:
        stepper, realtime = self.stepper, self.settings.realtime
        final = stepper.finished
        self.reported_final = final
        values: dict[str, object] = {"step": stepper.step, "num_steps": self.settings.num_steps, "rejected": self.rejected, "final": final}
        problems = self.rejected > 0
        text = f"step {stepper.step}/{self.settings.num_steps}, {self.rejected} messages rejected"
        if not realtime and not final:
            values["waiting_for"] = self.waiting_for()
        if stepper.safety is not None:
            values.update(stepper.safety.values())
            if stepper.safety.collided_at is not None:
                problems = True
                text += f", reached the vehicle ahead at step {stepper.safety.collided_at}"
        if stepper.links is not None:
            values.update(stepper.links.values())
            if stepper.fallen:
                text += f", driving by its fallback law ({self.settings.fallback})"
        if realtime:
            values.update(stepper.accounting.values())
            values["scheduler"] = self.control_loop.scheduler if self.control_loop is not None else "not started"
            problems = problems or stepper.accounting.missed > 0
            text += f", {stepper.accounting.missed} of {stepper.accounting.periods} control periods missed"
        sec, nanosec = divmod(stepper.stamp_ns(), 1_000_000_000)
        stamp = Time(sec=sec, nanosec=nanosec)
        self.diagnostics.publish(
            diagnostics.status_array(
                self.node.get_fully_qualified_name(),
                self.settings.run_id,
                text,
                values,
                problems,
                stamp,
                self.stepper.key,
                self.reports_sent,
            )
        )
        self.reports_sent += 1

    def waiting_for(self) -> str:
        """Lockstep: the inputs of the next step that have not arrived, and whether anyone is matched to send them.

        The supervisor names a stalled vehicle; this says why, from that vehicle's side.
        """
        if not self.stepper.started:
            return "discovery to match " + ", ".join(self.unmatched())
        k = self.stepper.step
        unmatched = " (no publisher matched)"
        missing = [self.subscriptions[what] for what in self.stepper.missing()]
        return ", ".join(f"{sub.topic_name} step {k}" + ("" if sub.get_publisher_count() else unmatched) for sub in missing) or "nothing"

    @property
    def finished(self) -> bool:
        """The last step and the final diagnostics are published."""
        return self.stepper.finished and self.reported_final

    def flush(self, timeout: float = 5.0) -> None:
        """Wait until every reliable reader has acknowledged what this vehicle published.

        A process whose vehicles are all finished exits by itself (a host that
        runs only vehicles ends with its run); waiting for the acknowledgements
        keeps the last states from dying with their writer.
        """
        for publisher in (self.publisher, self.diagnostics):
            publisher.wait_for_all_acked(Duration(seconds=timeout))


THREAD_PRIORITY_HELP = (
    "realtime mode: run the control loop (the vehicles' control periods) under SCHED_FIFO at this priority, 1..99; "
    f"0 keeps the default scheduler (default {DEFAULT_THREAD_PRIORITY})"
)


def control_loops(vehicles: list[VehicleNode], priority: int) -> list[ControlLoop]:
    """One control loop per control period among the realtime ``vehicles`` (one for a run's vehicles), each set on its vehicles.

    The loop runs its vehicles' periods one after the other at each deadline; its thread, not the executor's,
    gets SCHED_FIFO ``priority`` (refused, it warns once and runs under the default scheduler).
    """
    by_period: dict[float, list[VehicleNode]] = {}
    for vehicle in vehicles:
        if vehicle.settings.realtime:
            by_period.setdefault(vehicle.settings.dt, []).append(vehicle)
    loops = []
    for period, members in by_period.items():
        loop = ControlLoop(period, functools.partial(run_periods, members), priority, members[0].node.get_logger().warning)
        for vehicle in members:
            vehicle.control_loop = loop
        loops.append(loop)
    return loops


def run_periods(vehicles: list[VehicleNode]) -> None:
    """One control period of each of ``vehicles``, in index order."""
    for vehicle in vehicles:
        vehicle.on_period()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="vehicle", description="Run one or several platoon vehicle nodes.")
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--index", type=int, help="vehicle index (1..N)")
    group.add_argument("--indices", type=str, help="range A-B of vehicles to host in this process")
    parser.add_argument("--namespace", default=topics.DEFAULT_NAMESPACE)
    parser.add_argument("--thread-priority", type=int, default=DEFAULT_THREAD_PRIORITY, help=THREAD_PRIORITY_HELP)
    return parser


def host_vehicles(args: argparse.Namespace) -> Hosted:
    """The vehicle nodes of ``args``, their control loops, and how the process waits at the end of the run."""
    indices = [args.index] if args.index is not None else parse_indices(args.indices)
    priority = check_thread_priority(args.thread_priority)
    vehicles = [VehicleNode(i, args.namespace) for i in indices]
    loops = control_loops(vehicles, priority)

    # Acknowledged is not yet read: a reader may drop what it has not taken from a writer that goes away.
    # So a finished process stays until the run's supervisor is gone (its config publisher), or RUN_END_WAIT
    # seconds. It watches through a subscription of its own: with a discovery server a participant learns
    # only the endpoints it matches, and the graph never shows it the config publisher.
    supervisor_watch = vehicles[0].node.create_subscription(
        PlatoonConfig, topics.config_topic(args.namespace), lambda _data: None, topics.config_qos(), raw=True
    )

    def flush_all() -> None:
        for vehicle in vehicles:
            vehicle.flush()
        if all(vehicle.stepper.leaves for vehicle in vehicles):  # they have left, and the supervisor has their states
            time.sleep(LEAVE_GRACE)
            return
        deadline = time.monotonic() + RUN_END_WAIT
        while supervisor_watch.get_publisher_count() > 0 and time.monotonic() < deadline:
            time.sleep(0.1)

    def done() -> bool:
        """Every vehicle has published its last state; one that leaves the platoon has seen it taken (or the run end)."""
        if not all(vehicle.finished for vehicle in vehicles):
            return False
        return all(not v.stepper.leaves or v.stepper.departed for v in vehicles) or supervisor_watch.get_publisher_count() == 0

    return Hosted([v.node for v in vehicles], done=done, drain=flush_all, workers=loops)


def main(argv: list[str] | None = None) -> int:
    return run_node_process("vehicle", build_parser(), host_vehicles, argv)


if __name__ == "__main__":
    sys.exit(main())
