"""The 2-DOF controller exploration behind docs/reproduction.md's "2-DOF", re-runnable.

Runs families of RCAC settings on Examples 6.1 and 6.2 and prints one line per run: RMS z / A
over the last period, peak |u| over the run and after 1 s, max |q1|, or when the run stopped.
Usage: .venv/bin/python bench/explore_2dof.py [--example 6.1|6.2] [--duration S] [--family F]
"""

import argparse
import dataclasses
import itertools
import sys

import numpy as np

from rcac_friction_ros.core.controllers.rcac.filter_design import nominal_filter
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

FAMILIES = {
    # the paper's settings at the 1 ms control period, over G_f variants and weights
    'paper_1ms': dict(
        decimation=[1],
        filter_mode=['markov', 'numerator'],
        alpha=[1e-4, 1e-2, 1.0],
        control_weight=[0.0, 1.0, 100.0, 1e4],
        use_current_sample=[False],
    ),
    'euler_d3': dict(
        discretisation=['euler'],
        decimation=[1],
        filter_mode=['markov'],
        alpha=[1e-4, 1e-2, 1.0],
        control_weight=[0.0, 1.0],
        use_current_sample=[False],
    ),
    'slow_lag1': dict(
        decimation=[10, 50, 100, 200],
        filter_mode=['markov', 'numerator'],
        alpha=[1e-2, 1.0],
        control_weight=[0.0, 1e-4, 1.0, 1e4],
        use_current_sample=[False],
    ),
    'saturated': dict(
        decimation=[12],
        filter_mode=['numerator'],
        alpha=[10.0],
        control_weight=[1e-5],
        use_current_sample=[True],
        saturation_enabled=[True],
        force_limit_n=[300.0, 1000.0, 5000.0],
    ),
    'bundled_neighbourhood': dict(
        decimation=[8, 12, 15, 20, 25],
        filter_mode=['numerator'],
        alpha=[3.0, 10.0, 30.0],
        control_weight=[1e-6, 1e-5, 1e-4],
        use_current_sample=[True],
    ),
}
PLANT_KEYS = {'discretisation'}


def run(example: str, duration_s: float, family: str) -> None:
    base = load_scenario(resolve_scenario(f'example_{example.replace(".", "_")}'))
    grid = FAMILIES[family]
    for values in itertools.product(*grid.values()):
        setting = dict(zip(grid, values, strict=True))
        plant = dataclasses.replace(
            base.plant, **{k: v for k, v in setting.items() if k in PLANT_KEYS}
        )
        controller = dataclasses.replace(
            base.controller,
            form='paper',
            **{k: v for k, v in setting.items() if k not in PLANT_KEYS},
        )
        scenario = dataclasses.replace(base, plant=plant, controller=controller)
        g_lead = nominal_filter(plant, controller)
        g_lead = g_lead[np.flatnonzero(g_lead)[0]]
        result = simulate(scenario, duration_s=duration_s)
        label = ' '.join(f'{k}={v}' for k, v in setting.items()) + f' (g_lead {g_lead:.2e})'
        if result.stopped_early:
            print(f'{family}: {label}: STOPPED, {result.stopped_early}', flush=True)
            continue
        u, z = result.control_n, result.performance_m
        window = int(round(base.command.period_s() / base.plant.sample_period_s))
        rms = np.sqrt(np.mean(z[-window:] ** 2)) / base.command.amplitude_m
        print(
            f'{family}: {label}: rms_z/A={rms:.2e} peak_u={np.abs(u).max():.2e} '
            f'peak_u_after_1s={np.abs(u[1000:]).max():.2e} '
            f'max_q1={np.abs(result.positions_m[:, 0]).max():.2e}',
            flush=True,
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--example', default='6.1', choices=['6.1', '6.2'])
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--family', choices=[*FAMILIES, 'all'], default='all')
    args = parser.parse_args()
    for family in FAMILIES if args.family == 'all' else [args.family]:
        run(args.example, args.duration, family)
    return 0


if __name__ == '__main__':
    sys.exit(main())
