"""Values that cannot give finite results are refused; a run that goes non-finite says so.

Friction: the settings' ranges (``core.spec.MAGNITUDE_LIMIT``) and the motion ``rcac-friction``
accepts (|t|, |q| and |dq/dt| at most MAGNITUDE_LIMIT) are chosen so that no product in a kernel
overflows; a property test draws settings at and between the bounds of each model's specs and
motions at and between the bounds of that domain (hypothesis, derandomized). Plant and
controller: a discretised model or an initial covariance that is not finite is refused at load;
a plant that diverges to non-finite values stops the offline run, whatever the policy.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rcac_friction_ros.core.controllers.rcac.config import RcacConfig
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.friction import CONFIG_CLASSES, FrictionModel, friction_config
from rcac_friction_ros.core.plant import PlantConfig
from rcac_friction_ros.core.spec import (
    MAGNITUDE_LIMIT,
    SMALLEST_MAGNITUDE,
    ConfigError,
    field_specs,
)
from rcac_friction_ros.scenarios import (
    ScenarioError,
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)

pytestmark = pytest.mark.numerical

MODELS = sorted(name for name, config in CONFIG_CLASSES.items() if field_specs(config))


def _magnitudes(low: float, high: float, low_open: bool = False) -> st.SearchStrategy[float]:
    """Values in [low, high]: the bounds themselves, powers of ten between, and any float."""
    low = max(low, SMALLEST_MAGNITUDE) if low_open else low
    exponents = st.integers(math.ceil(math.log10(max(low, SMALLEST_MAGNITUDE))), 50)
    powers = exponents.map(lambda e: 10.0**e).filter(lambda v: low <= v <= high)
    return st.one_of(st.sampled_from([low, high]), powers, st.floats(low, high))


def _setting_value(spec, n_elements: int, data) -> object:
    low = spec.low if spec.low is not None else 0.0
    high = spec.high if spec.high is not None else MAGNITUDE_LIMIT
    values = _magnitudes(low, high, spec.low_open)
    if spec.type == 'double_array':
        return tuple(data.draw(values) for _ in range(n_elements))
    return data.draw(values)


def _config(model: str, data):
    """A config of ``model`` with every setting drawn from its allowed range."""
    n_elements = data.draw(st.sampled_from([1, 2, 4]))
    values = {
        name: _setting_value(declared.spec, n_elements, data)
        for name, declared in field_specs(CONFIG_CLASSES[model]).items()
    }
    if model == 'gms':  # fractions summing to 1
        values['gms_element_fraction'] = (1.0 / n_elements,) * n_elements
    return friction_config(model, **values)


def _motion(data, n_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Times and positions within +-MAGNITUDE_LIMIT, every velocity at most MAGNITUDE_LIMIT."""
    step = _magnitudes(0.0, MAGNITUDE_LIMIT)
    times, positions = [data.draw(st.sampled_from([0.0, -MAGNITUDE_LIMIT]))], [0.0]
    for _ in range(n_samples - 1):
        dq = data.draw(step) * data.draw(st.sampled_from([1.0, -1.0]))
        q = min(max(positions[-1] + dq, -MAGNITUDE_LIMIT), MAGNITUDE_LIMIT)
        dt = max(data.draw(step), abs(q - positions[-1]) / MAGNITUDE_LIMIT, SMALLEST_MAGNITUDE)
        t = times[-1] + dt
        if t > MAGNITUDE_LIMIT or not t > times[-1]:
            break
        times.append(t)
        positions.append(q)
    return np.array(times), np.array(positions)


@pytest.mark.parametrize('model', MODELS)
@settings(max_examples=150, deadline=None, derandomize=True)
@given(data=st.data())
def test_every_accepted_setting_and_motion_gives_finite_forces(model, data):
    config = _config(model, data)
    times_s, positions_m = _motion(data, data.draw(st.integers(2, 12)))
    forces_n = FrictionModel(config, position_m=positions_m[0]).response(times_s, positions_m)
    assert np.all(np.isfinite(forces_n)), (config, times_s, positions_m, forces_n)


