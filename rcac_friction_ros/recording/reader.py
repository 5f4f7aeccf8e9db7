"""Open a recording: its MCAP file(s), their messages and metadata records, undecoded.

A recording is a bag directory (its ``metadata.yaml`` lists the files, else its ``*.mcap``)
or one MCAP file. Every file is read with :mod:`.mcap_file`: a finished file whole, an
unfinished one (a recorder killed) up to where it is intact, a damaged one not at all
(:class:`RecordingError`, one line naming the file and what is wrong).
:func:`~.reconstruct.load_run` rebuilds the run from it; :func:`scan_recording`,
:func:`recording_topics` and :func:`iter_messages` serve the player.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from . import mcap_file
from .mcap_file import McapScan
from .metadata import (
    LOG_TIME_RECORD,
    PROFILE,
    RecordingError,
    log_time_offset_ns,
    offered_qos_profiles,
)
from .writer import METADATA_FILE

MCAP_MAGIC = mcap_file.MAGIC
MAX_METADATA_YAML_BYTES = 4 * 1024 * 1024
"""Largest metadata.yaml read (bytes); rosbag2 writes a few kB per file and topic."""


def _one_line(text: str) -> str:
    return ' '.join(str(text).split())


@dataclass
class RawTopic:
    """The messages of one topic, in file order."""

    name: str
    msgtype: str
    data: list[bytes] = field(default_factory=list)
    log_times_ns: list[int] = field(default_factory=list)


@dataclass
class RawRecording:
    """A recording's topics, message bytes and metadata records, undecoded; ``scans`` says
    how each file was found (complete, unfinished, summary damaged)."""

    files: list[Path]
    topics: dict[str, RawTopic]
    metadata: dict[str, dict[str, str]]
    scans: list[McapScan] = field(default_factory=list)

    @property
    def source(self) -> str:
        return str(self.files[0]) if len(self.files) == 1 else str(self.files[0].parent)

    @property
    def cut_short(self) -> list[Path]:
        """The files that are not complete (read as far as they are intact)."""
        return [item.path for item in self.scans if item.state != mcap_file.COMPLETE]


# ------------------------------------------------------------------------------ files


def _listed_files(metadata_path: Path) -> list[str]:
    """The ``relative_file_paths`` of a rosbag2 metadata.yaml; RecordingError (one line) if
    it is not readable rosbag2 metadata."""
    where = f'{metadata_path}: not rosbag2 metadata'
    try:
        size = metadata_path.stat().st_size
        if size > MAX_METADATA_YAML_BYTES:
            raise RecordingError(f'{where}: {size} bytes, allowed {MAX_METADATA_YAML_BYTES}')
        text = metadata_path.read_bytes().decode('utf-8')
        document = yaml.safe_load(text)
    except OSError as error:
        raise RecordingError(f'{where}: cannot read: {error.strerror}') from error
    except UnicodeDecodeError as error:
        raise RecordingError(f'{where}: not UTF-8 text (byte {error.start})') from error
    except yaml.YAMLError as error:
        raise RecordingError(f'{where}: YAML error: {_one_line(error)}') from error
    except RecursionError:
        raise RecordingError(f'{where}: nested too deeply') from None
    except (ValueError, TypeError, OverflowError) as error:  # e.g. a date 2001-13-45
        raise RecordingError(f'{where}: a value YAML cannot construct: {error}') from error
    info = document.get('rosbag2_bagfile_information') if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise RecordingError(f'{where}: no rosbag2_bagfile_information mapping')
    names = info.get('relative_file_paths')
    if not isinstance(names, list) or not names:
        raise RecordingError(f'{where}: relative_file_paths is not a non-empty list')
    bad = [name for name in names if not isinstance(name, str) or not Path(name).name]
    if bad:
        raise RecordingError(
            f'{where}: relative_file_paths holds {len(bad)} entries that are not file names'
        )
    return names


RUN_DIRECTORY_BAG = 'recording'
"""Where ``scripts/run_experiment.sh`` puts the bag inside the run directory it writes."""


def locate_recording(path: str | os.PathLike) -> tuple[Path, str]:
    """(the recording to read, a one-line note or '') for ``path``: a bag directory or an
    .mcap file as it is; a run directory of ``scripts/run_experiment.sh`` (no metadata.yaml or
    .mcap file of its own, a ``recording/`` bag inside) gives that bag, and the note says so."""
    path = Path(path)
    inner = path / RUN_DIRECTORY_BAG
    if (
        path.is_dir()
        and inner.is_dir()
        and not (path / METADATA_FILE).exists()
        and not any(file.is_file() for file in path.glob('*.mcap'))
    ):
        return inner, f'{path}: a run directory: reading its bag {inner}'
    return path, ''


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
            # only the base names: a listed path never leads out of the bag directory
            files = [path / Path(name).name for name in _listed_files(metadata_path)]
            missing = [str(file) for file in files if not file.is_file()]
            if missing:
                raise RecordingError(
                    f'{path}: files listed in metadata.yaml are missing: {", ".join(missing)}'
                )
        else:
            files = sorted(file for file in path.glob('*.mcap') if file.is_file())
        if not files:
            raise RecordingError(
                f'{path}: a directory without metadata.yaml or .mcap files (allowed a bag '
                f'directory, an .mcap file, or a run directory with a {RUN_DIRECTORY_BAG}/ bag)'
            )
    else:
        files = [path]
    for file in files:
        try:
            with open(file, 'rb') as stream:
                magic = stream.read(len(MCAP_MAGIC))
        except OSError as error:
            raise RecordingError(f'{file}: cannot read: {error.strerror}') from error
        if magic != MCAP_MAGIC:
            raise RecordingError(f'{file}: not an MCAP file')
    return files


def _check_profile(scan_result: McapScan) -> None:
    if scan_result.profile != PROFILE:
        raise RecordingError(
            f'{scan_result.path}: MCAP profile {scan_result.profile!r} is invalid: '
            f'allowed {PROFILE}'
        )


def read_raw(path: str | os.PathLike, topics=None) -> RawRecording:
    """All messages (of ``topics``, default all) and metadata records of a recording.

    A file cut short (a killed recorder) is read as far as it is intact; ``scans`` tells.

    Raises
    ------
    RecordingError
        If a file is missing, not an MCAP file of profile 'ros2', or damaged.
    """
    files = mcap_files(path)
    wanted = None if topics is None else set(topics)
    raw = RawRecording(files, {}, {})
    raw_topics = raw.topics
    schema_of: dict[str, int] = {}  # topic -> schema id of its channel (types after the scan)

    def on_message(channel, log_time_ns, _publish_ns, _sequence, data) -> None:
        if wanted is not None and channel.topic not in wanted:
            return
        topic = raw_topics.get(channel.topic)
        if topic is None:
            topic = raw_topics[channel.topic] = RawTopic(channel.topic, '')
            schema_of[channel.topic] = channel.schema_id
        topic.data.append(data)
        topic.log_times_ns.append(log_time_ns)

    for file in files:
        scan_result = mcap_file.scan(file, on_message)
        _check_profile(scan_result)
        for name, schema_id in schema_of.items():
            schema = scan_result.schemas.get(schema_id)
            if not raw_topics[name].msgtype and schema is not None:
                raw_topics[name].msgtype = schema.name
        for name, record in scan_result.metadata:
            raw.metadata[name] = record
        raw.scans.append(scan_result)
    return raw


# ------------------------------------------------------------------------------- replay


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic as a player needs it."""

    name: str
    msgtype: str
    offered_qos: tuple[dict, ...]
    message_count: int


