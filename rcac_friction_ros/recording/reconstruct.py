"""Rebuild a run (:class:`~rcac_friction_ros.core.engine.SimulationResult`) from a recording.

Histories are rebuilt from the messages' header stamps, never from log times (rosbag2 writes
wall-clock receive times even under sim time): sample k = stamp / h, h from the scenario in the
file's ``scenario`` record. Every size comes from the scenario, never from a stamp: a message
stands for sample k only with a stamp exactly k h and 0 <= k < n_samples (the scenario's), so
a far-future stamp is a dropped message, not a request for memory. Messages that do not fit
are dropped and counted per topic and reason (:mod:`.screen`). The run has the samples
0 .. the last valid k of /plant/measurement. Per sample k:

- command r(k): /command/reference ``point.x``
- positions q(k): /plant/measurement ``position``; for a scenario whose sensor is not ideal
  (``plant.measurement_noise_m`` or ``plant.quantization_m``, core/sensor.py; at any sample
  of the run, its events' sensors too) the true ones of
  /plant/ground_truth ``position`` (the measurement is then what the controller saw:
  ``SimulationResult.measured_positions_m`` gives it again)
- velocities, friction Ff(k): /plant/ground_truth ``velocity``, ``effort``
- control u(k): /controller/force ``wrench.force.x``
- z(k) = r(k) - q_performance(k) of the true positions, as the engine computes it

controller record: /controller/adaptation, data = [k, record] (RCAC: trace P, theta_1 ..
theta_3nc; interface/layouts.py ``adaptation_fields``), read by position whatever its
``layout.dim`` says (recordings before the one-dimension layout read alike); the history
keeps the messages on the engine's record grid (k a multiple of round(theta_record_period_s /
h); all messages if none is), the final
record is that of the message with the largest k. A sample without a message is NaN and
reported; of duplicates the first is kept. Fault events (/rcac/events) are counted.

events: a recording with /rcac/changes has the events its nodes applied (scheduled and live,
recording/changes.py) as ``result.scenario.events``; one without keeps the scenario's own.

timing (a realtime run): the last valid /plant/timing message (the most samples), its fields
by the names of the ``array_fields`` record, else interface/layouts.py ``TIMING_FIELDS`` (a
recording from before ``first_missing_sample`` / ``first_late_sample`` has the first seven).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..core.config import Scenario
from ..core.engine import SimulationResult
from ..core.events import plant_segments
from ..core.loop import record_every, sample_period_ns
from ..core.sensor import is_ideal
from ..interface.cdr import (
    CLOCK_MSGTYPE,
    FLOAT64_MULTI_ARRAY_MSGTYPE,
    JOINT_STATE_MSGTYPE,
    POINT_STAMPED_MSGTYPE,
    WRENCH_STAMPED_MSGTYPE,
)
from ..interface.changes import AppliedChange
from ..interface.layouts import (
    TIMING_FIELDS,
    TIMING_FIELDS_BEFORE_FIRST_SAMPLES,
    adaptation_fields,
    adaptation_size,
    describe_fields,
)
from ..interface.topics import (
    ADAPTATION,
    CHANGES,
    CLOCK,
    EVENTS,
    FORCE,
    GROUND_TRUTH,
    MEASUREMENT,
    REFERENCE,
    RUN_TOPICS,
    TIMING,
)
from .changes import read_changes, with_applied_events
from .fault_events import EventSummary, summarise_events
from .integrity import TopicIntegrity, topic_integrity
from .mcap_file import COMPLETE, McapScan
from .metadata import (
    ARRAY_FIELDS_RECORD,
    INFO_RECORD,
    RECOVERY_RECORD,
    RESULT_RECORD,
    SCENARIO_RECORD,
    SUMMARY_RECORD,
    RecordingError,
    scenario_from_record,
)
from .reader import RawRecording, RawTopic, read_raw
from .screen import Screened, decode_valid, screen_indexed, screen_stamped

EXPECTED_TYPES = {
    CLOCK: CLOCK_MSGTYPE,
    REFERENCE: POINT_STAMPED_MSGTYPE,
    MEASUREMENT: JOINT_STATE_MSGTYPE,
    GROUND_TRUTH: JOINT_STATE_MSGTYPE,
    FORCE: WRENCH_STAMPED_MSGTYPE,
    ADAPTATION: FLOAT64_MULTI_ARRAY_MSGTYPE,
}
EVENTS_MSGTYPE = 'std_msgs/msg/String'


@dataclass
class LoadedRun:
    """A recording read back: the run, how complete each topic is, and the file's metadata.

    Attributes
    ----------
    result : the reconstructed run.
    integrity : per per-sample topic, gaps and drops against the samples 0 .. n - 1 of
        /plant/measurement.
    dropped : per screened topic (the per-sample ones and /controller/adaptation), the
        messages dropped by reason.
    info : the ``rcac_friction_ros`` metadata record (package version, start time, ...).
    recorder_summary : the recorder's own counts (``recording_summary`` record), if any.
    events : the fault events on /rcac/events.
    recovery : the ``recovery`` record of a bag rcac-recover wrote, if any.
    scans : how each file was found (complete, unfinished, summary damaged).
    timing : a realtime run's last /plant/timing values by field name (``late_forces``,
        ``missing_forces``, ``first_missing_sample``, ...); None without the topic.
    changes : what the nodes applied or refused (/rcac/changes), in file order; None
        without the topic (the scenario's own events then stand).
    """

    result: SimulationResult
    integrity: dict[str, TopicIntegrity]
    info: dict[str, str]
    recorder_summary: dict | None
    messages_per_topic: dict[str, int]
    dropped: dict[str, dict[str, int]] = field(default_factory=dict)
    events: EventSummary = field(default_factory=EventSummary)
    recovery: dict[str, str] | None = None
    scans: list[McapScan] = field(default_factory=list)
    timing: dict[str, float] | None = None
    changes: tuple[AppliedChange, ...] | None = None

    @property
    def cut_short(self) -> list[Path]:
        """The files that are not complete (read as far as they are intact)."""
        return [item.path for item in self.scans if item.state != COMPLETE]

    @property
    def dropped_total(self) -> int:
        return sum(sum(reasons.values()) for reasons in self.dropped.values())

    @property
    def complete(self) -> bool:
        return not self.cut_short and all(item.complete for item in self.integrity.values())

    def problems(self) -> list[str]:
        """One line per problem: files not complete, topics with missing samples, and the
        dropped messages (one line for all topics)."""
        lines = [
            f'{item.path}: {item.state.replace("_", " ")} recording ({item.problem}): read up '
            f'to byte {item.data_end_offset} of {item.size_bytes}; `rcac-recover '
            f'{_bag_of(item.path)}` writes a complete bag'
            for item in self.scans
            if item.state != COMPLETE
        ]
        lines += [item.missing_line() for item in self.integrity.values() if item.missing]
        return lines + ([self.drops_line()] if self.dropped_total else [])

    def report(self) -> dict:
        """The recording's side of an analysis, JSON-serialisable: files, samples, per-topic
        integrity and drops, fault events, and the recovery record if any."""
        return {
            'files': [
                {
                    'path': str(item.path),
                    'state': item.state,
                    'problem': item.problem,
                    'read_bytes': item.data_end_offset,
                    'size_bytes': item.size_bytes,
                }
                for item in self.scans
            ],
            'samples': int(self.result.times_s.size),
            'complete': self.complete,
            'integrity': {topic: item.as_dict() for topic, item in self.integrity.items()},
            'dropped': self.dropped,
            'dropped_total': self.dropped_total,
            'events': self.events.as_dict(),
            'recovery': self.recovery,
            'timing': self.timing,
            'changes': None
            if self.changes is None
            else [json.loads(change.to_json()) for change in self.changes],
        }

    def drops_line(self) -> str:
        """One line: the messages dropped, per topic and reason ('' when none)."""
        parts = []
        for topic, reasons in self.dropped.items():
            if reasons:
                detail = ', '.join(f'{reason} {count}' for reason, count in reasons.items())
                parts.append(f'{topic} ({detail})')
        if not parts:
            return ''
        return f'dropped {self.dropped_total} bad message(s): ' + '; '.join(parts)


def _bag_of(path: Path) -> Path:
    """The bag directory of a file in one (it has metadata.yaml or is named after it)."""
    parent = path.parent
    if (parent / 'metadata.yaml').is_file() or path.name == f'{parent.name}_0.mcap':
        return parent
    return path


def _scenario(raw: RawRecording) -> Scenario:
    record = raw.metadata.get(SCENARIO_RECORD)
    if not record:
        raise RecordingError(
            f'{raw.source}: no scenario metadata record: not a run recorded by rcac_friction_ros '
            '(start mcap_recorder with the scenario parameters)'
        )
    return scenario_from_record(record, raw.source)


def _check_topics(raw: RawRecording) -> None:
    missing = [topic for topic in RUN_TOPICS if not raw.topics.get(topic, RawTopic('', '')).data]
    if missing:
        raise RecordingError(f'{raw.source}: topics missing or empty: {", ".join(missing)}')
    for topic, msgtype in EXPECTED_TYPES.items():
        if topic in raw.topics and raw.topics[topic].msgtype != msgtype:
            raise RecordingError(
                f'{raw.source}: {topic} has type {raw.topics[topic].msgtype!r}: allowed {msgtype}'
            )


def _column(screened: Screened, name: str, n: int) -> np.ndarray:
    """The values of field ``name`` per sample 0 .. n - 1 (NaN where no message)."""
    values = screened.columns[name]
    inside = screened.samples < n
    out = np.full((n,) + values.shape[1:], np.nan)
    out[screened.samples[inside]] = values[inside]
    return out


def _json_or_text(value: str):
    try:
        return json.loads(value)
    except (ValueError, RecursionError):
        return value


def labels_of(scenario: Scenario) -> tuple[str, ...]:
    """The record labels of the scenario's controller (what /controller/adaptation holds)."""
    return scenario.controller.record_labels()


def _adaptation(raw: RawRecording, scenario: Scenario, n: int) -> tuple[tuple, Screened]:
    """((record_times_s, record, final_record), screening) of /controller/adaptation."""
    labels = labels_of(scenario)
    size = adaptation_size(labels)
    screened = screen_indexed(
        FLOAT64_MULTI_ARRAY_MSGTYPE, raw.topics[ADAPTATION].data, size, scenario.n_samples
    )
    if screened.samples.size == 0:
        parts = describe_fields(adaptation_fields(labels))
        raise RecordingError(
            f'{raw.source}: {ADAPTATION}: no valid message ({_reasons(screened)}; allowed '
            f'{size} finite values [{parts}] of the {scenario.controller.controller_type} '
            'controller)'
        )
    k, data = screened.samples, screened.columns['data']
    final_record = data[int(np.argmax(k)), 1:].copy()
    every = record_every(scenario)
    on_grid = (k % every == 0) & (k < n)
    keep = on_grid if np.any(on_grid) else (k < n)
    order = np.argsort(k[keep], kind='stable')
    samples, rows = k[keep][order], data[keep][order]
    h = scenario.plant.sample_period_s
    return (samples * h, rows[:, 1:].copy(), final_record), screened


def _timing_names(raw: RawRecording) -> list[tuple[str, ...]]:
    """The field lists a /plant/timing message may have: the recording's own (its
    ``array_fields`` record), else today's and the one before the first_* samples."""
    recorded = raw.metadata.get(ARRAY_FIELDS_RECORD, {}).get(TIMING)
    names = _json_or_text(recorded) if recorded else None
    if isinstance(names, list) and names and all(isinstance(n, str) for n in names):
        return [tuple(names)]
    return [TIMING_FIELDS, TIMING_FIELDS[:TIMING_FIELDS_BEFORE_FIRST_SAMPLES]]


def _timing(raw: RawRecording) -> dict[str, float] | None:
    """The last /plant/timing values (of the message with the most samples) by field name;
    None without valid messages."""
    topic = raw.topics.get(TIMING)
    if topic is None or topic.msgtype != FLOAT64_MULTI_ARRAY_MSGTYPE or not topic.data:
        return None
    for names in _timing_names(raw):
        _, columns, _ = decode_valid(FLOAT64_MULTI_ARRAY_MSGTYPE, topic.data, {'data': len(names)})
        data = columns.get('data')
        if data is None or not data.size:
            continue
        data = data[np.isfinite(data).all(axis=1)]
        if data.size:
            index = names.index('samples') if 'samples' in names else -1
            last = data[int(np.argmax(data[:, index]))]
            return {name: float(value) for name, value in zip(names, last, strict=True)}
    return None


def _reasons(screened: Screened) -> str:
    found = ', '.join(f'{reason} {count}' for reason, count in screened.dropped.items() if count)
    return f'{screened.messages} messages' + (f', dropped: {found}' if found else '')


def _changes(raw: RawRecording) -> tuple[AppliedChange, ...] | None:
    """The changes on /rcac/changes, None without the topic (or of another type)."""
    topic = raw.topics.get(CHANGES)
    if topic is None or topic.msgtype != EVENTS_MSGTYPE:
        return None
    return read_changes(topic.data)[0]


def reconstruct(raw: RawRecording) -> LoadedRun:
    """The run in ``raw`` (see the module docstring)."""
    _check_topics(raw)
    scenario = _scenario(raw)
    changes = _changes(raw)
    if changes is not None:
        scenario = with_applied_events(scenario, changes, str(raw.source))
    h_ns = sample_period_ns(scenario.plant.sample_period_s)
    n_samples = scenario.n_samples
    n_masses = scenario.plant.n_masses
    fields = {
        MEASUREMENT: (JOINT_STATE_MSGTYPE, {'position': n_masses}),
        GROUND_TRUTH: (
            JOINT_STATE_MSGTYPE,
            {'position': n_masses, 'velocity': n_masses, 'effort': n_masses},
        ),
        REFERENCE: (POINT_STAMPED_MSGTYPE, {'point': 3}),
        FORCE: (WRENCH_STAMPED_MSGTYPE, {'force': 3}),
    }
    if CLOCK in raw.topics and raw.topics[CLOCK].data:
        fields[CLOCK] = (CLOCK_MSGTYPE, {})
    screened = {
        topic: screen_stamped(msgtype, raw.topics[topic].data, counts, h_ns, n_samples)
        for topic, (msgtype, counts) in fields.items()
    }
    measurement = screened[MEASUREMENT]
    if measurement.samples.size == 0:
        raise RecordingError(
            f'{raw.source}: {MEASUREMENT}: no valid message ({_reasons(measurement)}; allowed '
            f'{n_masses} finite position(s) stamped k h, 0 <= k < {n_samples})'
        )
    n = int(measurement.samples.max()) + 1
    integrity = {
        topic: topic_integrity(topic, item.messages, item.samples, n_samples, n, item.dropped)
        for topic, item in screened.items()
    }
    (record_times_s, record, final_record), adaptation = _adaptation(raw, scenario, n)
    dropped = {
        topic: {reason: count for reason, count in item.dropped.items() if count}
        for topic, item in (*screened.items(), (ADAPTATION, adaptation))
    }
    command = _column(screened[REFERENCE], 'point', n)[:, 0]
    # the true positions: the measurement's for an ideal sensor (the same numbers, and the
    # topic is never batched), else the ground truth's
    ideal = all(is_ideal(plant.sensor) for _, _, plant in plant_segments(scenario, n))
    truth = measurement if ideal else screened[GROUND_TRUTH]
    positions = _column(truth, 'position', n)
    result_record = raw.metadata.get(RESULT_RECORD, {})
    held = _json_or_text(result_record.get('held_samples', '0'))
    result = SimulationResult(
        scenario=scenario,
        times_s=np.arange(n) * scenario.plant.sample_period_s,
        command_m=command,
        positions_m=positions,
        velocities_mps=_column(screened[GROUND_TRUTH], 'velocity', n),
        friction_n=_column(screened[GROUND_TRUTH], 'effort', n),
        control_n=_column(screened[FORCE], 'force', n)[:, 0],
        performance_m=command - positions[:, scenario.plant.performance_index],
        record_times_s=record_times_s,
        record=record,
        final_record=final_record,
        record_labels=labels_of(scenario),
        held_samples=held if isinstance(held, int) and not isinstance(held, bool) else 0,
        stopped_early=str(result_record.get('stopped_early', '')),
    )
    summary_record = raw.metadata.get(SUMMARY_RECORD)
    recorder_summary = None
    if summary_record:
        recorder_summary = {key: _json_or_text(value) for key, value in summary_record.items()}
    events_topic = raw.topics.get(EVENTS)
    if events_topic is None:
        events = EventSummary()
    elif events_topic.msgtype != EVENTS_MSGTYPE:
        events = EventSummary(messages=len(events_topic.data), unreadable=len(events_topic.data))
    else:
        events = summarise_events(events_topic.data)
    return LoadedRun(
        result=result,
        integrity=integrity,
        info=dict(raw.metadata.get(INFO_RECORD, {})),
        recorder_summary=recorder_summary,
        messages_per_topic={name: len(topic.data) for name, topic in raw.topics.items()},
        dropped=dropped,
        events=events,
        recovery=raw.metadata.get(RECOVERY_RECORD),
        scans=list(raw.scans),
        timing=_timing(raw),
        changes=changes,
    )


def load_run(path: str | os.PathLike) -> LoadedRun:
    """Read a recording (bag directory or .mcap): the run, its integrity and metadata.

    Raises
    ------
    RecordingError
        On a missing, unreadable or damaged file, no scenario record, missing topics, no valid
        measurement or adaptation message, or topic types that are not the run's.
    """
    return reconstruct(read_raw(path, topics=RUN_TOPICS + (CLOCK, EVENTS, TIMING, CHANGES)))


def read_run(path: str | os.PathLike) -> SimulationResult:
    """The run recorded at ``path`` (see :func:`load_run`, which also reports gaps)."""
    return load_run(path).result


__all__ = ['EXPECTED_TYPES', 'LoadedRun', 'labels_of', 'load_run', 'read_run', 'reconstruct']
