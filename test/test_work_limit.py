"""The work limit of a run (core.config.MAX_WORK_S): refused at load, naming the key, with what
fits; every bundled scenario fits up to the sample limit."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from rcac_friction_ros.core.config import MAX_SAMPLES, MAX_WORK_S, estimated_work_s
from rcac_friction_ros.core.plant import control_period_model_work_ns
from rcac_friction_ros.scenarios import (
    ScenarioError,
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)

CONFIG = Path(__file__).resolve().parents[1] / 'config'
BUNDLED = sorted(path.stem for path in CONFIG.glob('*.yaml'))


def parameters(name: str, **changes) -> dict[str, object]:
    params = scenario_to_parameters(load_scenario(resolve_scenario(name)))
    params.update({key.replace('__', '.'): value for key, value in changes.items()})
    return params


def refusal(params: dict[str, object]) -> ScenarioError:
    with pytest.raises(ScenarioError) as raised:
        scenario_from_parameters(params, source='x.yaml')
    message = str(raised.value)
    assert message.startswith('x.yaml: ') and '\n' not in message
    return raised.value


@pytest.mark.parametrize('name', BUNDLED)
def test_every_bundled_scenario_fits_the_work_limit_up_to_the_sample_limit(name):
    scenario = load_scenario(CONFIG / f'{name}.yaml')
    longest_s = MAX_SAMPLES * scenario.plant.sample_period_s
    assert scenario.with_duration(longest_s).n_samples == MAX_SAMPLES
    work_s = estimated_work_s(scenario.plant, scenario.controller, MAX_SAMPLES, 1)
    assert work_s <= MAX_WORK_S


def most_fitting_substeps(name: str, n_samples: int) -> int:
    """The most sub-steps whose estimated work fits, by a linear scan from the work model
    (not from the refusal's text)."""
    scenario = load_scenario(resolve_scenario(name))
    substeps = 0
    while (
        estimated_work_s(scenario.plant, scenario.controller, n_samples, substeps + 1)
        <= MAX_WORK_S
    ):
        substeps += 1
    return substeps


def longest_fitting_duration_s(params: dict[str, object]) -> float:
    """The longest run whose estimated work fits: the work is affine in the sample count."""
    scenario = scenario_from_parameters({**params, 'scenario.duration_s': 0.001})
    plant, controller = scenario.plant, scenario.controller
    fixed_s = estimated_work_s(plant, controller, 0, plant.substeps)
    per_sample_s = estimated_work_s(plant, controller, 1, plant.substeps) - fixed_s
    return (MAX_WORK_S - fixed_s) / per_sample_s * plant.sample_period_s


def stated(pattern: str, message: str) -> float:
    match = re.search(pattern, message)
    assert match, f'{pattern!r} not in {message!r}'
    return float(match.group(1))


def test_substeps_100000_are_refused_naming_the_key_and_what_fits():
    # measured before the limit: 0.5 s of example 6.1 at 100000 sub-steps took about 170 s
    # (most of it summing the powers of A over 36 x 100000 fine steps for G_f)
    error = refusal(parameters('example_6_1', plant__substeps=100000))
    assert error.key == 'plant.substeps'
    message = str(error)
    assert message.startswith('x.yaml: plant.substeps = 100000 is invalid, an estimated ')
    assert '(60,000 samples x 100000 sub-steps, 2 masses, rcac)' in message
    assert f'(at most {MAX_WORK_S:g} s of computation)' in message
    most = most_fitting_substeps('example_6_1', 60_000)
    assert 1 <= most < 100000
    assert stated(r'allowed at most (\d+) here', message) == most


def test_the_substeps_and_the_duration_offered_fit_and_one_more_substep_does_not():
    # PID: no model to build, so loading at the limit costs nothing here
    n_samples = load_scenario(resolve_scenario('example_5_1_pid')).n_samples
    most = most_fitting_substeps('example_5_1_pid', n_samples)
    scenario_from_parameters(parameters('example_5_1_pid', plant__substeps=most))
    assert refusal(parameters('example_5_1_pid', plant__substeps=most + 1)).key == (
        'plant.substeps'
    )
    message = str(refusal(parameters('example_5_1_pid', plant__substeps=100000)))
    assert stated(r'allowed at most (\d+) here', message) == most
    long_params = parameters('example_5_1_pid', plant__substeps=100000)
    longest_s = longest_fitting_duration_s(long_params)
    offered_s = stated(r'or duration_s <= ([0-9.e+]+) s$', message)
    assert 0.99 * longest_s <= offered_s <= longest_s  # three digits, rounded down
    shorter = {**long_params, 'scenario.duration_s': offered_s}
    assert scenario_from_parameters(shorter).n_samples == round(offered_s / 0.001)
    assert refusal({**long_params, 'scenario.duration_s': 1.01 * longest_s}).key == (
        'plant.substeps'
    )


def test_a_long_run_of_a_large_controller_names_the_duration():
    params = parameters('example_5_1', controller__order=200, scenario__duration_s=1e3)
    error = refusal(params)
    assert error.key == 'scenario.duration_s'
    message = str(error)
    assert '(1,000,000 samples x 1 sub-step, 1 mass, rcac)' in message
    longest_s = longest_fitting_duration_s(params)
    offered_s = stated(r'allowed <= ([0-9.e+]+) s with this plant', message)
    assert 0.99 * longest_s <= offered_s <= longest_s
    scenario_from_parameters({**params, 'scenario.duration_s': offered_s})
    assert refusal({**params, 'scenario.duration_s': 1.01 * longest_s}).key == (
        'scenario.duration_s'
    )


def test_the_work_grows_with_samples_substeps_masses_and_controller():
    scenario = load_scenario(resolve_scenario('example_5_1'))
    plant, controller = scenario.plant, scenario.controller
    base = estimated_work_s(plant, controller, 1000, 1)
    assert estimated_work_s(plant, controller, 2000, 1) > base
    assert estimated_work_s(plant, controller, 1000, 2) > base
    chain = load_scenario(resolve_scenario('chain_3_gms'))
    assert chain.plant.substep_work_ns() > plant.substep_work_ns()
    assert control_period_model_work_ns(2, 1000) > control_period_model_work_ns(1, 1000)
    bigger = scenario.controller.__class__(order=40)
    assert bigger.update_work_ns(1) > controller.update_work_ns(1)


def test_a_run_of_no_sample_is_refused():
    error = refusal(parameters('example_5_1', scenario__duration_s=0.0004))
    assert error.key == 'scenario.duration_s'
    assert 'allowed >= 0.001 s (at least one sample' in str(error)
