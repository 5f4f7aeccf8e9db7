"""The ROS 2 nodes as subprocesses against the offline engine and the interface contract.

Every test runs its nodes on a domain of its own with localhost discovery, logs under tmp_path,
and stops every child in a finally (SIGINT, wait, kill). Synchronisation is by waiting on
conditions with deadlines while spinning an in-test node, never by sleeping.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import rclpy
import rclpy.context
import rclpy.node
import yaml
from conftest import allocate_domain_id
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message
from ros_harness import START_TIMEOUT_S, WORLD_EVENTS, Launcher
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import SetBool, Trigger

from rcac_friction_ros.core import loop
from rcac_friction_ros.core.engine import build_controller, simulate
from rcac_friction_ros.core.plant import Plant
from rcac_friction_ros.core.sensor import measure_positions
from rcac_friction_ros.interface import exit_codes
from rcac_friction_ros.interface import topics as run_topics
from rcac_friction_ros.interface.layouts import TIMING_FIELDS
from rcac_friction_ros.nodes import node_main, parameters, realtime, ros_topics, sim_clock
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario


def _domain_id() -> int:
    """A domain per test, from this worker's block (conftest): shared domains cross-talk."""
    return allocate_domain_id()


def _messages(raw: list[bytes], message_type) -> list:
    return [deserialize_message(data, message_type) for data in raw]


def _by_sample(messages: list, period_ns: int) -> dict[int, object]:
    return {sim_clock.sample_of(msg.header.stamp, period_ns): msg for msg in messages}


def _write_params(tmp_path: Path, name: str, edit: Callable[[dict], None]) -> Path:
    """A copy of a bundled scenario file with ``edit`` applied to its ros__parameters."""
    document = yaml.safe_load(resolve_scenario(name).read_text(encoding='utf-8'))
    edit(document['/**']['ros__parameters'])
    path = tmp_path / f'{name}_edited.yaml'
    path.write_text(yaml.safe_dump(document, sort_keys=False), encoding='utf-8')
    return path


# ----------------------------------------------------------------------- lockstep = offline


def _lockstep_run(ros, name: str, duration_s: float, path: Path | None = None):
    """Plant, command and controller in lockstep; the in-test node plays the recorder.
    ``path``: a scenario file to run instead of the bundled ``name``."""
    launcher, graph = ros
    path = path or resolve_scenario(name)
    scenario = load_scenario(path)
    n = int(round(duration_s / scenario.plant.sample_period_s))
    period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
    raw = {
        topic: graph.collect(topic)
        for topic in (
            run_topics.CLOCK,  # the recorder's /clock: the plant waits for it too
            run_topics.MEASUREMENT,
            run_topics.GROUND_TRUTH,
            run_topics.REFERENCE,
            run_topics.FORCE,
            run_topics.ADAPTATION,
        )
    }
    shared = (f'duration_s:={duration_s}', 'use_sim_time:=true', 'mode:=lockstep')
    launcher.start('command_node', path, *shared)
    launcher.start('controller_node', path, *shared)
    # a line every 20 ms: 500 samples with a one-sample delay take 0.19 s here
    plant = launcher.start('plant_node', path, *shared, 'progress_period_s:=0.02')
    graph.spin_until(lambda: plant.poll() is not None, START_TIMEOUT_S + 30.0, 'the plant')
    output = launcher.output(plant)
    assert plant.returncode == 0, output

    def last_adaptation_sample() -> float | None:
        adaptation = raw[run_topics.ADAPTATION]
        return (
            deserialize_message(adaptation[-1], Float64MultiArray).data[0] if adaptation else None
        )

    # the adaptation of the last sample follows the last force: wait for it too
    graph.spin_until(
        lambda: (
            len(raw[run_topics.FORCE]) >= n
            and len(raw[run_topics.MEASUREMENT]) >= n
            and last_adaptation_sample() == n - 1
        ),
        10.0,
        lambda: (
            f'{n} forces and measurements and the adaptation of sample {n - 1} (got '
            f'{len(raw[run_topics.FORCE])} forces, {len(raw[run_topics.MEASUREMENT])} '
            f'measurements, the last adaptation of sample {last_adaptation_sample()})'
        ),
    )
    summary = re.search(r'first step after ([\d.]+) s, then (\d+) steps/s', output)
    assert summary, output
    assert re.search(rf'progress: sample \d+ of {n} \(\d+ %\), \d+ steps/s', output), output
    print(
        f'\n{name}: lockstep {n} samples, first step after {summary.group(1)} s, then '
        f'{summary.group(2)} steps/s'
    )
    forces = _by_sample(_messages(raw[run_topics.FORCE], WrenchStamped), period_ns)
    measurements = _by_sample(_messages(raw[run_topics.MEASUREMENT], JointState), period_ns)
    assert sorted(forces) == list(range(n)) and sorted(measurements) == list(range(n))
    clock_messages = _messages(raw[run_topics.CLOCK], Clock)
    clocks = {sim_clock.sample_of(msg.clock, period_ns) for msg in clock_messages}
    assert clocks == set(range(n))  # none lost at the start: the plant waited for us
    control = np.array([forces[k].wrench.force.x for k in range(n)])
    positions = np.array([list(measurements[k].position) for k in range(n)])
    assert 'force timeouts 0' in output
    return scenario, control, positions, raw


