"""Every bundled scenario against a recorded reference, within tolerances that hold on any
IEEE 754 machine.

``data/reference_metrics.json`` holds, for each bundled scenario at its own duration,
``analyse(simulate(scenario))`` and the first second of the run (u and every mass position,
every 10th sample). It is a cross-code regression reference: it catches a change of what the
code computes, not a change of rounding. Bit identity is a same-machine, same-build property
and is tested where it holds (lockstep against offline, replay against recording, the engine's
twins). Across machines the last bits differ: numpy's SIMD reductions and OpenBLAS's kernels
(the zoh model comes from ``scipy.linalg.expm``) round differently with AVX-512, AVX2 or
neither, and the closed loop carries a last-bit difference into every later sample.

How far, measured on this machine kind with ``scripts/test.sh``'s dispatch pass settings
(``NUMBA_CPU_NAME=generic``, numpy without X86_V3/V4, OpenBLAS ``Prescott`` and
``SandyBridge``) and against a reference recorded on another CPU: at most 2.6e-9 relative
on any magnitude (example_6_2's peak |u|), 3.3e-12 on a quantity relative to the amplitude
(example_6_2's RMS z / A), 7.5e-8 deg on an angle; a bit off in chain_3_gms grows about
tenfold per second (3.6e-12 of the peak force over the first second, 1e-3 after 13 s). The
tolerances, each with its reason (the constants below):

- **settings and what one IEEE operation makes of them** (amplitude, periods, durations, the
  tone frequencies, thresholds, names): equal. IEEE 754 rounds each operation correctly, so
  every conforming machine gives the same bits.
- **magnitudes** (forces, gains, pole distances, theta's change): ``RTOL`` = 1e-6 relative,
  400 times the worst measured difference. A setting changed by 1e-5 moves the tracking
  error by 1e-5 (RMS z / A is proportional to R_u), so a real change still fails
  (``test_a_changed_setting_fails_the_comparison``).
- **differences of order-one terms** (z / A = (r - y) / A, |Z/R| = |1 - Y/R|, the controller's
  normalised residual): ``RTOL`` of the value plus ``ATOL_DIFFERENCE`` = 1e-9, because their
  error is relative to the cancelling terms, not to the small result (300 times the worst
  measured, 3.3e-12).
- **angles**: ``RTOL`` rad (5.7e-5 deg); a complex number off by a relative ``RTOL`` turns by at
  most ``RTOL`` rad. A sum of two angles (``phase_sum_deg``): twice that.
- **times of entering a band** (t_1pct, t_5pct): one sample period. A last-bit difference
  moves a crossing only when |z| passes within rounding of the band edge, and then by one
  sample.
- **booleans** (internal_model): equal, and the reference's |1 - M| must be farther from the
  threshold than its tolerance, so that the flag cannot flip on rounding.
- **the misuse checks** (``misuse``, core/misuse.py; none trips for a bundled scenario) and the
  samples at the force limit (``saturated_samples_last_period``, None: no bundled scenario
  saturates): equal, and the reference's peak |u| / RMS u (at most 93.4, example_5_3_pid)
  must be farther from the check's 100 than its tolerance, so that no warning appears or
  disappears on rounding.
- **the first second of the run**: ``RTOL`` of the window's peak |u| and peak |q|.
- **a sensitive scenario** (``SENSITIVE``: RCAC by the settings rule through an event, measured
  up to 6.5e-6 relative in what theta gives): ``SENSITIVE_RTOL`` = 1e-4 in place of ``RTOL``
  (15 times the worst measured); its first second and its settings as above.
- **a chaotic scenario** (``CHAOTIC``): the first second as above (the difference is still
  1e-12 of the peak there), the settings equal, and every other metric to ``CHAOTIC_RTOL``
  = 5 % of its value (angles 5 % of their value in degrees): these summarise a bounded
  trajectory whose pointwise difference saturates near 1e-3 of the peak force (worst measured
  metric difference 2e-3, theta's change); 5 % still fails a loop that stops tracking or a
  force that grows.

Re-record (``python test/test_reference_metrics.py --write``) only for a deliberate change of
what the code computes, and say why in the commit; the file records the machine it was made
on, for information only.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.misuse import SPIKE_RATIO
from rcac_friction_ros.scenarios import list_examples, load_scenario, resolve_scenario

pytestmark = pytest.mark.numerical

REFERENCE = Path(__file__).parent / 'data' / 'reference_metrics.json'
RTOL = 1e-6
ATOL_DIFFERENCE = 1e-9
CHAOTIC_RTOL = 5e-2
EARLY_S = 1.0
EARLY_EVERY = 10
CHAOTIC = {
    'chain_3_gms': 'a last-bit difference grows tenfold per second, 1e-3 of the peak |u| by 13 s',
}
SENSITIVE_RTOL = 1e-4
SENSITIVE = {
    name: 'RCAC by the settings rule over 100 s with an event: what theta gives (its change over '
    'the last period, the controller at the tone) differs up to 6.5e-6 relative under the '
    'dispatch pass (change_frequency: the controller phase at the tone; 2.8e-6 theta change)'
    for name in ('change_frequency', 'change_friction_x3', 'change_payload')
}

EXACT = {
    'amplitude_m',
    'control_period_s',
    'controller',
    'dominant_frequency_rad_s',
    'duration_s',
    'held_samples',
    'internal_model_threshold',
    'metric_window_s',
    'misuse',
    'period_s',
    'sample_period_s',
    'saturated_samples_last_period',
    'scenario',
    'settling_hold_s',
    'stopped_early',
    'tones.omega_per_control_sample_rad',
    'tones.omega_rad_s',
    'segments.start_sample',
    'segments.stop_sample',
    'segments.start_s',
    'segments.stop_s',
    'segments.events',
    'segments.amplitude_m',
    'segments.period_s',
    'segments.window',
    'segments.window_s',
    'segments.settling_hold_s',
}
MAGNITUDES = {
    'peak_abs_u_after_1s_n',
    'peak_abs_u_n',
    'rms_u_last_period_n',
    'rms_u_n',
    'theta_relative_change_last_period',
    'tones.controller_denominator_abs',
    'tones.controller_gain_uw',
    'tones.controller_gain_uz',
    'tones.controller_nearest_pole_distance',
    'tones.gain_product',
    'tones.gain_ur',
    'tones.gain_uy',
    'segments.rms_u_n',
    'segments.peak_abs_u_n',
    'segments.peak_abs_u_before_n',
}
DIFFERENCES = {
    'max_abs_z_over_amplitude_last_period',
    'rms_z_over_amplitude_last_period',
    'tones.controller_residual',
    'tones.error_gain',
    'segments.rms_z_over_amplitude',
    'segments.max_abs_z_over_amplitude',
    'segments.peak_abs_z_over_amplitude',
    'segments.rms_z_over_amplitude_before',
}
ANGLES_DEG = {
    'tones.controller_phase_uw_deg',
    'tones.controller_phase_uz_deg',
    'tones.phase_ur_deg',
    'tones.phase_uy_deg',
}
ANGLE_SUMS_DEG = {'tones.phase_sum_deg'}
BAND_TIMES_S = {'t_1pct_s', 't_5pct_s', 'segments.reentry_1pct_s'}
FLAGS = {'tones.internal_model'}


def _run(scenario) -> dict:
    """The reference entry of a scenario: its metrics (through JSON, as recorded: tuples
    become lists, floats round-trip exactly) and its first second."""
    result = simulate(scenario)
    early = slice(0, round(EARLY_S / scenario.plant.sample_period_s), EARLY_EVERY)
    return json.loads(
        json.dumps(
            {
                'metrics': analyse(result),
                'early': {
                    'control_n': result.control_n[early].tolist(),
                    'positions_m': result.positions_m[early].T.tolist(),
                },
            }
        )
    )


def _entry(name: str) -> dict:
    return _run(load_scenario(resolve_scenario(name)))


def _reference() -> dict:
    return json.loads(REFERENCE.read_text())['scenarios']


def _flat(metrics: dict) -> dict[str, object]:
    """{'tones[1].gain_ur': value, ...}: each tone's (and segment's) keys under its index."""
    flat = {key: value for key, value in metrics.items() if key not in ('tones', 'segments')}
    for listed in ('tones', 'segments'):
        for index, entry in enumerate(metrics.get(listed, [])):
            flat.update({f'{listed}[{index}].{key}': value for key, value in entry.items()})
    return flat


def _class_key(key: str) -> str:
    return re.sub(r'\[\d+\]', '', key)


def _allowed(
    key: str, expected, sample_period_s: float, chaotic: bool, rtol: float = RTOL
) -> float:
    """The largest |difference| allowed for ``key`` whose reference value is ``expected``
    (``rtol``: RTOL, or SENSITIVE_RTOL for a sensitive scenario)."""
    kind = _class_key(key)
    if chaotic and kind not in EXACT:
        return CHAOTIC_RTOL * abs(expected)
    if kind in MAGNITUDES:
        return rtol * abs(expected)
    if kind in DIFFERENCES:
        return rtol * abs(expected) + ATOL_DIFFERENCE
    if kind in ANGLES_DEG:
        return math.degrees(rtol)
    if kind in ANGLE_SUMS_DEG:
        return 2.0 * math.degrees(rtol)
    if kind in BAND_TIMES_S:
        return sample_period_s * (1.0 + 1e-9)
    raise AssertionError(f'{key}: no tolerance for this metric: add it to a class above')


def metric_differences(
    expected: dict, got: dict, chaotic: bool = False, rtol: float = RTOL
) -> list[str]:
    """One line per metric of ``got`` outside its tolerance of ``expected`` (empty: all
    within), naming the metric, both values and the tolerance."""
    expected_flat, got_flat = _flat(expected), _flat(got)
    h_s = expected['sample_period_s']
    lines = [f'{key}: missing' for key in expected_flat if key not in got_flat]
    lines += [f'{key}: not in the reference' for key in got_flat if key not in expected_flat]
    for key, want in expected_flat.items():
        if key not in got_flat:
            continue
        have = got_flat[key]
        kind = _class_key(key)
        if kind in EXACT or kind in FLAGS or want is None or not isinstance(want, float):
            if have != want:
                lines.append(f'{key}: {have!r}, reference {want!r} (equal required)')
            continue
        if not isinstance(have, float):
            lines.append(f'{key}: {have!r}, reference {want!r}')
            continue
        allowed = _allowed(key, want, h_s, chaotic, rtol)
        if not abs(have - want) <= allowed:
            lines.append(f'{key}: {have!r}, reference {want!r}: |difference| > {allowed:.3g}')
    return lines


def early_differences(expected: dict, got: dict) -> list[str]:
    """The first second: every sampled u and q within ``RTOL`` of the window's peak."""
    lines = []
    for key in ('control_n', 'positions_m'):
        want, have = np.array(expected[key]), np.array(got[key])
        if want.shape != have.shape:
            lines.append(f'early {key}: shape {have.shape}, reference {want.shape}')
            continue
        allowed = RTOL * np.max(np.abs(want))
        worst = float(np.max(np.abs(have - want), initial=0.0))
        if not worst <= allowed:
            lines.append(f'early {key}: max |difference| {worst:.3g} > {allowed:.3g}')
    return lines


