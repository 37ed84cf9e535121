"""What a replay publishes and when: the bag's messages in log-time order, filtered, remapped, scheduled.

ROS-free, so that the schedule is testable on its own; platoon_nodes.replay
publishes it.
"""

from __future__ import annotations

import enum
import queue
import re
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from platoon_core.bag.file import BagContents, BagError, bag_file, offered_profiles, read_metadata, recorded_topics
from platoon_core.bag.mcapscan import Outline


@dataclass(frozen=True)
class Recorded:
    """One message as recorded: where it goes, its type, when it was logged, its bytes."""

    topic: str
    msgtype: str
    log_time: int
    data: bytes


@dataclass(frozen=True)
class TopicInfo:
    name: str  # as published (after remapping)
    recorded_name: str
    msgtype: str
    qos: dict[str, Any]  # the offered QoS profile recorded in metadata.yaml


def parse_remaps(pairs: list[str]) -> dict[str, str]:
    """'old:=new' pairs to a mapping; a malformed pair is a BagError naming it."""
    remaps = {}
    for pair in pairs:
        old, sep, new = pair.partition(":=")
        if not sep or not old.startswith("/") or not new.startswith("/"):
            raise ValueError(f"--remap must be /old:=/new, got {pair!r}")
        remaps[old] = new
    return remaps


@dataclass(frozen=True)
class Selection:
    """Which topics a replay plays, as ros2 bag play chooses them.

    ``--topics`` names and ``-e/--regex`` select (a topic either names or matches is played; with neither, every
    topic is); ``--exclude-topics`` and ``-x/--exclude-regex`` then take topics out. A regular expression must
    match the whole name, as rosbag2's ``std::regex_match`` does: ``-e '/platoon/.*'``, not ``-e '^/platoon/'``.
    """

    topics: tuple[str, ...] = ()
    regex: str | None = None
    exclude_topics: tuple[str, ...] = ()
    exclude_regex: str | None = None

    def keeps(self, topic: str) -> bool:
        chosen = (not self.topics and not self.regex) or topic in self.topics or bool(self.regex and re.fullmatch(self.regex, topic))
        excluded = topic in self.exclude_topics or bool(self.exclude_regex and re.fullmatch(self.exclude_regex, topic))
        return chosen and not excluded


@dataclass
class Playlist:
    """A bag's messages to replay, read as they are played: in log-time order, the chosen topics, in a time window.

    Memory is bounded whatever the bag's size: :meth:`messages` reads the file batch by batch and holds back only
    the messages that a chunk still to come might precede (its first log time, from :meth:`McapScan.outline`), as
    rosbag2's reader orders a bag by log time. Equal log times keep their order in the file.
    """

    path: Path
    mcap: Path
    topics: dict[str, TopicInfo]  # by the name they are published under
    bag_start: int  # the bag's first and last log time [ns]
    bag_end: int
    first: int  # the window played [ns, log time]
    last: int
    selection: Selection
    remaps: dict[str, str]
    outline: Outline  # each chunk's log-time span, walked once: every pass (and seek) uses it
    truncated: str | None = None  # why the file ends early, once a pass (or the outline) has found out
    held_most: int = 0  # the most messages the last pass held back at once (what bounds its memory)

    def messages(self, start: int | None = None) -> Iterator[Recorded]:
        """One pass over the window from ``start`` (default: its beginning), in log-time order."""
        start = self.first if start is None else max(start, self.first)
        contents = BagContents(self.mcap)
        outline = self.outline
        played = np.zeros(1 << 16, dtype=bool)  # by channel ID: a chosen topic
        names: dict[int, str] = {}
        held = _Held.empty()
        self.held_most = 0
        for channels, batch in contents.batches():
            for channel_id, channel in channels.items():
                if channel_id not in names:
                    names[channel_id] = self.remaps.get(channel.topic, channel.topic)
                    played[channel_id] = self.selection.keeps(channel.topic)
            keep = played[batch.channels] & (batch.log_times >= start) & (batch.log_times <= self.last)
            held = held.joined(batch.log_times[keep], batch.channels[keep], batch.data(keep))
            coming = outline.still_to_come(contents.scan.chunks_read)
            ready, held = held.split(coming)
            self.held_most = max(self.held_most, len(held))
            yield from ready.recorded(names, self.topics)
            if coming is not None and coming > self.last and not len(held):
                break  # the rest of the file is after the window
        yield from held.recorded(names, self.topics)
        self.truncated = self.truncated or contents.truncated