@pytest.mark.numerical  # the same-machine twin, also under the dispatch pass
def test_lockstep_1dof_run_equals_the_offline_engine_to_the_last_bit(ros):
    scenario, control, positions, raw = _lockstep_run(ros, 'example_5_1', 2.0)
    offline = simulate(scenario, duration_s=2.0)
    assert np.array_equal(control, offline.control_n)
    assert np.array_equal(positions, offline.positions_m)
    period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
    truth = _by_sample(_messages(raw[run_topics.GROUND_TRUTH], JointState), period_ns)
    assert np.array_equal([truth[k].effort[0] for k in range(2000)], offline.friction_n[:, 0])
    references = _by_sample(_messages(raw[run_topics.REFERENCE], PointStamped), period_ns)
    assert np.array_equal([references[k].point.x for k in range(2000)], offline.command_m)
    adaptation = _messages(raw[run_topics.ADAPTATION], Float64MultiArray)
    last = adaptation[-1]
    size = 2 + offline.final_theta.size  # [k, trace P, theta]: one dimension over all fields
    assert [(d.label, d.size, d.stride) for d in last.layout.dim] == [('field', size, size)]
    assert last.layout.data_offset == 0 and len(last.data) == size
    assert last.data[0] == 1999.0
    assert np.array_equal(last.data[2:], offline.final_theta)
    for topic, message_type in (
        (run_topics.MEASUREMENT, JointState),
        (run_topics.GROUND_TRUTH, JointState),
        (run_topics.REFERENCE, PointStamped),
        (run_topics.FORCE, WrenchStamped),
    ):  # the frame id parameters' default (REP 105)
        assert {m.header.frame_id for m in _messages(raw[topic], message_type)} == {'world'}


@pytest.mark.numerical  # the same-machine twin, also under the dispatch pass
def test_lockstep_2dof_run_equals_the_offline_engine_to_the_last_bit(ros):
    scenario, control, positions, _ = _lockstep_run(ros, 'example_6_2', 1.0)
    offline = simulate(scenario, duration_s=1.0)
    assert scenario.controller.decimation > 1 and positions.shape == (1000, 2)
    assert np.array_equal(control, offline.control_n)
    assert np.array_equal(positions, offline.positions_m)


@pytest.mark.numerical  # the same-machine twin, also under the dispatch pass
def test_lockstep_pid_run_equals_the_offline_engine_to_the_last_bit(ros):
    scenario, control, positions, raw = _lockstep_run(ros, 'example_5_1_pid', 1.0)
    offline = simulate(scenario, duration_s=1.0)
    assert scenario.controller.controller_type == 'pid'
    assert np.array_equal(control, offline.control_n)
    assert np.array_equal(positions, offline.positions_m)
    last = _messages(raw[run_topics.ADAPTATION], Float64MultiArray)[-1]
    size = 1 + len(offline.record_labels)  # k, then p, i, d terms, ... (ros_interface.md)
    assert [(d.label, d.size, d.stride) for d in last.layout.dim] == [('field', size, size)]
    assert last.data[0] == 999.0
    assert np.array_equal(last.data[1:], offline.final_record)


@pytest.mark.numerical  # the same-machine twin, also under the dispatch pass
def test_lockstep_chain_of_three_gms_masses_equals_the_offline_engine_to_the_last_bit(ros):
    scenario, control, positions, raw = _lockstep_run(ros, 'chain_3_gms', 1.0)
    offline = simulate(scenario, duration_s=1.0)
    assert positions.shape == (1000, 3)
    assert {friction.model for friction in scenario.plant.friction} == {'gms'}
    assert np.array_equal(control, offline.control_n)
    assert np.array_equal(positions, offline.positions_m)
    period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
    truth = _by_sample(_messages(raw[run_topics.GROUND_TRUTH], JointState), period_ns)
    assert list(truth[0].name) == ['mass_1', 'mass_2', 'mass_3']
    assert np.array_equal([list(truth[k].effort) for k in range(1000)], offline.friction_n)


def _with_delay(parameters: dict) -> None:
    parameters['loop'] = {'actuation_delay_samples': 1}


