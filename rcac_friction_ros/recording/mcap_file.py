"""Read an MCAP file record by record, strictly and within bounds.

The reader of every recording (analysis, replay, recovery). It walks the data section
(https://mcap.dev/spec) from the magic to the Data End record and never trusts a length before
checking it against the bytes that are there: a record longer than the rest of the file is a
torn record (the file was cut there), a chunk is decompressed only up to its declared size
(at most :data:`MAX_CHUNK_BYTES`) and checked against its CRC, and the data section CRC of the
Data End record and the summary CRC of the footer are checked when the writer set them
(:class:`~rcac_friction_ros.recording.writer.RunWriter` sets both). A file is then

- ``complete``: data section, summary and footer intact;
- ``summary_damaged``: the data section is intact up to its Data End record, the summary or
  footer after it is not (all messages are there; ``rcac-recover`` writes a new summary);
- ``unfinished``: it ends inside the data section (a recorder killed, a disk full, a copy cut
  short): everything before the first torn record is read;
- damaged: anything else (a CRC that does not match, a record that does not parse, a footer
  after a data section that breaks off). Reading raises :class:`RecordingError` naming the byte
  offset, unless ``salvage`` is asked for (``rcac-recover``), which keeps every chunk that passes
  its CRC and says what it skipped.

Messages are handed to a callback in file order; :func:`iter_in_log_time_order` replays the
chunks found by a scan in log-time order, one chunk in memory at a time per overlap.
"""

from __future__ import annotations

import heapq
import os
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import lz4.frame
import zstandard

from .metadata import RecordingError

MAGIC = b'\x89MCAP0\r\n'
MAX_CHUNK_BYTES = 256 * 1024 * 1024
"""Largest uncompressed chunk read (bytes); writers use about 1 MiB (rosbag2: 768 KiB)."""
MAX_RECORD_BYTES = 256 * 1024 * 1024
"""Largest record read outside a chunk (bytes): a longer one is treated as damage."""

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_METADATA = 0x0C
OP_DATA_END = 0x0F
_PREFIX = struct.Struct('<BQ')  # opcode, record length
_MESSAGE_HEAD = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
_FOOTER_BYTES = 1 + 8 + 20  # opcode, length, summary start, summary offset start, summary CRC
_FOOTER = struct.Struct('<BQQQI')

COMPLETE = 'complete'
SUMMARY_DAMAGED = 'summary_damaged'
UNFINISHED = 'unfinished'
DAMAGED = 'damaged'


class _MalformedError(Exception):
    """A record body that does not parse (internal: becomes damage at the record's offset)."""


class _Cursor:
    """Strict little-endian reads from one record body; running past its end is malformed."""

    __slots__ = ('data', 'position')

    def __init__(self, data: bytes | memoryview, position: int = 0):
        self.data = data
        self.position = position

    def take(self, size: int) -> bytes:
        start, end = self.position, self.position + size
        if size < 0 or end > len(self.data):
            raise _MalformedError(f'field of {size} bytes runs past the record')
        self.position = end
        return bytes(self.data[start:end])

    def unpack(self, fmt: struct.Struct) -> tuple:
        start = self.position
        if start + fmt.size > len(self.data):
            raise _MalformedError('record too short')
        self.position += fmt.size
        return fmt.unpack_from(self.data, start)

    def uint(self, fmt: str) -> int:
        return self.unpack(_UINT[fmt])[0]

    def string(self) -> str:
        try:
            return self.take(self.uint('I')).decode('utf-8')
        except UnicodeDecodeError as error:
            raise _MalformedError('a string is not UTF-8') from error

    def string_map(self) -> dict[str, str]:
        length = self.uint('I')
        end = self.position + length
        if end > len(self.data):
            raise _MalformedError('map runs past the record')
        values = {}
        while self.position < end:
            key = self.string()
            values[key] = self.string()
        if self.position != end:
            raise _MalformedError('map length does not match its entries')
        return values


_UINT = {code: struct.Struct('<' + code) for code in 'BHIQ'}


