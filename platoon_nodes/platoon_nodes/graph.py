"""topic: inspect the live ROS 2 graph with the rclpy graph API, with output modelled on ros2cli.

    topic list [-t]              topics (and their types)
    topic echo TOPIC [--field position] [--count N]
    topic hz TOPIC [--window N] [--duration S]
    topic info TOPIC [-v]        type, publishers and subscriptions (with QoS when -v)
    topic nodes                  node names

For machines without ros2cli (it is not on PyPI); on a real ROS 2 install,
`ros2 topic ...` and `ros2 node ...` show the same graph.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import deque
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from platoon_core.argtypes import positive
from platoon_nodes.process import Stop
from platoon_nodes.replay import message_class

#: A leading underscore hides the tool's own node from `ros2 node list`, as ros2cli's are.
TOOL_NODE = "_platoon_topic"


def to_plain(message: Any) -> Any:
    """A generated message as nested dicts and lists (what ros2 topic echo prints as YAML)."""
    if hasattr(message, "get_fields_and_field_types"):
        return {name: to_plain(getattr(message, name)) for name in message.get_fields_and_field_types()}
    if isinstance(message, (list, tuple)) or (hasattr(message, "tolist") and not isinstance(message, (str, bytes))):
        return [to_plain(item) for item in (message.tolist() if hasattr(message, "tolist") else message)]
    return message


def as_yaml(value: Any, indent: int = 0) -> str:
    pad = "  " * indent
    if isinstance(value, dict):
        lines = []
        for key, item in value.items():
            if isinstance(item, dict) or (isinstance(item, list) and item and isinstance(item[0], dict)):
                lines.append(f"{pad}{key}:\n{as_yaml(item, indent + 1)}")
            else:
                lines.append(f"{pad}{key}: {_scalar(item)}")
        return "\n".join(lines)
    if isinstance(value, list):
        return "\n".join(f"{pad}-\n{as_yaml(item, indent + 1)}" if isinstance(item, dict) else f"{pad}- {_scalar(item)}" for item in value)
    return pad + _scalar(value)


def _scalar(value: Any) -> str:
    if isinstance(value, str):
        return f"'{value}'"
    if isinstance(value, list):
        return "[" + ", ".join(_scalar(v) for v in value) + "]"
    return str(value)


def wait_for_topic(node: Node, executor: SingleThreadedExecutor, topic: str, timeout: float) -> str:
    """The topic's type, once a publisher of it is discovered; SystemExit(2) naming it otherwise."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        types = dict(node.get_topic_names_and_types())
        if topic in types and node.get_publishers_info_by_topic(topic):
            return str(types[topic][0])
        executor.spin_once(timeout_sec=0.1)
    raise SystemExit(f"topic: error: no publisher of {topic} found within {timeout:g} s (domain, namespace, discovery range?)")