@pytest.mark.numerical  # the same-machine twin, also under the dispatch pass
def test_lockstep_run_with_a_one_sample_delay_equals_the_offline_engine_to_the_last_bit(
    ros, tmp_path
):
    # the plant steps [k, k+1] with force(k-1) and waits for force(k) after publishing y(k+1);
    # it ends once force(n-1), which no step uses, is in (the recording is complete)
    path = _write_params(tmp_path, 'example_5_1', _with_delay)
    scenario, control, positions, _ = _lockstep_run(ros, 'example_5_1', 0.5, path)
    assert scenario.loop.actuation_delay_samples == 1
    offline = simulate(scenario, duration_s=0.5)
    assert np.array_equal(control, offline.control_n)
    assert np.array_equal(positions, offline.positions_m)
    undelayed = simulate(load_scenario(resolve_scenario('example_5_1')), duration_s=0.5)
    assert not np.array_equal(positions, undelayed.positions_m)


SENSOR = {'measurement_noise_m': 2e-3, 'measurement_noise_seed': 17, 'quantization_m': 1e-3}
"""A sensor that is not ideal (core/sensor.py): noise of 2 mm, then a 1 mm encoder."""


def _with_sensor(parameters: dict) -> None:
    parameters['plant'].update(SENSOR)


def _by_sample_positions(raw: list[bytes], period_ns: int) -> np.ndarray:
    messages = _by_sample(_messages(raw, JointState), period_ns)
    return np.array([list(messages[k].position) for k in sorted(messages)])


@pytest.mark.numerical  # the same-machine twin, also under the dispatch pass
@pytest.mark.parametrize('name', ['example_5_1', 'example_6_2'])  # w = r; w = measured q1
def test_lockstep_run_with_a_noisy_quantised_sensor_equals_the_offline_engine_to_the_last_bit(
    ros, tmp_path, name
):
    path = _write_params(tmp_path, name, _with_sensor)
    scenario, control, measured, raw = _lockstep_run(ros, name, 1.0, path)
    offline = simulate(scenario, duration_s=1.0)
    resolution_m = SENSOR['quantization_m']
    assert tuple(scenario.plant.sensor) == (2e-3, 17, resolution_m)
    assert np.array_equal(control, offline.control_n)  # the controller saw what offline saw
    assert np.array_equal(measured, offline.measured_positions_m)
    period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
    truth = _by_sample_positions(raw[run_topics.GROUND_TRUTH], period_ns)
    assert np.array_equal(truth, offline.positions_m)  # the ground truth is clean
    assert np.array_equal(measured, resolution_m * np.rint(measured / resolution_m))
    assert not np.array_equal(truth, resolution_m * np.rint(truth / resolution_m))
    assert np.std(measured - truth) > 1e-3  # sqrt(2^2 + 1^2 / 12) mm


def with_events(parameters: dict) -> None:
    parameters['scenario']['events'] = WORLD_EVENTS


def changes_subscription(graph) -> list[str]:
    """The JSON of every /rcac/changes message (transient local: none missed by a late
    match)."""
    received: list[str] = []
    graph.node.create_subscription(
        String,
        run_topics.CHANGES,
        lambda message: received.append(message.data),
        ros_topics.CHANGES_QOS,
    )
    return received


@pytest.mark.numerical  # the same-machine twin, also under the dispatch pass
@pytest.mark.parametrize('delay', [0, 1])
def test_lockstep_run_with_events_equals_the_offline_engine_to_the_last_bit(ros, tmp_path, delay):
    def edit(parameters: dict) -> None:
        with_events(parameters)
        parameters['loop'] = {'actuation_delay_samples': delay}

    path = _write_params(tmp_path, 'example_5_1', edit)
    changes = changes_subscription(ros[1])
    scenario, control, measured, raw = _lockstep_run(ros, 'example_5_1', 1.0, path)
    assert [event.sample for event in scenario.events] == [300, 450, 600, 800]
    offline = simulate(scenario, duration_s=1.0)
    assert np.array_equal(control, offline.control_n)
    assert np.array_equal(measured, offline.measured_positions_m)
    period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
    truth = _by_sample(_messages(raw[run_topics.GROUND_TRUTH], JointState), period_ns)
    assert np.array_equal([list(truth[k].position) for k in range(1000)], offline.positions_m)
    assert np.array_equal([truth[k].effort[0] for k in range(1000)], offline.friction_n[:, 0])
    references = _by_sample(_messages(raw[run_topics.REFERENCE], PointStamped), period_ns)
    assert np.array_equal([references[k].point.x for k in range(1000)], offline.command_m)
    # the events changed the run from their samples on, not before
    unchanged = simulate(dataclasses.replace(scenario, events=()), duration_s=1.0)
    assert np.array_equal(control[:300], unchanged.control_n[:300])
    assert not np.array_equal(measured[300:], unchanged.measured_positions_m[300:])
    # each node published what it applied, at its sample
    ros[1].spin_until(lambda: len(changes) >= 4, 10.0, lambda: f'4 changes (got {changes})')
    applied = sorted(
        (entry['sample'], entry['node'], entry['name'], entry['source'], entry['changes'])
        for entry in map(json.loads, changes)
    )
    assert applied == [
        (
            300,
            'plant_simulator',
            'heavier',
            'scheduled',
            {
                'plant.masses_kg': [1.5],
                'plant.measurement_noise_m': 1e-3,
                'friction.mass_1.coulomb_force_n': 2.0,
            },
        ),
        (
            450,
            'command_generator',
            'retarget',
            'scheduled',
            {'command.amplitudes_m': [3.0], 'command.offset_m': 0.5},
        ),
        (600, 'rcac_controller', 'restart', 'scheduled', {'controller.reset': True}),
        (800, 'rcac_controller', 'freeze', 'scheduled', {'controller.adaptation': False}),
    ], changes
    assert len(changes) == 4


