"""MCAP files read chunk by chunk into numpy arrays: one pass, no Python object per message.

The mcap library's readers build one Python object per record (several µs each); most of a platoon bag is
fixed-size VehicleState messages, so a chunk's messages are located from the message indexes written after it
and gathered with numpy. The index is only a shortcut: every record it points at is checked (opcode, channel,
bounds), the gaps between them are walked record by record (schemas, channels, messages it left out), and a
chunk whose index does not fit its records is walked whole. Chunks are CRC-checked; reading stops at the first
record that is cut short or damaged, as a stream reader does, and says where and why.

Format: https://mcap.dev/spec (records: opcode u8, length u64, body; little-endian throughout).
"""

from __future__ import annotations

import functools
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import lz4.frame
import numpy as np
import numpy.typing as npt
import zstandard

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX = 1, 2, 3, 4, 5, 6, 7
OP_DATA_END = 15
#: A Message record's fixed fields: channel_id u16, sequence u32, log_time u64, publish_time u64.
MESSAGE_FIELDS = 22
_RECORD = struct.Struct("<BQ")
_CHUNK = struct.Struct("<QQQI")  # message_start_time, message_end_time, uncompressed_size, uncompressed_crc
_U16, _U32, _U64 = struct.Struct("<H"), struct.Struct("<I"), struct.Struct("<Q")
_MESSAGE = struct.Struct("<HIQQ")
_INDEX_HEAD = struct.Struct("<HI")  # a message index's channel_id, and its entries' byte length
Offsets = npt.NDArray[np.int64]
#: One decompressor for every chunk: making one per chunk cost as much as the decompression.
_ZSTD = zstandard.ZstdDecompressor()
_INDEX_ENTRY = np.dtype([("log_time", "<u8"), ("offset", "<u8")])


class McapDamageError(Exception):
    """A record that is cut short (``corrupt`` False) or damaged (CRC, compressed data, structure: True)."""

    def __init__(self, message: str, corrupt: bool) -> None:
        super().__init__(message)
        self.corrupt = corrupt


class NotMcapError(ValueError):
    """The file does not start with the MCAP magic."""


@dataclass(frozen=True)
class Channel:
    id: int
    topic: str
    schema: str  # the schema's name: the message type
    encoding: str
    metadata: dict[str, str]
    schema_text: str = ""  # the schema's definition (ros2msg text), as the writer of the file had the type


@dataclass
class Messages:
    """Messages of one chunk (or one record outside chunks) in file order, each located in ``buffer``."""

    buffer: npt.NDArray[np.uint8]  # the chunk's decompressed records
    channels: npt.NDArray[np.uint16]
    log_times: npt.NDArray[np.uint64]
    starts: npt.NDArray[np.int64]  # where each message's data begins in ``buffer``
    lengths: npt.NDArray[np.int64]  # each message's data length [bytes]

    def __len__(self) -> int:
        return int(self.starts.size)

    def data(self, selection: npt.NDArray[np.bool_] | None = None) -> list[bytes]:
        """The serialized messages (selected ones only), as bytes."""
        raw = self.buffer.data
        starts, lengths = (self.starts, self.lengths) if selection is None else (self.starts[selection], self.lengths[selection])
        return [bytes(raw[s : s + n]) for s, n in zip(starts.tolist(), lengths.tolist(), strict=True)]

    def fixed(self, selection: npt.NDArray[np.bool_], dtype: np.dtype) -> tuple[npt.NDArray[Any], npt.NDArray[np.bool_]]:
        """The selected messages that are ``dtype.itemsize`` bytes long, as records of ``dtype``, and which they are (a mask)."""
        chosen = selection & (self.lengths == dtype.itemsize)
        return _at_every_byte(self.buffer, dtype)[self.starts[chosen]], chosen


