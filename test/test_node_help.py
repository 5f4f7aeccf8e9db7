"""``<node> --help`` / ``-h`` and the parameters the nodes declare, against literal expectations.

Each node executable runs as a user starts it (the venv's console script, nodes/startup.py) in
an empty working directory with a ROS log directory of its own: the help must list the node's
parameters (the names below, in order) with type, default and allowed values, point to the
scenario keys where the node declares them, be plain text of at most 79 columns, and leave
both directories empty (no rclpy.init: rcl writes its log file there; no recording started).
After ``--ros-args`` a ``--help`` is ROS 2's own argument and reaches rcl. The loop nodes and
the recorder, built in this process, declare exactly those parameters, with the descriptors
below. The expectations are written out here, not read from nodes/declarations.py.
"""

from __future__ import annotations

import ast
import inspect
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
import rclpy.context
from conftest import allocate_domain_id
from rclpy.parameter import Parameter

from rcac_friction_ros.interface.plain_text import plain_text
from rcac_friction_ros.nodes import declarations
from rcac_friction_ros.recording import writer
from rcac_friction_ros.scenarios import resolve_scenario

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
# The help imports neither rclpy nor numba (test_startup_imports.py): well under 1 s unloaded;
# the bound is for a loaded 2-core machine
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
TOPIC_NAMES = ('measurement_topic', 'ground_truth_topic', 'force_topic', 'timing_topic')
NAMES = {
    'plant_simulator': (
        'mode',
        'duration_s',
        'expected_measurement_subscribers',
        'expected_ground_truth_subscribers',
        'expected_clock_subscribers',
        'expected_timing_subscribers',
        'force_timeout_s',
        'realtime_force_timeout_s',
        'on_silence',
        'fault_force_n',
        'max_force_n',
        'max_position_m',
        'overload_budget',
        'budget_window_s',
        'discovery_timeout_s',
        'deadline_tolerance_s',
        'timing_period_s',
        'progress_period_s',
        'wake_spin_s',
        'ground_truth_batch',
        *TOPIC_NAMES,
        'events_topic',
        'changes_topic',
        'diagnostics_topic',
        'diagnostics_period_s',
        'measurement_frame_id',
        'ground_truth_frame_id',
    ),
    'rcac_controller': (
        'mode',
        'duration_s',
        'force_sign',
        'measurement_sign',
        'adaptation_publish_period',
        'expected_force_subscribers',
        'expected_adaptation_subscribers',
        'reference_timeout_s',
        'realtime_reference_timeout_s',
        'measurement_timeout_s',
        'measurement_topic',
        'reference_topic',
        'force_topic',
        'adaptation_topic',
        'events_topic',
        'changes_topic',
        'diagnostics_topic',
        'diagnostics_period_s',
        'force_frame_id',
    ),
    'command_generator': (
        'mode',
        'duration_s',
        'lead_samples',
        'publish_period_s',
        'expected_reference_subscribers',
        'reference_topic',
        'events_topic',
        'changes_topic',
        'reference_frame_id',
    ),
    'mcap_recorder': (
        'output',
        'duration_s',
        'publisher_wait_timeout_s',
        'drain_timeout_s',
        'compression',
        'chunk_size_bytes',
        'flush_period_s',
        'take_period_s',
        'fsync',
        'topics',
    ),
    'mcap_replay': (
        'bag',
        'rate',
        'as_fast_as_possible',
        'publish_clock',
        'wait_for_subscribers',
        'subscriber_wait_timeout_s',
        'ack_timeout_s',
        'topics',
    ),
    'live_view': ('host', 'port', 'max_rate_hz', 'topics'),
}
SIGNS = '-1.0 or 1.0'
POSITIVE = 'a number > 0 (finite)'
TOPIC_LIST = 'a non-empty list of NAME or NAME:pkg/msg/Type'
HELP_ROWS = {  # executable: (name, type, default as shown, allowed) of a few parameters
    'plant_simulator': (
        ('mode', 'string', "'lockstep'", 'one of lockstep, realtime'),
        ('on_silence', 'string', "'stop'", 'one of stop, wait'),
        ('ground_truth_batch', 'integer', '10', 'integer 1..100'),
        ('discovery_timeout_s', 'double', '120.0', POSITIVE),
        ('progress_period_s', 'double', '5.0', 'a number >= 0 (finite; 0: no progress lines)'),
        ('fault_force_n', 'double', '0.0', 'a finite number'),
    ),
    'rcac_controller': (
        ('force_sign', 'double', '1.0', SIGNS),
        ('adaptation_publish_period', 'integer', '10', 'integer 1..1000000'),
        ('expected_force_subscribers', 'integer', '2', 'integer 0..100'),
        ('duration_s', 'double', '0.0', 'a number >= 0 (finite; 0: scenario.duration_s)'),
    ),
    'command_generator': (
        ('lead_samples', 'integer', '200', 'integer 1..900'),
        ('publish_period_s', 'double', '0.01', 'a number in [0.0001, 0.1] (finite)'),
        ('reference_topic', 'string', "'/command/reference'", 'a ROS 2 topic name'),
    ),
    'mcap_recorder': (
        ('compression', 'string', "'zstd'", 'one of zstd, lz4, none'),
        ('chunk_size_bytes', 'integer', '1048576', 'an integer >= 1024'),
        ('flush_period_s', 'double', '0.5', 'a number in [0.01, 3600] (finite)'),
        ('fsync', 'bool', 'false', 'true or false'),
        ('topics', 'string_array', 'the table of docs/ros_interface.md', TOPIC_LIST),
    ),
    'mcap_replay': (
        ('bag', 'string', "''", 'an existing path'),
        ('rate', 'double', '1.0', POSITIVE),
        ('topics', 'string_array', '(all recorded topics)', 'recorded topic names'),
    ),
    'live_view': (
        ('host', 'string', "'127.0.0.1'", 'a host name or IP address (not empty, no spaces)'),
        ('port', 'integer', '8765', 'integer 0..65535'),
        ('max_rate_hz', 'double', '50.0', 'a number in (0, 1000] (finite)'),
    ),
}
_ENTRY = re.compile(r'^  (\w+) \((\w+), default (.*)\)$')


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


