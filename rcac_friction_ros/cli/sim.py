"""``rcac-sim``: run a scenario offline, print its result table, write JSON and the figure.

::

    rcac-sim NAME|FILE [--duration S] [--json FILE] [--plot FILE.png | --metrics-only]
    rcac-sim --list

NAME is a bundled example (``rcac-sim --list``), FILE any scenario file (docs/scenario_schema.md).
Errors in the arguments or the scenario print one line on stderr and return 2, among them a run
beyond the work limit (``core.config.MAX_WORK_S``); a run that stops early (a non-finite
controller value under policy 'error', or a plant that diverged to non-finite values) still
writes its outputs and returns 1. ``--metrics-only`` keeps only what the metrics need
(memory independent of the duration; the same table and JSON), so it cannot draw ``--plot``.
A run that shows misuse (core/misuse.py: peak |u| above 100 times the run's RMS u, or |u| at
the force limit for more than half of the last period) prints one ``warning:`` line per check
on stderr naming the setting to look at; the exit status is unchanged.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..scenarios.errors import ScenarioError
from .arguments import EXIT_USAGE, HelpFormatter, OneLineParser, docstring_help

if TYPE_CHECKING:
    from ..core.config import Scenario

# The core (numba, numpy), the scenario loader and the report are imported where a run needs
# them, so that --help and --list start in well under 0.3 s (test/test_startup_imports.py,
# bench/bench_startup.py).

PROGRAM = 'rcac-sim'


class _Progress:
    """Progress on stderr, at most once per ``interval_s`` of wall time."""

    def __init__(self, label: str, duration_s: float, interval_s: float = 1.0):
        self._label, self._duration_s, self._interval_s = label, duration_s, interval_s
        self._start = self._last = time.monotonic()

    def __call__(self, fraction: float) -> None:
        now = time.monotonic()
        if now - self._last < self._interval_s and fraction < 1.0:
            return
        self._last = now
        print(
            f'{self._label}: {100.0 * fraction:5.1f} % ({fraction * self._duration_s:.1f} of '
            f'{self._duration_s:.1f} s simulated, {now - self._start:.1f} s wall)',
            file=sys.stderr,
            flush=True,
        )


def build_parser() -> argparse.ArgumentParser:
    description, epilog = docstring_help(__doc__)
    parser = OneLineParser(
        prog=PROGRAM, description=description, epilog=epilog, formatter_class=HelpFormatter
    )
    parser.add_argument(
        'scenario', nargs='?', metavar='NAME|FILE', help='bundled example name or scenario file'
    )
    parser.add_argument('--list', action='store_true', help='list the bundled examples')
    parser.add_argument(
        '--duration',
        type=float,
        metavar='S',
        help='simulated duration (s), overrides scenario.duration_s',
    )
    parser.add_argument('--json', type=Path, metavar='FILE', help='write the metrics as JSON')
    parser.add_argument('--plot', type=Path, metavar='FILE.png', help='write the figure')
    parser.add_argument(
        '--metrics-only',
        action='store_true',
        help='keep no histories, only what the metrics need (same metrics; not with --plot)',
    )
    return parser


def _load(args: argparse.Namespace) -> Scenario:
    from ..core.spec import ConfigError
    from ..scenarios import load_scenario, resolve_scenario

    scenario = load_scenario(resolve_scenario(args.scenario))
    if args.duration is not None:
        if not args.duration > 0.0 or args.duration == float('inf'):
            raise ScenarioError(f'--duration {args.duration!r} is invalid: allowed > 0 (finite)')
        try:
            scenario = scenario.with_duration(args.duration)
        except ConfigError as error:
            raise ScenarioError(f'--duration: {error.body()}') from error
    return scenario


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_or_status(argv)
    if isinstance(args, int):  # --help, or a usage error already printed
        return args
    if args.list:
        from ..scenarios.examples import list_examples

        for name in list_examples():
            print(name)
        return 0
    if args.scenario is None:
        print(
            f'{PROGRAM}: error: a scenario name or file is required (see --list, --help)',
            file=sys.stderr,
        )
        return EXIT_USAGE
    from .report import output_paths, report

    try:
        scenario = _load(args)
        json_path, plot_path = output_paths(args.json, args.plot)
        if args.metrics_only and plot_path is not None:
            raise ScenarioError('--plot draws the histories: not allowed with --metrics-only')
    except ScenarioError as error:
        print(f'{PROGRAM}: error: {error}', file=sys.stderr)
        return EXIT_USAGE

    from ..core.engine import simulate, simulate_metrics

    run = simulate_metrics if args.metrics_only else simulate
    result = run(scenario, progress=_Progress(scenario.name, scenario.duration_s))
    return report(result, json_path, plot_path, PROGRAM)


if __name__ == '__main__':
    sys.exit(main())
