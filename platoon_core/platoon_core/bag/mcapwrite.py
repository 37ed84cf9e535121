"""An MCAP writer that batches: messages appended to the open chunk's bytes, whole chunks compressed off the hot path.

The mcap library's Writer builds a record object per message and compresses on the calling thread; the
supervisor's recorder paid about 20 µs a message through it (bench/run_all.py --sections data). Here a message
costs one struct pack and a bytearray append, fixed-size messages go in as numpy rows in bulk, and a full chunk
is compressed, CRC'd and written by one background thread (zstd releases the GIL), in order. Everything is
written as the spec says and as the mcap library writes it (chunks with their message indexes, the summary with
schemas, channels, statistics, metadata and chunk indexes, summary offsets, the footer with the summary CRC);
the mcap library, rosbags and the strict rosbag2 checks read every file.

Crash safety: each chunk is flushed to the file as soon as it is compressed, and a chunk is handed over only
once the one before is on disk; a writer killed without warning loses the open chunk and at most the one being
compressed (a few milliseconds of messages); :meth:`McapWriter.flush` writes both.

Format: https://mcap.dev/spec.
"""

from __future__ import annotations

import struct
import threading
import zlib
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from queue import Queue
from typing import BinaryIO

import numpy as np
import numpy.typing as npt
import zstandard

from platoon_core.bag.mcapscan import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_DATA_END,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_MESSAGE_INDEX,
    OP_SCHEMA,
)

OP_CHUNK_INDEX, OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET = 8, 11, 12, 13, 14
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<BQHIQQ")  # record header, then channel_id, sequence, log_time, publish_time
#: zstd level 1: 3x faster than the library's default at a few % more bytes (measured on a platoon bag, see BENCHMARKS.md).
ZSTD_LEVEL = 1
NO_TIME = 1 << 64


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack("<I", len(data)) + data


def _bytes(data: bytes) -> bytes:
    return struct.pack("<I", len(data)) + data


