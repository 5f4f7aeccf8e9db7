"""Rewrite an unfinished or damaged recording as a complete bag (``rcac-recover``).

A recorder killed by SIGKILL, a crash or a full disk leaves an MCAP file without summary,
footer or ``metadata.yaml``, perhaps with a torn last record. :func:`recover` reads every intact
record of it (:func:`~.mcap_file.scan` with ``salvage``: a chunk that fails its CRC is skipped
and counted) and writes a new bag: the same metadata records, schemas, channels and message
bytes (log and publish times, sequence numbers) in file order, chunked and indexed with a
summary, ``metadata.yaml`` beside it (with the log-time offset of the ``log_time`` record in its
``custom_data``, times copied as they are), and a ``recovery`` metadata record saying what was
read and how many messages were recovered. The input is never changed unless ``in_place`` is asked
for; then the new file is written next to it and renamed over it.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import __version__
from ..output_files import write_output
from . import mcap_file
from .mcap_file import ChannelInfo, McapScan
from .metadata import (
    INFO_RECORD,
    LOG_TIME_OFFSET_KEY,
    LOG_TIME_RECORD,
    RECOVERY_RECORD,
    ROSBAG2_RECORD,
    RecordingError,
    log_time_offset_ns,
    offered_qos_profiles,
)
from .reader import mcap_files
from .writer import METADATA_FILE, RunWriter

RECOVERED_SUFFIX = '_recovered'


@dataclass(frozen=True)
class RecoveryReport:
    """What :func:`recover` found and wrote.

    Attributes
    ----------
    source : the MCAP file read.
    output : the bag written (the input's own path when in place); None when the input was
        complete and nothing was written.
    state, problem : how the source was found (see :mod:`.mcap_file`).
    messages : messages recovered (all the intact records held).
    messages_per_topic : of those, per topic.
    read_bytes, source_bytes : where the intact part ends, and the file's size.
    skipped_chunks : chunks left out (bad CRC, size or compression).
    orphan_messages : messages whose channel record was lost (left out).
    """

    source: Path
    output: Path | None
    state: str
    problem: str
    messages: int
    messages_per_topic: dict[str, int] = field(default_factory=dict)
    read_bytes: int = 0
    source_bytes: int = 0
    skipped_chunks: int = 0
    orphan_messages: int = 0

    def describe(self) -> str:
        """One line for a person."""
        if self.output is None:
            return f'{self.source}: complete, nothing to recover'
        topics = ', '.join(f'{name} {count}' for name, count in self.messages_per_topic.items())
        lost = ''
        if self.skipped_chunks or self.orphan_messages:
            lost = (
                f'; left out {self.skipped_chunks} damaged chunk(s), '
                f'{self.orphan_messages} message(s) without a channel'
            )
        return (
            f'{self.source}: {self.state.replace("_", " ")} ({self.problem}); recovered '
            f'{self.messages} messages from {self.read_bytes} of {self.source_bytes} bytes'
            f' ({topics or "no messages"}){lost}; wrote {self.output}'
        )


def default_output(path: Path) -> Path:
    """``RUN_DIR_recovered`` beside a bag directory, ``NAME_recovered`` beside NAME.mcap."""
    name = path.stem if path.suffix == '.mcap' else path.name
    return path.with_name(name + RECOVERED_SUFFIX)


def _needs_recovery(path: Path, survey: McapScan) -> bool:
    return survey.state != mcap_file.COMPLETE or (
        path.is_dir() and not (path / METADATA_FILE).is_file()
    )


class _Copier:
    """Copies the messages of a scan into a RunWriter, registering topics as they come."""

    def __init__(self, writer: RunWriter, survey: McapScan):
        self.writer = writer
        self.survey = survey
        self.channels: dict[int, str] = {}
        self.per_topic: dict[str, int] = {}

    def register(self, channel: ChannelInfo) -> str:
        topic = channel.topic
        if not self.writer.has_topic(topic):
            schema = self.survey.schemas.get(channel.schema_id)
            self.writer.add_recorded_topic(
                topic,
                schema.name if schema is not None else '',
                schema_encoding=schema.encoding if schema is not None else '',
                schema_data=schema.data if schema is not None else b'',
                message_encoding=channel.message_encoding,
                channel_metadata=channel.metadata,
                offered_qos=list(offered_qos_profiles(channel.metadata)),
            )
            self.per_topic[topic] = 0
        self.channels[channel.id] = topic
        return topic

    def __call__(self, channel, log_time_ns, publish_time_ns, sequence, data) -> None:
        topic = self.channels.get(channel.id) or self.register(channel)
        self.writer.write(topic, data, log_time_ns, publish_time_ns, sequence)
        self.per_topic[topic] += 1


def _recovery_record(source: Path, survey: McapScan, copied: int) -> dict[str, str]:
    return {
        'recovered': 'true',
        'source': str(source),
        'source_state': survey.state,
        'problem': survey.problem,
        'messages': str(copied),
        'source_bytes': str(survey.size_bytes),
        'read_bytes': str(survey.data_end_offset),
        'skipped_chunks': str(survey.skipped_chunks),
        'orphan_messages': str(survey.orphan_messages),
        'recovered_time_ns': str(time.time_ns()),
        'tool': f'rcac-recover (rcac_friction_ros {__version__})',
    }


def _write(source: Path, survey: McapScan, target: Path, file_name: str | None) -> _Copier:
    """The recovered bag of ``source`` at ``target`` (a new directory or .mcap path)."""
    info = dict(next((record for name, record in survey.metadata if name == INFO_RECORD), {}))
    custom = {'rcac_friction_ros.version': __version__, 'rcac_friction_ros.recovered': 'true'}
    if 'scenario_name' in info:
        custom['rcac_friction_ros.scenario'] = info['scenario_name']
    records = dict(survey.metadata)
    if LOG_TIME_RECORD in records:  # the times are copied as they are, offset included
        custom[LOG_TIME_OFFSET_KEY] = str(log_time_offset_ns(records))
    writer = RunWriter(target, custom_data=custom, file_name=file_name).open()
    copier = _Copier(writer, survey)
    try:
        for name, record in survey.metadata:
            if name not in (ROSBAG2_RECORD, RECOVERY_RECORD):
                writer.add_metadata(name, record)
        copy = mcap_file.scan(source, copier, salvage=True)
        for channel in copy.channels.values():
            if channel.id not in copier.channels:
                copier.register(channel)
        writer.add_metadata(RECOVERY_RECORD, _recovery_record(source, copy, copy.messages))
    finally:
        writer.finish()
    return copier


def _replace_in_place(source: Path, bag: Path | None) -> tuple[Path, str | None]:
    """(temporary target, file name) for an in-place recovery: beside the file ``source``
    resolves to (a symlink is written through, never replaced), so the rename stays on one
    file system."""
    tag = f'{os.getpid()}_{time.monotonic_ns()}'
    resolved = Path(os.path.realpath(source))
    if bag is not None:
        return resolved.parent / f'.rcac-recover-{tag}', source.name
    return resolved.with_name(f'.{resolved.stem}.recovering-{tag}.mcap'), None


def _publish_in_place(target: Path, source: Path, bag: Path | None) -> None:
    """Rename the recovered file over the file ``source`` resolves to; a bag's new
    metadata.yaml is written by the rules of :mod:`..output_files` (through a symlink)."""
    resolved = Path(os.path.realpath(source))
    if bag is None:
        os.replace(target, resolved)
        return
    os.replace(target / source.name, resolved)
    write_output(bag / METADATA_FILE, (target / METADATA_FILE).read_bytes())
    (target / METADATA_FILE).unlink()
    os.rmdir(target)


def recover(
    path: str | os.PathLike, out: str | os.PathLike | None = None, *, in_place: bool = False
) -> RecoveryReport:
    """Rewrite the recording at ``path`` (a bag directory or an .mcap file) as a complete bag.

    ``out``: the bag directory to write (must not exist; default :func:`default_output`);
    ``in_place``: replace the input's MCAP file (and metadata.yaml) instead, through a
    temporary file renamed over it. A complete recording is left alone (``output`` None).

    Raises
    ------
    RecordingError
        If ``path`` is not a recording (no MCAP file, not MCAP, unreadable header), holds more
        than one file, or ``out`` exists.
    """
    path = Path(path)
    if in_place and out is not None:
        raise RecordingError('give --out or --in-place, not both')
    files = mcap_files(path)
    if len(files) != 1:
        raise RecordingError(f'{path}: a bag of {len(files)} MCAP files: allowed one')
    source = files[0]
    survey = mcap_file.scan(source, salvage=True)
    if not _needs_recovery(path, survey):
        return RecoveryReport(source, None, survey.state, survey.problem, survey.messages)
    bag = path if path.is_dir() else None
    if in_place:
        target, file_name = _replace_in_place(source, bag)
    else:
        target, file_name = Path(out) if out is not None else default_output(path), None
        if os.path.lexists(target):  # a dangling symlink too: never replaced
            raise RecordingError(f'{target} exists already: give another --out')
    try:
        copier = _write(source, survey, target, file_name)
        if in_place:
            _publish_in_place(target, source, bag)
            target = path
    except BaseException:
        if in_place and target.is_dir():
            shutil.rmtree(target, ignore_errors=True)
        elif in_place:
            target.unlink(missing_ok=True)
        raise
    return RecoveryReport(
        source=source,
        output=target,
        state=survey.state,
        problem=survey.problem,
        messages=sum(copier.per_topic.values()),
        messages_per_topic=dict(copier.per_topic),
        read_bytes=survey.data_end_offset,
        source_bytes=survey.size_bytes,
        skipped_chunks=survey.skipped_chunks,
        orphan_messages=survey.orphan_messages,
    )


__all__ = ['RECOVERED_SUFFIX', 'RecoveryReport', 'default_output', 'recover']
