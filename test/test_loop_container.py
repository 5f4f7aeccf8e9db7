"""The composed layout (nodes/loop_container.py) and ``--rt-priority`` (nodes/realtime.py)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from conftest import allocate_domain_id
from ros_harness import (
    START_TIMEOUT_S,
    WORLD_EVENTS,
    Experiment,
    Launcher,
    assert_nothing_left,
)

from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.interface import exit_codes
from rcac_friction_ros.nodes import realtime, spinning
from rcac_friction_ros.recording import load_run
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

SCENARIO = 'example_5_1'
PATH = resolve_scenario(SCENARIO)
# the container alone, no recorder: each node waits only for its peers of the process
ALONE = (
    'plant_simulator:expected_measurement_subscribers:=1',
    'plant_simulator:expected_ground_truth_subscribers:=0',
    'plant_simulator:expected_timing_subscribers:=0',
    'plant_simulator:expected_clock_subscribers:=1',
    'rcac_controller:expected_force_subscribers:=1',
    'rcac_controller:expected_adaptation_subscribers:=0',
    'command_generator:expected_reference_subscribers:=1',
)
# what is checked is the scheduling, not the timing (a loaded test machine misses deadlines)
NOT_ABOUT_TIMING = (
    'plant_simulator:overload_budget:=1.0',
    'plant_simulator:max_force_n:=1e300',
    'plant_simulator:max_position_m:=1e300',
)


# ----------------------------------------------------------------------------- unit parts


@pytest.mark.parametrize(
    ('argv', 'priority'),
    [
        ([], 0),
        (['--rt-priority', '40'], 40),
        (['--rt-priority=1'], 1),
        (['--ros-args', '--rt-priority', '40'], 0),  # after --ros-args: ROS's, not ours
    ],
)
def test_the_priority_option_is_read_before_ros_args(argv, priority):
    assert realtime.priority_from_argv(argv) == priority


@pytest.mark.parametrize('value', ['0', '100', 'high', ''])
def test_a_bad_priority_is_refused_with_the_allowed_range(value):
    with pytest.raises(realtime.PriorityOptionError, match=r'allowed --rt-priority N, N an '):
        realtime.priority_from_argv(['--rt-priority', value] if value else ['--rt-priority'])


def test_prefault_writes_every_page_and_keeps_the_values():
    values = np.arange(100_000, dtype=float)
    assert realtime.prefault([values, np.zeros(0)]) == values.nbytes
    assert np.array_equal(values, np.arange(100_000, dtype=float))


def test_a_compile_runs_under_the_normal_scheduler_and_the_priority_comes_back():
    if realtime.request_fifo(5) is not None:
        pytest.fail('SCHED_FIFO refused: the tests run as root, where it is permitted')
    try:
        assert realtime.fifo_priority() == 5
        with realtime.normal_scheduling():
            assert realtime.fifo_priority() == 0
        assert realtime.fifo_priority() == 5
    finally:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


# -------------------------------------------------------------------------- the container


def test_composed_lockstep_run_equals_the_offline_engine_to_the_last_bit(tmp_path):
    run = Experiment(tmp_path, '--layout', 'composed', '--duration', '3')
    code = run.wait()
    assert code == 0, run.output()
    assert run.plant_log.name == 'loop.out'
    assert f'[run] {SCENARIO}, lockstep, composed' in run.log.read_text(encoding='utf-8')
    loaded = load_run(run.recording)
    assert loaded.complete, loaded.problems()
    recorded = loaded.result
    offline = simulate(load_scenario(PATH), duration_s=3.0)
    assert np.array_equal(recorded.control_n, offline.control_n)
    assert np.array_equal(recorded.positions_m, offline.positions_m)
    assert np.array_equal(recorded.command_m, offline.command_m)
    assert np.array_equal(recorded.final_theta, offline.final_theta)
    assert '(bit-identical)' in run.log.read_text(encoding='utf-8')
    log = run.plant_log.read_text(encoding='utf-8')
    for node in ('plant_simulator', 'rcac_controller', 'command_generator'):
        assert f'[{node}]: ready after' in log  # three nodes, their own names, one process
    assert_nothing_left(run)


def test_composed_lockstep_run_with_events_and_a_delay_equals_the_offline_engine(tmp_path):
    # a change for each of the three nodes of the process, a one-sample computation delay
    document = yaml.safe_load(PATH.read_text(encoding='utf-8'))
    parameters = document['/**']['ros__parameters']
    parameters['scenario']['events'] = WORLD_EVENTS
    parameters['loop'] = {'actuation_delay_samples': 1}
    path = tmp_path / 'with_events.yaml'
    path.write_text(yaml.safe_dump(document, sort_keys=False), encoding='utf-8')
    run = Experiment(tmp_path, '--layout', 'composed', '--duration', '1', scenario=str(path))
    code = run.wait()
    assert code == 0, run.output()
    loaded = load_run(run.recording)
    assert loaded.complete, loaded.problems()
    scenario = load_scenario(path)
    recorded = loaded.result
    assert recorded.scenario.events == scenario.events  # as applied: from /rcac/changes
    assert sorted((c.sample, c.node) for c in loaded.changes) == [
        (300, 'plant_simulator'),
        (450, 'command_generator'),
        (600, 'rcac_controller'),
        (800, 'rcac_controller'),
    ]
    offline = simulate(scenario, duration_s=1.0)
    assert np.array_equal(recorded.control_n, offline.control_n)
    assert np.array_equal(recorded.positions_m, offline.positions_m)
    assert np.array_equal(recorded.command_m, offline.command_m)
    assert np.array_equal(recorded.final_theta, offline.final_theta)
    assert '(bit-identical)' in run.log.read_text(encoding='utf-8')  # --compare-offline
    assert_nothing_left(run)


def test_a_killed_container_ends_the_run_with_its_status_and_a_finished_recording(tmp_path):
    run = Experiment(tmp_path, '--layout', 'composed', '--duration', '60')
    run.wait_for_progress(at_least_samples=1001)
    pid = next(
        pid
        for pid in run.node_processes()
        if b'loop_container' in open(f'/proc/{pid}/cmdline', 'rb').read()
    )
    os.kill(pid, 9)
    code = run.wait(30.0)
    output = run.output()
    assert code == 128 + 9, output  # the plant's death, as in the processes layout
    assert 'the loop (plant, controller, command) exited with status 137' in output
    loaded = load_run(run.recording)  # the recorder finished its file
    assert loaded.recorder_summary['finished'] is True
    assert loaded.result.control_n.size > 1000
    assert_nothing_left(run)


def _threads_fifo(pid: int) -> dict[str, int]:
    """Each thread of ``pid`` (tid and name): its scheduling policy."""
    policies = {}
    for tid in os.listdir(f'/proc/{pid}/task'):
        name = open(f'/proc/{pid}/task/{tid}/comm', encoding='ascii').read().strip()
        policies[f'{tid} {name}'] = os.sched_getscheduler(int(tid))
    return policies


def _locked_kb(pid: int) -> int:
    status = open(f'/proc/{pid}/status', encoding='ascii').read()
    return int(re.search(r'VmLck:\s+(\d+) kB', status).group(1))


def _wait_for_line(launcher: Launcher, process, text: str) -> str:
    deadline = spinning.Deadline(START_TIMEOUT_S)
    while text not in (output := launcher.output(process)):
        assert process.poll() is None, output
        assert not deadline.expired(), output
        time.sleep(0.05)  # polling a condition with a deadline
    return output


def test_rt_priority_puts_every_thread_of_the_container_under_sched_fifo(tmp_path):
    launcher = Launcher(tmp_path, allocate_domain_id())
    try:
        loop = launcher.start(
            'loop_container',
            PATH,
            '--rt-priority=10',
            'mode:=realtime',
            'use_sim_time:=false',
            'duration_s:=60.0',
            *ALONE,
            *NOT_ABOUT_TIMING,
        )
        _wait_for_line(launcher, loop, 'memory locked')
        policies = _threads_fifo(loop.pid)
        # the middleware's threads too: they were created after the policy was set
        assert len(policies) > 5 and set(policies.values()) == {os.SCHED_FIFO}, repr(policies)
        assert _locked_kb(loop.pid) > 50_000  # the interpreter, numba, rclpy: all locked
        loop.send_signal(2)
        assert loop.wait(timeout=30.0) == exit_codes.OK, launcher.output(loop)
    finally:
        launcher.stop_all()


def test_a_refused_rt_priority_warns_once_and_the_run_goes_on(tmp_path):
    launcher = Launcher(tmp_path, allocate_domain_id())
    log = tmp_path / 'refused.log'
    command = [
        'setpriv',
        '--bounding-set',
        '-sys_nice,-ipc_lock',  # root without the two capabilities: a user's limits
        sys.executable,
        '-m',
        'rcac_friction_ros.nodes.loop_container',
        '--rt-priority',
        '10',
        '--ros-args',
        '--params-file',
        str(PATH),
        '-p',
        'duration_s:=1.0',
        '-p',
        'use_sim_time:=true',
    ]
    for override in ALONE:
        command += ['-p', override]
    with log.open('wb') as output:
        process = subprocess.run(
            command,
            env=launcher.env,
            stdout=output,
            stderr=subprocess.STDOUT,
            timeout=START_TIMEOUT_S * 2,
            check=False,
        )
    text = log.read_text(encoding='utf-8')
    assert process.returncode == exit_codes.OK, text
    assert text.count('--rt-priority 10: SCHED_FIFO 10 refused (Operation not permitted)') == 1
    assert 'lockstep run of example_5_1 done: 1000 samples' in text
