"""The CDR codec of the run's messages, ROS-free: templates, per-message encoders and readers,
column-wise decoding and encoding.

CDR as ROS 2 Jazzy puts it on the wire (OMG CDR, XCDR1): a 4-byte encapsulation header
(``00 01`` little endian, ``00 00`` big endian, then 2 option bytes), then the fields, each
primitive aligned to its size (at most 8) counted from the end of the header; a string is a
uint32 length (with the NUL) and its bytes; a sequence is a uint32 count and its elements,
aligned to the element size only when it is not empty.

One description per message type (:data:`MESSAGE_FIELDS`) drives both directions:

- :func:`message_template` writes a zero-valued message of given names and lengths (little
  endian, zero padding, no trailing bytes: what rmw_fastrtps puts on the wire for a typed
  publish, test/test_cdr.py checks it byte for byte); :func:`walk` finds where the fields of any
  message are (either byte order). A :class:`MessageLayout` holds both.
- The encoders (:class:`ClockEncoder`, :class:`JointStateEncoder`,
  :class:`PointStampedEncoder`, :class:`WrenchStampedEncoder`) pack a stamp (integer ns, the
  form the nodes and the protocols keep it in) and values into a template: the nodes publish
  these bytes, because rclpy's message objects cost more than the rest of a node's work per
  sample in lockstep. :func:`encode_columns` does the same for many messages at once (the
  offline writer).
- :func:`decode_columns`: every field of many messages of one topic at once (the reader).
- The readers (:func:`read_clock`, :func:`read_point_x`, :func:`read_force_x`,
  :func:`read_joint_positions`) take the few fields a node uses from one message, on the
  lockstep critical path, so they are written out by hand for speed. A stamped message's
  stamp comes out in integer ns; a clock as (sec, nanosec), the form a node's clock is set
  in. They raise :class:`EncapsulationError` for any encapsulation but XCDR1; the nodes hand
  those payloads to rclpy (``nodes/messages.py``).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..core.loop import NS_PER_S
from .layouts import adaptation_dimensions, adaptation_size

ENCAPSULATION_HEADER_BYTES = 4
_CDR_LE = b'\x00\x01\x00\x00'  # representation CDR_LE (XCDR1), options 0
_BYTE_ORDER = {b'\x00\x01': '<', b'\x00\x00': '>'}

CLOCK_MSGTYPE = 'rosgraph_msgs/msg/Clock'
JOINT_STATE_MSGTYPE = 'sensor_msgs/msg/JointState'
POINT_STAMPED_MSGTYPE = 'geometry_msgs/msg/PointStamped'
WRENCH_STAMPED_MSGTYPE = 'geometry_msgs/msg/WrenchStamped'
FLOAT64_MULTI_ARRAY_MSGTYPE = 'std_msgs/msg/Float64MultiArray'

# field kinds: 'time' builtin_interfaces/Time, 'float64[3]' geometry_msgs/Point or Vector3,
# 'dimension[]' sequence<std_msgs/MultiArrayDimension>
_HEADER = (('stamp', 'time'), ('frame_id', 'string'))  # std_msgs/Header
MESSAGE_FIELDS: dict[str, tuple[tuple[str, str], ...]] = {
    CLOCK_MSGTYPE: (('clock', 'time'),),
    JOINT_STATE_MSGTYPE: (
        *_HEADER,
        ('name', 'string[]'),
        ('position', 'float64[]'),
        ('velocity', 'float64[]'),
        ('effort', 'float64[]'),
    ),
    POINT_STAMPED_MSGTYPE: (*_HEADER, ('point', 'float64[3]')),
    WRENCH_STAMPED_MSGTYPE: (*_HEADER, ('force', 'float64[3]'), ('torque', 'float64[3]')),
    FLOAT64_MULTI_ARRAY_MSGTYPE: (
        ('dim', 'dimension[]'),
        ('data_offset', 'uint32'),
        ('data', 'float64[]'),
    ),
}
"""The fields of each message type the codec knows, in wire order (name, kind). A Time named
``x`` is the fields ``x_sec`` (int32) and ``x_nanosec`` (uint32); float64 arrays and sequences
are fields of their name; strings, counts and uint32 are walked over."""

STAMP_FIRST_TYPES = frozenset((JOINT_STATE_MSGTYPE, POINT_STAMPED_MSGTYPE, WRENCH_STAMPED_MSGTYPE))
"""Types whose first field is std_msgs/Header (rosgraph_msgs/Clock starts with a Time too)."""


class CdrError(ValueError):
    """A message that is not CDR of the expected type, or truncated."""


class EncapsulationError(CdrError):
    """A payload whose encapsulation is not XCDR1 plain CDR (e.g. XCDR2)."""


def _not_xcdr1(data: bytes) -> EncapsulationError:
    return EncapsulationError(
        f'encapsulation {bytes(data[:2]).hex()} is not plain CDR: allowed 0001 or 0000'
    )


# ------------------------------------------------------------------------- layouts, templates


class Field(NamedTuple):
    """Where one field is in a message."""

    kind: str  # numpy dtype code: 'i4', 'u4' or 'f8'
    offset: int  # of its first byte, from the start of the message (header included)
    count: int | None  # elements of an array or sequence; None for a scalar


@dataclass(frozen=True)
class MessageLayout:
    """One message's bytes and where its fields, counts and alignment padding are."""

    msgtype: str
    data: bytes
    order: str  # '<' little endian or '>' big endian
    fields: Mapping[str, Field]
    counts: tuple[tuple[int, int], ...]  # (offset, value) of every string length and count
    padding_offsets: tuple[int, ...]  # alignment bytes (zero in a template; rmw leaves any)


