"""replay_bag: republish a recorded run onto the ROS 2 graph, like `ros2 bag play`.

The serialized messages go out as they were recorded (never decoded), in
log-time order, on publishers with the QoS each topic was recorded with, at the
recorded pace scaled by --rate; the bag is read as it plays, a bounded queue
ahead (--read-ahead-queue-size). The node is rosbag2_player with rosbag2's
control services (rosbag2_interfaces: pause, resume, toggle_paused, is_paused,
get_rate, set_rate, play, play_next, burst, seek, stop) and key bindings
(space: pause/resume, right arrow: next message, up/down: rate +/- 0.1).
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
from collections.abc import Callable
from pathlib import Path
from typing import Any

import rclpy
import yaml
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbag2_interfaces import srv
from rosgraph_msgs.msg import Clock

from platoon_core.bag.file import BagError
from platoon_core.bag.playback import (
    QOS_DURATIONS,
    Playlist,
    ReadAhead,
    Recorded,
    Schedule,
    Selection,
    parse_remaps,
    playlist,
    qos_override,
)
from platoon_core.cli.argtypes import positive, regex
from platoon_core.common.yamltext import DuplicateKeyError, read_yaml
from platoon_nodes import foxglove_bridge, topics
from platoon_nodes.foxglove_bridge import FoxgloveBridge
from platoon_nodes.lean import lean_node
from platoon_nodes.process import Stop

#: The node's name: ros2 bag play's, so its services are where a user of rosbag2 looks for them.
NODE_NAME = "rosbag2_player"
#: How long play_next waits for the read-ahead to deliver the next message [s].
READ_AHEAD_WAIT = 5.0
KEY_UP, KEY_DOWN, KEY_RIGHT = "\x1b[A", "\x1b[B", "\x1b[C"


def message_class(msgtype: str) -> Any:
    """'pkg/msg/Name' to the generated rclpy class (the type support a raw publisher needs)."""
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def recorded_profile(qos: dict[str, Any]) -> QoSProfile:
    """The QoS a topic was recorded with, or as its override gives it (reliable, volatile, depth 10 where neither
    says; a duration that is infinite or zero, and a policy given as system_default, stay rmw's default)."""
    profile = QoSProfile(
        history=HistoryPolicy.KEEP_ALL if qos.get("history") == "keep_all" else HistoryPolicy.KEEP_LAST,
        depth=int(qos.get("depth") or 10),
        reliability=ReliabilityPolicy.BEST_EFFORT if qos.get("reliability") == "best_effort" else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.get("durability") == "transient_local" else DurabilityPolicy.VOLATILE,
    )
    for policy, kind in (("reliability", ReliabilityPolicy), ("durability", DurabilityPolicy), ("liveliness", LivelinessPolicy)):
        if qos.get(policy) in ("system_default", "best_available", "manual_by_topic"):
            setattr(profile, policy, kind.get_from_short_key(qos[policy]))
    for name in QOS_DURATIONS:
        if isinstance(value := qos.get(name), dict) and 0 < (ns := value["sec"] * 1_000_000_000 + value["nsec"]) < INFINITE_NS:
            setattr(profile, name, Duration(nanoseconds=ns))
    return profile


#: rmw's infinite duration ({sec: 9223372036, nsec: 854775807}, as rosbag2 records it): the default.
INFINITE_NS = 2**63 - 1


class Player:
    """Publishes a playlist on schedule, controlled as rosbag2's player is: services, keyboard, rate, seek, burst."""

    def __init__(self, plan: Playlist, args: argparse.Namespace) -> None:
        self.plan = plan
        self.args = args
        self.node = lean_node(NODE_NAME, "/")
        self.publishers = {
            name: self.node.create_publisher(message_class(info.msgtype), name, recorded_profile(info.qos))
            for name, info in plan.topics.items()
        }
        self.clock = self.node.create_publisher(Clock, topics.CLOCK_TOPIC, topics.clock_qos()) if args.clock else None
        # the live view plays on the bag's clock, whatever --clock says: its plots use the header stamps, which are the log times
        served = [(name, info.msgtype) for name, info in plan.topics.items()]
        self.bridge = FoxgloveBridge(args.foxglove, served, sim_time=True) if args.foxglove else None
        self.paused = threading.Event()
        if args.start_paused:
            self.paused.set()
        self.stopped = threading.Event()
        # held while a message is taken from the read-ahead and published: by the play loop, or by a service
        # (play_next, burst, seek) that takes over the head of the queue, as rosbag2's player does
        self.lock = threading.RLock()
        self.schedule = Schedule(plan.first, args.rate, time.monotonic())
        self.reader = ReadAhead(plan, args.read_ahead_queue_size)
        self.published = 0
        self.last_played = plan.first
        self._services()

    # ---------------------------------------------------------------- control

    def _services(self) -> None:
        """rosbag2's player services (rosbag2_interfaces), under this node's name: /rosbag2_player/pause, ..."""

        def empty(action: Callable[[], object]) -> Callable[[Any, Any], Any]:
            def call(_request: Any, response: Any) -> Any:
                action()
                return response

            return call

        def answer(field: str, value: Callable[[Any], object]) -> Callable[[Any, Any], Any]:
            def call(request: Any, response: Any) -> Any:
                setattr(response, field, value(request))
                return response

            return call

        node = self.node
        node.create_service(srv.Pause, "~/pause", empty(self.paused.set))
        node.create_service(srv.Resume, "~/resume", empty(self.resume))
        node.create_service(srv.TogglePaused, "~/toggle_paused", empty(self.toggle))
        node.create_service(srv.IsPaused, "~/is_paused", answer("paused", lambda _: self.paused.is_set()))
        node.create_service(srv.GetRate, "~/get_rate", answer("rate", lambda _: self.schedule.rate))
        node.create_service(srv.SetRate, "~/set_rate", answer("success", lambda request: self.set_rate(request.rate)))
        # a playback is always running while this process is up (it exits at the end, as ros2 bag play does)
        node.create_service(srv.Play, "~/play", answer("success", lambda _: False))
        node.create_service(srv.PlayNext, "~/play_next", answer("success", lambda _: self.play_next()))
        node.create_service(srv.Burst, "~/burst", answer("actually_burst", lambda request: self.burst(request.num_messages)))
        node.create_service(
            srv.Seek, "~/seek", answer("success", lambda request: self.seek(request.time.sec * 10**9 + request.time.nanosec))
        )
        node.create_service(srv.Stop, "~/stop", empty(self.stop))

    def resume(self) -> None:
        self.paused.clear()

    def toggle(self) -> None:
        self.resume() if self.paused.is_set() else self.paused.set()

    def stop(self) -> None:
        self.stopped.set()
        self.paused.clear()

    def set_rate(self, rate: float) -> bool:
        """False (and nothing changes) unless ``rate`` > 0, as rosbag2's set_rate."""
        if not (math.isfinite(rate) and rate > 0):
            return False
        with self.lock:
            self.schedule.set_rate(rate, time.monotonic())
        return True

    def play_next(self) -> bool:
        """While paused, publish the next message now; False if not paused or nothing is left."""
        if not self.paused.is_set():
            return False
        with self.lock:
            message = self.reader.peek(timeout=READ_AHEAD_WAIT)
            if not isinstance(message, Recorded):
                return False
            self._publish(message)
            self.schedule.jump(message.log_time, time.monotonic())  # on resume, time goes on from this message
        return True

    def burst(self, count: int) -> int:
        """While paused, publish the next ``count`` messages (0: all that are left) at once; how many were."""
        played = 0
        while (count == 0 or played < count) and self.play_next():
            played += 1
        return played

    def seek(self, log_time: int) -> bool:
        """Go on from bag time ``log_time`` (clamped to the window played); paused stays paused."""
        with self.lock:
            log_time = min(max(log_time, self.plan.first), self.plan.last)
            self.reader = self.reader.restart(log_time)
            self.schedule.jump(log_time, time.monotonic())
        return True

    def keyboard(self, key: str) -> None:
        """rosbag2's key bindings: space pauses and resumes, right arrow plays the next message, up/down change the rate by 0.1."""
        if key == " ":
            self.toggle()
        elif key == KEY_RIGHT:
            self.play_next()
        elif key in (KEY_UP, KEY_DOWN):
            self.set_rate(self.schedule.rate + (0.1 if key == KEY_UP else -0.1))

    # ---------------------------------------------------------------- playing

    def wait_for_subscribers(self, timeout: float, stop: Stop) -> None:
        """Until every publisher has matched a subscription, or ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not stop and time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in self.publishers.values()):
            time.sleep(0.05)

    def play(self, stop: Stop) -> None:
        """Every pass (one, or until stopped with --loop), each after --delay.

        A pass that published nothing ends the loop: the window holds no message of the chosen topics, so every
        pass after it would end at once, and the loop would spin on the CPU playing nothing.
        """
        while not (stop or self.stopped.is_set()):
            time.sleep(self.args.delay)
            with self.lock:
                self.schedule.jump(self.plan.first, time.monotonic())
            before = self.published
            if not self.play_once(stop) or not self.args.loop:
                return
            if self.published == before:
                print(f"replay_bag.py: warning: {self.plan.path} has no message of the chosen topics to play; not looping", file=sys.stderr)
                return
            with self.lock:
                self.reader = self.reader.restart(self.plan.first)

    def play_once(self, stop: Stop) -> bool:
        """One pass over the playlist; False if stopped."""
        last_progress = 0.0
        last_clock = -math.inf
        shown_paused = False  # the progress line says so once a pause begins (as rosbag2's progress bar does)
        while not (stop or self.stopped.is_set()):
            now = time.monotonic()
            if self.paused.is_set():
                if not shown_paused:
                    self._progress()
                    shown_paused = True
                time.sleep(0.01)
                self.schedule.shift(time.monotonic() - now)
                continue
            shown_paused = False
            with self.lock:
                message = self.reader.peek(timeout=0.01)
                if message is None:
                    self._progress()
                    return True
                if self.clock is not None and now - last_clock >= 1.0 / self.args.clock:
                    self._publish_clock(self.schedule.bag_time(now))
                    last_clock = now
                if not isinstance(message, Recorded):
                    continue  # the read-ahead has not caught up
                due = self.schedule.deadline(message.log_time)
                if now >= due:
                    self._publish(message)
            if now < due:
                time.sleep(min(due - now, 0.01))
            elif now - last_progress > 0.2:
                self._progress()
                last_progress = now
        return False

    def _publish(self, message: Recorded) -> None:
        self.publishers[message.topic].publish(message.data)
        if self.bridge is not None:
            self.bridge.time(message.log_time)
            self.bridge.forward(message.topic, message.log_time, message.data)
        self.reader.pop()
        self.published += 1
        self.last_played = message.log_time

    def _publish_clock(self, bag_time: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(bag_time, 1_000_000_000)
        assert self.clock is not None
        self.clock.publish(msg)

    def _progress(self) -> None:
        if self.args.quiet:
            return
        start, end = self.plan.first, self.plan.last
        state = "PAUSED" if self.paused.is_set() else "RUNNING"
        done = (self.last_played - start) / max(end - start, 1)
        elapsed, total = (self.last_played - start) / 1e9, (end - start) / 1e9
        text = f"[{state}]  Bag Time {self.last_played / 1e9:.6f}  Duration {elapsed:.3f}/{total:.3f}  Progress {done:.0%}"
        text += f"  ({self.published} messages)"
        sys.stderr.write(("\r" + text) if sys.stderr.isatty() else text + "\n")
        sys.stderr.flush()


def build_parser() -> argparse.ArgumentParser:
    """ros2 bag play's flags (kilted), for what a platoon replay needs, and a few of its own."""
    parser = argparse.ArgumentParser(prog="replay_bag.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag_path", metavar="BAG", help="a bag directory (metadata.yaml and MCAP) or a bare .mcap file")
    parser.add_argument("-r", "--rate", type=float, default=1.0, help="rate at which to play back messages; > 0 (default 1)")
    parser.add_argument("--topics", nargs="+", default=[], metavar="topic", help="space-delimited list of topics to play")
    parser.add_argument(
        "-e",
        "--regex",
        type=regex,
        default=None,
        help="play only topics whose whole name matches this regular expression (as std::regex_match)",
    )
    parser.add_argument(
        "-x", "--exclude-regex", type=regex, default=None, help="do not play topics whose whole name matches this regular expression"
    )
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
    parser.add_argument(
        "--read-ahead-queue-size",
        type=positive(int),
        default=1000,
        help="size of the message queue read ahead of playback; larger holds more in memory (default 1000)",
    )
    parser.add_argument("--disable-keyboard-controls", action="store_true", help="no keyboard controls (space, arrows)")
    parser.add_argument("-p", "--start-paused", action="store_true", help="start paused (space: resume, right arrow: one message)")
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
        overrides = read_yaml(path)
    except DuplicateKeyError as error:
        raise ValueError(f"--qos-profile-overrides-path: {path}: {error}") from error
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise ValueError(f"--qos-profile-overrides-path: cannot read {path}: {error}") from error
    if not isinstance(overrides, dict) or not all(isinstance(t, str) and isinstance(p, dict) for t, p in overrides.items()):
        raise ValueError(f"--qos-profile-overrides-path: {path} must map topic names to QoS profiles")
    try:
        return {topic: qos_override(topic, profile) for topic, profile in overrides.items()}
    except ValueError as error:
        raise ValueError(f"--qos-profile-overrides-path: {path}: {error}") from error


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
        plan = playlist(Path(args.bag_path), selection, remaps, args.start_offset, duration, until_ns)
        plan.topics = {name: dataclasses.replace(info, qos={**info.qos, **overrides.get(name, {})}) for name, info in plan.topics.items()}
    except (BagError, ValueError) as error:
        print(f"replay_bag.py: error: {error}", file=sys.stderr)
        return 2
    warned = plan.truncated  # the outline found the cut; damage inside a chunk is found only as it is read
    if warned:
        print(f"replay_bag.py: warning: the bag is cut short ({warned}); replaying what it holds", file=sys.stderr)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = Stop()
    player = Player(plan, args)
    executor = SingleThreadedExecutor()
    executor.add_node(player.node)
    finished = threading.Event()
    spinner = threading.Thread(target=lambda: _spin(executor, finished), daemon=True)
    spinner.start()
    terminal = _Keyboard(player) if sys.stdin.isatty() and not args.disable_keyboard_controls else None
    try:
        player.wait_for_subscribers(args.wait_for_subscribers, stop)
        player.play(stop)
    finally:
        player.reader.close()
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
    if plan.truncated and not warned:
        print(f"replay_bag.py: warning: the bag is cut short ({plan.truncated}); replayed what it holds", file=sys.stderr)
    print(f"replayed {player.published} messages from {args.bag_path}")
    return 130 if stop else 0


def _spin(executor: SingleThreadedExecutor, finished: threading.Event) -> None:
    while not finished.is_set():
        executor.spin_once(timeout_sec=0.05)


class _Keyboard:
    """Keys from a terminal, read in a thread and handed to :meth:`Player.keyboard`."""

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
                key = sys.stdin.read(1)
                if key == "\x1b":  # an arrow: ESC [ A..D
                    key += sys.stdin.read(2)
                player.keyboard(key)

    def close(self) -> None:
        self.running = False
        self.thread.join(timeout=1)
        termios.tcsetattr(sys.stdin, termios.TCSADRAIN, self.saved)