@dataclass(frozen=True)
class SchemaInfo:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass(frozen=True)
class ChunkSpan:
    """A chunk that passed its checks: where its record starts, its length (prefix included,
    bytes), its smallest log time (ns) and its messages."""

    offset: int
    length: int
    first_log_time_ns: int
    messages: int


MessageCallback = Callable[[ChannelInfo, int, int, int, bytes], None]
"""on_message(channel, log_time_ns, publish_time_ns, sequence, data)."""


@dataclass
class McapScan:
    """What a read of one MCAP file found (see the module docstring for ``state``).

    Attributes
    ----------
    path, size_bytes : the file and its size when the read started.
    profile, library : of its Header record.
    state : ``complete``, ``summary_damaged``, ``unfinished`` or ``damaged`` (salvage only).
    problem : one line saying what is wrong ('' for a complete file).
    data_end_offset : where the data section read stopped (bytes from the start).
    schemas, channels : by id, as found.
    metadata : (name, record) of every Metadata record, in file order.
    chunks : the chunks read (for :func:`iter_in_log_time_order`).
    loose_messages : offsets of Message records outside chunks.
    messages : messages handed to the callback.
    channel_messages : channel id -> its messages.
    skipped_chunks : chunks left out (salvage): bad CRC, size or compression.
    orphan_messages : messages of a channel never defined (its chunk was skipped).
    """

    path: Path
    size_bytes: int
    profile: str = ''
    library: str = ''
    state: str = UNFINISHED
    problem: str = ''
    data_end_offset: int = 0
    schemas: dict[int, SchemaInfo] = field(default_factory=dict)
    channels: dict[int, ChannelInfo] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    chunks: list[ChunkSpan] = field(default_factory=list)
    loose_messages: list[int] = field(default_factory=list)
    messages: int = 0
    channel_messages: dict[int, int] = field(default_factory=dict)
    skipped_chunks: int = 0
    orphan_messages: int = 0

    @property
    def readable_as_is(self) -> bool:
        """Whether every message the writer wrote is there (complete, or summary damaged)."""
        return self.state in (COMPLETE, SUMMARY_DAMAGED)


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        return lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size)
    raise _MalformedError(f'chunk compression {compression!r} is not supported')


def _chunk_records(body: bytes) -> memoryview:
    """The uncompressed records of a chunk body, checked against its size and CRC."""
    cursor = _Cursor(body)
    cursor.unpack(_UINT2Q)  # message start and end time: recomputed from the messages
    size = cursor.uint('Q')
    crc = cursor.uint('I')
    compression = cursor.string()
    compressed = cursor.take(cursor.uint('Q'))
    if size > MAX_CHUNK_BYTES:
        raise _MalformedError(f'chunk of {size} bytes uncompressed: allowed {MAX_CHUNK_BYTES}')
    try:
        records = _decompress(compression, compressed, size)
    except (zstandard.ZstdError, RuntimeError, ValueError, MemoryError) as error:
        raise _MalformedError(f'chunk does not decompress ({error})') from error
    if len(records) != size:
        raise _MalformedError(f'chunk holds {len(records)} bytes: its header says {size}')
    if crc and zlib.crc32(records) != crc:
        raise _MalformedError('chunk CRC mismatch')
    return memoryview(records)


_UINT2Q = struct.Struct('<QQ')


