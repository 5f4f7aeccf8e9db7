"""``rcac-warm-up``: compile the numba kernels of every bundled scenario once, into the cache.

::

    rcac-warm-up [--force]

Each process compiles its kernels at its first use, or loads them from numba's on-disk cache
(core/_jit_cache.py, one directory per version of the core's sources). This compiles, for every
bundled example (``config/*.yaml``), what the plant, controller and command nodes and the offline
engine (rcac-sim, rcac-analyze --compare-offline) call (core/kernels.py), so that the nodes of
a run only load them: 13-34 s here once, by load, instead of nodes that wait for their own
compile at their first start (with an empty cache the controller is ready 21-58 s after its
start, docs/ros_interface.md). scripts/ensure_venv.sh runs it every time (a warm cache costs a
second); after a colcon build, run it once (``ros2 run rcac_friction_ros rcac-warm-up``).

A warm cache is recognised by a marker the last complete warm-up wrote into the cache directory
(the core's source hash, numba, Python and the CPU it compiled for, the scenarios) and skipped
in about a second; ``--force`` compiles again. Progress lines go to stderr. Exit status 0, or 1
when a kernel does not compile (the message names the scenario; the nodes would fail alike).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .arguments import HelpFormatter, docstring_help

PROGRAM = 'rcac-warm-up'
MARKER = 'rcac_warm_up.json'


def build_parser() -> argparse.ArgumentParser:
    description, epilog = docstring_help(__doc__)
    parser = argparse.ArgumentParser(
        prog=PROGRAM, description=description, epilog=epilog, formatter_class=HelpFormatter
    )
    parser.add_argument(
        '--force', action='store_true', help='compile even when the marker says the cache is warm'
    )
    return parser


def _say(text: str) -> None:
    print(f'[warm-up] {text}', file=sys.stderr, flush=True)


def _cpu_model() -> str:
    """The machine and CPU model (numba compiles for the host CPU: another one recompiles)."""
    try:
        with open('/proc/cpuinfo', encoding='utf-8', errors='replace') as cpuinfo:
            model = next(
                (
                    line.partition(':')[2].strip()
                    for line in cpuinfo
                    if line.startswith('model name')
                ),
                '',
            )
    except OSError:
        model = ''
    return f'{platform.machine()} {model or platform.processor()}'.strip()


def cache_state(examples: Sequence[str]) -> tuple[Path | None, dict]:
    """(numba's cache directory or None, what the marker of a complete warm-up of it holds)."""
    import numba
    import numba.core.config

    from ..core import _jit_cache

    directory = numba.core.config.CACHE_DIR
    state = {
        'core_sources': _jit_cache.source_digest(),
        'numba': numba.__version__,
        'python': platform.python_version(),
        'cpu': numba.core.config.CPU_NAME or _cpu_model(),
        'scenarios': sorted(examples),
    }
    return (Path(directory) if directory else None), state


def _is_warm(directory: Path | None, state: dict) -> bool:
    if directory is None:
        return False
    try:
        return json.loads((directory / MARKER).read_text(encoding='utf-8')) == state
    except (OSError, ValueError):
        return False


def warm_up(names: Sequence[str]) -> float:
    """Compile every kernel of each named scenario (progress on stderr); the seconds it took."""
    from ..core import kernels
    from ..scenarios import load_scenario, resolve_scenario

    started_s = time.monotonic()
    for index, name in enumerate(names, 1):
        scenario = load_scenario(resolve_scenario(name))
        parts = (
            ('plant', kernels.plant_kernels, scenario.plant),
            ('controller', kernels.controller_kernels, scenario),
            ('command', kernels.command_kernels, scenario),
            ('engine', kernels.engine_kernels, scenario),
        )
        took = []
        for label, compile_part, argument in parts:
            part_s = time.monotonic()
            try:
                compile_part(argument)
            except Exception as error:
                raise RuntimeError(f'{name}, {label}: {type(error).__name__}: {error}') from error
            took.append(f'{label} {time.monotonic() - part_s:.1f} s')
        _say(
            f'{index}/{len(names)} {name} ({scenario.controller.controller_type}): '
            + ', '.join(took)
        )
    return time.monotonic() - started_s


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    started_s = time.monotonic()
    from ..scenarios import list_examples

    names = list_examples()
    directory, state = cache_state(names)
    where = str(directory) if directory is not None else "numba's default cache"
    if not args.force and _is_warm(directory, state):
        _say(f'numba cache warm ({where}): skipped in {time.monotonic() - started_s:.1f} s')
        return 0
    _say(
        f'compiling the numba kernels of {len(names)} scenarios into {where} '
        '(once per version of the core: 13 s here at load 2, 34 s at load 8)'
    )
    try:
        total_s = warm_up(names)
    except KeyboardInterrupt:  # Ctrl-C: the kernels compiled so far stay cached, no marker
        _say('interrupted')
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)  # die of SIGINT, so that the calling shell stops too
        return 130
    except Exception as error:  # a kernel that does not compile: the nodes would fail alike
        _say(f'failed: {error}')
        return 1
    if directory is not None:
        try:
            (directory / MARKER).write_text(json.dumps(state, indent=1) + '\n', encoding='utf-8')
        except OSError as error:
            _say(f'cannot write the marker ({error}): the next warm-up loads the cache again')
    _say(f'done in {total_s:.1f} s ({time.monotonic() - started_s:.1f} s with the imports)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