class _Walker:
    """Walks one message of a known type, recording its fields, counts and padding."""

    def __init__(self, data: bytes):
        order = _BYTE_ORDER.get(bytes(data[:2]))
        if order is None:
            raise _not_xcdr1(data)
        self.order = order
        self.data = memoryview(data)
        self.position = ENCAPSULATION_HEADER_BYTES
        self.fields: dict[str, Field] = {}
        self.counts: list[tuple[int, int]] = []
        self.padding: list[int] = []

    def _align(self, size: int) -> None:
        count = -(self.position - ENCAPSULATION_HEADER_BYTES) % size
        self.padding += range(self.position, self.position + count)
        self._take(count)

    def _take(self, size: int) -> int:
        start = self.position
        if start + size > len(self.data):
            raise CdrError(f'message truncated at byte {start}')
        self.position += size
        return start

    def _uint32(self, *, count: bool) -> int:
        self._align(4)
        start = self._take(4)
        (value,) = struct.unpack_from(self.order + 'I', self.data, start)
        if count:
            self.counts.append((start, value))
        return value

    def _string(self) -> None:
        self._take(self._uint32(count=True))

    def field(self, name: str, kind: str) -> None:
        if kind == 'time':
            self._align(4)
            self.fields[f'{name}_sec'] = Field('i4', self._take(4), None)
            self.fields[f'{name}_nanosec'] = Field('u4', self._take(4), None)
        elif kind == 'string':
            self._string()
        elif kind == 'string[]':
            for _ in range(self._uint32(count=True)):
                self._string()
        elif kind == 'uint32':
            self._uint32(count=False)
        elif kind == 'float64[3]':
            self._align(8)
            self.fields[name] = Field('f8', self._take(24), 3)
        elif kind == 'float64[]':
            count = self._uint32(count=True)
            if count:
                self._align(8)
            self.fields[name] = Field('f8', self._take(8 * count), count)
        elif kind == 'dimension[]':
            for _ in range(self._uint32(count=True)):
                self._string()  # label
                self._uint32(count=False)  # size
                self._uint32(count=False)  # stride
        else:
            raise AssertionError(f'unknown field kind {kind}')


