"""Vehicle node: one vehicle of the string, a thin shell around platoon_core's local law.

Lockstep: state k+1 is computed from the neighbours' step-k states and the
step-k disturbance, and from nothing else; messages are buffered by step.
Realtime: a wall-clock timer at 1/dt uses the latest state of each neighbour
(optionally delayed and dropped, seeded, to emulate a V2V link).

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
from platoon_core.control import LocalGains, hold_step, local_control_force
from platoon_core.params import ParameterError
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from platoon_msgs.msg import Disturbance, VehicleState
from platoon_nodes import topics
from platoon_nodes.lean import declare, lean_node
from platoon_nodes.process import parse_indices, spin_until_shutdown


@dataclass
class Neighbour:
    """Position and velocity a neighbour published for one step."""

    position: float
    velocity: float
    received: float = 0.0  # monotonic receive time [s], for realtime ages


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
        self.rejected = 0
        self.latest_force = 0.0
        self.pending: deque[tuple[float, str, VehicleState]] = deque()  # realtime link delay
        self.max_age = 0.0

        depth = topics.history_depth(self.num_vehicles, int(p["window"]))
        qos = topics.stream_qos(depth)
        self.msg = VehicleState()
        self.msg.header.frame_id = self.run_id
        self.msg.index = index
        self.publisher = self.node.create_publisher(VehicleState, topics.state_topic(index, namespace), qos)
        self.node.create_subscription(VehicleState, topics.state_topic(index - 1, namespace), self.on_predecessor, qos)
        if not self.is_last:
            self.node.create_subscription(VehicleState, topics.state_topic(index + 1, namespace), self.on_follower, qos)
        self.node.create_subscription(Disturbance, topics.disturbance_topic(index, namespace), self.on_disturbance, qos)
        if self.realtime:
            self.node.create_timer(self.dt, self.on_timer)

    # ------------------------------------------------------------------ input

    def _valid(self, msg: VehicleState, expected_index: int) -> bool:
        """Reject what a lockstep run must never use: foreign runs, wrong senders, non-finite states."""
        ok = (
            msg.header.frame_id == self.run_id
            and msg.index == expected_index
            and math.isfinite(msg.position)
            and math.isfinite(msg.velocity)
        )
        if not ok:
            self.rejected += 1
            self.node.get_logger().warning(
                f"rejected a state claiming vehicle {msg.index} step {msg.step} (run {msg.header.frame_id!r}); {self.rejected} so far"
            )
        return ok

    def _store(self, buffer: dict[int, Neighbour], msg: VehicleState, expected_index: int) -> None:
        if not self._valid(msg, expected_index):
            return
        if self.realtime:
            if self.loss and self.random.random() < self.loss:
                return
            buffer.clear()
            buffer[msg.step] = Neighbour(msg.position, msg.velocity, time.monotonic() + self.delay)
            return
        if msg.step < self.step or msg.step in buffer:
            self.rejected += 1
            self.node.get_logger().warning(f"rejected duplicate or stale step {msg.step} from vehicle {msg.index}")
            return
        buffer[msg.step] = Neighbour(msg.position, msg.velocity)
        self.advance()

    def on_predecessor(self, msg: VehicleState) -> None:
        self._store(self.predecessor, msg, self.index - 1)

    def on_follower(self, msg: VehicleState) -> None:
        self._store(self.follower, msg, self.index + 1)

    def on_disturbance(self, msg: Disturbance) -> None:
        if msg.index != self.index or not math.isfinite(msg.force) or msg.last_step < msg.step:
            self.rejected += 1
            self.node.get_logger().warning(f"rejected a disturbance for vehicle {msg.index} steps {msg.step}..{msg.last_step}")
            return
        self.latest_force = msg.force
        if not self.realtime:
            self.disturbances.append((msg.step, msg.last_step, msg.force))
            self.advance()

    # ------------------------------------------------------------------ stepping

    def start(self) -> None:
        """Publish the initial state (step 0)."""
        self.publish(0.0, 0.0, 0.0, 0.0)

    def publish(self, acceleration: float, force: float, disturbance: float, spacing_error: float) -> None:
        msg = self.msg
        msg.step = self.step
        nanoseconds = round(self.step * self.dt * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(nanoseconds, 1_000_000_000)
        msg.position = self.position
        msg.velocity = self.velocity
        msg.acceleration = acceleration
        msg.control_force = force
        msg.disturbance = disturbance
        msg.spacing_error = spacing_error
        self.publisher.publish(msg)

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
        acceleration = (force + disturbance) / self.gains.m
        self.position, self.velocity = hold_step(self.position, self.velocity, acceleration, self.dt)
        self.step += 1
        self.publish(acceleration, force, disturbance, spacing_error)

    def advance(self) -> None:
        """Lockstep: compute every step whose inputs are all here."""
        while self.step < self.num_steps:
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

    def on_timer(self) -> None:
        """Realtime: one control period with the latest neighbour states that have 'arrived'."""
        if self.step >= self.num_steps:
            return
        now = time.monotonic()
        predecessor = next(iter(self.predecessor.values()), None)
        follower = next(iter(self.follower.values()), None)
        if predecessor is None or predecessor.received > now or (not self.is_last and (follower is None or follower.received > now)):
            return  # nothing (yet) from a neighbour: hold, do not guess
        self.max_age = max(self.max_age, now - predecessor.received)
        self._integrate(predecessor, follower, self.latest_force)


def main(argv: list[str] | None = None) -> int:
    args_in = sys.argv if argv is None else argv
    rclpy.init(args=args_in, signal_handler_options=SignalHandlerOptions.NO)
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
        for vehicle in vehicles:
            vehicle.start()
        return spin_until_shutdown([v.node for v in vehicles])
    finally:
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main())
