"""``scripts/run_experiment.sh`` end to end: four node processes, the MCAP recording, the analysis.

Each test runs the script as a user would, on a ROS domain of its own (conftest), and checks
what it leaves behind: a recording equal to the offline run, every sample of a realtime run,
a finished MCAP after SIGINT / SIGTERM, no process and no Fast DDS shared-memory segment left.
"""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
import yaml
from conftest import allocate_domain_id
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message
from ros_harness import (
    REPO,
    SCENARIO,
    START_TIMEOUT_S,
    Experiment,
    Graph,
    Launcher,
    assert_nothing_left,
)

from rcac_friction_ros.core import loop
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.interface import topics as run_topics
from rcac_friction_ros.interface.cdr import leading_time_ns
from rcac_friction_ros.interface.topics import typestore
from rcac_friction_ros.nodes import sim_clock
from rcac_friction_ros.recording import load_run
from rcac_friction_ros.recording.message_paths import layout_plots, load_layout, path_series
from rcac_friction_ros.recording.metadata import log_time_offset_ns
from rcac_friction_ros.recording.reader import read_raw
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

PER_SAMPLE_TOPICS = (
    '/plant/measurement',
    '/plant/ground_truth',
    '/command/reference',
    '/controller/force',
)


# ------------------------------------------------------------------------------- lockstep


@pytest.fixture(scope='module')
def lockstep_run(tmp_path_factory):
    """3 s of Example 5.1 in lockstep through the script, and the offline run."""
    tmp_path = tmp_path_factory.mktemp('lockstep')
    run = Experiment(tmp_path, '--duration', '3')
    code = run.wait()
    assert code == 0, run.output()
    offline = simulate(load_scenario(resolve_scenario(SCENARIO)), duration_s=3.0)
    return run, offline


# one worker runs both (scripts/test.sh: --dist loadgroup), so the fixture's run happens once
@pytest.mark.xdist_group('lockstep_experiment')
def test_lockstep_experiment_records_the_offline_run_to_the_last_bit(lockstep_run):
    run, offline = lockstep_run
    loaded = load_run(run.recording)
    assert loaded.complete, loaded.problems()
    recorded = loaded.result
    assert np.array_equal(recorded.control_n, offline.control_n)
    assert np.array_equal(recorded.positions_m, offline.positions_m)
    assert np.array_equal(recorded.command_m, offline.command_m)
    assert np.array_equal(recorded.friction_n, offline.friction_n)
    assert np.array_equal(recorded.final_theta, offline.final_theta)
    summary = loaded.recorder_summary
    assert summary['missing_total'] == 0 and summary['duplicates_total'] == 0
    clock = summary['topics']['/clock']
    assert clock['messages'] == 3000 and clock['missing'] == 0  # none before the start
    metrics = json.loads((run.out / f'{SCENARIO}.json').read_text(encoding='utf-8'))
    recording = metrics.pop('recording')  # rcac-analyze's own entry, beside the metrics
    assert recording['complete'] and recording['dropped_total'] == 0
    comparison = metrics.pop('compare_offline')  # --compare-offline's, likewise
    assert comparison['first_difference_sample'] == -1 and comparison['timing'] is None
    assert metrics == json.loads(json.dumps(analyse(offline)))
    assert (run.out / f'{SCENARIO}.png').stat().st_size > 10_000
    assert 'max |force difference| 0 N, max |position difference| 0 m (bit-identical)' in (
        run.log.read_text(encoding='utf-8')
    )
    assert_nothing_left(run)


@pytest.mark.xdist_group('lockstep_experiment')
def test_replaying_the_recording_into_a_fresh_controller_reproduces_its_forces(
    lockstep_run, tmp_path
):
    """mcap_replay of the recorded measurement and reference (recorded timing, from the run
    directory the script wrote) into a new lockstep controller: its forces equal the recorded
    ones to the last bit."""
    run, offline = lockstep_run
    launcher = Launcher(tmp_path, allocate_domain_id())
    graph = Graph(int(launcher.env['ROS_DOMAIN_ID']))
    try:
        forces = graph.collect(run_topics.FORCE)
        params = resolve_scenario(SCENARIO)
        launcher.start(
            'controller_node',
            params,
            'use_sim_time:=true',
            'expected_force_subscribers:=1',
            'expected_adaptation_subscribers:=0',
        )
        replay = launcher.start(
            'replay_node',
            params,
            f'bag:={run.out}',  # the run directory: its recording/ bag
            'topics:=[/plant/measurement,/command/reference]',
            'rate:=1.0',
            'wait_for_subscribers:=1',
        )
        n = offline.control_n.size
        graph.spin_until(lambda: len(forces) >= n, START_TIMEOUT_S + 2 * n / 1000.0, f'{n} forces')
        graph.spin_until(lambda: replay.poll() is not None, 30.0, 'the replay to end')
        assert replay.returncode == 0, launcher.output(replay)
        note = f'{run.out}: a run directory: reading its bag {run.recording}'
        assert note in launcher.output(replay)
    finally:
        launcher.report()
        launcher.stop_all()
        graph.close()
    period_ns = loop.sample_period_ns(offline.scenario.plant.sample_period_s)
    replayed = {}
    for data in forces:
        msg = deserialize_message(data, WrenchStamped)
        replayed[sim_clock.sample_of(msg.header.stamp, period_ns)] = msg.wrench.force.x
    assert sorted(replayed) == list(range(n))
    assert np.array_equal([replayed[k] for k in range(n)], offline.control_n)


