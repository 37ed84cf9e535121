"""topic: inspect the live ROS 2 graph with the rclpy graph API, with output modelled on ros2cli.

    topic list [-t] [-c] [-v]    topics (and their types; their number; publishers and subscribers)
    topic type TOPIC             its type(s); exit 1 if it is not on the graph
    topic find TYPE [-c]         the topics of a type
    topic pub TOPIC TYPE [YAML] [-r HZ] [-1 | -t N] [-w N]   publish a message (stamps: header auto, stamp now)
    topic bw TOPIC [-w N]        the bandwidth it takes
    topic delay TOPIC [-w N]     the age of its messages (now minus header.stamp)
    topic echo TOPIC [TYPE] [--field F] [--csv] [--once] [--filter EXPR] [--no-arr] [-l N | -f]
    topic hz TOPIC [TOPIC ...] [-w N] [--filter EXPR]
    topic info TOPIC [-v]        type, publishers and subscriptions (with QoS when -v)
    topic nodes [-a] [-c]        node names (each node's, shared names too)

For machines without ros2cli (it is not on PyPI); on a real ROS 2 install,
`ros2 topic ...` and `ros2 node ...` show the same graph.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Iterable
from typing import Any

import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from platoon_core.cli.argtypes import positive
from platoon_core.graph.contract import CONFIG_TYPE, DISTURBANCE_TYPE, STATE_TYPE
from platoon_nodes.message_text import DEFAULT_TRUNCATE_LENGTH, is_message, message_to_csv, message_to_yaml
from platoon_nodes.process import Stop, run_tool
from platoon_nodes.replay import message_class
from platoon_nodes.service import FieldError, fill

#: A leading underscore hides the tool's own node from `ros2 node list`, as ros2cli's are.
TOOL_NODE = "_platoon_topic"


class StoppedWaitingError(Exception):
    """SIGINT or SIGTERM came while the tool waited: it ends at once, with 130."""


def wait_for_topic(node: Node, executor: SingleThreadedExecutor, topic: str, timeout: float, stop: Stop) -> str:
    """The topic's type, once a publisher of it is discovered; SystemExit(2) naming it after ``timeout`` s, StoppedWaitingError
    as soon as ``stop`` is set."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if stop:
            raise StoppedWaitingError
        types = dict(node.get_topic_names_and_types())
        if topic in types and node.get_publishers_info_by_topic(topic):
            return str(types[topic][0])
        executor.spin_once(timeout_sec=0.1)
    raise SystemExit(f"topic: error: no publisher of {topic} found within {timeout:g} s (domain, namespace, discovery range?)")


#: What echo subscribes with when it is given the type and no publisher is there yet: rclpy's default profile,
#: as ``ros2 topic echo TOPIC TYPE`` (reliable, volatile: it matches every publisher, latched or not) ...
DEFAULT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
#: ... but the run's streams are latched by the graph contract, and a run sends steps before a foreign reader made
#: before it is matched (about a second): for their types echo asks for the writers' history, which it then gets.
STREAM_TYPES = (STATE_TYPE, DISTURBANCE_TYPE, CONFIG_TYPE)
STREAM_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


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


def topics(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace) -> list[tuple[str, list[str]]]:
    """The graph's topics and their types, sorted, after ``--spin-time`` of discovery; hidden ones (a name part
    with a leading underscore) only with ``--include-hidden-topics``, as ros2cli's."""
    spin_for(executor, args.spin_time)
    found = sorted(node.get_topic_names_and_types())
    return [(name, types) for name, types in found if args.include_hidden_topics or not topic_or_service_is_hidden(name)]


