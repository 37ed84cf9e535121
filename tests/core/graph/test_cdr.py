"""The run codecs: one struct per message, byte for byte what rosbags' CDR serializer writes."""

from __future__ import annotations

import string

from hypothesis import given
from hypothesis import strategies as st

from platoon_core.bag.writer import typestore
from platoon_core.graph.cdr import FRAME_ID, STATE_FIELDS, DisturbanceCodec, StateCodec
from platoon_core.graph.contract import DISTURBANCE_TYPE, STATE_TYPE
from tests.fuzzing import budget

run_ids = st.text(string.ascii_letters + string.digits + "_-", min_size=0, max_size=24)
stamps = st.integers(0, (2**31 - 1) * 10**9 + 999_999_999)  # builtin_interfaces/Time: int32 seconds
indices = st.integers(0, 2**32 - 1)
steps = st.integers(0, 2**64 - 1)
floats = st.floats(allow_nan=False, width=64)


def header(store, stamp_ns: int):  # type: ignore[no-untyped-def]
    Header, Time = store.types["std_msgs/msg/Header"], store.types["builtin_interfaces/msg/Time"]
    return Header(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id=FRAME_ID)


@budget(300)
@given(run_id=run_ids, stamp_ns=stamps, index=indices, step=steps, values=st.tuples(*[floats] * len(STATE_FIELDS)))
def test_a_state_is_encoded_as_rosbags_serializes_it_and_decoded_back(
    run_id: str, stamp_ns: int, index: int, step: int, values: tuple[float, ...]
) -> None:
    store, codec = typestore(), StateCodec(run_id)
    data = codec.encode(stamp_ns, index, step, values)
    message = store.types[STATE_TYPE](header(store, stamp_ns), run_id, index, step, *values)
    assert data == bytes(store.serialize_cdr(message, STATE_TYPE))
    assert len(data) == codec.size and codec.belongs(data)
    assert codec.decode(data) == (index, step, values[0], values[1])


@budget(300)
@given(run_id=run_ids, stamp_ns=stamps, index=indices, first=steps, last=steps, force=floats)
def test_a_disturbance_is_encoded_as_rosbags_serializes_it_and_decoded_back(
    run_id: str, stamp_ns: int, index: int, first: int, last: int, force: float
) -> None:
    store, codec = typestore(), DisturbanceCodec(run_id)
    data = codec.encode(stamp_ns, index, first, last, force)
    message = store.types[DISTURBANCE_TYPE](header(store, stamp_ns), run_id, index, first, last, force)
    assert data == bytes(store.serialize_cdr(message, DISTURBANCE_TYPE))
    assert codec.belongs(data) and codec.decode(data) == (index, first, last, force)
    assert not StateCodec(run_id).belongs(data), "a disturbance is never taken for a state"
