"""Read a run recording back into a :class:`~rcac_friction_ros.core.engine.SimulationResult`.

Histories are rebuilt from the messages' header stamps, never from log times (rosbag2 writes
wall-clock receive times even under sim time): sample k = round(stamp / h), h from the scenario
in the file's ``scenario`` record (stamps that are not exactly k h are reported). The run has
the samples 0 .. last k of /plant/measurement. Per sample k:

- command r(k): /command/reference ``point.x``
- positions q(k): /plant/measurement ``position``
- velocities, friction Ff(k): /plant/ground_truth ``velocity``, ``effort``
- control u(k): /controller/force ``wrench.force.x``
- z(k) = r(k) - q_last(k), as the engine computes it

controller record: /controller/adaptation, data = [k, record] (RCAC: trace P, theta_1 ..
theta_3nc; see interface/layouts.py); the history keeps the messages on the engine's record
grid (k a multiple of round(theta_record_period_s / h); all messages if none is), the final
record is that of the last message (largest k). A sample without
a message is NaN and reported; of duplicates the first is kept.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import lz4.frame
import numpy as np
import yaml
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from ..core.config import Scenario
from ..core.engine import SimulationResult
from ..core.loop import NS_PER_S, record_every, sample_of_ns, sample_period_ns
from ..interface.cdr import CLOCK_MSGTYPE, CdrError, decode_columns
from ..interface.layouts import adaptation_dimensions, adaptation_size
from ..interface.topics import (
    ADAPTATION,
    CLOCK,
    FORCE,
    GROUND_TRUTH,
    MEASUREMENT,
    REFERENCE,
    RUN_TOPICS,
)
from .integrity import SampleTracker, TopicIntegrity
from .metadata import (
    INFO_RECORD,
    PROFILE,
    RESULT_RECORD,
    SCENARIO_RECORD,
    SUMMARY_RECORD,
    RecordingError,
    scenario_from_record,
)
from .writer import METADATA_FILE

MCAP_MAGIC = b'\x89MCAP0\r\n'
EXPECTED_TYPES = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    REFERENCE: 'geometry_msgs/msg/PointStamped',
    MEASUREMENT: 'sensor_msgs/msg/JointState',
    GROUND_TRUTH: 'sensor_msgs/msg/JointState',
    FORCE: 'geometry_msgs/msg/WrenchStamped',
    ADAPTATION: 'std_msgs/msg/Float64MultiArray',
}


@dataclass
class RawTopic:
    """The messages of one topic, in file order."""

    name: str
    msgtype: str
    data: list[bytes] = field(default_factory=list)
    log_times_ns: list[int] = field(default_factory=list)


@dataclass
class RawRecording:
    """A recording's topics, message bytes and metadata records, undecoded."""

    files: list[Path]
    topics: dict[str, RawTopic]
    metadata: dict[str, dict[str, str]]
    cut_short: list[Path] = field(default_factory=list)

    @property
    def source(self) -> str:
        return str(self.files[0]) if len(self.files) == 1 else str(self.files[0].parent)


@dataclass
class LoadedRun:
    """A recording read back: the run, how complete each topic is, and the file's metadata.

    Attributes
    ----------
    result : the reconstructed run.
    integrity : per topic, gaps and duplicates against the samples 0 .. n - 1 of
        /plant/measurement (the adaptation topic is not per sample and is not listed).
    info : the ``rcac_friction_ros`` metadata record (package version, start time, ...).
    recorder_summary : the recorder's own counts (``recording_summary`` record), if any.
    """

    result: SimulationResult
    integrity: dict[str, TopicIntegrity]
    info: dict[str, str]
    recorder_summary: dict | None
    messages_per_topic: dict[str, int]
    cut_short: list[Path] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return not self.cut_short and all(item.complete for item in self.integrity.values())

    def problems(self) -> list[str]:
        """One line per problem: files cut short, incomplete topics."""
        lines = [
            f'{file}: no summary (recording cut short), read as far as it goes'
            for file in self.cut_short
        ]
        return lines + [item.describe() for item in self.integrity.values() if not item.complete]


