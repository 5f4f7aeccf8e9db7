"""``rcac-analyze --compare-offline`` of a realtime recording: late and missing forces, the
first of each, and how far the run is from the offline one with the same computation delay.

The realtime run here is ROS-free: the plant's realtime protocol (interface/protocol.py) and
the core's plant and controller objects, with the wall clock simulated (each force arrives a
set time after its measurement), written as a recording with a /plant/timing message as the
plant node publishes it. What the protocol applies is what the node applies, so the run's
numbers are those a ROS run with the same arrival times would record.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rcac_friction_ros.cli.analyze import main as analyze_main
from rcac_friction_ros.core.commands import command_sample
from rcac_friction_ros.core.engine import build_controller, simulate
from rcac_friction_ros.core.loop import LoopConfig, sample_period_ns
from rcac_friction_ros.core.plant import Plant
from rcac_friction_ros.interface.cdr import (
    FLOAT64_MULTI_ARRAY_MSGTYPE,
    encode_columns,
    message_template,
)
from rcac_friction_ros.interface.layouts import (
    FIELD_DIMENSION,
    TIMING_FIELDS,
    TIMING_FIELDS_BEFORE_FIRST_SAMPLES,
)
from rcac_friction_ros.interface.protocol import RealtimePlant
from rcac_friction_ros.interface.topics import DEFAULT_TOPICS, TIMING
from rcac_friction_ros.recording import RunWriter, load_run
from rcac_friction_ros.recording.metadata import (
    ARRAY_FIELDS_RECORD,
    SCENARIO_RECORD,
    array_fields_record,
    scenario_record,
)
from rcac_friction_ros.recording.offline import result_messages
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

pytestmark = pytest.mark.numerical

FAST_S = 0.0004  # the controller's answer 0.4 periods after its measurement
SLOW_S = 0.0035  # one answer 3.5 periods late: missing at its step, then late
SAMPLES = 300


def _scenario(delay: int):
    scenario = load_scenario(resolve_scenario('example_5_1'))
    return dataclasses.replace(scenario, loop=LoopConfig(delay)).with_duration(SAMPLES * 1e-3)


def _realtime_run(scenario, slow_sample: int | None):
    """The run a realtime plant makes when force(k) arrives FAST_S after measurement(k)
    (SLOW_S for ``slow_sample``), every deadline on time; (result, protocol counts)."""
    h = scenario.plant.sample_period_s
    period_ns = sample_period_ns(h)
    plant, controller = Plant(scenario.plant), build_controller(scenario)
    coefficients = scenario.command.coefficients()
    delay = scenario.loop.actuation_delay_samples
    protocol = RealtimePlant(SAMPLES, period_ns, 0.0005, actuation_delay=delay)
    n, n_masses = SAMPLES, scenario.plant.n_masses
    control = np.zeros(n)
    positions, velocities, friction = (np.zeros((n, n_masses)) for _ in range(3))
    in_flight = []  # (arrival s, k, u(k))
    protocol.start(now_s=0.0)
    for k in range(n):
        positions[k], velocities[k] = plant.positions_m, plant.velocities_mps
        friction[k] = plant.friction_forces_n
        command = command_sample(coefficients, k, h)
        control[k] = controller.step(command - plant.positions_m[0], command)
        latency_s = SLOW_S if k == slow_sample else FAST_S
        in_flight.append((k * h + latency_s, k, control[k]))
        in_flight.sort()
        deadline_s = (k + 1) * h
        while in_flight and in_flight[0][0] <= deadline_s:
            arrival_s, sample, force_n = in_flight.pop(0)
            protocol.on_force(sample * period_ns, force_n, arrival_s)
        plant.step(protocol.on_tick(deadline_s).force_n)
        if not protocol.finished:
            protocol.published(k + 1, deadline_s)
    offline = simulate(scenario)
    command = offline.command_m
    result = dataclasses.replace(
        offline,
        control_n=control,
        positions_m=positions,
        velocities_mps=velocities,
        friction_n=friction,
        performance_m=command - positions[:, 0],
    )
    return result, protocol.counts


def _write(path, result, counts, fields=TIMING_FIELDS, array_fields=True):
    """``result`` as a realtime recording: the run's topics and one /plant/timing message."""
    values = {
        'period_p50_ms': 1.0,
        'period_p99_ms': 1.1,
        'period_max_ms': 1.2,
        'deadline_misses': 0,
        'late_forces': counts.late,
        'missing_forces': counts.missing,
        'samples': SAMPLES,
        'first_missing_sample': counts.first_missing_sample,
        'first_late_sample': counts.first_late_sample,
    }
    template = message_template(
        FLOAT64_MULTI_ARRAY_MSGTYPE,
        dim=[(FIELD_DIMENSION, len(fields), len(fields))],
        data=len(fields),
    )
    (timing,) = encode_columns(template, {'data': np.array([[values[f] for f in fields]])})
    per_topic = result_messages(result)
    specs = {spec.name: spec for spec in DEFAULT_TOPICS}
    with RunWriter(path) as writer:
        writer.add_metadata(SCENARIO_RECORD, scenario_record(result.scenario))
        if array_fields:
            topics = [*per_topic, TIMING]
            writer.add_metadata(
                ARRAY_FIELDS_RECORD, array_fields_record(result.record_labels, topics)
            )
        for topic, (samples, messages) in per_topic.items():
            writer.add_topic(specs[topic])
            for k, data in zip(samples, messages, strict=True):
                writer.write(topic, data, int(k) * 1_000_000)
        writer.add_topic(specs[TIMING])
        writer.write(TIMING, timing, SAMPLES * 1_000_000)
    return path


