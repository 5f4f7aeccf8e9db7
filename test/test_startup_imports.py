"""What a command imports before it does its work (issue 11, bench/bench_startup.py times it).

- ``rcac-sim --list`` and ``--help`` load neither numba, numpy nor scipy (each a fresh
  interpreter: ``sys.modules`` after ``main([...])``); the listing is unchanged.
- Every node's ``--help`` (the console scripts' entry points, nodes/startup.py) loads neither
  rclpy, numba nor numpy: its parameters come from nodes/declarations.py (issue 19).
- The offline engine's import path (``core.engine``, the scenario loader) loads neither
  ``scipy.signal`` nor ``scipy.stats`` (0.3-0.5 s of imports the core does not need).

No timing assertions: the times are the benchmark's.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from rcac_friction_ros.scenarios import list_examples

HEAVY = ('numba', 'numpy', 'scipy')

_PROBE = """
import contextlib, io, json, sys
from rcac_friction_ros.cli.sim import main
output = io.StringIO()
with contextlib.redirect_stdout(output):
    try:
        status = main({argv!r})
    except SystemExit as exit:
        status = exit.code
loaded = sorted({{name.split('.')[0] for name in sys.modules}} & set({heavy!r}))
print(json.dumps({{'status': status, 'output': output.getvalue(), 'loaded': loaded}}))
"""


def _run_main(argv: list[str]) -> dict:
    done = subprocess.run(
        [sys.executable, '-c', _PROBE.format(argv=argv, heavy=HEAVY)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_list_imports_no_numba_numpy_or_scipy():
    probe = _run_main(['--list'])
    assert probe['status'] == 0
    assert probe['loaded'] == []
    assert probe['output'].splitlines() == list_examples()


@pytest.mark.parametrize('flag', ['--help', '-h'])
def test_help_imports_no_numba_numpy_or_scipy(flag):
    probe = _run_main([flag])
    assert probe['status'] == 0
    assert probe['loaded'] == []
    assert probe['output'].startswith('usage: rcac-sim')


NODE_ENTRY_POINTS = (
    'plant_simulator',
    'rcac_controller',
    'command_generator',
    'mcap_recorder',
    'mcap_replay',
    'live_view',
    'loop_container',
)
_NODE_HELP_PROBE = """
import contextlib, io, json, sys
from rcac_friction_ros.nodes import startup
loaded = {{}}
for name in {names!r}:
    sys.argv = [name, '--help']
    output = io.StringIO()
    with contextlib.redirect_stdout(output):
        status = getattr(startup, name)()
    roots = {{module.split('.')[0] for module in sys.modules}}
    roots = sorted(roots & {{'rclpy', 'numba', 'numpy'}})
    loaded[name] = [status, output.getvalue().startswith(f'usage: {{name}} [-h]'), roots]
print(json.dumps(loaded))
"""


def test_node_help_imports_neither_rclpy_numba_nor_numpy():
    """One interpreter for all of them: what one loaded would show for every later one too."""
    done = subprocess.run(
        [sys.executable, '-c', _NODE_HELP_PROBE.format(names=NODE_ENTRY_POINTS)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    loaded = json.loads(done.stdout.splitlines()[-1])
    assert loaded == {name: [0, True, []] for name in NODE_ENTRY_POINTS}


def test_the_engine_import_path_loads_no_scipy_signal_or_stats():
    done = subprocess.run(
        [
            sys.executable,
            '-c',
            'import sys; import rcac_friction_ros.core.engine; '
            'import rcac_friction_ros.scenarios.loader; '
            "print(sorted(name for name in sys.modules if name.startswith(('scipy.signal', "
            "'scipy.stats'))))",
        ],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == '[]'