def _rtol(name: str) -> float:
    """The relative tolerance of a magnitude of scenario ``name``."""
    if name in CHAOTIC:
        return CHAOTIC_RTOL
    return SENSITIVE_RTOL if name in SENSITIVE else RTOL


def test_every_bundled_scenario_has_a_reference():
    assert sorted(_reference()) == sorted(list_examples())


@pytest.mark.parametrize('name', sorted(list_examples()))
def test_the_run_matches_the_reference_within_its_tolerances(name):
    expected, got = _reference()[name], _entry(name)
    lines = metric_differences(expected['metrics'], got['metrics'], name in CHAOTIC, _rtol(name))
    lines += early_differences(expected['early'], got['early'])
    assert not lines, f'{name} differs from {REFERENCE.name}:\n' + '\n'.join(lines)


@pytest.mark.parametrize('name', sorted(list_examples()))
def test_no_reference_flag_is_within_rounding_of_its_threshold(name):
    metrics = _reference()[name]['metrics']
    threshold = metrics['internal_model_threshold']
    for tone in metrics['tones']:
        if tone['internal_model'] is None:
            continue
        margin = abs(tone['controller_denominator_abs'] - threshold)
        rtol = _rtol(name)
        assert margin > rtol * tone['controller_denominator_abs'], (name, tone)


