"""The rules a ROS 2 kilted install applies to a bag, ported from rosbag2's source, as a strict check.

rosbag2 is not on PyPI, so its rules are restated here from the code that
applies them (ros2/rosbag2, rolling at 25304dd, from which kilted branched):

- ``rosbag2_storage/include/rosbag2_storage/yaml.hpp``: how ``ros2 bag info`` and
  ``ros2 bag play`` decode metadata.yaml (``convert<BagMetadata>::decode``). A
  field of the wrong YAML kind throws YAML's "bad conversion" and the bag is
  refused; for version 9, ``offered_qos_profiles`` must be a sequence.
- ``rosbag2_storage/src/rosbag2_storage/qos.cpp``: a version-9 QoS profile has its
  policies by name (rmw's ``*_from_str``) and durations as ``sec``/``nsec``.
- ``rosbag2_storage_mcap/src/mcap_storage.cpp``: the MCAP file has profile
  ``ros2``, ``ros2msg`` schemas named by type, ``cdr`` channels whose metadata
  holds ``offered_qos_profiles`` and ``topic_type_hash``, and a metadata record
  ``rosbag2`` whose ``serialized_metadata`` is the bag's metadata (written by
  ``update_metadata`` on close).

The channels' ``topic_type_hash`` is what rosbag2 writes, though its reader
does not need it (rosbags' writer leaves it out). Beyond the decoder, the counts and times of metadata.yaml must be those of the
file (what ``ros2 bag info`` prints comes from metadata.yaml, what ``play``
does from the file).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader

#: rmw's names of the policies (rmw/src/qos_string_conversions.c), as rosbag2 9 writes and reads them.
POLICIES = {
    "history": {"system_default", "keep_last", "keep_all", "unknown"},
    "reliability": {"system_default", "reliable", "best_effort", "unknown", "best_available"},
    "durability": {"system_default", "transient_local", "volatile", "unknown", "best_available"},
    "liveliness": {"system_default", "automatic", "manual_by_topic", "unknown", "best_available"},
}
DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
TYPE_HASH = re.compile(r"RIHS01_[0-9a-f]{64}")
UINT64 = range(2**64)


class Violations:
    """The rules a bag breaks, each with where."""

    def __init__(self) -> None:
        self.found: list[str] = []

    def check(self, condition: bool, where: str, rule: str) -> bool:
        if not condition:
            self.found.append(f"{where}: {rule}")
        return condition

    def uint(self, node: Any, where: str) -> bool:
        return self.check(isinstance(node, int) and not isinstance(node, bool) and node in UINT64, where, "must be an unsigned integer")

    def string(self, node: Any, where: str) -> bool:
        return self.check(isinstance(node, str), where, "must be a string")

    def mapping(self, node: Any, where: str) -> bool:
        return self.check(isinstance(node, dict), where, "must be a mapping")

    def sequence(self, node: Any, where: str) -> bool:
        return self.check(isinstance(node, list), where, "must be a sequence")


def check_profile(v: Violations, profile: Any, where: str) -> None:
    """convert<rclcpp::QoS>::decode, version 9."""
    if not v.mapping(profile, where):
        return
    for policy, names in POLICIES.items():
        v.check(profile.get(policy) in names, f"{where}.{policy}", f"must be one of {sorted(names)}, got {profile.get(policy)!r}")
    if profile.get("history") == "keep_last":
        v.check(isinstance(profile.get("depth"), int) and profile["depth"] > 0, f"{where}.depth", "must be a positive integer")
    for duration in DURATIONS:
        node = profile.get(duration)
        if v.mapping(node, f"{where}.{duration}"):
            v.uint(node.get("sec"), f"{where}.{duration}.sec")
            v.uint(node.get("nsec"), f"{where}.{duration}.nsec")
    v.check(isinstance(profile.get("avoid_ros_namespace_conventions"), bool), f"{where}.avoid_ros_namespace_conventions", "must be a bool")


def check_information(v: Violations, info: Any, where: str) -> None:
    """convert<BagMetadata>::decode of version 9, and what the project promises beyond it (RIHS01 hashes)."""
    if not v.mapping(info, where):
        return
    v.check(info.get("version") == 9, f"{where}.version", f"must be 9, got {info.get('version')!r}")
    v.check(info.get("storage_identifier") == "mcap", f"{where}.storage_identifier", "must be 'mcap'")
    for key, field in (("duration", "nanoseconds"), ("starting_time", "nanoseconds_since_epoch")):
        if v.mapping(info.get(key), f"{where}.{key}"):
            v.uint(info[key].get(field), f"{where}.{key}.{field}")
    v.uint(info.get("message_count"), f"{where}.message_count")
    topics = info.get("topics_with_message_count")
    if v.sequence(topics, f"{where}.topics_with_message_count"):
        for n, entry in enumerate(topics):
            at = f"{where}.topics_with_message_count[{n}]"
            if not v.mapping(entry, at):
                continue
            v.uint(entry.get("message_count"), f"{at}.message_count")
            topic = entry.get("topic_metadata")
            if not v.mapping(topic, f"{at}.topic_metadata"):
                continue
            for key in ("name", "type", "serialization_format", "type_description_hash"):
                v.string(topic.get(key), f"{at}.topic_metadata.{key}")
            v.check(
                isinstance(topic.get("type_description_hash"), str) and bool(TYPE_HASH.fullmatch(topic["type_description_hash"])),
                f"{at}.topic_metadata.type_description_hash",
                "must be rosidl's RIHS01 hash",
            )
            profiles = topic.get("offered_qos_profiles")
            if v.sequence(profiles, f"{at}.topic_metadata.offered_qos_profiles") and v.check(
                len(profiles) > 0, f"{at}.topic_metadata.offered_qos_profiles", "must hold the profile the topic was offered with"
            ):
                for p, profile in enumerate(profiles):
                    check_profile(v, profile, f"{at}.topic_metadata.offered_qos_profiles[{p}]")
    for key in ("compression_format", "compression_mode", "ros_distro"):
        v.string(info.get(key), f"{where}.{key}")
    if v.sequence(info.get("relative_file_paths"), f"{where}.relative_file_paths"):
        for n, path in enumerate(info["relative_file_paths"]):
            v.string(path, f"{where}.relative_file_paths[{n}]")
    if v.sequence(info.get("files"), f"{where}.files"):
        for n, entry in enumerate(info["files"]):
            at = f"{where}.files[{n}]"
            if v.mapping(entry, at):
                v.string(entry.get("path"), f"{at}.path")
                v.uint(entry.get("message_count"), f"{at}.message_count")
                for key, field in (("duration", "nanoseconds"), ("starting_time", "nanoseconds_since_epoch")):
                    if v.mapping(entry.get(key), f"{at}.{key}"):
                        v.uint(entry[key].get(field), f"{at}.{key}.{field}")
    custom = info.get("custom_data")
    if custom is not None and v.mapping(custom, f"{where}.custom_data"):
        for key, value in custom.items():
            v.check(isinstance(value, (str, int, float, bool)), f"{where}.custom_data.{key}", "must be a scalar (read as a string)")


def has_anchors(text: str) -> bool:
    """Whether YAML text uses an anchor or an alias (rosbag2's yaml-cpp writes every value out)."""
    return any(getattr(event, "anchor", None) for event in yaml.parse(text))


def rosbag2_violations(directory: Path) -> list[str]:
    """Every rule of rosbag2 kilted (and of the project's promise to follow it) that the bag in ``directory`` breaks."""
    v = Violations()
    text = (directory / "metadata.yaml").read_text()
    v.check(not has_anchors(text), "metadata.yaml", "must write every value out, without YAML anchors and aliases")
    document = yaml.safe_load(text)
    if not v.mapping(document, "metadata.yaml") or not v.mapping(info := document.get("rosbag2_bagfile_information"), "metadata.yaml"):
        return v.found
    check_information(v, info, "rosbag2_bagfile_information")
    if v.found:
        return v.found
    topics = {e["topic_metadata"]["name"]: e for e in info["topics_with_message_count"]}
    v.check(sum(e["message_count"] for e in topics.values()) == info["message_count"], "message_count", "must be the sum of the topics'")
    v.check(sum(f["message_count"] for f in info["files"]) == info["message_count"], "files", "must hold every message")
    v.check([f["path"] for f in info["files"]] == info["relative_file_paths"], "files", "must be the relative_file_paths")
    if not v.check(len(info["relative_file_paths"]) == 1, "relative_file_paths", "the project writes one file"):
        return v.found
    path = directory / info["relative_file_paths"][0]
    if not v.check(path.is_file(), "relative_file_paths", f"{path.name} must exist"):
        return v.found
    with path.open("rb") as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        v.check(header.profile == "ros2", "MCAP header", "profile must be 'ros2'")
        if not v.check(summary is not None and summary.statistics is not None, "MCAP", "must have a summary with statistics"):
            return v.found
        stats = summary.statistics
        v.check(stats.message_count == info["message_count"], "MCAP statistics", "message_count must equal metadata.yaml's")
        if stats.message_count:
            start = info["starting_time"]["nanoseconds_since_epoch"]
            v.check(stats.message_start_time == start, "starting_time", "must be the first log time")
            duration = stats.message_end_time - stats.message_start_time
            v.check(duration == info["duration"]["nanoseconds"], "duration", "must be the span of the log times")
        channels = {c.topic: c for c in summary.channels.values()}
        v.check(set(channels) == set(topics), "topics", "metadata.yaml and the MCAP channels must name the same topics")
        for name, channel in channels.items():
            if name not in topics:
                continue
            topic, schema = topics[name]["topic_metadata"], summary.schemas.get(channel.schema_id)
            at = f"channel {name}"
            v.check(channel.message_encoding == topic["serialization_format"] == "cdr", at, "message encoding must be cdr")
            ros2msg = schema is not None and schema.encoding == "ros2msg" and schema.name == topic["type"]
            v.check(ros2msg, at, "schema must be the type's ros2msg")
            count = stats.channel_message_counts.get(channel.id, 0)
            v.check(count == topics[name]["message_count"], at, "count must equal metadata.yaml's")
            v.check(channel.metadata.get("topic_type_hash") == topic["type_description_hash"], at, "topic_type_hash must be the type hash")
            offered_text = channel.metadata.get("offered_qos_profiles", "")
            v.check(not has_anchors(offered_text), at, "offered_qos_profiles must be without YAML anchors and aliases")
            offered = yaml.safe_load(offered_text) if "offered_qos_profiles" in channel.metadata else None
            v.check(offered == topic["offered_qos_profiles"], at, "offered_qos_profiles must be metadata.yaml's profiles")
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        if v.check(len(records) == 1 and "serialized_metadata" in records[0].metadata, "MCAP", "must have one 'rosbag2' metadata record"):
            embedded = yaml.safe_load(records[0].metadata["serialized_metadata"])
            check_information(v, embedded, "serialized_metadata")
            v.check(embedded == info, "serialized_metadata", "must be the metadata of metadata.yaml")
    return v.found