def command_list(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace) -> None:
    """ros2 topic list: the names (``-t`` with their types), ``-c`` their number, ``-v`` who publishes and subscribes."""
    found = topics(node, executor, args)
    if args.count_topics:
        print(len(found))
    elif args.verbose:
        counted = [(name, types, node.count_publishers(name), node.count_subscribers(name)) for name, types in found]
        print(endpoint_listing(counted, publishers=True))
        print(endpoint_listing(counted, publishers=False))
    else:
        for name, types in found:
            print(f"{name} [{', '.join(types)}]" if args.show_types else name)


def endpoint_listing(counted: list[tuple[str, list[str], int, int]], publishers: bool) -> str:
    """ros2 topic list -v's section of published (or subscribed) topics: those with such endpoints, counted."""
    kind = "publisher" if publishers else "subscriber"
    lines = ["Published topics:" if publishers else "Subscribed topics:"]
    for name, types, published, subscribed in counted:
        if count := published if publishers else subscribed:
            lines.append(f" * {name} [{', '.join(types)}] {count} {kind}{'s' if count > 1 else ''}")
    return "\n".join(lines) + "\n"


def command_type(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace) -> int:
    """ros2 topic type: the topic's types, one a line; exit 1, saying nothing, if the graph has no such topic."""
    for name, types in topics(node, executor, args):
        if name == args.topic:
            print("\n".join(types))
            return 0
    return 1


def command_find(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace) -> None:
    """ros2 topic find: the topics of a type, one a line (``-c``: their number)."""
    found = [name for name, types in topics(node, executor, args) if args.topic_type in types]
    if args.count_topics:
        print(len(found))
    elif found:
        print("\n".join(found))


def node_list(names_and_namespaces: Iterable[tuple[str, str]], include_hidden: bool = False) -> list[str]:
    """ros2 node list's lines: every node's full name, sorted, a name shared by several nodes once for each of them.

    A node whose name starts with an underscore is hidden unless ``include_hidden`` (``-a``), as in ros2cli.
    """
    return sorted(
        f"{namespace}{'' if namespace.endswith('/') else '/'}{name}"
        for name, namespace in names_and_namespaces
        if include_hidden or (name and not name.startswith("_"))
    )


def shared_names(names: list[str]) -> dict[str, int]:
    """The names of ``names`` that several nodes have, with how many: ros2 node list warns of them."""
    return {name: count for name, count in Counter(names).items() if count > 1}


def command_nodes(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace) -> None:
    """ros2 node list: every node (two of one name are two lines, with a warning on stderr); ``-c`` only their number."""
    spin_for(executor, args.spin_time)
    names = node_list(node.get_node_names_and_namespaces(), args.all)
    if args.count_nodes:
        print(len(names))
        return
    if shared := shared_names(names):
        listed = ", ".join(f"{name} ({count} nodes)" for name, count in shared.items())
        print(f"WARNING: nodes of the graph share a name, which can have unintended side effects: {listed}", file=sys.stderr)
    if names:
        print("\n".join(names))


def command_info(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace, stop: Stop) -> None:
    """ros2 topic info [-v]: each endpoint as rclpy describes it (type hash, GID, every QoS policy)."""
    msgtype = wait_for_topic(node, executor, args.topic, args.timeout, stop)
    spin_for(executor, args.spin_time)  # let discovery find the other endpoints too
    line_end = "\n\n" if args.verbose else "\n"
    print(f"Type: {msgtype}", end=line_end)
    print(f"Publisher count: {node.count_publishers(args.topic)}", end=line_end)
    if args.verbose:
        for info in node.get_publishers_info_by_topic(args.topic):
            print(info, end=line_end)
    print(f"Subscription count: {node.count_subscribers(args.topic)}", end=line_end)
    if args.verbose:
        for info in node.get_subscriptions_info_by_topic(args.topic):
            print(info, end=line_end)