def _realtime_plant_answered_once(ros, path, duration_s, measurements, force_n, *extra):
    """A realtime plant alone (``extra``: its expected subscribers), its sample 0 answered by
    this test with ``force_n`` and no later one; the plant and the force publisher."""
    launcher, graph = ros
    force_pub = graph.node.create_publisher(WrenchStamped, run_topics.FORCE, ros_topics.DATA_QOS)
    plant = launcher.start(
        'plant_node',
        path,
        'mode:=realtime',
        f'duration_s:={duration_s}',
        'overload_budget:=1.0',  # a loaded test machine may miss deadlines: not the point here
        'realtime_force_timeout_s:=100.0',  # only sample 0 is answered: held, no silence
        'expected_measurement_subscribers:=1',
        *extra,
    )
    graph.spin_until(
        lambda: measurements and force_pub.get_subscription_count() >= 1,
        START_TIMEOUT_S,
        'sample 0 and the plant subscribing to our force',
    )
    first = WrenchStamped()
    first.header.stamp = deserialize_message(measurements[0], JointState).header.stamp
    first.wrench.force.x = force_n
    force_pub.publish(first)
    return plant, force_pub


def test_realtime_plant_measures_through_the_sensor_and_keeps_the_ground_truth_clean(
    ros, tmp_path
):
    launcher, graph = ros
    path = _write_params(tmp_path, 'example_5_1', _with_sensor)
    scenario = load_scenario(path)
    period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
    measurements = graph.collect(run_topics.MEASUREMENT)
    truths = graph.collect(run_topics.GROUND_TRUTH)
    # 1 N for sample 0, held over the run (zero-order hold of the latest force)
    plant, _ = _realtime_plant_answered_once(
        ros, path, 0.5, measurements, 1.0, 'expected_timing_subscribers:=0'
    )
    graph.spin_until(lambda: plant.poll() is not None, 30.0, 'the plant to finish')
    assert plant.returncode == 0, launcher.output(plant)
    graph.spin_until(lambda: len(measurements) >= 500 and len(truths) >= 500, 5.0, 'every sample')
    measured = _by_sample_positions(measurements, period_ns)
    truth = _by_sample_positions(truths, period_ns)
    offline = Plant(scenario.plant)
    expected = []
    for _ in range(500):
        expected.append(offline.positions_m)
        offline.step(1.0)
    assert np.array_equal(truth, expected)  # clean
    sensor = scenario.plant.sensor
    assert np.array_equal(measured, measure_positions(sensor, truth))
    resolution_m = SENSOR['quantization_m']
    assert np.array_equal(measured, resolution_m * np.rint(measured / resolution_m))
    assert not np.array_equal(measured, truth)


# --------------------------------------------------------------------------- bad parameters


def _set(section: str, key: str, value) -> Callable[[dict], None]:
    def edit(parameters: dict) -> None:
        branch = parameters
        for part in section.split('.'):
            branch = branch[part]
        branch[key] = value

    return edit


