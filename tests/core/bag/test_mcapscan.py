"""The chunk-at-a-time MCAP reader reads what the mcap library reads, for every way an MCAP file is written.

The reference is the mcap library's StreamReader (the format's own Python implementation): same messages, same
channels, same order, for chunked and unchunked files, zstd, lz4 and no compression, with and without message
indexes, and for an index that lies.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

from platoon_core.bag.mcapscan import OP_MESSAGE_INDEX, McapScan, NotMcapError
from tests.fuzzing import budget

Written = list[tuple[str, int, bytes]]  # (topic, log_time, data) in file order


def write(path: Path, messages: Written, **options: object) -> None:
    with open(path, "wb") as stream:
        writer = Writer(stream, **options)  # type: ignore[arg-type]
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema(name="std_msgs/msg/String", encoding="ros2msg", data=b"string data")
        channels: dict[str, int] = {}
        for sequence, (topic, log_time, data) in enumerate(messages):
            if topic not in channels:
                channels[topic] = writer.register_channel(topic, "cdr", schema, {"offered_qos_profiles": ""})
            writer.add_message(channels[topic], log_time=log_time, data=data, publish_time=log_time, sequence=sequence)
        writer.finish()


def by_mcap(path: Path) -> Written:
    """What the mcap library's stream reader (CRCs checked) reads."""
    topics: dict[int, str] = {}
    read: Written = []
    with open(path, "rb") as stream:
        for record in StreamReader(stream, validate_crcs=True).records:
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Message):
                read.append((topics[record.channel_id], record.log_time, record.data))
    return read


def by_scan(path: Path) -> tuple[Written, McapScan]:
    scan = McapScan(path)
    read: Written = []
    for batch in scan.batches():
        topics = [scan.channels[c].topic for c in batch.channels.tolist()]
        read += zip(topics, batch.log_times.tolist(), batch.data(), strict=True)
    return read, scan


message_lists = st.lists(
    st.tuples(st.sampled_from(["/a", "/b", "/platoon/vehicle_1/state"]), st.integers(0, 2**63 - 1), st.binary(max_size=300)),
    max_size=400,
)
writer_options = st.fixed_dictionaries(
    {
        "chunk_size": st.sampled_from([64, 1024, 65536, 1 << 20]),
        "compression": st.sampled_from([CompressionType.ZSTD, CompressionType.LZ4, CompressionType.NONE]),
        "index_types": st.sampled_from([IndexType.ALL, IndexType.NONE, IndexType.CHUNK, IndexType.MESSAGE]),
        "use_chunking": st.booleans(),
        "enable_crcs": st.booleans(),
    }
)


@budget(150)
@given(messages=message_lists, options=writer_options)
def test_it_reads_what_the_mcap_library_reads_however_the_file_was_written(tmp_path: Path, messages: Written, options: dict) -> None:
    path = tmp_path / "any.mcap"
    write(path, messages, **options)
    read, scan = by_scan(path)
    assert read == by_mcap(path) == messages
    assert scan.complete and scan.truncated is None
    assert {c.topic for c in scan.channels.values()} == {topic for topic, _, _ in messages}


def test_fixed_size_records_are_the_messages_of_that_size(tmp_path: Path) -> None:
    messages = [("/s", k, struct.pack("<Qd", k, k / 2)) for k in range(500)] + [("/t", 7, b"short")]
    path = tmp_path / "rows.mcap"
    write(path, messages, chunk_size=2048)
    rows = []
    scan = McapScan(path)
    for batch in scan.batches():
        on_s = batch.channels == next(c.id for c in scan.channels.values() if c.topic == "/s")
        block, chosen = batch.fixed(on_s, np.dtype([("k", "<u8"), ("half", "<f8")]))
        assert chosen.sum() == len(block) == on_s.sum()
        rows.append(block)
    values = np.concatenate(rows)
    assert values["k"].tolist() == list(range(500)) and np.array_equal(values["half"], np.arange(500) / 2)


def message_index_spans(data: bytes) -> list[tuple[int, int]]:
    """(start, length) of every message index record's body, found with the mcap library's own record offsets."""
    spans = []
    at = 8
    while at < len(data):
        opcode, length = struct.unpack_from("<BQ", data, at)
        if opcode == OP_MESSAGE_INDEX:
            spans.append((at + 9, length))
        at += 9 + length
        if opcode == 2:  # the footer
            break
    return spans


