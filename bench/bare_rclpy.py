#!/usr/bin/env python3
"""The middleware's own limit for the platoon's message pattern, with bare rclpy.

Per step, each of N nodes publishes one VehicleState and receives two (its
predecessor's and its follower's), and one recorder receives all N; node i
publishes step k + 1 once it holds step k of both neighbours, and a driver
publishes the leader's step k only when the recorder holds every step k - window.
That is the lockstep pattern of the platoon without its control law, checks
or bag: the same message type, QoS, executor, Fast DDS profile and process
layouts. Messages travel as serialized bytes (raw subscriptions, publishing
bytes), read and written with platoon_core's StateCodec (~1 µs), as the
platoon's nodes do: rclpy message objects would add ~20 µs per message, and a
baseline that pays that is no limit.

    .venv/bin/python bench/bare_rclpy.py --N 30 --processes 2 --steps 400

prints one JSON line: {"N": ..., "processes": ..., "steps_per_s": ...}.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from platoon_core.common.children import die_with_parent
from platoon_core.graph.cdr import StateCodec
from platoon_msgs.msg import VehicleState
from platoon_nodes import middleware
from platoon_nodes.process import exit_if_teardown_hangs, spin_until_shutdown

CODEC = StateCodec("")


def qos(N: int, window: int) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=N + 2 * window + 16,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def node(name: str) -> Node:
    return Node(
        name,
        namespace="/bare",
        enable_rosout=False,
        start_parameter_services=False,
        parameter_overrides=[Parameter("start_type_description_service", value=False)],
    )


def topic(index: int) -> str:
    return f"/bare/state_{index}"


class Relay:
    """Node i: publishes step k + 1 when it holds step k of both neighbours."""

    def __init__(self, index: int, N: int, steps: int, profile: QoSProfile) -> None:
        self.node = node(f"vehicle_{index}")
        self.index, self.steps, self.last = index, steps, index == N
        self.step = 0
        self.inbox: dict[int, set[int]] = {}
        self.pub = self.node.create_publisher(VehicleState, topic(index), profile)
        self.node.create_subscription(VehicleState, topic(index - 1), self.on_state, profile, raw=True)
        if not self.last:
            self.node.create_subscription(VehicleState, topic(index + 1), self.on_state, profile, raw=True)

    def publish(self) -> None:
        self.pub.publish(CODEC.encode(0, self.index, self.step, (float(self.step), 0.0, 0.0, 0.0, 0.0, 0.0)))

    def on_state(self, data: bytes) -> None:
        sender, step, _, _ = CODEC.decode(data)
        self.inbox.setdefault(step, set()).add(sender)
        needed = 1 if self.last else 2
        while self.step < self.steps and len(self.inbox.get(self.step, ())) == needed:
            del self.inbox[self.step]
            self.step += 1
            self.publish()


class Driver:
    """Leader publisher and recorder (raw bytes) with the platoon's flow control."""

    def __init__(self, N: int, steps: int, window: int, profile: QoSProfile) -> None:
        self.node = node("driver")
        self.N, self.steps, self.window = N, steps, window
        self.received: dict[int, int] = {}
        self.complete = -1  # last step the recorder holds from every node
        self.next_leader = 0
        self.first: float | None = None
        self.finished: float | None = None
        self.leader = self.node.create_publisher(VehicleState, topic(0), profile)
        for i in range(1, N + 1):
            self.node.create_subscription(VehicleState, topic(i), self.on_raw, profile, raw=True)

    def on_raw(self, data: bytes) -> None:
        _, msg_step, _, _ = CODEC.decode(data)
        count = self.received.get(msg_step, 0) + 1
        self.received[msg_step] = count
        while self.received.get(self.complete + 1, 0) == self.N:
            del self.received[self.complete + 1]
            self.complete += 1
            if self.complete == 1:
                self.first = time.perf_counter()
            if self.complete == self.steps:
                self.finished = time.perf_counter()
        self.drive()

    def drive(self) -> None:
        while self.next_leader <= self.steps and self.next_leader <= self.complete + self.window:
            self.leader.publish(CODEC.encode(0, 0, self.next_leader, (0.0,) * 6))
            self.next_leader += 1


def run_relays(first: int, last: int, N: int, steps: int, window: int) -> None:
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    relays = [Relay(i, N, steps, qos(N, window)) for i in range(first, last + 1)]
    for relay in relays:
        relay.publish()
    spin_until_shutdown([r.node for r in relays])  # until the driver's SIGTERM
    rclpy.shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--N", type=int, default=30)
    parser.add_argument("--processes", type=int, default=2, help="processes hosting the N nodes (the driver has its own)")
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--window", type=int, default=8)
    parser.add_argument("--relays", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.relays:
        first, last = (int(x) for x in args.relays.split("-"))
        run_relays(first, last, args.N, args.steps, args.window)
        return 0

    # the platoon's Fast DDS profile (reliable-repair timing) here too: the baseline is the same middleware
    os.environ.update(middleware.environment(os.environ))
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")}
    size, extra = divmod(args.N, args.processes)
    children, start = [], 1
    for part in range(args.processes):
        end = start + size + (1 if part < extra else 0) - 1
        command = [sys.executable, __file__, "--N", str(args.N), "--steps", str(args.steps), "--window", str(args.window)]
        relay = [*command, "--relays", f"{start}-{end}"]  # gone with the driver, however it ends (even by SIGKILL)
        children.append(subprocess.Popen(relay, env=env, start_new_session=True, preexec_fn=die_with_parent))
        start = end + 1
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    driver = Driver(args.N, args.steps, args.window, qos(args.N, args.window))

    def report() -> int:
        """The rate, printed before any teardown: a teardown cut short by its alarm cannot lose it."""
        if driver.first is None or driver.finished is None:
            return 1
        rate = (args.steps - 1) / (driver.finished - driver.first)
        print(json.dumps({"N": args.N, "processes": args.processes, "steps_per_s": rate}), flush=True)
        return 0

    code = 1
    try:
        code = spin_until_shutdown([driver.node], done=lambda: driver.finished is not None, finish=report)
    finally:
        # the driver's own teardown is over; its alarm was for that, not for the relays' (30 of them took longer)
        signal.alarm(0)
        for child in children:
            child.terminate()
        for child in children:
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
        exit_if_teardown_hangs()
        rclpy.shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