class _Writer:
    """Writes a zero-valued message field by field (XCDR1 little endian, zero padding)."""

    def __init__(self):
        self.data = bytearray(_CDR_LE)

    def _align(self, size: int) -> None:
        self.data += bytes(-(len(self.data) - ENCAPSULATION_HEADER_BYTES) % size)

    def _uint32(self, value: int) -> None:
        self._align(4)
        self.data += struct.pack('<I', value)

    def _string(self, text: str) -> None:
        encoded = text.encode('utf-8') + b'\x00'
        self._uint32(len(encoded))
        self.data += encoded

    def field(self, kind: str, value) -> None:
        if kind == 'time':
            self._align(4)
            self.data += bytes(8)
        elif kind == 'string':
            self._string(value or '')
        elif kind == 'string[]':
            self._uint32(len(value or ()))
            for text in value or ():
                self._string(text)
        elif kind == 'uint32':
            self._uint32(value or 0)
        elif kind == 'float64[3]':
            self._align(8)
            self.data += bytes(24)
        elif kind == 'float64[]':
            count = value or 0
            self._uint32(count)
            if count:
                self._align(8)
            self.data += bytes(8 * count)
        elif kind == 'dimension[]':
            self._uint32(len(value or ()))
            for label, size, stride in value or ():
                self._string(label)
                self._uint32(size)
                self._uint32(stride)
        else:
            raise AssertionError(f'unknown field kind {kind}')


def _fields_of(msgtype: str) -> tuple[tuple[str, str], ...]:
    fields = MESSAGE_FIELDS.get(msgtype)
    if fields is None:
        allowed = ', '.join(sorted(MESSAGE_FIELDS))
        raise CdrError(f'no CDR layout for {msgtype}: allowed {allowed}')
    return fields


def walk(msgtype: str, data: bytes) -> MessageLayout:
    """Where the fields of ``data``, a message of ``msgtype``, are.

    Raises
    ------
    CdrError
        If ``msgtype`` is unknown or ``data`` is not plain CDR of it (EncapsulationError for
        another encapsulation), or truncated. Bytes after the last field are ignored (Fast CDR
        leaves some after empty trailing float64 sequences in ``serialize_message``).
    """
    fields = _fields_of(msgtype)
    walker = _Walker(data)
    try:
        for name, kind in fields:
            walker.field(name, kind)
    except struct.error as error:
        raise CdrError(f'message truncated: {error}') from error
    return MessageLayout(
        msgtype,
        bytes(data),
        walker.order,
        walker.fields,
        tuple(walker.counts),
        tuple(walker.padding),
    )


def message_template(msgtype: str, **values) -> MessageLayout:
    """A zero-valued message of ``msgtype`` and its layout.

    ``values`` by field name (:data:`MESSAGE_FIELDS`): strings (``frame_id``), string sequences
    (``name``), ``dim`` as (label, size, stride) tuples, uint32 (``data_offset``); for float64
    sequences their length (default 0). Times and float64 arrays are zero.
    """
    fields = _fields_of(msgtype)
    unknown = set(values) - {name for name, _ in fields}
    if unknown:
        raise CdrError(f'{msgtype} has no field {", ".join(sorted(unknown))}')
    writer = _Writer()
    for name, kind in fields:
        writer.field(kind, values.get(name))
    return walk(msgtype, bytes(writer.data))


def adaptation_template(record_labels: tuple[str, ...]) -> MessageLayout:
    """The /controller/adaptation message (std_msgs/Float64MultiArray): data [k, record...]
    with its one ``layout.dim`` (interface/layouts.py), as the controller node publishes it."""
    return message_template(
        FLOAT64_MULTI_ARRAY_MSGTYPE,
        dim=adaptation_dimensions(record_labels),
        data=adaptation_size(record_labels),
    )


# ---------------------------------------------------------------------------------- encoders

_STAMP = struct.Struct('<iI')  # builtin_interfaces/Time: int32 sec, uint32 nanosec
_DOUBLE = struct.Struct('<d')


