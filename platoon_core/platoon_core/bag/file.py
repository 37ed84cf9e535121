"""A platoon bag's file, read without knowing the run: metadata, the config's fields, the state tables.

Nothing here builds a :class:`~platoon_core.run.config.RunConfig`, so the scenarios that replay a recorded run
(``bag:RUN_DIR``) read their source through this module, below the run configuration;
:mod:`platoon_core.run.bagread` puts the two together.
"""

from __future__ import annotations

import functools
import struct
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import yaml
import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from rosbags.serde import SerdeError
from rosbags.typesys import get_types_from_msg, get_typestore
from rosbags.typesys.base import TypesysError
from rosbags.typesys.store import Typestore

from platoon_core.bag.mcapscan import Channel, McapScan, Messages, NotMcapError, Outline
from platoon_core.bag.writer import ROSBAG2_METADATA, STORE, load_yaml, typestore
from platoon_core.common.paths import being_written
from platoon_core.graph.cdr import LINK_FIELDS, STATE_FIELDS, STATE_LAYOUTS, StateCodec, StateLayout, vehicle_state_dtype
from platoon_core.graph.contract import CONFIG_TYPE, DIAGNOSTICS_TYPE, DISTURBANCE_TYPE, STATE_TYPE, vehicle_of_topic

#: What reading a damaged or cut MCAP file raises: the record layer's errors, and for a flipped byte in a chunk's
#: compressed data the decompressor's (zstd: ZstdError; lz4: RuntimeError). Reading stops there.
READ_ERRORS = (EndOfFile, McapError, KeyError, ValueError, OSError, struct.error, zstandard.ZstdError, RuntimeError)


#: What decoding a malformed CDR message with rosbags raises.
CDR_ERRORS = (SerdeError, ValueError, TypeError, KeyError, IndexError, AssertionError, struct.error)


class BagError(ValueError):
    """A bag that is missing, foreign or broken; the message says what is wrong."""


#: Why a file whose recorder is still at work ends early: it holds what has been written so far.
STILL_RECORDING = "the bag is still being recorded: its file holds what has been written so far"


def being_recorded(directory: Path) -> bool | None:
    """Whether a process still writes the bag in ``directory``: its recorder, or the run that claimed the directory.

    Both hold the run directory while they work (:class:`platoon_core.common.paths.DirectoryHold`), and the kernel lets go
    of it when they end, by SIGKILL too. None where the file system keeps no such locks (flock fails).
    """
    try:
        return being_written(directory)
    except OSError:
        return None


