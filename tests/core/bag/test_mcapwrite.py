"""The batched MCAP writer writes files the mcap library reads exactly as written, summary and indexes included."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
import zstandard
from hypothesis import given
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader

from platoon_core.bag.mcapwrite import McapWriter
from tests.core.bag.test_mcapscan import Written, by_mcap, by_scan
from tests.fuzzing import budget

TOPICS = ("/a", "/b", "/platoon/vehicle_1/state")

#: A run of single messages, or a block of same-size messages written in bulk (add_rows).
batches = st.lists(
    st.one_of(
        st.tuples(st.just("single"), st.sampled_from(TOPICS), st.integers(0, 2**63 - 1), st.binary(max_size=200)),
        st.tuples(
            st.just("rows"),
            st.lists(st.tuples(st.sampled_from(TOPICS), st.integers(0, 2**63 - 1)), max_size=60),
            st.integers(0, 120),
        ),
    ),
    max_size=30,
)


def write(path: Path, plan: list, chunk_size: int, compression: bool, finish: bool = True) -> tuple[Written, McapWriter]:
    """Write ``plan`` and return the messages in the order written."""
    written: Written = []
    stream = open(path, "wb")  # noqa: SIM115 - left open (not finished) to stand for a killed writer
    writer = McapWriter(stream, chunk_size=chunk_size, compression=compression, library="test")
    schema = writer.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
    channels = {topic: writer.register_channel(topic, "cdr", schema, {"offered_qos_profiles": ""}) for topic in TOPICS}
    for n, item in enumerate(plan):
        if item[0] == "single":
            _, topic, log_time, data = item
            writer.add_message(channels[topic], log_time, data, log_time)
            written.append((topic, log_time, data))
        else:
            _, messages, size = item
            rows = (np.arange(len(messages) * size, dtype=np.uint64) % 251 + n).astype(np.uint8).reshape(len(messages), size)
            ids = np.array([channels[topic] for topic, _ in messages], dtype=np.uint16)
            times = np.array([log_time for _, log_time in messages], dtype=np.uint64)
            writer.add_rows(ids, times, rows)
            written += [(topic, log_time, row.tobytes()) for (topic, log_time), row in zip(messages, rows, strict=True)]
    if finish:
        writer.add_metadata("rosbag2", {"serialized_metadata": "x: 1\n"})
        writer.finish()
        stream.close()
    return written, writer


@budget(120)
@given(plan=batches, chunk_size=st.sampled_from([1, 500, 4096, 1 << 18]), compression=st.booleans())
def test_the_mcap_library_reads_back_exactly_what_was_written(tmp_path: Path, plan: list, chunk_size: int, compression: bool) -> None:
    path = tmp_path / "written.mcap"
    written, _ = write(path, plan, chunk_size, compression)
    assert by_mcap(path) == written, "the stream, CRCs checked"
    assert by_scan(path)[0] == written
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        assert stats.message_count == len(written) and stats.chunk_count == len(summary.chunk_indexes)
        counts = {topic: sum(t == topic for t, _, _ in written) for topic in TOPICS}
        assert {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()} == {t: n for t, n in counts.items() if n}
        if written:
            assert (stats.message_start_time, stats.message_end_time) == (min(t for _, t, _ in written), max(t for _, t, _ in written))
        # the seeking reader (chunk indexes, log-time order) and the metadata index
        in_time_order = sorted(written, key=lambda m: m[1])
        read = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(log_time_order=True)]
        assert sorted(read, key=lambda m: m[1]) == in_time_order and [t for _, t, _ in read] == [t for _, t, _ in in_time_order]
        assert [(m.name, m.metadata) for m in reader.iter_metadata()] == [("rosbag2", {"serialized_metadata": "x: 1\n"})]
    assert_indexes_point_at_their_records(path)
    assert_summary_crc(path)


def assert_indexes_point_at_their_records(path: Path) -> None:
    """Each chunk index's offsets are its chunk's and its message indexes' records; each index entry is a message."""
    data = path.read_bytes()
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    for index in summary.chunk_indexes:
        assert (
            data[index.chunk_start_offset] == 0x06
            and struct.unpack_from("<Q", data, index.chunk_start_offset + 1)[0] + 9 == index.chunk_length
        )
        for channel_id, offset in index.message_index_offsets.items():
            assert data[offset] == 0x07 and struct.unpack_from("<H", data, offset + 9)[0] == channel_id
    with open(path, "rb") as stream:
        records = list(StreamReader(stream, emit_chunks=True).records)
    chunk = b""
    for record in records:
        if isinstance(record, Chunk):
            chunk = zstandard.ZstdDecompressor().decompress(record.data, record.uncompressed_size) if record.compression else record.data
        elif isinstance(record, MessageIndex):
            for _, offset in record.records:
                assert chunk[offset] == 0x05 and struct.unpack_from("<H", chunk, offset + 9)[0] == record.channel_id


def assert_summary_crc(path: Path) -> None:
    data = path.read_bytes()
    footer = len(data) - 8 - 29  # magic, then the footer record (1 + 8 + 20)
    assert data[footer] == 0x02
    summary_start, _, crc = struct.unpack_from("<QQI", data, footer + 9)
    if summary_start:
        assert zlib.crc32(data[summary_start : footer + 9 + 16]) == crc


@budget(40)
@given(plan=batches)
def test_a_killed_writer_leaves_every_flushed_chunk_readable(tmp_path: Path, plan: list) -> None:
    """What is on disk after a flush, without the summary (the process killed then), reads as all it flushed."""
    path = tmp_path / "killed.mcap"
    written, writer = write(path, plan, 512, True, finish=False)
    writer.flush()
    on_disk = tmp_path / "copy.mcap"
    on_disk.write_bytes(path.read_bytes())  # the file as a kill -9 now would leave it
    read, scan = by_scan(on_disk)
    assert read == written and not scan.complete and scan.truncated is not None
