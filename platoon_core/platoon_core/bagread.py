"""Reading platoon bags back into arrays (bulk CDR decoding, no per-message objects)."""

from __future__ import annotations

import re
import struct
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
import zstandard
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.serde import SerdeError

from platoon_core.bag import CONFIG_TYPE, DIAGNOSTICS_TYPE, STATE_TYPE, typestore
from platoon_core.cdr import STATE_FIELDS, StateCodec, decode
from platoon_core.run import RunConfig
from platoon_core.simulate import Trajectory

#: What reading a damaged or cut MCAP file raises: the record layer's errors, and for a flipped byte in a chunk's
#: compressed data the decompressor's (zstd: ZstdError; lz4: RuntimeError). Reading stops there.
READ_ERRORS = (EndOfFile, McapError, KeyError, ValueError, OSError, struct.error, zstandard.ZstdError, RuntimeError)


#: What decoding a malformed CDR message with rosbags raises.
CDR_ERRORS = (SerdeError, ValueError, TypeError, KeyError, IndexError, AssertionError, struct.error)


class BagError(ValueError):
    """A bag that is missing, foreign or broken; the message says what is wrong."""


@dataclass
class RecordedRun:
    """A run read back from its bag."""

    directory: Path
    metadata: dict[str, Any]
    config: RunConfig
    states: dict[str, np.ndarray]  # field -> (N + 1, K + 1) array, row 0 = leader; NaN where missing
    counts: np.ndarray  # (N + 1, K + 1) number of messages per vehicle and step
    raw: dict[str, list[bytes]]
    types: dict[str, str]  # topic -> message type
    truncated: str | None = None  # why the MCAP file could not be read to its end
    damage: str | None = None  # where reading stopped, for such a file

    @property
    def status(self) -> str:
        custom = self.metadata.get("custom_data")
        return str(custom.get("status", "unknown")) if isinstance(custom, dict) else "unknown"

    @property
    def partial(self) -> str | None:
        """Why the bag holds less than its run recorded (a damaged or cut file), with the steps it does hold; None if whole."""
        if self.truncated is None:
            return None
        whole = self.counts.min(axis=0) > 0  # every vehicle and the leader at that step
        steps = int(np.argmin(whole)) - 1 if not whole.all() else whole.size - 1
        held = f"steps 0..{steps} of {self.config.num_steps} are whole" if steps >= 0 else "no step is whole"
        return f"{self.damage or self.truncated}; {held}"

    def diagnostics(self) -> dict[str, dict[str, str]]:
        """The last diagnostics each node of this run reported: node name -> key -> value."""
        latest: dict[str, dict[str, str]] = {}
        for data in self.raw_of_type(DIAGNOSTICS_TYPE):
            array: Any = typestore().deserialize_cdr(data, DIAGNOSTICS_TYPE)
            for status in array.status:
                if status.hardware_id == self.config.run_id:
                    latest[status.name] = {kv.key: kv.value for kv in status.values}
        return latest

    def raw_of_type(self, msgtype: str) -> list[bytes]:
        """Every recorded message of one type, topic by topic."""
        return [data for topic, ty in self.types.items() if ty == msgtype for data in self.raw.get(topic, [])]

    def trajectory(self) -> Trajectory:
        """The recorded run as a :class:`Trajectory` (inputs shifted back to their interval)."""
        s = self.states
        x, v = s["position"].T, s["velocity"].T
        return Trajectory(
            params=self.config.params,
            dt=self.config.dt,
            time=np.arange(x.shape[0]) * self.config.dt,
            leader=np.stack((x[:, 0], v[:, 0], s["acceleration"][0]), axis=1),
            position=x[:, 1:],
            velocity=v[:, 1:],
            force=s["control_force"][1:, 1:].T,
            disturbance=s["disturbance"][1:, 1:].T,
            spacing_error=s["spacing_error"][1:, 1:].T,
        )


def topic_index(topic: str, N: int) -> int:
    """The vehicle a state topic belongs to (0 = leader), or -1."""
    if topic.endswith("/leader/state"):
        return 0
    match = re.search(r"/vehicle_(\d+)/state$", topic)
    return int(match.group(1)) if match and 1 <= int(match.group(1)) <= N else -1


