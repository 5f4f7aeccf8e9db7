"""SIGINT / SIGTERM at any moment of a node's life: exit 0, no traceback, nothing left behind.

Every node executable is started as run_experiment.sh and ``ros2 run`` start it (the venv's
console script, nodes/startup.py) and gets each signal at moments chosen by what the process
shows, not by sleeps:

- ``imports``: its stop handlers are in place (``/proc/<pid>/status`` SigCgt has SIGTERM), the
  console script is importing rclpy, numba and the node (1-15 s, by load);
- ``init``: rclpy.init has run (rcl's log file for the process exists in its ``ROS_LOG_DIR``),
  the node declares its parameters and (the command) compiles its one kernel;
- ``compiling``: with an empty numba cache of its own, the first compiled kernel is in it and
  the node is not ready yet (plant and controller: a cold compile of several kernels takes
  2-30 s here, so the signal comes during it);
- ``ready``: the node logged ``ready after``;
- ``running``: 0.5 s after that: the node is in its spin loop (a node alone shows nothing
  there; a delay is the only way).

The moments of one executable run in parallel, each process on a ROS domain of its own. The
same for scripts/run_experiment.sh at the moments before a run (its set-up, the nodes starting,
the recorder recording); test_experiment.py interrupts it mid-run.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conftest import allocate_domain_id
from ros_harness import START_TIMEOUT_S, Experiment, assert_nothing_left

from rcac_friction_ros.nodes import spinning, startup
from rcac_friction_ros.recording.mcap_file import COMPLETE
from rcac_friction_ros.recording.reader import read_raw, scan_recording
from rcac_friction_ros.scenarios import resolve_scenario

BIN = Path(sys.executable).parent
PARAMS = resolve_scenario('example_5_1')
# From the start to 'ready after' on a 2-core machine at load 9 with an empty numba cache: 58 s
# (the controller, ros_harness.COLD_START_S); a moment waits for its state twice that at most.
STATE_TIMEOUT_S = START_TIMEOUT_S
STOP_BOUND_S = 10.0  # run_experiment.sh sends SIGKILL to a node still there after 10 s
RUNNING_AFTER_READY_S = 0.5
READY = re.compile(r'\]: ready after \d+\.\d s \(kernels \d+\.\d s\)$', re.M)
SIGTERM_CAUGHT = 1 << (signal.SIGTERM - 1)  # its bit in /proc/<pid>/status SigCgt
SIGNALS = {'TERM': signal.SIGTERM, 'INT': signal.SIGINT}
MOMENTS = {  # executable -> the moments it has (the recorder and the player compile nothing)
    'plant_simulator': ('imports', 'init', 'compiling', 'ready', 'running'),
    'rcac_controller': ('imports', 'init', 'compiling', 'ready', 'running'),
    'command_generator': ('imports', 'init', 'ready', 'running'),
    'mcap_recorder': ('imports', 'init', 'ready', 'running'),
    'mcap_replay': ('imports', 'init', 'ready', 'running'),
}


@dataclass
class NodeProcess:
    """One node process on a domain of its own, waiting for its moment."""

    executable: str
    moment: str
    signal_name: str
    root: Path
    process: subprocess.Popen = field(init=False)
    sent_s: float | None = None
    ready_at_send: bool | None = None
    exit_s: float | None = None
    ready_seen_s: float | None = None

    @property
    def log_dir(self) -> Path:
        return self.root / 'ros_log'

    @property
    def cache_dir(self) -> Path:
        return self.root / 'numba'

    @property
    def output_path(self) -> Path:
        return self.root / 'output.log'

    @property
    def bag(self) -> Path:
        return self.root / 'bag'

    def start(self, replay_bag: Path) -> None:
        self.root.mkdir(parents=True)
        env = {
            **os.environ,
            'ROS_DOMAIN_ID': str(allocate_domain_id()),
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'ROS_LOG_DIR': str(self.log_dir),
            'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
            'PYTHONUNBUFFERED': '1',
        }
        if self.moment == 'compiling':
            env['NUMBA_CACHE_DIR'] = str(self.cache_dir)  # empty: the node compiles
        command = [str(BIN / self.executable), '--ros-args']
        if self.executable == 'mcap_replay':
            command += ['-p', f'bag:={replay_bag}', '-p', 'wait_for_subscribers:=1']
            command += ['-p', 'subscriber_wait_timeout_s:=600.0']
        else:
            command += ['--params-file', str(PARAMS), '-p', 'use_sim_time:=true']
        if self.executable == 'mcap_recorder':
            command += ['-p', f'output:={self.bag}']
        with self.output_path.open('wb') as output:
            self.process = subprocess.Popen(
                command, env=env, stdout=output, stderr=subprocess.STDOUT
            )

    def output(self) -> str:
        return self.output_path.read_text(encoding='utf-8', errors='replace')

    def _handlers_installed(self) -> bool:
        try:
            status = Path(f'/proc/{self.process.pid}/status').read_text()
        except OSError:
            return False
        caught = next(line for line in status.splitlines() if line.startswith('SigCgt:'))
        return bool(int(caught.split()[1], 16) & SIGTERM_CAUGHT)

    def _initialised(self) -> bool:
        return self.log_dir.is_dir() and any(self.log_dir.iterdir())

    def _compiling(self) -> bool:
        return self.cache_dir.is_dir() and any(self.cache_dir.rglob('*.nbi'))

    def _ready_since_s(self) -> float | None:
        if self.ready_seen_s is None and 'ready after' in self.output():
            self.ready_seen_s = time.monotonic()
        return None if self.ready_seen_s is None else time.monotonic() - self.ready_seen_s

    def due(self) -> bool:
        """Whether its moment has come (or passed: then the state seen is recorded)."""
        ready_s = self._ready_since_s()
        if self.moment == 'imports':
            return self._handlers_installed()
        if self.moment == 'init':
            return self._initialised() or ready_s is not None
        if self.moment == 'compiling':
            return self._compiling() or ready_s is not None
        if self.moment == 'ready':
            return ready_s is not None
        return ready_s is not None and ready_s >= RUNNING_AFTER_READY_S

    def send(self) -> None:
        self.ready_at_send = 'ready after' in self.output()
        self.process.send_signal(SIGNALS[self.signal_name])
        self.sent_s = time.monotonic()

    def describe(self) -> str:
        return f'{self.executable} SIG{self.signal_name} at {self.moment}'


class Processes:
    """What assert_nothing_left needs of a run: the live processes of these nodes, and since
    when to look for leaked shared memory."""

    def __init__(self, nodes: list[NodeProcess], started_ns: int):
        self.nodes = nodes
        self.started_ns = started_ns

    def node_processes(self) -> list[int]:
        markers = {f'ROS_LOG_DIR={node.log_dir}'.encode() for node in self.nodes}
        found = []
        for proc in Path('/proc').iterdir():
            if not proc.name.isdigit():
                continue
            try:
                environ = set((proc / 'environ').read_bytes().split(b'\0'))
            except OSError:
                continue
            if environ & markers:
                found.append(int(proc.name))
        return found

    def output(self) -> str:
        return '\n'.join(f'--- {node.describe()}:\n{node.output()[-3000:]}' for node in self.nodes)


@pytest.fixture(scope='module')
def replay_bag(tmp_path_factory) -> Path:
    """A complete bag of ten measurements (the player waits for a subscriber: it never plays)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from rcac_friction_ros.interface.topics import DEFAULT_TOPICS, MEASUREMENT
    from rcac_friction_ros.recording.writer import RunWriter

    path = tmp_path_factory.mktemp('signals') / 'bag'
    spec = next(spec for spec in DEFAULT_TOPICS if spec.name == MEASUREMENT)
    with RunWriter(path) as writer:
        writer.add_topic(spec)
        for k in range(10):
            message = JointState(name=['mass_1'], position=[0.0])
            message.header.stamp.nanosec = k * 1_000_000
            writer.write(MEASUREMENT, serialize_message(message), k * 1_000_000)
    return path