def _analyze(path, tmp_path, capsys) -> tuple[str, dict]:
    json_path = tmp_path / 'metrics.json'
    assert analyze_main([str(path), '--compare-offline', '--json', str(json_path)]) == 0
    return capsys.readouterr().out, json.loads(json_path.read_text())['compare_offline']


@pytest.mark.parametrize('delay', [0, 1])
def test_a_realtime_run_with_nothing_late_or_missing_is_bit_identical(delay, tmp_path, capsys):
    result, counts = _realtime_run(_scenario(delay), slow_sample=None)
    assert (counts.late, counts.missing) == (0, 0)
    out, report = _analyze(_write(tmp_path / 'run.mcap', result, counts), tmp_path, capsys)
    assert report['first_difference_sample'] == -1 and report['max_output_difference_m'] == 0.0
    assert report['timing']['first_missing_sample'] == -1
    assert f'(actuation delay {delay})' in out and '(bit-identical)' in out
    assert 'Realtime timing: 0 late and 0 missing forces (first missing: none' in out
    assert 'Nothing late or missing: bit-identical to the offline run' in out


def test_one_missing_force_shows_where_the_run_leaves_the_offline_one(tmp_path, capsys):
    # delay 1: force(100) is needed by the deadline of sample 102; it comes at 103.5 ms, so
    # the step over [101, 102] holds force(99) and y differs from sample 102 on
    slow = 100
    result, counts = _realtime_run(_scenario(1), slow_sample=slow)
    assert (counts.missing, counts.late) == (1, 1)
    assert counts.first_missing_sample == counts.first_late_sample == slow
    out, report = _analyze(_write(tmp_path / 'run.mcap', result, counts), tmp_path, capsys)
    assert report['first_difference_sample'] == slow + 2
    assert 0.0 < report['max_output_difference_m'] < 1e-3  # one step with u(99) for u(100)
    assert report['timing'] == {
        'late_forces': 1,
        'missing_forces': 1,
        'first_late_sample': slow,
        'first_missing_sample': slow,
        'deadline_misses': 0,
    }
    assert f'(different)\nFirst difference at sample {slow + 2}; max |y - y_offline| ' in out
    assert f'1 late and 1 missing forces (first missing: force({slow}), first late: ' in out


def test_a_recording_from_before_the_first_sample_fields_reads_as_unknown(tmp_path, capsys):
    result, counts = _realtime_run(_scenario(1), slow_sample=100)
    fields = TIMING_FIELDS[:TIMING_FIELDS_BEFORE_FIRST_SAMPLES]
    path = _write(tmp_path / 'old.mcap', result, counts, fields, array_fields=False)
    assert load_run(path).timing == {
        'period_p50_ms': 1.0,
        'period_p99_ms': 1.1,
        'period_max_ms': 1.2,
        'deadline_misses': 0.0,
        'late_forces': 1.0,
        'missing_forces': 1.0,
        'samples': float(SAMPLES),
    }
    out, report = _analyze(path, tmp_path, capsys)
    assert report['timing']['first_missing_sample'] is None
    assert 'first missing: unknown (not recorded), first late: unknown' in out