def command_echo(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace, stop: Stop) -> None:
    """ros2 topic echo: each message (or ``--field`` of it) as YAML or CSV, then ``---``; ``--filter`` on ``m``.

    Given the message type, it subscribes at once and waits for a publisher as long as it takes (started before the
    run, it prints the run's first message); else it waits ``--timeout`` s for a publisher to learn the type from.
    """
    if args.message_type is not None:
        msgtype = args.message_type
        try:
            kind = message_class(msgtype)
        except (ImportError, AttributeError, ValueError) as error:
            raise SystemExit(f"topic: error: argument message_type: no message type {msgtype!r} is installed ({error})") from None
        qos = STREAM_QOS if msgtype in STREAM_TYPES else DEFAULT_QOS
    else:
        msgtype = wait_for_topic(node, executor, args.topic, args.timeout, stop)
        kind, qos = message_class(msgtype), matching_qos(node, args.topic)
    truncate_length = None if args.full_length else args.truncate_length
    path = args.field.split(".") if args.field else []
    accept = expression(args.filter_expr, "filter") if args.filter_expr else None
    received = [0]

    def show(message: Any) -> None:
        value = message
        for part in path:
            if not hasattr(value, part):
                raise SystemExit(f"topic: error: argument --field: {msgtype} has no field {args.field!r}")
            value = getattr(value, part)
        if accept is not None and not accept(value):
            return
        if not is_message(value):
            print(value, end="\n---\n", flush=True)  # a plain field, printed as ros2cli prints it
        elif args.csv:
            print(message_to_csv(value, truncate_length=truncate_length, no_arr=args.no_arr, no_str=args.no_str), flush=True)
        else:
            options = {"truncate_length": truncate_length, "no_arr": args.no_arr, "no_str": args.no_str}
            print(message_to_yaml(value, flow_style=args.flow_style, **options), end="---\n", flush=True)
        received[0] += 1

    node.create_subscription(kind, args.topic, show, qos)
    limit = 1 if args.once else args.count
    while not stop and (limit is None or received[0] < limit):
        executor.spin_once(timeout_sec=0.1)


def expression(text: str, argument: str) -> Any:
    """``--filter EXPR``: a Python expression of ``m``, the message, as ros2cli evaluates it."""
    try:
        code = compile(text, f"--{argument}", "eval")
    except SyntaxError as error:
        raise SystemExit(f"topic: error: argument --{argument}: not a Python expression: {error.msg}") from error

    def accept(m: Any) -> bool:
        try:
            return bool(eval(code, {}, {"m": m}))
        except Exception as error:  # the user's expression: any error it raises is theirs, named
            raise SystemExit(f"topic: error: argument --{argument}: {text!r} failed on a message: {error!r}") from error

    return accept


class Rates:
    """ros2 topic hz's statistics of one topic: the last ``window`` intervals between arrivals [s]."""

    def __init__(self, window: int) -> None:
        self.intervals: deque[float] = deque(maxlen=window)
        self.last: float | None = None
        self.printed: float | None = None

    def arrived(self, now: float) -> None:
        if self.last is not None:
            self.intervals.append(now - self.last)
        self.last = now

    def statistics(self) -> tuple[float, float, float, float, int] | None:
        """(rate, min, max, std dev, window), or None while waiting for a second message or when none is new."""
        if not self.intervals or self.last == self.printed:
            return None
        self.printed = self.last
        mean = statistics.fmean(self.intervals)
        deviation = statistics.pstdev(self.intervals)
        return (1 / mean if mean > 0 else 0.0, min(self.intervals), max(self.intervals), deviation, len(self.intervals))