# ------------------------------------------------------------------------------ files


def mcap_files(path: str | os.PathLike) -> list[Path]:
    """The MCAP file(s) of a recording: a bag directory (its metadata.yaml lists them, else
    its ``*.mcap``) or one MCAP file.

    Raises
    ------
    RecordingError
        If nothing is there, metadata.yaml is unreadable or lists missing files, or a file is
        not an MCAP file.
    """
    path = Path(path)
    if not path.exists():
        raise RecordingError(f'{path}: no such file or directory')
    if path.is_dir():
        metadata_path = path / METADATA_FILE
        if metadata_path.is_file():
            try:
                document = yaml.safe_load(metadata_path.read_text(encoding='utf-8'))
                names = document['rosbag2_bagfile_information']['relative_file_paths']
            except (OSError, yaml.YAMLError, KeyError, TypeError) as error:
                raise RecordingError(f'{metadata_path}: not rosbag2 metadata: {error}') from error
            files = [path / Path(name).name for name in names]
            missing = [str(file) for file in files if not file.is_file()]
            if missing:
                raise RecordingError(
                    f'{path}: files listed in metadata.yaml are missing: {missing}'
                )
        else:
            files = sorted(path.glob('*.mcap'))
        if not files:
            raise RecordingError(f'{path}: a directory without metadata.yaml or .mcap files')
    else:
        files = [path]
    for file in files:
        with open(file, 'rb') as stream:
            if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise RecordingError(f'{file}: not an MCAP file')
    return files


def _add(raw_topics, wanted, channels, schemas, channel_id, log_time, data) -> None:
    channel = channels.get(channel_id)
    if channel is None or (wanted is not None and channel.topic not in wanted):
        return
    topic = raw_topics.get(channel.topic)
    if topic is None:
        schema = schemas.get(channel.schema_id)
        msgtype = schema.name if schema is not None else ''
        topic = raw_topics[channel.topic] = RawTopic(channel.topic, msgtype)
    topic.data.append(data)
    topic.log_times_ns.append(log_time)


def _read_indexed(stream, reader, summary, wanted, raw_topics, metadata) -> None:
    """A finished file: metadata through its index, messages chunk by chunk in file order
    (faster than the library's time-ordered merge, and the reader needs no order)."""
    for record in reader.iter_metadata():
        metadata[record.name] = dict(record.metadata)
    channels, schemas = summary.channels, summary.schemas
    for index in sorted(summary.chunk_indexes, key=lambda item: item.chunk_start_offset):
        stream.seek(index.chunk_start_offset + 1 + 8)  # opcode, record length
        chunk = Chunk.read(ReadDataStream(stream))
        for channel_id, log_time, data in _chunk_messages(chunk):
            _add(raw_topics, wanted, channels, schemas, channel_id, log_time, data)


_DECOMPRESS = {
    '': lambda data, size: data,
    'zstd': lambda data, size: zstandard.ZstdDecompressor().decompress(data, max_output_size=size),
    'lz4': lambda data, size: lz4.frame.decompress(data),
}
_MESSAGE_OPCODE = 0x05
_RECORD_PREFIX = struct.Struct('<BQ')  # opcode, record length
_MESSAGE_PREFIX = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time


def _chunk_messages(chunk: Chunk):
    """(channel id, log time, data) of every Message record in ``chunk``.

    The MCAP record layout (https://mcap.dev/spec#message-op0x05) parsed directly: about five
    times faster than ``mcap.stream_reader.breakup_chunk`` for small messages.
    """
    decompress = _DECOMPRESS.get(chunk.compression)
    if decompress is None:
        raise RecordingError(f'chunk compression {chunk.compression!r} is not supported')
    records = memoryview(decompress(chunk.data, chunk.uncompressed_size))
    position, end = 0, len(records)
    record_prefix, message_prefix = _RECORD_PREFIX.unpack_from, _MESSAGE_PREFIX.unpack_from
    while position + 9 <= end:
        opcode, length = record_prefix(records, position)
        position += 9
        if opcode == _MESSAGE_OPCODE:
            channel_id, _, log_time, _ = message_prefix(records, position)
            yield channel_id, log_time, bytes(records[position + 22 : position + length])
        position += length


