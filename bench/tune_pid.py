"""PID baselines for the 1-DOF Examples 5.1-5.4: a pole-placement rule and a sweep around it.

Rule. From the nominal linear plant M y'' + C y' + K y = u of each example (friction left out:
it is the disturbance the integral rejects), u = K_p e + K_i int(e) + K_d e' + K_ff r with
K_ff = K (static feedforward of r) gives the closed-loop characteristic polynomial
M s^3 + (C + K_d) s^2 + (K + K_p) s + K_i. Placing a triple pole at -p, M (s + p)^3:

    K_d = 3 p M - C,   K_p = 3 p^2 M - K,   K_i = p^3 M,   K_ff = K,

with the derivative on the error (no command steps here), low-passed with time constant T_f,
and the other PID settings at their defaults (no saturation, integral clamp +-1000 N).

Sweep. p in {2, 3, 5, 7, 10, 15, 20, 30, 50, 70, 100, 150} rad/s: from 6 times the command
frequency pi/10 rad/s up to beyond where the phase margin bound below is lost for every T_f
(p = 150: at most 33 deg); T_f in {1, 2, 5, 10} ms: from one sample h (T_f = 0, the raw
difference, would pass measurement noise with gain K_d / h on a real loop) to 10 ms, whose
filter pole 1/T_f = 100 rad/s already sits below the crossover (about 3 p) for p >= 35.
Every setting runs the example's full 100 s.

Criterion. Per example, the least RMS z / A over the last command period among the settings
that (1) finish (no non-finite value) and reach the 1 % band (t_1pct_s not None); (2) use no
more force than the example's RCAC run: peak |u| and peak |u| after 1 s not above RCAC's;
(3) keep a phase margin of at least 45 deg on the nominal sampled loop (ZOH plant u -> y at h,
the PID as implemented: filter, integral of e(0..k-1)) with all closed-loop poles inside the
unit circle. (3) is there because the runs are noise-free: the error falls about as p^-3 and
(1)-(2) alone would take the largest gain the force budget allows, whatever its robustness.
Ties (RMS within 1 % of the least) go to the larger phase margin.

Usage::

    .venv/bin/python bench/tune_pid.py [--example NAME] [--quick] [--write]

``--write`` writes ``config/<example>_pid.yaml`` for each chosen setting (the example's file
with only the controller block replaced); ``--quick`` runs a coarse grid (not with --write).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
from scipy import signal

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.config import Scenario
from rcac_friction_ros.core.controllers.pid import PidConfig, frequency_response
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.plant import PlantConfig, control_period_model
from rcac_friction_ros.scenarios import (
    load_scenario,
    resolve_scenario,
    scenario_to_parameters,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import log  # noqa: E402

EXAMPLES = ('example_5_1', 'example_5_2', 'example_5_3', 'example_5_4_dahl', 'example_5_4_lugre')
BANDWIDTHS_RAD_S = (2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 50.0, 70.0, 100.0, 150.0)
FILTER_TIMES_S = (1.0e-3, 2.0e-3, 5.0e-3, 10.0e-3)
QUICK_BANDWIDTHS_RAD_S = (5.0, 20.0, 70.0)
QUICK_FILTER_TIMES_S = (1.0e-3, 5.0e-3)
MIN_PHASE_MARGIN_DEG = 45.0
TIE_FRACTION = 0.01  # RMS z / A within this fraction of the least counts as a tie
MARGIN_GRID_POINTS = 20000  # log-spaced tones from 1e-5 rad/sample to pi
FRICTION_NAMES = {'dahl': 'Dahl', 'lugre': 'LuGre'}
CONFIG_DIR = Path(__file__).resolve().parents[1] / 'config'
METRIC_KEYS = (
    'rms_z_over_amplitude_last_period',
    't_1pct_s',
    'peak_abs_u_n',
    'peak_abs_u_after_1s_n',
    'rms_u_last_period_n',
)


def pole_placement_config(
    plant: PlantConfig, bandwidth_rad_s: float, filter_time_s: float
) -> PidConfig:
    """The PID of the rule: triple closed-loop pole at -p of the nominal 1-DOF plant."""
    if plant.n_masses != 1:
        raise ValueError(f'the rule is for a 1-DOF plant, not {plant.n_masses} masses')
    p, mass_kg = bandwidth_rad_s, plant.masses_kg[0]
    stiffness, damping = plant.spring_stiffness_n_per_m, plant.damping_n_s_per_m
    return PidConfig(
        proportional_gain_n_per_m=3.0 * p**2 * mass_kg - stiffness,
        integral_gain_n_per_m_s=p**3 * mass_kg,
        derivative_gain_n_s_per_m=3.0 * p * mass_kg - damping,
        derivative_filter_time_s=filter_time_s,
        derivative_source='error',
        feedforward_gain_n_per_m=stiffness,
    )


def pid_scenario(rcac: Scenario, config: PidConfig) -> Scenario:
    """``rcac`` with only the controller replaced, named ``<name>_pid``."""
    return dataclasses.replace(
        rcac,
        name=f'{rcac.name}_pid',
        description=f'PID baseline for {rcac.description.replace(", 1-DOF oscillator", "")}',
        controller=config,
    )


def nominal_margins(plant: PlantConfig, config: PidConfig) -> tuple[float, float]:
    """(phase margin (deg), largest closed-loop pole modulus) of the nominal sampled loop.

    The loop is L(z) = C(z) G(z): G the frictionless plant u -> y held over h (the engine's
    own model), C the PID's U/Z from :func:`~pid.frequency_response`. The margin is the least
    over the gain crossovers of 180 deg + angle(L), the phase unwrapped from the integrator's
    -90 deg at low frequency; nan without a crossover.
    """
    h_c = config.decimation * plant.sample_period_s
    a_step, b_step, c_out = control_period_model(plant, config.decimation)
    numerator, denominator = signal.ss2tf(a_step, b_step, c_out, np.zeros((1, 1)))
    numerator = np.trim_zeros(numerator[0], 'f')
    tones = np.logspace(-5.0, math.log10(math.pi), MARGIN_GRID_POINTS)
    z = np.exp(1j * tones)
    plant_response = np.polyval(numerator, z) / np.polyval(denominator, z)
    pid_response = np.array([frequency_response(config, h_c, tone)[0] for tone in tones])
    loop = pid_response * plant_response
    phase_deg = np.degrees(np.unwrap(np.angle(loop)))
    crossings = np.flatnonzero(np.diff(np.sign(np.abs(loop) - 1.0)))
    margin_deg = float(min(180.0 + phase_deg[crossings])) if crossings.size else math.nan

    # characteristic polynomial D_c D_g + N_c N_g, C(z) = N_c / ((z - 1)(z - a_f))
    pole = 0.0
    if config.derivative_filter_time_s > 0.0:
        pole = math.exp(-h_c / config.derivative_filter_time_s)
    integrator, lag = np.array([1.0, -1.0]), np.array([1.0, -pole])
    pid_numerator = (
        config.proportional_gain_n_per_m * np.polymul(integrator, lag)
        + np.pad(config.integral_gain_n_per_m_s * h_c * lag, (1, 0))
        + config.derivative_gain_n_s_per_m
        * (1.0 - pole)
        / h_c
        * np.polymul(integrator, integrator)
    )
    characteristic = np.polyadd(
        np.polymul(np.polymul(integrator, lag), denominator),
        np.polymul(pid_numerator, numerator),
    )
    radius = float(np.max(np.abs(np.roots(characteristic))))
    return margin_deg, radius


def run(scenario: Scenario) -> dict:
    """The metrics of :data:`METRIC_KEYS`, ``stopped_early`` and ``wall_s`` of one run."""
    start = time.perf_counter()
    with np.errstate(over='ignore', invalid='ignore'):  # a diverging run's metrics overflow
        metrics = analyse(simulate(scenario))
    row = {key: metrics[key] for key in METRIC_KEYS}
    row['stopped_early'] = metrics['stopped_early']
    row['wall_s'] = time.perf_counter() - start
    return row


def rejection(row: dict, budget: dict) -> str:
    """Why ``row`` fails the criterion (constraints (1)-(3)), or '' when it passes."""
    if row['stopped_early']:
        return 'stopped early'
    if row['rms_z_over_amplitude_last_period'] is None:
        return 'diverged'
    if not row['pole_radius'] < 1.0:
        return 'nominal loop unstable'
    if row['t_1pct_s'] is None:
        return 'no 1 % band'
    if row['peak_abs_u_n'] > budget['peak_abs_u_n']:
        return 'peak u > RCAC'
    if row['peak_abs_u_after_1s_n'] > budget['peak_abs_u_after_1s_n']:
        return 'peak u after 1 s > RCAC'
    if not row['phase_margin_deg'] >= MIN_PHASE_MARGIN_DEG:
        return f'PM < {MIN_PHASE_MARGIN_DEG:g} deg'
    return ''


def select(rows: list[dict]) -> dict | None:
    """The passing row of least RMS z / A; ties within TIE_FRACTION: the larger margin."""
    passing = [row for row in rows if not row['rejection']]
    if not passing:
        return None
    least = min(row['rms_z_over_amplitude_last_period'] for row in passing)
    tied = [
        row
        for row in passing
        if row['rms_z_over_amplitude_last_period'] <= (1.0 + TIE_FRACTION) * least
    ]
    return max(tied, key=lambda row: row['phase_margin_deg'])


def tune(name: str, bandwidths_rad_s, filter_times_s, counter: list[int]) -> dict:
    """Run the RCAC example and the grid; the rows, the RCAC budget and the chosen row."""
    path = resolve_scenario(name)
    rcac = load_scenario(path)
    log(f'{name}: RCAC run (force budget)')
    budget = run(rcac)
    rows = []
    for bandwidth_rad_s in bandwidths_rad_s:
        for filter_time_s in filter_times_s:
            counter[0] += 1
            config = pole_placement_config(rcac.plant, bandwidth_rad_s, filter_time_s)
            row = run(pid_scenario(rcac, config))
            row['phase_margin_deg'], row['pole_radius'] = nominal_margins(rcac.plant, config)
            row.update(bandwidth_rad_s=bandwidth_rad_s, filter_time_s=filter_time_s)
            row['config'] = config
            row['rejection'] = rejection(row, budget)
            rows.append(row)
            log(
                f'[{counter[0]}/{counter[1]}] {name} p = {bandwidth_rad_s:g} rad/s, '
                f'T_f = {filter_time_s * 1e3:g} ms: RMS z / A '
                f'{_fmt(row["rms_z_over_amplitude_last_period"], "{:.3e}")}, peak u '
                f'{_fmt(row["peak_abs_u_n"], "{:.4g}")} N, PM {row["phase_margin_deg"]:.1f} deg'
                f' ({row["wall_s"]:.2f} s)'
            )
    chosen = select(rows)
    return {
        'name': name,
        'path': path,
        'rcac': rcac,
        'budget': budget,
        'rows': rows,
        'chosen': chosen,
    }


def _fmt(value, pattern: str) -> str:
    return 'never' if value is None else pattern.format(value)


def table(result: dict) -> str:
    """Markdown table of one example's sweep; the chosen row marked."""
    budget = result['budget']
    lines = [
        f'### {result["name"]}\n',
        f'RCAC: RMS z / A {_fmt(budget["rms_z_over_amplitude_last_period"], "{:.3e}")}, '
        f'peak u {budget["peak_abs_u_n"]:.1f} N, peak u after 1 s '
        f'{budget["peak_abs_u_after_1s_n"]:.1f} N (the force budget)\n',
        '| p (rad/s) | T_f (ms) | K_p (N/m) | K_i (N/(m s)) | K_d (N s/m) | PM (deg) '
        '| RMS z / A | t 1 % (s) | peak u (N) | peak u after 1 s (N) | RMS u (N) | verdict |',
        '|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|',
    ]
    for row in result['rows']:
        config = row['config']
        verdict = 'chosen' if row is result['chosen'] else row['rejection'] or 'ok'
        lines.append(
            f'| {row["bandwidth_rad_s"]:g} | {row["filter_time_s"] * 1e3:g} '
            f'| {config.proportional_gain_n_per_m:.6g} | {config.integral_gain_n_per_m_s:.6g} '
            f'| {config.derivative_gain_n_s_per_m:.6g} | {row["phase_margin_deg"]:.1f} '
            f'| {_fmt(row["rms_z_over_amplitude_last_period"], "{:.3e}")} '
            f'| {_fmt(row["t_1pct_s"], "{:.3f}")} | {_fmt(row["peak_abs_u_n"], "{:.4g}")} '
            f'| {_fmt(row["peak_abs_u_after_1s_n"], "{:.4g}")} '
            f'| {_fmt(row["rms_u_last_period_n"], "{:.3f}")} | {verdict} |'
        )
    return '\n'.join(lines)