class BagContents:
    """The messages of one MCAP file in file order, read as a stream.

    A file cut short (a crashed writer, a full disk) has no summary and may end
    in a partial chunk; reading stops at the last complete record and
    ``truncated`` says why, instead of failing the whole file.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.types: dict[str, str] = {}  # topic -> message type
        self.channel_qos: dict[str, str] = {}  # topic -> its channel's offered_qos_profiles (YAML text), as rosbag2 writes it
        self.truncated: str | None = None
        self.complete = False  # the footer was reached
        self.stopped_at = 0  # file offset where reading stopped, for a file not read to its end
        self.corrupt = False  # it stopped at a record that was there but damaged (CRC, compressed data)

    def messages(self) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, type, log_time [ns], serialized message) of every readable message."""
        schemas: dict[int, str] = {}
        channels: dict[int, str] = {}
        try:
            stream = open(self.path, "rb")  # noqa: SIM115 - closed below, after its position is taken
        except OSError as error:
            raise BagError(f"{self.path}: cannot open ({error.strerror})") from error
        with stream:
            try:
                for record in StreamReader(stream, validate_crcs=True).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record.name
                    elif isinstance(record, Channel):
                        channels[record.id] = record.topic
                        self.types[record.topic] = schemas.get(record.schema_id, "")
                        self.channel_qos[record.topic] = record.metadata.get("offered_qos_profiles", "")
                    elif isinstance(record, Message):
                        topic = channels[record.channel_id]
                        yield topic, self.types[topic], record.log_time, record.data
                    elif isinstance(record, Footer):
                        self.complete = True
            except InvalidMagic as error:
                raise BagError(f"{self.path}: not an MCAP file ({error})") from error
            except READ_ERRORS as error:
                self.truncated = f"{type(error).__name__}: {error}" if str(error) else type(error).__name__
                self.stopped_at = stream.tell()
                self.corrupt = isinstance(error, (CRCValidationError, zstandard.ZstdError, RuntimeError))
        if not self.complete and self.truncated is None:
            self.truncated = "the file ends without an MCAP footer"

    def damage(self) -> str | None:
        """Where a file that could not be read to its end stopped: which chunk, of how many (if its index says)."""
        if self.truncated is None:
            return None
        try:
            with open(self.path, "rb") as stream:
                summary = make_reader(stream).get_summary()
            ends = sorted(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes) if summary else []
        except READ_ERRORS:  # the index is as damaged as the rest: say what is known without it
            ends = []
        if not ends:
            return f"the MCAP file could not be read to its end ({self.truncated})"
        read = sum(end <= self.stopped_at for end in ends)
        if self.corrupt:
            return f"chunk {read} of {len(ends)} of the MCAP file is damaged and nothing after it was read ({self.truncated})"
        return f"the MCAP file ends after chunk {read} of {len(ends)} ({self.truncated})"


def bag_file(directory: Path) -> Path:
    files = sorted(directory.glob("*.mcap"))
    if not files:
        raise BagError(f"{directory}: no .mcap file (not a platoon bag?)")
    return files[0]


def read_metadata(path: Path) -> dict[str, Any]:
    """The rosbag2_bagfile_information of a bag directory."""
    if not path.is_dir():
        raise BagError(f"{path}: not a directory")
    try:
        metadata = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, KeyError, TypeError, yaml.YAMLError) as error:
        raise BagError(f"{path}: no readable rosbag2 metadata.yaml ({type(error).__name__}: {error})") from error
    if not isinstance(metadata, dict):
        raise BagError(f"{path}: metadata.yaml has no rosbag2_bagfile_information mapping")
    if not isinstance(metadata.get("custom_data"), dict):  # rosbag2 allows it absent or null; a list or string is not ours
        metadata["custom_data"] = {}
    return metadata


def offered_profiles(topic_metadata: dict[str, Any]) -> list[dict[str, Any]]:
    """A topic's recorded QoS profiles in the version-9 form, from either form rosbag2 writes.

    Version 9 writes a YAML list of profiles with policies by name; version 8 and
    earlier (and MCAP channel metadata) a YAML string, with policies as numbers
    up to version 8. rosbags parses both; a profile that is not valid is left out.
    """
    try:
        return dump_qos_v9(parse_qos(topic_metadata.get("offered_qos_profiles") or []))  # type: ignore[return-value]
    except (ReaderError, KeyError, TypeError, ValueError, AttributeError):
        return []


def recorded_topics(metadata: dict[str, Any]) -> list[dict[str, Any]]:
    """The topic_metadata entries of a bag's metadata (any that are not mappings left out)."""
    entries = metadata.get("topics_with_message_count") or []
    if not isinstance(entries, list):
        return []
    return [e["topic_metadata"] for e in entries if isinstance(e, dict) and isinstance(e.get("topic_metadata"), dict)]