@dataclass(frozen=True)
class _Held:
    """Messages read but not yet played, in log-time order."""

    log_times: npt.NDArray[np.uint64]
    channels: npt.NDArray[np.uint16]
    data: npt.NDArray[np.object_]

    @staticmethod
    def empty() -> _Held:
        return _Held(np.zeros(0, np.uint64), np.zeros(0, np.uint16), np.zeros(0, object))

    def __len__(self) -> int:
        return len(self.log_times)

    def joined(self, log_times: npt.NDArray[np.uint64], channels: npt.NDArray[np.uint16], data: list[bytes]) -> _Held:
        """These and the messages after them in the file, in log-time order (a stable sort keeps the file order of ties)."""
        objects = np.empty(len(data), dtype=object)
        objects[:] = data
        times = np.concatenate((self.log_times, log_times))
        order = np.argsort(times, kind="stable")
        return _Held(times[order], np.concatenate((self.channels, channels))[order], np.concatenate((self.data, objects))[order])

    def split(self, coming: int | None) -> tuple[_Held, _Held]:
        """Those no message still to come can precede (logged no later than ``coming``; all if None), and the rest."""
        cut = len(self) if coming is None else int(np.searchsorted(self.log_times, coming, side="right"))
        return (
            _Held(self.log_times[:cut], self.channels[:cut], self.data[:cut]),
            _Held(self.log_times[cut:], self.channels[cut:], self.data[cut:]),
        )

    def recorded(self, names: dict[int, str], topics: dict[str, TopicInfo]) -> Iterator[Recorded]:
        for channel, log_time, data in zip(self.channels.tolist(), self.log_times.tolist(), self.data.tolist(), strict=True):
            name = names[channel]
            yield Recorded(name, topics[name].msgtype, log_time, data)


def playlist(
    path: Path,
    selection: Selection | None = None,
    remaps: dict[str, str] | None = None,
    start_offset: float = 0.0,
    duration: float | None = None,
    until_ns: int | None = None,
) -> Playlist:
    """What replaying ``path`` plays; a BagError if it is no bag or nothing would be played.

    ``path`` is a bag directory or a bare MCAP file (then each topic's QoS comes from its channel, as rosbag2's
    MCAP plugin records it). Playback starts ``start_offset`` s after the bag's first message, as ros2 bag play's
    does, and ends after ``duration`` s of bag time or at bag time ``until_ns``; given both, at the later of the two,
    as rosbag2's player takes the maximum of its two stop times. A message at the stop time is played.
    """
    selection = selection or Selection()
    remaps = remaps or {}
    recorded: list[dict[str, Any]] = []
    if not path.exists():
        raise BagError(f"{path}: no such bag directory or .mcap file")
    if path.is_file():
        mcap = path
    else:
        mcap, recorded = bag_file(path), recorded_topics(read_metadata(path))
    contents = BagContents(mcap)
    outline = contents.outline()
    if not contents.types:  # cut before its summary, and its channels only inside its chunks: read them there
        for _ in contents.batches():
            pass
    types = {**{str(t.get("name")): str(t.get("type")) for t in recorded}, **contents.types}
    qos = {str(topic.get("name")): (offered_profiles(topic) or [{}])[0] for topic in recorded}
    for topic, text in contents.channel_qos.items():
        qos.setdefault(topic, (offered_profiles({"offered_qos_profiles": text}) or [{}])[0])
    topics = {
        remaps.get(name, name): TopicInfo(remaps.get(name, name), name, msgtype, qos.get(name, {}))
        for name, msgtype in types.items()
        if selection.keeps(name)
    }
    if not topics or not outline.starts.size:
        raise BagError(f"{path}: no message to replay (check --topics, --regex and the excludes)")
    bag_start, bag_end = int(outline.starts.min()), int(outline.ends.max())
    first = bag_start + round(start_offset * 1e9)
    # rosbag2 stops at once for a duration of 0 (its stop time 0), unless a later --playback-until is given
    after_duration = None if duration is None else first + round(duration * 1e9) if duration > 0 else first - 1
    stops = [stop for stop in (after_duration, until_ns) if stop is not None]
    last = min(max(stops), bag_end) if stops else bag_end
    if last < first:
        raise BagError(f"{path}: nothing to replay between --start-offset and --playback-duration / --playback-until")
    return Playlist(path, mcap, topics, bag_start, bag_end, first, last, selection, remaps, outline, contents.truncated)