# ------------------------------------------------------------------------- config files


def yaml_float(value: float) -> str:
    """A float as YAML 1.1 reads it back: a decimal point, a signed exponent ('1.0e+5')."""
    text = repr(float(value))
    if 'e' in text:
        mantissa, exponent = text.split('e')
        if '.' not in mantissa:
            mantissa += '.0'
        text = f'{mantissa}e{int(exponent):+d}'
    return text


def _grid_text(values, scale: float) -> str:
    return ', '.join(f'{value * scale:g}' for value in values)


def config_text(result: dict) -> str:
    """The ``<example>_pid.yaml`` text: the RCAC file's plant, friction and command lines."""
    name, budget, chosen = result['name'], result['budget'], result['chosen']
    rcac_lines = result['path'].read_text(encoding='utf-8').splitlines()
    body = rcac_lines[rcac_lines.index('/**:') : rcac_lines.index('    controller:')]
    scenario = pid_scenario(result['rcac'], chosen['config'])
    for index, line in enumerate(body):
        if line.startswith('      name: '):
            body[index] = f'      name: {scenario.name}'
        elif line.startswith('      description: '):
            body[index] = f'      description: {scenario.description}'
    config = chosen['config']
    p = chosen['bandwidth_rad_s']
    number, case = name.removeprefix('example_').replace('_', '.', 1).partition('_')[::2]
    label = f'{number}, {FRICTION_NAMES[case]} case' if case else number
    paragraphs = [
        f'PID baseline for Example {label}: {name}.yaml with only the controller replaced '
        '(same plant, friction, command, duration). Written by bench/tune_pid.py --write.',
        'Rule: triple closed-loop pole at -p for the nominal plant M s^2 + C s + K (friction is '
        'the disturbance the integral rejects): K_d = 3 p M - C, K_p = 3 p^2 M - K, '
        'K_i = p^3 M, K_ff = K.',
        f'Sweep, 100 s runs: p in {{{_grid_text(BANDWIDTHS_RAD_S, 1.0)}}} rad/s, T_f in '
        f'{{{_grid_text(FILTER_TIMES_S, 1e3)}}} ms. Criterion: least RMS z / A (last period) '
        f'with the 1 % band reached, peak |u| <= {budget["peak_abs_u_n"]:.1f} N and peak |u| '
        f"after 1 s <= {budget['peak_abs_u_after_1s_n']:.1f} N (the RCAC run's), nominal "
        f'phase margin >= {MIN_PHASE_MARGIN_DEG:g} deg; ties within {TIE_FRACTION * 100:g} %: the '
        'larger margin.',
        f'Chosen: p = {p:g} rad/s, T_f = {chosen["filter_time_s"] * 1e3:g} ms: RMS z / A '
        f'{chosen["rms_z_over_amplitude_last_period"]:.3e}, t 1 % {chosen["t_1pct_s"]:.3f} s, '
        f'peak |u| {chosen["peak_abs_u_n"]:.1f} N, peak |u| after 1 s '
        f'{chosen["peak_abs_u_after_1s_n"]:.2f} N, RMS u {chosen["rms_u_last_period_n"]:.3f} N, '
        f'phase margin {chosen["phase_margin_deg"]:.1f} deg.',
    ]
    header = [f'# {line}' for text in paragraphs for line in textwrap.wrap(text, 95)]
    controller = [
        '    controller:',
        f'      type: pid  # triple pole at -p, p = {p:g} rad/s',
        f'      proportional_gain_n_per_m: {yaml_float(config.proportional_gain_n_per_m)}'
        '  # K_p = 3 p^2 M - K',
        f'      integral_gain_n_per_m_s: {yaml_float(config.integral_gain_n_per_m_s)}'
        '  # K_i = p^3 M',
        f'      derivative_gain_n_s_per_m: {yaml_float(config.derivative_gain_n_s_per_m)}'
        '  # K_d = 3 p M - C',
        f'      derivative_filter_time_s: {yaml_float(config.derivative_filter_time_s)}  # T_f',
        f'      derivative_source: {config.derivative_source}  # rate of e = r - y',
        f'      feedforward_gain_n_per_m: {yaml_float(config.feedforward_gain_n_per_m)}'
        '  # K_ff = K, static feedforward of r',
    ]
    return '\n'.join(header + body + controller) + '\n'


