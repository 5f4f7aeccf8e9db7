"""Test harness for ROS 2 nodes: node subprocesses on an isolated domain, an in-test graph, and
``scripts/run_experiment.sh`` runs with what they leave behind.

Used by test_nodes.py, test_experiment.py and test_faults.py (plain pytest, no launch_testing).
"""

from __future__ import annotations

import fcntl
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
import rclpy.context
import rclpy.node
from conftest import allocate_domain_id
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from rcac_friction_ros.nodes import ros_topics, spinning

REPO = Path(__file__).resolve().parents[1]
SCRIPT = REPO / 'scripts' / 'run_experiment.sh'
SCENARIO = 'example_5_1'
SHM = Path('/dev/shm')
# Start-up, measured on this 2-core machine (docs/ros_interface.md, Start-up): with numba's
# cache warm (scripts/test.sh warms it: scripts/ensure_venv.sh runs rcac-warm-up) a node is
# ready 1-3 s after its start, 16 s when four start at once at load 7.5; with an empty cache
# (pytest on a fresh clone) the controller compiles for 16-27 s and is ready 21 s after its
# start at load 2, 58 s at load 9 (the plant 46 s, the recorder, which compiles nothing, 34 s).
COLD_START_S = 58.0
START_TIMEOUT_S = 2.0 * COLD_START_S  # until started nodes are up: a cold start, twice
RUN_TIMEOUT_S = START_TIMEOUT_S + 60.0  # run_experiment.sh: that, a test's run and analysis
# The in-test recorder keeps every message even when this process is scheduled late: a lockstep
# run is not paced by its recorders (over 3,000 steps/s here), and with the nodes' depth of
# 1000 a reader whose process stalls for 0.3 s would lose the oldest unread samples.
COLLECT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=10_000,
    durability=DurabilityPolicy.VOLATILE,
)

WORLD_EVENTS = {
    # the plant: a heavier mass with more friction, and a noisy sensor, from sample 300
    'heavier': {
        'at_sample': 300,
        'plant': {'masses_kg': [1.5], 'measurement_noise_m': 1e-3},
        'friction': {'mass_1': {'coulomb_force_n': 2.0}},
    },
    'retarget': {'at_sample': 450, 'command': {'amplitudes_m': [3.0], 'offset_m': 0.5}},
    'restart': {'at_sample': 600, 'controller': {'reset': True}},
    'freeze': {'at_s': 0.8, 'controller': {'adaptation': False}},
}
"""A world that changes mid-run (core/events.py): a change for each node."""


class Launcher:
    """Starts nodes as subprocesses of this interpreter; :meth:`stop_all` ends every one."""

    def __init__(self, tmp_path: Path, domain_id: int):
        self.env = {
            **os.environ,
            'ROS_DOMAIN_ID': str(domain_id),
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'ROS_LOG_DIR': str(tmp_path / 'ros_log'),
            'RCUTILS_LOGGING_BUFFERED_STREAM': '0',  # log lines reach the file at once
            'PYTHONUNBUFFERED': '1',
        }
        self._tmp_path = tmp_path
        self._processes: list[tuple[subprocess.Popen, Path]] = []

    def start(
        self, module: str, params_file: Path, *overrides: str, env: dict | None = None
    ) -> subprocess.Popen:
        """``python -m rcac_friction_ros.nodes.<module> [OPTION ...] --ros-args --params-file F
        -p ...``, with ``env`` added to the environment: an override starting with ``--``
        (``--rt-priority=20``) is an option of the node, before ``--ros-args``."""
        options = [override for override in overrides if override.startswith('--')]
        command = [sys.executable, '-m', f'rcac_friction_ros.nodes.{module}', *options]
        command += ['--ros-args', '--params-file', str(params_file)]
        for override in overrides:
            if not override.startswith('--'):
                command += ['-p', override]
        log = self._tmp_path / f'{module}_{len(self._processes)}.log'
        with log.open('wb') as output:
            process = subprocess.Popen(
                command, env={**self.env, **(env or {})}, stdout=output, stderr=subprocess.STDOUT
            )
        self._processes.append((process, log))
        return process

    def output(self, process: subprocess.Popen) -> str:
        log = next(path for started, path in self._processes if started is process)
        return log.read_text(encoding='utf-8', errors='replace')

    def report(self) -> None:
        """Print the end of every child's log (pytest shows it when the test fails)."""
        for process, log in self._processes:
            lines = log.read_text(encoding='utf-8', errors='replace').splitlines()
            print(f'--- {log.name} (exit {process.poll()}):', *lines[-15:], sep='\n')

    def stop_all(self) -> None:
        for process, _ in self._processes:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for process, _ in self._processes:
            try:
                process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


class Graph:
    """An in-test node on its own context, spun by hand with deadlines."""

    def __init__(self, domain_id: int):
        self.context = rclpy.context.Context()
        rclpy.init(
            context=self.context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self.node = rclpy.create_node('test_graph', context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def collect(self, topic: str) -> list[bytes]:
        """Every message of ``topic`` as CDR bytes (cheap enough to keep up at 1 kHz)."""
        received: list[bytes] = []
        message_type = ros_topics.run_topic_class(topic)
        self.node.create_subscription(message_type, topic, received.append, COLLECT_QOS, raw=True)
        return received

    def spin_until(
        self, condition: Callable[[], bool], timeout_s: float, what: str | Callable[[], str]
    ) -> None:
        """Spin until ``condition()``; ``what`` (or what it returns at the timeout) names it."""
        deadline = spinning.Deadline(timeout_s)
        while not condition():
            if deadline.expired():
                waited_for = what() if callable(what) else what
                raise AssertionError(f'timed out after {timeout_s:g} s waiting for {waited_for}')
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline.remaining_s())))

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


