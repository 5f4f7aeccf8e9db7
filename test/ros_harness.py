"""Test harness for ROS 2 nodes: node subprocesses on an isolated domain, and an in-test graph.

Used by test_nodes.py and test_experiment.py (plain pytest, no launch_testing).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import rclpy
import rclpy.context
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from rcac_friction_ros.nodes import common

START_TIMEOUT_S = 40.0  # three interpreters importing numba and rclpy on two cores
# The in-test recorder keeps every message even when this process is scheduled late: a lockstep
# run is not paced by its recorders (over 3,000 steps/s here), and with the nodes' depth of
# 1000 a reader whose process stalls for 0.3 s would lose the oldest unread samples.
COLLECT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=10_000,
    durability=DurabilityPolicy.VOLATILE,
)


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

    def start(self, module: str, params_file: Path, *overrides: str) -> subprocess.Popen:
        """``python -m rcac_friction_ros.nodes.<module> --ros-args --params-file F -p ...``."""
        command = [sys.executable, '-m', f'rcac_friction_ros.nodes.{module}', '--ros-args']
        command += ['--params-file', str(params_file)]
        for override in overrides:
            command += ['-p', override]
        log = self._tmp_path / f'{module}_{len(self._processes)}.log'
        with log.open('wb') as output:
            process = subprocess.Popen(
                command, env=self.env, stdout=output, stderr=subprocess.STDOUT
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
        message_type = common.run_topic_class(topic)
        self.node.create_subscription(message_type, topic, received.append, COLLECT_QOS, raw=True)
        return received

    def spin_until(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = common.Deadline(timeout_s)
        while not condition():
            if deadline.expired():
                raise AssertionError(f'timed out after {timeout_s:g} s waiting for {what}')
            self.executor.spin_once(timeout_sec=min(0.05, max(0.0, deadline.remaining_s())))

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
