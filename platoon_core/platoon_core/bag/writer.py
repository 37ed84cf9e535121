"""Writing runs as rosbag2 bags: a directory with metadata.yaml and one MCAP file.

Messages go in as serialized CDR bytes, never decoded. Schemas are the ros2msg
definitions generated from the interface files (platoon_msgs and the standard
ones) by ``rosbags``; the QoS each topic was offered with is recorded the way
rosbag2 does. metadata.yaml is rewritten atomically while recording (status
"recording") and at the end with how the run ended, so a bag stays
self-describing even when its writer is interrupted.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from platoon_core.bag.mcapwrite import McapWriter
from platoon_core.common.paths import DirectoryHold
from platoon_core.common.run_rules import LOW_SPACE
from platoon_core.common.yamltext import dump_yaml as dump_yaml  # metadata.yaml is written with the bag's one YAML writer
from platoon_core.common.yamltext import load_yaml as load_yaml  # and read with the tools' one YAML loader
from platoon_core.graph.qos import Qos

STORE = Stores.ROS2_KILTED
METADATA_VERSION = 9
#: Name of the MCAP metadata record with the bag's metadata, and its one key (rosbag2_storage_mcap).
ROSBAG2_METADATA = "rosbag2"


def msg_directories() -> list[Path]:
    """Where platoon_msgs' .msg files are: installed prefixes first, then the source tree."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    candidates = [p / "share" / "platoon_msgs" / "msg" for p in [Path(sys.prefix), *prefixes]]
    candidates.append(Path(__file__).resolve().parents[3] / "platoon_msgs" / "msg")
    return [c for c in candidates if c.is_dir()]


_TYPESTORE: Typestore | None = None


def typestore() -> Typestore:
    """The kilted type store with the platoon messages registered (cached)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        directories = msg_directories()
        if not directories:
            raise FileNotFoundError("platoon_msgs/msg not found; run `make setup`")
        store = get_typestore(STORE)
        types: dict[str, Any] = {}
        for path in sorted(directories[0].glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(), f"platoon_msgs/msg/{path.stem}"))
        store.register(types)
        _TYPESTORE = store
    return _TYPESTORE


#: A field's type in a .msg file, at the start of a line (rosbag2's MSG_FIELD_TYPE_REGEX).
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset(
    ("bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "string")
)
_DELIMITER = "=" * 80 + "\n"


def msg_file(msgtype: str) -> Path | None:
    """The .msg file of a type (``pkg/msg/Type`` or ``pkg/Type``) as installed: the platoon's, or the ROS prefix's."""
    package, _, name = msgtype.replace("/msg/", "/").partition("/")
    if package == "platoon_msgs":
        return next((d / f"{name}.msg" for d in msg_directories() if (d / f"{name}.msg").is_file()), None)
    prefixes = [Path(sys.prefix), *(Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p)]
    return next((f for p in prefixes if (f := p / "share" / package / "msg" / f"{name}.msg").is_file()), None)


def message_definition(msgtype: str) -> str:
    """The schema text rosbag2's writer stores for a type (LocalMessageDefinitionSource::get_full_text): the .msg
    file's own text, then each type it uses, once, after a line of 80 '=' and ``MSG: pkg/Type``, depth first in
    the sorted order of each file's dependencies. Where a .msg file is not installed, rosbags' generated text."""
    seen: set[str] = set()

    def text_of(name: str) -> str:
        path = msg_file(name)
        if path is None:
            raise FileNotFoundError(name)
        text = path.read_text()
        package = name.partition("/")[0]
        found = (match if "/" in match else f"{package}/{match}" for match in _FIELD_TYPE.findall(text) if match not in _PRIMITIVES)
        for dependency in sorted(set(found)):
            if dependency not in seen:
                seen.add(dependency)
                text += "\n" + _DELIMITER + f"MSG: {dependency}\n" + text_of(dependency)
        return text

    try:
        return text_of(msgtype)
    except FileNotFoundError:
        return str(typestore().generate_msgdef(msgtype, ros_version=2)[0])


def type_description_hash(msgtype: str) -> str:
    """rosidl's RIHS01 hash of a type, as rosbag2 records it (``RIHS01_`` and 64 hex digits)."""
    return _TYPE_HASHES.get(msgtype) or _TYPE_HASHES.setdefault(msgtype, typestore().hash_rihs01(msgtype))