class _Reader:
    """One pass over a file's data section (see :func:`scan`)."""

    def __init__(self, stream, scan_result: McapScan, on_message: MessageCallback | None):
        self.stream = stream
        self.scan = scan_result
        self.on_message = on_message
        self.position = len(MAGIC)
        self.crc = zlib.crc32(MAGIC)  # of every byte before the current record

    def _schema(self, cursor: _Cursor, schemas: dict[int, SchemaInfo]) -> None:
        schema_id = cursor.uint('H')
        name, encoding = cursor.string(), cursor.string()
        data = cursor.take(cursor.uint('I'))
        schemas.setdefault(schema_id, SchemaInfo(schema_id, name, encoding, data))

    def _channel(self, cursor: _Cursor, channels: dict[int, ChannelInfo]) -> None:
        channel_id, schema_id = cursor.uint('H'), cursor.uint('H')
        topic, encoding = cursor.string(), cursor.string()
        metadata = cursor.string_map()
        channels.setdefault(
            channel_id, ChannelInfo(channel_id, schema_id, topic, encoding, metadata)
        )

    def _deliver(self, messages: list[tuple]) -> None:
        channels, on_message = self.scan.channels, self.on_message
        counts = self.scan.channel_messages
        for channel_id, sequence, log_time, publish_time, payload in messages:
            channel = channels.get(channel_id)
            if channel is None:
                self.scan.orphan_messages += 1
                continue
            self.scan.messages += 1
            counts[channel_id] = counts.get(channel_id, 0) + 1
            if on_message is not None:
                on_message(channel, log_time, publish_time, sequence, payload)

    def chunk(self, body: bytes, offset: int) -> ChunkSpan:
        """Check and parse a chunk, then hand its messages on (nothing of a chunk that fails)."""
        records = _chunk_records(body)
        position, end = 0, len(records)
        schemas: dict[int, SchemaInfo] = {}
        channels: dict[int, ChannelInfo] = {}
        messages = []
        while position < end:
            if position + _PREFIX.size > end:
                raise _MalformedError('chunk ends inside a record prefix')
            opcode, length = _PREFIX.unpack_from(records, position)
            start = position + _PREFIX.size
            stop = start + length
            if stop > end:
                raise _MalformedError('a record runs past the end of its chunk')
            if opcode == OP_MESSAGE:
                if length < _MESSAGE_HEAD.size:
                    raise _MalformedError('message record too short')
                head = _MESSAGE_HEAD.unpack_from(records, start)
                payload = bytes(records[start + _MESSAGE_HEAD.size : stop])
                messages.append((*head, payload))
            elif opcode == OP_SCHEMA:
                self._schema(_Cursor(records[start:stop]), schemas)
            elif opcode == OP_CHANNEL:
                self._channel(_Cursor(records[start:stop]), channels)
            position = stop
        for key, value in schemas.items():
            self.scan.schemas.setdefault(key, value)
        for key, value in channels.items():
            self.scan.channels.setdefault(key, value)
        self._deliver(messages)
        first = min((message[2] for message in messages), default=0)
        return ChunkSpan(offset, _PREFIX.size + len(body), first, len(messages))

    def record(self, opcode: int, body: bytes, offset: int) -> bool:
        """Handle one data-section record; True at the Data End record."""
        scan = self.scan
        if opcode == OP_HEADER:
            cursor = _Cursor(body)
            scan.profile, scan.library = cursor.string(), cursor.string()
        elif opcode == OP_CHUNK:
            scan.chunks.append(self.chunk(body, offset))
        elif opcode == OP_MESSAGE:
            if len(body) < _MESSAGE_HEAD.size:
                raise _MalformedError('message record too short')
            head = _MESSAGE_HEAD.unpack_from(body)
            self._deliver([(*head, bytes(body[_MESSAGE_HEAD.size :]))])
            scan.loose_messages.append(offset)
        elif opcode == OP_SCHEMA:
            self._schema(_Cursor(body), scan.schemas)
        elif opcode == OP_CHANNEL:
            self._channel(_Cursor(body), scan.channels)
        elif opcode == OP_METADATA:
            cursor = _Cursor(body)
            name = cursor.string()
            scan.metadata.append((name, cursor.string_map()))
        elif opcode == OP_DATA_END:
            return True
        elif opcode in (0x00, OP_FOOTER):
            raise _MalformedError(f'opcode {opcode:#04x} inside the data section')
        return False  # message indexes, attachments, unknown records: skipped

    def read_record(self) -> tuple[int, bytes, bytes] | None:
        """(opcode, prefix, body) of the next record, or None at the end of the file; a record
        the rest of the file cannot hold raises _TornError."""
        remaining = self.scan.size_bytes - self.position
        if remaining == 0:
            return None
        if remaining < _PREFIX.size:
            raise _TornError(f'{remaining} bytes after the last record')
        prefix = self.stream.read(_PREFIX.size)
        opcode, length = _PREFIX.unpack(prefix)
        if length > remaining - _PREFIX.size:
            raise _TornError(f'a record of {length} bytes where {remaining - _PREFIX.size} remain')
        if length > MAX_RECORD_BYTES:
            raise _MalformedError(f'a record of {length} bytes: allowed {MAX_RECORD_BYTES}')
        body = self.stream.read(length)
        if len(body) != length:
            raise _TornError('the file shrank while it was read')
        return opcode, prefix, body


