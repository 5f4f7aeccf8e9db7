"""``rcac-sweep``: run a scenario over a grid or random samples of its settings, in parallel.

::

    rcac-sweep SPEC.yaml --out DIR [--workers N | --scheduler ADDRESS] [--dry-run]
               [--heat-map METRIC] [--pareto X_METRIC Y_METRIC]

SPEC.yaml names a base scenario (a bundled example or a scenario file), the keys to vary (any
scenario key by its dotted name) and the duration; docs/sweep.md describes it. Every point's
scenario is checked before any run. The points run offline (the engine of rcac-sim, the
metrics of ``rcac-sim --json``) in N local worker processes (default: one per CPU), or on the
workers of a running Dask cluster (``--scheduler tcp://HOST:PORT``; ``dask scheduler`` and
``dask worker --nthreads 1`` started beforehand), with the same results.

DIR gets points.jsonl (a line per finished point, as it finishes), then table.csv and
table.jsonl (and table.parquet with pyarrow): every metric of every point, the per-tone ones
as tone_1_phase_sum_deg and so on, with the point's id and settings. A heat map of the metric
(when exactly two keys are varied on a grid) and a Pareto plot of two metrics are written
beside them. Running the command again resumes: finished points are not run again; a DIR of
another spec is refused.

Exit status: 0 when every point ran, 1 when some failed (their rows say why) or could not be
run, 2 for a bad argument, spec or point (one line on stderr, nothing run or written), and
128 + N after signal N (Ctrl-C: 130), the finished points kept.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..output_files import OutputPathError, check_output_path, staged_output
from ..sweep import (
    DaskRunner,
    Job,
    LocalRunner,
    Outcome,
    RunnerError,
    SweepDirectory,
    SweepError,
    SweepProgress,
    check_directory,
    check_points,
    default_worker_count,
    expand_points,
    heat_map_possible,
    load_sweep_spec,
    manifest_for,
    numeric_columns,
    plot_heat_map,
    plot_pareto,
    point_source,
    settings_text,
    sweep_hash,
    write_tables,
)
from ..sweep.worker import STATUS_OK
from .arguments import HelpFormatter, OneLineParser, docstring_help
from .report import EXIT_STOPPED, EXIT_USAGE

PROGRAM = 'rcac-sweep'
DEFAULT_HEAT_MAP_METRIC = 'rms_z_over_amplitude_last_period'
DEFAULT_PARETO_METRICS = ('peak_abs_u_n', 'rms_z_over_amplitude_last_period')
SIGNAL_BASE = 128


def build_parser() -> argparse.ArgumentParser:
    description, epilog = docstring_help(__doc__)
    parser = OneLineParser(
        prog=PROGRAM, description=description, epilog=epilog, formatter_class=HelpFormatter
    )
    parser.add_argument('spec', type=Path, metavar='SPEC.yaml', help='the sweep spec')
    parser.add_argument(
        '--out', type=Path, required=True, metavar='DIR', help='the sweep directory'
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        '--workers', type=int, metavar='N', help='local worker processes (default: CPU count)'
    )
    where.add_argument(
        '--scheduler', metavar='ADDRESS', help='run on the Dask cluster of this scheduler'
    )
    parser.add_argument(
        '--dry-run', action='store_true', help='check the spec and list the points, run nothing'
    )
    parser.add_argument(
        '--heat-map',
        default=DEFAULT_HEAT_MAP_METRIC,
        metavar='METRIC',
        help='metric of the heat map (default: %(default)s)',
    )
    parser.add_argument(
        '--pareto',
        nargs=2,
        default=DEFAULT_PARETO_METRICS,
        metavar=('X_METRIC', 'Y_METRIC'),
        help='metrics of the Pareto plot, both minimised (default: '
        + ' '.join(DEFAULT_PARETO_METRICS)
        + ')',
    )
    return parser


def _error(message: str) -> int:
    print(f'{PROGRAM}: error: {message}', file=sys.stderr)
    return EXIT_USAGE


def _note(message: str) -> None:
    print(f'{PROGRAM}: {message}', file=sys.stderr, flush=True)


class _Stop(KeyboardInterrupt):
    """Ctrl-C or SIGTERM: stop the sweep, keeping the finished points."""

    def __init__(self, signal_number: int):
        super().__init__(signal_number)
        self.signal_number = signal_number


def _raise_stop(signal_number: int, _frame) -> None:
    raise _Stop(signal_number)


def _plot_paths(args) -> tuple[Path, Path]:
    """(heat map, Pareto plot) in the sweep directory."""
    x_metric, y_metric = args.pareto
    return (
        args.out / f'heat_map_{args.heat_map}.png',
        args.out / f'pareto_{y_metric}_vs_{x_metric}.png',
    )


def _plots(spec, points, rows: list[dict], args, settings_columns: list[str]) -> int:
    """Write the heat map and the Pareto plot; EXIT_USAGE when a metric is no column."""
    columns = set().union(*(row.keys() for row in rows))
    numeric = numeric_columns(rows)
    wanted = [*args.pareto] + ([args.heat_map] if heat_map_possible(spec) else [])
    unknown = [metric for metric in wanted if metric not in columns]
    if unknown:
        return _error(
            f'no metric {", ".join(unknown)} in the table (no plot written): allowed '
            + ', '.join(column for column in numeric if column != 'point_id')
        )
    if heat_map_possible(spec):
        if args.heat_map in numeric:
            path = _plot_paths(args)[0]
            rows_by_id = {row['point_id']: row for row in rows}
            with staged_output(path) as staged:
                plot_heat_map(staged, spec, points, rows_by_id, args.heat_map)
            print(f'wrote {path}')
        else:
            _note(f'no heat map: {args.heat_map} has no finite value')
    x_metric, y_metric = args.pareto
    path = _plot_paths(args)[1]
    with staged_output(path) as staged:
        front = plot_pareto(staged, rows, x_metric, y_metric, settings_columns)
    print(f'wrote {path} ({front} non-dominated points)')
    return 0


@dataclass
class _RunEnd:
    """How a run of the sweep ended: the finished rows (this run's and earlier ones), the
    signal that stopped it (0: none), the jobs the runner lost, why the runner gave up."""

    rows: list[dict] = field(default_factory=list)
    stopped_by: int = 0
    lost: list[Outcome] = field(default_factory=list)
    runner_error: str = ''


def _run_points(spec, points, runner, directory: SweepDirectory) -> _RunEnd:
    """Run the points not in ``directory`` yet, recording each as it finishes."""
    end = _RunEnd()
    todo = [point for point in points if point.point_id not in directory.finished]
    _note(
        f'{len(points)} points, {len(points) - len(todo)} finished already; running '
        f'{len(todo)} on {runner.describe()}'
    )
    progress = SweepProgress(PROGRAM, len(points), len(points) - len(todo))
    settings_of = {point.point_id: point.settings for point in points}
    jobs = [Job(p.point_id, p.parameters, point_source(spec, p)) for p in todo]
    try:
        progress.start()
        for outcome in runner.run(jobs):
            if outcome.row is None:
                end.lost.append(outcome)
                continue
            row = {'point_id': outcome.point_id, **settings_of[outcome.point_id]}
            directory.append(row | outcome.row)
            progress.point_finished(outcome.row['status'] != STATUS_OK)
    except _Stop as stop:
        end.stopped_by = stop.signal_number
        _note(f'stopping ({signal.Signals(end.stopped_by).name}): finished points are kept')
    except RunnerError as error:
        end.runner_error = str(error)
        _note(f'{error}: stopped; finished points are kept')
    end.rows = list(directory.finished.values())
    return end


def _run(spec, points, spec_hash: str, args) -> int:
    """Run the points not finished yet, then write the tables and the plots."""
    warm_up_parameters = points[0].parameters
    if args.scheduler is not None:
        runner = DaskRunner(args.scheduler, warm_up_parameters, f'rcac-sweep-{spec_hash[:16]}')
    else:
        workers = min(args.workers or default_worker_count(), len(points))
        runner = LocalRunner(workers, warm_up_parameters)
    manifest = manifest_for(spec_hash, args.spec.resolve(), spec.base_path, len(points), spec.keys)
    with runner:  # connects to a cluster first: a bad address writes nothing
        with SweepDirectory(args.out, manifest) as directory:
            end = _run_points(spec, points, runner, directory)
    settings_columns = list(dict.fromkeys(key for point in points for key in point.settings))
    if end.rows:
        written, no_parquet = write_tables(args.out, end.rows, settings_columns)
        for path in written:
            print(f'wrote {path}')
        if no_parquet:
            _note(f'no table.parquet: {no_parquet}')
    failed = sorted(row['point_id'] for row in end.rows if row['status'] != STATUS_OK)
    if failed:
        _note(f'{len(failed)} points failed (their rows say why): {failed[:20]}')
    for outcome in end.lost:
        _note(f'point {outcome.point_id} could not run: {outcome.failure}')
    if end.stopped_by:
        left = len(points) - len(end.rows)
        _note(f'interrupted: {left} points left; the same command resumes the sweep')
        return SIGNAL_BASE + end.stopped_by
    if end.rows and _plots(spec, points, end.rows, args, settings_columns) == EXIT_USAGE:
        return EXIT_USAGE
    return EXIT_STOPPED if failed or end.lost or end.runner_error else 0


def _dry_run(points) -> int:
    print(f'{len(points)} points')
    for point in points:
        print(f'{point.point_id}: {settings_text(point.settings)}')
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_or_status(argv)
    if isinstance(args, int):  # --help, or a usage error already printed
        return args
    if args.workers is not None and args.workers < 1:
        return _error(f'--workers {args.workers} is invalid: allowed an integer >= 1')
    previous = {}
    if threading.current_thread() is threading.main_thread():  # signals reach the main thread
        previous = {n: signal.signal(n, _raise_stop) for n in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            spec = load_sweep_spec(args.spec)
            points = expand_points(spec)
            check_points(spec, points)
            spec_hash = sweep_hash(points)
            if args.dry_run:
                return _dry_run(points)
            check_directory(args.out, spec_hash)
            for path in _plot_paths(args) if args.out.is_dir() else ():  # before any run
                check_output_path(path)
            return _run(spec, points, spec_hash, args)
        except (SweepError, OutputPathError) as error:  # a table or plot path that is taken:
            return _error(str(error))  # the finished points stay in the log, for a resume
    except _Stop as stop:  # during the checks: nothing was run
        return SIGNAL_BASE + stop.signal_number
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


if __name__ == '__main__':
    sys.exit(main())