_TYPE_HASHES: dict[str, str] = {}


#: Chunks are closed at this many bytes: a writer killed without warning loses at most the open chunk.
CHUNK_SIZE = 256 * 1024


class BagWriter:
    """A rosbag2-layout MCAP bag written from serialized messages."""

    def __init__(self, directory: str | Path, chunk_size: int = CHUNK_SIZE, compression: bool = True, file_name: str | None = None) -> None:
        self.directory = Path(directory)
        if self.directory.exists() and any(self.directory.iterdir()):
            raise FileExistsError(f"bag directory {self.directory} exists and is not empty")
        self.directory.mkdir(parents=True, exist_ok=True)
        self._hold = DirectoryHold(self.directory)  # held until closed: nothing removes a bag being written
        self.file_name = file_name or f"{self.directory.name}_0.mcap"  # rosbag2's name for the first file of a bag
        try:
            # "x": the file is claimed atomically; of two writers started at once on one directory, one fails here
            self._stream = open(self.directory / self.file_name, "xb")  # noqa: SIM115 - open for the writer's lifetime
        except BaseException:
            self._hold.release()
            raise
        self._writer = McapWriter(self._stream, chunk_size=chunk_size, compression=compression, profile="ros2", library="platoon")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, dict[str, Any]] = {}
        self._counts: dict[str, int] = {}
        self._topic_of_channel: dict[int, str] = {}
        self._sequence = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.custom: dict[str, str] = {"status": "recording"}
        self._closed = False
        self._last_metadata = 0.0
        self._metadata_cost = 0.0  # how long the last rewrite of metadata.yaml took [s]
        self.write_metadata()

    def add_topic(self, topic: str, msgtype: str, qos: Qos, publishers: int = 1) -> None:
        """Declare a topic before writing to it; ``publishers`` offer it with ``qos`` (rosbag2 lists each one's)."""
        if topic in self._channels:
            return
        if msgtype not in self._schemas:
            definition = message_definition(msgtype).encode()
            self._schemas[msgtype] = self._writer.register_schema(name=msgtype, encoding="ros2msg", data=definition)
        type_hash = type_description_hash(msgtype)
        # the channel metadata rosbag2's MCAP plugin writes (MCAPStorage::create_topic)
        self._channels[topic] = self._writer.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=self._schemas[msgtype],
            metadata={"offered_qos_profiles": qos.to_yaml(publishers), "topic_type_hash": type_hash},
        )
        self._topics[topic] = {
            "name": topic,
            "type": msgtype,
            "serialization_format": "cdr",
            "offered_qos_profiles": [qos.profile()] * publishers,
            "type_description_hash": type_hash,
        }
        self._counts[topic] = 0
        self._topic_of_channel[self._channels[topic]] = topic

    def channel(self, topic: str) -> int:
        """The MCAP channel ID of a declared topic, for :meth:`write_rows`."""
        return self._channels[topic]

    def write(self, topic: str, time_ns: int, data: bytes) -> None:
        """Append one serialized message received (or stamped) at ``time_ns``."""
        if self._closed:
            raise ValueError(f"bag {self.directory} is closed")
        self._writer.add_message(
            channel_id=self._channels[topic], log_time=time_ns, data=data, publish_time=time_ns, sequence=self._sequence
        )
        self._sequence += 1
        self._counts[topic] += 1
        if self.start_ns is None or time_ns < self.start_ns:
            self.start_ns = time_ns
        if self.end_ns is None or time_ns > self.end_ns:
            self.end_ns = time_ns

    def write_rows(self, channel_ids: npt.NDArray[np.integer], times_ns: npt.NDArray[np.int64], rows: npt.NDArray[np.uint8]) -> None:
        """Append many serialized messages of one size at once (numpy rows), in the order given."""
        if self._closed:
            raise ValueError(f"bag {self.directory} is closed")
        if not len(rows):
            return
        self._writer.add_rows(channel_ids, times_ns, rows)
        channels, counts = np.unique(channel_ids, return_counts=True)
        for channel_id, count in zip(channels.tolist(), counts.tolist(), strict=True):
            self._counts[self._topic_of_channel[channel_id]] += count
        low, high = int(times_ns.min()), int(times_ns.max())
        self.start_ns = low if self.start_ns is None else min(self.start_ns, low)
        self.end_ns = high if self.end_ns is None else max(self.end_ns, high)

    @property
    def closed(self) -> bool:
        return self._closed

    def free_bytes(self) -> int:
        """Free space on the bag's file system."""
        return shutil.disk_usage(self.directory).free

    @property
    def low_on_space(self) -> bool:
        return self.free_bytes() < LOW_SPACE

    @property
    def message_count(self) -> int:
        return sum(self._counts.values())

    def metadata(self) -> dict[str, Any]:
        """The rosbag2 metadata of what is written so far."""
        start = self.start_ns or 0
        duration = (self.end_ns - start) if self.end_ns is not None else 0
        count = self.message_count
        return {
            "rosbag2_bagfile_information": {
                "version": METADATA_VERSION,
                "storage_identifier": "mcap",
                "duration": {"nanoseconds": duration},
                "starting_time": {"nanoseconds_since_epoch": start},
                "message_count": count,
                "topics_with_message_count": [{"topic_metadata": self._topics[t], "message_count": self._counts[t]} for t in self._topics],
                "compression_format": "",
                "compression_mode": "",
                "relative_file_paths": [self.file_name],
                "files": [
                    {
                        "path": self.file_name,
                        "starting_time": {"nanoseconds_since_epoch": start},
                        "duration": {"nanoseconds": duration},
                        "message_count": count,
                    }
                ],
                "custom_data": dict(self.custom),
                "ros_distro": "kilted",
            }
        }

    def write_metadata(self) -> None:
        """Rewrite metadata.yaml atomically."""
        target = self.directory / "metadata.yaml"
        partial = target.with_suffix(".yaml.part")
        began = time.monotonic()
        partial.write_text(dump_yaml(self.metadata()))
        os.replace(partial, target)
        self._last_metadata = time.monotonic()
        self._metadata_cost = self._last_metadata - began

    def maybe_write_metadata(self, period: float = 1.0) -> None:
        """Rewrite metadata.yaml if ``period`` seconds passed since the last time.

        With many topics one rewrite takes tens of milliseconds; the period
        stretches so that rewriting never takes more than 2 % of the recorder's time.
        """
        if time.monotonic() - self._last_metadata >= max(period, 50 * self._metadata_cost):
            self.write_metadata()  # the chunks themselves are flushed as they are written

    def close(self, status: str = "completed", details: Mapping[str, str] | None = None) -> None:
        """Finish the MCAP file (summary, footer) and write the final metadata."""
        if self._closed:
            return
        self._closed = True
        self.custom["status"] = str(status)  # a Status is a str, but YAML writes only plain ones
        self.custom.update({k: str(v) for k, v in (details or {}).items()})
        # rosbag2 keeps its metadata in the MCAP too (MCAPStorage::update_metadata), so that a bare .mcap is self-describing
        serialized = dump_yaml(self.metadata()["rosbag2_bagfile_information"])
        self._writer.add_metadata(ROSBAG2_METADATA, {"serialized_metadata": serialized})
        self._writer.finish()
        self._stream.close()
        self.write_metadata()
        self._hold.release()