def scan_recording(path: str | os.PathLike) -> list[McapScan]:
    """Every file of a recording checked and indexed (no message kept): the player's first
    pass. Raises RecordingError as :func:`read_raw`."""
    scans = []
    for file in mcap_files(path):
        scan_result = mcap_file.scan(file)
        _check_profile(scan_result)
        scans.append(scan_result)
    return scans


def recording_topics(scans: list[McapScan]) -> dict[str, TopicInfo]:
    """The topics of scanned files: type, offered QoS profiles (rosbag2 YAML) and counts."""
    topics: dict[str, TopicInfo] = {}
    for scan_result in scans:
        for channel_id, channel in scan_result.channels.items():
            schema = scan_result.schemas.get(channel.schema_id)
            previous = topics.get(channel.topic)
            count = scan_result.channel_messages.get(channel_id, 0)
            topics[channel.topic] = TopicInfo(
                name=channel.topic,
                msgtype=schema.name if schema is not None else '',
                offered_qos=offered_qos_profiles(channel.metadata),
                message_count=count + (previous.message_count if previous else 0),
            )
    return topics


def scanned_log_time_offset_ns(scans: list[McapScan]) -> int:
    """The log-time offset of scanned files (their first ``log_time`` record; 0 without one):
    a log time minus it is the receive time on the recorder's clock (lockstep: k h)."""
    for scan_result in scans:
        records = dict(scan_result.metadata)
        if LOG_TIME_RECORD in records:
            return log_time_offset_ns(records)
    return 0


def iter_messages(scans: list[McapScan], topics=None):
    """(topic, log time ns, CDR bytes) of scanned files in log-time order (file by file)."""
    wanted = None if topics is None else set(topics)
    for scan_result in scans:
        for channel, log_time_ns, data in mcap_file.iter_in_log_time_order(scan_result, wanted):
            yield channel.topic, log_time_ns, data


__all__ = [
    'MCAP_MAGIC',
    'RawRecording',
    'RawTopic',
    'TopicInfo',
    'RUN_DIRECTORY_BAG',
    'iter_messages',
    'locate_recording',
    'mcap_files',
    'read_raw',
    'recording_topics',
    'scan_recording',
    'scanned_log_time_offset_ns',
]