def _at_every_byte(buffer: npt.NDArray[np.uint8], dtype: np.dtype) -> npt.NDArray[Any]:
    """``buffer`` as items of ``dtype`` starting at every byte (a view with a stride of one byte).

    Indexing it with offsets gathers the (unaligned) items there in one 1-D take: 3x faster than a gather of
    byte rows, and the bulk of reading a chunk (measured on a chunk of a 100-vehicle bag).
    """
    count = max(0, buffer.size - dtype.itemsize + 1)
    return np.ndarray(shape=(count,), dtype=dtype, buffer=buffer, offset=0, strides=(1,))


def _gather_u64(buffer: npt.NDArray[np.uint8], at: npt.NDArray[np.int64]) -> npt.NDArray[np.uint64]:
    """The little-endian uint64 at each offset ``at`` of ``buffer``."""
    return _at_every_byte(buffer, np.dtype("<u8"))[at]


@dataclass(frozen=True)
class Outline:
    """Each chunk's first and last log time [ns], in file order (see :meth:`McapScan.outline`)."""

    starts: npt.NDArray[np.uint64]
    ends: npt.NDArray[np.uint64]

    def still_to_come(self, chunks_read: int) -> int | None:
        """The earliest log time of any chunk after the first ``chunks_read``; None if none is left."""
        return int(self._later_minima[chunks_read]) if chunks_read < self.starts.size else None

    @functools.cached_property
    def _later_minima(self) -> npt.NDArray[np.uint64]:
        return np.minimum.accumulate(self.starts[::-1])[::-1]


def _header(window: _Window, at: int) -> tuple[int, int] | None:
    """The opcode and body length of the record at ``at``; None at the end of the file; damage if it is cut short."""
    buffer, here = window.view(at, _RECORD.size)
    if here == len(buffer):
        return None
    if here + _RECORD.size > len(buffer):
        raise McapDamageError(f"the file ends within the record header at offset {at}", corrupt=False)
    opcode, length = _RECORD.unpack_from(buffer, here)
    if length > window.size - at - _RECORD.size:
        raise McapDamageError(f"the record at offset {at} ({length} bytes) runs past the end of the file", corrupt=False)
    return opcode, length


class _Window:
    """A forward window on a file, read in large blocks: a record header costs an unpack, not a read() call."""

    BLOCK = 1 << 22

    def __init__(self, stream: BinaryIO) -> None:
        self.stream = stream
        self.size = stream.seek(0, 2)
        stream.seek(0)
        self.buffer = b""
        self.start = 0  # the file offset of buffer[0]

    def view(self, at: int, length: int) -> tuple[bytes, int]:
        """A buffer holding the ``length`` bytes at file offset ``at`` (fewer at the end of the file), and where they begin."""
        if at + length > self.start + len(self.buffer):
            keep = self.buffer[at - self.start :] if at < self.start + len(self.buffer) else b""
            self.stream.seek(at + len(keep))
            self.buffer = keep + self.stream.read(max(self.BLOCK, length - len(keep)))
            self.start = at
        return self.buffer, at - self.start

    def read(self, at: int, length: int) -> bytes:
        buffer, here = self.view(at, length)
        return buffer[here : here + length]


