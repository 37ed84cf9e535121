"""The run codecs: one struct per message, byte for byte what rosbags' CDR serializer writes."""

from __future__ import annotations

import hashlib
import hmac
import string

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoon_core.bag.writer import typestore
from platoon_core.graph.authentication import RunKey
from platoon_core.graph.cdr import FRAME_ID, STATE_FIELDS, DisturbanceCodec, StateCodec, decode, encode_rejected
from platoon_core.graph.contract import DISTURBANCE_TYPE, REJECTED_TYPE, STATE_TYPE
from tests.fuzzing import budget

run_ids = st.text(string.ascii_letters + string.digits + "_-", min_size=0, max_size=24)
stamps = st.integers(0, (2**31 - 1) * 10**9 + 999_999_999)  # builtin_interfaces/Time: int32 seconds
indices = st.integers(0, 2**32 - 1)
steps = st.integers(0, 2**64 - 1)
floats = st.floats(allow_nan=False, width=64)


def header(store, stamp_ns: int):  # type: ignore[no-untyped-def]
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    return Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=FRAME_ID)


#: A key known to the test, so that each tag is checked against HMAC-SHA256 computed here.
SECRET = bytes(range(32))


def tag(data: bytes) -> np.ndarray:
    """The message's tag as rosbags holds it, after checking it is RFC 2104's HMAC-SHA256 of what precedes it."""
    assert data[-16:] == hmac.new(SECRET, data[:-16], hashlib.sha256).digest()[:16]
    return np.frombuffer(data[-16:], dtype=np.uint8)


@budget(300)
@given(
    run_id=run_ids,
    stamp_ns=stamps,
    index=indices,
    step=steps,
    values=st.tuples(*[floats] * len(STATE_FIELDS)),
    link_age=floats,
    fallback=st.booleans(),
)
def test_a_state_is_encoded_as_rosbags_serializes_it_and_decoded_back(
    run_id: str, stamp_ns: int, index: int, step: int, values: tuple[float, ...], link_age: float, fallback: bool
) -> None:
    store, codec = typestore(), StateCodec(run_id, RunKey(SECRET))
    data = codec.encode(stamp_ns, index, step, values, link_age, fallback)
    message = store.types[STATE_TYPE](header(store, stamp_ns), run_id, index, step, *values, link_age, int(fallback), tag(data))
    assert data == bytes(store.serialize_cdr(message, STATE_TYPE))
    assert codec.authentic(data)
    assert len(data) == codec.size and codec.belongs(data)
    assert codec.decode(data) == (index, step, values[0], values[1])


@budget(300)
@given(run_id=run_ids, stamp_ns=stamps, index=indices, first=steps, last=steps, force=floats)
def test_a_disturbance_is_encoded_as_rosbags_serializes_it_and_decoded_back(
    run_id: str, stamp_ns: int, index: int, first: int, last: int, force: float
) -> None:
    store, codec = typestore(), DisturbanceCodec(run_id, RunKey(SECRET))
    data = codec.encode(stamp_ns, index, first, last, force)
    message = store.types[DISTURBANCE_TYPE](header(store, stamp_ns), run_id, index, first, last, force, tag(data))
    assert data == bytes(store.serialize_cdr(message, DISTURBANCE_TYPE))
    assert codec.authentic(data)
    assert codec.belongs(data) and codec.decode(data) == (index, first, last, force)
    assert not StateCodec(run_id).belongs(data), "a disturbance is never taken for a state"


@budget(200)
@given(run_id=run_ids, step=steps, at=st.integers(0, 10**6), flip=st.integers(1, 255))
def test_a_state_changed_in_any_byte_or_tagged_with_another_key_is_not_authentic(run_id: str, step: int, at: int, flip: int) -> None:
    codec = StateCodec(run_id, RunKey(SECRET))
    data = codec.encode(0, 3, step, (1.0, 2.0, 0.0, 0.0, 0.0, 0.0))
    changed = bytearray(data)
    changed[at % len(data)] ^= flip
    assert codec.belongs(data) and codec.authentic(data)
    assert not codec.authentic(bytes(changed))
    assert not codec.authentic(StateCodec(run_id, RunKey.generate()).encode(0, 3, step, (1.0, 2.0, 0.0, 0.0, 0.0, 0.0)))
    assert not codec.authentic(StateCodec(run_id).encode(0, 3, step, (1.0, 2.0, 0.0, 0.0, 0.0, 0.0))), "a zero tag is no tag"


@pytest.mark.parametrize("length", range(1, 65))
def test_every_fixed_size_message_is_a_whole_number_of_4_bytes(length: int) -> None:
    """DDS pads a serialized payload to 4 bytes (and says so in the encapsulation's options): a message the codecs
    take by its exact size and encapsulation must need no padding, whatever the run ID's length."""
    run_id = "r" * length
    assert StateCodec(run_id).size % 4 == 0 and DisturbanceCodec(run_id).size % 4 == 0


def test_a_state_says_what_its_links_gave_it_and_decodes_in_every_older_layout() -> None:
    data = StateCodec("r").encode(7, 2, 9, (1.5,) * 6, link_age=0.25, fallback=True)
    (record,) = decode([data])
    assert (record["link_age"], record["law_in_use"]) == (0.25, 1)
    before_links = data[: -16 - 12] + data[-16:]  # the tag right after the spacing error
    for older in (decode([before_links]), decode([before_links[:-16]])):
        assert "link_age" not in (older.dtype.names or ())
        assert all(older[name].tobytes() == record[name].tobytes() for name in ("index", "step", *STATE_FIELDS))


def test_states_and_disturbances_of_a_bag_from_before_tags_are_decoded_too() -> None:
    for kind, data in (
        ("state", StateCodec("r").encode(7, 2, 9, (1.5,) * 6)[: -16 - 12] + bytes(16)),  # before the link fields
        ("disturbance", DisturbanceCodec("r").encode(7, 2, 9, 11, 0.5)),
    ):
        tagged, untagged = decode([data], kind), decode([data[:-16]], kind)
        assert tagged.dtype.itemsize == untagged.dtype.itemsize + 16 and "tag" not in (untagged.dtype.names or ())
        for name in untagged.dtype.names or ():
            assert tagged[name].tobytes() == untagged[name].tobytes(), name


@budget(200)
@given(stamp_ns=stamps, topic=st.text(max_size=60), reason=st.text(max_size=200), data=st.binary(max_size=300))
def test_a_quarantined_message_is_encoded_as_rosbags_serializes_it(stamp_ns: int, topic: str, reason: str, data: bytes) -> None:
    store = typestore()
    topic, reason = topic.replace("\0", ""), reason.replace("\0", "")  # ROS strings end at their first NUL
    encoded = encode_rejected(stamp_ns, topic, reason, data)
    message = store.deserialize_cdr(encoded, REJECTED_TYPE)
    assert (message.topic, message.reason, message.data.tobytes()) == (topic, reason.encode(errors="replace").decode(), data)
    expected = store.types[REJECTED_TYPE](header(store, stamp_ns), topic, reason, np.frombuffer(data, dtype=np.uint8))
    assert encoded == bytes(store.serialize_cdr(expected, REJECTED_TYPE))
