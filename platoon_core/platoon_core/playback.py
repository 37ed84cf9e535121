"""What a replay publishes and when: the bag's messages in log-time order, filtered, remapped, scheduled.

ROS-free, so that the schedule is testable on its own; platoon_nodes.replay
publishes it.
"""

from __future__ import annotations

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


def load(
    directory: Path,
    include: str | None = None,
    exclude: str | None = None,
    remaps: dict[str, str] | None = None,
    start_offset: float = 0.0,
) -> tuple[list[Recorded], dict[str, TopicInfo], str | None]:
    """The messages to replay (sorted by log time), the topics they go to, and why the file was cut short (if it was)."""
    metadata = read_metadata(directory)
    qos: dict[str, dict[str, Any]] = {}
    for topic in recorded_topics(metadata):
        qos[str(topic.get("name"))] = (offered_profiles(topic) or [{}])[0]
    keep_pattern = re.compile(include) if include else None
    drop_pattern = re.compile(exclude) if exclude else None
    remaps = remaps or {}
    contents = BagContents(bag_file(directory))
    messages = [
        Recorded(remaps.get(topic, topic), msgtype, log_time, data)
        for topic, msgtype, log_time, data in contents.messages()
        if (keep_pattern is None or keep_pattern.search(topic)) and not (drop_pattern and drop_pattern.search(topic))
    ]
    if not messages:
        raise BagError(f"{directory}: no message to replay (check --topics / --exclude)")
    messages.sort(key=lambda m: m.log_time)  # stable: the recorded order among equal stamps is kept
    first = messages[0].log_time + round(start_offset * 1e9)
    messages = [m for m in messages if m.log_time >= first]
    if not messages:
        raise BagError(f"{directory}: --start-offset {start_offset} s is past the end of the bag")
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