def _assert_recording_complete(bag: Path) -> None:
    """A recorder that opened its bag finished it: metadata.yaml, every file complete."""
    assert (bag / 'metadata.yaml').is_file(), f'{bag}: no metadata.yaml'
    assert all(scan.state == COMPLETE for scan in scan_recording(bag)), bag
    read_raw(bag)  # the strict reader takes it


@pytest.mark.parametrize('executable', sorted(MOMENTS))
def test_a_signal_at_any_moment_of_a_node_is_a_clean_exit(tmp_path, executable, replay_bag):
    started_ns = time.time_ns()
    nodes = [
        NodeProcess(executable, moment, name, tmp_path / f'{moment}_{name}')
        for moment in MOMENTS[executable]
        for name in SIGNALS
    ]
    for node in nodes:
        node.start(replay_bag)
    deadline = spinning.Deadline(STATE_TIMEOUT_S + STOP_BOUND_S)
    try:
        while any(node.exit_s is None for node in nodes):
            for node in nodes:
                if node.sent_s is None:
                    assert node.process.poll() is None, f'{node.describe()}: exited early\n' + (
                        node.output()
                    )
                    if node.due():
                        node.send()
                elif node.exit_s is None and node.process.poll() is not None:
                    node.exit_s = time.monotonic() - node.sent_s
            assert not deadline.expired(), (
                'not reached or not stopped:\n'
                + Processes([node for node in nodes if node.exit_s is None], started_ns).output()
            )
            time.sleep(0.005)  # polling each process's state with a deadline
    finally:
        for node in nodes:
            if node.process.poll() is None:
                node.process.kill()
                node.process.wait()
    for node in nodes:
        output = node.output()
        print(
            f'{node.describe()}: exit {node.process.returncode} after '
            f'{node.exit_s:.2f} s (ready at the signal: {node.ready_at_send})'
        )
        assert node.process.returncode == 0, f'{node.describe()}\n{output}'
        assert 'Traceback' not in output, f'{node.describe()}\n{output}'
        assert node.exit_s < STOP_BOUND_S, f'{node.describe()}: {node.exit_s:.1f} s\n{output}'
        if node.moment in ('imports', 'compiling'):
            assert not node.ready_at_send, f'{node.describe()}: signalled after ready\n{output}'
        if node.ready_at_send:
            assert READY.search(output), output
        if node.executable == 'mcap_recorder' and node.bag.exists():
            _assert_recording_complete(node.bag)
        if node.executable == 'mcap_recorder' and node.ready_at_send:
            assert node.bag.exists(), f'{node.describe()}: no bag after ready\n{output}'
    assert_nothing_left(Processes(nodes, started_ns))