class Bandwidth:
    """ros2 topic bw's statistics: the sizes and arrival times of the last ``window`` messages."""

    def __init__(self, window: int) -> None:
        self.sizes: deque[int] = deque(maxlen=window)
        self.times: deque[float] = deque(maxlen=window)

    def arrived(self, size: int, now: float) -> None:
        self.sizes.append(size)
        self.times.append(now)

    def report(self, now: float) -> str | None:
        """ros2 topic bw's lines: the bandwidth over the window up to ``now`` and the sizes, in B, KB or MB as the
        rate is (its units for all four, as ros2cli); None before two messages have come."""
        if len(self.times) < 2 or now <= self.times[0]:
            return None
        total = sum(self.sizes)
        rate = total / (now - self.times[0])
        scale, unit, digits = (1, "B", 0) if rate < 1000 else (1000, "KB", 2) if rate < 1_000_000 else (1_000_000, "MB", 2)
        rate_text, mean, low, high = (
            f"{x / scale:.{digits}f} {unit}" for x in (rate, total / len(self.sizes), min(self.sizes), max(self.sizes))
        )
        return f"{rate_text}/s from {len(self.sizes)} messages\n\tMessage size mean: {mean} min: {low} max: {high}"


class Delays:
    """ros2 topic delay's statistics: now minus each message's header.stamp over the last ``window`` messages [ns].

    As in ros2cli, the first message only starts the count."""

    def __init__(self, window: int) -> None:
        self.delays: deque[int] = deque(maxlen=window)
        self.started = False
        self.received = 0
        self.reported = 0

    def arrived(self, stamp_ns: int, now_ns: int) -> None:
        if self.started:
            self.delays.append(now_ns - stamp_ns)
        self.started = True
        self.received += 1

    def report(self) -> str | None:
        """ros2 topic delay's lines, "no new messages" when none came since the last; None before any delay."""
        if not self.delays:
            return None
        if self.received == self.reported:
            return "no new messages"
        self.reported = self.received
        n, mean = len(self.delays), statistics.fmean(self.delays)
        deviation = math.sqrt(sum((x - mean) ** 2 for x in self.delays) / n)
        low, high, spread = min(self.delays) * 1e-9, max(self.delays) * 1e-9, deviation * 1e-9
        return f"average delay: {mean * 1e-9:.3f}\n\tmin: {low:.3f}s max: {high:.3f}s std dev: {spread:.5f}s window: {n}"


def command_bw(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace, stop: Stop) -> None:
    """ros2 topic bw: the bandwidth of a topic's messages as they arrive (their serialized size), once a second."""
    msgtype = wait_for_topic(node, executor, args.topic, args.timeout, stop)
    bandwidth = Bandwidth(args.window)
    node.create_subscription(
        message_class(msgtype),
        args.topic,
        lambda data: bandwidth.arrived(len(data), time.monotonic()),
        matching_qos(node, args.topic, history=False),
        raw=True,
    )
    print(f"Subscribed to [{args.topic}]", flush=True)
    each_second(executor, stop, args.duration, lambda: bandwidth.report(time.monotonic()))


def command_delay(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace, stop: Stop) -> None:
    """ros2 topic delay: how old a topic's messages are on arrival (the wall clock against header.stamp)."""
    msgtype = wait_for_topic(node, executor, args.topic, args.timeout, stop)
    kind = message_class(msgtype)
    if "header" not in kind.get_fields_and_field_types():
        raise SystemExit(f"topic.py: error: {args.topic} ({msgtype}) has no header.stamp to measure a delay by")
    delays = Delays(args.window)

    def arrived(message: Any) -> None:
        stamp = message.header.stamp
        delays.arrived(stamp.sec * 1_000_000_000 + stamp.nanosec, time.time_ns())

    node.create_subscription(kind, args.topic, arrived, matching_qos(node, args.topic, history=False))
    each_second(executor, stop, args.duration, delays.report)