BAD_PARAMETERS = [
    # (node, edit of the file, extra -p, text the message must hold)
    (
        'plant_node',
        _set('plant', 'masses_kg', [-1.0]),
        (),
        'plant.masses_kg = (-1.0,) is invalid: allowed 1..100 values, each > 0',
    ),
    (
        'plant_node',
        _set('friction.mass_1', 'model', 'coulomb'),
        (),
        "friction.mass_1.model = 'coulomb' is invalid: allowed none, dahl, lugre, maxwell_slip",
    ),
    (
        'plant_node',
        _set('plant', 'quantization_m', -1e-6),
        (),
        'plant.quantization_m = -1e-06 is invalid: allowed a number, [0, 1e+50] (finite)',
    ),
    (
        'controller_node',
        _set('controller', 'order', 0),
        (),
        'controller.order = 0 is invalid: allowed integer 1..200',
    ),
    (
        'controller_node',
        _set('controller', 'alpha', 'fast'),
        (),
        "controller.alpha = 'fast' is invalid: allowed a number, > 0 (finite)",
    ),
    (
        'controller_node',
        lambda parameters: parameters['friction'].update(mass_2={'model': 'gms'}),
        (),
        'friction.mass_2.model is invalid, plant.masses_kg has 1 mass: allowed friction.mass_1',
    ),
    (
        'controller_node',
        lambda parameters: parameters.update(controler={'alpha': 0.1}),
        (),
        'controler.alpha is not a known parameter: did you mean controller.alpha?',
    ),
    (
        'controller_node',
        _set('controller', 'proportional_gain_n_per_m', 5.0),
        (),
        'controller.proportional_gain_n_per_m is a parameter of type pid, not of controller.type',
    ),
    (
        'controller_node',
        lambda parameters: None,
        ('force_sign:=2.0',),
        'force_sign = 2.0 is invalid: allowed -1.0 or 1.0',
    ),
    (
        'plant_node',
        lambda parameters: None,
        ('duration_s:=1.0e+6',),
        'duration_s = 1000000.0 is invalid, 1e+09 samples: allowed at most 20,000,000 samples',
    ),
    (
        'plant_node',
        lambda parameters: None,
        ('--rt-priority=100',),
        'plant_simulator: --rt-priority 100: allowed --rt-priority N, N an integer 1..99',
    ),
    (
        'loop_container',
        lambda parameters: None,
        ('--rt-priority=high',),
        "loop_container: --rt-priority 'high': allowed --rt-priority N, N an integer 1..99",
    ),
    (  # a parameter for one node of the container: that node refuses it, naming itself
        'loop_container',
        lambda parameters: None,
        ('rcac_controller:force_sign:=2.0',),
        'rcac_controller: force_sign = 2.0 is invalid: allowed -1.0 or 1.0',
    ),
    (
        'plant_node',
        lambda parameters: None,
        ('progress_period_s:=-1.0',),
        'progress_period_s = -1.0 is invalid: allowed a number >= 0',
    ),
    (
        'plant_node',
        lambda parameters: None,
        ('force_topic:=/bad/',),
        "force_topic = '/bad/' is invalid: allowed a ROS 2 topic name",
    ),
    (
        'controller_node',
        lambda parameters: None,
        ('measurement_topic:=1st',),
        "measurement_topic = '1st' is invalid: allowed a ROS 2 topic name",
    ),
    (
        'command_node',
        lambda parameters: None,
        ("reference_topic:=''",),
        "reference_topic = '' is invalid: allowed a ROS 2 topic name",
    ),
    (
        'command_node',
        lambda parameters: None,
        ('reference_frame_id:=/world',),
        "reference_frame_id = '/world' is invalid: allowed a ROS frame id: 1..256 printable "
        "ASCII characters, no white space, not starting with '/'",
    ),
]


def test_bad_parameters_stop_the_node_with_a_message_naming_parameter_and_range(tmp_path):
    launcher = Launcher(tmp_path, _domain_id())
    try:
        started = []
        for index, (module, edit, overrides, expected) in enumerate(BAD_PARAMETERS):
            case = tmp_path / f'case_{index}'
            case.mkdir()
            path = _write_params(case, 'example_5_1', edit)
            started.append((launcher.start(module, path, *overrides), expected))
        for process, expected in started:
            process.wait(timeout=START_TIMEOUT_S)
            output = launcher.output(process)
            assert process.returncode != 0, output
            assert expected in output and 'Traceback' not in output, output
    finally:
        launcher.stop_all()


def test_a_missing_or_garbage_params_file_stops_a_node_in_one_line(tmp_path):
    launcher = Launcher(tmp_path, _domain_id())
    garbage = tmp_path / 'garbage.yaml'
    garbage.write_bytes(b'{{{\x00\xff: [')
    try:
        started = [
            launcher.start('plant_node', tmp_path / 'missing.yaml'),
            launcher.start('controller_node', garbage),
        ]
        for process in started:
            process.wait(timeout=START_TIMEOUT_S)
            output = launcher.output(process)
            assert process.returncode == exit_codes.FAILURE, output
            assert "cannot start: failed to initialize rcl: Couldn't parse params file" in output
            assert 'Traceback' not in output, output
    finally:
        launcher.stop_all()


# ------------------------------------------------------------------------------ NaN forces


