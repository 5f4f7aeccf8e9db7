"""Twin cross-check: the compiled engine against the plain numpy reference.

``bench/numpy_reference.py`` re-implements the closed loop of ``engine.simulate`` per sample in
numpy (conventional RLS on P instead of Potter's square root, numpy's summation order instead
of the kernels' fixed order, the friction formulas written again from the config fields). The
two agree up to rounding; the tolerances are set from how much the loop amplifies it.

Scale: every comparison is max |engine - reference| / max |reference| over the run.

- 1-DOF examples: the 3 n_c regressor of a single-tone command has an effective rank of about
  4, so P keeps alpha in unexcited directions while the excited ones shrink to ~5e-12
  (cond P ~ 1e9 .. 2e10, a' P a up to ~1e3, measured over 3 s). The conventional update
  P - P a a' P / (1 + a' P a) makes an absolute error ~ eps ||P|| per step, a worst-case
  relative error ~ eps cond P ~ 1e-6 in the weakest direction. Measured: positions <= 5e-12,
  control <= 5e-10, theta <= 1e-10. rtol = 1e-8 leaves a 20x margin and is still well below
  the effect of a 1e-6 relative change of R_u (``test_tolerance_detects_a_small_change``).
- Example 6.1 (standard form, alpha = 1e10, G_f = N / (q - p)^m, controller every 36 ms),
  5 s: P spans 1.7e-2 .. 1e10 (cond 6e11), a' P a up to 2e5; measured 2e-9 in positions,
  6e-9 in control, 2e-8 in theta, growing with the run length (6e-7 after 20 s) as the loop
  amplifies the difference. With an 80-bit (longdouble) P the reference comes 25x closer to
  the engine, so most of the gap is the conventional form's rounding. rtol = 1e-6 (45x).
- The earlier, harsher 2-DOF tuning (paper form, FIR numerator G_f, 12 ms): during its
  start-up spike (|u| ~ 1e8 N, a' P a ~ 1e6) the conventional P loses its smallest eigenvalue
  altogether (cond P reaches 1/eps, it goes slightly indefinite); measured 4e-7, and 1e-10
  with a longdouble P: again the conventional form's rounding. rtol = 1e-5 (25x).
"""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.friction import FrictionModel, friction_config
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

pytestmark = pytest.mark.numerical

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'bench'))
from numpy_reference import ReferenceFriction, simulate_reference  # noqa: E402

DURATION_S = 3.0  # the reference runs ~0.1 ms per sample; 3 s covers the start-up transient


def _relative_gap(actual: np.ndarray, reference: np.ndarray) -> float:
    """max |actual - reference| / max |reference|."""
    return float(np.max(np.abs(actual - reference)) / np.max(np.abs(reference)))


def _assert_twins(scenario, rtol: float, duration_s: float = DURATION_S) -> None:
    result = simulate(scenario, duration_s=duration_s)
    assert result.stopped_early == ''
    reference = simulate_reference(scenario, duration_s)
    assert result.control_n.shape == reference['control_n'].shape
    # r(k) is the same libm sin on both sides: equal to the last ulp or two
    np.testing.assert_allclose(
        result.command_m, reference['command_m'], rtol=0.0, atol=4e-16 * 5.0
    )
    gaps = {
        'positions': _relative_gap(result.positions_m, reference['positions_m']),
        'control': _relative_gap(result.control_n, reference['control_n']),
        'performance': _relative_gap(result.performance_m, reference['performance_m']),
        'final theta': _relative_gap(result.final_theta, reference['final_theta']),
    }
    for label, gap in gaps.items():
        assert gap <= rtol, f'{scenario.name}: {label} differ by {gap:.2e} of scale > {rtol:.0e}'


@pytest.mark.parametrize(
    'name, rtol, duration_s',
    [
        ('example_5_1', 1e-8, DURATION_S),  # Dahl
        ('example_5_2', 1e-8, DURATION_S),  # LuGre
        ('example_5_3', 1e-8, DURATION_S),  # Maxwell-slip
        # 2-DOF, decimation 36, current sample, G_f = N / D: 5 s for ~140 controller updates
        ('example_6_1', 1e-6, 5.0),
    ],
)
def test_engine_matches_numpy_reference(name, rtol, duration_s):
    _assert_twins(load_scenario(resolve_scenario(name)), rtol, duration_s)