def help_entries(text: str) -> dict[str, tuple[str, str, str]]:
    """{name: (type, default, the rest of its entry in one line)} of a node's --help."""
    entries, current = {}, None
    for line in text.splitlines():
        match = _ENTRY.match(line)
        if match:
            current = match.group(1)
            entries[current] = [match.group(2), match.group(3), '']
        elif current is not None and line.startswith('      '):
            entries[current][2] = f'{entries[current][2]} {line.strip()}'.strip()
        else:
            current = None
    return {name: tuple(entry) for name, entry in entries.items()}


def _summary(module: str) -> str:
    """The first paragraph of the node module's docstring, as a terminal shows it."""
    source = (REPO / 'rcac_friction_ros' / 'nodes' / f'{module}.py').read_text(encoding='utf-8')
    paragraph = inspect.cleandoc(ast.get_docstring(ast.parse(source))).split('\n\n')[0]
    return ' '.join(plain_text(paragraph).split())


@pytest.mark.parametrize('flag', ['--help', '-h'])
@pytest.mark.parametrize('executable', sorted(MODULES))
def test_node_help_lists_its_parameters_and_starts_nothing(tmp_path, executable, flag):
    done, elapsed_s = _run(tmp_path, executable, flag)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ''
    text = done.stdout
    assert text.startswith(f'usage: {executable} [-h]\n'), text
    words = ' '.join(text.split())  # a phrase may wrap
    assert _summary(MODULES[executable]) in words
    entries = help_entries(text)
    assert tuple(entries) == NAMES[executable], text
    assert all('allowed: ' in rest for _, _, rest in entries.values())
    for name, type_name, default, allowed in HELP_ROWS[executable]:
        assert entries[name][:2] == (type_name, default), entries[name]
        assert f'allowed: {allowed}' in entries[name][2], entries[name]
    assert ('docs/scenario_schema.md' in words) == (executable in SCENARIO_NODES)
    for mark in MARKUP:
        assert mark not in text, f'{mark!r} in\n{text}'
    longest = max(text.splitlines(), key=len)
    assert len(longest) < 80, f'a line of {len(longest)} columns: {longest!r}'
    assert not (tmp_path / 'ros_log').exists() or not any((tmp_path / 'ros_log').iterdir())
    assert list((tmp_path / 'work').iterdir()) == []  # the recorder's default bag: not there
    assert elapsed_s < HELP_BOUND_S


def test_the_loop_container_help_names_its_nodes(tmp_path):
    done, _ = _run(tmp_path, 'loop_container', '--help')
    assert done.returncode == 0 and done.stdout.startswith('usage: loop_container [-h]\n')
    words = ' '.join(done.stdout.split())
    assert _summary('loop_container') in words
    assert 'plant_simulator --help, rcac_controller --help, command_generator --help' in words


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


def test_the_recorder_declarations_agree_with_the_writer():
    """nodes/declarations.py states the writer's choices without importing it (--help)."""
    assert declarations.RECORDER_COMPRESSION == tuple(writer.COMPRESSION)
    assert declarations.RECORDER_CHUNK_SIZE_BYTES == writer.DEFAULT_CHUNK_SIZE_BYTES


RCLPY_OWN = {'use_sim_time', 'start_type_description_service'}


def _own_parameters(node) -> set[str]:
    """The parameters ``node`` declared besides the scenario keys (dotted) and rclpy's own."""
    names = node.list_parameters([], 0).names
    return {name for name in names if '.' not in name} - RCLPY_OWN