@pytest.mark.xdist_group('lockstep_experiment')
def test_the_lockstep_recording_opens_at_its_date_with_the_layouts_paths_on_every_message(
    lockstep_run,
):
    """Foxglove readiness of a real lockstep recording: log times t0 + k h (t0 the wall clock
    at the recorder's first message, in the log_time record and metadata.yaml), every stamped
    message at its own stamp, frame ids 'world', and every path of docs/foxglove_layout.json a
    finite number in every message of its topic, equal to the offline run's."""
    run, offline = lockstep_run
    raw = read_raw(run.recording)
    offset_ns = log_time_offset_ns(raw.metadata)
    assert run.started_ns < offset_ns < time.time_ns()
    info = yaml.safe_load((run.recording / 'metadata.yaml').read_text(encoding='utf-8'))
    custom = info['rosbag2_bagfile_information']['custom_data']
    assert custom['rcac_friction_ros.log_time_offset_ns'] == str(offset_ns)
    store = typestore()
    for topic in (run_topics.CLOCK, *PER_SAMPLE_TOPICS):
        recorded = raw.topics[topic]
        stamps = [leading_time_ns(data) for data in recorded.data]
        assert stamps == [k * 1_000_000 for k in range(3000)], topic
        assert [t - offset_ns for t in recorded.log_times_ns] == stamps, topic
        if topic != run_topics.CLOCK:
            frames = {
                store.deserialize_cdr(d, recorded.msgtype).header.frame_id
                for d in recorded.data[:5]
            }
            assert frames == {'world'}, topic
    layout = load_layout(REPO / 'docs' / 'foxglove_layout.json')
    paths = [path for panel in layout_plots(layout) for path, _ in panel.series]
    series = path_series(run.recording, paths)
    assert all(np.isfinite(values).all() and values.size for _, values in series.values())
    assert np.array_equal(series['/controller/force.wrench.force.x'][1], offline.control_n)
    assert np.array_equal(series['/plant/ground_truth.effort[0]'][1], offline.friction_n[:, 0])
    assert np.array_equal(series['/command/reference.point.x'][1], offline.command_m)
    assert series['/controller/adaptation.data[22]'][1][-1] == offline.final_theta[20]


# ------------------------------------------------------------------------------- realtime


@pytest.mark.parametrize('layout', ['composed', 'processes'])
def test_realtime_experiment_records_every_sample_of_every_topic(tmp_path, layout):
    # what is recorded, not the timing: the overload budget, the silent-controller timeout (a
    # controller process starved 50 ms on a loaded machine is silent by it) and the divergence
    # bounds (its realtime loop can diverge, issue 9), which a loaded test machine can exceed,
    # are off here (test_faults.py and test_protocol.py test them); --node-param reaches the
    # plant in either layout
    run = Experiment(
        tmp_path,
        '--layout',
        layout,
        '--mode',
        'realtime',
        '--duration',
        '3',
        '--node-param',
        'plant',
        'overload_budget:=1.0',
        '--node-param',
        'plant',
        'max_force_n:=1e300',
        '--node-param',
        'plant',
        'max_position_m:=1e300',
        '--node-param',
        'plant',
        'realtime_force_timeout_s:=30.0',
    )
    code = run.wait()
    assert code == 0, run.output()
    loaded = load_run(run.recording)
    assert not loaded.cut_short
    for topic in PER_SAMPLE_TOPICS:
        integrity = loaded.integrity[topic]
        assert integrity.complete, integrity.describe()
        assert loaded.messages_per_topic[topic] == 3000, topic  # 1000 per second, no gap
    assert loaded.recorder_summary['topics']['/plant/timing']['messages'] >= 2  # once a second
    assert np.all(np.isfinite(loaded.result.control_n))
    plant_log = run.plant_log.read_text(encoding='utf-8')
    assert run.plant_log.name == ('loop.out' if layout == 'composed' else 'plant.out')
    assert 'realtime run of example_5_1 done: 3000 samples' in plant_log
    print('\n' + next(line for line in plant_log.splitlines() if 'done:' in line))
    assert_nothing_left(run)


# ---------------------------------------------------------------------------- interrupts


@pytest.mark.parametrize(
    'signal_number', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=['INT', 'TERM', 'HUP']
)
def test_a_signal_mid_run_leaves_a_finished_recording_and_no_process(tmp_path, signal_number):
    run = Experiment(tmp_path, '--duration', '60')
    run.wait_for_progress()  # 5 s into the run: well under way (60 s take about 25 s)
    run.process.send_signal(signal_number)
    code = run.wait(30.0)
    assert code == 128 + signal_number, run.output()
    loaded = load_run(run.recording)
    assert not loaded.cut_short and loaded.recorder_summary['finished'] is True
    recorded = loaded.result
    n = recorded.control_n.size
    assert 1000 < n < 60_000, n  # stopped mid-run
    offline = simulate(recorded.scenario, duration_s=n * recorded.scenario.plant.sample_period_s)
    answered = np.isfinite(recorded.control_n)
    assert answered[: n - 1].all()  # only the last force may be unanswered
    assert np.array_equal(recorded.control_n[answered], offline.control_n[answered])
    assert np.array_equal(recorded.positions_m, offline.positions_m)
    assert_nothing_left(run)