def load(path: Path, *args: Any, **options: Any) -> tuple[list[Recorded], dict[str, TopicInfo], str | None]:
    """Every message :func:`playlist` would play, at once (for small bags and tests), its topics, and why it is cut short."""
    plan = playlist(path, *args, **options)
    messages = list(plan.messages())
    return messages, plan.topics, plan.truncated


class ReadAhead:
    """The next messages of a pass, read by a thread ahead of the player: at most ``size`` of them wait (rosbag2's
    --read-ahead-queue-size), so memory stays bounded while the disk and the decoder keep ahead of the clock."""

    def __init__(self, plan: Playlist, size: int, start: int | None = None) -> None:
        self.plan, self.size = plan, size
        self._head: Recorded | None = None
        self._have_head = False
        self._queue: queue.Queue[Recorded | None] = queue.Queue(maxsize=size)
        self._cancel = threading.Event()
        threading.Thread(target=self._fill, args=(self._queue, self._cancel, start), daemon=True).start()

    def _fill(self, messages: queue.Queue[Recorded | None], cancel: threading.Event, start: int | None) -> None:
        try:
            for message in self.plan.messages(start):
                if not _put(messages, message, cancel):
                    return
        finally:
            _put(messages, None, cancel)  # the end of the pass (a file that turns out damaged ends there)

    def peek(self, timeout: float) -> Recorded | Ahead | None:
        """The next message; None at the end of the pass; NOT_YET if none was read within ``timeout`` seconds."""
        if not self._have_head:
            try:
                self._head, self._have_head = self._queue.get(timeout=timeout), True
            except queue.Empty:
                return NOT_YET
        return self._head

    def pop(self) -> None:
        """The message :meth:`peek` gave is played: the next one is due."""
        self._have_head = False

    def restart(self, start: int) -> ReadAhead:
        """A new pass from log time ``start`` (a seek); this one's thread stops."""
        self.close()
        return ReadAhead(self.plan, self.size, start)

    def close(self) -> None:
        self._cancel.set()


class Ahead(enum.Enum):
    NOT_YET = "not read yet"


#: What :meth:`ReadAhead.peek` returns while the reading thread has not caught up.
NOT_YET = Ahead.NOT_YET


def _put(messages: queue.Queue[Recorded | None], item: Recorded | None, cancel: threading.Event) -> bool:
    """Wait for room in the queue unless the pass is cancelled; False if it was."""
    while not cancel.is_set():
        try:
            messages.put(item, timeout=0.1)
            return True
        except queue.Full:
            continue
    return False