def test_the_nodes_declare_these_parameters_with_these_descriptors(tmp_path, monkeypatch):
    from rcac_friction_ros.nodes import node_main
    from rcac_friction_ros.nodes.command_node import CommandNode
    from rcac_friction_ros.nodes.controller_node import ControllerNode
    from rcac_friction_ros.nodes.plant_node import PlantNode
    from rcac_friction_ros.nodes.recorder_node import RecorderNode

    # the parameters are declared before the kernels are compiled, and nothing here runs them
    monkeypatch.setattr(node_main, 'compile_kernels', lambda node, compile_all: 0.0)
    context = rclpy.context.Context()
    path = resolve_scenario('example_5_1')
    args = ['--ros-args', '--params-file', str(path), '-p', f'output:={tmp_path / "bag"}']
    rclpy.init(args=args, context=context, domain_id=allocate_domain_id())
    built = []
    try:
        for executable, node_class in (
            ('plant_simulator', PlantNode),
            ('rcac_controller', ControllerNode),
            ('command_generator', CommandNode),
            ('mcap_recorder', RecorderNode),
        ):
            node = node_class(context=context)
            built.append(node)
            assert _own_parameters(node) == set(NAMES[executable]), executable
            for name in NAMES[executable]:
                assert node.describe_parameter(name).read_only, (executable, name)
        plant, controller, command, recorder = built

        def integer_range(node, name):
            (declared,) = node.describe_parameter(name).integer_range
            return declared.from_value, declared.to_value, declared.step

        def float_range(node, name):
            (declared,) = node.describe_parameter(name).floating_point_range
            return declared.from_value, declared.to_value

        def constraints(node, name):
            return node.describe_parameter(name).additional_constraints

        assert integer_range(plant, 'ground_truth_batch') == (1, 100, 1)
        assert integer_range(plant, 'expected_clock_subscribers') == (0, 100, 1)
        assert float_range(plant, 'overload_budget') == (0.0, 1.0)
        assert float_range(plant, 'discovery_timeout_s') == (0.0, math.inf)  # open: > 0
        assert constraints(plant, 'on_silence') == 'allowed: one of stop, wait'
        assert plant.get_parameter('discovery_timeout_s').value == 120.0
        assert integer_range(controller, 'adaptation_publish_period') == (1, 1_000_000, 1)
        assert constraints(controller, 'force_sign') == f'allowed: {SIGNS}'
        assert controller.describe_parameter('force_sign').floating_point_range == []
        assert integer_range(command, 'lead_samples') == (1, 900, 1)
        assert float_range(command, 'publish_period_s') == (0.0001, 0.1)
        assert command.get_parameter('mode').value == 'lockstep'
        assert recorder.describe_parameter('chunk_size_bytes').integer_range == []  # one bound
        assert constraints(recorder, 'chunk_size_bytes') == 'allowed: an integer >= 1024'
        assert constraints(recorder, 'topics') == f'allowed: {TOPIC_LIST}'
        assert recorder.get_parameter('compression').value == 'zstd'

        # the keys a node changes mid-run are settable there, checked by the node; the others
        # stay read-only (nodes/live_changes.py, docs/ros_interface.md "Live changes")
        def settable(node, name):
            return not node.describe_parameter(name).read_only

        assert settable(plant, 'plant.masses_kg') and settable(
            plant, 'friction.mass_1.coulomb_force_n'
        )
        assert not settable(plant, 'plant.sample_period_s') and not settable(
            plant, 'command.offset_m'
        )
        assert settable(command, 'command.offset_m') and not settable(command, 'plant.masses_kg')
        assert settable(controller, 'controller.reset') and settable(
            controller, 'controller.adaptation'
        )
        assert not settable(controller, 'controller.alpha')
        assert (
            plant.describe_parameter('plant.spring_stiffness_n_per_m').floating_point_range == []
        )
        refused = plant.set_parameters([Parameter('plant.masses_kg', value=[-1.0])])[0]
        assert not refused.successful
        assert refused.reason.startswith('plant.masses_kg = (-1.0,) is invalid: allowed 1..100')
        assert list(plant.get_parameter('plant.masses_kg').value) == [1.0]  # unchanged
        assert plant._changes.next_sample == math.inf
        (accepted,) = plant.set_parameters([Parameter('friction.mass_1.coulomb_force_n', value=2)])
        assert accepted.successful and plant._changes.next_sample == 1  # the next sample
        assert controller.set_parameters([Parameter('controller.reset', value=False)])[
            0
        ].successful
        assert controller._changes.next_sample == math.inf  # false: nothing to do
    finally:
        for node in built:
            node.destroy_node()
        rclpy.shutdown(context=context)
