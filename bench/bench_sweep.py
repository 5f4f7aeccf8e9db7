"""Wall time of ``rcac-sweep`` against running its points one after another.

The issue's target: a sweep of N points of 100 s 1-DOF runs (Example 5.2) on W workers takes
at most (N sequential ``rcac-sim`` runs) / W x 1.2. Prints, for this machine and its load:

1. the cost of one run in process (``simulate`` + ``analyse`` after a warm-up; mean over the
   points, all run);
2. the cost of one ``rcac-sim`` run as a user starts it (a fresh interpreter per run: imports,
   kernel load from numba's cache, run, JSON), mean of ``--sim-runs`` of the points;
3. the sweep's wall time (``rcac-sweep --workers W`` in a fresh directory, start to exit);
4. the target for each baseline, N x cost / W x 1.2, and the sweep's ratio to it (<= 1: met).

Usage: ``python bench/bench_sweep.py [--points N] [--full] [--workers W] [--sim-runs K]``;
the default (20 points) takes a few minutes, ``--full`` runs the issue's 100 points.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / 'bench')]  # the source tree, as the runs timed below

from machine import LoadWatch, cpu_name, print_load  # noqa: E402

from rcac_friction_ros.core import kernels  # noqa: E402
from rcac_friction_ros.core.analysis import analyse  # noqa: E402
from rcac_friction_ros.core.engine import simulate  # noqa: E402
from rcac_friction_ros.scenarios import dump_scenario, scenario_from_parameters  # noqa: E402
from rcac_friction_ros.sweep import expand_points, load_sweep_spec  # noqa: E402

TARGET_FACTOR = 1.2
DURATION_S = 100.0
SPEC = """\
base: example_5_2
duration_s: {duration_s}
random:
  seed: 0
  samples: {points}
  keys:
    controller.alpha: {{log_uniform: [3.0e-3, 3.0e-2]}}
    command.amplitudes_m: {{scale: {{log_uniform: [0.5, 2.0]}}}}
"""


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--points', type=int, default=20, help='points of the sweep')
    parser.add_argument('--full', action='store_true', help="the issue's 100 points")
    parser.add_argument('--workers', type=int, default=2, help='local worker processes')
    parser.add_argument('--sim-runs', type=int, default=3, help='rcac-sim runs timed')
    args = parser.parse_args(argv)
    if args.full:
        args.points = 100
    return args


def _in_process_s(points) -> float:
    """Mean wall time (s) of simulate + analyse per point, the kernels loaded first."""
    kernels.engine_kernels(scenario_from_parameters(points[0].parameters))
    start_s = time.perf_counter()
    for point in points:
        analyse(simulate(scenario_from_parameters(point.parameters)))
    return (time.perf_counter() - start_s) / len(points)


def _rcac_sim_s(points, runs: int, work: Path) -> float:
    """Mean wall time (s) of ``rcac-sim FILE --json OUT`` in a fresh interpreter."""
    took = []
    for point in points[:runs]:
        scenario_file = work / f'point_{point.point_id}.yaml'
        dump_scenario(scenario_from_parameters(point.parameters), scenario_file)
        command = [sys.executable, '-m', 'rcac_friction_ros.cli.sim', str(scenario_file)]
        command += ['--json', str(work / f'point_{point.point_id}.json')]
        start_s = time.perf_counter()
        subprocess.run(command, cwd=REPO, check=True, capture_output=True)
        took.append(time.perf_counter() - start_s)
    return sum(took) / len(took)


def _sweep_s(spec_path: Path, workers: int, work: Path) -> float:
    command = [sys.executable, '-m', 'rcac_friction_ros.cli.sweep', str(spec_path)]
    command += ['--out', str(work / 'sweep'), '--workers', str(workers)]
    start_s = time.perf_counter()
    subprocess.run(command, cwd=REPO, check=True, capture_output=True)
    return time.perf_counter() - start_s


def main(argv=None) -> int:
    args = parse_args(argv)
    watch = LoadWatch()
    print(f'{cpu_name()}, {os.cpu_count()} CPUs; {args.points} points of {DURATION_S:g} s')
    with tempfile.TemporaryDirectory(prefix='bench_sweep_') as directory:
        work = Path(directory)
        spec_path = work / 'sweep.yaml'
        spec_path.write_text(SPEC.format(duration_s=DURATION_S, points=args.points))
        points = expand_points(load_sweep_spec(spec_path))
        in_process_s = _in_process_s(points)
        rcac_sim_s = _rcac_sim_s(points, args.sim_runs, work)
        sweep_s = _sweep_s(spec_path, args.workers, work)
    print(f'one run in process (simulate + analyse): {in_process_s:.3f} s')
    print(f'one rcac-sim run (fresh interpreter, mean of {args.sim_runs}): {rcac_sim_s:.3f} s')
    print(f'rcac-sweep --workers {args.workers}, {args.points} points: {sweep_s:.1f} s wall')
    for label, cost_s in (('rcac-sim runs', rcac_sim_s), ('in-process runs', in_process_s)):
        target_s = args.points * cost_s / args.workers * TARGET_FACTOR
        verdict = 'met' if sweep_s <= target_s else 'missed'
        print(
            f'target from sequential {label}: {args.points} x {cost_s:.3f} s / {args.workers} '
            f'x {TARGET_FACTOR} = {target_s:.1f} s; sweep / target = {sweep_s / target_s:.2f} '
            f'({verdict})'
        )
    print_load({**watch.finish(), 'cpus': os.cpu_count()})
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