def write_config(result: dict) -> Path:
    """Write ``config/<example>_pid.yaml``; check it loads back as the chosen scenario."""
    path = CONFIG_DIR / f'{result["name"]}_pid.yaml'
    path.write_text(config_text(result), encoding='utf-8')
    expected = pid_scenario(result['rcac'], result['chosen']['config'])
    loaded = scenario_to_parameters(load_scenario(path))
    if loaded != scenario_to_parameters(expected):
        raise RuntimeError(f'{path} does not load back as the chosen scenario')
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--example', choices=EXAMPLES, action='append', help='repeatable')
    parser.add_argument('--quick', action='store_true', help='coarse grid (a smoke test)')
    parser.add_argument('--write', action='store_true', help='write config/<example>_pid.yaml')
    args = parser.parse_args(argv)
    if args.quick and args.write:
        parser.error('--write needs the full grid: drop --quick')
    bandwidths = QUICK_BANDWIDTHS_RAD_S if args.quick else BANDWIDTHS_RAD_S
    filter_times = QUICK_FILTER_TIMES_S if args.quick else FILTER_TIMES_S
    names = args.example or EXAMPLES

    start = time.perf_counter()
    counter = [0, len(names) * len(bandwidths) * len(filter_times)]
    results = [tune(name, bandwidths, filter_times, counter) for name in names]
    for result in results:
        print(table(result) + '\n', flush=True)
    print('| example | p (rad/s) | T_f (ms) | RMS z / A PID | RMS z / A RCAC |')
    print('|---|---:|---:|---:|---:|')
    for result in results:
        chosen, budget = result['chosen'], result['budget']
        if chosen is None:
            print(f'| {result["name"]} | none passes | | | |')
            continue
        print(
            f'| {result["name"]} | {chosen["bandwidth_rad_s"]:g} '
            f'| {chosen["filter_time_s"] * 1e3:g} '
            f'| {chosen["rms_z_over_amplitude_last_period"]:.3e} '
            f'| {budget["rms_z_over_amplitude_last_period"]:.3e} |'
        )
    if args.write:
        for result in results:
            if result['chosen'] is None:
                log(f'{result["name"]}: no setting passes, nothing written')
                continue
            log(f'wrote {write_config(result)}')
    log(f'{counter[0]} PID runs + {len(results)} RCAC runs in {time.perf_counter() - start:.1f} s')
    return 0 if all(result['chosen'] is not None for result in results) else 1


if __name__ == '__main__':
    sys.exit(main())