class Schedule:
    """Wall-clock deadlines of bag times at a rate, with pauses that shift what follows."""

    def __init__(self, bag_start: int, rate: float, wall_start: float) -> None:
        if not rate > 0:
            raise ValueError(f"--rate must be > 0, got {rate}")
        self.bag_start = bag_start
        self.rate = rate
        self.wall_start = wall_start

    def deadline(self, log_time: int) -> float:
        """The wall time [s, monotonic] at which a message logged at ``log_time`` is due."""
        return self.wall_start + (log_time - self.bag_start) / 1e9 / self.rate

    def bag_time(self, wall: float) -> int:
        return self.bag_start + round((wall - self.wall_start) * self.rate * 1e9)

    def shift(self, seconds: float) -> None:
        """Everything after a pause of ``seconds`` is due that much later."""
        self.wall_start += seconds

    def jump(self, bag_time: int, wall: float) -> None:
        """Bag time ``bag_time`` is now (a seek, or a message played by hand while paused)."""
        self.bag_start, self.wall_start = bag_time, wall

    def set_rate(self, rate: float, wall: float) -> None:
        """From ``wall`` on, bag time runs at ``rate`` times the wall clock."""
        if not rate > 0:
            raise ValueError(f"--rate must be > 0, got {rate}")
        self.jump(self.bag_time(wall), wall)
        self.rate = rate


#: The policies of a QoS profile in a ``--qos-profile-overrides-path`` file, with the values ros2bag takes for
#: each (``interpret_dict_as_qos_profile``: rclpy's short keys, in any case).
QOS_POLICIES = {
    "history": ("keep_last", "keep_all", "system_default"),
    "reliability": ("reliable", "best_effort", "system_default", "best_available"),
    "durability": ("volatile", "transient_local", "system_default", "best_available"),
    "liveliness": ("automatic", "manual_by_topic", "system_default", "best_available"),
}
QOS_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
QOS_KEYS = (*QOS_POLICIES, "depth", *QOS_DURATIONS, "avoid_ros_namespace_conventions")


def qos_override(topic: str, profile: Mapping[str, Any]) -> dict[str, Any]:
    """One topic's QoS override, checked by ros2bag's rules and normalised (policies in lower case, durations as
    ``{sec, nsec}``); a ValueError names the topic, the key and what is allowed."""
    checked: dict[str, Any] = {}
    for key, value in profile.items():
        where = f"{topic}: {key}"
        if key in QOS_POLICIES:
            if not isinstance(value, str) or value.lower() not in QOS_POLICIES[key]:
                raise ValueError(f"{where}: must be one of {', '.join(QOS_POLICIES[key])}, got {value!r}")
            checked[key] = value.lower()
        elif key == "depth":
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{where}: must be an integer >= 0, got {value!r}")
            checked[key] = value
        elif key in QOS_DURATIONS:
            checked[key] = _qos_duration(where, value)
        elif key == "avoid_ros_namespace_conventions":
            if not isinstance(value, bool):
                raise ValueError(f"{where}: must be true or false, got {value!r}")
            checked[key] = value
        else:
            raise ValueError(f"{topic}: unexpected key {key!r} for a QoS profile; the keys are {', '.join(QOS_KEYS)}")
    return checked


def _qos_duration(where: str, value: Any) -> dict[str, int]:
    """A duration policy as ros2bag takes it: both ``sec`` and ``nsec``, integers, not negative in total."""
    if not isinstance(value, Mapping) or set(value) != {"sec", "nsec"}:
        raise ValueError(f"{where}: must give both seconds (sec) and nanoseconds (nsec), got {value!r}")
    sec, nsec = value["sec"], value["nsec"]
    if any(isinstance(v, bool) or not isinstance(v, int) for v in (sec, nsec)):
        raise ValueError(f"{where}: sec and nsec must be integers, got {value!r}")
    if sec * 1_000_000_000 + nsec < 0:
        raise ValueError(f"{where}: may not be a negative duration, got {value!r}")
    return {"sec": sec, "nsec": nsec}
