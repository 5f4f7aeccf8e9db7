"""How the offline engine's cost grows with the controller order and the number of masses, and
what a metrics-only run saves in memory.

Prints, for this machine and its load:

1. closed-loop steps per second (1 step = 1 plant sample, h = 1 ms) of ``engine.simulate`` for
   Example 5.2 (1-DOF LuGre, RCAC every sample) with the controller order n_c = 5, 10, 20, 40,
   80 (``dataclasses.replace`` of ``controller.order``; alpha, R_u and the rest as bundled),
   the median of 3 runs of 60 s simulated after a warm-up, and the slope of log(steps/s)
   against log(n_c) between successive orders (-1: cost linear in n_c, -2: quadratic);
2. the same against the number of masses N = 1, 2, 3, 5: a chain wall-M1-...-MN with the
   plant, GMS friction on every mass, command and RCAC settings of ``config/chain_3_gms.yaml``
   (force on M1, z = r - qN, n_c = 8, controller every 60 samples), 3 runs of 100 s (cheap
   runs: longer, so that the load of other processes averages out);
3. the peak memory of a 600 s run of Example 5.2 with full histories (``simulate``) against a
   metrics-only run (``simulate_metrics``), each in a fresh interpreter: the peak RSS of the
   run minus the RSS after imports and a 1 s warm-up run (the peak is reset there through
   /proc/self/clear_refs and read as VmHWM: ``resource.getrusage``'s ru_maxrss cannot be
   reset and also holds the bench process's RSS at the fork; it is the fallback), and, in
   another fresh interpreter, the tracemalloc peak during the run (numpy arrays are traced),
   with the size of the histories a full run holds, computed from their shapes.

``--plot [FILE]`` also writes the two growth curves (default docs/figures/cost_growth.png):
steps/s against n_c (log-log) and against N.

Usage: ``python bench/bench_growth.py [--quick] [--json FILE] [--plot [FILE]]``
(``--quick``: 5 s and 10 s runs, 1 of each, and a 120 s memory run; indicative only).
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numba
import numpy as np

from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.scenarios import (
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import LoadWatch, bench_parser, finish, machine_entry, print_header  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
FIGURE = REPO / 'docs' / 'figures' / 'cost_growth.png'
ORDERS = (5, 10, 20, 40, 80)
MASS_COUNTS = (1, 2, 3, 5)
ORDER_SCENARIO = 'example_5_2'
CHAIN_SCENARIO = 'chain_3_gms'
MEMORY_SCENARIO = 'example_5_2'
ORDER_DURATION_S, MASS_DURATION_S, MEMORY_DURATION_S = 60.0, 100.0, 600.0  # simulated

_MEMORY_SCRIPT = """
import json, resource, sys, tracemalloc
from pathlib import Path
from rcac_friction_ros.core.engine import simulate, simulate_metrics
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario
mode, name, duration_s, measure = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
run = simulate_metrics if mode == 'metrics' else simulate
scenario = load_scenario(resolve_scenario(name))
def huge_pages_mib():  # transparent huge pages count whole 2 MiB pages in the RSS
    try:
        text = Path('/proc/self/smaps_rollup').read_text()
    except OSError:
        return None
    return int(text.split('AnonHugePages:')[1].split()[0]) / 1024
run(scenario, duration_s=1.0)  # warm-up: kernels compiled or loaded, arrays of a short run
def status_kib(field):
    lines = Path('/proc/self/status').read_text().splitlines()
    return next(int(line.split()[1]) for line in lines if line.startswith(field + ':'))
def peak_kib():  # getrusage's ru_maxrss also holds the forked parent's peak (kept at exec)
    if peak_reset:
        return status_kib('VmHWM')
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
try:  # reset the peak RSS to the current RSS (Linux >= 4.0): import-time peaks drop out
    Path('/proc/self/clear_refs').write_text('5')
    baseline_kib, peak_reset = status_kib('VmRSS'), True
except OSError:
    peak_reset = False
    baseline_kib = peak_kib()
if measure == 'tracemalloc':  # its own bookkeeping would count in the RSS: a run of its own
    tracemalloc.start()
    result = run(scenario, duration_s=duration_s)
    print(json.dumps({'tracemalloc_peak_mib': tracemalloc.get_traced_memory()[1] / 2**20}))
else:
    result = run(scenario, duration_s=duration_s)
    peak = peak_kib()
    print(json.dumps({
        'baseline_rss_mib': baseline_kib / 1024,
        'peak_rss_mib': peak / 1024,
        'rss_growth_mib': (peak - baseline_kib) / 1024,
        'stopped_early': result.stopped_early,
        'peak_reset': peak_reset,
        'anon_huge_pages_mib': huge_pages_mib(),
    }))
