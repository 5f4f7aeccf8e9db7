"""The settings rule (controller.auto_settings, rcac-settings): RCAC settings from the model."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest
import rclpy
import rclpy.context
import rclpy.node
import yaml

from rcac_friction_ros.cli.settings import main as settings_main
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.commands import CommandConfig
from rcac_friction_ros.core.controllers.auto_settings import (
    DERIVED_KEYS,
    RULE_ALPHA,
    RULE_CEILING_FACTOR,
    RULE_GROWTH,
    RULE_GROWTH_WINDOW_S,
    derived_settings,
    feedforward_force,
)
from rcac_friction_ros.core.controllers.rcac.config import paper_to_standard
from rcac_friction_ros.core.controllers.rcac.filter_design import nominal_filter
from rcac_friction_ros.core.engine import simulate, simulate_metrics
from rcac_friction_ros.core.friction import friction_config
from rcac_friction_ros.core.plant import PlantConfig
from rcac_friction_ros.nodes import parameters
from rcac_friction_ros.scenarios import (
    ScenarioError,
    list_examples,
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)
from rcac_friction_ros.scenarios.loader import SETTINGS_RULES

pytestmark = pytest.mark.numerical

ONE_TONE = CommandConfig(amplitudes_m=(5.0,), frequencies_rad_s=(0.3,), phases_rad=(0.0,))
ONE_DOF_EXAMPLES = ['example_5_1', 'example_5_2', 'example_5_3', 'example_5_4_dahl']
ONE_DOF_EXAMPLES.append('example_5_4_lugre')
FRICTION_BOUND_N = {  # f_C (Dahl), f_s (LuGre), sum of the element limits (Maxwell-slip)
    'example_5_1': 1.0,
    'example_5_2': 1.5,
    'example_5_3': 1.05,
    'example_5_4_dahl': 1.0,
    'example_5_4_lugre': 1.5,
}


def test_the_feedforward_force_of_one_mass_is_m_s2_c_s_k_of_the_command():
    plant = PlantConfig(masses_kg=(2.0,), spring_stiffness_n_per_m=3.0, damping_n_s_per_m=0.5)
    peak_n, rms_n = feedforward_force(plant, ONE_TONE)
    amplitude_n = 5.0 * abs(complex(3.0 - 2.0 * 0.3**2, 0.5 * 0.3))
    # the peak is sampled 64 times a period: within 1 - cos(pi / 64) = 1.2e-3 of the true one
    assert peak_n == pytest.approx(amplitude_n, rel=1.3e-3) and peak_n <= amplitude_n
    assert rms_n == pytest.approx(amplitude_n / math.sqrt(2.0), rel=1e-12)
    step = CommandConfig(kind='step', step_height_m=2.0, offset_m=0.5)
    assert feedforward_force(plant, step) == pytest.approx((7.5, 7.5), rel=1e-12)  # K x 2.5 m


def test_the_feedforward_force_of_a_chain_inverts_its_transfer_function():
    m1, m2, k, c = 1.0, 2.0, 80.0, 0.5
    plant = PlantConfig(
        masses_kg=(m1, m2),
        spring_stiffness_n_per_m=k,
        damping_n_s_per_m=c,
        friction=(friction_config('none'), friction_config('none')),
    )
    s = 1j * 0.3
    # force on M1, y = q2, L = C s + K:
    # q2 / u = L / ((M1 s^2 + 2 L)(M2 s^2 + L) - L^2)
    link = c * s + k
    inverse = ((m1 * s**2 + 2 * link) * (m2 * s**2 + link) - link**2) / link
    _, rms_n = feedforward_force(plant, ONE_TONE)
    assert rms_n == pytest.approx(5.0 * abs(inverse) / math.sqrt(2.0), rel=1e-10)


def _example(name: str):
    return load_scenario(resolve_scenario(name))


def test_the_rule_follows_its_formulas():
    scenario = _example('example_5_1')
    config = dataclasses.replace(
        scenario.controller,
        auto_force_factor=4.0,
        auto_accuracy=2e-4,
        nominal_model=dataclasses.replace(scenario.controller.nominal_model, friction_force_n=1.0),
    )
    derived = derived_settings(scenario.plant, scenario.command, config)
    peak_n, rms_n = feedforward_force(scenario.plant, scenario.command)
    leading = abs(nominal_filter(scenario.plant, config)[0])
    gain = (rms_n + 1.0) / (2e-4 * 5.0)
    limit_n = 4.0 * (peak_n + 1.0)
    assert derived.values == {
        'saturation_enabled': True,
        'force_limit_n': limit_n,
        'force_limit_growth': RULE_GROWTH,
        'force_limit_window_s': RULE_GROWTH_WINDOW_S,
        'force_limit_ceiling_n': RULE_CEILING_FACTOR * limit_n,
        'force_limit_restart': True,
        'control_weight': 1.0 / (leading * gain) - 1.0,
        'alpha': RULE_ALPHA,
    }
    assert 300.0 < derived.values['control_weight'] < 500.0  # near the bundled 400


def test_the_standard_form_gets_the_same_controller():
    scenario = _example('example_5_1').with_duration(1.0)
    paper = dataclasses.replace(scenario.controller, auto_settings=True)
    standard = dataclasses.replace(paper, form='standard')
    runs = []
    for config in (paper, standard):
        values = derived_settings(scenario.plant, scenario.command, config).values
        # alpha (paper form) 1: the conversion is what is tested, and it holds for any alpha;
        # at the rule's 1e8 the first updates are near projections and the forms' one-rounding
        # differences grow to 6e-8 of peak |u| (measured)
        alpha, _ = paper_to_standard(1.0, 0.0, nominal_filter(scenario.plant, config)[0])
        values['alpha'] = 1.0 if config.form == 'paper' else alpha
        runs.append(
            simulate(
                dataclasses.replace(scenario, controller=dataclasses.replace(config, **values))
            )
        )
    # the same algorithm in two parameterisations: equal up to rounding (relative 1e-9)
    scale = np.max(np.abs(runs[0].control_n))
    assert np.max(np.abs(runs[0].control_n - runs[1].control_n)) <= 1e-9 * scale


def _auto_parameters(name: str, **extra) -> dict:
    params = scenario_to_parameters(_example(name))
    for key in DERIVED_KEYS:
        params.pop(f'controller.{key}', None)
    params['controller.auto_settings'] = True
    params.update(extra)
    return params


def test_auto_settings_fill_the_keys_a_scenario_does_not_give():
    params = _auto_parameters('example_5_1', **{'controller.nominal_model.friction_force_n': 1.0})
    scenario = scenario_from_parameters(params)
    expected = derived_settings(scenario.plant, scenario.command, scenario.controller).values
    assert {k: getattr(scenario.controller, k) for k in expected} == expected
    given = scenario_from_parameters({**params, 'controller.alpha': 0.01})
    assert given.controller.alpha == 0.01  # a given key wins
    assert given.controller.force_limit_n == expected['force_limit_n']
    # a dumped scenario holds the values and loads the same
    assert scenario_from_parameters(scenario_to_parameters(scenario)) == scenario
    off = scenario_from_parameters({**params, 'controller.nominal_model.mass_scale': 2.0})
    assert off.controller.control_weight != scenario.controller.control_weight  # model, not plant


def test_auto_settings_errors_name_the_key():
    params = _auto_parameters('example_5_1', **{'controller.auto_force_factor': 0.0})
    with pytest.raises(ScenarioError, match='controller.auto_force_factor'):
        scenario_from_parameters(params, 'auto.yaml')


@pytest.mark.parametrize('name', ONE_DOF_EXAMPLES)
def test_the_rule_gives_every_one_dof_example_a_gentle_start(name):
    """Issue target: peak |u| <= 10 x RMS u over the last period, RMS z / A <= 3e-4, the 1 %
    band within 2 s (100 s runs; the bundled settings peak at 55-137 x RMS u)."""
    params = _auto_parameters(
        name, **{'controller.nominal_model.friction_force_n': FRICTION_BOUND_N[name]}
    )
    metrics = analyse(simulate(scenario_from_parameters(params)))
    assert metrics['peak_abs_u_n'] <= 10.0 * metrics['rms_u_last_period_n'], metrics
    assert metrics['rms_z_over_amplitude_last_period'] <= 3e-4, metrics
    assert metrics['t_1pct_s'] is not None and metrics['t_1pct_s'] <= 2.0, metrics


DELAY_KEY = 'loop.actuation_delay_samples'


def test_with_a_one_sample_delay_the_one_mass_rule_shifts_g_f_and_still_tracks():
    """A computation delay of one sample (core/loop.py): G_f is H_1 q^-2 instead of H_1 q^-1,
    the rule's |H_d|, R_u and alpha stay (the leading coefficient is the same H_1), and the
    targets of the gentle-start test still hold. Measured (100 s, F_f = 1 N): RMS z / A
    4.7606e-5 (delay 0: 4.7604e-5), 1 % band at 1.14 s (0.72 s); with G_f blind to the delay
    (H_1 q^-1) it is 1.75e-3: the shift is what keeps the loop accurate."""
    extra = {'controller.nominal_model.friction_force_n': FRICTION_BOUND_N['example_5_1']}
    plain = scenario_from_parameters(_auto_parameters('example_5_1', **extra))
    delayed = scenario_from_parameters(_auto_parameters('example_5_1', **extra, **{DELAY_KEY: 1}))
    assert delayed.loop.actuation_delay_samples == 1
    assert delayed.controller == plain.controller  # the same derived settings
    g_f = nominal_filter(plain.plant, plain.controller)
    assert np.array_equal(nominal_filter(delayed.plant, delayed.controller, 1), np.r_[0.0, g_f])
    metrics = analyse(simulate_metrics(delayed))
    assert metrics['peak_abs_u_n'] <= 10.0 * metrics['rms_u_last_period_n'], metrics
    assert metrics['rms_z_over_amplitude_last_period'] <= 3e-4, metrics
    assert metrics['t_1pct_s'] is not None and metrics['t_1pct_s'] <= 2.0, metrics


def test_with_a_one_sample_delay_the_chain_rule_still_meets_its_accuracy():
    """Example 6.1, 60 s, delay 1 ms in a 36 ms control period: RMS z / A 3.2e-3 (delay 0:
    2.1e-3), the 1 % band at 21.5 s (17.0 s; the 20 s target is missed by the delay)."""
    scenario = _chain_auto('example_6_1', **{DELAY_KEY: 1}).with_duration(60.0)
    assert scenario.controller.decimation == 36
    metrics = analyse(simulate_metrics(scenario))
    assert metrics['rms_z_over_amplitude_last_period'] <= 5e-3, metrics
    assert metrics['peak_abs_u_after_1s_n'] <= 200.0, metrics


def test_the_nodes_apply_the_rule_as_offline(tmp_path):
    path = tmp_path / 'auto.yaml'
    text = resolve_scenario('example_5_1').read_text(encoding='utf-8')
    text = text.replace('control_weight: 400.0', 'auto_settings: true')
    path.write_text(text.replace('      alpha: 0.1\n', ''), encoding='utf-8')
    offline = load_scenario(path)
    assert offline.controller.saturation_enabled and offline.controller.alpha == RULE_ALPHA
    context = rclpy.context.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path)], context=context)
    try:
        node = rclpy.node.Node('rcac_controller', context=context)
        try:
            assert parameters.declare_scenario(node) == offline  # declared defaults are not given
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


def test_rcac_settings_prints_the_rule_and_marks_given_keys(tmp_path):
    def run(*args):
        return subprocess.run(
            [sys.executable, '-m', 'rcac_friction_ros.cli.settings', *args],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )

    done = run('example_5_2')
    assert done.returncode == 0, done.stderr
    scenario = _example('example_5_2')
    values = derived_settings(scenario.plant, scenario.command, scenario.controller).values
    assert f'  force_limit_n: {values["force_limit_n"]!r}' in done.stdout
    assert '|H_d| = ' in done.stdout and 'auto_settings: false' in done.stdout
    path = tmp_path / 'given.yaml'
    text = resolve_scenario('example_5_2').read_text(encoding='utf-8')
    path.write_text(
        text.replace('control_weight: 400.0', 'auto_settings: true\n      alpha: 0.5'),
        encoding='utf-8',
    )
    text = path.read_text(encoding='utf-8')
    assert text.count('alpha:') == 2  # the file's own alpha: 0.01 as well: a duplicate key
    path.write_text(text.replace('      alpha: 0.01\n', ''), encoding='utf-8')
    done = run(str(path))
    assert done.returncode == 0, done.stderr
    assert f'alpha: {RULE_ALPHA!r}  # the scenario gives 0.5, which wins' in done.stdout
    done = run('example_5_1_pid')  # the PID's rule, its given gains marked
    assert done.returncode == 0, done.stderr
    assert 'proportional_gain_n_per_m: ' in done.stdout and 'which wins' not in done.stdout
    done = run('no_such')
    assert done.returncode == 2 and 'no_such' in done.stderr and done.stdout == ''


def test_a_dumped_scenario_derives_again_for_its_own_command():
    params = _auto_parameters('example_5_2', **{'controller.alpha': 0.02})
    scenario = scenario_from_parameters(params)
    dumped = scenario_to_parameters(scenario)
    assert 'controller.force_limit_n' not in dumped and dumped['controller.alpha'] == 0.02
    assert scenario_from_parameters(dumped) == scenario
    louder = scenario_from_parameters({**dumped, 'command.amplitudes_m': [50.0]})
    ratio = louder.controller.force_limit_n / scenario.controller.force_limit_n
    assert ratio == pytest.approx(10.0, rel=1e-9)  # F_ff x10 (no friction bound given)
    assert louder.controller.alpha == 0.02  # given: kept


def _chain_auto(name: str, **extra):
    params = {
        k: v
        for k, v in scenario_to_parameters(_example(name)).items()
        if not k.startswith('controller.')
    }
    return scenario_from_parameters({**params, 'controller.auto_settings': True, **extra})


def test_the_chain_rule_follows_the_modes_of_the_nominal_chain():
    scenario = _chain_auto('example_6_1')
    controller = scenario.controller
    # M = K = 1, C = stiffness-proportional: the top mode is the golden ratio sqrt(K / M)
    top_mode = (1.0 + math.sqrt(5.0)) / 2.0
    assert controller.filter_pole_rad_s == pytest.approx(1.85 * top_mode, rel=1e-12)
    assert controller.decimation == round(0.058 / (top_mode * 1e-3)) == 36
    assert controller.control_weight == pytest.approx(3e-6, rel=1e-9)  # the calibration point
    assert (controller.order, controller.form, controller.filter_mode) == (
        20,
        'standard',
        'numerator',
    )
    stiffer = _chain_auto('example_6_1', **{'controller.nominal_model.stiffness_scale': 4.0})
    assert stiffer.controller.filter_pole_rad_s == pytest.approx(2.0 * 1.85 * top_mode, rel=1e-12)
    assert stiffer.controller.decimation == 18
    given = _chain_auto('example_6_1', **{'controller.decimation': 20})
    assert given.controller.decimation == 20
    assert given.controller.alpha != controller.alpha  # computed for the given h_c
    with pytest.raises(ScenarioError, match='controller.auto_settings'):
        scenario_from_parameters(
            {
                **scenario_to_parameters(scenario),
                'command.kind': 'step',
                'command.amplitudes_m': [],
                'command.frequencies_rad_s': [],
                'command.phases_rad': [],
            }
        )


@pytest.mark.parametrize('name', ['example_6_1', 'example_6_2'])
def test_the_chain_rule_meets_the_2dof_targets_at_the_bundled_point(name):
    """RMS z / A <= 5e-3, the 1 % band within 20 s, peak |u| after 1 s <= 200 N (60 s runs;
    the bundled settings never reach the band)."""
    metrics = analyse(simulate(_chain_auto(name).with_duration(60.0)))
    assert metrics['rms_z_over_amplitude_last_period'] <= 5e-3, metrics
    assert metrics['t_1pct_s'] is not None and metrics['t_1pct_s'] <= 20.0, metrics
    assert metrics['peak_abs_u_after_1s_n'] <= 200.0, metrics


def _perturbed(name: str, **changes) -> dict:
    params = _auto_parameters(
        name, **{'controller.nominal_model.friction_force_n': FRICTION_BOUND_N[name]}
    )
    return {**params, **changes}


# where the bundled settings peaked at 0.16-3.4 kN (docs/control.md, "A gentle start")
PERTURBED = {
    'amplitude x0.1': _perturbed('example_5_2', **{'command.amplitudes_m': [0.5]}),
    'amplitude x10': _perturbed('example_5_2', **{'command.amplitudes_m': [50.0]}),
    'mass x0.2': _perturbed('example_5_1', **{'plant.masses_kg': [0.2]}),
    'two tones': _perturbed(
        'example_5_2',
        **{
            'command.amplitudes_m': [5.0, 2.0],
            'command.frequencies_rad_s': [math.pi / 10.0, 3.0 * math.pi / 10.0],
            'command.phases_rad': [0.0, 0.0],
        },
    ),
    'model mass x1.3': _perturbed('example_5_1', **{'controller.nominal_model.mass_scale': 1.3}),
    'model stiffness x0.7': _perturbed(
        'example_5_1', **{'controller.nominal_model.stiffness_scale': 0.7}
    ),
}


@pytest.mark.parametrize('case', sorted(PERTURBED))
def test_the_rule_keeps_the_start_gentle_off_the_bundled_point(case):
    metrics = analyse(simulate(scenario_from_parameters(PERTURBED[case])))
    assert metrics['peak_abs_u_n'] <= 10.0 * metrics['rms_u_last_period_n'], metrics
    assert metrics['rms_z_over_amplitude_last_period'] <= 3e-4, metrics
    assert metrics['t_1pct_s'] is not None and metrics['t_1pct_s'] <= 2.0, metrics


def test_where_the_rule_settles_late_the_force_still_stays_bounded():
    """A 5 m step and a 5 kg mass (docs/control.md: the relay-like overshoot takes 3.3 s and
    6.6 s into the 1 % band); the force bound and the steady error hold."""
    base = _perturbed('example_5_1')
    step = {k: v for k, v in base.items() if not k.startswith('command.')}
    for params in (
        {**step, 'command.kind': 'step', 'command.step_height_m': 5.0},
        {**base, 'plant.masses_kg': [5.0]},
    ):
        metrics = analyse(simulate(scenario_from_parameters(params)))
        assert metrics['peak_abs_u_n'] <= 10.0 * metrics['rms_u_last_period_n'], metrics
        assert metrics['rms_z_over_amplitude_last_period'] <= 3e-4, metrics
        assert metrics['t_1pct_s'] is not None and metrics['t_1pct_s'] < 10.0, metrics


def _is_chain_pid(name: str) -> bool:
    scenario = _example(name)
    return scenario.controller.controller_type == 'pid' and scenario.plant.n_masses > 1


CHAIN_PIDS = [name for name in sorted(list_examples()) if _is_chain_pid(name)]


@pytest.mark.parametrize('name', sorted(set(list_examples()) - set(CHAIN_PIDS)))
def test_rcac_settings_runs_on_every_bundled_scenario(name, capsys):
    """RCAC scenarios, 1-DOF and chains, and the one-mass PID ones: exit 0, and the printed
    block, pasted into the scenario, loads to the rule's values."""
    scenario = _example(name)
    code = settings_main([name])
    out, err = capsys.readouterr()
    assert code == 0 and err == '', err
    block = yaml.safe_load(out)['controller']
    rule = SETTINGS_RULES[scenario.controller.controller_type]
    values = rule.derive(scenario.plant, scenario.command, scenario.controller, frozenset()).values
    assert set(block) == {'auto_settings', *values}
    params = scenario_to_parameters(scenario)
    params.update({f'controller.{key}': value for key, value in block.items()})
    pasted = scenario_from_parameters(params).controller
    assert {key: getattr(pasted, key) for key in values} == values


@pytest.mark.parametrize('name', CHAIN_PIDS)
def test_rcac_settings_says_a_chain_pid_has_no_rule(name, capsys):
    assert CHAIN_PIDS == ['change_chain_pid']  # the one bundled, tuned by hand
    assert settings_main([name]) == 2
    error = capsys.readouterr().err
    assert error.count('\n') == 1 and 'the PID rule has no chain form' in error