class _TornError(Exception):
    """The file ends inside a record (internal)."""


def _open(path: Path):
    try:
        stream = open(path, 'rb')  # noqa: SIM115 (closed by the caller's with)
    except OSError as error:
        raise RecordingError(f'{path}: cannot read: {error.strerror}') from error
    return stream


def _check_tail(stream, scan: McapScan, after_data_end: int) -> str:
    """'' if the summary and footer after the Data End record are intact, else what is not."""
    size = scan.size_bytes
    footer_offset = size - len(MAGIC) - _FOOTER_BYTES
    if footer_offset < after_data_end:
        return 'no footer after the data section'
    stream.seek(footer_offset)
    tail = stream.read(_FOOTER_BYTES + len(MAGIC))
    if tail[-len(MAGIC) :] != MAGIC:
        return 'the file does not end with the MCAP magic'
    opcode, length, summary_start, summary_offset_start, summary_crc = _FOOTER.unpack_from(tail)
    if opcode != OP_FOOTER or length != 20:
        return 'no footer record before the closing magic'
    if summary_start == 0:
        return '' if footer_offset == after_data_end else 'bytes between data end and footer'
    if summary_start != after_data_end:
        return f'the footer puts the summary at byte {summary_start}, not {after_data_end}'
    if summary_crc:
        stream.seek(summary_start)
        crc = zlib.crc32(stream.read(footer_offset - summary_start))
        crc = zlib.crc32(tail[: 1 + 8 + 16], crc)
        if crc != summary_crc:
            return 'summary CRC mismatch'
    return ''


def _looks_finished(stream, size: int) -> bool:
    """Whether the file ends like a finished MCAP file (footer record, then the magic)."""
    if size < 2 * len(MAGIC) + _FOOTER_BYTES:
        return False
    stream.seek(size - len(MAGIC) - _FOOTER_BYTES)
    tail = stream.read(_FOOTER_BYTES + len(MAGIC))
    return tail[-len(MAGIC) :] == MAGIC and tail[0] == OP_FOOTER


def _read_data_section(stream, result: McapScan, reader: _Reader, salvage: bool) -> bool:
    """Read records up to the Data End record (True) or where the data section stops; set
    ``result.state`` to DAMAGED and ``result.problem`` when it is damaged."""
    header = False
    while True:
        offset = reader.position
        try:
            record = reader.read_record()
            if record is None:
                result.problem = f'ends at byte {offset} without a Data End record'
                break
            opcode, prefix, body = record
            if not header and opcode != OP_HEADER:
                raise RecordingError(f'{result.path}: not an MCAP file (no Header record first)')
            reader.position += len(prefix) + len(body)
            try:
                data_end = reader.record(opcode, body, offset)
            except _MalformedError:
                if not header or opcode != OP_CHUNK or not salvage:
                    raise
                result.skipped_chunks += 1
                data_end = False
            header = True
            if data_end:
                (expected,) = struct.unpack_from('<I', body) if len(body) >= 4 else (0,)
                if expected and expected != reader.crc:
                    result.state = DAMAGED
                    result.problem = f'data section CRC mismatch (Data End at byte {offset})'
                return True
            reader.crc = zlib.crc32(body, zlib.crc32(prefix, reader.crc))
        except _TornError as torn:
            result.problem = f'torn record at byte {offset} ({torn})'
            break
        except (_MalformedError, struct.error) as error:
            if not header:
                raise RecordingError(f'{result.path}: unreadable MCAP header: {error}') from error
            result.state = DAMAGED
            result.problem = f'damaged record at byte {offset}: {error}'
            break
    if not header:
        raise RecordingError(f'{result.path}: unreadable MCAP header: {result.problem}')
    return False