def command_pub(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace, stop: Stop) -> int:
    """ros2 topic pub: the message the YAML values fill, published at ``--rate`` (``-1`` once, ``-t`` so many
    times), after ``-w`` matching subscriptions if asked; every ``-p``-th printed as ros2cli prints it."""
    kind = message_class(args.message_type)
    try:
        values = yaml.safe_load(args.values)
    except yaml.YAMLError as error:
        raise SystemExit(f"topic.py: error: argument values: not YAML ({error})") from None
    if not isinstance(values, dict):
        raise SystemExit("topic.py: error: The passed value needs to be a dictionary in YAML format")
    message, stamps = kind(), list[Callable[[Any], None]]()
    try:
        fill(message, values, stamps=stamps)
    except FieldError as error:
        raise SystemExit(f"topic.py: error: Failed to populate field: {error}") from None
    qos = QoSProfile(
        depth=args.qos_depth,
        history=HistoryPolicy.KEEP_ALL if args.qos_history == "keep_all" else HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.BEST_EFFORT if args.qos_reliability == "best_effort" else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if args.qos_durability == "transient_local" else DurabilityPolicy.VOLATILE,
    )
    publisher = node.create_publisher(kind, args.topic, qos)
    times = 1 if args.once else args.times
    wanted = args.wait_matching_subscriptions if args.wait_matching_subscriptions is not None else int(times != 0)  # ros2cli's
    waited = 0.0
    while publisher.get_subscription_count() < wanted:
        if waited == 0.0 or waited % 1.0 < 0.1:
            print(f"Waiting for at least {wanted} matching subscription(s)...", flush=True)
        if args.max_wait_time_secs is not None and waited >= args.max_wait_time_secs:
            count = publisher.get_subscription_count()
            raise SystemExit(
                f"topic.py: error: Timed out waiting for subscribers: Expected {wanted} subcribers but only got {count} subscribers"
            )
        if stop:
            return 130
        executor.spin_once(timeout_sec=0.1)
        waited += 0.1
    print("publisher: beginning loop", flush=True)
    count, next_at = 0, time.monotonic()
    while not stop and (times == 0 or count < times):
        now = node.get_clock().now().to_msg()
        for stamp in stamps:
            stamp(now)
        count += 1
        if args.print and count % args.print == 0:
            print(f"publishing #{count}: {message!r}\n", flush=True)
        publisher.publish(message)
        next_at += 1.0 / args.rate
        while not stop and time.monotonic() < next_at and (times == 0 or count < times):
            executor.spin_once(timeout_sec=min(max(next_at - time.monotonic(), 0.0), 0.05))
    end = time.monotonic() + args.keep_alive  # for the last messages to reach the wire
    while not stop and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.02)
    return 130 if stop else 0


def each_second(executor: SingleThreadedExecutor, stop: Stop, duration: float | None, report: Callable[[], str | None]) -> None:
    """Spin until a signal (or ``duration``), printing ``report()`` once a second where it has something to say."""
    end = time.monotonic() + duration if duration else float("inf")
    last_print = time.monotonic()
    while not stop and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() - last_print >= 1.0:
            last_print = time.monotonic()
            if (text := report()) is not None:
                print(text, flush=True)


def hz_table(rows: dict[str, tuple[float, float, float, float, int]]) -> str:
    """ros2 topic hz's table for several topics."""
    header = ["topic", "rate", "min_delta", "max_delta", "std_dev", "window"]
    cells = [[topic, f"{r:.3f}", f"{lo:.3f}", f"{hi:.3f}", f"{sd:.5f}", str(n)] for topic, (r, lo, hi, sd, n) in rows.items()]
    widths = [max(len(h), *(len(row[i]) for row in cells)) for i, h in enumerate(header)]
    lines = ["   ".join(h.center(w) for h, w in zip(header, widths)), "=" * (sum(widths) + 3 * (len(header) - 1))]
    lines += ["   ".join(cell.ljust(w) for cell, w in zip(row, widths)) for row in cells]
    return "\n".join(lines) + "\n"


