"""Bulk CDR encoding and decoding of the fixed-size platoon messages with numpy.

Within one run every VehicleState (and every Disturbance) has the same size:
header.frame_id is always FRAME_ID and run_id always the run's ID; a structured
dtype then maps a whole array of messages at once, instead of one Python object
per message.
Byte layout: XCDR1 little-endian, 4-byte encapsulation header, natural
alignment of each primitive relative to the end of that header. Each message ends in its tag
(:mod:`platoon_core.graph.authentication`). A bag keeps the layout it was written in: a state without its link
fields or its tag (:data:`STATE_LAYOUTS`) is read as such.
"""

from __future__ import annotations

import functools
import struct
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from platoon_core.graph.authentication import NO_TAG, TAG_SIZE, RunKey

ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR_LE, no options

#: header.frame_id of every platoon message: the lane frame, x along the direction of travel (REP 103).
FRAME_ID = "platoon"
_FRAME = struct.pack("<I", len(FRAME_ID) + 1) + FRAME_ID.encode() + b"\0"
#: Where run_id's length is: after the encapsulation, the stamp and the frame_id (4-aligned as it is, no padding).
_RUN_ID_AT = 12 + len(_FRAME)
assert (_RUN_ID_AT - 4) % 4 == 0, "a frame_id that needs padding before run_id"

STATE_FIELDS = ("position", "velocity", "acceleration", "control_force", "disturbance", "spacing_error")
#: What a state says of the links its law used for the interval: the age [s] of the oldest sample, and the law it
#: drove by (1: its fallback). A uint32, not a bool: DDS pads a payload to 4 bytes, which a fixed size must be.
LINK_FIELDS = ("link_age", "law_in_use")


class StateLayout(NamedTuple):
    """A layout VehicleState has had: with the link fields, with the tag."""

    linked: bool
    tagged: bool


#: Every layout of VehicleState, the current first.
STATE_LAYOUTS = (StateLayout(True, True), StateLayout(False, True), StateLayout(False, False))


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


def _header_layout(run_id_length: int) -> tuple[list[tuple[str, str, int]], int]:
    """Fields of encapsulation + std_msgs/Header + run_id, and the offset after them."""
    run_id_at = _RUN_ID_AT
    fields = [
        ("encapsulation", "V4", 0),
        ("sec", "<i4", 4),
        ("nanosec", "<u4", 8),
        ("frame_id_size", "<u4", 12),
        ("frame_id", f"S{len(FRAME_ID) + 1}", 16),
        ("run_id_size", "<u4", run_id_at),
        ("run_id", f"S{run_id_length + 1}", run_id_at + 4),  # with its terminating NUL
    ]
    return fields, run_id_at + 4 + run_id_length + 1 - 4  # body offset (excluding the 4 encapsulation bytes)


def _dtype(run_id_length: int, body: list[tuple[str, str, int]], tagged: bool) -> np.dtype:
    fields, offset = _header_layout(run_id_length)
    names, formats, offsets = [f[0] for f in fields], [f[1] for f in fields], [f[2] for f in fields]
    for name, fmt, size in body:
        offset = _align(offset, size)
        names.append(name)
        formats.append(fmt)
        offsets.append(4 + offset)
        offset += size
    if tagged:  # uint8[16]: no alignment, no length
        names.append("tag")
        formats.append(f"V{TAG_SIZE}")
        offsets.append(4 + offset)
        offset += TAG_SIZE
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": 4 + offset})


def vehicle_state_dtype(run_id_length: int, layout: StateLayout = STATE_LAYOUTS[0]) -> np.dtype:
    """dtype of one serialized platoon_msgs/VehicleState in ``layout`` (by default the current one)."""
    body = [("index", "<u4", 4), ("step", "<u8", 8)] + [(f, "<f8", 8) for f in STATE_FIELDS]
    if layout.linked:
        body += [("link_age", "<f8", 8), ("law_in_use", "<u4", 4)]
    return _dtype(run_id_length, body, layout.tagged)


def disturbance_dtype(run_id_length: int, tagged: bool = True) -> np.dtype:
    """dtype of one serialized platoon_msgs/Disturbance."""
    body = [("index", "<u4", 4), ("step", "<u8", 8), ("last_step", "<u8", 8), ("force", "<f8", 8)]
    return _dtype(run_id_length, body, tagged)


def run_id_length(message: bytes) -> int:
    """Length of run_id (without NUL) of a serialized platoon message; -1 if its header is not the platoon frame's."""
    if len(message) < _RUN_ID_AT + 4 or message[12:_RUN_ID_AT] != _FRAME:
        return -1
    return int(np.frombuffer(message, dtype="<u4", count=1, offset=_RUN_ID_AT)[0]) - 1


def empty(dtype: np.dtype, count: int, run_id: str) -> npt.NDArray[np.void]:
    """Zeroed records with the encapsulation, frame_id and run_id already filled in."""
    records = np.zeros(count, dtype=dtype)
    records["encapsulation"] = np.frombuffer(ENCAPSULATION, dtype="V4")[0]
    if "run_id" in (dtype.names or ()):
        records["frame_id_size"] = len(FRAME_ID) + 1
        records["frame_id"] = FRAME_ID.encode()
        records["run_id_size"] = len(run_id.encode()) + 1
        records["run_id"] = run_id.encode()
    return records


