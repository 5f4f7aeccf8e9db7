"""The CDR bytes of the per-sample messages, written and read without Python message objects.

In lockstep every sample is a handful of messages, and on this path rclpy's message objects
cost more than the rest of a node's work: a typed subscription builds a Python object tree per
message (a WrenchStamped is six objects, each through its generated ``__init__``), a typed
publish converts one back to C. The nodes therefore publish pre-built byte templates
(``Publisher.publish(bytes)``) and subscribe ``raw=True``, reading only the fields they use.

- Encoders write what rmw_fastrtps puts on the wire for a typed publish of the same message
  (XCDR1, little endian, no trailing bytes; test/test_wire.py checks them byte for byte
  against a typed publisher), so subscribers and recordings see no difference. Only the
  alignment padding may differ: it is zero here, while rmw leaves whatever its reused
  buffer held (readers never look at it).
- Decoders read any XCDR1 payload of their type, either byte order and any ``frame_id`` or
  ``name`` lengths, and hand every other encapsulation to ``rclpy.serialization``.

CDR rules used (OMG CDR, XCDR1): a primitive is aligned to its size (at most 8) counted from
the end of the 4-byte encapsulation header; a string is a uint32 length (with the NUL) and its
bytes; a sequence is a uint32 count and its elements (an empty one adds no alignment).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

_HEADER = 4  # encapsulation: 2 bytes representation id, 2 bytes options
_CDR_LE = b'\x00\x01\x00\x00'  # representation CDR_LE (XCDR1), options 0
_NS_PER_S = 1_000_000_000
_STAMP = struct.Struct('<iI')  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_DOUBLE = struct.Struct('<d')


# ----------------------------------------------------------------------------------- writing


class _Layout:
    """Builds a message's bytes field by field and remembers where the variable ones are."""

    def __init__(self):
        self.data = bytearray(_CDR_LE)
        self.padding: list[int] = []  # offsets of the alignment bytes

    def align(self, size: int) -> None:
        count = -(len(self.data) - _HEADER) % size
        self.padding += range(len(self.data), len(self.data) + count)
        self.data += bytes(count)

    def uint32(self, value: int) -> None:
        self.align(4)
        self.data += struct.pack('<I', value)

    def stamp(self) -> int:
        """A zero builtin_interfaces/Time; its offset."""
        self.align(4)
        offset = len(self.data)
        self.data += bytes(_STAMP.size)
        return offset

    def string(self, text: str) -> None:
        encoded = text.encode('utf-8') + b'\x00'
        self.uint32(len(encoded))
        self.data += encoded

    def doubles(self, count: int) -> int:
        """A double[count] of zeros; its offset."""
        self.align(8)
        offset = len(self.data)
        self.data += bytes(8 * count)
        return offset

    def double_sequence(self, count: int) -> int:
        """A sequence<double> of ``count`` zeros; the offset of its first element."""
        self.uint32(count)
        return self.doubles(count) if count else len(self.data)

    def header(self, frame_id: str) -> int:
        """std_msgs/Header with a zero stamp; the stamp's offset."""
        offset = self.stamp()
        self.string(frame_id)
        return offset


class _Template:
    """Bytes with slots: the stamp and runs of doubles, packed in place per message."""

    def __init__(self, layout: _Layout, stamp_offset: int):
        self._buffer = layout.data
        self._stamp_offset = stamp_offset
        self.padding_offsets = tuple(layout.padding)

    def _packed(self, sec: int, nanosec: int) -> bytearray:
        buffer = self._buffer
        _STAMP.pack_into(buffer, self._stamp_offset, sec, nanosec)
        return buffer


class _Encoder:
    _template: _Template

    @property
    def padding_offsets(self) -> tuple[int, ...]:
        """Offsets of the alignment bytes (zero here, undefined in rmw's own payloads)."""
        return self._template.padding_offsets


class ClockEncoder(_Encoder):
    """rosgraph_msgs/Clock."""

    def __init__(self):
        layout = _Layout()
        self._template = _Template(layout, layout.stamp())

    def encode(self, sec: int, nanosec: int) -> bytes:
        return bytes(self._template._packed(sec, nanosec))


class JointStateEncoder(_Encoder):
    """sensor_msgs/JointState with fixed names and sequence lengths (0: an empty sequence)."""

    def __init__(
        self,
        names: Sequence[str],
        n_position: int,
        n_velocity: int = 0,
        n_effort: int = 0,
        frame_id: str = '',
    ):
        layout = _Layout()
        stamp = layout.header(frame_id)
        layout.uint32(len(names))
        for name in names:
            layout.string(name)
        self._slots = tuple(
            (layout.double_sequence(count), struct.Struct(f'<{count}d'))
            for count in (n_position, n_velocity, n_effort)
        )
        self._template = _Template(layout, stamp)

    def encode(
        self,
        sec: int,
        nanosec: int,
        position: Sequence[float],
        velocity: Sequence[float] = (),
        effort: Sequence[float] = (),
    ) -> bytes:
        """The message's bytes; each sequence must have the length given at construction."""
        buffer = self._template._packed(sec, nanosec)
        values = (position, velocity, effort)
        for (offset, packer), sequence in zip(self._slots, values, strict=True):
            packer.pack_into(buffer, offset, *sequence)
        return bytes(buffer)


