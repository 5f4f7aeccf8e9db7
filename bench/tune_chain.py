"""RCAC settings for the 3-mass GMS chain (config/chain_3_gms.yaml): a bounded, staged sweep.

Scenario. ``config/chain_3_gms.yaml`` gives the plant, friction and command (wall-(K, C)-M1-
(K, C)-M2-(K, C)-M3, GMS friction on every mass, force on M1, z = r - q3, r = 2 sin(0.2 pi t)
+ sin(0.4 pi t)); its controller block is what this script chose and is only re-run as a
check. The sweep starts from the tuned 2-DOF controller of ``config/example_6_1.yaml``
(standard form, alpha 1e10, R_u 3e-6, numerator G_f over poles at 3 rad/s, decimation 36,
z and q1 at lag 0, exogenous q1, n_c = 5) and varies six settings: decimation, filter pole
omega_f, alpha, control weight R_u, order n_c and the exogenous signal.

Criterion. Least RMS z / A over the last command period of a 60 s run among the settings that
run to the end (no non-finite stop, finite metrics) with peak |u| after 1 s <= 200 N.

Why staged and not the product. The product of the lists below is 2160 runs (stages 1 x 2) to
61740 (the stage 3 lists), and one-at-a-time search alone gets stuck: the response is rugged
(one step of R_u or omega_f moves RMS z / A by 2x or makes the loop diverge) and the settings
come in coupled groups; coordinate search from the start point on the stage 3 lists stops after
51 runs at decimation 24, omega_f 3, R_u 2e-6 (RMS z / A 2.24e-2, against 7.77e-3 below).
Stage 1 grids the group that sets the loop: the control period (decimation), the target poles
(omega_f; p = exp(-omega_f h_c) couples it to the decimation) and the force/error trade-off
R_u, which is where the 200 N bound binds. Stage 2 takes the best few distinct feasible
settings of stage 1 and grids the adaptation group on each: alpha (initial covariance, the
learning speed), n_c and the exogenous signal. Stage 3 polishes the best point by coordinate
search over all six settings on finer lists (each setting in turn over its whole list, move to
the best feasible value, repeat until a pass changes nothing, at most ``MAX_PASSES`` passes);
its last pass doubles as a one-at-a-time sensitivity check of the result. Runs are cached, so a
setting is never simulated twice. Last, the best ``LONG_CHECKS`` feasible settings and the
2-DOF starting point are re-run for 120 s: does the tracking keep improving or hold, and does
the force stay bounded? The chosen setting is the best 60 s one whose 120 s run is feasible too.

One simulation at a time (no pool): 0.05-0.2 s per 60 s run here (2 cores), the full sweep
262 runs of 60 s plus 6 of 120 s in about 20 s wall, ``--quick`` 36 + 3 runs in about 4 s.
Result (full sweep): decimation 60, omega_f 1.5 rad/s, R_u 1e-6, alpha 1e13, n_c 8, exogenous
r: RMS z / A 7.77e-3 at 60 s (peak u after 1 s 184.8 N), 7.42e-3 at 120 s; the start point
2.99e-2 / 2.94e-2.

Usage::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/tune_chain.py [--quick] [--top N]

(the variable keeps numpy's BLAS, used by the analysis, on one core; the result is the same.)

One line per run goes to stderr; the summary table (sorted by RMS z / A) and the 120 s check
go to stdout.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import math
import sys
import time
from pathlib import Path

import numpy as np

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.config import Scenario
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.scenarios import load_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import log  # noqa: E402

CONFIG_DIR = Path(__file__).resolve().parents[1] / 'config'
SCENARIO_PATH = CONFIG_DIR / 'chain_3_gms.yaml'
START_PATH = CONFIG_DIR / 'example_6_1.yaml'  # the tuned 2-DOF controller: the start point

DURATION_S = 60.0
LONG_DURATION_S = 120.0
FORCE_BOUND_N = 200.0  # peak |u| after 1 s
KEYS = (
    'decimation',
    'filter_pole_rad_s',
    'control_weight',
    'alpha',
    'order',
    'exogenous_signal',
)
SHORT = {
    'decimation': 'dec',
    'filter_pole_rad_s': 'w_f',
    'control_weight': 'R_u',
    'alpha': 'alpha',
    'order': 'n_c',
    'exogenous_signal': 'w',
}

# Stage 1: the loop group (5 x 4 x 6 = 120 runs); stage 2: the adaptation group on the best
# STAGE2_SEEDS of stage 1 (3 x 3 x 2 = 18 runs each); stage 3: finer lists, one at a time.
STAGE1 = {
    'decimation': (12, 24, 36, 48, 72),
    'filter_pole_rad_s': (1.0, 2.0, 3.0, 5.0),
    'control_weight': (1e-7, 3e-7, 1e-6, 3e-6, 1e-5, 1e-4),
}
STAGE2 = {
    'alpha': (1e8, 1e10, 1e12),
    'order': (3, 5, 8),
    'exogenous_signal': ('first_position', 'command'),
}
STAGE3 = {
    'decimation': (12, 18, 24, 30, 36, 48, 60, 72, 96),
    'filter_pole_rad_s': (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0),
    'control_weight': (1e-7, 2e-7, 3e-7, 5e-7, 1e-6, 2e-6, 3e-6, 5e-6, 1e-5, 1e-4),
    'alpha': (1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14),
    'order': (3, 4, 5, 6, 8, 10, 12),
    'exogenous_signal': ('first_position', 'command'),
}
STAGE2_SEEDS = 5
MAX_PASSES = 3
LONG_CHECKS = 5

QUICK_STAGE1 = {
    'decimation': (24, 36, 72),
    'filter_pole_rad_s': (2.0, 3.0),
    'control_weight': (1e-7, 1e-6, 3e-6),
}
QUICK_STAGE2 = {
    'alpha': (1e10, 1e12),
    'order': (5, 8),
    'exogenous_signal': ('first_position', 'command'),
}
QUICK_STAGE3 = {
    'decimation': (24, 36, 72),
    'filter_pole_rad_s': (2.0, 3.0),
    'control_weight': (1e-7, 1e-6, 3e-6),
    'alpha': (1e10, 1e12),
    'order': (5, 8),
    'exogenous_signal': ('first_position', 'command'),
}
QUICK_STAGE2_SEEDS = 2
QUICK_MAX_PASSES = 1
QUICK_LONG_CHECKS = 2

METRIC_KEYS = (
    'rms_z_over_amplitude_last_period',
    'max_abs_z_over_amplitude_last_period',
    't_5pct_s',
    't_1pct_s',
    'peak_abs_u_n',
    'peak_abs_u_after_1s_n',
    'rms_u_last_period_n',
)


def _fmt(value, pattern: str) -> str:
    return '-' if value is None else pattern.format(value)


def label(setting: dict) -> str:
    """``dec=36 w_f=3 R_u=3e-06 alpha=1e+10 n_c=5 w=first_position``."""
    return ' '.join(
        f'{SHORT[key]}={setting[key]:g}'
        if key != 'exogenous_signal'
        else f'{SHORT[key]}={setting[key]}'
        for key in KEYS
    )


def start_setting() -> dict:
    """The six swept settings of the 2-DOF controller (``config/example_6_1.yaml``)."""
    controller = load_scenario(START_PATH).controller
    return {key: getattr(controller, key) for key in KEYS}


def base_scenario() -> Scenario:
    """The chain scenario with the 2-DOF controller; only the swept settings change later."""
    scenario = load_scenario(SCENARIO_PATH)
    return dataclasses.replace(scenario, controller=load_scenario(START_PATH).controller)


class Sweep:
    """Runs settings on ``base`` (cached by setting), one line each; feasibility per criterion.

    Parameters
    ----------
    base : the scenario whose controller the settings replace.
    duration_s : simulated time of every run (s).
    """

    def __init__(self, base: Scenario, duration_s: float):
        self.base = base
        self.duration_s = duration_s
        self.rows: dict[tuple, dict] = {}
        self.wall_s = 0.0

    def run(self, setting: dict, stage: str) -> dict:
        """The row of ``setting`` (metrics, ``feasible``, ``verdict``, ``wall_s``)."""
        key = tuple(setting[name] for name in KEYS)
        if key in self.rows:
            return self.rows[key]
        controller = dataclasses.replace(self.base.controller, **setting)
        scenario = dataclasses.replace(self.base, controller=controller)
        start = time.perf_counter()
        with np.errstate(all='ignore'):  # a diverging run's metrics overflow
            metrics = analyse(simulate(scenario, duration_s=self.duration_s))
        row = {name: metrics[name] for name in METRIC_KEYS}
        row.update(setting=dict(setting), stage=stage, wall_s=time.perf_counter() - start)
        row['verdict'] = verdict(row, metrics['stopped_early'])
        row['feasible'] = row['verdict'] == 'ok'
        self.wall_s += row['wall_s']
        self.rows[key] = row
        log(
            f'[{len(self.rows):3d}] {stage} {label(setting)}: RMS z/A '
            f'{_fmt(row["rms_z_over_amplitude_last_period"], "{:.3e}")}, peak u after 1 s '
            f'{_fmt(row["peak_abs_u_after_1s_n"], "{:.4g}")} N, {row["verdict"]} '
            f'({row["wall_s"]:.2f} s)'
        )
        return row

    def best(self, rows=None, count: int = 1) -> list[dict]:
        """The ``count`` feasible rows of least RMS z / A (of ``rows``, default all)."""
        rows = self.rows.values() if rows is None else rows
        feasible = [row for row in rows if row['feasible']]
        return sorted(feasible, key=lambda row: row['rms_z_over_amplitude_last_period'])[:count]


def verdict(row: dict, stopped_early: str) -> str:
    """'ok', or why the run fails the criterion."""
    rms = row['rms_z_over_amplitude_last_period']
    if stopped_early:
        return f'stopped ({stopped_early})'
    if rms is None or not math.isfinite(rms) or not math.isfinite(row['peak_abs_u_n']):
        return 'diverged'
    if row['peak_abs_u_after_1s_n'] > FORCE_BOUND_N:
        return f'peak u after 1 s > {FORCE_BOUND_N:g} N'
    return 'ok'


def grid(center: dict, lists: dict):
    """Settings equal to ``center`` except the product of ``lists``."""
    for values in itertools.product(*lists.values()):
        yield {**center, **dict(zip(lists, values, strict=True))}


def coordinate_search(sweep: Sweep, start: dict, lists: dict, max_passes: int) -> dict:
    """One-at-a-time search from ``start``; each setting over its whole list, best kept."""
    current = dict(start)
    for index in range(max_passes):
        changed = False
        for key in KEYS:
            rows = [
                sweep.run({**current, key: value}, f'stage 3 pass {index + 1}')
                for value in lists[key]
            ]
            best = sweep.best(rows + [sweep.run(current, 'stage 3')])
            if best and best[0]['setting'][key] != current[key]:
                current = dict(best[0]['setting'])
                changed = True
        if not changed:
            break
    return current


def tune(quick: bool) -> tuple[Sweep, dict]:
    """Stages 1-3 (module docstring) at 60 s; the sweep and the start setting."""
    stage1, stage2, stage3 = (
        (QUICK_STAGE1, QUICK_STAGE2, QUICK_STAGE3) if quick else (STAGE1, STAGE2, STAGE3)
    )
    seeds = QUICK_STAGE2_SEEDS if quick else STAGE2_SEEDS
    passes = QUICK_MAX_PASSES if quick else MAX_PASSES
    sweep = Sweep(base_scenario(), DURATION_S)
    start = start_setting()
    sweep.run(start, 'start')
    stage1_rows = [sweep.run(setting, 'stage 1') for setting in grid(start, stage1)]
    for seed in sweep.best(stage1_rows, seeds) or [sweep.rows[tuple(start.values())]]:
        for setting in grid(seed['setting'], stage2):
            sweep.run(setting, 'stage 2')
    best = sweep.best()
    coordinate_search(sweep, best[0]['setting'] if best else start, stage3, passes)
    return sweep, start


def long_check(sweep: Sweep, start: dict, count: int) -> list[dict]:
    """120 s runs of the ``count`` best feasible settings and of the start setting."""
    long_sweep = Sweep(sweep.base, LONG_DURATION_S)
    checks = []
    candidates = [row['setting'] for row in sweep.best(count=count)]
    if start not in candidates:
        candidates.append(start)
    for setting in candidates:
        short = sweep.run(setting, '60 s')
        checks.append({'short': short, 'long': long_sweep.run(setting, '120 s')})
    return checks


def summary(sweep: Sweep, top: int) -> str:
    """Markdown table of the runs, sorted by RMS z / A (diverged last); ``top`` 0: all."""
    rows = sorted(
        sweep.rows.values(),
        key=lambda row: (
            row['rms_z_over_amplitude_last_period']
            if row['rms_z_over_amplitude_last_period'] is not None
            and math.isfinite(row['rms_z_over_amplitude_last_period'])
            else math.inf
        ),
    )
    feasible = sum(row['feasible'] for row in rows)
    lines = [
        f'{len(rows)} runs of {DURATION_S:g} s, {feasible} feasible (peak u after 1 s <= '
        f'{FORCE_BOUND_N:g} N, no stop); {"all" if not top else f"best {top}"} by RMS z / A:\n',
        '| # | decimation | omega_f (rad/s) | R_u | alpha | n_c | exogenous | RMS z / A '
        '| max abs(z) / A | peak u (N) | peak u after 1 s (N) | RMS u (N) | stage | verdict |',
        '|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---|---|',
    ]
    for rank, row in enumerate(rows[:top] if top else rows, start=1):
        setting = row['setting']
        lines.append(
            f'| {rank} | {setting["decimation"]} | {setting["filter_pole_rad_s"]:g} '
            f'| {setting["control_weight"]:g} | {setting["alpha"]:g} | {setting["order"]} '
            f'| {setting["exogenous_signal"]} '
            f'| {_fmt(row["rms_z_over_amplitude_last_period"], "{:.3e}")} '
            f'| {_fmt(row["max_abs_z_over_amplitude_last_period"], "{:.3e}")} '
            f'| {_fmt(row["peak_abs_u_n"], "{:.4g}")} '
            f'| {_fmt(row["peak_abs_u_after_1s_n"], "{:.4g}")} '
            f'| {_fmt(row["rms_u_last_period_n"], "{:.3g}")} | {row["stage"]} '
            f'| {row["verdict"]} |'
        )
    return '\n'.join(lines)


def long_table(checks: list[dict], start: dict) -> str:
    """Markdown table of the 60 s against the 120 s runs."""
    lines = [
        f'\n{LONG_DURATION_S:g} s check (the {DURATION_S:g} s metrics beside):\n',
        '| setting | RMS z / A 60 s | RMS z / A 120 s | max abs(z) / A 120 s | t 5 % / 1 % 120 s '
        '(s) | peak u after 1 s 60 / 120 s (N) | RMS u 120 s (N) | verdict 120 s |',
        '|---|---:|---:|---:|---:|---:|---:|---|',
    ]
    for check in checks:
        short, long = check['short'], check['long']
        name = label(short['setting']) + (' (start)' if short['setting'] == start else '')
        lines.append(
            f'| {name} | {_fmt(short["rms_z_over_amplitude_last_period"], "{:.3e}")} '
            f'| {_fmt(long["rms_z_over_amplitude_last_period"], "{:.3e}")} '
            f'| {_fmt(long["max_abs_z_over_amplitude_last_period"], "{:.3e}")} '
            f'| {_fmt(long["t_5pct_s"], "{:.2f}")} / {_fmt(long["t_1pct_s"], "{:.2f}")} '
            f'| {_fmt(short["peak_abs_u_after_1s_n"], "{:.4g}")} / '
            f'{_fmt(long["peak_abs_u_after_1s_n"], "{:.4g}")} '
            f'| {_fmt(long["rms_u_last_period_n"], "{:.3g}")} | {long["verdict"]} |'
        )
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='coarse lists (a smoke test)')
    parser.add_argument('--top', type=int, default=30, help='rows of the summary (0: all)')
    args = parser.parse_args(argv)

    start_time = time.perf_counter()
    sweep, start = tune(args.quick)
    checks = long_check(sweep, start, QUICK_LONG_CHECKS if args.quick else LONG_CHECKS)
    print(summary(sweep, args.top))
    print(long_table(checks, start))

    chosen = next(
        (check for check in checks if check['short']['feasible'] and check['long']['feasible']),
        None,
    )
    if chosen is None:
        print('\nno setting is feasible at both 60 s and 120 s')
        return 1
    print(f'\nchosen (best 60 s, feasible at 120 s too): {label(chosen["short"]["setting"])}')
    file_setting = {key: getattr(load_scenario(SCENARIO_PATH).controller, key) for key in KEYS}
    file_row = sweep.run(file_setting, 'file')
    same = 'the same setting' if file_setting == chosen['short']['setting'] else 'differs'
    print(
        f'{SCENARIO_PATH.name} controller ({same}): RMS z / A '
        f'{_fmt(file_row["rms_z_over_amplitude_last_period"], "{:.3e}")}, {file_row["verdict"]}'
    )
    log(
        f'{len(sweep.rows)} runs of {DURATION_S:g} s and {len(checks)} of {LONG_DURATION_S:g} s, '
        f'{time.perf_counter() - start_time:.1f} s wall'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
