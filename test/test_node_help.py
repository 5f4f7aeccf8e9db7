"""``<node> --help`` / ``-h``: what the node does and its parameters, exit 0, no node started.

Each node executable runs as a user starts it (the venv's console script, nodes/startup.py) in
an empty working directory with a ROS log directory of its own: the help must list every
parameter of the node's declaration (type, default, allowed values), point to the scenario
keys where the node declares them, be plain text of at most 79 columns, and leave both
directories empty (no rclpy.init: rcl writes its log file there; no recording started). After
``--ros-args`` a ``--help`` is ROS 2's own argument and reaches rcl.
"""

from __future__ import annotations

import importlib
import inspect
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rcac_friction_ros.nodes import parameter_docs

BIN = Path(sys.executable).parent
# The help imports rclpy, numba and the node modules (1-3 s here, 7 s at load 9), no more
HELP_BOUND_S = 30.0
MARKUP = ('``', ':func:', ':mod:', ':class:', ':meth:', ':data:')
MODULES = {
    'plant_simulator': 'plant_node',
    'rcac_controller': 'controller_node',
    'command_generator': 'command_node',
    'mcap_recorder': 'recorder_node',
    'mcap_replay': 'replay_node',
    'live_view': 'live_view_node',
}
SCENARIO_NODES = ('plant_simulator', 'rcac_controller', 'command_generator', 'mcap_recorder')


def _run(tmp_path: Path, *args: str) -> tuple[subprocess.CompletedProcess, float]:
    work = tmp_path / 'work'
    work.mkdir(exist_ok=True)
    env = {**os.environ, 'ROS_LOG_DIR': str(tmp_path / 'ros_log'), 'ROS_DOMAIN_ID': '101'}
    started_s = time.monotonic()
    done = subprocess.run(
        [str(BIN / args[0]), *args[1:]],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=HELP_BOUND_S * 2,
        check=False,
    )
    return done, time.monotonic() - started_s


def _declared(executable: str) -> list[tuple[str, str]]:
    """(name, type) of every parameter the node declares besides the scenario keys."""
    module = importlib.import_module(f'rcac_friction_ros.nodes.{MODULES[executable]}')
    rows = parameter_docs._rows(module.NODE_NAME, module.PARAMETERS)
    return [(name, type_name) for name, type_name, *_ in rows]


@pytest.mark.parametrize('flag', ['--help', '-h'])
@pytest.mark.parametrize('executable', sorted(MODULES))
def test_node_help_lists_its_parameters_and_starts_nothing(tmp_path, executable, flag):
    done, elapsed_s = _run(tmp_path, executable, flag)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ''
    text = done.stdout
    assert text.startswith(f'usage: {executable} [-h]\n'), text
    module = importlib.import_module(f'rcac_friction_ros.nodes.{MODULES[executable]}')
    summary = inspect.cleandoc(module.__doc__).split('\n\n')[0]
    words = ' '.join(text.split())  # a phrase may wrap
    assert parameter_docs._plain(summary) in words
    for name, type_name in _declared(executable):
        assert f'\n  {name} ({type_name}, default ' in text, f'{name} not listed:\n{text}'
    assert words.count('allowed: ') >= len(_declared(executable))
    assert ('docs/scenario_schema.md' in words) == (executable in SCENARIO_NODES)
    for mark in MARKUP:
        assert mark not in text, f'{mark!r} in\n{text}'
    longest = max(text.splitlines(), key=len)
    assert len(longest) < 80, f'a line of {len(longest)} columns: {longest!r}'
    assert not (tmp_path / 'ros_log').exists() or not any((tmp_path / 'ros_log').iterdir())
    assert list((tmp_path / 'work').iterdir()) == []  # the recorder's default bag: not there
    assert elapsed_s < HELP_BOUND_S


def test_help_after_ros_args_is_ros_s_own(tmp_path):
    done, _ = _run(tmp_path, 'mcap_replay', '--ros-args', '--help')
    assert 'usage:' not in done.stdout
    assert done.returncode == 1 and "cannot start: ['--help']" in done.stderr, done.stderr


def test_help_of_a_node_module_run_with_python_m_starts_nothing(tmp_path):
    work = tmp_path / 'work'
    work.mkdir()
    done = subprocess.run(
        [sys.executable, '-m', 'rcac_friction_ros.nodes.recorder_node', '--help'],
        cwd=work,
        env={**os.environ, 'ROS_LOG_DIR': str(tmp_path / 'ros_log')},
        capture_output=True,
        text=True,
        timeout=HELP_BOUND_S * 2,
        check=False,
    )
    assert done.returncode == 0 and done.stdout.startswith('usage: mcap_recorder [-h]\n')
    assert list(work.iterdir()) == [] and not (tmp_path / 'ros_log').exists()