@pytest.mark.parametrize('name', sorted(list_examples()))
def test_no_reference_ratio_is_within_rounding_of_the_spike_check(name):
    metrics = _reference()[name]['metrics']
    ratio = metrics['peak_abs_u_n'] / metrics['rms_u_n']
    rtol = _rtol(name)
    assert abs(ratio - SPIKE_RATIO) > 2.0 * rtol * SPIKE_RATIO, (name, ratio)  # two magnitudes


def test_every_metric_has_a_tolerance():
    classes = EXACT | MAGNITUDES | DIFFERENCES | ANGLES_DEG | ANGLE_SUMS_DEG | BAND_TIMES_S
    classes |= FLAGS
    keys = {_class_key(key) for entry in _reference().values() for key in _flat(entry['metrics'])}
    assert keys <= classes, sorted(keys - classes)


def test_a_changed_setting_fails_the_comparison():
    """A setting off by 1e-5 is caught: the tolerance is not so loose that it cannot fail."""
    scenario = load_scenario(resolve_scenario('example_5_1'))
    weight = scenario.controller.control_weight * (1.0 + 1e-5)
    changed = dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, control_weight=weight)
    )
    lines = metric_differences(_reference()['example_5_1']['metrics'], _run(changed)['metrics'])
    assert any(line.startswith('rms_z_over_amplitude_last_period') for line in lines), lines