def test_realtime_plant_rejects_a_nan_force_and_keeps_running(ros):
    launcher, graph = ros
    path = resolve_scenario('example_5_1')
    measurements = graph.collect(run_topics.MEASUREMENT)
    timing = graph.collect(run_topics.TIMING)
    # the clock starts once sample 0 is answered: answer it (0 N), then no more
    plant, force_pub = _realtime_plant_answered_once(
        ros, path, 1.5, measurements, 0.0, 'expected_ground_truth_subscribers:=0'
    )
    graph.spin_until(lambda: len(measurements) >= 100, 10.0, 'the clock to start')
    nan_force = WrenchStamped()
    nan_force.header.stamp = deserialize_message(measurements[-1], JointState).header.stamp
    nan_force.wrench.force.x = math.nan
    force_pub.publish(nan_force)
    after_nan = len(measurements)
    graph.spin_until(lambda: plant.poll() is not None, 30.0, 'the plant to finish')
    output = launcher.output(plant)
    assert plant.returncode == 0, output
    assert 'dropped a force (non_finite): nan N' in output
    assert 'rejected forces 1, dropped forces non_finite 1' in output
    graph.spin_until(lambda: len(measurements) >= 1500, 5.0, 'every measurement')
    assert len(measurements) - after_nan > 500  # kept running after the NaN
    stats = _messages(timing, Float64MultiArray)
    assert stats and len(stats[-1].data) == len(TIMING_FIELDS) and stats[-1].data[6] == 1500.0
    fields = dict(zip(TIMING_FIELDS, stats[-1].data, strict=True))
    # only force(0) came: every later step missed its force, the first being force(1)
    assert fields['missing_forces'] == 1499.0 and fields['first_missing_sample'] == 1.0
    assert fields['late_forces'] == 0.0 and fields['first_late_sample'] == -1.0
    # period p50 <= p99 <= max (ms); how close they are to h is measured by bench_ros.py (c),
    # not here: a loaded test machine descheduled this plant for most of a window (p50 0.085
    # ms in the catch-up that followed)
    for window in stats:
        assert 0.0 < window.data[0] <= window.data[1] <= window.data[2]
    print(f'\nrealtime: p50 {stats[0].data[0]:.3f} ms, p99 {stats[0].data[1]:.3f} ms')


def test_lockstep_plant_waits_past_nan_forces_then_stops_naming_the_silent_controller(ros):
    launcher, graph = ros
    path = resolve_scenario('example_5_1')
    scenario = load_scenario(path)
    period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
    force_pub = graph.node.create_publisher(WrenchStamped, run_topics.FORCE, ros_topics.DATA_QOS)
    received, unanswered = [], []

    def answer_pending() -> None:
        # a NaN first, then a valid force; sample 5 gets only the NaN: the plant must time out.
        # Sent once our publisher has matched the plant's subscription, or they would be lost.
        while unanswered and force_pub.get_subscription_count() >= 1:
            msg = unanswered.pop(0)
            k = sim_clock.sample_of(msg.header.stamp, period_ns)
            force = WrenchStamped()
            force.header.stamp = msg.header.stamp
            force.wrench.force.x = math.nan
            force_pub.publish(force)
            if k != 5:
                force.wrench.force.x = 1.0
                force_pub.publish(force)

    def on_measurement(msg: JointState) -> None:
        received.append(msg)
        unanswered.append(msg)
        answer_pending()

    graph.node.create_subscription(
        JointState, run_topics.MEASUREMENT, on_measurement, ros_topics.DATA_QOS
    )
    plant = launcher.start(
        'plant_node',
        path,
        'duration_s:=0.02',
        'force_timeout_s:=0.3',
        'expected_measurement_subscribers:=1',
        'expected_ground_truth_subscribers:=0',
        'expected_clock_subscribers:=0',
    )

    def plant_finished() -> bool:
        answer_pending()
        return plant.poll() is not None

    graph.spin_until(plant_finished, START_TIMEOUT_S, 'the plant to finish')
    output = launcher.output(plant)
    assert plant.returncode == exit_codes.PEER_LOST, output
    assert 'peer_silent at sample 5: no valid force for sample 5 within 0.3 s' in output
    assert 'silent peer: the controller (/controller/force publishers: test_graph)' in output
    assert 'force timeouts 1' in output and 'rejected forces 6' in output
    offline = Plant(scenario.plant)
    expected = []
    for _ in range(6):  # samples 0 .. 5 published; the time stops at 5
        expected.append(offline.positions_m[0])
        offline.step(1.0)
    assert [msg.position[0] for msg in received] == expected


# -------------------------------------------------------------------------------- services


def _controller_rig(graph):
    """The test node as the controller's world: reference and measurement publishers, the
    forces it answers with, and clients of its two services."""
    node = graph.node
    reference_pub = node.create_publisher(PointStamped, run_topics.REFERENCE, ros_topics.DATA_QOS)
    measurement_pub = node.create_publisher(
        JointState, run_topics.MEASUREMENT, ros_topics.DATA_QOS
    )
    forces = graph.collect(run_topics.FORCE)
    reset = node.create_client(Trigger, '/rcac_controller/reset')
    set_adaptation = node.create_client(SetBool, '/rcac_controller/set_adaptation')
    return reference_pub, measurement_pub, forces, reset, set_adaptation