@dataclass
class McapScan:
    """One forward pass over an MCAP file: its channels, and its messages chunk by chunk.

    After :meth:`batches` is exhausted, ``complete`` says whether the footer was reached; ``truncated`` why
    reading stopped early (None if it did not), ``stopped_at`` the file offset it reached and ``corrupt``
    whether it stopped at a damaged record rather than at the end of a cut file.
    """

    path: Path
    channels: dict[int, Channel] = field(default_factory=dict)
    schemas: dict[int, str] = field(default_factory=dict)
    schema_texts: dict[int, str] = field(default_factory=dict)
    complete: bool = False
    truncated: str | None = None
    stopped_at: int = 0
    corrupt: bool = False
    chunks_read: int = 0  # chunks (and messages outside chunks) whose messages have all been handed on
    _defined: npt.NDArray[np.bool_] = field(default_factory=lambda: np.zeros(1 << 16, dtype=bool))  # by channel ID

    def batches(self) -> Iterator[Messages]:
        """The messages of the file, a chunk at a time, up to the first record that cannot be read."""
        with open(self.path, "rb") as stream:
            window = _Window(stream)
            try:
                magic = window.read(0, len(MAGIC))
                if len(magic) < len(MAGIC):
                    raise McapDamageError(f"the file ends after {len(magic)} bytes, within the MCAP magic", corrupt=False)
                if magic != MAGIC:
                    raise NotMcapError(f"it starts with {magic!r}, not the MCAP magic")
                yield from _coalesced(self._records(window), BATCH_BYTES)
            except McapDamageError as damage:
                self.truncated, self.corrupt = str(damage), damage.corrupt
        if not self.complete and self.truncated is None:
            self.truncated = "the file ends without an MCAP footer"

    def _records(self, window: _Window) -> Iterator[Messages]:
        pending: tuple[bytes, _Indexes] | None = None  # a chunk's records, and the indexes after it
        at = len(MAGIC)  # the offset of the next record
        try:
            while True:
                self.stopped_at = at
                if (header := _header(window, at)) is None:
                    break
                opcode, length = header
                record_at, at = at, at + _RECORD.size + length
                self.stopped_at = at
                if opcode == OP_MESSAGE_INDEX and pending is not None:
                    at = _message_indexes(*window.view(record_at, _RECORD.size + length), record_at, pending[1])
                    self.stopped_at = at
                    continue
                if pending is not None:
                    chunk, pending = pending, None
                    self.chunks_read += 1
                    yield from self._chunk(*chunk)
                if opcode == OP_CHUNK:
                    pending = (self._decompress(window.read(record_at + _RECORD.size, length), record_at), _Indexes())
                elif opcode in (OP_SCHEMA, OP_CHANNEL):
                    self._register(opcode, window.read(record_at + _RECORD.size, length), 0, length)
                elif opcode == OP_MESSAGE:
                    self.chunks_read += 1
                    yield from self._chunk(window.read(record_at, _RECORD.size + length), _Indexes())  # outside chunks: a chunk of one
                elif opcode == OP_FOOTER:
                    self.complete = True
                    break
        except McapDamageError:
            if pending is not None:  # a whole chunk before a record that cannot be read is read all the same
                self.chunks_read += 1
                yield from self._chunk(*pending)
            raise
        if pending is not None:
            self.chunks_read += 1
            yield from self._chunk(*pending)

    def outline(self) -> Outline:
        """The log-time span of every chunk (and of every message outside chunks), in file order, from record headers.

        Nothing is decompressed: this reads the file at disk speed. It registers the schemas and channels found
        outside chunks (the summary repeats every one; a file cut before its summary has them only inside its
        chunks) and stops where :meth:`batches` would stop on a cut, saying so in ``truncated``. Entry k is the
        k-th unit :meth:`batches` counts in ``chunks_read``, so a reader can tell which spans are still to come.
        """
        starts: list[int] = []
        ends: list[int] = []
        with open(self.path, "rb") as stream:
            window = _Window(stream)
            if window.read(0, len(MAGIC)) != MAGIC:
                raise NotMcapError("it does not start with the MCAP magic")
            at = len(MAGIC)
            try:
                while (header := _header(window, at)) is not None:
                    opcode, length = header
                    body_at, at = at + _RECORD.size, at + _RECORD.size + length
                    if opcode == OP_CHUNK and length >= 16:
                        start, end = struct.unpack("<QQ", window.read(body_at, 16))
                        starts.append(start)
                        ends.append(end)
                    elif opcode == OP_MESSAGE and length >= MESSAGE_FIELDS:
                        (log_time,) = _U64.unpack_from(window.read(body_at + 6, 8))
                        starts.append(log_time)
                        ends.append(log_time)
                    elif opcode in (OP_SCHEMA, OP_CHANNEL):
                        self._register(opcode, window.read(body_at, length), 0, length)
                    elif opcode == OP_FOOTER:
                        break
            except McapDamageError as damage:
                self.truncated = str(damage)
        return Outline(np.array(starts, dtype=np.uint64), np.array(ends, dtype=np.uint64))

    def _decompress(self, body: bytes, at: int) -> bytes:
        """A chunk's records, checked against its CRC."""
        try:
            _, _, uncompressed_size, crc = _CHUNK.unpack_from(body)
            compression_length = _U32.unpack_from(body, _CHUNK.size)[0]
            compression = body[_CHUNK.size + 4 : _CHUNK.size + 4 + compression_length].decode()
            records_at = _CHUNK.size + 4 + compression_length + 8
            records_length = _U64.unpack_from(body, records_at - 8)[0]
        except (struct.error, UnicodeDecodeError) as error:
            raise McapDamageError(f"the chunk at offset {at} has a damaged header ({error})", corrupt=True) from error
        compressed = body[records_at : records_at + records_length]
        try:
            if compression == "zstd":
                records = _ZSTD.decompress(compressed, max_output_size=uncompressed_size)
            elif compression == "lz4":
                records = lz4.frame.decompress(compressed)
            elif compression == "":
                records = compressed
            else:
                raise McapDamageError(f"the chunk at offset {at} is compressed with {compression!r}, not zstd or lz4", corrupt=True)
        except (zstandard.ZstdError, RuntimeError) as error:
            message = f"the chunk at offset {at} does not decompress ({type(error).__name__}: {error})"
            raise McapDamageError(message, corrupt=True) from error
        if len(records) != uncompressed_size:
            raise McapDamageError(f"the chunk at offset {at} holds {len(records)} bytes, not {uncompressed_size}", corrupt=True)
        if crc and zlib.crc32(records) != crc:
            raise McapDamageError(f"the chunk at offset {at} fails its CRC check", corrupt=True)
        return records

    def _register(self, opcode: int, body: bytes, start: int, end: int) -> None:
        """A Schema or Channel record."""
        try:
            if opcode == OP_SCHEMA:
                schema_id = _U16.unpack_from(body, start)[0]
                name, at = _string(body, start + 2, end)
                if self.schemas.setdefault(schema_id, name) != name:
                    raise ValueError(f"schema {schema_id} is {self.schemas[schema_id]!r} and {name!r}")
                _, at = _string(body, at, end)  # its encoding
                length = _U32.unpack_from(body, at)[0]
                if at + 4 + length > end:
                    raise ValueError(f"schema {schema_id}'s data runs past its record")
                self.schema_texts.setdefault(schema_id, bytes(body[at + 4 : at + 4 + length]).decode())
            else:
                channel_id, schema_id = struct.unpack_from("<HH", body, start)
                topic, at = _string(body, start + 4, end)
                encoding, at = _string(body, at, end)
                metadata = _string_map(body, at, end)
                channel = Channel(
                    channel_id, topic, self.schemas.get(schema_id, ""), encoding, metadata, self.schema_texts.get(schema_id, "")
                )
                if self.channels.setdefault(channel_id, channel) != channel:
                    raise ValueError(f"channel {channel_id} is {self.channels[channel_id].topic!r} and {topic!r}")
                self._defined[channel_id] = True
        except (struct.error, UnicodeDecodeError, ValueError) as error:
            # the spec: records that share an ID are identical (the summary repeats them); a file that says
            # otherwise has a damaged one, and which one is not known
            raise McapDamageError(f"a damaged schema or channel record ({error})", corrupt=True) from error

    def _chunk(self, records: bytes, indexes: _Indexes) -> Iterator[Messages]:
        buffer = np.frombuffer(records, dtype=np.uint8)
        located = self._located(buffer, indexes)
        if located is None:
            messages = self._walked(records, buffer, [(0, len(records))])
        else:
            indexed, ends = located
            # the gaps between the indexed messages: schemas and channels, or messages the index left out
            record_starts = indexed.starts - _RECORD.size - MESSAGE_FIELDS
            gap_starts, gap_ends = np.concatenate(([0], ends)), np.concatenate((record_starts, [len(records)]))
            gaps = gap_ends > gap_starts
            walked = self._walked(records, buffer, list(zip(gap_starts[gaps].tolist(), gap_ends[gaps].tolist(), strict=True)))
            messages = _merge(walked, indexed)
        if len(messages):
            unknown = ~self._defined[messages.channels]
            if unknown.any():
                raise McapDamageError(f"a message on channel {int(messages.channels[unknown][0])}, which no record defines", corrupt=True)
            yield messages

    def _located(self, buffer: npt.NDArray[np.uint8], indexes: _Indexes) -> tuple[Messages, Offsets] | None:
        """The Message records the indexes point at, in file order, and where each ends; None if they do not fit."""
        if not indexes.channels or indexes.damaged:
            return None
        offsets = np.frombuffer(b"".join(indexes.entries), dtype=_INDEX_ENTRY)["offset"]
        order = np.argsort(offsets)  # unique if the index is right (a repeated offset fails the overlap check)
        indexed_channel = np.repeat(np.array(indexes.channels, dtype=np.uint16), indexes.counts)[order]
        if offsets.size and int(offsets.max()) > buffer.size - _RECORD.size - MESSAGE_FIELDS:
            return None
        starts = offsets[order].astype(np.int64)
        lengths = _gather_u64(buffer, starts + 1)
        ends = starts + _RECORD.size + np.minimum(lengths, buffer.size).astype(np.int64)
        channels = (buffer[starts + 9] | (buffer[starts + 10].astype(np.uint16) << 8)).astype(np.uint16)
        ok = (buffer[starts] == OP_MESSAGE) & (lengths >= MESSAGE_FIELDS) & (ends <= buffer.size) & (channels == indexed_channel)
        if not ok.all() or (starts[1:] < ends[:-1]).any():
            return None
        data_starts = starts + _RECORD.size + MESSAGE_FIELDS
        return Messages(buffer, channels, _gather_u64(buffer, starts + 15), data_starts, ends - data_starts), ends

    def _walked(self, raw: bytes, buffer: npt.NDArray[np.uint8], spans: list[tuple[int, int]]) -> Messages:
        """The messages in byte ranges of ``raw`` walked record by record (schemas and channels registered on the way)."""
        channels: list[int] = []
        log_times: list[int] = []
        starts: list[int] = []
        lengths: list[int] = []
        for start, end in spans:
            at = start
            while at < end:
                if at + _RECORD.size > end:
                    raise McapDamageError(f"a record header cut short in a chunk, at byte {at} of {end}", corrupt=True)
                opcode, length = _RECORD.unpack_from(raw, at)
                body, at = at + _RECORD.size, at + _RECORD.size + length
                if at > end:
                    raise McapDamageError(f"a {length}-byte record runs past its chunk, at byte {body - _RECORD.size}", corrupt=True)
                if opcode == OP_MESSAGE:
                    if length < MESSAGE_FIELDS:
                        raise McapDamageError(f"a {length}-byte message record", corrupt=True)
                    channel, _, log_time, _ = _MESSAGE.unpack_from(raw, body)
                    channels.append(channel)
                    log_times.append(log_time)
                    starts.append(body + MESSAGE_FIELDS)
                    lengths.append(length - MESSAGE_FIELDS)
                elif opcode in (OP_SCHEMA, OP_CHANNEL):
                    self._register(opcode, raw, body, at)
        return Messages(
            buffer,
            np.array(channels, dtype=np.uint16),
            np.array(log_times, dtype=np.uint64),
            np.array(starts, dtype=np.int64),
            np.array(lengths, dtype=np.int64),
        )