def test_the_comparison_names_what_differs():
    expected = _reference()['example_5_2']['metrics']
    got = json.loads(json.dumps(expected))
    got['peak_abs_u_n'] *= 1.0 + 10 * RTOL
    got['tones'][0]['phase_ur_deg'] += 2 * math.degrees(RTOL)
    got['t_1pct_s'] = expected['t_1pct_s'] + 2 * expected['sample_period_s']
    got['scenario'] = 'other'
    lines = metric_differences(expected, got)
    assert [line.split(':')[0] for line in lines] == [
        'peak_abs_u_n',
        'scenario',
        't_1pct_s',
        'tones[0].phase_ur_deg',
    ]
    assert metric_differences(expected, json.loads(json.dumps(expected))) == []


def _machine() -> dict:
    import numba
    import scipy

    model = ''
    if os.path.exists('/proc/cpuinfo'):
        with open('/proc/cpuinfo') as cpuinfo:
            model = next(
                (line.split(':', 1)[1].strip() for line in cpuinfo if 'model name' in line), ''
            )
    return {
        'cpu': model or platform.processor(),
        'numpy': np.__version__,
        'scipy': scipy.__version__,
        'numba': numba.__version__,
        'dispatch': {
            name: os.environ.get(name, '')
            for name in ('NUMBA_CPU_NAME', 'NPY_DISABLE_CPU_FEATURES', 'OPENBLAS_CORETYPE')
        },
    }


if __name__ == '__main__' and sys.argv[1:] == ['--write']:
    document = {
        'recorded_on': _machine(),
        'scenarios': {name: _entry(name) for name in sorted(list_examples())},
    }
    REFERENCE.write_text(json.dumps(document, indent=1, sort_keys=True) + '\n')