def test_the_largest_settings_on_the_largest_motion_are_finite():
    """Every setting at its upper bound, 1000 elements, full-range swings at the velocity
    bound: the worst case of the products the kernels form."""
    motion_m = MAGNITUDE_LIMIT * np.array([0.0, 1.0, -1.0, 1.0, 0.5, -1.0])
    times_s = np.arange(motion_m.size) * 2.0  # |dq/dt| <= MAGNITUDE_LIMIT
    for model in MODELS:
        values = {}
        for name, declared in field_specs(CONFIG_CLASSES[model]).items():
            spec = declared.spec
            high = spec.high if spec.high is not None else MAGNITUDE_LIMIT
            values[name] = (high,) * 1000 if spec.type == 'double_array' else high
        if model == 'gms':
            values['gms_element_fraction'] = (1.0 / 1000,) * 1000
        forces_n = FrictionModel(friction_config(model, **values)).response(times_s, motion_m)
        assert np.all(np.isfinite(forces_n)), (model, forces_n)


@pytest.mark.parametrize('model', ['lugre', 'gms'])
def test_a_stiction_level_far_below_coulomb_does_not_cancel_to_zero(model):
    # f_C + (f_s - f_C) exp(-(v/v_s)^2) rounds to 0 for f_C = 1e50, f_s = 1e-50 near v = 0; the
    # level divides the bristle (LuGre) and slide (GMS) updates: ZeroDivisionError before.
    config = friction_config(model, coulomb_force_n=MAGNITUDE_LIMIT, stiction_force_n=1e-50)
    times_s = np.array([0.0, 1.0, 2.0, 3.0])
    positions_m = np.array([0.0, 1e-60, -1e-60, 0.0])  # slow: exp(-(v/v_s)^2) = 1
    forces_n = FrictionModel(config).response(times_s, positions_m)
    assert np.all(np.isfinite(forces_n))


def test_friction_settings_beyond_the_magnitude_limit_are_refused():
    for model in MODELS:
        for name, declared in field_specs(CONFIG_CLASSES[model]).items():
            if declared.spec.high is None or declared.spec.high < MAGNITUDE_LIMIT:
                continue  # bounded tighter (fractions)
            value = 1e51 if declared.spec.type == 'double' else (1e51,)
            with pytest.raises(ConfigError) as raised:
                friction_config(model, **{name: value})
            assert raised.value.field == name
            assert '1e+50]' in raised.value.allowed


@pytest.mark.parametrize(
    'changes',
    [{'masses_kg': (1e-50,)}, {'spring_stiffness_n_per_m': 1e308}, {'sample_period_s': 1e300}],
)
def test_a_plant_whose_zoh_model_is_not_finite_is_refused(changes):
    with pytest.raises(ConfigError) as raised:
        PlantConfig(**changes)
    assert raised.value.field == 'sample_period_s'
    assert 'the zoh model over' in raised.value.reason and 'is not finite' in raised.value.reason


def test_an_initial_covariance_that_overflows_is_refused():
    assert math.isfinite(RcacConfig(order=20, alpha=1e300).alpha)  # trace 6e301: finite
    with pytest.raises(ConfigError) as raised:
        RcacConfig(order=20, alpha=1e307)  # trace P0 = 60 alpha overflows
    assert raised.value.field == 'alpha'
    assert 'for order 20 (trace P_0 = 3 n_c alpha finite)' in raised.value.allowed


def test_given_markov_parameters_with_the_numerator_filter_are_refused():
    params = scenario_to_parameters(load_scenario(resolve_scenario('example_5_1')))
    params['controller.markov_parameters'] = [0.0, 1e-6]
    params['controller.filter_mode'] = 'numerator'
    with pytest.raises(ScenarioError) as raised:  # a ValueError traceback before
        scenario_from_parameters(params, source='x.yaml')
    assert raised.value.key == 'controller.filter_mode'


@pytest.mark.parametrize('policy', ['error', 'hold'])
def test_a_plant_that_diverges_stops_the_run_with_finite_histories(policy):
    # Forward Euler of K = 1e12 N/m at h = 1 ms: |eigenvalue of A| = 1e3, the state overflows
    # within about 100 samples; under 'hold' the PID would go on holding its force.
    scenario = load_scenario(resolve_scenario('example_5_1_pid'))
    controller = dataclasses.replace(scenario.controller, on_nonfinite=policy)
    plant = dataclasses.replace(
        scenario.plant, discretisation='euler', spring_stiffness_n_per_m=1e12
    )
    result = simulate(dataclasses.replace(scenario, plant=plant, controller=controller), 1.0)
    assert result.stopped_early.startswith(
        'non-finite plant state or friction force (the plant diverged) at t = '
    )
    assert 0 < result.times_s.size < 1000
    for history in (result.positions_m, result.velocities_mps, result.friction_n):
        assert np.all(np.isfinite(history))