class RunCodec:
    """One fixed-size message of one run at a time, for the nodes' hot path (struct at the dtype's offsets).

    Decoding to and from rclpy message objects costs more than the control law
    itself; the nodes read and write the serialized bytes instead. A message is
    accepted only if its size, encapsulation, frame_id and run ID are this
    run's: anything else on the wire, garbage included, is rejected before a
    field is read. With the run's ``key`` it tags what it encodes, and
    :meth:`authentic` tells a message of the run's own nodes from a forgery;
    without one (a bag's reader, the reference engine's writer) tags are zero.
    """

    def __init__(self, dtype: np.dtype, run_id: str, body: str, read: str, key: RunKey | None) -> None:
        """``body``: the struct format of the fields after ``index`` (step first), as the dtype lays them out;
        ``read``: the leading ones of those that ``decode`` returns."""
        self.size = dtype.itemsize
        self.key = key
        if key is not None:
            self.authentic = key.authentic  # type: ignore[method-assign]
        self._prefix = ENCAPSULATION
        self._template = empty(dtype, 1, run_id).tobytes()
        # frame_id and run_id (with their lengths and NULs): the same bytes in every message of the run
        self._ids_at = 12
        self._ids = self._template[self._ids_at : _RUN_ID_AT + 4 + len(run_id.encode()) + 1]
        self._index_at = dtype.fields["index"][1]  # type: ignore[index]
        self._step_at = dtype.fields["step"][1]  # type: ignore[index]
        # one struct for a whole message, and one from index to the last field decode() reads: a message is a single
        # pack or unpack (a third of the time of a template copy and three pack_into calls, on the nodes' hot path)
        before_index = self._index_at - self._ids_at - len(self._ids)
        before_step = self._step_at - self._index_at - 4
        self._message = struct.Struct(f"<4siI{len(self._ids)}s{before_index}xI{before_step}x{body}")
        assert self._message.size + TAG_SIZE == self.size, "the struct and the dtype disagree on the layout"
        assert body.startswith(read)
        self._fields = struct.Struct(f"<I{before_step}x{read}")
        self._before_step = before_step

    @property
    def template(self) -> bytes:
        """A message of this run with every field zero."""
        return self._template

    def fixed_bytes(self) -> npt.NDArray[np.bool_]:
        """Which bytes are the same in every message of this run: the encapsulation, frame_id and run_id."""
        fixed = np.zeros(self.size, dtype=bool)
        fixed[: len(self._prefix)] = True
        fixed[self._ids_at : self._ids_at + len(self._ids)] = True
        return fixed

    def authentic(self, message: bytes) -> bool:
        """True if ``message``, a message that :meth:`belongs`, carries the tag of the run's key (a codec with a key
        binds the key's own check in its place: a frame less on every message read)."""
        raise TypeError("a codec without the run's key cannot tell a forgery")

    def belongs(self, data: bytes) -> bool:
        """True if ``data`` has this run's size, encapsulation, frame_id and run ID."""
        return len(data) == self.size and data[:4] == self._prefix and data[self._ids_at : self._ids_at + len(self._ids)] == self._ids

    def _encode(self, stamp_ns: int, index: int, values: tuple[int | float, ...]) -> bytes:
        """A message of this run: its stamp, sender and the body fields in order, and its tag."""
        payload = self._message.pack(self._prefix, *divmod(stamp_ns, 1_000_000_000), self._ids, index, *values)
        return payload + (NO_TAG if self.key is None else self.key.tag(payload))


class StateCodec(RunCodec):
    """platoon_msgs/VehicleState of one run."""

    def __init__(self, run_id: str, key: RunKey | None = None) -> None:
        super().__init__(vehicle_state_dtype(len(run_id.encode())), run_id, "Q" + "d" * len(STATE_FIELDS) + "dI", "Qdd", key)

        self._motion = struct.Struct(f"<I{self._before_step}xQdddd")

    def decode(self, data: bytes) -> tuple[int, int, float, float]:
        """(index, step, position, velocity) of a message that ``belongs``."""
        return self._fields.unpack_from(data, self._index_at)

    def decode_motion(self, data: bytes) -> tuple[int, int, float, float, float, float]:
        """(index, step, position, velocity, acceleration, control force) of a message that ``belongs``: what a law
        may read."""
        return self._motion.unpack_from(data, self._index_at)

    def encode(
        self, stamp_ns: int, index: int, step: int, values: tuple[float, ...], link_age: float = 0.0, fallback: bool = False
    ) -> bytes:
        """Serialize a state; ``values`` follow STATE_FIELDS, then what it says of its links (LINK_FIELDS)."""
        return self._encode(stamp_ns, index, (step, *values, link_age, fallback))


