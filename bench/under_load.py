"""Run timing-sensitive tests again and again beside busy loops; print how many passed.

::

    .venv/bin/python bench/under_load.py [--runs 20] [--busy 2] [--jobs 1] [--pytest-args ARGS]
        TEST_ID [TEST_ID ...]

Each run is one ``pytest`` process over the given test ids (e.g.
``test/test_faults.py::test_a_killed_command_stops_the_lockstep_run_naming_the_command``);
``--busy`` processes spin a core each for the whole benchmark (bounded: they stop with it, or
after ``--max-minutes``). ``--jobs`` runs that many pytest processes at once. Prints one line
per run (pass or fail, wall seconds) and the pass count per test.
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULT = re.compile(r'^(PASSED|FAILED|ERROR) (\S+)', re.MULTILINE)


def _spin(deadline_s: float) -> None:
    """Busy until the monotonic clock reaches ``deadline_s``."""
    while time.monotonic() < deadline_s:
        pass


def _run(index: int, tests: list[str], extra: list[str]) -> tuple[int, dict[str, str], float, str]:
    started = time.monotonic()
    extra = [arg.replace('{run}', str(index + 1)) for arg in extra]
    done = subprocess.run(
        [sys.executable, '-m', 'pytest', '-p', 'no:cacheprovider', '-rA', '-q', *extra, *tests],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
    )
    outcomes = {test: outcome for outcome, test in RESULT.findall(done.stdout)}
    return index, outcomes, time.monotonic() - started, _failure_text(done.stdout)


def _failure_text(stdout: str) -> str:
    """The FAILURES section's assertion lines (``E ...``) and their test headers, else the
    output's end."""
    lines = [
        line
        for line in stdout.splitlines()
        if line.startswith(('E ', '____', 'FAILED', 'ERROR')) or 'Error' in line[:40]
    ]
    return '\n'.join(lines[:80]) if lines else stdout[-3000:]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('tests', nargs='+', metavar='TEST_ID')
    parser.add_argument('--runs', type=int, default=20)
    parser.add_argument('--busy', type=int, default=2, help='busy-loop processes beside')
    parser.add_argument('--jobs', type=int, default=1, help='pytest processes at once')
    parser.add_argument('--max-minutes', type=float, default=120.0)
    parser.add_argument(
        '--pytest-args',
        default='',
        help="more pytest arguments, e.g. '-n 2 --dist loadgroup'; {run} becomes the run's "
        "number (keep each run's logs: '--basetemp /tmp/load/run_{run}')",
    )
    args = parser.parse_args()
    deadline_s = time.monotonic() + 60.0 * args.max_minutes
    spinners = [
        multiprocessing.Process(target=_spin, args=(deadline_s,), daemon=True)
        for _ in range(args.busy)
    ]
    for spinner in spinners:
        spinner.start()
    passed: collections.Counter = collections.Counter()
    failures: collections.Counter = collections.Counter()
    print(
        f'{args.runs} runs of {len(args.tests)} test(s) beside {args.busy} busy loops, '
        f'{args.jobs} at once; load {os.getloadavg()[0]:.1f}',
        flush=True,
    )
    try:
        with ThreadPoolExecutor(args.jobs) as pool:
            runs = [
                pool.submit(_run, i, args.tests, args.pytest_args.split())
                for i in range(args.runs)
            ]
            for future in runs:
                index, outcomes, wall_s, tail = future.result()
                failed = [t for t, outcome in outcomes.items() if outcome != 'PASSED']
                passed.update(t for t, outcome in outcomes.items() if outcome == 'PASSED')
                failures.update(failed)
                verdict = 'pass' if outcomes and not failed else 'FAIL ' + ' '.join(failed)
                print(
                    f'run {index + 1:2d}: {verdict} ({wall_s:.0f} s, load '
                    f'{os.getloadavg()[0]:.1f})',
                    flush=True,
                )
                if failed or not outcomes:
                    print(tail, flush=True)
    finally:
        for spinner in spinners:
            spinner.terminate()
    seen = sorted({t for t in passed} | set(failures))
    for test in seen:
        print(f'{passed[test]}/{args.runs} passed: {test}')
    return 0 if seen and not failures else 1


if __name__ == '__main__':
    sys.exit(main())