def matching_qos(node: Node, topic: str, history: bool = True) -> QoSProfile:
    """Reliable and transient_local only if every publisher offers it (as ros2 topic echo adapts).

    ``history=False`` asks for volatile durability: only messages published from now on (for rates).
    """
    offered = [info.qos_profile for info in node.get_publishers_info_by_topic(topic)]
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = history and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        depth=10,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def spin_for(executor: SingleThreadedExecutor, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def command_list(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace) -> None:
    spin_for(executor, args.spin_time)
    for name, types in sorted(node.get_topic_names_and_types()):
        print(f"{name} [{', '.join(types)}]" if args.show_types else name)


def command_nodes(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace) -> None:
    spin_for(executor, args.spin_time)
    names = {f"{ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces() if not name.startswith("_")}
    print("\n".join(sorted(names)))


def command_info(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace) -> None:
    msgtype = wait_for_topic(node, executor, args.topic, args.timeout)
    spin_for(executor, args.spin_time)  # let discovery find the other endpoints too
    publishers = node.get_publishers_info_by_topic(args.topic)
    subscriptions = [s for s in node.get_subscriptions_info_by_topic(args.topic) if s.node_name != TOOL_NODE]
    print(f"Type: {msgtype}\n\nPublisher count: {len(publishers)}\n")
    if args.verbose:
        _endpoints(publishers)
    print(f"Subscription count: {len(subscriptions)}")
    if args.verbose:
        print()
        _endpoints(subscriptions)


def _endpoints(infos: list[Any]) -> None:
    for info in infos:
        qos = info.qos_profile
        print(f"Node name: {info.node_name}\nNode namespace: {info.node_namespace}\nTopic type: {info.topic_type}")
        print(f"Endpoint type: {info.endpoint_type.name}\nQoS profile:")
        print(f"  Reliability: {qos.reliability.name}\n  History (Depth): {qos.history.name} ({qos.depth})")
        print(f"  Durability: {qos.durability.name}\n")


def command_echo(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace, stop: Stop) -> None:
    msgtype = wait_for_topic(node, executor, args.topic, args.timeout)
    received = [0]

    def show(message: Any) -> None:
        value = to_plain(message)
        for part in args.field.split(".") if args.field else []:
            if not isinstance(value, dict) or part not in value:
                raise SystemExit(f"topic: error: {msgtype} has no field {args.field!r}")
            value = value[part]
        print(as_yaml(value) if isinstance(value, (dict, list)) else _scalar(value))
        print("---", flush=True)
        received[0] += 1

    node.create_subscription(message_class(msgtype), args.topic, show, matching_qos(node, args.topic))
    while not stop and (args.count is None or received[0] < args.count):
        executor.spin_once(timeout_sec=0.1)


def command_hz(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace, stop: Stop) -> None:
    msgtype = wait_for_topic(node, executor, args.topic, args.timeout)
    stamps: deque[float] = deque(maxlen=args.window + 1)
    node.create_subscription(
        message_class(msgtype),
        args.topic,
        lambda _m: stamps.append(time.monotonic()),
        matching_qos(node, args.topic, history=False),
        raw=True,
    )
    end = time.monotonic() + args.duration if args.duration else float("inf")
    last_print = time.monotonic()
    while not stop and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() - last_print >= 1.0 and len(stamps) > 2:
            last_print = time.monotonic()
            periods = [b - a for a, b in zip(stamps, list(stamps)[1:])]
            mean = statistics.fmean(periods)
            print(f"average rate: {1 / mean:.3f}")
            print(
                f"\tmin: {min(periods):.3f}s max: {max(periods):.3f}s std dev: {statistics.pstdev(periods):.5f}s window: {len(periods)}",
                flush=True,
            )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="topic.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    listing = commands.add_parser("list", help="topics on the graph")
    listing.add_argument("-t", "--show-types", action="store_true")
    nodes = commands.add_parser("nodes", help="nodes on the graph")
    info = commands.add_parser("info", help="a topic's type and endpoints")
    for sub in (listing, nodes, info):
        sub.add_argument("--spin-time", type=positive(float), default=1.5, help="seconds to let discovery run (default 1.5)")
    echo = commands.add_parser("echo", help="print the messages of a topic")
    echo.add_argument("topic")
    echo.add_argument("--field", default=None, help="print only this field (dotted path, e.g. header.stamp)")
    echo.add_argument("--count", type=positive(int), default=None, help="stop after this many messages")
    hz = commands.add_parser("hz", help="the rate at which a topic is published")
    hz.add_argument("topic")
    hz.add_argument("--window", type=positive(int), default=100, help="messages the statistics cover (default 100)")
    hz.add_argument("--duration", type=positive(float), default=None, help="stop after this many seconds")
    info.add_argument("topic")
    info.add_argument("-v", "--verbose", action="store_true", help="every endpoint, with its QoS")
    for sub in (echo, hz, info):
        sub.add_argument("--timeout", type=positive(float), default=5.0, help="seconds to wait for a publisher (default 5)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = Stop()
    node = rclpy.create_node(TOOL_NODE, enable_rosout=False, start_parameter_services=False)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        if args.command == "list":
            command_list(node, executor, args)
        elif args.command == "nodes":
            command_nodes(node, executor, args)
        elif args.command == "info":
            command_info(node, executor, args)
        elif args.command == "echo":
            command_echo(node, executor, args, stop)
        else:
            command_hz(node, executor, args, stop)
    except SystemExit as error:
        if isinstance(error.code, str):
            print(error.code, file=sys.stderr)
            return 2
        raise
    finally:
        node.destroy_node()
        rclpy.shutdown()
    return 130 if stop else 0
