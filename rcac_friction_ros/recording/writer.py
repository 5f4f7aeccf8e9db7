"""Write a run as a rosbag2 bag directory holding one MCAP file.

Layout (what ``ros2 bag record -s mcap`` writes and ``ros2 bag info`` / ``ros2 bag play`` and
``rosbags`` read)::

    DIR/metadata.yaml       rosbag2 metadata, version 9 (Jazzy)
    DIR/DIR_0.mcap          profile 'ros2'; schemas 'pkg/msg/Type' in 'ros2msg' encoding with
                            their dependencies; channels 'cdr' with 'offered_qos_profiles' and
                            'topic_type_hash'; zstd chunks with message indexes and a summary

The MCAP file alone is a complete recording too: it carries the bag metadata in its
``rosbag2`` metadata record and the scenario in its own records (see :mod:`.metadata`).

Losing at most a moment: the MCAP writer writes through to the OS (no buffer of its own in
between), so a Header, a metadata record or a finished chunk is in the file, and survives the
process being killed, as soon as it is written; with ``flush_period_s`` the chunk being filled
is closed and written at least that often (``mcap.writer.Writer.flush``, public API), so after a
SIGKILL at any moment the file holds every message written more than ``flush_period_s`` before
(what :mod:`.mcap_file` reads, ``rcac-recover`` rewrites). ``fsync`` also asks the OS to put each
flush on the disk (power loss; costs a disk write every period). The data section and summary
carry CRCs, so a damaged file is told apart from a cut one.

Log times: ``log_time_offset`` adds one constant to every log and publish time (header stamps,
inside the CDR bytes, are never touched), given as a number or as a clock read once at the
first message; at the first message it is written as the ``log_time`` metadata record, and at
the end into metadata.yaml's ``custom_data`` (:mod:`.metadata`). A lockstep recorder
receives on the sim clock (k h), and a bag whose log times start at 1970 opens at the epoch
on a player's timeline (Foxglove); offset by the wall clock at the first message, it starts
at the run's date and keeps the spacing k h. With ``stamp_grid`` a stamped message (a
std_msgs/Header first, or rosgraph_msgs/Clock) whose stamp is a sample k h of the run is
logged at that stamp (plus the offset), its receive time kept as its publish time: on the sim
clock a message is received at the last /clock, which the nodes' publishing ahead (the
command's r(k), up to its ``lead_samples``) and batching (the plant's ground truth) put up to
hundreds of samples away from k.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from .. import __version__
from ..interface.cdr import CLOCK_MSGTYPE, STAMP_FIRST_TYPES, leading_time_ns
from ..interface.topics import TopicSpec, default_qos, message_definition, type_hash
from .metadata import (
    LOG_TIME_OFFSET_KEY,
    LOG_TIME_RECORD,
    MESSAGE_ENCODING,
    OFFERED_QOS_KEY,
    PROFILE,
    ROS_DISTRO,
    ROSBAG2_RECORD,
    ROSBAG2_VERSION,
    SCHEMA_ENCODING,
    RecordingError,
    log_time_record,
)

METADATA_FILE = 'metadata.yaml'
DEFAULT_CHUNK_SIZE_BYTES = 1024 * 1024
COMPRESSION = {
    'zstd': CompressionType.ZSTD,
    'lz4': CompressionType.LZ4,
    'none': CompressionType.NONE,
}
LIBRARY = f'rcac_friction_ros {__version__} (python mcap)'


class _WriteThrough:
    """The file as the MCAP writer's output stream, without a buffer: every ``write`` reaches
    the OS at once. (``mcap.writer.Writer`` wraps a raw file object in a BufferedWriter; this
    is not one, so it is used as is.) The writer writes a few times per chunk, not per message.
    """

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o666)
        self._position = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        self._position += len(data)
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        """Nothing is buffered here."""

    def fileno(self) -> int:
        return self._fd

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def _fsync_directory(directory: Path) -> None:
    """Make a new directory entry durable (the file's name survives a power loss)."""
    descriptor = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def mcap_file_name(directory: Path) -> str:
    """``DIR_0.mcap``, rosbag2's name for the first (here: only) file of bag ``DIR``."""
    return f'{directory.name}_0.mcap'


@dataclass
class _TopicRecord:
    name: str
    msgtype: str
    message_encoding: str
    channel_id: int
    offered_qos: list[dict]
    messages: int = 0
    stamped: bool = False  # a Header (or Clock) first: :class:`RunWriter` ``stamp_grid``


@dataclass
class BagSummary:
    """What :meth:`RunWriter.finish` wrote (``directory`` None for a bare MCAP file)."""

    directory: Path | None
    mcap_path: Path
    message_count: int
    start_time_ns: int
    duration_ns: int
    messages_per_topic: dict[str, int] = field(default_factory=dict)


def _type_hash_or_empty(msgtype: str) -> str:
    """REP 2011 hash of a type the Jazzy type store knows, else '' (a foreign recording)."""
    try:
        return type_hash(msgtype)
    except (KeyError, ValueError, TypeError):
        return ''


def _qos_yaml(profiles: list[dict]) -> str:
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False)