@dataclass
class _Indexes:
    """The message indexes after a chunk: per index its channel, its number of entries, and the entries."""

    channels: list[int] = field(default_factory=list)
    counts: list[int] = field(default_factory=list)
    entries: list[bytes] = field(default_factory=list)
    damaged: bool = False  # one of them has a size that is no whole number of entries: the chunk is walked


def _message_indexes(buffer: bytes, here: int, at: int, indexes: _Indexes) -> int:
    """Parse the message indexes that follow a chunk, as many as ``buffer`` holds whole from ``here`` (file offset ``at``).

    One tight loop over the buffer, not a trip through the record loop each: a chunk of a 100-vehicle bag has a
    hundred of them. Returns the file offset after the last one parsed; the caller reads on from there.
    """
    start = here
    header, entry = _RECORD.size + 6, _INDEX_ENTRY.itemsize
    while here + _RECORD.size <= len(buffer) and buffer[here] == OP_MESSAGE_INDEX:
        (length,) = _U64.unpack_from(buffer, here + 1)
        end = here + _RECORD.size + length
        if end > len(buffer):
            break
        if length >= 6:
            channel, size = _INDEX_HEAD.unpack_from(buffer, here + _RECORD.size)
            if size % entry or size > length - 6:
                indexes.damaged = True
            indexes.channels.append(channel)
            indexes.counts.append(size // entry)
            indexes.entries.append(buffer[here + header : here + header + size // entry * entry])
        else:
            indexes.damaged = True
        here = end
    return at + here - start


#: Chunks are handed on together up to this many bytes of records: what a caller does per batch (a dozen numpy
#: calls, each with a fixed cost) is paid once for several 256 KiB chunks.
BATCH_BYTES = 1 << 21


def _coalesced(batches: Iterator[Messages], limit: int) -> Iterator[Messages]:
    """The messages of consecutive chunks joined into batches of about ``limit`` bytes (those read before a damaged record too)."""
    held: list[Messages] = []
    size = 0
    try:
        for batch in batches:
            held.append(batch)
            size += batch.buffer.size
            if size >= limit:
                yield _joined(held)
                held, size = [], 0
    except McapDamageError:
        if held:
            yield _joined(held)
        raise
    if held:
        yield _joined(held)


def _joined(batches: list[Messages]) -> Messages:
    """Messages of several buffers as messages of one (the buffers concatenated, the offsets moved)."""
    if len(batches) == 1:
        return batches[0]
    shifts = np.cumsum([0] + [b.buffer.size for b in batches[:-1]])
    return Messages(
        np.concatenate([b.buffer for b in batches]),
        np.concatenate([b.channels for b in batches]),
        np.concatenate([b.log_times for b in batches]),
        np.concatenate([b.starts + shift for b, shift in zip(batches, shifts, strict=True)]),
        np.concatenate([b.lengths for b in batches]),
    )


def _merge(a: Messages, b: Messages) -> Messages:
    """Two sets of messages of one chunk, in file order."""
    if not len(a):
        return b
    order = np.argsort(np.concatenate((a.starts, b.starts)), kind="stable")
    return Messages(
        a.buffer,
        np.concatenate((a.channels, b.channels))[order],
        np.concatenate((a.log_times, b.log_times))[order],
        np.concatenate((a.starts, b.starts))[order],
        np.concatenate((a.lengths, b.lengths))[order],
    )


def _string(data: bytes, at: int, end: int) -> tuple[str, int]:
    length = _U32.unpack_from(data, at)[0]
    if at + 4 + length > end:
        raise ValueError(f"a {length}-byte string runs past its record")
    return data[at + 4 : at + 4 + length].decode(), at + 4 + length


def _string_map(data: bytes, at: int, end: int) -> dict[str, str]:
    length = _U32.unpack_from(data, at)[0]
    at, stop = at + 4, at + 4 + length
    if stop > end:
        raise ValueError(f"a {length}-byte map runs past its record")
    entries: dict[str, str] = {}
    while at < stop:
        key, at = _string(data, at, stop)
        entries[key], at = _string(data, at, stop)
    return entries