@budget(60)
@given(messages=message_lists.filter(lambda m: len(m) > 5), flips=st.lists(st.tuples(st.integers(0), st.integers(1, 255)), min_size=1))
def test_a_message_index_that_lies_changes_nothing(tmp_path: Path, messages: Written, flips: list[tuple[int, int]]) -> None:
    """The index is only a shortcut: whatever it says, the messages read are the chunk's (the chunk is CRC-checked)."""
    path = tmp_path / "lying.mcap"
    write(path, messages, chunk_size=1024)
    data = bytearray(path.read_bytes())
    spans = message_index_spans(bytes(data))
    for where, mask in flips:
        start, length = spans[where % len(spans)]
        if length > 6:  # the entries, after channel ID and byte length (those are read for framing)
            data[start + 6 + where % (length - 6)] ^= mask
    path.write_bytes(bytes(data))
    read, scan = by_scan(path)
    assert read == messages and scan.truncated is None


def test_a_file_without_the_magic_is_not_mcap(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(b"not an mcap file" * 4)
    with pytest.raises(NotMcapError):
        list(McapScan(path).batches())


@pytest.mark.parametrize("keep", [0, 5, 8, 100, 0.5, 0.9])
def test_a_cut_file_is_read_up_to_its_last_whole_chunk_and_says_so(tmp_path: Path, keep: float) -> None:
    messages = [("/a", k, bytes(40)) for k in range(2000)]
    path = tmp_path / "cut.mcap"
    write(path, messages, chunk_size=4096)
    data = path.read_bytes()
    path.write_bytes(data[: int(keep * len(data)) if isinstance(keep, float) else keep])
    read, scan = by_scan(path)
    assert read == messages[: len(read)], "a prefix of what was written"
    assert scan.truncated is not None and not scan.complete and not scan.corrupt
    if isinstance(keep, float):
        assert 0 < len(read) < len(messages)


def test_a_damaged_chunk_stops_the_reading_there_and_is_called_corrupt(tmp_path: Path) -> None:
    messages = [("/a", k, bytes(range(40))) for k in range(2000)]
    path = tmp_path / "flipped.mcap"
    write(path, messages, chunk_size=4096, compression=CompressionType.NONE)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # inside a chunk's records: its CRC no longer matches
    path.write_bytes(bytes(data))
    read, scan = by_scan(path)
    assert read == messages[: len(read)] and 0 < len(read) < len(messages)
    assert scan.corrupt and "CRC" in (scan.truncated or "")
    assert scan.stopped_at > len(data) // 2, "past the damaged chunk"


def test_a_channel_the_summary_redefines_differently_is_damage(tmp_path: Path) -> None:
    """The spec: records sharing an ID are identical. A flipped byte in the summary's copy ('/platoon/veiicle_7/state')
    must not make a second topic of one channel (the tools would meet a KeyError)."""
    messages = [("/platoon/vehicle_7/state", k, b"x") for k in range(100)]
    path = tmp_path / "redefined.mcap"
    write(path, messages, chunk_size=256, compression=CompressionType.NONE)
    data = path.read_bytes()
    last = data.rindex(b"/platoon/vehicle_7/state")  # the summary's Channel record
    path.write_bytes(data[:last] + b"/platoon/veiicle_7/state" + data[last + 24 :])
    read, scan = by_scan(path)
    assert read == messages, "every chunk before the summary is read"
    assert scan.corrupt and "channel 1 is '/platoon/vehicle_7/state' and '/platoon/veiicle_7/state'" in (scan.truncated or "")


def test_records_across_the_read_ahead_blocks_read_the_same(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A file many times the read-ahead block, so that records straddle the blocks' ends."""
    from platoon_core.bag import mcapscan

    messages = [("/a" if k % 3 else "/b", k, bytes([k % 256]) * (k % 700)) for k in range(3000)]
    path = tmp_path / "blocks.mcap"
    write(path, messages, chunk_size=3000)
    monkeypatch.setattr(mcapscan._Window, "BLOCK", 1000)
    assert path.stat().st_size > 100 * mcapscan._Window.BLOCK
    assert by_scan(path)[0] == messages