def test_controller_services_and_holding_the_last_finite_force(ros):
    launcher, graph = ros
    path = resolve_scenario('example_5_1')
    scenario = load_scenario(path)
    period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
    reference_pub, measurement_pub, forces, reset, set_adaptation = _controller_rig(graph)
    adaptation = graph.collect(run_topics.ADAPTATION)
    controller = launcher.start(
        'controller_node',
        path,
        'expected_force_subscribers:=1',
        'adaptation_publish_period:=1',
    )
    graph.spin_until(
        lambda: (
            reset.service_is_ready()
            and set_adaptation.service_is_ready()
            and reference_pub.get_subscription_count() == 1
            and measurement_pub.get_subscription_count() == 1
        ),
        START_TIMEOUT_S,
        'the controller',
    )

    fault_events = graph.collect(run_topics.EVENTS)
    changes = graph.collect(run_topics.CHANGES)
    references_sent = set()

    def publish(k: int, positions: list) -> None:
        """r(k) = 1 m (once per sample), then a measurement(k) with ``positions``."""
        if k not in references_sent:
            references_sent.add(k)
            reference = PointStamped()
            reference.header.stamp = sim_clock.stamp_at(k, period_ns)
            reference.point.x = 1.0
            reference_pub.publish(reference)
        measurement = JointState(name=[f'mass_{i + 1}' for i in range(len(positions))])
        measurement.position = positions
        measurement.header.stamp = sim_clock.stamp_at(k, period_ns)
        measurement_pub.publish(measurement)

    def drive(k: int, position_m: float = 0.0) -> np.ndarray:
        """r(k) = 1 m, y(k) = position_m: the adaptation state [k, trace P, theta] after it."""
        publish(k, [position_m])
        graph.spin_until(lambda: len(adaptation) > k and len(forces) > k, 10.0, f'sample {k}')
        return np.array(deserialize_message(adaptation[k], Float64MultiArray).data)

    def call(client, request):
        future = client.call_async(request)
        graph.spin_until(future.done, 10.0, f'{client.srv_name}')
        assert future.result().success
        return future.result()

    states = [drive(k) for k in range(10)]
    assert states[-1][0] == 9.0 and np.any(states[-1][2:] != 0.0)  # theta adapted
    frozen_message = 'controller.adaptation = false from the next sample (on /rcac/changes)'
    assert call(set_adaptation, SetBool.Request(data=False)).message == frozen_message
    frozen = [drive(k) for k in range(10, 15)]
    for state in frozen:
        assert np.array_equal(state[1:], states[-1][1:])  # theta and trace P unchanged
    call(reset, Trigger.Request())
    after_reset = drive(15)
    n_theta = scenario.controller.n_theta
    assert np.array_equal(after_reset[2:], np.zeros(n_theta))  # theta0 = 0
    # each service call is a live change at the next sample answered, on /rcac/changes
    graph.spin_until(lambda: len(changes) >= 2, 10.0, 'the two changes')
    recorded = [json.loads(deserialize_message(data, String).data) for data in changes]
    assert [(c['sample'], c['source'], c['changes']) for c in recorded] == [
        (10, 'live', {'controller.adaptation': False}),
        (15, 'live', {'controller.reset': True}),
    ]
    assert after_reset[1] == pytest.approx(scenario.controller.alpha * n_theta)  # trace P0
    for k in range(16, 30):
        drive(k, 0.1 * k)
    drive(30, 1.7e308)  # RcacNumericalError in the controller: hold the last finite force
    # held while the huge z(30) is in the regressor (n_c samples), then adapting again
    recovered = 31 + 2 * scenario.controller.order
    for k in range(31, recovered):
        drive(k, 0.1 * k)
    # a measurement without the scenario's one position, with two, or NaN: dropped unanswered
    # (one event per reason), then the valid one of that sample is answered
    for bad in ([], [3.2, 3.2], [math.nan]):
        publish(recovered, bad)
    graph.spin_until(lambda: len(fault_events) >= 2, 10.0, 'the drop events')
    drive(recovered, 3.2)
    values = [deserialize_message(data, WrenchStamped).wrench.force.x for data in forces]
    assert len(values) == recovered + 1 and all(math.isfinite(value) for value in values)
    assert values[30] == values[29] != 0.0 and values[recovered] != values[30]
    reported = [json.loads(deserialize_message(data, String).data) for data in fault_events]
    assert {(e['node'], e['fault'], e['sample']) for e in reported} == {
        ('rcac_controller', 'wrong_length', recovered),
        ('rcac_controller', 'non_finite', recovered),
    }
    graph.spin_until(
        lambda: 'holding the last finite force' in launcher.output(controller),
        5.0,
        'the logged numerical error',
    )
    assert 'dropped a measurement (wrong_length)' in launcher.output(controller)
    assert controller.poll() is None  # still running