def _pack_stamp(buffer: bytearray, offset: int, stamp_ns: int) -> None:
    """builtin_interfaces/Time of ``stamp_ns`` at ``offset``: sec, then nanosec in 0 .. 1e9."""
    _STAMP.pack_into(buffer, offset, stamp_ns // NS_PER_S, stamp_ns % NS_PER_S)


class _Encoder:
    """Packs a stamp (ns) and values into a copy of a template, per message."""

    def __init__(self, template: MessageLayout, stamp: str = 'stamp'):
        self.template = template
        self._buffer = bytearray(template.data)
        self._stamp_offset = template.fields[f'{stamp}_sec'].offset

    @property
    def padding_offsets(self) -> tuple[int, ...]:
        """Offsets of the alignment bytes (zero here, undefined in rmw's own payloads)."""
        return self.template.padding_offsets


class ClockEncoder(_Encoder):
    """rosgraph_msgs/Clock."""

    def __init__(self):
        super().__init__(message_template(CLOCK_MSGTYPE), 'clock')

    def encode(self, stamp_ns: int) -> bytes:
        _pack_stamp(self._buffer, self._stamp_offset, stamp_ns)
        return bytes(self._buffer)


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
        lengths = {'position': n_position, 'velocity': n_velocity, 'effort': n_effort}
        template = message_template(
            JOINT_STATE_MSGTYPE, frame_id=frame_id, name=list(names), **lengths
        )
        super().__init__(template)
        self._slots = tuple(
            (template.fields[name].offset, struct.Struct(f'<{count}d'))
            for name, count in lengths.items()
        )

    def encode(
        self,
        stamp_ns: int,
        position: Sequence[float],
        velocity: Sequence[float] = (),
        effort: Sequence[float] = (),
    ) -> bytes:
        """The message's bytes; each sequence must have the length given at construction."""
        buffer = self._buffer
        _pack_stamp(buffer, self._stamp_offset, stamp_ns)
        sequences = (position, velocity, effort)
        for (offset, packer), values in zip(self._slots, sequences, strict=True):
            packer.pack_into(buffer, offset, *values)
        return bytes(buffer)


class _FirstDoubleEncoder(_Encoder):
    """A Header then doubles, of which only the first varies (point.x, wrench.force.x)."""

    _MSGTYPE = ''
    _FIELD = ''

    def __init__(self, frame_id: str = ''):
        template = message_template(self._MSGTYPE, frame_id=frame_id)
        super().__init__(template)
        self._value_offset = template.fields[self._FIELD].offset

    def encode(self, stamp_ns: int, value: float) -> bytes:
        buffer = self._buffer
        _pack_stamp(buffer, self._stamp_offset, stamp_ns)
        _DOUBLE.pack_into(buffer, self._value_offset, value)
        return bytes(buffer)


class PointStampedEncoder(_FirstDoubleEncoder):
    """geometry_msgs/PointStamped with ``point.x`` = value (y = z = 0)."""

    _MSGTYPE = POINT_STAMPED_MSGTYPE
    _FIELD = 'point'


class WrenchStampedEncoder(_FirstDoubleEncoder):
    """geometry_msgs/WrenchStamped with ``wrench.force.x`` = value (all else 0)."""

    _MSGTYPE = WRENCH_STAMPED_MSGTYPE
    _FIELD = 'force'


# ------------------------------------------------------------------------------- readers


class _Unpackers:
    """The structs of one byte order the readers use."""

    __slots__ = ('double', 'doubles', 'header', 'time', 'uint32')

    def __init__(self, order: str):
        self.time = struct.Struct(order + 'iI')
        self.double = struct.Struct(order + 'd')
        self.header = struct.Struct(order + 'iII')  # stamp, then the frame_id length
        self.uint32 = struct.Struct(order + 'I')
        self.doubles = _DoublesUnpackers(order)


class _DoublesUnpackers(dict):
    """count -> struct of ``count`` doubles, made on first use."""

    def __init__(self, order: str):
        super().__init__()
        self.order = order

    def __missing__(self, count: int) -> struct.Struct:
        unpacker = self[count] = struct.Struct(f'{self.order}{count}d')
        return unpacker


_UNPACKERS = {header: _Unpackers(order) for header, order in _BYTE_ORDER.items()}


def read_clock(data: bytes) -> tuple[int, int]:
    """(sec, nanosec) of a rosgraph_msgs/Clock."""
    try:
        unpackers = _UNPACKERS[data[:2]]
    except KeyError:
        raise _not_xcdr1(data) from None
    return unpackers.time.unpack_from(data, 4)


def read_point_x(data: bytes) -> tuple[int, float]:
    """(stamp_ns, point.x) of a geometry_msgs/PointStamped, (stamp_ns, wrench.force.x) of a
    geometry_msgs/WrenchStamped: the first double after the Header."""
    try:
        unpackers = _UNPACKERS[data[:2]]
    except KeyError:
        raise _not_xcdr1(data) from None
    sec, nanosec, frame_id_length = unpackers.header.unpack_from(data, 4)
    # the frame_id ends at payload offset 12 + length; the double is aligned to 8 in the payload
    (value,) = unpackers.double.unpack_from(data, 4 + ((frame_id_length + 19) & -8))
    return sec * NS_PER_S + nanosec, value


read_force_x = read_point_x


def read_joint_positions(data: bytes) -> tuple[int, tuple[float, ...]]:
    """(stamp_ns, position) of a sensor_msgs/JointState."""
    try:
        unpackers = _UNPACKERS[data[:2]]
    except KeyError:
        raise _not_xcdr1(data) from None
    sec, nanosec, length = unpackers.header.unpack_from(data, 4)
    # offsets below are payload offsets (from byte 4): uint32 aligned to 4, doubles to 8
    offset = (12 + length + 3) & -4  # the name count
    uint32 = unpackers.uint32.unpack_from
    (names,) = uint32(data, 4 + offset)
    offset += 4
    if 4 * names > len(data):  # each name takes 4 bytes at least: a garbled count
        raise CdrError(f'message truncated: {names} names in {len(data)} bytes')
    for _ in range(names):
        (length,) = uint32(data, 4 + offset)
        offset = (offset + 4 + length + 3) & -4
    (count,) = uint32(data, 4 + offset)
    if 8 * count > len(data):
        raise CdrError(f'message truncated: {count} positions in {len(data)} bytes')
    if count == 0:
        return sec * NS_PER_S + nanosec, ()
    offset = (offset + 4 + 7) & -8
    return sec * NS_PER_S + nanosec, unpackers.doubles[count].unpack_from(data, 4 + offset)


def leading_time_ns(data: bytes) -> int | None:
    """The stamp of a message that starts with a builtin_interfaces/Time (Header or Clock) in
    integer nanoseconds, or None when the bytes are too short or not plain CDR."""
    unpackers = _UNPACKERS.get(bytes(data[:2]))
    if unpackers is None or len(data) < 12:
        return None
    sec, nanosec = unpackers.time.unpack_from(data, 4)
    return sec * NS_PER_S + nanosec


# --------------------------------------------------------------------------------- columns


def _field_bytes(field: Field) -> int:
    return int(field.kind[1]) * (1 if field.count is None else field.count)


def decode_columns(msgtype: str, messages: Sequence[bytes]) -> dict[str, np.ndarray]:
    """Every field of ``msgtype`` (:data:`MESSAGE_FIELDS`) for all ``messages``, one row each.

    A topic's messages share one layout (same names, frame id, array lengths), so the field
    offsets of the first message of each byte length hold for every message of that length
    with the same byte order and the same value in every length and count field; those are
    sliced out at once, any other message is walked on its own.

    Returns
    -------
    dict
        field name -> array of shape (N,) for scalars (int32 / uint32) and (N, count) for
        float64 arrays and sequences.

    Raises
    ------
    CdrError
        If a message is not CDR of ``msgtype``, or an array field changes length between
        messages (the rows would not line up).
    """
    n = len(messages)
    if n == 0:
        return {}
    by_length: dict[int, list[int]] = {}
    for index, data in enumerate(messages):
        by_length.setdefault(len(data), []).append(index)
    columns: dict[str, np.ndarray] = {}
    shapes: dict[str, tuple[str, int | None]] = {}

    def store(name: str, kind: str, count: int | None, rows, values: np.ndarray) -> None:
        if name not in columns:
            columns[name] = np.zeros((n,) if count is None else (n, count), dtype=kind)
            shapes[name] = (kind, count)
        elif shapes[name] != (kind, count):
            raise CdrError(
                f'{msgtype}: field {name} has {count} elements in some messages and '
                f'{shapes[name][1]} in others'
            )
        rows = np.asarray(rows, dtype=np.intp)
        columns[name][rows] = values.reshape((rows.size,) if count is None else (rows.size, count))

    for length, indices in by_length.items():
        first = walk(msgtype, messages[indices[0]])
        block = np.frombuffer(b''.join(messages[i] for i in indices), np.uint8)
        block = block.reshape(len(indices), length)
        same = np.all(block[:, :2] == block[0, :2], axis=1)
        for offset, value in first.counts:
            count_bytes = block[:, offset : offset + 4].copy()
            same &= count_bytes.view(first.order + 'u4')[:, 0] == value
        rows = np.asarray(indices)[same]
        for name, field in first.fields.items():
            raw = block[same, field.offset : field.offset + _field_bytes(field)].copy()
            values = raw.view(first.order + field.kind).astype(field.kind)
            store(name, field.kind, field.count, rows, values)
        for index in np.asarray(indices)[~same]:
            layout = walk(msgtype, messages[index])
            for name, field in layout.fields.items():
                dtype = np.dtype(layout.order + field.kind)
                count = 1 if field.count is None else field.count
                values = np.frombuffer(layout.data, dtype, count, field.offset)
                store(name, field.kind, field.count, [index], values.astype(field.kind))
    return columns


def encode_columns(template: MessageLayout, columns: Mapping[str, np.ndarray]) -> list[bytes]:
    """Messages like ``template`` with the fields in ``columns`` replaced, one per row.

    The inverse of :func:`decode_columns` for one layout: every column must have as many rows
    as the others and the template's element count.
    """
    msgtype = template.msgtype
    rows = {len(values) for values in columns.values()}
    if len(rows) != 1:
        raise CdrError(f'{msgtype}: columns have different lengths {sorted(rows)}')
    (n,) = rows
    block = np.tile(np.frombuffer(template.data, np.uint8), (n, 1))
    for name, values in columns.items():
        field = template.fields.get(name)
        if field is None:
            allowed = ', '.join(template.fields)
            raise CdrError(f'{msgtype} has no field {name!r}: allowed {allowed}')
        shape = (n,) if field.count is None else (n, field.count)
        array = np.asarray(values, dtype=np.dtype(field.kind))
        if array.shape != shape:
            raise CdrError(f'{msgtype}.{name}: shape {array.shape} is invalid: allowed {shape}')
        size = _field_bytes(field)
        encoded = np.ascontiguousarray(array.astype(template.order + field.kind)).view(np.uint8)
        block[:, field.offset : field.offset + size] = encoded.reshape(n, size)
    return [row.tobytes() for row in block]


__all__ = [
    'CLOCK_MSGTYPE',
    'FLOAT64_MULTI_ARRAY_MSGTYPE',
    'JOINT_STATE_MSGTYPE',
    'MESSAGE_FIELDS',
    'POINT_STAMPED_MSGTYPE',
    'STAMP_FIRST_TYPES',
    'WRENCH_STAMPED_MSGTYPE',
    'CdrError',
    'ClockEncoder',
    'EncapsulationError',
    'Field',
    'JointStateEncoder',
    'MessageLayout',
    'PointStampedEncoder',
    'WrenchStampedEncoder',
    'adaptation_template',
    'decode_columns',
    'encode_columns',
    'leading_time_ns',
    'message_template',
    'read_clock',
    'read_force_x',
    'read_joint_positions',
    'read_point_x',
    'walk',
]