class _FirstDoubleEncoder(_Encoder):
    """A Header then doubles, of which only the first varies (point.x, wrench.force.x)."""

    _N_DOUBLES = 0

    def __init__(self, frame_id: str = ''):
        layout = _Layout()
        stamp = layout.header(frame_id)
        self._value_offset = layout.doubles(self._N_DOUBLES)
        self._template = _Template(layout, stamp)

    def encode(self, sec: int, nanosec: int, value: float) -> bytes:
        buffer = self._template._packed(sec, nanosec)
        _DOUBLE.pack_into(buffer, self._value_offset, value)
        return bytes(buffer)


class PointStampedEncoder(_FirstDoubleEncoder):
    """geometry_msgs/PointStamped with ``point.x`` = value (y = z = 0)."""

    _N_DOUBLES = 3


class WrenchStampedEncoder(_FirstDoubleEncoder):
    """geometry_msgs/WrenchStamped with ``wrench.force.x`` = value (all else 0)."""

    _N_DOUBLES = 6


# ----------------------------------------------------------------------------------- reading


def _byte_order(data: bytes) -> str | None:
    """'<' or '>' for an XCDR1 plain payload, None for any other encapsulation."""
    if len(data) < _HEADER or data[0] != 0:
        return None
    return {1: '<', 0: '>'}.get(data[1])


def _after_string(data: bytes, offset: int, order: str) -> int:
    offset = _HEADER + (offset - _HEADER + 3) // 4 * 4
    (length,) = struct.unpack_from(order + 'I', data, offset)
    return offset + 4 + length


def _aligned(offset: int, size: int) -> int:
    return _HEADER + (offset - _HEADER + size - 1) // size * size


def read_clock(data: bytes) -> tuple[int, int]:
    """(sec, nanosec) of a rosgraph_msgs/Clock."""
    order = _byte_order(data)
    if order is None:
        clock = deserialize_message(data, Clock).clock
        return clock.sec, clock.nanosec
    return struct.unpack_from(order + 'iI', data, _HEADER)


def _first_double(data: bytes) -> tuple[int, int, float] | None:
    order = _byte_order(data)
    if order is None:
        return None
    sec, nanosec = struct.unpack_from(order + 'iI', data, _HEADER)
    offset = _aligned(_after_string(data, _HEADER + 8, order), 8)
    (value,) = struct.unpack_from(order + 'd', data, offset)
    return sec, nanosec, value


def read_point_x(data: bytes) -> tuple[int, int, float]:
    """(sec, nanosec, point.x) of a geometry_msgs/PointStamped."""
    fields = _first_double(data)
    if fields is None:
        msg = deserialize_message(data, PointStamped)
        return msg.header.stamp.sec, msg.header.stamp.nanosec, msg.point.x
    return fields


def read_force_x(data: bytes) -> tuple[int, int, float]:
    """(sec, nanosec, wrench.force.x) of a geometry_msgs/WrenchStamped."""
    fields = _first_double(data)
    if fields is None:
        msg = deserialize_message(data, WrenchStamped)
        return msg.header.stamp.sec, msg.header.stamp.nanosec, msg.wrench.force.x
    return fields


def read_joint_positions(data: bytes) -> tuple[int, int, tuple[float, ...]]:
    """(sec, nanosec, position) of a sensor_msgs/JointState."""
    order = _byte_order(data)
    if order is None:
        msg = deserialize_message(data, JointState)
        return msg.header.stamp.sec, msg.header.stamp.nanosec, tuple(msg.position)
    sec, nanosec = struct.unpack_from(order + 'iI', data, _HEADER)
    offset = _aligned(_after_string(data, _HEADER + 8, order), 4)  # frame_id
    (names,) = struct.unpack_from(order + 'I', data, offset)
    offset += 4
    for _ in range(names):
        offset = _after_string(data, offset, order)
    offset = _aligned(offset, 4)
    (count,) = struct.unpack_from(order + 'I', data, offset)
    if count == 0:
        return sec, nanosec, ()
    offset = _aligned(offset + 4, 8)
    return sec, nanosec, struct.unpack_from(f'{order}{count}d', data, offset)


def stamp_parts(k: int, period_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of sample k: exactly k * period_ns nanoseconds."""
    return divmod(k * period_ns, _NS_PER_S)


def sample_of_parts(sec: int, nanosec: int, period_ns: int) -> int:
    """The sample index k a stamp (sec, nanosec) = k * period_ns stands for (nearest)."""
    return (sec * _NS_PER_S + nanosec + period_ns // 2) // period_ns