def _variant(name: str, plant=None, friction=None, **controller):
    scenario = load_scenario(resolve_scenario(name))
    plant_config = dataclasses.replace(scenario.plant, **(plant or {}))
    if friction is not None:
        plant_config = dataclasses.replace(
            plant_config,
            friction=(dataclasses.replace(plant_config.friction[0], **friction),),
        )
    return dataclasses.replace(
        scenario,
        plant=plant_config,
        controller=dataclasses.replace(scenario.controller, **controller),
    )


@pytest.mark.parametrize(
    'scenario',
    [
        # saturation active on ~24 % of the samples; forgetting grows P by e^1.5 in 3 s
        _variant(
            'example_5_2', saturation_enabled=True, force_limit_n=100.0, forgetting_factor=0.9995
        ),
        # Dahl eps = 2 (power-law branch), Euler with 4 sub-steps, z(k) at lag 0, decimation 3
        _variant(
            'example_5_1',
            plant={'discretisation': 'euler', 'substeps': 4},
            friction={'dahl_shape_exponent': 2.0},
            use_current_sample=True,
            decimation=3,
        ),
    ],
    ids=['saturation_forgetting', 'dahl_eps2_euler_substeps_current_decimated'],
)
def test_engine_matches_numpy_reference_on_the_other_branches(scenario):
    _assert_twins(scenario, 1e-8)


def test_engine_matches_numpy_reference_when_conventional_rls_loses_definiteness():
    # The earlier 2-DOF tuning: paper form, FIR numerator G_f (sampling zero near -3.7), 12 ms.
    scenario = _variant(
        'example_6_1',
        form='paper',
        alpha=10.0,
        control_weight=1e-5,
        filter_pole_rad_s=0.0,
        decimation=12,
    )
    _assert_twins(scenario, 1e-5)


def test_tolerance_detects_a_small_change():
    # A 1e-6 relative change of R_u must show above the 1e-8 tolerance, or the cross-check
    # could not tell a wrong regressor lag or filter tap from rounding.
    scenario = load_scenario(resolve_scenario('example_5_2'))
    changed = _variant('example_5_2', control_weight=scenario.controller.control_weight * 1.000001)
    result = simulate(scenario, duration_s=DURATION_S)
    reference = simulate_reference(changed, DURATION_S)
    assert _relative_gap(result.control_n, reference['control_n']) > 1e-7
    assert _relative_gap(result.positions_m, reference['positions_m']) > 1e-8


@pytest.mark.parametrize(
    'config',
    [
        friction_config(model='dahl'),
        friction_config(model='dahl', dahl_shape_exponent=2.5),
        friction_config(model='lugre'),
        friction_config(model='maxwell_slip'),
        friction_config(model='static'),
        friction_config(model='none'),
    ],
    ids=lambda config: f'{config.model}_eps{getattr(config, "dahl_shape_exponent", "")}',
)
def test_friction_formulas_match_kernels_open_loop(config):
    # Reversals, slow and fast segments and rests (dq = 0) at h = 1 ms; each formula is a few
    # flops from the same state, so the two agree to a few ulps of the force scale.
    times = np.arange(6000) * 1e-3
    positions = 1.5 * np.sin(2.0 * np.pi * 0.4 * times) + 0.01 * np.sin(2.0 * np.pi * 7.0 * times)
    positions[1000:1300] = positions[1000]  # at rest
    kernel = FrictionModel(config).response(times, positions)
    twin = ReferenceFriction(config)
    reference = np.zeros_like(positions)
    for k in range(1, positions.size):
        reference[k] = twin.update(positions[k] - positions[k - 1], times[k] - times[k - 1])
    scale = max(1.0, float(np.max(np.abs(reference))))
    np.testing.assert_allclose(kernel, reference, rtol=0.0, atol=1e-12 * scale)
