"""The gentle start: bundled RCAC settings against the settings rule, on the 1-DOF examples and
where a new user's first try failed (docs/control.md, "A gentle start").

    python bench/gentle_start.py [--duration S] [--factors 2,3,5,7,10] [--plot FILE.png]

Each case runs offline for ``--duration`` (100 s: RMS over the last 20 s command period). The
rule (``controller.auto_settings``) is applied with the nominal model equal to the case's plant
(the "model" cases: mass or stiffness of the model off by 30 %) and the friction bound F_f a
user would read off the friction model's settings (f_C, f_s, or sum lambda_i Delta_i). Prints
a markdown table (bundled, then the rule at c = 5) and, over the force factors c, the
trade-off of peak |u| / RMS u against RMS z / A and settling; ``--plot`` draws it (a Pareto
plot).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from rcac_friction_ros.core.analysis import analyse  # noqa: E402
from rcac_friction_ros.core.engine import simulate  # noqa: E402
from rcac_friction_ros.scenarios import (  # noqa: E402
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)

RULE_KEYS = ('alpha', 'control_weight', 'saturation_enabled', 'force_limit_n')
TARGET_RATIO, TARGET_RMS, TARGET_SETTLING_S = 10.0, 3e-4, 2.0


def friction_bound_n(params: dict) -> float:
    """What a user reads off the friction settings of mass 1: f_C, max(f_C, f_s), or the sum
    of the Maxwell-slip element limits lambda_i Delta_i."""
    model = params['friction.mass_1.model']
    if model == 'dahl':
        return params['friction.mass_1.coulomb_force_n']
    if model == 'lugre':
        return max(
            params['friction.mass_1.coulomb_force_n'], params['friction.mass_1.stiction_force_n']
        )
    if model == 'maxwell_slip':
        stiffness = params['friction.mass_1.element_stiffness_n_per_m']
        return float(np.dot(stiffness, params['friction.mass_1.element_deadband_m']))
    return 0.0


def _scaled(values, factor):
    return [factor * v for v in values]


def cases() -> dict[str, dict]:
    """Case name -> the flat parameters of its scenario (bundled controller settings)."""

    def example(name):
        return scenario_to_parameters(load_scenario(resolve_scenario(name)))

    found = {
        name: example(name)
        for name in (
            'example_5_1',
            'example_5_2',
            'example_5_3',
            'example_5_4_dahl',
            'example_5_4_lugre',
        )
    }
    base_2, base_1 = found['example_5_2'], found['example_5_1']
    for factor in (0.1, 10.0):
        found[f'5.2 amplitude x{factor:g}'] = {
            **base_2,
            'command.amplitudes_m': _scaled(base_2['command.amplitudes_m'], factor),
        }
    step = {k: v for k, v in base_1.items() if not k.startswith('command.')}
    found['5.1 step 5 m'] = {**step, 'command.kind': 'step', 'command.step_height_m': 5.0}
    for factor in (0.2, 5.0):
        found[f'5.1 mass x{factor:g}'] = {
            **base_1,
            'plant.masses_kg': _scaled(base_1['plant.masses_kg'], factor),
        }
    omega = base_2['command.frequencies_rad_s'][0]
    found['5.2 two tones'] = {
        **base_2,
        'command.amplitudes_m': [5.0, 2.0],
        'command.frequencies_rad_s': [omega, 3.0 * omega],
        'command.phases_rad': [0.0, 0.0],
    }
    for key in ('mass_scale', 'stiffness_scale'):
        for factor in (0.7, 1.3):  # the model is wrong, the plant is the example's
            found[f'5.1 model {key.split("_")[0]} x{factor:g}'] = {
                **base_1,
                f'controller.nominal_model.{key}': factor,
            }
    return found


def with_rule(params: dict, factor: float) -> dict:
    ruled = {k: v for k, v in params.items() if k.removeprefix('controller.') not in RULE_KEYS}
    ruled['controller.auto_settings'] = True
    ruled['controller.auto_force_factor'] = factor
    ruled['controller.nominal_model.friction_force_n'] = friction_bound_n(params)
    return ruled


def run(params: dict, duration_s: float) -> dict:
    scenario = scenario_from_parameters(params, 'bench').with_duration(duration_s)
    metrics = analyse(simulate(scenario))
    ratio = metrics['peak_abs_u_n'] / metrics['rms_u_last_period_n']
    settling = metrics['t_1pct_s']
    met = (
        ratio <= TARGET_RATIO
        and metrics['rms_z_over_amplitude_last_period'] <= TARGET_RMS
        and settling is not None
        and settling <= TARGET_SETTLING_S
    )
    return {**metrics, 'ratio': ratio, 'met': met}


def row(case: str, variant: str, m: dict) -> str:
    settling = 'never' if m['t_1pct_s'] is None else f'{m["t_1pct_s"]:.3f}'
    return (
        f'| {case} | {variant} | {m["peak_abs_u_n"]:.1f} | {m["rms_u_last_period_n"]:.2f} | '
        f'{m["ratio"]:.1f} | {m["rms_z_over_amplitude_last_period"]:.2e} | {settling} | '
        f'{"yes" if m["met"] else "no"} |'
    )


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7.5, 5.0))
    variants = list(dict.fromkeys(variant for _, variant in results))
    markers = dict(zip(variants, 'osD^v<>p', strict=False))
    for variant in variants:
        points = [
            (m['rms_z_over_amplitude_last_period'], m['ratio'], m['met'])
            for (_, v), m in results.items()
            if v == variant
        ]
        x, y, met = (np.array(column) for column in zip(*points, strict=True))
        axis.scatter(x, y, marker=markers[variant], label=variant, alpha=0.8)
        axis.scatter(x[~met.astype(bool)], y[~met.astype(bool)], marker='x', color='k', s=20)
    axis.axhline(TARGET_RATIO, color='grey', lw=0.8, ls='--')
    axis.axvline(TARGET_RMS, color='grey', lw=0.8, ls='--')
    axis.set(
        xscale='log',
        yscale='log',
        xlabel='RMS z / A, last period',
        ylabel='peak |u| / RMS u (last period)',
        title='Start-up force against tracking, bundled settings and the rule (x: target missed)',
    )
    axis.title.set_fontsize(9)
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    print(f'wrote {path}')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=100.0)
    parser.add_argument('--factors', default='2,3,5,7,10')
    parser.add_argument('--plot', type=Path)
    args = parser.parse_args()
    factors = [float(f) for f in args.factors.split(',')]
    results = {}
    started = time.monotonic()
    all_cases = cases()
    for i, (case, params) in enumerate(all_cases.items(), start=1):
        results[case, 'bundled'] = run(params, args.duration)
        for factor in factors:
            results[case, f'rule c = {factor:g}'] = run(with_rule(params, factor), args.duration)
        elapsed = time.monotonic() - started
        print(f'[{i}/{len(all_cases)}] {case} ({elapsed:.0f} s)', file=sys.stderr)
    header = (
        '| case | settings | peak abs(u) (N) | RMS u last period (N) | peak / RMS u | '
        'RMS z / A | 1 % settling (s) | target met |'
    )
    print(header)
    print('|---|---|---:|---:|---:|---:|---:|---|')
    for case in all_cases:
        for variant in ('bundled', 'rule c = 5'):
            if (case, variant) in results:
                print(row(case, variant, results[case, variant]))
    print('\ntrade-off over c (all cases):')
    for factor in factors:
        chosen = [m for (_, v), m in results.items() if v == f'rule c = {factor:g}']
        ratios = [m['ratio'] for m in chosen]
        met = sum(m['met'] for m in chosen)
        print(
            f'c = {factor:g}: peak / RMS u {min(ratios):.1f}-{max(ratios):.1f}, '
            f'targets met in {met} of {len(chosen)}'
        )
    if args.plot:
        plot(results, args.plot)
    return 0


if __name__ == '__main__':
    sys.exit(main())