def command_hz(node: Node, executor: SingleThreadedExecutor, args: argparse.Namespace, stop: Stop) -> None:
    """ros2 topic hz: the rate of one or more topics once a second; "no new messages" when one falls silent."""
    accept = expression(args.filter_expr, "filter") if args.filter_expr else None
    rates = {topic: Rates(args.window) for topic in args.topic}
    for topic in args.topic:
        msgtype = wait_for_topic(node, executor, topic, args.timeout, stop)

        def arrived(message: Any, rate: Rates = rates[topic]) -> None:
            if accept is None or accept(message):
                rate.arrived(time.monotonic())

        # raw bytes unless a filter needs the message
        node.create_subscription(message_class(msgtype), topic, arrived, matching_qos(node, topic, history=False), raw=accept is None)
        if len(args.topic) > 1:
            print(f"Subscribed to [{topic}]")

    def report() -> str | None:
        current = {topic: stats for topic, rate in rates.items() if (stats := rate.statistics()) is not None}
        if len(args.topic) > 1:
            return hz_table(current) if current else None
        if current:
            rate, low, high, deviation, window = current[args.topic[0]]
            return f"average rate: {rate:.3f}\n\tmin: {low:.3f}s max: {high:.3f}s std dev: {deviation:.5f}s window: {window}"
        return "no new messages" if rates[args.topic[0]].last is not None else None

    each_second(executor, stop, args.duration, report)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="topic.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    listing = commands.add_parser("list", help="topics on the graph")
    listing.add_argument("-t", "--show-types", action="store_true", help="additionally show the topic type")
    listing.add_argument("-c", "--count-topics", action="store_true", help="only display the number of topics discovered")
    listing.add_argument("-v", "--verbose", action="store_true", help="list full details about each topic")
    kind = commands.add_parser("type", help="a topic's type")
    kind.add_argument("topic")
    find = commands.add_parser("find", help="the topics of a type")
    find.add_argument("topic_type", help="a message type, such as platoon_msgs/msg/VehicleState")
    find.add_argument("-c", "--count-topics", action="store_true", help="only display the number of topics discovered")
    for sub in (listing, kind, find):
        sub.add_argument("--include-hidden-topics", action="store_true", help="consider hidden topics as well")
    pub = commands.add_parser("pub", help="publish a message on a topic")
    pub.add_argument("topic")
    pub.add_argument("message_type", help="its type, such as std_msgs/msg/String")
    pub.add_argument("values", nargs="?", default="{}", help="the message's fields in YAML (header: auto, stamp: now for the time)")
    pub.add_argument("-r", "--rate", type=positive(float), default=1.0, help="publishing rate [Hz] (default 1)")
    pub.add_argument("-p", "--print", type=int, default=1, help="only print every N-th published message (0: none; default 1)")
    how_often = pub.add_mutually_exclusive_group()
    how_often.add_argument("-1", "--once", action="store_true", help="publish one message and exit")
    how_often.add_argument("-t", "--times", type=int, default=0, help="publish this many messages and exit (0: until stopped)")
    pub.add_argument("-w", "--wait-matching-subscriptions", type=int, default=None, help="wait for this many subscriptions first")
    pub.add_argument("--max-wait-time-secs", type=positive(float), default=None, help="give up waiting after this long")
    pub.add_argument("--keep-alive", type=positive(float), default=0.1, help="seconds to keep publishing after the last message (0.1)")
    pub.add_argument("--qos-reliability", choices=("reliable", "best_effort"), default="reliable")
    pub.add_argument("--qos-durability", choices=("volatile", "transient_local"), default="volatile")
    pub.add_argument("--qos-history", choices=("keep_last", "keep_all"), default="keep_last")
    pub.add_argument("--qos-depth", type=positive(int), default=10)
    bw = commands.add_parser("bw", help="the bandwidth a topic takes")
    bw.add_argument("topic")
    bw.add_argument("--window", "-w", type=positive(int), default=100, help="messages the rate is computed over (default 100)")
    delay = commands.add_parser("delay", help="the age of a topic's messages on arrival (from header.stamp)")
    delay.add_argument("topic")
    delay.add_argument("--window", "-w", type=positive(int), default=10000, help="messages the delay is computed over (default 10000)")
    for sub in (bw, delay):
        sub.add_argument("--duration", type=positive(float), default=None, help="stop after this many seconds (not in ros2cli)")
    nodes = commands.add_parser("nodes", help="nodes on the graph")
    nodes.add_argument("-a", "--all", action="store_true", help="display all nodes, hidden ones (a leading underscore) too")
    nodes.add_argument("-c", "--count-nodes", "--count", action="store_true", help="only display the number of nodes discovered")
    info = commands.add_parser("info", help="a topic's type and endpoints")
    for sub in (listing, kind, find, nodes, info):
        sub.add_argument("--spin-time", type=positive(float), default=1.5, help="seconds to let discovery run (default 1.5)")
    echo = commands.add_parser("echo", help="print the messages of a topic")
    echo.add_argument("topic")
    echo.add_argument("message_type", nargs="?", default=None, help="its type (platoon_msgs/msg/VehicleState): subscribe now, wait for it")
    echo.add_argument("--csv", action="store_true", help="every field of a message, comma-separated, on one line")
    echo.add_argument("--field", default=None, help="echo a selected field of a message; '.' selects sub-fields (header.stamp)")
    echo.add_argument("--full-length", "-f", action="store_true", help="do not truncate arrays, bytes and strings")
    echo.add_argument(
        "--truncate-length",
        "-l",
        type=positive(int),
        default=DEFAULT_TRUNCATE_LENGTH,
        help=f"the length to truncate arrays, bytes and strings to (default: {DEFAULT_TRUNCATE_LENGTH})",
    )
    echo.add_argument("--no-arr", action="store_true", help="don't print array fields of messages")
    echo.add_argument("--no-str", action="store_true", help="don't print string fields of messages")
    echo.add_argument("--flow-style", action="store_true", help="print collections in the flow style")
    echo.add_argument("--filter", dest="filter_expr", default=None, help="Python expression of m (the message): print only where true")
    echo.add_argument("--once", action="store_true", help="print the first message received and then exit")
    echo.add_argument("--count", type=positive(int), default=None, help="stop after this many messages (not in ros2cli)")
    hz = commands.add_parser("hz", help="the rate at which topics are published")
    hz.add_argument("topic", nargs="+", help="names of the topics to listen to")
    hz.add_argument(
        "--window", "-w", type=positive(int), default=10000, metavar="WINDOW", help="messages the statistics cover (default: 10000)"
    )
    hz.add_argument("--filter", dest="filter_expr", default=None, metavar="EXPR", help="only measure messages where EXPR (of m) is true")
    hz.add_argument("--duration", type=positive(float), default=None, help="stop after this many seconds (not in ros2cli)")
    info.add_argument("topic")
    info.add_argument("-v", "--verbose", action="store_true", help="every endpoint, with its QoS")
    for sub in (echo, hz, info, bw, delay):
        sub.add_argument("--timeout", type=positive(float), default=5.0, help="seconds to wait for a publisher (default 5)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def command(node: Node, executor: SingleThreadedExecutor, stop: Stop) -> int:
        try:
            if args.command == "list":
                command_list(node, executor, args)
            elif args.command == "nodes":
                command_nodes(node, executor, args)
            elif args.command == "info":
                command_info(node, executor, args, stop)
            elif args.command == "type":
                return command_type(node, executor, args)
            elif args.command == "find":
                command_find(node, executor, args)
            elif args.command == "echo":
                command_echo(node, executor, args, stop)
            elif args.command == "pub":
                return command_pub(node, executor, args, stop)
            elif args.command == "bw":
                command_bw(node, executor, args, stop)
            elif args.command == "delay":
                command_delay(node, executor, args, stop)
            else:
                command_hz(node, executor, args, stop)
        except StoppedWaitingError:
            return 130
        return 130 if stop else 0

    return run_tool("topic.py", TOOL_NODE, command)
