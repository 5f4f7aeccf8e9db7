"""The fault table of docs/ros_interface.md, row by row, through real node processes.

Each test injects one fault into running nodes (SIGKILL, a silent peer, garbage on a topic, an
overload, a diverging loop, a signal, a vanished supervisor) on a domain of its own and checks
what the table promises: who detects it, within which bound, what each node does, the exit
status, what the run keeps. Synchronisation is by waiting on conditions with deadlines; the
detection times are printed (pytest -s) for the record.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from ros_harness import RUN_TIMEOUT_S, Experiment, Graph, Launcher
from ros_harness import assert_nothing_left as assert_nothing_left_of
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from rcac_friction_ros.core import loop
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.interface import exit_codes, summary
from rcac_friction_ros.interface import topics as run_topics
from rcac_friction_ros.nodes import ros_topics, sim_clock, spinning
from rcac_friction_ros.recording import load_run
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

PATH = resolve_scenario('example_5_1')
SCENARIO = load_scenario(PATH)
PERIOD_NS = loop.sample_period_ns(SCENARIO.plant.sample_period_s)
EXIT_BOUND_S = 15.0  # from a fault to the plant's exit: the timeout, then the ack wait (2 s)
# until a run is under way: three or four interpreters start, and with an empty numba cache each
# compiles its kernels first (ros_harness.COLD_START_S: the controller ready after 58 s at load
# 9, measured), then the plant's discovery
RUN_START_S = RUN_TIMEOUT_S
# realtime tests of something else than timing: a loaded test machine misses deadlines, and its
# realtime loop can diverge (issue 9); the budget and the bounds have tests of their own
NOT_ABOUT_TIMING = ('overload_budget:=1.0', 'max_force_n:=1e300', 'max_position_m:=1e300')
# realtime runs whose subject is not the controller's silence: on a loaded 2-core machine a
# controller (or this test's answering graph) starved for the default 50 ms is realtime
# overload, not what those tests check; the silence test itself keeps 50 ms
PATIENT_REALTIME = 'realtime_force_timeout_s:=5.0'
# the controller of a realtime silence test at SCHED_FIFO (where permitted, else a warning):
# a controller that falls behind on a loaded machine leaves its Fast DDS shared-memory port
# full when it is killed, and the plant's next publish then waits out the port's health check
# (about 1 s, measured 1.003-1.009 s in 2 of 15 loaded runs) before it can see the silence;
# in the restart test such stalls (up to 2 s) left the plant so far behind the command that
# the restarted controller, which has only references ahead of the plant's sample, never
# answered (2 of 29 loaded runs)
REALTIME_PRIORITY = '--rt-priority=20'


def _stamp(k: int):
    return sim_clock.stamp_at(k, PERIOD_NS)


def _sample(stamp) -> int:
    return sim_clock.sample_of(stamp, PERIOD_NS)


def _shared(mode: str, duration_s: float) -> tuple[str, ...]:
    sim_time = 'true' if mode == 'lockstep' else 'false'
    return (f'mode:={mode}', f'duration_s:={duration_s}', f'use_sim_time:={sim_time}')


def _controller(
    launcher: Launcher, mode: str, duration_s: float, *extra: str, force_subscribers: int = 1
):
    """A controller of example_5_1 answering the plant (no recorder); it answers once its
    force publisher has ``force_subscribers`` (the plant, and a collecting test)."""
    return launcher.start(
        'controller_node',
        PATH,
        *_shared(mode, duration_s),
        f'expected_force_subscribers:={force_subscribers}',
        'expected_adaptation_subscribers:=0',
        *extra,
    )


def _loop(launcher: Launcher, mode: str, duration_s: float, *plant: str, controller=()):
    """Command, controller and plant of example_5_1; the in-test graph is no recorder, but
    collects the measurements (the plant waits for it too)."""
    shared = _shared(mode, duration_s)
    command = launcher.start('command_node', PATH, *shared, 'expected_reference_subscribers:=1')
    control = _controller(launcher, mode, duration_s, *controller)
    plant = launcher.start(
        'plant_node',
        PATH,
        *shared,
        'expected_measurement_subscribers:=2',  # the controller and this test
        'expected_ground_truth_subscribers:=0',
        'expected_clock_subscribers:=1',
        'expected_timing_subscribers:=0',
        *plant,
    )
    return command, control, plant


def _summary_of(launcher: Launcher, plant) -> dict:
    values = summary.parse_summary(launcher.output(plant))
    assert values is not None, launcher.output(plant)
    return values


def _kill_and_time_exit(graph: Graph, victim, plant, timeout_s: float = EXIT_BOUND_S) -> float:
    """SIGKILL ``victim``; the wall time until the plant exits (s)."""
    victim.kill()
    killed = time.monotonic()
    graph.spin_until(lambda: plant.poll() is not None, timeout_s, 'the plant to exit')
    return time.monotonic() - killed


# ------------------------------------------------------------------------- silent peers


def test_a_killed_command_stops_the_lockstep_run_naming_the_command(ros):
    launcher, graph = ros
    measurements = graph.collect(run_topics.MEASUREMENT)
    # the plant's force timeout (2 s) beyond the controller's reference timeout (1 s): the
    # controller's report is there when the plant names the silent peer
    command, _, plant = _loop(launcher, 'lockstep', 30.0)
    graph.spin_until(lambda: len(measurements) >= 500, RUN_START_S, 'the run')
    elapsed_s = _kill_and_time_exit(graph, command, plant)
    output = launcher.output(plant)
    assert plant.returncode == exit_codes.PEER_LOST, output
    assert 'rcac_controller reports: no reference within 1 s: the command is silent' in output
    values = _summary_of(launcher, plant)
    assert values[summary.FAULT]['fault'] == 'peer_silent' and values[summary.SAMPLES] < 30_000
    print(f'\nlockstep, command killed: the plant exited {elapsed_s:.2f} s later (timeout 2 s)')


def test_a_killed_controller_stops_the_realtime_run_within_its_timeout(ros):
    launcher, graph = ros
    measurements = graph.collect(run_topics.MEASUREMENT)
    _, controller, plant = _loop(
        launcher,
        'realtime',
        30.0,
        'realtime_force_timeout_s:=0.05',
        *NOT_ABOUT_TIMING,
        controller=(REALTIME_PRIORITY,),
    )
    graph.spin_until(lambda: len(measurements) >= 1000, RUN_START_S, 'the run')
    killed_wall_s = time.time()
    elapsed_s = _kill_and_time_exit(graph, controller, plant)
    output = launcher.output(plant)
    assert plant.returncode == exit_codes.PEER_LOST, output
    assert 'no valid force for' in output and 'silent peer: the controller' in output
    # detected by the plant's own clock: the wall time stamp of its log line
    line = next(line for line in output.splitlines() if 'peer_silent at sample' in line)
    detected_s = float(line.split('[')[2].split(']')[0]) - killed_wall_s
    assert detected_s < 1.0, line  # the timeout is 50 ms; the rest is scheduling
    print(
        f'\nrealtime, controller killed: detected {detected_s * 1e3:.0f} ms later (timeout '
        f'50 ms), the plant exited {elapsed_s:.2f} s later'
    )


# ---------------------------------------------------------------------------------- resume


def test_a_restarted_controller_resumes_a_lockstep_run_that_waits(ros):
    launcher, graph = ros
    measurements = graph.collect(run_topics.MEASUREMENT)
    forces = graph.collect(run_topics.FORCE)
    plant_settings = ('force_timeout_s:=0.5', 'on_silence:=wait')
    _, controller, plant = _loop(launcher, 'lockstep', 5.0, *plant_settings)
    graph.spin_until(lambda: len(measurements) >= 300, RUN_START_S, 'the run')
    controller.kill()
    controller.wait()
    graph.spin_until(
        lambda: 'peer_silent' in launcher.output(plant), 10.0, 'the plant to see the silence'
    )
    stopped_at = len(measurements)
    # restarted; it waits for this test's force collector too, which checks its every force
    _controller(launcher, 'lockstep', 5.0, force_subscribers=2)
    graph.spin_until(lambda: plant.poll() is not None, RUN_START_S + 30, 'the plant to end')
    output = launcher.output(plant)
    assert plant.returncode == 0, output
    assert 'sent again (resume: ' in output and 'peer_resumed' in output
    values = _summary_of(launcher, plant)
    # the lockstep plant steps only on a valid force: all 5000 samples were answered
    assert values[summary.SAMPLES] == 5000 and values[summary.FAULT] is None
    resumed = int(output.split('peer_resumed at sample ')[1].split(':')[0])
    answered = {_sample(deserialize_message(data, WrenchStamped).header.stamp) for data in forces}
    # the new controller's forces, every one (what the killed one had in flight may be lost)
    assert set(range(resumed, 5000)) <= answered
    print(f'\nlockstep: controller restarted at sample {stopped_at}; the run completed')


def test_a_realtime_run_whose_command_comes_up_last_starts_when_it_is_there(ros):
    """Plant and controller up first: the controller answers nothing before the command's
    first reference, so the plant's clock (which waits for force(0)) does not start without it
    and the run is complete from sample 0."""
    launcher, graph = ros
    measurements = graph.collect(run_topics.MEASUREMENT)
    shared = _shared('realtime', 2.0)
    _controller(launcher, 'realtime', 2.0)
    plant = launcher.start(
        'plant_node',
        PATH,
        *shared,
        'expected_measurement_subscribers:=2',
        'expected_ground_truth_subscribers:=0',
        'expected_clock_subscribers:=1',
        'expected_timing_subscribers:=0',
        *NOT_ABOUT_TIMING,
        PATIENT_REALTIME,
    )
    graph.spin_until(
        lambda: 'a force for sample 0' in launcher.output(plant),
        RUN_START_S,
        'the plant to report that it waits for force(0)',  # every 5 s while it waits
    )
    assert len(measurements) == 1 and plant.poll() is None  # sample 0 is held
    launcher.start('command_node', PATH, *shared, 'expected_reference_subscribers:=1')
    graph.spin_until(lambda: plant.poll() is not None, RUN_START_S + 30, 'the plant to end')
    output = launcher.output(plant)
    assert plant.returncode == 0, output
    values = _summary_of(launcher, plant)
    assert values[summary.SAMPLES] == 2000 and values[summary.FAULT] is None, output


def test_a_restarted_controller_resumes_a_realtime_run_after_the_fault_force(ros):
    launcher, graph = ros
    measurements = graph.collect(run_topics.MEASUREMENT)
    fault_events = graph.collect(run_topics.EVENTS)
    plant_settings = ('on_silence:=wait', 'fault_force_n:=0.0', *NOT_ABOUT_TIMING)
    _, controller, plant = _loop(
        launcher, 'realtime', 40.0, *plant_settings, controller=(REALTIME_PRIORITY,)
    )
    graph.spin_until(lambda: len(measurements) >= 1000, RUN_START_S, 'the run')
    controller.kill()
    controller.wait()

    def reported(fault: str) -> bool:
        """The plant reported ``fault`` (the controllers report their own)."""
        plant_events = (json.loads(deserialize_message(d, String).data) for d in fault_events)
        return any(e['node'] == 'plant_simulator' and e['fault'] == fault for e in plant_events)

    graph.spin_until(lambda: reported('fault_force'), 5.0, 'the fault force')
    _controller(launcher, 'realtime', 40.0, REALTIME_PRIORITY)  # restarted
    graph.spin_until(lambda: reported('peer_resumed'), RUN_START_S, 'the forces to resume')
    resumed_at = len(measurements)
    plant.send_signal(signal.SIGINT)  # enough seen: stop the run early
    graph.spin_until(lambda: plant.poll() is not None, 10.0, 'the plant to stop')
    values = _summary_of(launcher, plant)
    assert values[summary.FAULT_FORCE_STEPS] > 100 and values[summary.FAULT] is None
    print(
        f'\nrealtime: {values[summary.FAULT_FORCE_STEPS]} steps with the fault force, forces '
        f'back near sample {resumed_at}'
    )


# ------------------------------------------------------------------------------ bad input


def _truncated(message) -> bytes:
    """The first 10 bytes: the encapsulation header and part of the stamp."""
    return serialize_message(message)[:10]


def _joint_state(k_stamp, positions) -> JointState:
    msg = JointState(name=[f'mass_{i + 1}' for i in range(len(positions))], position=positions)
    msg.header.stamp = k_stamp
    return msg


def _garbage(next_k: int, answered_k: int) -> dict[str, list[bytes]]:
    """Bad messages for each input topic of a lockstep run at sample ``next_k``."""
    future = sim_clock.stamp_at(2_000_000_000_000, PERIOD_NS)  # 2e9 s
    off_grid = _stamp(next_k)
    off_grid.nanosec += 1
    reference, force, clock = PointStamped(), WrenchStamped(), Clock()
    garbage = {topic: [] for topic in ('measurement', 'reference', 'force', 'clock')}
    for stamp, value in ((future, 1.0), (off_grid, 1.0), (_stamp(next_k), math.nan)):
        garbage['measurement'].append(serialize_message(_joint_state(stamp, [value])))
        reference.header.stamp = force.header.stamp = clock.clock = stamp
        reference.point.x = force.wrench.force.x = value
        garbage['reference'].append(serialize_message(reference))
        garbage['force'].append(serialize_message(force))
        garbage['clock'].append(serialize_message(clock))
    for positions in ([], [0.1, 0.2, 0.3]):  # ahead of the plant, the wrong length
        garbage['measurement'].append(serialize_message(_joint_state(_stamp(next_k), positions)))
    garbage['measurement'].append(_truncated(_joint_state(_stamp(next_k), [0.0])))
    reference.header.stamp = _stamp(answered_k)  # a second r for an answered sample
    reference.point.x = 99.0
    garbage['reference'] += [serialize_message(reference), _truncated(reference)]
    force.header.stamp = future
    force.wrench.force.x = 1e300  # far from the sample waited for: dropped, not applied
    garbage['force'] += [serialize_message(force), _truncated(force), b'\x00\x01', b'']
    garbage['clock'] += [_truncated(clock), b'\xff' * 3]
    return garbage


def test_garbage_on_every_input_topic_changes_nothing_in_a_lockstep_run(ros):
    """Truncated payloads, far-future and off-grid stamps, NaN, wrong lengths and duplicates
    on measurement, reference, force and /clock, mid-run: every one is dropped and counted,
    and the run equals the offline engine to the last bit."""
    launcher, graph = ros
    measurements = graph.collect(run_topics.MEASUREMENT)
    fault_events = graph.collect(run_topics.EVENTS)
    node = graph.node
    publishers = {
        'measurement': node.create_publisher(
            JointState, run_topics.MEASUREMENT, ros_topics.DATA_QOS
        ),
        'reference': node.create_publisher(
            PointStamped, run_topics.REFERENCE, ros_topics.DATA_QOS
        ),
        'force': node.create_publisher(WrenchStamped, run_topics.FORCE, ros_topics.DATA_QOS),
        'clock': node.create_publisher(Clock, run_topics.CLOCK, ros_topics.CLOCK_QOS),
    }
    duration_s = 4.0
    _, controller, plant = _loop(
        launcher, 'lockstep', duration_s, 'expected_ground_truth_subscribers:=1'
    )
    # every garbage publisher matched with the node it is for (and the measurement one with
    # this test's own subscription) before the run starts: a message sent before that is lost,
    # not dropped, and a lockstep run of 4 s takes 1.5-3 s. The plant waits for the ground
    # truth subscriber created here.
    expected = {'measurement': 2, 'reference': 1, 'force': 1, 'clock': 1}
    graph.spin_until(
        lambda: all(publishers[t].get_subscription_count() >= n for t, n in expected.items()),
        RUN_START_S,
        'the garbage publishers to match',
    )
    assert measurements == []  # the run has not started
    truth = graph.collect(run_topics.GROUND_TRUTH)
    graph.spin_until(lambda: len(measurements) >= 200, RUN_START_S, 'the run')
    last = _sample(deserialize_message(measurements[-1], JointState).header.stamp)
    for topic, payloads in _garbage(last + 1, last - 1).items():
        for payload in payloads:
            publishers[topic].publish(payload)
    graph.spin_until(lambda: plant.poll() is not None, RUN_START_S + 30, 'the plant to end')
    output = launcher.output(plant)
    assert plant.returncode == 0, output
    n = int(round(duration_s / SCENARIO.plant.sample_period_s))
    graph.spin_until(lambda: len(truth) >= n, 10.0, 'the ground truth')
    offline = simulate(SCENARIO, duration_s=duration_s)
    recorded = {}
    for data in truth:
        msg = deserialize_message(data, JointState)
        recorded[_sample(msg.header.stamp)] = msg.position[0]
    assert sorted(recorded) == list(range(n))
    assert np.array_equal([recorded[k] for k in range(n)], offline.positions_m[:, 0])
    dropped = _summary_of(launcher, plant)[summary.DROPPED_FORCES]
    assert dropped.get('malformed', 0) >= 2 and dropped.get('out_of_window', 0) >= 2, dropped
    assert dropped.get('off_grid') and dropped.get('non_finite'), dropped
    expected_reports = {
        ('rcac_controller', reason)
        for reason in ('malformed', 'non_finite', 'off_grid', 'out_of_window', 'wrong_length')
    } | {('rcac_controller', 'duplicate'), ('command_generator', 'malformed')}

    def reported() -> set:
        return {
            (event['node'], event['fault'])
            for event in (json.loads(deserialize_message(d, String).data) for d in fault_events)
        }

    # the nodes report independently: wait for every expected report, not for a count of them
    graph.spin_until(
        lambda: expected_reports <= reported(),
        10.0,
        lambda: f'the fault events; still missing: {expected_reports - reported()}',
    )
    assert controller.poll() is None  # alive


def _answer_measurements(graph: Graph, force_n, samples: int | None = None):
    """This test as the controller: every measurement (the first ``samples``) answered with
    ``force_n()`` N; the force publisher and the samples answered."""
    force_pub = graph.node.create_publisher(WrenchStamped, run_topics.FORCE, ros_topics.DATA_QOS)
    answered = []

    def answer(msg: JointState) -> None:
        if samples is not None and len(answered) >= samples:
            return
        force = WrenchStamped()
        force.header.stamp = msg.header.stamp
        force.wrench.force.x = force_n()
        force_pub.publish(force)
        answered.append(_sample(msg.header.stamp))

    graph.node.create_subscription(JointState, run_topics.MEASUREMENT, answer, ros_topics.DATA_QOS)
    return force_pub, answered


def test_realtime_far_future_force_is_dropped_and_a_huge_force_stops_the_run(ros):
    launcher, graph = ros
    huge = []
    force_pub, answered = _answer_measurements(graph, lambda: 1e300 if huge else 1.0)
    plant = launcher.start(
        'plant_node',
        PATH,
        'mode:=realtime',
        'duration_s:=20.0',
        'overload_budget:=1.0',
        PATIENT_REALTIME,
        'expected_measurement_subscribers:=1',
        'expected_ground_truth_subscribers:=0',
        'expected_timing_subscribers:=0',
    )
    graph.spin_until(lambda: len(answered) >= 500, RUN_START_S, 'the run')
    future = WrenchStamped()
    future.header.stamp = sim_clock.stamp_at(2_000_000_000_000, PERIOD_NS)
    future.wrench.force.x = 5.0
    force_pub.publish(future)
    before = len(answered)
    graph.spin_until(lambda: len(answered) >= before + 1000, 10.0, '1 s more')
    huge.append(True)
    graph.spin_until(lambda: plant.poll() is not None, EXIT_BOUND_S, 'the plant to stop')
    output = launcher.output(plant)
    assert plant.returncode == exit_codes.DIVERGED, output
    assert 'beyond max_force_n 100000 N: not applied' in output
    # the far-future force was dropped and froze nothing: the huge one after it was seen
    values = _summary_of(launcher, plant)
    assert values[summary.DROPPED_FORCES] == {'out_of_window': 1, 'out_of_range': 1}, values


def test_a_diverging_lockstep_run_stops_at_max_position(ros):
    launcher, graph = ros
    _answer_measurements(graph, lambda: 1e4)
    plant = launcher.start(
        'plant_node',
        PATH,
        'duration_s:=10.0',
        'max_position_m:=0.5',
        'expected_measurement_subscribers:=1',
        'expected_ground_truth_subscribers:=0',
        'expected_clock_subscribers:=0',
    )
    graph.spin_until(lambda: plant.poll() is not None, RUN_START_S + 10, 'the plant to stop')
    output = launcher.output(plant)
    assert plant.returncode == exit_codes.DIVERGED, output
    assert 'beyond max_position_m 0.5 m' in output
    assert _summary_of(launcher, plant)[summary.SAMPLES] < 10_000


def test_realtime_overload_beyond_the_budget_stops_the_run(ros):
    """Every sample a deadline miss (a 1 ns tolerance), and all but sample 0 unanswered: the
    first budget window ends the run."""
    launcher, graph = ros
    plant = launcher.start(
        'plant_node',
        PATH,
        'mode:=realtime',
        'duration_s:=20.0',
        'deadline_tolerance_s:=0.000000001',
        'budget_window_s:=0.2',
        'realtime_force_timeout_s:=100.0',  # only sample 0 is answered: no silence here
        'expected_measurement_subscribers:=1',
        'expected_ground_truth_subscribers:=0',
        'expected_timing_subscribers:=0',
    )
    _answer_measurements(graph, lambda: 0.0, samples=1)  # sample 0 starts the clock
    graph.spin_until(lambda: plant.poll() is not None, RUN_START_S + 10, 'the plant to stop')
    output = launcher.output(plant)
    assert plant.returncode == exit_codes.OVERLOAD, output
    # samples 1 .. 199 unanswered: 199 missing forces, and every sample a deadline miss
    assert 'deadline misses and 199 missing forces in the last 200 samples, budget 5.0%' in output
    assert 190 <= _summary_of(launcher, plant)[summary.SAMPLES] <= 210


# -------------------------------------------------------------------- signals, supervisor


def test_sighup_stops_a_node_cleanly_and_a_vanished_supervisor_too(ros):
    launcher, graph = ros
    supervisor = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(600)'])
    try:
        watched = launcher.start(
            'command_node', PATH, env={spinning.SUPERVISOR_ENV: str(supervisor.pid)}
        )
        hung_up = launcher.start('controller_node', PATH)
        graph.spin_until(
            lambda: (
                graph.node.count_publishers(run_topics.FORCE) >= 1
                and graph.node.count_publishers(run_topics.REFERENCE) >= 1
            ),
            RUN_START_S,
            'both nodes',
        )
        hung_up.send_signal(signal.SIGHUP)
        supervisor.kill()
        supervisor.wait()
        gone = time.monotonic()
        graph.spin_until(lambda: watched.poll() is not None, 5.0, 'the watching node to exit')
        print(f'\nsupervisor gone: the node exited {time.monotonic() - gone:.2f} s later')
        graph.spin_until(lambda: hung_up.poll() is not None, 5.0, 'the hung-up node to exit')
    finally:
        supervisor.kill()
    assert watched.returncode == 0 and hung_up.returncode == 0
    assert f'supervisor (pid {supervisor.pid}) is gone' in launcher.output(watched)


# ---------------------------------------------------------------- run_experiment.sh, faults


def _pid_of(run: Experiment, executable: str) -> int:
    for pid in run.node_processes():
        try:
            command = open(f'/proc/{pid}/cmdline', 'rb').read()
        except OSError:
            continue
        if executable.encode() in command:
            return pid
    raise AssertionError(f'no {executable} process:\n{run.output()}')


@pytest.mark.parametrize(
    ('node', 'executable', 'mode'),
    [
        ('controller', 'rcac_controller', 'lockstep'),
        ('command', 'command_generator', 'lockstep'),
        ('recorder', 'mcap_recorder', 'lockstep'),
    ],
)
def test_run_experiment_ends_when_a_node_dies_naming_it(tmp_path, node, executable, mode):
    # the overload budget off: a loaded test machine may exceed it (tested above)
    budget = ('--node-param', 'plant', 'overload_budget:=1.0')
    run = Experiment(tmp_path, '--mode', mode, '--duration', '60', *budget)
    run.wait_for_progress(at_least_samples=1001)  # what the recording is checked to hold
    os.kill(_pid_of(run, executable), signal.SIGKILL)
    killed = time.monotonic()
    code = run.wait(30.0)
    elapsed_s = time.monotonic() - killed
    output = run.output()
    assert code == exit_codes.NODE_DIED, output
    assert f'the {node} node died during the run (killed by signal 9)' in output
    loaded = load_run(run.recording)  # finished by the recorder, or recovered from its file
    assert loaded.result.control_n.size > 1000
    assert_nothing_left_of(run)
    print(f'\n{mode}, {node} killed: run_experiment.sh returned {elapsed_s:.2f} s later')


def test_sigkill_of_run_experiment_takes_every_node_with_it(tmp_path):
    run = Experiment(tmp_path, '--duration', '60')
    run.wait_for_progress()
    run.process.kill()
    run.process.wait()
    gone = time.monotonic()
    deadline = spinning.Deadline(15.0)
    while run.node_processes():
        assert not deadline.expired(), run.output()
        time.sleep(0.05)  # polling a condition with a deadline
    print(f'\nscript SIGKILLed: every node gone {time.monotonic() - gone:.2f} s later')
    loaded = load_run(run.recording)
    assert loaded.recorder_summary['finished'] is True  # the recorder finished its file
    assert_nothing_left_of(run)