class BagContents:
    """The messages of one MCAP file in file order, read as a stream.

    A file cut short (a crashed writer, a full disk) has no summary and may end
    in a partial chunk; reading stops at the last complete record and
    ``truncated`` says why, instead of failing the whole file. The file of a bag
    still being recorded (``recording``) ends early in the same way; ``truncated`` then says so.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.scan = McapScan(path)
        self.types: dict[str, str] = {}  # topic -> message type
        self.channel_qos: dict[str, str] = {}  # topic -> its channel's offered_qos_profiles (YAML text), as rosbag2 writes it
        self.recording = being_recorded(path.parent)  # before reading: a recorder that ends meanwhile has closed the file too

    @property
    def truncated(self) -> str | None:
        if self.scan.truncated is not None and self.recording:
            return f"{STILL_RECORDING} ({self.scan.truncated})"
        return self.scan.truncated

    @property
    def complete(self) -> bool:
        """The footer was reached."""
        return self.scan.complete

    @property
    def stopped_at(self) -> int:
        """The file offset where reading stopped, for a file not read to its end."""
        return self.scan.stopped_at

    @property
    def corrupt(self) -> bool:
        """It stopped at a record that was there but damaged (CRC, compressed data)."""
        return self.scan.corrupt

    def batches(self) -> Iterator[tuple[dict[int, Channel], Messages]]:
        """The messages chunk by chunk, with the channels known so far (see :mod:`platoon_core.bag.mcapscan`)."""
        try:
            for batch in self.scan.batches():
                if len(self.scan.channels) != len(self.types):
                    self._learn_channels()
                yield self.scan.channels, batch
        except NotMcapError as error:
            raise BagError(f"{self.path}: not an MCAP file ({error})") from error
        except OSError as error:
            raise BagError(f"{self.path}: cannot read ({error.strerror or error})") from error
        self._learn_channels()  # channels of no message (the summary repeats them)

    def outline(self) -> Outline:
        """Each chunk's log-time span, from the record headers (see :meth:`McapScan.outline`); learns the channels it meets."""
        try:
            outline = self.scan.outline()
        except NotMcapError as error:
            raise BagError(f"{self.path}: not an MCAP file ({error})") from error
        except OSError as error:
            raise BagError(f"{self.path}: cannot read ({error.strerror or error})") from error
        self._learn_channels()
        return outline

    def _learn_channels(self) -> None:
        for channel in self.scan.channels.values():
            self.types.setdefault(channel.topic, channel.schema)
            self.channel_qos.setdefault(channel.topic, channel.metadata.get("offered_qos_profiles", ""))

    def messages(self) -> Iterator[tuple[str, str, int, bytes]]:
        """(topic, type, log_time [ns], serialized message) of every readable message."""
        for channels, batch in self.batches():
            topics = [channels[c].topic for c in batch.channels.tolist()]
            for topic, log_time, data in zip(topics, batch.log_times.tolist(), batch.data(), strict=True):
                yield topic, self.types[topic], log_time, data

    def damage(self) -> str | None:
        """Where a file that could not be read to its end stopped: which chunk, of how many (if its index says)."""
        if self.truncated is None:
            return None
        if self.recording:
            return self.truncated  # not damage: the rest is still to be written
        try:
            with open(self.path, "rb") as stream:
                summary = make_reader(stream).get_summary()
            ends = sorted(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes) if summary else []
        except READ_ERRORS:  # the index is as damaged as the rest: say what is known without it
            ends = []
        if not ends:
            return f"the MCAP file could not be read to its end ({self.truncated})"
        read = sum(end <= self.stopped_at for end in ends)
        if read == len(ends):
            return f"the MCAP file is damaged after its last chunk, where its summary is; every chunk was read ({self.truncated})"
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
        metadata = load_yaml((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    except (OSError, KeyError, TypeError, yaml.YAMLError) as error:
        raise BagError(f"{path}: no readable rosbag2 metadata.yaml ({type(error).__name__}: {error})") from error
    if not isinstance(metadata, dict):
        raise BagError(f"{path}: metadata.yaml has no rosbag2_bagfile_information mapping")
    if not isinstance(metadata.get("custom_data"), dict):  # rosbag2 allows it absent or null; a list or string is not ours
        metadata["custom_data"] = {}
    return metadata


def embedded_metadata(mcap: Path) -> dict[str, Any]:
    """The rosbag2_bagfile_information a bare MCAP file carries (the copy of metadata.yaml rosbag2's writer puts in
    its ``rosbag2`` metadata record, written as it closes), or {} for a file without one (another writer's, or cut)."""
    try:
        with open(mcap, "rb") as stream:
            records = [m for m in make_reader(stream).iter_metadata() if m.name == ROSBAG2_METADATA]
        information = load_yaml(records[0].metadata["serialized_metadata"]) if records else {}
    except (OSError, McapError, EndOfFile, KeyError, ValueError, yaml.YAMLError, struct.error):
        return {}
    return information if isinstance(information, dict) else {}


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


def config_fields(path: Path, contents: BagContents) -> dict[str, Any]:
    """The fields of a bag's first PlatoonConfig message; BagError if there is none or it cannot be decoded."""
    return decode_config_fields(path, *_first_config(path, contents))


def decode_config_fields(path: Path, data: bytes, schema_text: str = "") -> dict[str, Any]:
    """The fields of a serialized PlatoonConfig (``path``: the bag it is from, for the message); BagError if it is not one.

    It is decoded as the bag's own schema defines it (``schema_text``) where the bag has one: a bag recorded before
    a field was added has none of it, and its run is read with that field's default.
    """
    try:
        store = schema_typestore(schema_text) if schema_text else typestore()
        message: Any = store.deserialize_cdr(data, CONFIG_TYPE)
    except CDR_ERRORS as error:
        raise BagError(f"{path}: its {CONFIG_TYPE} message cannot be decoded ({type(error).__name__}: {error})") from error
    return {k: getattr(message, k) for k in message.__dataclass_fields__}


@functools.cache
def schema_typestore(schema_text: str) -> Typestore:
    """The kilted type store with the PlatoonConfig of ``schema_text`` (an MCAP ros2msg schema) registered."""
    store = get_typestore(STORE)
    try:
        store.register(get_types_from_msg(schema_text, CONFIG_TYPE))
    except (TypesysError, ValueError) as error:
        raise ValueError(f"its schema of {CONFIG_TYPE} does not parse ({error})") from error
    return store


def _first_config(path: Path, contents: BagContents) -> tuple[bytes, str]:
    """The first PlatoonConfig message of a bag and its channel's schema text; BagError if there is none."""
    read = 0
    for channels, batch in contents.batches():
        ids = {c.id: c.schema_text for c in channels.values() if c.schema == CONFIG_TYPE}
        configs = np.isin(batch.channels, list(ids))
        if configs.any():
            return batch.data(configs)[0], ids[int(batch.channels[configs][0])]
        read += len(batch)
    if contents.truncated and not read:
        if contents.recording:
            raise BagError(f"{path}: nothing is readable in it yet ({contents.truncated})")
        raise BagError(f"{path}: the MCAP file is damaged, nothing in it is readable ({contents.truncated})")
    raise BagError(f"{path}: no {CONFIG_TYPE} message; not a platoon run")


#: The message types :func:`read_states` keeps as bytes: few, and read by what follows (disturbances, reports).
KEPT_TYPES = (CONFIG_TYPE, DISTURBANCE_TYPE, DIAGNOSTICS_TYPE)


@dataclass
class StateTables:
    """The states of one run (N vehicles, K steps, one run ID) in a bag, and what else the file held."""

    states: dict[str, np.ndarray]  # field -> (N + 1, K + 1) array, row 0 = leader; NaN where missing
    counts: np.ndarray  # (N + 1, K + 1) number of messages per vehicle and step
    raw: dict[str, list[bytes]]  # topic -> its messages, for the types read_states keeps (KEPT_TYPES)
    types: dict[str, str]  # topic -> message type
    message_counts: dict[str, int]  # topic -> how many messages the file holds (all of them, this run's or not)
    truncated: str | None  # why the MCAP file could not be read to its end
    damage: str | None  # where reading stopped, for such a file


def read_states(path: Path, N: int, K: int, run_id: str) -> StateTables:
    """Read the states of run ``run_id`` from a bag directory's MCAP file into arrays, a chunk at a time.

    States are decoded in bulk (numpy) as each chunk is read and scattered into the (N + 1, K + 1) arrays, so
    memory grows with N * K, not with the number of messages; only the messages of ``KEPT_TYPES`` are kept as
    bytes.
    """
    mcap = bag_file(path)
    states = {f: np.full((N + 1, K + 1), np.nan) for f in (*STATE_FIELDS, *LINK_FIELDS)}  # the link's: NaN in older bags
    counts = np.zeros((N + 1, K + 1), dtype=np.int64)
    layouts = [_StateLayout(run_id, layout) for layout in STATE_LAYOUTS]
    raw: dict[str, list[bytes]] = defaultdict(list)
    per_channel = np.zeros(1 << 16, dtype=np.int64)  # messages per channel ID
    # per channel ID: the vehicle whose state it carries (-1: none), and whether its messages are kept as bytes
    vehicle_of = np.full(1 << 16, -1, dtype=np.int64)
    kept = np.zeros(1 << 16, dtype=bool)
    known = 0
    held = 0
    contents = BagContents(mcap)
    for channels, batch in contents.batches():
        if len(channels) != known:  # new channels: what each carries
            for channel in channels.values():  # a vehicle topic of another type is refused below, once read
                vehicle_of[channel.id] = vehicle_of_topic(channel.topic, N) if channel.schema == STATE_TYPE else -1
                kept[channel.id] = channel.schema in KEPT_TYPES
            known = len(channels)
        counted = np.bincount(batch.channels)
        per_channel[: counted.size] += counted
        vehicles = vehicle_of[batch.channels]
        for layout in layouts:
            held += layout.take(batch, vehicles)
        if held >= SCATTERED_AT_ONCE:  # in file order, a block of chunks at a time: numpy's per-call cost amortised
            for layout in layouts:
                layout.scatter(K, states, counts)
            held = 0
        for i in np.flatnonzero(kept[batch.channels]).tolist():
            start, length = int(batch.starts[i]), int(batch.lengths[i])
            raw[channels[int(batch.channels[i])].topic].append(batch.buffer[start : start + length].tobytes())
    for layout in layouts:
        layout.scatter(K, states, counts)
    for topic, ty in contents.types.items():
        if ty != STATE_TYPE and vehicle_of_topic(topic, N) >= 0:
            raise BagError(f"{path}: {topic} holds {ty or 'an unknown type'}, not {STATE_TYPE}; not a bag this tool reads")
    message_counts: dict[str, int] = defaultdict(int)
    for channel_id in np.flatnonzero(per_channel).tolist():
        message_counts[contents.scan.channels[channel_id].topic] += int(per_channel[channel_id])
    return StateTables(states, counts, dict(raw), contents.types, dict(message_counts), contents.truncated, contents.damage())


#: Serialized states of this run (records of their common parts), and the vehicle whose topic each came on.
StateRows = tuple[npt.NDArray[np.void], npt.NDArray[np.int64]]


class _StateLayout:
    """The states of one run in one of the layouts VehicleState has had (:data:`STATE_LAYOUTS`)."""

    def __init__(self, run_id: str, layout: StateLayout) -> None:
        codec = StateCodec(run_id)
        self.dtype = vehicle_state_dtype(len(run_id.encode()), layout)
        size = self.dtype.itemsize  # its fixed parts lead every layout
        # the byte ranges every message of this run has in common (encapsulation; frame_id and run_id), as fields
        parts = _common_parts(codec.fixed_bytes()[:size])
        self.common = np.dtype({"names": [f"p{n}" for n in range(len(parts))], "formats": [f"V{b - a}" for a, b in parts],
                                "offsets": [a for a, _ in parts], "itemsize": size})  # fmt: skip
        self.expected = np.frombuffer(codec.template[:size], dtype=self.common)[0]
        self.whole = np.dtype((np.void, size))  # rows kept as plain bytes: concatenating structured records would repack them
        self.pending: list[StateRows] = []

    def take(self, batch: Messages, vehicles: npt.NDArray[np.int64]) -> int:
        """Hold the batch's states of this run in this layout; how many."""
        rows, carried = batch.fixed(vehicles >= 0, self.whole)
        if not rows.size:
            return 0
        parts_of = rows.view(self.common)
        ours = np.logical_and.reduce([parts_of[name] == self.expected[name] for name in self.common.names or ()])
        self.pending.append((rows[ours], vehicles[carried][ours]))
        return len(self.pending[-1][1])

    def scatter(self, K: int, states: dict[str, np.ndarray], counts: np.ndarray) -> None:
        _scatter(self.pending, self.dtype, K, states, counts)
        self.pending = []


def _common_parts(fixed: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """The [start, end) byte ranges where ``fixed`` is True."""
    edges = np.flatnonzero(np.diff(np.concatenate(([False], fixed, [False])).astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


#: How many state messages read_run decodes and scatters in one go (about 10 MB of rows).
SCATTERED_AT_ONCE = 1 << 16


def _scatter(blocks: list[StateRows], dtype: np.dtype, K: int, states: dict[str, np.ndarray], counts: np.ndarray) -> None:
    """Put states (``blocks``, in file order) into the arrays: what the nodes would accept, the first of duplicates."""
    if not blocks:
        return
    records = np.concatenate([rows for rows, _ in blocks]).view(dtype)
    vehicles = np.concatenate([vehicles for _, vehicles in blocks])
    step = records["step"]
    keep = (records["index"] == vehicles) & (step <= K) & np.isfinite(records["position"]) & np.isfinite(records["velocity"])
    kept = np.flatnonzero(keep)
    vehicle, step = vehicles[kept], step[kept].astype(np.int64)
    # reversed, so that of duplicates within the block the first is written last; those of earlier blocks stay
    fresh = (counts[vehicle, step] == 0)[::-1]
    written = kept[::-1][fresh]
    where = (vehicle[::-1][fresh], step[::-1][fresh])
    for f in STATE_FIELDS + (LINK_FIELDS if "link_age" in (dtype.names or ()) else ()):
        states[f][where] = records[f][written]
    np.add.at(counts, (vehicle, step), 1)


def read_states_generic(directory: str | Path, N: int, K: int, run_id: str) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The same state arrays as :func:`read_states`, through rosbags' generic per-message decoder.

    Slower (one Python object per message), but it depends on nothing but the
    schemas; it is the cross-check of the bulk numpy path, and the route for
    messages that are not fixed-size.
    """
    from rosbags.highlevel import AnyReader  # here: only this cross-check needs it (0.13 s to import)

    states = {f: np.full((N + 1, K + 1), np.nan) for f in (*STATE_FIELDS, *LINK_FIELDS)}
    counts = np.zeros((N + 1, K + 1), dtype=np.int64)
    seen: set[tuple[int, int]] = set()
    with AnyReader([Path(directory)], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.msgtype == STATE_TYPE]
        for connection, _, data in reader.messages(connections=connections):
            msg: Any = reader.deserialize(data, connection.msgtype)
            i, k = int(msg.index), int(msg.step)
            usable = msg.run_id == run_id and i == vehicle_of_topic(connection.topic, N) and k <= K
            if not (usable and np.isfinite(msg.position) and np.isfinite(msg.velocity)):
                continue
            counts[i, k] += 1
            if (i, k) not in seen:  # the first of duplicates, as the nodes use it
                seen.add((i, k))
                for f in (*STATE_FIELDS, *LINK_FIELDS):
                    states[f][i, k] = getattr(msg, f, np.nan)  # the link fields: not in a bag from before them
    return states, counts