class RunWriter:
    """A bag directory being written; explicit lifecycle: ``open``, ``add_topic`` /
    ``add_metadata`` / ``write``, ``finish`` (or use it as a context manager, which finishes
    on exit, also after an exception, so what was written stays readable).

    Parameters
    ----------
    path : the bag directory, which must not exist (or be empty); or a path ending in
        ``.mcap`` for a bare MCAP file without metadata.yaml.
    compression : chunk compression, 'zstd' (default), 'lz4' or 'none'.
    chunk_size_bytes : uncompressed chunk size.
    custom_data : string pairs for metadata.yaml's ``custom_data``.
    flush_period_s : close and write the chunk being filled at least this often (s), checked
        on every :meth:`write` and :meth:`flush_if_due`; None: chunks end by size only.
    fsync : after every flush, wait until the OS has the file on disk.
    file_name : the MCAP file's name inside the bag directory (default ``DIR_0.mcap``).
    clock : monotonic time (s) for ``flush_period_s``.
    log_time_offset : added to every log and publish time (ns): an int, or a clock (e.g.
        ``time.time_ns``) read once at the first :meth:`write`; fixed, and written as the
        ``log_time`` record, at the first :meth:`write`; None: the times as given (no record).
    log_time_origin : what the offset is, in words (the ``log_time`` record's ``origin``).
    stamp_grid : (sample period h in ns, n_samples): a stamped message whose stamp is k h,
        0 <= k < n_samples, is logged at its stamp (plus the offset), the given log time
        becoming its publish time (unless one is given); None: every message at the given
        log time.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        compression: str = 'zstd',
        chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
        custom_data: dict[str, str] | None = None,
        flush_period_s: float | None = None,
        fsync: bool = False,
        file_name: str | None = None,
        clock: Callable[[], float] = time.monotonic,
        log_time_offset: int | Callable[[], int] | None = None,
        log_time_origin: str = '',
        stamp_grid: tuple[int, int] | None = None,
    ):
        if compression not in COMPRESSION:
            raise ValueError(
                f'compression {compression!r} is invalid: allowed {", ".join(COMPRESSION)}'
            )
        if chunk_size_bytes < 1024:
            raise ValueError(f'chunk_size_bytes = {chunk_size_bytes} is invalid: allowed >= 1024')
        if flush_period_s is not None and not flush_period_s > 0.0:
            raise ValueError(f'flush_period_s = {flush_period_s} is invalid: allowed > 0')
        path = Path(path)
        self.directory: Path | None = None if path.suffix == '.mcap' else path
        if self.directory is None:
            self.mcap_path = path
        else:
            self.mcap_path = path / (file_name or mcap_file_name(path))
        self._compression = compression
        self._chunk_size = int(chunk_size_bytes)
        self.custom_data = dict(custom_data or {})
        self._flush_period_s = flush_period_s
        self._fsync = bool(fsync)
        self._clock = clock
        self._flush_due_s = float('inf')
        self.flushes = 0
        self._stream: _WriteThrough | None = None
        self._writer: Writer | None = None
        self._topics: dict[str, _TopicRecord] = {}
        self._schemas: dict[tuple[str, str, bytes], int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._message_count = 0
        self._finished: BagSummary | None = None
        self._offset_source = log_time_offset
        self._log_time_origin = log_time_origin
        self._offset_ns = 0
        self._offset_pending = log_time_offset is not None
        if stamp_grid is not None and not (stamp_grid[0] > 0 and stamp_grid[1] >= 0):
            raise ValueError(f'stamp_grid = {stamp_grid} is invalid: allowed (h_ns > 0, n >= 0)')
        self._stamp_grid = stamp_grid

    # -------------------------------------------------------------------------- lifecycle

    def open(self) -> RunWriter:
        """Create the directory and start the MCAP file (header with the 'ros2' profile)."""
        if self._writer is not None or self._finished is not None:
            raise RecordingError(f'{self.mcap_path}: writer already opened')
        directory = self.directory
        if directory is not None and os.path.lexists(directory):  # never replaced
            if not directory.is_dir() or any(directory.iterdir()):
                raise RecordingError(f'{directory} exists already: allowed a new directory')
        try:
            if directory is not None:
                directory.mkdir(parents=True, exist_ok=True)
            self._stream = _WriteThrough(self.mcap_path)  # closed in finish()
            if self._fsync:
                _fsync_directory(self.mcap_path.parent)
        except OSError as error:
            where = directory or self.mcap_path
            raise RecordingError(f'{where}: cannot create: {error.strerror}') from error
        self._writer = Writer(
            self._stream,
            chunk_size=self._chunk_size,
            compression=COMPRESSION[self._compression],
            enable_data_crcs=True,
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schedule_flush()
        return self

    def __enter__(self) -> RunWriter:
        return self.open() if self._writer is None else self

    def __exit__(self, *exc_info) -> None:
        if self._writer is not None:
            self.finish()

    @property
    def is_open(self) -> bool:
        return self._writer is not None

    @property
    def log_time_offset_ns(self) -> int:
        """What :meth:`write` adds to log and publish times (0 until a clock offset is read)."""
        return self._offset_ns

    def _fix_log_time_offset(self, offset_ns: int) -> None:
        self._offset_ns = int(offset_ns)
        self._offset_pending = False
        self.custom_data[LOG_TIME_OFFSET_KEY] = str(self._offset_ns)
        record = log_time_record(
            self._offset_ns, self._log_time_origin, stamped=self._stamp_grid is not None
        )
        self._require_open().add_metadata(LOG_TIME_RECORD, record)

    # ---------------------------------------------------------------------------- content

    def _require_open(self) -> Writer:
        if self._writer is None:
            raise RecordingError(f'{self.mcap_path}: writer is not open')
        return self._writer

    def _schedule_flush(self) -> None:
        if self._flush_period_s is not None:
            self._flush_due_s = self._clock() + self._flush_period_s

    def flush(self) -> None:
        """Close the chunk being filled and write it (with its message indexes) to the file;
        with ``fsync``, wait until it is on disk. A chunk without messages is not written."""
        self._require_open().flush()
        if self._fsync:
            os.fsync(self._stream.fileno())
        self.flushes += 1
        self._schedule_flush()

    def flush_if_due(self) -> bool:
        """:meth:`flush` if ``flush_period_s`` has passed since the last; whether it did."""
        if self._clock() < self._flush_due_s:
            return False
        self.flush()
        return True

    def has_topic(self, name: str) -> bool:
        return name in self._topics

    @property
    def topic_names(self) -> list[str]:
        return list(self._topics)

    def add_topic(self, spec: TopicSpec, offered_qos: list[dict] | None = None) -> int:
        """Register ``spec``'s schema (once per type) and channel; returns the channel id.

        ``offered_qos``: the publishers' profiles (:func:`~.topics.qos_dict`); default the
        profile docs/ros_interface.md prescribes.
        """
        profiles = list(offered_qos) if offered_qos else [default_qos(spec)]
        definition = message_definition(spec.msgtype).encode()
        metadata = {
            OFFERED_QOS_KEY: _qos_yaml(profiles),
            'topic_type_hash': type_hash(spec.msgtype),
        }
        return self._register(
            spec.name, spec.msgtype, SCHEMA_ENCODING, definition, metadata, profiles
        )

    def add_recorded_topic(
        self,
        name: str,
        msgtype: str,
        *,
        schema_encoding: str,
        schema_data: bytes,
        message_encoding: str,
        channel_metadata: dict[str, str],
        offered_qos: list[dict],
    ) -> int:
        """Register a topic as another file recorded it (schema, encoding and channel metadata
        as found there; ``offered_qos`` for metadata.yaml); returns the channel id."""
        return self._register(
            name,
            msgtype,
            schema_encoding,
            schema_data,
            dict(channel_metadata),
            offered_qos,
            message_encoding,
        )

    def _register(
        self,
        name: str,
        msgtype: str,
        schema_encoding: str,
        schema_data: bytes,
        metadata: dict[str, str],
        offered_qos: list[dict],
        message_encoding: str = MESSAGE_ENCODING,
    ) -> int:
        writer = self._require_open()
        if name in self._topics:
            raise RecordingError(f'{name}: topic registered twice')
        key = (msgtype, schema_encoding, bytes(schema_data))
        if key not in self._schemas:
            self._schemas[key] = writer.register_schema(
                name=msgtype, encoding=schema_encoding, data=bytes(schema_data)
            )
        channel_id = writer.register_channel(
            topic=name,
            message_encoding=message_encoding,
            schema_id=self._schemas[key],
            metadata=metadata,
        )
        self._topics[name] = _TopicRecord(
            name,
            msgtype,
            message_encoding,
            channel_id,
            list(offered_qos),
            stamped=msgtype in STAMP_FIRST_TYPES or msgtype == CLOCK_MSGTYPE,
        )
        return channel_id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """One MCAP metadata record (string -> string)."""
        bad = [key for key, value in data.items() if not isinstance(value, str)]
        if bad:
            raise RecordingError(f'metadata {name}: values of {bad} are not strings')
        self._require_open().add_metadata(name, dict(data))

    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one serialised (CDR) message of a registered topic; the log-time offset is
        added to ``log_time_ns`` and ``publish_time_ns`` (default: the given log time). With
        ``stamp_grid``, a stamped message on the grid is logged at its stamp instead."""
        writer = self._require_open()
        record = self._topics.get(topic)
        if record is None:
            raise RecordingError(f'{topic}: topic not registered (add_topic first)')
        if self._offset_pending:
            source = self._offset_source
            self._fix_log_time_offset(source() if callable(source) else source)
        offset_ns = self._offset_ns
        given_ns = int(log_time_ns)
        publish_ns = (given_ns if publish_time_ns is None else int(publish_time_ns)) + offset_ns
        if record.stamped and self._stamp_grid is not None:
            period_ns, n_samples = self._stamp_grid
            stamp_ns = leading_time_ns(data)  # None: too short or not plain CDR
            on_grid = stamp_ns is not None and stamp_ns % period_ns == 0
            if on_grid and 0 <= stamp_ns < n_samples * period_ns:
                given_ns = stamp_ns  # else (a bad stamp): the receive time
        log_time_ns = given_ns + offset_ns
        writer.add_message(
            channel_id=record.channel_id,
            log_time=log_time_ns,
            data=data,
            publish_time=publish_ns,
            sequence=sequence & 0xFFFFFFFF,
        )
        record.messages += 1
        self._message_count += 1
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if self._end_ns is None or log_time_ns > self._end_ns:
            self._end_ns = log_time_ns
        if self._clock() >= self._flush_due_s:
            self.flush()

    # ----------------------------------------------------------------------------- finish

    def bag_metadata(self) -> dict:
        """rosbag2's BagMetadata (version 9) for what has been written so far."""
        start = self._start_ns or 0
        duration = (self._end_ns - self._start_ns) if self._start_ns is not None else 0
        file_name = self.mcap_path.name
        return {
            'version': ROSBAG2_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': int(duration)},
            'starting_time': {'nanoseconds_since_epoch': int(start)},
            'message_count': self._message_count,
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': name,
                        'type': record.msgtype,
                        'serialization_format': record.message_encoding,
                        'offered_qos_profiles': record.offered_qos,
                        'type_description_hash': _type_hash_or_empty(record.msgtype),
                    },
                    'message_count': record.messages,
                }
                for name, record in self._topics.items()
            ],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [file_name],
            'files': [
                {
                    'path': file_name,
                    'starting_time': {'nanoseconds_since_epoch': int(start)},
                    'duration': {'nanoseconds': int(duration)},
                    'message_count': self._message_count,
                }
            ],
            'custom_data': dict(self.custom_data),
            'ros_distro': ROS_DISTRO,
        }

    def finish(self) -> BagSummary:
        """Write the ``rosbag2`` record, the MCAP summary and footer, then metadata.yaml.

        Idempotent: a second call returns the first call's summary.
        """
        if self._finished is not None:
            return self._finished
        writer = self._require_open()
        metadata = self.bag_metadata()
        writer.add_metadata(
            ROSBAG2_RECORD,
            {
                'serialized_metadata': yaml.safe_dump(
                    metadata, default_flow_style=False, sort_keys=False
                )
            },
        )
        writer.finish()
        os.fsync(self._stream.fileno())
        self._stream.close()
        self._writer = None
        if self.directory is not None:
            text = yaml.safe_dump(
                {'rosbag2_bagfile_information': metadata},
                default_flow_style=False,
                sort_keys=False,
            )
            temporary = self.directory / f'.{METADATA_FILE}.{os.getpid()}.{time.monotonic_ns()}'
            temporary.write_text(text, encoding='utf-8')
            os.replace(temporary, self.directory / METADATA_FILE)
        self._finished = BagSummary(
            directory=self.directory,
            mcap_path=self.mcap_path,
            message_count=self._message_count,
            start_time_ns=metadata['starting_time']['nanoseconds_since_epoch'],
            duration_ns=metadata['duration']['nanoseconds'],
            messages_per_topic={name: record.messages for name, record in self._topics.items()},
        )
        return self._finished


__all__ = ['BagSummary', 'METADATA_FILE', 'RunWriter', 'mcap_file_name']
