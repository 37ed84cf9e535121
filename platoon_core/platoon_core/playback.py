"""What a replay publishes and when: the bag's messages in log-time order, filtered, remapped, scheduled.

ROS-free, so that the schedule is testable on its own; platoon_nodes.replay
publishes it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from platoon_core.bagread import BagContents, BagError, bag_file, offered_profiles, read_metadata, recorded_topics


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
    topic is); ``--exclude-topics`` and ``-x/--exclude-regex`` then take topics out.
    """

    topics: tuple[str, ...] = ()
    regex: str | None = None
    exclude_topics: tuple[str, ...] = ()
    exclude_regex: str | None = None

    def keeps(self, topic: str) -> bool:
        chosen = (not self.topics and not self.regex) or topic in self.topics or bool(self.regex and re.search(self.regex, topic))
        excluded = topic in self.exclude_topics or bool(self.exclude_regex and re.search(self.exclude_regex, topic))
        return chosen and not excluded


def load(
    path: Path,
    selection: Selection | None = None,
    remaps: dict[str, str] | None = None,
    start_offset: float = 0.0,
    duration: float | None = None,
    until_ns: int | None = None,
) -> tuple[list[Recorded], dict[str, TopicInfo], str | None]:
    """The messages to replay (sorted by log time), the topics they go to, and why the file was cut short (if it was).

    ``path`` is a bag directory or a bare MCAP file (then each topic's QoS comes from its channel, as rosbag2's
    MCAP plugin records it). Playback starts ``start_offset`` s into the bag and ends after ``duration`` s of bag
    time or at bag time ``until_ns``, whichever comes first.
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
    messages = [
        Recorded(remaps.get(topic, topic), msgtype, log_time, data)
        for topic, msgtype, log_time, data in contents.messages()
        if selection.keeps(topic)
    ]
    if not messages:
        raise BagError(f"{path}: no message to replay (check --topics, --regex and the excludes)")
    messages.sort(key=lambda m: m.log_time)  # stable: the recorded order among equal stamps is kept
    first = messages[0].log_time + round(start_offset * 1e9)
    last = min(
        first + round(duration * 1e9) if duration is not None else math.inf,
        until_ns if until_ns is not None else math.inf,
    )
    messages = [m for m in messages if first <= m.log_time <= last]
    if not messages:
        raise BagError(f"{path}: nothing to replay between --start-offset and --playback-duration / --playback-until")
    qos = {str(topic.get("name")): (offered_profiles(topic) or [{}])[0] for topic in recorded}
    for topic, text in contents.channel_qos.items():
        qos.setdefault(topic, (offered_profiles({"offered_qos_profiles": text}) or [{}])[0])
    inverse = {new: old for old, new in remaps.items()}
    topics = {
        m.topic: TopicInfo(m.topic, inverse.get(m.topic, m.topic), m.msgtype, qos.get(inverse.get(m.topic, m.topic), {})) for m in messages
    }
    return messages, topics, contents.truncated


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
