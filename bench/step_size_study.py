"""Step-size study: how the plant's discretisation and sub-stepping change the results.

Two tables, printed as markdown on stdout (progress on stderr), optionally saved as JSON:

1. Closed loop. Examples 5.1 (Dahl) and 5.2 (LuGre) as bundled, with the plant discretised by
   forward Euler (the paper, Eqs. (12)-(17)) or exact zero-order hold, and with 1, 4 or 16
   plant sub-steps per sample h. Each variant changes only ``scenario.plant``; the controller's
   G_f is rebuilt from that variant's own nominal model (as ``simulate`` always does), so the
   table also lists the relative degree d and the leading Markov parameter H_d of u -> z that
   the controller was given. Euler's G_f differs from ZOH's (d = 2 with one sub-step, a smaller
   H_1 with more), so the Euler rows are repeated with G_f fixed to the ZOH model of the same
   h ("G_f: zoh"): those differ from the ZOH rows only through the plant's trajectory.
   Wall time is the fastest of ``--repeats`` runs (compiled kernels loaded beforehand).
2. Open loop. The linear 1-DOF plant of each example (no friction, no controller) driven by the
   example's command r(k) used as a force (N) for 20 s: the largest position difference of
   Euler from ZOH at h = 1e-3 s and 1e-4 s. ZOH is exact for a force held over each sample, so
   that difference is Euler's error. For scale, the last column is the difference between ZOH
   and the plant driven by the continuous (unheld) sine, i.e. the effect of the hold itself.

Usage::

    .venv/bin/python bench/step_size_study.py [--duration-s 60] [--json study.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.config import Scenario
from rcac_friction_ros.core.controllers.rcac.filter_design import nominal_filter
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.friction import friction_config
from rcac_friction_ros.core.plant import Plant, PlantConfig, continuous_model, markov_parameters
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import log  # noqa: E402

EXAMPLES = ('example_5_1', 'example_5_2')
DISCRETISATIONS = ('euler', 'zoh')
SUBSTEPS = (1, 4, 16)
OPEN_LOOP_SAMPLE_PERIODS_S = (1.0e-3, 1.0e-4)
OPEN_LOOP_DURATION_S = 20.0


ZOH_FILTER_MARKOV_COUNT = 8  # H_1..H_8 of the ZOH model: enough for d + filter_terms - 1


def variant(
    scenario: Scenario, discretisation: str, substeps: int, zoh_filter: bool = False
) -> Scenario:
    """``scenario`` with the plant's discretisation and sub-steps changed.

    With ``zoh_filter`` the controller's G_f is fixed to the Markov parameters of u -> z of the
    ZOH model (one sub-step) instead of being derived from the variant's own model.
    """
    plant = dataclasses.replace(scenario.plant, discretisation=discretisation, substeps=substeps)
    controller = scenario.controller
    if zoh_filter:
        zoh_plant = dataclasses.replace(scenario.plant, discretisation='zoh', substeps=1)
        markov_u_to_z = -markov_parameters(
            zoh_plant, ZOH_FILTER_MARKOV_COUNT, controller.decimation
        )
        controller = dataclasses.replace(controller, markov_parameters=tuple(markov_u_to_z))
    return dataclasses.replace(scenario, plant=plant, controller=controller)


def leading_filter_term(scenario: Scenario) -> tuple[int, float]:
    """(d, H_d): the first nonzero coefficient of the G_f the controller is built with."""
    coeffs = nominal_filter(scenario.plant, scenario.controller)
    index = int(np.flatnonzero(coeffs)[0])
    return index + 1, float(coeffs[index])


def closed_loop_row(
    scenario: Scenario, duration_s: float, filter_source: str, repeats: int = 1
) -> dict:
    degree, leading = leading_filter_term(scenario)
    wall_s = np.inf
    for _ in range(repeats):  # deterministic: every repeat computes the same numbers
        start = time.perf_counter()
        result = simulate(scenario, duration_s=duration_s)
        wall_s = min(wall_s, time.perf_counter() - start)
    metrics = analyse(result)
    tone = metrics['tones'][0] if metrics['tones'] else {}
    return {
        'example': scenario.name,
        'friction': scenario.plant.friction[0].model,
        'discretisation': scenario.plant.discretisation,
        'substeps': scenario.plant.substeps,
        'filter_source': filter_source,
        'relative_degree': degree,
        'leading_markov_u_to_z': leading,
        'rms_z_over_amplitude_last_period': metrics['rms_z_over_amplitude_last_period'],
        'peak_abs_u_n': metrics['peak_abs_u_n'],
        'phase_sum_deg': tone.get('phase_sum_deg'),
        'gain_product': tone.get('gain_product'),
        'stopped_early': metrics['stopped_early'],
        'wall_s': wall_s,
    }


def held_response_m(config: PlantConfig, forces_n: np.ndarray) -> np.ndarray:
    """Position q(k), k = 0..n, of a frictionless plant under forces held over each sample."""
    plant = Plant(config)
    positions = np.zeros(forces_n.size + 1)
    for k, force in enumerate(forces_n):
        positions[k + 1] = plant.step(force)[0]
    return positions


def open_loop_row(scenario: Scenario, sample_period_s: float) -> dict:
    n_steps = int(round(OPEN_LOOP_DURATION_S / sample_period_s))
    base = dataclasses.replace(
        scenario.plant, sample_period_s=sample_period_s, substeps=1, friction=(friction_config(),)
    )
    command = scenario.command
    forces_n = np.array([command.at_sample(k, sample_period_s) for k in range(n_steps)])
    euler = held_response_m(dataclasses.replace(base, discretisation='euler'), forces_n)
    zoh = held_response_m(dataclasses.replace(base, discretisation='zoh'), forces_n)
    # the same plant under the continuous command (no hold), to 1e-11 relative
    a_c, b_c = continuous_model(base)
    times_s = np.arange(n_steps + 1) * sample_period_s
    continuous = solve_ivp(
        lambda t, x: a_c @ x + b_c[:, 0] * float(command.evaluate(t)),
        (0.0, times_s[-1]),
        np.zeros(2),
        method='DOP853',
        rtol=1e-11,
        atol=1e-13,
        t_eval=times_s,
    ).y[0]
    scale_m = float(np.max(np.abs(zoh)))
    error_m = float(np.max(np.abs(euler - zoh)))
    return {
        'examples': scenario.name,
        'masses_kg': list(base.masses_kg),
        'spring_stiffness_n_per_m': base.spring_stiffness_n_per_m,
        'damping_n_s_per_m': base.damping_n_s_per_m,
        'sample_period_s': sample_period_s,
        'max_abs_q_m': scale_m,
        'max_euler_minus_zoh_m': error_m,
        'relative_euler_minus_zoh': error_m / scale_m,
        'max_zoh_minus_continuous_input_m': float(np.max(np.abs(zoh - continuous))),
    }


def _fmt(value, pattern: str) -> str:
    return '-' if value is None else pattern.format(value)


def closed_loop_table(rows: list[dict]) -> str:
    lines = [
        '| example | friction | plant | substeps | G_f | d | H_d of u->z '
        '| RMS z / A (last period) | peak abs(u) (N) | phase sum (deg) | gain product '
        '| wall (s) |',
        '|---|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|',
    ]
    for row in rows:
        stopped = f' (stopped: {row["stopped_early"]})' if row['stopped_early'] else ''
        lines.append(
            f'| {row["example"]} | {row["friction"]} | {row["discretisation"]} '
            f'| {row["substeps"]} | {row["filter_source"]} | {row["relative_degree"]} '
            f'| {row["leading_markov_u_to_z"]:.4e} '
            f'| {_fmt(row["rms_z_over_amplitude_last_period"], "{:.3e}")}{stopped} '
            f'| {_fmt(row["peak_abs_u_n"], "{:.1f}")} '
            f'| {_fmt(row["phase_sum_deg"], "{:+.4f}")} '
            f'| {_fmt(row["gain_product"], "{:.6f}")} | {row["wall_s"]:.2f} |'
        )
    return '\n'.join(lines)


def open_loop_table(rows: list[dict]) -> str:
    lines = [
        '| examples | M, C, K | h (s) | max abs(q) (m) | max abs(q_euler - q_zoh) (m) '
        '| relative | max abs(q_zoh - q_cont. input) (m) |',
        '|---|---|---:|---:|---:|---:|---:|',
    ]
    for row in rows:
        plant = (
            f'{row["masses_kg"][0]:g}, {row["damping_n_s_per_m"]:g}, '
            f'{row["spring_stiffness_n_per_m"]:g}'
        )
        lines.append(
            f'| {row["examples"]} | {plant} | {row["sample_period_s"]:.0e} '
            f'| {row["max_abs_q_m"]:.4f} | {row["max_euler_minus_zoh_m"]:.3e} '
            f'| {row["relative_euler_minus_zoh"]:.3e} '
            f'| {row["max_zoh_minus_continuous_input_m"]:.3e} |'
        )
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration-s', type=float, default=60.0, help='closed-loop run (s)')
    parser.add_argument('--repeats', type=int, default=2, help='timed runs per variant (min)')
    parser.add_argument('--json', metavar='FILE', help='also write the tables as JSON')
    args = parser.parse_args(argv)

    scenarios = [load_scenario(resolve_scenario(name)) for name in EXAMPLES]
    for scenario in scenarios:  # load the compiled kernels before anything is timed
        simulate(scenario, duration_s=0.01)

    # (discretisation, G_f from the ZOH model?) in table order
    cases = [('euler', False), ('euler', True), ('zoh', False)]
    closed = []
    total = len(scenarios) * len(cases) * len(SUBSTEPS)
    for scenario in scenarios:
        for discretisation, zoh_filter in cases:
            source = 'zoh' if zoh_filter else 'own'
            for substeps in SUBSTEPS:
                label = f'{scenario.name} {discretisation} x{substeps}, G_f {source}'
                log(f'[{len(closed) + 1}/{total}] closed loop {label}, {args.duration_s:g} s')
                case = variant(scenario, discretisation, substeps, zoh_filter)
                row = closed_loop_row(case, args.duration_s, source, args.repeats)
                log(f'    {row["wall_s"]:.2f} s wall')
                closed.append(row)

    # one row per distinct linear plant (and command); the examples here share M, C, K and r
    plants: dict[tuple, Scenario] = {}
    for scenario in scenarios:
        plant = scenario.plant
        key = (
            plant.masses_kg,
            plant.spring_stiffness_n_per_m,
            plant.damping_n_s_per_m,
            scenario.command,
        )
        if key in plants:
            previous = plants[key]
            plants[key] = dataclasses.replace(previous, name=f'{previous.name}, {scenario.name}')
        else:
            plants[key] = scenario
    open_rows = []
    for scenario in plants.values():
        for sample_period_s in OPEN_LOOP_SAMPLE_PERIODS_S:
            log(f'open loop {scenario.name}, h = {sample_period_s:g} s')
            open_rows.append(open_loop_row(scenario, sample_period_s))

    print(f'Closed loop, {args.duration_s:g} s per run (metrics over the last whole period)\n')
    print(closed_loop_table(closed))
    print(
        f'\nOpen loop, linear 1-DOF plant, command used as a force, {OPEN_LOOP_DURATION_S:g} s\n'
    )
    print(open_loop_table(open_rows))
    if args.json:
        document = {
            'duration_s': args.duration_s,
            'repeats': args.repeats,
            'open_loop_duration_s': OPEN_LOOP_DURATION_S,
            'closed_loop': closed,
            'open_loop': open_rows,
        }
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(document, stream, indent=2)
        log(f'wrote {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