class Experiment:
    """One ``run_experiment.sh`` process writing to ``out``; its output in ``out.log``."""

    def __init__(self, tmp_path: Path, *args: str, scenario: str = SCENARIO):
        self.out = tmp_path / 'run'
        self.log = tmp_path / 'run.log'
        self.started_ns = time.time_ns()
        self.domain_id = allocate_domain_id()  # the run's: a test-side client uses it too
        env = {**os.environ, 'ROS_DOMAIN_ID': str(self.domain_id)}
        with self.log.open('wb') as output:
            self.process = subprocess.Popen(
                ['bash', str(SCRIPT), scenario, '--out', str(self.out), *args],
                env=env,
                stdout=output,
                stderr=subprocess.STDOUT,
            )

    def output(self) -> str:
        text = self.log.read_text(encoding='utf-8', errors='replace')
        for log in sorted((self.out / 'logs').glob('*.out')):
            tail = log.read_text(encoding='utf-8', errors='replace').splitlines()[-10:]
            text += f'\n--- {log.name}:\n' + '\n'.join(tail)
        return text

    def wait(self, timeout_s: float = RUN_TIMEOUT_S) -> int:
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            raise AssertionError(f'run_experiment.sh still running:\n{self.output()}') from None

    @property
    def plant_log(self) -> Path:
        """The plant's log: its own process's (``--layout processes``), or the loop
        container's (``composed``, the realtime default)."""
        logs = self.out / 'logs'
        return logs / 'loop.out' if (logs / 'loop.out').exists() else logs / 'plant.out'

    def wait_for_progress(self, at_least_samples: int = 0) -> None:
        """Until the plant logs a progress line (every 5 s of the run) at sample
        ``at_least_samples`` or later: on a loaded machine the first may come early in it."""
        deadline = spinning.Deadline(RUN_TIMEOUT_S)
        while not self._progress_at(self.plant_log, at_least_samples):
            assert self.process.poll() is None, self.output()
            assert not deadline.expired(), self.output()
            time.sleep(0.05)  # polling a condition with a deadline

    @staticmethod
    def _progress_at(plant_log: Path, samples: int) -> bool:
        if not plant_log.exists():
            return False
        reached = re.findall(r'progress: sample (\d+) of', plant_log.read_text(errors='replace'))
        return bool(reached) and int(reached[-1]) >= samples

    @property
    def recording(self) -> Path:
        return self.out / 'recording'

    def node_processes(self) -> list[int]:
        """Live processes started for this run: their ROS_LOG_DIR is the run's log directory."""
        marker = f'ROS_LOG_DIR={self.out / "logs"}'.encode()
        found = []
        for proc in Path('/proc').iterdir():
            if not proc.name.isdigit():
                continue
            try:
                environ = (proc / 'environ').read_bytes().split(b'\0')
            except OSError:  # gone meanwhile, or not ours to read
                continue
            if marker in environ:
                found.append(int(proc.name))
        return found


def _segment_in_use(lock_file: Path) -> bool:
    """Fast DDS holds an flock on ``<segment>_el`` while a process uses the segment."""
    try:
        descriptor = os.open(lock_file, os.O_RDWR)
    except OSError:
        return True  # removed meanwhile: not a leak
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    else:
        fcntl.flock(descriptor, fcntl.LOCK_UN)
        return False
    finally:
        os.close(descriptor)


def _leaked_segments(since_ns: int) -> list[str]:
    """Fast DDS segments created since ``since_ns`` that no live process uses."""
    leaked = []
    for lock_file in SHM.glob('fastrtps_*_el'):
        try:
            created_ns = lock_file.stat().st_mtime_ns
        except FileNotFoundError:
            continue
        if created_ns >= since_ns and not _segment_in_use(lock_file):
            leaked.append(lock_file.name[: -len('_el')])
    return sorted(leaked)


def assert_nothing_left(run: Experiment) -> None:
    """No node process of the run alive, no segment of it leaked. Another test's process may
    be between releasing and removing its segment: a leak is what is still there after 5 s."""
    assert run.node_processes() == [], run.output()
    deadline = spinning.Deadline(5.0)
    while (leaked := _leaked_segments(run.started_ns)) and not deadline.expired():
        time.sleep(0.1)  # polling a condition with a deadline
    assert leaked == [], f'leaked /dev/shm segments {leaked}\n{run.output()}'


def params_file_parameters(path: Path) -> dict:
    """What a node started with ``--ros-args --params-file path`` receives (rcl's parser):
    {name: rclpy Parameter}."""
    context = rclpy.context.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context)
    try:
        node = rclpy.node.Node(
            'plant_simulator',
            context=context,
            automatically_declare_parameters_from_overrides=True,
        )
        try:
            names = node.list_parameters([], 0).names
            return {name: node.get_parameter(name) for name in names}
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