def scan(
    path: str | os.PathLike,
    on_message: MessageCallback | None = None,
    *,
    salvage: bool = False,
) -> McapScan:
    """Read ``path`` once, handing every message to ``on_message`` in file order.

    Raises
    ------
    RecordingError
        If the file cannot be read or is not an MCAP file (no magic, no Header record first),
        or is damaged and ``salvage`` is False (the message names the byte offset).
    """
    path = Path(path)
    try:
        result = _scan(path, on_message, salvage)
    except OSError as error:
        raise RecordingError(f'{path}: cannot read: {error.strerror}') from error
    if result.state == DAMAGED and not salvage:
        raise RecordingError(
            f'{path}: damaged MCAP file: {result.problem} (rcac-recover salvages the chunks '
            'that pass their CRC)'
        )
    return result


def _scan(path: Path, on_message: MessageCallback | None, salvage: bool) -> McapScan:
    with _open(path) as stream:
        size = os.fstat(stream.fileno()).st_size
        result = McapScan(path, size)
        if size == 0:
            raise RecordingError(f'{path}: not an MCAP file (empty)')
        if stream.read(len(MAGIC)) != MAGIC:
            raise RecordingError(f'{path}: not an MCAP file (no MCAP magic at the start)')
        reader = _Reader(stream, result, on_message)
        data_end = _read_data_section(stream, result, reader, salvage)
        result.data_end_offset = reader.position
        if result.state != DAMAGED:
            if data_end:
                result.problem = _check_tail(stream, result, reader.position)
                result.state = SUMMARY_DAMAGED if result.problem else COMPLETE
            elif _looks_finished(stream, size):
                result.state = DAMAGED
                result.problem = f'{result.problem}, yet the file ends with a footer'
            else:
                result.state = UNFINISHED
    if result.skipped_chunks:
        result.problem += f'; {result.skipped_chunks} damaged chunk(s) skipped'
    return result


def iter_in_log_time_order(
    scan_result: McapScan, topics: set[str] | None = None
) -> Iterator[tuple[ChannelInfo, int, bytes]]:
    """(channel, log time ns, data) of the messages a scan found, in log-time order (file
    order among equal times), reading the file again: a chunk is opened only once the next
    message due may be in it, so chunks that do not overlap in time are in memory one by one.

    Raises
    ------
    RecordingError
        If the file changed since the scan (a chunk no longer passes its checks).
    """
    path = scan_result.path
    heap: list[tuple] = [
        (span.first_log_time_ns, span.offset, -1, None) for span in scan_result.chunks
    ]
    heap += [(-1, offset, -1, None) for offset in scan_result.loose_messages]
    heapq.heapify(heap)
    with _open(path) as stream:
        reader = _Reader(stream, McapScan(path, scan_result.size_bytes), None)
        reader.scan.channels = dict(scan_result.channels)
        while heap:
            log_time, offset, index, item = heapq.heappop(heap)
            if item is not None:
                yield item[0], log_time, item[1]
                continue
            found: list[tuple[ChannelInfo, int, bytes]] = []

            def keep(channel, log_time_ns, _publish_ns, _sequence, data, found=found) -> None:
                found.append((channel, log_time_ns, data))

            reader.on_message = keep
            stream.seek(offset)
            reader.position = offset
            try:
                opcode, _, body = reader.read_record()
                if opcode == OP_CHUNK:
                    reader.chunk(body, offset)
                else:
                    reader.record(opcode, body, offset)
            except (_MalformedError, _TornError, struct.error, TypeError) as error:
                raise RecordingError(f'{path}: record at byte {offset} changed: {error}') from None
            for position, (channel, log_time_ns, data) in enumerate(found):
                if topics is None or channel.topic in topics:
                    heapq.heappush(heap, (log_time_ns, offset, position, (channel, data)))


__all__ = [
    'COMPLETE',
    'DAMAGED',
    'MAGIC',
    'MAX_CHUNK_BYTES',
    'SUMMARY_DAMAGED',
    'UNFINISHED',
    'ChannelInfo',
    'ChunkSpan',
    'McapScan',
    'SchemaInfo',
    'iter_in_log_time_order',
    'scan',
]