def decode_config(path: Path, data: bytes) -> RunConfig:
    """The run a recorded PlatoonConfig describes; BagError if it is not one or describes no valid run."""
    try:
        message: Any = typestore().deserialize_cdr(data, CONFIG_TYPE)
        fields = {k: getattr(message, k) for k in message.__dataclass_fields__}
        return RunConfig.from_message_fields(fields, name=path.name)
    except CDR_ERRORS as error:
        raise BagError(f"{path}: its {CONFIG_TYPE} message cannot be decoded ({type(error).__name__}: {error})") from error


def read_config(directory: str | Path) -> RunConfig:
    """Only the recorded configuration of a run (the first message of its bag): cheap, for resuming sweeps."""
    path = Path(directory)
    read_metadata(path)
    for _, msgtype, _, data in BagContents(bag_file(path)).messages():
        if msgtype == CONFIG_TYPE:
            return decode_config(path, data)
    raise BagError(f"{path}: no {CONFIG_TYPE} message; not a platoon run")


def read_run(directory: str | Path) -> RecordedRun:
    """Read a platoon bag directory (metadata.yaml + MCAP)."""
    path = Path(directory)
    metadata = read_metadata(path)
    raw: dict[str, list[bytes]] = defaultdict(list)
    contents = BagContents(bag_file(path))
    for topic, _, _, data in contents.messages():
        raw[topic].append(data)
    types = contents.types
    config_topics = [t for t, ty in types.items() if ty == CONFIG_TYPE]
    if not config_topics:
        if contents.truncated and not raw:
            raise BagError(f"{path}: the MCAP file is damaged, nothing in it is readable ({contents.truncated})")
        raise BagError(f"{path}: no {CONFIG_TYPE} message; not a platoon run")
    config = decode_config(path, raw[config_topics[0]][0])
    N, K = config.params.N, config.num_steps
    states = {f: np.full((N + 1, K + 1), np.nan) for f in STATE_FIELDS}
    counts = np.zeros((N + 1, K + 1), dtype=np.int64)
    codec = StateCodec(config.run_id)
    for topic, ty in types.items():
        if ty != STATE_TYPE and topic_index(topic, N) >= 0:
            raise BagError(f"{path}: {topic} holds {ty or 'an unknown type'}, not {STATE_TYPE}; not a bag this tool reads")
        # what the nodes would have accepted: this run's states, from the topic's own vehicle, finite
        ours = [data for data in raw[topic] if codec.belongs(data)] if ty == STATE_TYPE else []
        if not ours:
            continue
        records = decode(ours)[::-1]  # reversed, so that the first of duplicates is written last and kept
        index = records["index"].astype(np.int64)
        step = records["step"].astype(np.int64)
        keep = (index == topic_index(topic, N)) & (step <= K) & np.isfinite(records["position"]) & np.isfinite(records["velocity"])
        np.add.at(counts, (index[keep], step[keep]), 1)
        for f in STATE_FIELDS:
            states[f][index[keep], step[keep]] = records[f][keep]
    return RecordedRun(path, metadata, config, states, counts, dict(raw), types, contents.truncated, contents.damage())


def read_states_generic(directory: str | Path, config: RunConfig) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The same state arrays as :func:`read_run`, through rosbags' generic per-message decoder.

    Slower (one Python object per message), but it depends on nothing but the
    schemas; it is the cross-check of the bulk numpy path, and the route for
    messages that are not fixed-size.
    """
    from rosbags.highlevel import AnyReader

    N, K = config.params.N, config.num_steps
    states = {f: np.full((N + 1, K + 1), np.nan) for f in STATE_FIELDS}
    counts = np.zeros((N + 1, K + 1), dtype=np.int64)
    seen: set[tuple[int, int]] = set()
    with AnyReader([Path(directory)], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.msgtype == STATE_TYPE]
        for connection, _, data in reader.messages(connections=connections):
            msg: Any = reader.deserialize(data, connection.msgtype)
            i, k = int(msg.index), int(msg.step)
            usable = msg.run_id == config.run_id and i == topic_index(connection.topic, N) and k <= K
            if not (usable and np.isfinite(msg.position) and np.isfinite(msg.velocity)):
                continue
            counts[i, k] += 1
            if (i, k) not in seen:  # the first of duplicates, as the nodes use it
                seen.add((i, k))
                for f in STATE_FIELDS:
                    states[f][i, k] = getattr(msg, f)
    return states, counts