"""


def _scenario(name: str):
    return load_scenario(resolve_scenario(name))


def _median_rate(scenario, duration_s: float, runs: int) -> dict:
    """Median wall time of ``runs`` runs (after a warm-up) and the steps/s it gives."""
    simulate(scenario, duration_s=0.1)  # compile or load the kernels for this controller
    walls, stopped = [], ''
    for _ in range(runs):
        start = time.perf_counter()
        result = simulate(scenario, duration_s=duration_s)
        walls.append(time.perf_counter() - start)
        stopped = stopped or result.stopped_early
    wall = float(np.median(walls))
    steps = round(duration_s / scenario.plant.sample_period_s)
    return {'wall_s_each': walls, 'wall_s': wall, 'steps_per_s': steps / wall, 'stopped': stopped}


def order_growth(duration_s: float, runs: int) -> list[dict]:
    """Steps/s of Example 5.2 at each controller order n_c (the other settings as bundled)."""
    base = _scenario(ORDER_SCENARIO)
    rows = []
    for order in ORDERS:
        controller = dataclasses.replace(base.controller, order=order)
        scenario = dataclasses.replace(base, controller=controller)
        rows.append(
            {'order': order, 'simulated_s': duration_s} | _median_rate(scenario, duration_s, runs)
        )
    return rows


def chain(n_masses: int):
    """config/chain_3_gms.yaml with ``n_masses`` masses (GMS friction of mass 1 on each),
    force on M1 and z = r - q_N; controller, command and links as in the file."""
    params = scenario_to_parameters(_scenario(CHAIN_SCENARIO))
    friction = {key: value for key, value in params.items() if key.startswith('friction.')}
    params = {key: value for key, value in params.items() if not key.startswith('friction.')}
    for index in range(1, n_masses + 1):
        for key, value in friction.items():
            if key.startswith('friction.mass_1.'):
                params[key.replace('mass_1', f'mass_{index}', 1)] = value
    params['plant.masses_kg'] = [1.0] * n_masses
    params['plant.performance_mass'] = n_masses
    params['scenario.name'] = f'chain_{n_masses}_gms'
    return scenario_from_parameters(params, f'bench chain of {n_masses}')


def mass_growth(duration_s: float, runs: int) -> list[dict]:
    """Steps/s of the N-mass chain for each N of MASS_COUNTS."""
    rows = []
    for n_masses in MASS_COUNTS:
        scenario = chain(n_masses)
        rows.append(
            {
                'masses': n_masses,
                'order': scenario.controller.order,
                'decimation': scenario.controller.decimation,
                'simulated_s': duration_s,
            }
            | _median_rate(scenario, duration_s, runs)
        )
    return rows


def _history_mib(scenario, duration_s: float) -> float:
    """Bytes of the histories a full run of ``duration_s`` holds (times, r, u, z; positions,
    velocities, friction per mass; the controller records), in MiB."""
    n = round(duration_s / scenario.plant.sample_period_s)
    per_sample = 4 + 3 * scenario.plant.n_masses
    record_every = max(1, round(scenario.theta_record_period_s / scenario.plant.sample_period_s))
    rows = (n - 1) // record_every + 1
    labels = 1 + 3 * scenario.controller.order  # RCAC: trace P, theta
    return 8 * (n * per_sample + rows * (1 + labels)) / 2**20


def memory(duration_s: float) -> dict:
    """Peak memory of a full and a metrics-only run, each in a fresh interpreter."""
    results = {'all': {}, 'metrics': {}}
    for mode in ('all', 'metrics'):
        for measure in ('rss', 'tracemalloc'):
            completed = subprocess.run(
                [
                    sys.executable,
                    '-c',
                    _MEMORY_SCRIPT,
                    mode,
                    MEMORY_SCENARIO,
                    str(duration_s),
                    measure,
                ],
                capture_output=True,
                text=True,
                check=True,
            )
            results[mode] |= json.loads(completed.stdout.strip().splitlines()[-1])
    results['simulated_s'] = duration_s
    results['scenario'] = MEMORY_SCENARIO
    results['full_history_mib'] = _history_mib(_scenario(MEMORY_SCENARIO), duration_s)
    return results


def _slopes(rows: list[dict], key: str) -> list[float | None]:
    """d log(steps/s) / d log(key) between each row and the one before (None for the first)."""
    slopes = [None]
    for before, after in zip(rows, rows[1:], strict=False):
        slopes.append(
            math.log(after['steps_per_s'] / before['steps_per_s'])
            / math.log(after[key] / before[key])
        )
    return slopes


def plot(report: dict, path: Path) -> None:
    import matplotlib
    import matplotlib.ticker

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure, (order_axis, mass_axis) = plt.subplots(1, 2, figsize=(9.0, 3.6))
    orders = [row['order'] for row in report['orders']]
    rates = [row['steps_per_s'] for row in report['orders']]
    order_axis.loglog(orders, rates, 'o-')
    order_axis.set(
        xlabel='controller order n_c',
        ylabel='steps / s (h = 1 ms)',
        title=f'{ORDER_SCENARIO}, RCAC every sample',
    )
    order_axis.set_xticks(orders, [str(order) for order in orders])
    order_axis.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    order_axis.grid(True, which='both', lw=0.4)
    masses = [row['masses'] for row in report['masses']]
    mass_axis.plot(masses, [row['steps_per_s'] for row in report['masses']], 'o-')
    mass_axis.set(
        xlabel='masses N (GMS friction on each)',
        ylabel='steps / s (h = 1 ms)',
        title=f'N-mass chain, {CHAIN_SCENARIO} settings (n_c 8, dec 60)',
        ylim=(0, None),
    )
    mass_axis.set_xticks(masses)
    mass_axis.grid(True, lw=0.4)
    for axis in (order_axis, mass_axis):
        axis.title.set_fontsize(9)
    figure.suptitle(f'{report["machine"]["cpu"]}', fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    print(f'wrote {path}')


def _print_report(report: dict) -> None:
    print_header(report)
    orders = report['orders']
    print(
        f'\n1. {ORDER_SCENARIO} against the controller order (median of {report["runs"]} '
        f'run(s) of {orders[0]["simulated_s"]:g} s simulated)'
    )
    print(f'{"n_c":>5}{"steps/s":>14}{"wall s":>9}{"slope":>8}')
    for row, slope in zip(orders, _slopes(orders, 'order'), strict=True):
        slope_text = '' if slope is None else f'{slope:+.2f}'
        print(f'{row["order"]:>5}{row["steps_per_s"]:>14,.0f}{row["wall_s"]:>9.3f}{slope_text:>8}')
        if row['stopped']:
            print(f'      stopped early: {row["stopped"]}')
    masses = report['masses']
    print(
        f'\n2. N-mass chain, settings of config/{CHAIN_SCENARIO}.yaml (n_c = '
        f'{masses[0]["order"]}, decimation {masses[0]["decimation"]}, GMS on every mass; '
        f'median of {report["runs"]} run(s) of {masses[0]["simulated_s"]:g} s)'
    )
    print(f'{"N":>5}{"steps/s":>14}{"wall s":>9}{"slope":>8}')
    for row, slope in zip(masses, _slopes(masses, 'masses'), strict=True):
        slope_text = '' if slope is None else f'{slope:+.2f}'
        print(
            f'{row["masses"]:>5}{row["steps_per_s"]:>14,.0f}{row["wall_s"]:>9.3f}{slope_text:>8}'
        )
        if row['stopped']:
            print(f'      stopped early: {row["stopped"]}')
    mem = report['memory']
    print(
        f'\n3. peak memory of {mem["scenario"]}, {mem["simulated_s"]:g} s simulated, each in a '
        f'fresh interpreter (over the RSS after imports and a 1 s warm-up run'
        + ('' if mem['all']['peak_reset'] else '; peak not resettable: over the peak so far')
        + ')'
    )
    print(f'{"histories":<16}{"RSS growth MiB":>16}{"tracemalloc MiB":>17}{"baseline RSS":>14}')
    for mode, label in (('all', 'full (simulate)'), ('metrics', 'metrics-only')):
        row = mem[mode]
        print(
            f'{label:<16}{row["rss_growth_mib"]:>16.1f}{row["tracemalloc_peak_mib"]:>17.2f}'
            f'{row["baseline_rss_mib"]:>14.1f}'
        )
    print(f'(a full run holds {mem["full_history_mib"]:.1f} MiB of histories by their shapes)')
    huge = {mode: mem[mode].get('anon_huge_pages_mib') for mode in ('all', 'metrics')}
    if any(huge.values()):
        print(
            f'transparent huge pages at the end: full {huge["all"]:.0f} MiB, metrics-only '
            f'{huge["metrics"]:.0f} MiB (they round the RSS up by 2 MiB pages)'
        )


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, 'short smoke run (~1 min)')
    parser.add_argument(
        '--plot',
        type=Path,
        nargs='?',
        const=FIGURE,
        metavar='FILE',
        help=f'write the figure (default {FIGURE.relative_to(REPO)})',
    )
    args = parser.parse_args(argv)

    quick = args.quick
    runs = 1 if quick else 3
    report = {
        'quick': quick,
        'runs': runs,
        'machine': machine_entry(numpy=np.__version__, numba=numba.__version__),
    }
    watch = LoadWatch()
    report['orders'] = order_growth(5.0 if quick else ORDER_DURATION_S, runs)
    report['masses'] = mass_growth(10.0 if quick else MASS_DURATION_S, runs)
    report['memory'] = memory(120.0 if quick else MEMORY_DURATION_S)
    status = finish(report, watch, _print_report, args.json)
    if args.plot is not None:
        plot(report, args.plot)
    return status


if __name__ == '__main__':
    sys.exit(main())