# ----------------------------------------------------------------------- run_experiment.sh


def _recorder_ready(run: Experiment) -> bool:
    log = run.out / 'logs' / 'recorder.out'
    return log.exists() and 'ready after' in log.read_text(errors='replace')


def _nodes_started(run: Experiment) -> bool:
    return (run.out / 'logs' / 'plant.out').exists()


def _setting_up(run: Experiment) -> bool:
    """The script runs scripts/ensure_venv.sh (the numba warm-up check, 1-3 s)."""
    pid = run.process.pid
    try:
        children = Path(f'/proc/{pid}/task/{pid}/children').read_text().split()
        return any(
            b'ensure_venv.sh' in Path(f'/proc/{child}/cmdline').read_bytes() for child in children
        )
    except OSError:  # the script or its child ended meanwhile
        return False


RUN_MOMENTS = {  # moment -> (what shows it, the signal)
    'set-up': (_setting_up, signal.SIGTERM),
    'nodes starting': (_nodes_started, signal.SIGINT),
    'recorder recording': (_recorder_ready, signal.SIGTERM),
}


def test_run_experiment_interrupted_before_the_run_stops_everything_cleanly(tmp_path):
    runs = {}
    for index, moment in enumerate(RUN_MOMENTS):
        (tmp_path / f'run_{index}').mkdir()
        runs[moment] = Experiment(tmp_path / f'run_{index}', '--duration', '30')
    sent, took_s = {}, {}
    deadline = spinning.Deadline(STATE_TIMEOUT_S + 60.0)
    while len(took_s) < len(runs):
        for moment, run in runs.items():
            shows, signal_number = RUN_MOMENTS[moment]
            if moment not in sent and shows(run):
                run.process.send_signal(signal_number)
                sent[moment] = time.monotonic()
            elif moment in sent and moment not in took_s and run.process.poll() is not None:
                took_s[moment] = time.monotonic() - sent[moment]
        assert not deadline.expired(), f'not reached: {set(runs) - set(sent)}, not stopped: ' + (
            f'{set(sent) - set(took_s)}'
        )
        time.sleep(0.01)  # polling the runs' logs with a deadline
    for moment, run in runs.items():
        code = run.wait(0.0)
        signal_number = RUN_MOMENTS[moment][1]
        print(f'run_experiment.sh, {moment}: exit {code} after {took_s[moment]:.1f} s')
        assert code == 128 + signal_number, f'{moment}\n{run.output()}'
        assert 'Traceback' not in run.output(), f'{moment}\n{run.output()}'
        if moment == 'recorder recording' or run.recording.exists():
            _assert_recording_complete(run.recording)
        for log in sorted((run.out / 'logs').glob('*.out')):
            assert 'Traceback' not in log.read_text(errors='replace'), f'{moment}: {log}'
        assert_nothing_left(run)


def _importlib_callback_frame():
    """A frame like that of importlib's module-lock weakref callback, where an exception is
    only printed ('Exception ignored in') and lost."""
    namespace = {'sys': sys}
    exec(
        compile(
            'def cb():\n    return sys._getframe()\n', '<frozen importlib._bootstrap>', 'exec'
        ),
        namespace,
    )
    return namespace['cb']()


def test_a_stop_signal_inside_an_importlib_callback_is_raised_at_the_next_call():
    """A CI run printed a traceback: SIGTERM during the imports landed in importlib's weakref
    callback, whose exception Python drops. The handler defers it to the next call."""

    calls = []
    try:
        with pytest.raises(startup.StopBeforeStart, match='SIGTERM'):
            with startup.interruptible():
                startup._on_stop_signal(signal.SIGTERM, _importlib_callback_frame())
                calls.append('not raised in the callback')
                calls.append(len('the next call raises'))  # a call into a C function: no event
                json.dumps({})  # a Python function: raised at its call
                calls.append('not reached')
        assert calls == ['not raised in the callback', 20]
        assert sys.gettrace() is None and startup.stop_requested()
    finally:
        startup.STOP.clear()