def _read_linear(stream, wanted, raw_topics, metadata) -> bool:
    """A file without summary (recorder killed): every record up to where it ends; returns
    False if it ends inside a record."""
    stream.seek(0)
    channels, schemas = {}, {}
    try:
        for record in StreamReader(stream, skip_magic=False).records:
            if isinstance(record, Message):
                _add(
                    raw_topics,
                    wanted,
                    channels,
                    schemas,
                    record.channel_id,
                    record.log_time,
                    record.data,
                )
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Metadata):
                metadata[record.name] = dict(record.metadata)
    except (McapError, EOFError, ValueError, struct.error):
        return False
    return True


def read_raw(path: str | os.PathLike, topics=None) -> RawRecording:
    """All messages (of ``topics``, default all) and metadata records of a recording.

    A file without summary or cut short (a killed recorder) is read as far as it goes; its
    name is listed in ``RawRecording.cut_short``.
    """
    files = mcap_files(path)
    wanted = None if topics is None else set(topics)
    raw = RawRecording(files, {}, {})
    for file in files:
        with open(file, 'rb') as stream:
            try:
                reader = make_reader(stream)
                header = reader.get_header()
            except (McapError, EOFError, ValueError, struct.error) as error:
                raise RecordingError(f'{file}: unreadable MCAP header: {error}') from error
            if header.profile != PROFILE:
                raise RecordingError(
                    f'{file}: MCAP profile {header.profile!r} is invalid: allowed {PROFILE}'
                )
            try:
                summary = reader.get_summary()
            except (McapError, EOFError, ValueError, struct.error):
                summary = None
            if summary is not None and summary.chunk_indexes:
                try:
                    _read_indexed(stream, reader, summary, wanted, raw.topics, raw.metadata)
                except (McapError, EOFError, ValueError, struct.error) as error:
                    raise RecordingError(f'{file}: unreadable MCAP: {error}') from error
            elif not _read_linear(stream, wanted, raw.topics, raw.metadata) or summary is None:
                raw.cut_short.append(file)
    return raw


# ------------------------------------------------------------------------ reconstruction


def _scenario(raw: RawRecording) -> Scenario:
    record = raw.metadata.get(SCENARIO_RECORD)
    if not record:
        raise RecordingError(
            f'{raw.source}: no scenario metadata record: not a run recorded by rcac_friction_ros '
            '(start mcap_recorder with the scenario parameters)'
        )
    return scenario_from_record(record, raw.source)


def _stamped(raw: RawRecording, topic: str, h_ns: int) -> tuple[np.ndarray, np.ndarray, dict]:
    """(k, on_grid, columns) of a topic whose messages start with a Header (or a Time)."""
    messages = raw.topics[topic]
    try:
        columns = decode_columns(messages.msgtype, messages.data)
    except CdrError as error:
        raise RecordingError(f'{raw.source}: {topic}: {error}') from error
    prefix = 'clock' if messages.msgtype == CLOCK_MSGTYPE else 'stamp'
    stamps = columns[f'{prefix}_sec'].astype(np.int64) * NS_PER_S
    stamps += columns[f'{prefix}_nanosec'].astype(np.int64)
    k = sample_of_ns(stamps, h_ns)
    return k, k * h_ns == stamps, columns