def _string_map(entries: dict[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in entries.items())
    return struct.pack("<I", len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD.pack(opcode, len(body)) + body


#: The fixed part of a Message record: opcode, length, then channel_id, sequence, log_time, publish_time (packed).
_HEADER_FIELDS = [("opcode", "u1"), ("length", "<u8"), ("channel_id", "<u2"), ("sequence", "<u4"), ("log_time", "<u8")]
_HEADER_FIELDS.append(("publish_time", "<u8"))
_HEADER = np.dtype(_HEADER_FIELDS)


def message_records_dtype(size: int) -> np.dtype:
    """One Message record of ``size`` data bytes, as a numpy record (packed, little-endian)."""
    return np.dtype([*_HEADER_FIELDS, ("data", "u1", (size,))])


@dataclass
class _Chunk:
    """The open chunk: its records, and the (channel, log_time, offset) of each of its messages, for the indexes.

    Single messages wait in plain lists (five appends: the recorder's whole cost per message) and become records
    in bulk, with numpy, when anything else is appended or the chunk closes (:meth:`materialise`).
    """

    records: bytearray = field(default_factory=bytearray)
    blocks: list[npt.NDArray[np.uint64]] = field(default_factory=list)  # (n, 3) arrays of channel, log_time, offset
    start: int = NO_TIME  # the earliest log time of its messages (NO_TIME: none yet)
    end: int = 0
    size: int = 0  # bytes of records, the waiting messages' included
    channels: list[int] = field(default_factory=list)  # the waiting messages'
    log_times: list[int] = field(default_factory=list)
    publish_times: list[int] = field(default_factory=list)
    sequences: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)

    def append(self, record: bytes) -> None:
        """A record after every message so far."""
        self.materialise()
        self.records += record
        self.size += len(record)

    def materialise(self) -> None:
        """The waiting single messages as Message records at the end of ``records`` (headers and data placed by numpy)."""
        count = len(self.channels)
        if not count:
            return
        lengths = np.fromiter(map(len, self.data), dtype=np.int64, count=count)
        headers = np.empty(count, dtype=_HEADER)
        headers["opcode"], headers["length"] = OP_MESSAGE, lengths + 22
        headers["channel_id"], headers["sequence"] = self.channels, self.sequences
        headers["log_time"], headers["publish_time"] = self.log_times, self.publish_times
        record_sizes = lengths + _HEADER.itemsize
        starts = np.concatenate(([0], np.cumsum(record_sizes)[:-1]))
        out = np.empty(int(record_sizes.sum()), dtype=np.uint8)
        is_header = np.zeros(out.size, dtype=bool)
        is_header[(starts[:, None] + np.arange(_HEADER.itemsize)).ravel()] = True
        out[is_header] = headers.view(np.uint8)
        out[~is_header] = np.frombuffer(b"".join(self.data), dtype=np.uint8)
        times = np.array(self.log_times, dtype=np.uint64)
        offsets = (starts + len(self.records)).astype(np.uint64)
        self.blocks.append(np.stack((np.array(self.channels, dtype=np.uint64), times, offsets), axis=1))
        self.records += out.tobytes()
        self.times(int(times.min()), int(times.max()))
        for waiting in (self.channels, self.log_times, self.publish_times, self.sequences, self.data):
            waiting.clear()

    def times(self, low: int, high: int) -> None:
        self.start = min(self.start, low)
        self.end = max(self.end, high)

    def indexes(self) -> Iterator[tuple[int, npt.NDArray[np.uint64]]]:
        """Per channel (in ID order), its message index entries (log_time, offset) in file order."""
        if not self.blocks:
            return
        located = np.concatenate(self.blocks)
        located = located[np.lexsort((located[:, 2], located[:, 0]))]
        channels, starts = np.unique(located[:, 0], return_index=True)
        yield from zip(channels.tolist(), np.split(located[:, 1:], starts[1:]), strict=True)


class McapWriter:
    """An MCAP file written from serialized messages (profile ``ros2``), chunked and indexed as the mcap library does."""

    def __init__(self, stream: BinaryIO, chunk_size: int, compression: bool = True, profile: str = "ros2", library: str = "") -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = "zstd" if compression else ""
        self._schemas: dict[int, bytes] = {}  # id -> its Schema record
        self._channels: dict[int, bytes] = {}
        self._metadata: list[tuple[int, str, bytes]] = []  # offset, name, its Metadata record
        self._chunk_indexes: list[bytes] = []
        self._channel_counts: dict[int, int] = defaultdict(int)
        self._message_count = 0
        self._times: tuple[int, int] | None = None
        self._chunk = _Chunk()
        self._offset = 0  # bytes written to the stream (by the writer thread once it runs)
        self._write(MAGIC + _record(OP_HEADER, _string(profile) + _string(library)))
        self._queue: Queue[tuple[bytes, _Chunk] | None] = Queue()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._compress_and_write, name="mcap-writer", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ declaring

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        self._schemas[schema_id] = _record(OP_SCHEMA, struct.pack("<H", schema_id) + _string(name) + _string(encoding) + _bytes(data))
        self._chunk.append(self._schemas[schema_id])
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        channel_id = len(self._channels)
        body = struct.pack("<HH", channel_id, schema_id) + _string(topic) + _string(message_encoding) + _string_map(metadata)
        self._channels[channel_id] = _record(OP_CHANNEL, body)
        self._chunk.append(self._channels[channel_id])
        return channel_id

    # ------------------------------------------------------------------ writing

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        """One message: five appends (the recorder's hot path; the record is made in bulk with its chunk)."""
        chunk = self._chunk
        chunk.channels.append(channel_id)
        chunk.log_times.append(log_time)
        chunk.publish_times.append(publish_time)
        chunk.sequences.append(sequence)
        chunk.data.append(data)
        chunk.size += 31 + len(data)
        if chunk.size >= self._chunk_size:
            self._close_chunk()

    def add_rows(self, channel_ids: npt.NDArray[np.integer], log_times: npt.NDArray[np.integer], rows: npt.NDArray[np.uint8]) -> None:
        """Many messages of one size at once: ``rows`` (count, size) of serialized data, in the order given."""
        count, size = rows.shape
        if count == 0:
            return
        record_size = _RECORD.size + 22 + size
        done = 0
        while done < count:
            room = max(1, (self._chunk_size - self._chunk.size) // record_size)  # at least one: a record may exceed a chunk
            take = min(count - done, room)
            self._add_block(channel_ids[done : done + take], log_times[done : done + take], rows[done : done + take])
            done += take
            if self._chunk.size >= self._chunk_size:
                self._close_chunk()

    def _add_block(self, channel_ids: npt.NDArray[np.integer], log_times: npt.NDArray[np.integer], rows: npt.NDArray[np.uint8]) -> None:
        count, size = rows.shape
        records = np.empty(count, dtype=message_records_dtype(size))
        records["opcode"] = OP_MESSAGE
        records["length"] = 22 + size
        records["channel_id"] = channel_ids
        records["sequence"] = 0
        records["log_time"] = log_times
        records["publish_time"] = log_times
        records["data"] = rows
        chunk = self._chunk
        chunk.materialise()  # the single messages before these rows go before them
        offsets = len(chunk.records) + np.arange(count, dtype=np.uint64) * np.uint64(records.itemsize)
        chunk.records += records.tobytes()
        chunk.size += records.nbytes
        times = np.asarray(log_times, dtype=np.uint64)
        chunk.blocks.append(np.stack((np.asarray(channel_ids, dtype=np.uint64), times, offsets), axis=1))
        chunk.times(int(times.min()), int(times.max()))

    def add_metadata(self, name: str, entries: dict[str, str]) -> None:
        """A Metadata record (after the chunks so far, as the mcap library writes it)."""
        record = _record(OP_METADATA, _string(name) + _string_map(entries))
        self.flush()  # the writer thread is idle: the record goes after every chunk closed so far
        self._metadata.append((self._offset, name, record))
        self._write(record)

    # ------------------------------------------------------------------ chunks

    def _close_chunk(self) -> None:
        chunk, self._chunk = self._chunk, _Chunk()
        chunk.materialise()
        if not chunk.records:
            return
        if chunk.start != NO_TIME:
            low, high = self._times or (chunk.start, chunk.end)
            self._times = (min(low, chunk.start), max(high, chunk.end))
        self._queue.join()  # the previous chunk is on disk: at most one closed chunk is ever in flight
        self._raise_if_failed()
        self._queue.put((bytes(chunk.records), chunk))

    def _compress_and_write(self) -> None:
        """The writer thread: chunks in the order they were closed, each with its message indexes, flushed."""
        compressor = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
        while (item := self._queue.get()) is not None:
            try:
                records, chunk = item
                compressed = compressor.compress(records) if self._compression else records
                start = 0 if chunk.start == NO_TIME else chunk.start
                body = struct.pack("<QQQI", start, chunk.end, len(records), zlib.crc32(records))
                body += _string(self._compression) + struct.pack("<Q", len(compressed))
                chunk_at = self._offset
                chunk_record = _RECORD.pack(OP_CHUNK, len(body) + len(compressed)) + body
                indexes: list[bytes] = []
                index_offsets: dict[int, int] = {}
                index_at = chunk_at + len(chunk_record) + len(compressed)
                for channel_id, located in chunk.indexes():
                    entries = located.astype("<u8").tobytes()
                    self._channel_counts[channel_id] += len(located)
                    self._message_count += len(located)
                    index_offsets[channel_id] = index_at
                    index_at += _RECORD.size + 6 + len(entries)
                    indexes.append(_record(OP_MESSAGE_INDEX, struct.pack("<HI", channel_id, len(entries)) + entries))
                index_bytes = b"".join(indexes)
                self._write(chunk_record, compressed, index_bytes)
                self._stream.flush()
                offsets_map = b"".join(struct.pack("<HQ", c, o) for c, o in index_offsets.items())
                self._chunk_indexes.append(
                    _record(
                        OP_CHUNK_INDEX,
                        struct.pack("<QQQQ", start, chunk.end, chunk_at, len(chunk_record) + len(compressed))
                        + struct.pack("<I", len(offsets_map))
                        + offsets_map
                        + struct.pack("<Q", len(index_bytes))
                        + _string(self._compression)
                        + struct.pack("<QQ", len(compressed), len(records)),
                    )
                )
            except BaseException as error:
                self._error = error
            finally:
                self._queue.task_done()
        self._queue.task_done()

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            raise OSError(f"writing the MCAP file failed: {self._error}") from self._error

    def _write(self, *parts: bytes) -> None:
        for part in parts:
            self._stream.write(part)
            self._offset += len(part)

    def flush(self) -> None:
        """Write out the open chunk and wait until every chunk is on disk."""
        self._close_chunk()
        self._queue.join()
        self._raise_if_failed()
        self._stream.flush()

    # ------------------------------------------------------------------ finishing

    def finish(self) -> None:
        """The last chunk, the data end, the summary and the footer."""
        self.flush()
        self._queue.put(None)
        self._thread.join()
        self._write(_record(OP_DATA_END, struct.pack("<I", 0)))
        summary_start = self._offset
        groups: list[tuple[int, bytes]] = [
            (OP_SCHEMA, b"".join(self._schemas.values())),
            (OP_CHANNEL, b"".join(self._channels.values())),
            (OP_STATISTICS, _record(OP_STATISTICS, self._statistics())),
            (OP_METADATA_INDEX, b"".join(self._metadata_indexes())),
            (OP_CHUNK_INDEX, b"".join(self._chunk_indexes)),
        ]
        offsets = []
        summary = bytearray()
        for opcode, group in groups:
            if group:
                offsets.append(_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, summary_start + len(summary), len(group))))
                summary += group
        summary_offset_start = summary_start + len(summary)
        summary += b"".join(offsets)
        footer_head = _RECORD.pack(OP_FOOTER, 20) + struct.pack("<QQ", summary_start, summary_offset_start)
        crc = zlib.crc32(bytes(summary) + footer_head)
        self._write(bytes(summary), footer_head, struct.pack("<I", crc), MAGIC)
        self._stream.flush()

    def _statistics(self) -> bytes:
        low, high = self._times or (0, 0)
        counts = b"".join(struct.pack("<HQ", c, n) for c, n in sorted(self._channel_counts.items()))
        sizes = (len(self._schemas), len(self._channels), 0, len(self._metadata), len(self._chunk_indexes))  # no attachments
        return struct.pack("<QHIIII", self._message_count, *sizes) + struct.pack("<QQ", low, high) + struct.pack("<I", len(counts)) + counts

    def _metadata_indexes(self) -> list[bytes]:
        return [_record(OP_METADATA_INDEX, struct.pack("<QQ", at, len(record)) + _string(name)) for at, name, record in self._metadata]
