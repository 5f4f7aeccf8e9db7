"""Start-up that does not time out: the warm-up of numba's cache, its directory, the plant's
discovery wait.

- ``rcac-warm-up`` recognises a warm cache by its marker and skips it in seconds; its help is
  plain. (A cold warm-up compiles for 20-60 s: measured by hand, docs/ros_interface.md.)
- core/_jit_cache.py: a cache directory that cannot be written (a read-only home, a colcon
  install tree) falls back to a private per-user directory, and a kernel still compiles and
  caches there; a directory others may write is refused.
- The plant alone: while discovery waits it names what it waits for every 5 s, counts its
  timeout from 'ready after', and ends with exit 1 naming what is missing.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from conftest import allocate_domain_id
from ros_harness import START_TIMEOUT_S

from rcac_friction_ros.cli import warm_up
from rcac_friction_ros.core import _jit_cache
from rcac_friction_ros.scenarios import list_examples, resolve_scenario

BIN = Path(sys.executable).parent
WARM_SKIP_BOUND_S = 30.0  # imports of numba and the scenarios: 1-3 s here, 7 s at load 9


def _python(*args: str, env: dict, timeout_s: float = START_TIMEOUT_S):
    return subprocess.run(
        [sys.executable, *args],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def test_warm_up_skips_a_cache_its_marker_says_is_warm(tmp_path):
    cache = tmp_path / 'numba'
    cache.mkdir()
    probe = _python(
        '-c',
        'import json, sys; from rcac_friction_ros.cli import warm_up; '
        'from rcac_friction_ros.scenarios import list_examples; '
        'print(json.dumps(warm_up.cache_state(list_examples())[1]))',
        env={'NUMBA_CACHE_DIR': str(cache)},
    )
    assert probe.returncode == 0, probe.stderr
    state = json.loads(probe.stdout)
    assert state['core_sources'] == _jit_cache.source_digest()
    assert state['scenarios'] == sorted(list_examples())
    (cache / warm_up.MARKER).write_text(json.dumps(state), encoding='utf-8')
    started_s = time.monotonic()
    done = _python('-m', 'rcac_friction_ros.cli.warm_up', env={'NUMBA_CACHE_DIR': str(cache)})
    elapsed_s = time.monotonic() - started_s
    assert done.returncode == 0, done.stderr
    assert done.stdout == ''
    assert re.fullmatch(
        r'\[warm-up\] numba cache warm \(.*\): skipped in \d+\.\d s\n', done.stderr
    )
    assert elapsed_s < WARM_SKIP_BOUND_S
    assert not any(cache.rglob('*.nbi'))  # nothing compiled (numba makes the folders at import)


def test_a_marker_of_other_sources_is_not_warm(tmp_path):
    directory, state = warm_up.cache_state(['example_5_1'])
    assert directory is not None
    stale = tmp_path / 'stale'
    stale.mkdir()
    (stale / warm_up.MARKER).write_text(json.dumps({**state, 'core_sources': '0' * 64}))
    assert not warm_up._is_warm(stale, state)
    (stale / warm_up.MARKER).write_text(json.dumps(state))
    assert warm_up._is_warm(stale, state)


def test_warm_up_help_is_plain():
    done = subprocess.run(
        [str(BIN / 'rcac-warm-up'), '--help'], capture_output=True, text=True, check=False
    )
    assert done.returncode == 0 and done.stdout.startswith('usage: rcac-warm-up [-h] [--force]')
    assert '``' not in done.stdout and 'ensure_venv.sh' in done.stdout


def test_an_unwritable_cache_home_falls_back_to_a_private_directory(tmp_path):
    # /proc takes no directory, not even for root: the XDG candidate cannot be created
    env = {'XDG_CACHE_HOME': '/proc/rcac_friction_ros_no_such_dir', 'NUMBA_CACHE_DIR': ''}
    done = _python(
        '-c',
        'import numba.core.config as config; '
        'from rcac_friction_ros.core import kernels; '
        'from rcac_friction_ros.scenarios import load_scenario, resolve_scenario; '
        'kernels.plant_kernels(load_scenario(resolve_scenario("example_5_1")).plant); '
        'print(config.CACHE_DIR)',
        env=env,
    )
    assert done.returncode == 0, done.stderr
    directory = Path(done.stdout.strip())
    assert directory == _jit_cache.candidate_dirs({'XDG_CACHE_HOME': env['XDG_CACHE_HOME']})[1]
    assert (directory.parent.stat().st_mode & 0o777) == 0o700
    assert any(directory.rglob('*.nbi'))  # the kernel is cached there


def test_a_cache_directory_others_may_write_is_refused(tmp_path):
    shared = tmp_path / 'shared'
    shared.mkdir()
    shared.chmod(0o777)
    assert not _jit_cache._writable(shared / 'key', private=True)
    shared.chmod(0o700)
    assert _jit_cache._writable(shared / 'key', private=True)
    assert not _jit_cache._writable(Path('/proc/rcac_friction_ros_no_such_dir'))


def test_the_plant_names_what_discovery_waits_for_and_times_out_from_ready(tmp_path):
    timeout_s = 6.0
    env = {
        **os.environ,
        'ROS_DOMAIN_ID': str(allocate_domain_id()),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_LOG_DIR': str(tmp_path / 'ros_log'),
        'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
    }
    command = [
        str(BIN / 'plant_simulator'),
        '--ros-args',
        '--params-file',
        str(resolve_scenario('example_5_1')),
        '-p',
        'use_sim_time:=true',
        '-p',
        f'discovery_timeout_s:={timeout_s}',
    ]
    done = subprocess.run(
        command, env=env, capture_output=True, text=True, timeout=START_TIMEOUT_S, check=False
    )
    output = done.stderr
    assert done.returncode == 1, output
    ready = re.search(r'ready after (\d+\.\d) s \(kernels (\d+\.\d) s\)', output)
    assert ready, output
    waiting = re.search(
        r'discovery: [56] of 6 s, waiting for (/plant/measurement subscribers: 0 of 2; .*'
        r'/controller/force publishers: 0 of 1)',
        output,
    )
    assert waiting, output
    assert f'discovery timeout after {timeout_s:g} s: ' + waiting.group(1) in output
    assert 'Traceback' not in output


def test_a_refused_private_directory_falls_back_to_a_fresh_one_not_to_numbas_own(tmp_path):
    temporary = tmp_path / 'tmp'
    temporary.mkdir()
    squatted = temporary / f'rcac_friction_ros-{os.getuid()}'
    squatted.mkdir()
    squatted.chmod(0o777)  # as if another user had made it: refused
    done = _python(
        '-c',
        'import numba.core.config as config; import rcac_friction_ros.core; '
        'print(config.CACHE_DIR)',
        env={
            'XDG_CACHE_HOME': '/proc/rcac_friction_ros_no_such_dir',
            'NUMBA_CACHE_DIR': '',
            'TMPDIR': str(temporary),
        },
    )
    assert done.returncode == 0, done.stderr
    directory = Path(done.stdout.strip())
    assert directory.parent == temporary and directory.name.startswith('rcac_friction_ros-')
    assert directory != squatted and list(squatted.iterdir()) == []