def _first_per_sample(k: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(sample indices, message indices): the first message of each sample 0 .. n - 1."""
    candidates = np.flatnonzero((k >= 0) & (k < n))
    samples, first = np.unique(k[candidates], return_index=True)
    return samples, candidates[first]


def _column(values: np.ndarray, samples: np.ndarray, messages: np.ndarray, n: int) -> np.ndarray:
    out = np.full((n,) + values.shape[1:], np.nan)
    out[samples] = values[messages]
    return out


def _check_topics(raw: RawRecording) -> None:
    missing = [topic for topic in RUN_TOPICS if not raw.topics.get(topic, RawTopic('', '')).data]
    if missing:
        raise RecordingError(f'{raw.source}: topics missing or empty: {", ".join(missing)}')
    for topic in RUN_TOPICS + (CLOCK,):
        if topic in raw.topics and raw.topics[topic].msgtype != EXPECTED_TYPES[topic]:
            raise RecordingError(
                f'{raw.source}: {topic} has type {raw.topics[topic].msgtype!r}: '
                f'allowed {EXPECTED_TYPES[topic]}'
            )


def reconstruct(raw: RawRecording) -> LoadedRun:
    """The run in ``raw`` (see the module docstring)."""
    _check_topics(raw)
    scenario = _scenario(raw)
    h = scenario.plant.sample_period_s
    h_ns = sample_period_ns(h)
    n_masses = scenario.plant.n_masses

    k_meas, grid_meas, measurement = _stamped(raw, MEASUREMENT, h_ns)
    if not np.any(k_meas >= 0):
        raise RecordingError(f'{raw.source}: {MEASUREMENT} has no stamp at or after 0')
    n = int(k_meas.max()) + 1

    def tracked(topic, k, on_grid):
        return SampleTracker.from_samples(topic, k, on_grid).summary(n)

    integrity = {MEASUREMENT: tracked(MEASUREMENT, k_meas, grid_meas)}
    signals = {}
    decoded = {MEASUREMENT: (k_meas, grid_meas, measurement)}
    for topic in (REFERENCE, GROUND_TRUTH, FORCE):
        decoded[topic] = _stamped(raw, topic, h_ns)
        integrity[topic] = tracked(topic, *decoded[topic][:2])
    if CLOCK in raw.topics and raw.topics[CLOCK].data:
        k_clock, grid_clock, _ = _stamped(raw, CLOCK, h_ns)
        integrity[CLOCK] = tracked(CLOCK, k_clock, grid_clock)

    for topic, fields in (
        (MEASUREMENT, ('position',)),
        (GROUND_TRUTH, ('velocity', 'effort')),
        (REFERENCE, ('point',)),
        (FORCE, ('force',)),
    ):
        k, _, columns = decoded[topic]
        samples, messages = _first_per_sample(k, n)
        for name in fields:
            values = columns[name]
            width = values.shape[1]
            expected = 3 if name in ('point', 'force') else n_masses
            if width != expected:
                raise RecordingError(
                    f'{raw.source}: {topic} {name} has {width} elements: allowed {expected} '
                    f'(scenario {scenario.name} has {n_masses} mass(es))'
                )
            signals[name] = _column(values, samples, messages, n)

    record_times_s, record, final_record = _adaptation(raw, scenario, n)
    command = signals['point'][:, 0]
    positions = signals['position']
    result_record = raw.metadata.get(RESULT_RECORD, {})
    result = SimulationResult(
        scenario=scenario,
        times_s=np.arange(n) * h,
        command_m=command,
        positions_m=positions,
        velocities_mps=signals['velocity'],
        friction_n=signals['effort'],
        control_n=signals['force'][:, 0],
        performance_m=command - positions[:, scenario.plant.performance_index],
        record_times_s=record_times_s,
        record=record,
        final_record=final_record,
        record_labels=labels_of(scenario),
        held_samples=int(json.loads(result_record.get('held_samples', '0'))),
        stopped_early=result_record.get('stopped_early', ''),
    )
    summary_record = raw.metadata.get(SUMMARY_RECORD)
    recorder_summary = None
    if summary_record:
        recorder_summary = {key: _json_or_text(value) for key, value in summary_record.items()}
    return LoadedRun(
        result=result,
        integrity=integrity,
        info=dict(raw.metadata.get(INFO_RECORD, {})),
        recorder_summary=recorder_summary,
        messages_per_topic={name: len(topic.data) for name, topic in raw.topics.items()},
        cut_short=list(raw.cut_short),
    )


def _json_or_text(value: str):
    try:
        return json.loads(value)
    except json.JSONDecodeError:
        return value


def labels_of(scenario: Scenario) -> tuple[str, ...]:
    """The record labels of the scenario's controller (what /controller/adaptation holds)."""
    return scenario.controller.record_labels()


def _adaptation(raw: RawRecording, scenario: Scenario, n: int):
    """(record_times_s, record, final_record) from /controller/adaptation, data = [k, record]."""
    messages = raw.topics[ADAPTATION]
    try:
        data = decode_columns(messages.msgtype, messages.data)['data']
    except CdrError as error:
        raise RecordingError(f'{raw.source}: {ADAPTATION}: {error}') from error
    labels = labels_of(scenario)
    size = adaptation_size(labels)
    if data.shape[1] != size:
        parts = ', '.join(label for label, _ in adaptation_dimensions(labels))
        raise RecordingError(
            f'{raw.source}: {ADAPTATION} holds {data.shape[1]} values: allowed {size} '
            f'([{parts}] of the {scenario.controller.controller_type} controller)'
        )
    k = np.rint(data[:, 0])
    if not np.all(np.isfinite(k) & (k == data[:, 0]) & (k >= 0)):
        raise RecordingError(f'{raw.source}: {ADAPTATION}: data[0] is not a sample index k')
    k = k.astype(np.int64)
    final_record = data[np.flatnonzero(k == k.max())[-1], 1:].copy()
    every = record_every(scenario)
    on_grid = (k % every == 0) & (k < n)
    keep = on_grid if np.any(on_grid) else (k < n)
    samples, first = np.unique(k[keep], return_index=True)
    rows = np.flatnonzero(keep)[first]
    h = scenario.plant.sample_period_s
    return samples * h, data[rows, 1:].copy(), final_record


# ------------------------------------------------------------------------------- replay


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic as a player needs it."""

    name: str
    msgtype: str
    offered_qos: tuple[dict, ...]
    message_count: int


def recording_topics(path: str | os.PathLike) -> dict[str, TopicInfo]:
    """The topics of a recording: type, offered QoS profiles (rosbag2 YAML) and counts."""
    topics: dict[str, TopicInfo] = {}
    for file in mcap_files(path):
        with open(file, 'rb') as stream:
            try:
                reader = make_reader(stream)
                summary = reader.get_summary()
            except (McapError, EOFError, ValueError, struct.error) as error:
                raise RecordingError(f'{file}: no readable summary: {error}') from error
            if summary is None:
                raise RecordingError(f'{file}: no summary (recording cut short)')
            counts = summary.statistics.channel_message_counts if summary.statistics else {}
            for channel_id, channel in summary.channels.items():
                schema = summary.schemas.get(channel.schema_id)
                try:
                    profiles = yaml.safe_load(channel.metadata.get('offered_qos_profiles', ''))
                except yaml.YAMLError:
                    profiles = None
                previous = topics.get(channel.topic)
                count = counts.get(channel_id, 0) + (previous.message_count if previous else 0)
                topics[channel.topic] = TopicInfo(
                    name=channel.topic,
                    msgtype=schema.name if schema is not None else '',
                    offered_qos=tuple(profiles) if isinstance(profiles, list) else (),
                    message_count=count,
                )
    return topics


def iter_messages(path: str | os.PathLike, topics=None):
    """(topic, log time ns, CDR bytes) of a recording in log-time order (file by file)."""
    for file in mcap_files(path):
        with open(file, 'rb') as stream:
            reader = make_reader(stream)
            for _, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
                yield channel.topic, message.log_time, message.data


def load_run(path: str | os.PathLike) -> LoadedRun:
    """Read a recording (bag directory or .mcap): the run, its integrity and metadata.

    Raises
    ------
    RecordingError
        On a missing or unreadable file, no scenario record, missing topics, or messages that
        do not fit the scenario (number of masses, of controller coefficients).
    """
    return reconstruct(read_raw(path, topics=RUN_TOPICS + (CLOCK,)))


def read_run(path: str | os.PathLike) -> SimulationResult:
    """The run recorded at ``path`` (see :func:`load_run`, which also reports gaps)."""
    return load_run(path).result


__all__ = [
    'LoadedRun',
    'TopicInfo',
    'iter_messages',
    'recording_topics',
    'RawRecording',
    'RawTopic',
    'load_run',
    'mcap_files',
    'read_raw',
    'read_run',
    'reconstruct',
]
