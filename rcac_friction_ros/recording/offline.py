"""Write an offline :class:`~rcac_friction_ros.core.engine.SimulationResult` as a recording.

The messages are those the ROS nodes publish with their default parameters
(docs/ros_interface.md; frame ids ``world``), stamped k h with log and publish time t0 + k h, t0
the wall clock when the file is written (a lockstep recorder writes t0 + k h too, t0 at its
first message: the ``log_time`` record), so a recording of a live run and the recording of its
offline twin read back alike and open at their date on a timeline. Messages are CDR built
from the codec's templates (:mod:`rcac_friction_ros.interface.cdr`) with the values patched in
(:func:`~rcac_friction_ros.interface.cdr.encode_columns`), ROS-free and fast: the bytes a
subscriber receives from the nodes, up to padding.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from ..core.engine import SimulationResult
from ..core.loop import sample_period_ns, split_ns
from ..interface import cdr
from ..interface.cdr import encode_columns
from ..interface.layouts import WORLD_FRAME, mass_names
from ..interface.topics import (
    ADAPTATION,
    CLOCK,
    DEFAULT_TOPICS,
    FORCE,
    GROUND_TRUTH,
    MEASUREMENT,
    REFERENCE,
)
from .metadata import (
    ARRAY_FIELDS_RECORD,
    INFO_RECORD,
    RESULT_RECORD,
    SCENARIO_RECORD,
    array_fields_record,
    info_record,
    scenario_record,
)
from .writer import BagSummary, RunWriter


def _templates(n_masses: int, record_labels: tuple[str, ...]) -> dict[str, cdr.MessageLayout]:
    """One zero-valued message per topic with the run's names and array lengths, as the nodes
    publish it (default frame ids)."""
    names = mass_names(n_masses)
    frame = WORLD_FRAME
    return {
        CLOCK: cdr.message_template(cdr.CLOCK_MSGTYPE),
        REFERENCE: cdr.message_template(cdr.POINT_STAMPED_MSGTYPE, frame_id=frame),
        MEASUREMENT: cdr.message_template(
            cdr.JOINT_STATE_MSGTYPE, frame_id=frame, name=names, position=n_masses
        ),
        GROUND_TRUTH: cdr.message_template(
            cdr.JOINT_STATE_MSGTYPE,
            frame_id=frame,
            name=names,
            position=n_masses,
            velocity=n_masses,
            effort=n_masses,
        ),
        FORCE: cdr.message_template(cdr.WRENCH_STAMPED_MSGTYPE, frame_id=frame),
        ADAPTATION: cdr.adaptation_template(record_labels),
    }


def _stamp_columns(stamps_ns: np.ndarray, prefix: str = 'stamp') -> dict[str, np.ndarray]:
    sec, nanosec = split_ns(stamps_ns)
    return {f'{prefix}_sec': sec.astype(np.int32), f'{prefix}_nanosec': nanosec.astype(np.uint32)}


def result_messages(result: SimulationResult) -> dict[str, tuple[np.ndarray, list[bytes]]]:
    """topic -> (sample index k of each message, CDR messages) for ``result``."""
    scenario = result.scenario
    h_ns = sample_period_ns(scenario.plant.sample_period_s)
    n, n_masses = result.positions_m.shape
    templates = _templates(n_masses, result.record_labels)
    k = np.arange(n, dtype=np.int64)
    stamps = _stamp_columns(k * h_ns)
    messages = {
        CLOCK: encode_columns(templates[CLOCK], _stamp_columns(k * h_ns, 'clock')),
        REFERENCE: encode_columns(
            templates[REFERENCE],
            {**stamps, 'point': np.column_stack([result.command_m, np.zeros((n, 2))])},
        ),
        MEASUREMENT: encode_columns(
            templates[MEASUREMENT],
            {**stamps, 'position': result.measured_positions_m},
        ),
        GROUND_TRUTH: encode_columns(
            templates[GROUND_TRUTH],
            {
                **stamps,
                'position': result.positions_m,
                'velocity': result.velocities_mps,
                'effort': result.friction_n,
            },
        ),
        FORCE: encode_columns(
            templates[FORCE],
            {**stamps, 'force': np.column_stack([result.control_n, np.zeros((n, 2))])},
        ),
    }
    samples = {topic: k for topic in messages}
    # adaptation: the recorded rows [k, record], then the final record at the last sample
    # unless the last row is already there (what the controller node publishes)
    record_k = np.rint(result.record_times_s / scenario.plant.sample_period_s).astype(np.int64)
    rows = np.column_stack([record_k.astype(np.float64), result.record])
    if n and (record_k.size == 0 or record_k[-1] != n - 1):
        final = np.concatenate([[float(n - 1)], result.final_record])
        rows = np.vstack([rows, final]) if rows.size else final[np.newaxis, :]
        record_k = np.append(record_k, n - 1)
    messages[ADAPTATION] = encode_columns(templates[ADAPTATION], {'data': rows})
    samples[ADAPTATION] = record_k
    return {topic: (samples[topic], messages[topic]) for topic in messages}


def write_result_to_mcap(
    result: SimulationResult, path: str | os.PathLike, *, compression: str = 'zstd'
) -> BagSummary:
    """Write ``result`` as a recording: a bag directory, or a bare MCAP file if ``path`` ends
    in ``.mcap``. Log and publish times are t0 + k h (t0: the wall clock now, in the
    ``log_time`` record), header stamps k h; the metadata records carry the scenario, the
    adaptation's field names and the run's ``held_samples`` / ``stopped_early``."""
    per_topic = result_messages(result)
    specs = {spec.name: spec for spec in DEFAULT_TOPICS}
    h_ns = sample_period_ns(result.scenario.plant.sample_period_s)
    order = (CLOCK, REFERENCE, MEASUREMENT, GROUND_TRUTH, FORCE, ADAPTATION)
    start_ns = time.time_ns()
    writer = RunWriter(
        path,
        compression=compression,
        custom_data={'rcac_friction_ros.scenario': result.scenario.name},
        log_time_offset=start_ns,
        log_time_origin='the wall clock (ns since the epoch) when the offline run was written',
    )
    with writer:
        writer.add_metadata(
            INFO_RECORD,
            info_record(
                result.scenario,
                writer='rcac_friction_ros.recording.write_result_to_mcap',
                clock='offline',
                start_time_ns=start_ns,
            ),
        )
        writer.add_metadata(SCENARIO_RECORD, scenario_record(result.scenario))
        writer.add_metadata(ARRAY_FIELDS_RECORD, array_fields_record(result.record_labels, order))
        writer.add_metadata(
            RESULT_RECORD,
            {
                'held_samples': json.dumps(int(result.held_samples)),
                'stopped_early': result.stopped_early,
            },
        )
        for topic in order:
            writer.add_topic(specs[topic])
        # interleave by sample, in the order the nodes publish within one sample
        next_index = dict.fromkeys(order, 0)
        n = result.times_s.size
        for k in range(n):
            stamp = k * h_ns
            for topic in order:
                samples, messages = per_topic[topic]
                index = next_index[topic]
                while index < len(messages) and samples[index] == k:
                    writer.write(topic, messages[index], stamp, sequence=index + 1)
                    index += 1
                next_index[topic] = index
    return writer.finish()


__all__ = ['result_messages', 'write_result_to_mcap']
