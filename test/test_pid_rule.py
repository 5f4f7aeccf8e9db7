"""The PID settings rule (controller.auto_settings with type pid, core/controllers/pid_rule.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from rcac_friction_ros.core.controllers import pid_rule
from rcac_friction_ros.core.controllers.auto_settings import feedforward_force
from rcac_friction_ros.core.controllers.nominal import nominal_plant
from rcac_friction_ros.scenarios import (
    ScenarioError,
    list_examples,
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)

PID_EXAMPLES = [name for name in list_examples() if name.endswith('_pid')]
RULE_PID_EXAMPLES = ['change_frequency_pid', 'change_friction_x3_pid', 'change_payload_pid']
"""The bundled PID twins that take the rule (docs/changes.md); the others are tuned by hand."""


def _without_controller(name: str) -> dict:
    """The flat parameters of a bundled example, no controller keys."""
    return {
        key: value
        for key, value in scenario_to_parameters(load_scenario(resolve_scenario(name))).items()
        if not key.startswith('controller.')
    }


def _pid(name: str = 'example_5_1', **extra):
    return scenario_from_parameters(
        {**_without_controller(name), 'controller.type': 'pid', **extra}
    )


@pytest.mark.parametrize('seed', range(20))
def test_the_gains_place_a_triple_closed_loop_pole_at_minus_p(seed):
    rng = np.random.default_rng([7, seed])
    mass, damping, stiffness = (
        rng.uniform(0.1, 10.0),
        rng.uniform(0.0, 5.0),
        rng.uniform(0.1, 50.0),
    )
    pole = rng.uniform(5.0, 100.0)  # >= 5 rad/s: 3 M p > C and 3 M p^2 > K, no gain clipped
    k_p, k_i, k_d = pid_rule.placement_gains(mass, damping, stiffness, pole)
    # M s^3 + (C + K_d) s^2 + (K + K_p) s + K_i, the closed loop of M s^2 + C s + K under PID
    characteristic = np.array([mass, damping + k_d, stiffness + k_p, k_i])
    # the coefficients of M (s + p)^3: a few rounding steps on numbers <= M p^3
    np.testing.assert_allclose(characteristic, mass * np.poly([-pole] * 3), rtol=1e-12)
    # a triple root moves by ~ (relative coefficient error)^(1/3) p = (1e-15)^(1/3) p = 1e-5 p
    roots = np.roots(characteristic)
    np.testing.assert_allclose(roots, -pole, atol=1e-4 * pole)


def test_a_gain_the_plant_does_not_need_is_clipped_to_zero():
    k_p, k_i, k_d = pid_rule.placement_gains(1.0, 100.0, 1e4, 5.0)  # 3 M p < C, 3 M p^2 < K
    assert (k_p, k_d) == (0.0, 0.0)
    assert k_i == 125.0  # M p^3


@pytest.mark.parametrize(
    ('omega', 'pole'),
    [(0.1, pid_rule.P_MIN_RAD_S), (2.0, 16.0 * 2.0), (50.0, pid_rule.P_MAX_RAD_S)],
)
def test_p_is_sixteen_times_the_tone_clipped_to_5_100_rad_s(omega, pole):
    assert pid_rule.PLACEMENT_FACTOR == 16.0
    assert pid_rule.placement_pole_rad_s(omega) == pole


def test_a_scenario_of_type_pid_without_gains_gets_the_rule():
    scenario = _pid()  # example_5_1: M 1 kg, C 2 N s/m, K 1 N/m, omega pi / 10 rad/s
    config = scenario.controller
    assert config.auto_settings
    assert set(config.derived) == set(pid_rule.DERIVED_KEYS)
    pole = 16.0 * math.pi / 10.0  # 5.03 rad/s, just above the clip
    assert config.proportional_gain_n_per_m == pytest.approx(3.0 * pole**2 - 1.0, rel=1e-12)
    assert config.integral_gain_n_per_m_s == pytest.approx(pole**3, rel=1e-12)
    assert config.derivative_gain_n_s_per_m == pytest.approx(3.0 * pole - 2.0, rel=1e-12)
    assert config.derivative_filter_time_s == pytest.approx(1.0 / (10.0 * pole), rel=1e-12)
    assert config.derivative_source == 'error'  # a smooth command: no kick
    assert config.feedforward_gain_n_per_m == 1.0  # K
    peak_n, _ = feedforward_force(scenario.plant, scenario.command)
    assert config.saturation_enabled
    assert config.force_limit_n == pytest.approx(5.0 * peak_n, rel=1e-12)  # F_f unknown: 0
    assert (config.integral_min_n, config.integral_max_n) == (
        -config.force_limit_n,
        config.force_limit_n,
    )
    assert config.antiwindup == 'conditional_integration'
    # the derived keys are left out of a dump and derived again at load
    dumped = scenario_to_parameters(scenario)
    assert not any(f'controller.{key}' in dumped for key in pid_rule.DERIVED_KEYS)
    assert scenario_from_parameters(dumped).controller == config


def test_a_one_sample_delay_lowers_the_clip_of_p_by_the_dead_time_it_adds():
    # dead time h_c / 2 (zero-order hold) -> h_c / 2 + h: at h = h_c = 1 ms, P_MAX / 3
    limit = pid_rule.delay_pole_limit_rad_s(1e-3, 1, 1)
    assert limit == pytest.approx(pid_rule.P_MAX_RAD_S / 3.0, rel=1e-12)
    assert limit * 1.5e-3 == pytest.approx(pid_rule.P_MAX_RAD_S * 0.5e-3, rel=1e-12)  # lag kept
    assert pid_rule.delay_pole_limit_rad_s(1e-3, 1, 0) == pid_rule.P_MAX_RAD_S
    # a fast tone (p = 16 x 50 rad/s, clipped): the triple pole moves to the lower clip
    fast = {'command.frequencies_rad_s': [50.0]}
    plain, delayed = _pid(**fast), _pid(**fast, **{'loop.actuation_delay_samples': 1})
    assert plain.controller.integral_gain_n_per_m_s == pytest.approx(100.0**3, rel=1e-12)
    assert delayed.controller.integral_gain_n_per_m_s == pytest.approx(limit**3, rel=1e-12)
    # below the clip (example_5_1: p = 5.03 rad/s) the delay changes nothing
    slow = _pid(**{'loop.actuation_delay_samples': 1})
    assert slow.controller == _pid().controller


def test_the_rule_reads_the_nominal_model_not_the_plant():
    exact = _pid()
    heavy = _pid(**{'controller.nominal_model.mass_scale': 1.3})
    model = nominal_plant(heavy.plant, heavy.controller.nominal_model)
    assert model.masses_kg == (1.3,)
    assert heavy.controller.integral_gain_n_per_m_s == pytest.approx(
        1.3 * exact.controller.integral_gain_n_per_m_s, rel=1e-12
    )


def test_a_step_command_places_p_from_the_natural_frequency_without_kick():
    scenario = _pid(
        **{
            'plant.spring_stiffness_n_per_m': 4.0,  # sqrt(K / M) = 2 rad/s: p = 32 rad/s
            'command.kind': 'step',
            'command.step_height_m': 1.0,
            'command.amplitudes_m': [],
            'command.frequencies_rad_s': [],
            'command.phases_rad': [],
        }
    )
    config = scenario.controller
    assert config.integral_gain_n_per_m_s == pytest.approx(32.0**3, rel=1e-12)
    assert config.derivative_source == 'measurement'


def test_given_keys_win_and_a_given_force_limit_sets_the_integral_clamp():
    derived = _pid().controller
    given = _pid(
        **{
            'controller.auto_settings': True,
            'controller.proportional_gain_n_per_m': 123.0,
            'controller.force_limit_n': 40.0,
        }
    ).controller
    assert given.proportional_gain_n_per_m == 123.0
    assert given.force_limit_n == 40.0
    assert (given.integral_min_n, given.integral_max_n) == (-40.0, 40.0)
    assert given.integral_gain_n_per_m_s == derived.integral_gain_n_per_m_s
    assert 'proportional_gain_n_per_m' not in given.derived
    # a gain without auto_settings: tuned by hand, no rule
    by_hand = _pid(**{'controller.proportional_gain_n_per_m': 123.0}).controller
    assert not by_hand.auto_settings
    assert by_hand.derived == ()
    assert by_hand.integral_gain_n_per_m_s == 0.0


@pytest.mark.parametrize('name', RULE_PID_EXAMPLES)
def test_the_bundled_rule_pid_twins_take_the_rule_s_gains(name):
    scenario = load_scenario(resolve_scenario(name))
    config = scenario.controller
    assert config.auto_settings and config.derived
    derived = pid_rule.derived_settings(
        scenario.plant, scenario.command, config, frozenset(), 0
    ).values
    assert {key: getattr(config, key) for key in derived} == derived


@pytest.mark.parametrize('name', sorted(set(PID_EXAMPLES) - set(RULE_PID_EXAMPLES)))
def test_the_bundled_pid_scenarios_keep_their_gains(name):
    path = resolve_scenario(name)
    with open(path, encoding='utf-8') as stream:
        written = yaml.safe_load(stream)['/**']['ros__parameters']['controller']
    config = load_scenario(path).controller
    assert not config.auto_settings
    assert config.derived == ()
    for key, value in written.items():
        if key != 'type':
            assert getattr(config, key) == value, key


def _chain(**extra):
    return scenario_from_parameters(
        {
            **_without_controller('example_6_1'),
            'controller.type': 'pid',
            'controller.proportional_gain_n_per_m': 0.0,
            **extra,
        }
    )


def test_a_chain_has_no_pid_rule_and_the_refusal_names_the_key():
    with pytest.raises(ScenarioError, match=r'controller\.auto_settings.*one-mass plant'):
        _chain(**{'controller.auto_settings': True})
    params = {**_without_controller('example_6_1'), 'controller.type': 'pid'}
    assert not scenario_from_parameters(params).controller.auto_settings  # not by default


def test_the_rule_refuses_a_chain_directly():
    chain = _chain()
    with pytest.raises(ValueError, match='auto_settings') as error:
        pid_rule.derived_settings(chain.plant, chain.command, chain.controller)
    assert error.value.field == 'auto_settings'
    assert math.isfinite(chain.controller.force_limit_n)
