"""replay_bag: republish a recorded run onto the ROS 2 graph, like `ros2 bag play`.

The serialized messages go out as they were recorded (never decoded), on
publishers with the QoS each topic was recorded with, at the recorded pace
scaled by --rate. Pause, resume and step from the keyboard (space, s) or the
services ~/pause, ~/resume, ~/toggle_paused and ~/play_next (std_srvs/Trigger).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import math
import select
import sys
import termios
import threading
import time
import tty
from pathlib import Path
from typing import Any

import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from platoon_core.argtypes import positive, regex
from platoon_core.bagread import BagError
from platoon_core.playback import Recorded, Schedule, Selection, TopicInfo, load, parse_remaps
from platoon_nodes import foxglove_bridge, topics
from platoon_nodes.foxglove_bridge import FoxgloveBridge
from platoon_nodes.lean import lean_node
from platoon_nodes.process import Stop


def message_class(msgtype: str) -> Any:
    """'pkg/msg/Name' to the generated rclpy class (the type support a raw publisher needs)."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def recorded_profile(qos: dict[str, Any]) -> QoSProfile:
    """The QoS a topic was recorded with (reliable, volatile, depth 10 where the bag says nothing)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if qos.get("history") == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=int(qos.get("depth") or 10),
        reliability=ReliabilityPolicy.BEST_EFFORT if qos.get("reliability") == "best_effort" else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.get("durability") == "transient_local" else DurabilityPolicy.VOLATILE,
    )


class Player:
    """Publishes a list of recorded messages on schedule; pausable from services or the keyboard."""

    def __init__(self, messages: list[Recorded], topic_info: dict[str, TopicInfo], args: argparse.Namespace) -> None:
        self.messages = messages
        self.args = args
        self.node = lean_node("replay_bag", "/")
        self.publishers = {
            name: self.node.create_publisher(message_class(info.msgtype), name, recorded_profile(info.qos))
            for name, info in topic_info.items()
        }
        self.clock = self.node.create_publisher(Clock, topics.CLOCK_TOPIC, topics.clock_qos()) if args.clock else None
        # the live view plays on the bag's clock, whatever --clock says: its plots use the header stamps, which are the log times
        self.bridge = FoxgloveBridge(args.foxglove, sim_time=True) if args.foxglove else None
        for name, info in topic_info.items():
            if self.bridge is not None:
                self.bridge.add_topic(name, info.msgtype)
        self.paused = threading.Event()
        self.step_requests = 0
        self.lock = threading.Lock()
        if args.start_paused:
            self.paused.set()
        for name, handler in (
            ("pause", self.pause),
            ("resume", self.resume),
            ("toggle_paused", self.toggle),
            ("play_next", self.play_next),
        ):
            self.node.create_service(Trigger, f"~/{name}", self._service(handler))
        self.published = 0

    # ---------------------------------------------------------------- control

    @staticmethod
    def _service(handler: Any) -> Any:
        def call(_request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            response.success, response.message = handler()
            return response

        return call

    def pause(self) -> tuple[bool, str]:
        self.paused.set()
        return True, "paused"

    def resume(self) -> tuple[bool, str]:
        self.paused.clear()
        return True, "playing"

    def toggle(self) -> tuple[bool, str]:
        return self.resume() if self.paused.is_set() else self.pause()

    def play_next(self) -> tuple[bool, str]:
        if not self.paused.is_set():
            return False, "play_next works while paused"
        with self.lock:
            self.step_requests += 1
        return True, "stepping one message"

    def keyboard(self, key: str) -> None:
        if key == " ":
            self.toggle()
        elif key == "s":
            self.play_next()

    # ---------------------------------------------------------------- playing

    def wait_for_subscribers(self, timeout: float, stop: Stop) -> None:
        """Until every publisher has matched a subscription, or ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not stop and time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in self.publishers.values()):
            time.sleep(0.05)

    def play_once(self, stop: Stop) -> bool:
        """One pass over the messages; False if stopped."""
        schedule = Schedule(self.messages[0].log_time, self.args.rate, time.monotonic())
        last_progress = 0.0
        last_clock = -math.inf
        for index, message in enumerate(self.messages):
            while True:
                if stop:
                    return False
                if self.paused.is_set():
                    with self.lock:
                        if self.step_requests:
                            self.step_requests -= 1
                            break
                    paused_at = time.monotonic()
                    time.sleep(0.01)
                    schedule.shift(time.monotonic() - paused_at)
                    continue
                now = time.monotonic()
                due = schedule.deadline(message.log_time)
                if self.clock is not None and now - last_clock >= 1.0 / self.args.clock:
                    self._publish_clock(schedule.bag_time(now))
                    last_clock = now
                if now >= due:
                    break
                time.sleep(min(due - now, 0.01))
            self.publishers[message.topic].publish(message.data)
            if self.bridge is not None:
                self.bridge.time(message.log_time)
                self.bridge.forward(message.topic, message.log_time, message.data)
            self.published += 1
            if time.monotonic() - last_progress > 0.2 or index == len(self.messages) - 1:
                self._progress(message, index)
                last_progress = time.monotonic()
        return True

    def _publish_clock(self, bag_time: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(bag_time, 1_000_000_000)
        assert self.clock is not None
        self.clock.publish(msg)

    def _progress(self, message: Recorded, index: int) -> None:
        if self.args.quiet:
            return
        start, end = self.messages[0].log_time, self.messages[-1].log_time
        state = "PAUSED" if self.paused.is_set() else "RUNNING"
        done = (message.log_time - start) / max(end - start, 1)
        elapsed, total = (message.log_time - start) / 1e9, (end - start) / 1e9
        text = f"[{state}]  Bag Time {message.log_time / 1e9:.6f}  Duration {elapsed:.3f}/{total:.3f}  Progress {done:.0%}"
        text += f"  ({index + 1}/{len(self.messages)} messages)"
        sys.stderr.write(("\r" + text) if sys.stderr.isatty() else text + "\n")
        sys.stderr.flush()


def build_parser() -> argparse.ArgumentParser:
    """ros2 bag play's flags (kilted), for what a platoon replay needs, and a few of its own."""
    parser = argparse.ArgumentParser(prog="replay_bag.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag_path", metavar="BAG", help="a bag directory (metadata.yaml and MCAP) or a bare .mcap file")
    parser.add_argument("-r", "--rate", type=float, default=1.0, help="rate at which to play back messages; > 0 (default 1)")
    parser.add_argument("--topics", nargs="+", default=[], metavar="topic", help="space-delimited list of topics to play")
    parser.add_argument("-e", "--regex", type=regex, default=None, help="play only topics that match this regular expression")
    parser.add_argument("-x", "--exclude-regex", type=regex, default=None, help="do not play topics that match this regular expression")
    parser.add_argument("--exclude-topics", nargs="+", default=[], metavar="topic", help="space-delimited list of topics not to play")
    parser.add_argument(
        "--qos-profile-overrides-path", default=None, metavar="FILE", help="YAML file of QoS profiles by topic, as ros2 bag play reads it"
    )
    parser.add_argument("-l", "--loop", action="store_true", help="play again from the start at the end")
    parser.add_argument("-m", "--remap", nargs="+", default=[], metavar="OLD:=NEW", help="topics to remap, as old:=new")
    parser.add_argument(
        "--clock",
        type=positive(float),
        nargs="?",
        const=40.0,
        default=0.0,
        metavar="HZ",
        help="publish /clock at this rate (40 Hz if no value is given) from the bag's time; the recorded /clock is then not played",
    )
    parser.add_argument("-d", "--delay", type=float, default=0.0, help="seconds to sleep before playing (each loop; default 0)")
    parser.add_argument("--playback-duration", type=float, default=-1.0, help="seconds of the bag to play; negative: all (default -1)")
    until = parser.add_mutually_exclusive_group()
    until.add_argument("--playback-until-sec", type=float, default=-1.0, help="play until this bag time [s]; negative: to the end")
    until.add_argument("--playback-until-nsec", type=int, default=-1, help="play until this bag time [ns]; negative: to the end")
    parser.add_argument("--disable-keyboard-controls", action="store_true", help="no keyboard controls (space, s)")
    parser.add_argument("-p", "--start-paused", action="store_true", help="start paused (space: resume, s: one message)")
    parser.add_argument("--start-offset", type=float, default=0.0, help="start this many seconds into the bag")
    parser.add_argument(
        "--wait-for-subscribers",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="before playing, wait up to this long until every replayed topic has a matched subscriber (not in ros2 bag play)",
    )
    foxglove_bridge.add_argument(parser, "the replay")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    return parser


def qos_overrides(path: str | None) -> dict[str, dict[str, Any]]:
    """--qos-profile-overrides-path: {topic: profile}, the file ros2 bag play reads (policies by name, depth)."""
    if path is None:
        return {}
    try:
        overrides = yaml.safe_load(Path(path).read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise ValueError(f"--qos-profile-overrides-path: cannot read {path}: {error}") from error
    if not isinstance(overrides, dict) or not all(isinstance(t, str) and isinstance(p, dict) for t, p in overrides.items()):
        raise ValueError(f"--qos-profile-overrides-path: {path} must map topic names to QoS profiles")
    return overrides


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (math.isfinite(args.rate) and args.rate > 0):
        parser.error(f"argument -r/--rate: must be > 0, got {args.rate}")
    if (problem := foxglove_bridge.check_port(args.foxglove)) is not None:
        parser.error(f"argument --foxglove: {problem}")
    for name in ("start_offset", "delay", "wait_for_subscribers"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0):
            parser.error(f"argument --{name.replace('_', '-')}: must be >= 0, got {value}")
    for name in ("playback_duration", "playback_until_sec"):
        if not math.isfinite(getattr(args, name)):
            parser.error(f"argument --{name.replace('_', '-')}: must be a number of seconds, got {getattr(args, name)}")
    until_ns = args.playback_until_nsec if args.playback_until_nsec >= 0 else None
    if args.playback_until_sec >= 0:
        until_ns = round(args.playback_until_sec * 1e9)
    try:
        remaps = parse_remaps(args.remap)
        overrides = qos_overrides(args.qos_profile_overrides_path)
        # with --clock the recorded /clock is not played: the player's own is the time source
        excluded = (*args.exclude_topics, *(["/clock"] if args.clock else []))
        selection = Selection(tuple(args.topics), args.regex, excluded, args.exclude_regex)
        duration = args.playback_duration if args.playback_duration >= 0 else None
        messages, topic_info, truncated = load(Path(args.bag_path), selection, remaps, args.start_offset, duration, until_ns)
        topic_info = {name: dataclasses.replace(info, qos={**info.qos, **overrides.get(name, {})}) for name, info in topic_info.items()}
    except (BagError, ValueError) as error:
        print(f"replay_bag.py: error: {error}", file=sys.stderr)
        return 2
    if truncated:
        print(f"replay_bag.py: warning: the bag is cut short ({truncated}); replaying what it holds", file=sys.stderr)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = Stop()
    player = Player(messages, topic_info, args)
    executor = SingleThreadedExecutor()
    executor.add_node(player.node)
    finished = threading.Event()
    spinner = threading.Thread(target=lambda: _spin(executor, finished), daemon=True)
    spinner.start()
    terminal = _Keyboard(player) if sys.stdin.isatty() and not args.disable_keyboard_controls else None
    try:
        player.wait_for_subscribers(args.wait_for_subscribers, stop)
        time.sleep(args.delay)
        while player.play_once(stop) and args.loop:
            pass
    finally:
        if terminal is not None:
            terminal.close()
        finished.set()
        spinner.join(timeout=2)
        player.node.destroy_node()
        if player.bridge is not None:
            player.bridge.close()
        rclpy.shutdown()
        if not args.quiet:
            sys.stderr.write("\n")
    print(f"replayed {player.published} messages from {args.bag_path}")
    return 130 if stop else 0


def _spin(executor: SingleThreadedExecutor, finished: threading.Event) -> None:
    while not finished.is_set():
        executor.spin_once(timeout_sec=0.05)


class _Keyboard:
    """Single keys from a terminal, read in a thread: space pauses/resumes, s steps."""

    def __init__(self, player: Player) -> None:
        self.saved = termios.tcgetattr(sys.stdin)
        tty.setcbreak(sys.stdin.fileno())
        self.running = True
        self.thread = threading.Thread(target=self._read, args=(player,), daemon=True)
        self.thread.start()

    def _read(self, player: Player) -> None:
        while self.running:
            ready, _, _ = select.select([sys.stdin], [], [], 0.1)
            if ready:
                player.keyboard(sys.stdin.read(1))

    def close(self) -> None:
        self.running = False
        self.thread.join(timeout=1)
        termios.tcsetattr(sys.stdin, termios.TCSADRAIN, self.saved)