def test_pid_controller_node_answers_and_says_it_does_not_adapt(ros):
    launcher, graph = ros
    path = resolve_scenario('example_5_1_pid')
    scenario = load_scenario(path)
    period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
    reference_pub, measurement_pub, forces, reset, set_adaptation = _controller_rig(graph)
    launcher.start(
        'controller_node',
        path,
        'expected_force_subscribers:=1',
        'expected_adaptation_subscribers:=0',
    )
    graph.spin_until(
        lambda: (
            reset.service_is_ready()
            and set_adaptation.service_is_ready()
            and measurement_pub.get_subscription_count() == 1
        ),
        START_TIMEOUT_S,
        'the controller',
    )
    twin = build_controller(scenario)

    def drive(k: int, position_m: float) -> float:
        reference = PointStamped()
        reference.header.stamp = sim_clock.stamp_at(k, period_ns)
        reference.point.x = 1.0
        reference_pub.publish(reference)
        measurement = JointState(name=['mass_1'], position=[position_m])
        measurement.header.stamp = reference.header.stamp
        measurement_pub.publish(measurement)
        graph.spin_until(lambda: len(forces) > k, 10.0, f'sample {k}')
        return deserialize_message(forces[k], WrenchStamped).wrench.force.x

    def call(client, request):
        future = client.call_async(request)
        graph.spin_until(future.done, 10.0, f'{client.srv_name}')
        return future.result()

    for k in range(5):  # the node's PID is the core's PID: same forces to the bit
        assert drive(k, 0.1 * k) == twin.step(1.0 - 0.1 * k, 1.0, 1.0)
    answer = call(set_adaptation, SetBool.Request(data=True))
    assert not answer.success and 'this controller does not adapt' in answer.message
    assert call(set_adaptation, SetBool.Request(data=False)).success  # nothing to disable
    assert call(reset, Trigger.Request()).success
    twin.reset()
    held = drive(5, 0.5)
    assert held == twin.step(0.5, 1.0, 1.0)
    assert drive(6, 1.7e308) == held  # PidNumericalError in the node: the last force held
    assert drive(7, 0.7) == twin.step(1.0 - 0.7, 1.0, 1.0)  # the PID goes on, state unchanged


def test_scenario_descriptors_carry_the_ranges_of_the_specs():
    context = rclpy.context.Context()
    path = resolve_scenario('chain_3_gms')
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context)
    try:
        node = rclpy.node.Node('plant_simulator', context=context)
        try:
            values = parameters.declare_scenario_parameters(node)

            def described(name):
                return node.describe_parameter(name)

            order = described('controller.order').integer_range[0]
            assert (order.from_value, order.to_value, order.step) == (1, 200, 1)
            forgetting = described('controller.forgetting_factor').floating_point_range[0]
            assert (forgetting.from_value, forgetting.to_value) == (0.0, 1.0)
            mass = described('plant.spring_stiffness_n_per_m').floating_point_range[0]
            assert (mass.from_value, mass.to_value) == (0.0, math.inf)
            assert (
                'allowed: '
                in described('friction.mass_3.gms_attraction_n_per_s').additional_constraints
            )
            assert values['friction.mass_3.model'] == 'gms'  # one block per mass: three here
            assert 'controller.proportional_gain_n_per_m' not in values  # not of type rcac
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_an_integer_for_a_double_is_accepted_by_the_nodes_as_offline(tmp_path):
    text = resolve_scenario('example_5_1').read_text(encoding='utf-8')
    text = text.replace('spring_stiffness_n_per_m: 1.0', 'spring_stiffness_n_per_m: 1')
    text = text.replace('masses_kg: [1.0]', 'masses_kg: [1]')
    text = text.replace('control_weight: 400.0', 'control_weight: 400')
    path = tmp_path / 'integers.yaml'
    path.write_text(text, encoding='utf-8')
    offline = load_scenario(path)
    assert offline == load_scenario(resolve_scenario('example_5_1'))  # 1 reads as 1.0
    context = rclpy.context.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context)
    try:
        node = rclpy.node.Node('plant_simulator', context=context)
        try:
            assert parameters.declare_scenario(node) == offline
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_node_parameter_docs_match_the_declarations():
    from rcac_friction_ros.nodes.parameter_docs import node_parameters_markdown

    committed = (Path(__file__).resolve().parents[1] / 'docs' / 'node_parameters.md').read_text(
        encoding='utf-8'
    )
    assert committed == node_parameters_markdown(), (
        'docs/node_parameters.md is stale: python -m rcac_friction_ros.nodes.parameter_docs '
        '> docs/node_parameters.md'
    )


def test_a_refused_realtime_priority_is_reported_not_raised(monkeypatch):

    def refuse(*_):
        raise PermissionError(1, 'Operation not permitted')

    monkeypatch.setattr(realtime.os, 'sched_setscheduler', refuse)
    assert realtime.request_fifo(50) == (
        'SCHED_FIFO 50 refused (Operation not permitted): needs CAP_SYS_NICE or rtprio'
    )
    assert node_main.request_rt_priority('plant_simulator', ['--rt-priority', '50']) == (
        '--rt-priority 50: SCHED_FIFO 50 refused (Operation not permitted): needs CAP_SYS_NICE '
        'or rtprio; running on the normal scheduler'
    )
    assert node_main.rt_priority() == 0  # refused: the run does not lock its memory either