class DisturbanceCodec(RunCodec):
    """platoon_msgs/Disturbance of one run."""

    def __init__(self, run_id: str, key: RunKey | None = None) -> None:
        super().__init__(disturbance_dtype(len(run_id.encode())), run_id, "QQd", "QQd", key)  # step, last_step, force

    def decode(self, data: bytes) -> tuple[int, int, int, float]:
        """(index, first step, last step, force) of a message that ``belongs``."""
        return self._fields.unpack_from(data, self._index_at)

    def encode(self, stamp_ns: int, index: int, step: int, last_step: int, force: float) -> bytes:
        return self._encode(stamp_ns, index, (step, last_step, force))


def _cdr_string(text: bytes, offset: int) -> bytes:
    """A CDR string (length with its NUL, the bytes, the NUL) at ``offset`` of the body, aligned to 4 first."""
    return bytes(_align(offset, 4) - offset) + struct.pack("<I", len(text) + 1) + text + b"\0"


def encode_rejected(stamp_ns: int, topic: str, reason: str, data: bytes) -> bytes:
    """One serialized platoon_msgs/RejectedMessage: ``data`` refused on ``topic`` at ``stamp_ns``, and why."""
    body = _CLOCK.pack(*divmod(stamp_ns, 1_000_000_000)) + _FRAME
    for text in (topic.encode(), reason.encode(errors="replace")):
        body += _cdr_string(text, len(body))
    body += bytes(_align(len(body), 4) - len(body)) + struct.pack("<I", len(data)) + data
    return ENCAPSULATION + body


#: rosgraph_msgs/Clock: encapsulation + builtin_interfaces/Time.
CLOCK_DTYPE = np.dtype(
    {"names": ["encapsulation", "sec", "nanosec"], "formats": ["V4", "<i4", "<u4"], "offsets": [0, 4, 8], "itemsize": 12}
)


_CLOCK = struct.Struct("<iI")


def encode_clock(stamp_ns: int) -> bytes:
    """One serialized rosgraph_msgs/Clock (CLOCK_DTYPE's layout), for a publisher that sends one at a time."""
    return ENCAPSULATION + _CLOCK.pack(*divmod(stamp_ns, 1_000_000_000))


@functools.lru_cache(maxsize=16)
def poses_dtype(count: int) -> np.dtype:
    """dtype of one serialized geometry_msgs/PoseArray of ``count`` poses in the platoon frame.

    Cached: the supervisor encodes one PoseArray of the same count at every pose step, and building the dtype
    took a third of that.
    """
    poses_at = 4 + _align(_RUN_ID_AT + 4 - 4, 8)  # after the sequence length, float64-aligned
    return np.dtype(
        {
            "names": ["encapsulation", "sec", "nanosec", "frame_id_size", "frame_id", "poses_size", "poses"],
            "formats": ["V4", "<i4", "<u4", "<u4", f"S{len(FRAME_ID) + 1}", "<u4", ("<f8", (count, 7))],  # position, orientation
            "offsets": [0, 4, 8, 12, 16, _RUN_ID_AT, poses_at],
            "itemsize": poses_at + 56 * count,
        }
    )


def encode_poses(stamp_ns: npt.NDArray[np.int64], positions: npt.NDArray[np.float64]) -> npt.NDArray[np.void]:
    """PoseArrays, one per row of ``positions`` (x along the lane, identity orientations), stamped ``stamp_ns``."""
    rows, count = positions.shape
    records = np.zeros(rows, dtype=poses_dtype(count))
    records["encapsulation"] = np.frombuffer(ENCAPSULATION, dtype="V4")[0]
    records["frame_id_size"] = len(FRAME_ID) + 1
    records["frame_id"] = FRAME_ID.encode()
    records["poses_size"] = count
    records["poses"][:, :, 0] = positions
    records["poses"][:, :, 6] = 1.0
    set_stamp(records, stamp_ns)
    return records


def decode(messages: list[bytes], kind: str = "state") -> npt.NDArray[np.void]:
    """Decode equally sized serialized messages in one go (with tags or, from an older bag, without)."""
    if not messages:
        return np.zeros(0, dtype=vehicle_state_dtype(0))
    if not 0 <= (length := run_id_length(messages[0])) <= len(messages[0]):
        raise ValueError(f"a {len(messages[0])}-byte message is no {kind} message (no platoon frame_id, or a run_id that does not fit)")
    if kind == "state":  # the layout whose size it has
        dtype = next((d for d in (vehicle_state_dtype(length, layout) for layout in STATE_LAYOUTS) if d.itemsize == len(messages[0])), None)
        dtype = dtype or vehicle_state_dtype(length)
    else:
        dtype = disturbance_dtype(length)
        if len(messages[0]) == dtype.itemsize - TAG_SIZE:  # a bag from before messages had tags
            dtype = disturbance_dtype(length, tagged=False)
    blob = b"".join(messages)
    if len(blob) != dtype.itemsize * len(messages):
        raise ValueError(f"messages are not all {dtype.itemsize}-byte {kind} messages with one run_id length")
    return np.frombuffer(blob, dtype=dtype)


def set_stamp(records: npt.NDArray[np.void], time_ns: npt.NDArray[np.int64]) -> None:
    """Fill header.stamp from nanoseconds."""
    records["sec"] = time_ns // 1_000_000_000
    records["nanosec"] = time_ns % 1_000_000_000
