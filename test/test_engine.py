"""The compiled offline loop against the per-sample objects the ROS nodes will step."""

import dataclasses
import json

import numpy as np
import pytest

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.commands import command_sample
from rcac_friction_ros.core.controllers.rcac.controller import RcacNumericalError
from rcac_friction_ros.core.engine import build_controller, simulate, simulate_metrics
from rcac_friction_ros.core.loop import LoopConfig
from rcac_friction_ros.core.plant import Plant
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

pytestmark = pytest.mark.numerical


def _stepwise(scenario, duration_s):
    """The closed loop sample by sample through Plant.step and RcacController.step."""
    plant = Plant(scenario.plant)
    controller = build_controller(scenario)
    coefficients = scenario.command.coefficients()
    h = scenario.plant.sample_period_s
    n = int(round(duration_s / h))
    last = 2 * (scenario.plant.n_masses - 1)
    control = 0.0
    controls, positions = np.zeros(n), np.zeros((n, scenario.plant.n_masses))
    for k in range(n):
        command = command_sample(coefficients, k, h)
        measured = plant.measured_positions_m(k)  # what the plant node publishes
        exogenous = command
        if scenario.controller.exogenous_signal == 'first_position':
            exogenous = measured[0]
        if k % scenario.controller.decimation == 0:
            control = controller.step(command - measured[last // 2], exogenous)
        controls[k] = control
        positions[k] = plant.positions_m
        plant.step(control)
    return controls, positions, controller.theta


NOISY_SENSOR = {'measurement_noise_m': 1e-3, 'measurement_noise_seed': 5, 'quantization_m': 1e-4}


@pytest.mark.parametrize(
    ('name', 'sensor'),
    [
        ('example_5_2', {}),
        ('example_5_3', {}),
        ('example_6_2', {}),
        ('example_5_2', NOISY_SENSOR),
        ('example_6_2', NOISY_SENSOR),  # w = q1 measured too
    ],
    ids=['example_5_2', 'example_5_3', 'example_6_2', 'example_5_2_noisy', 'example_6_2_noisy'],
)
def test_engine_equals_stepwise_objects_to_the_last_bit(name, sensor):
    # Same kernels, same arithmetic order: the node path and the offline path must agree
    # exactly, not merely closely (the lockstep ROS run relies on it). With a sensor that is
    # not ideal the controller of both sees the measured positions (core/sensor.py).
    scenario = load_scenario(resolve_scenario(name))
    plant = dataclasses.replace(scenario.plant, **sensor)
    scenario = dataclasses.replace(scenario, plant=plant)
    result = simulate(scenario, duration_s=2.0)
    controls, positions, theta = _stepwise(scenario, 2.0)
    assert np.array_equal(result.control_n, controls)
    assert np.array_equal(result.positions_m, positions)
    assert np.array_equal(result.final_theta, theta)


def test_decimated_controller_holds_its_output_between_updates():
    # example_6_1 runs its controller every 36 samples: u may change only at an update instant
    # k % 36 == 0, and does at most of them (a controller stepped every sample, decimation
    # ignored, changes u in between; the first instants give u = 0 while theta is theta0)
    scenario = load_scenario(resolve_scenario('example_6_1'))
    decimation = scenario.controller.decimation
    assert decimation > 1
    result = simulate(scenario, duration_s=0.5)
    changes = np.flatnonzero(np.diff(result.control_n) != 0.0) + 1
    instants = np.arange(decimation, result.control_n.size, decimation)
    assert np.all(np.isin(changes, instants))
    assert changes.size >= instants.size - 2


def _overflowing(scenario, policy):
    """P0 = 1e300 I in the standard form: the first update overflows to inf."""
    controller = dataclasses.replace(
        scenario.controller, form='standard', alpha=1e300, on_nonfinite=policy
    )
    return dataclasses.replace(scenario, controller=controller)


def test_error_policy_stops_the_run_and_truncates_histories():
    scenario = _overflowing(load_scenario(resolve_scenario('example_5_1')), 'error')
    result = simulate(scenario, duration_s=5.0)
    assert result.stopped_early.startswith('non-finite')
    assert 0 < result.times_s.size < 5000
    assert np.all(np.isfinite(result.control_n)) and np.all(np.isfinite(result.final_theta))
    with pytest.raises(RcacNumericalError):
        _stepwise(scenario, 5.0)


def test_hold_policy_keeps_running_with_finite_outputs():
    scenario = _overflowing(load_scenario(resolve_scenario('example_5_1')), 'hold')
    result = simulate(scenario, duration_s=2.0)
    assert result.stopped_early == ''
    assert result.times_s.size == 2000 and result.held_samples > 0
    assert np.all(np.isfinite(result.control_n))


def test_progress_is_reported_per_chunk_up_to_completion():
    scenario = load_scenario(resolve_scenario('example_5_3'))
    fractions = []
    simulate(scenario, duration_s=3.0, progress=fractions.append, chunk_s=1.0)
    assert fractions == pytest.approx([1 / 3, 2 / 3, 1.0])


# ------------------------------------------------------------- computation delay (loop)


def _delayed(scenario, delay: int = 1):
    return dataclasses.replace(scenario, loop=LoopConfig(actuation_delay_samples=delay))


def _stepwise_delayed(scenario, duration_s, delay):
    """The closed loop sample by sample, the force of sample k applied over [k + delay,
    k + delay + 1] through a plain list (u(j) = 0 for j < 0): an independent delay line."""
    plant = Plant(scenario.plant)
    controller = build_controller(scenario)
    coefficients = scenario.command.coefficients()
    h = scenario.plant.sample_period_s
    n = int(round(duration_s / h))
    performance = scenario.plant.performance_index
    computed = [0.0] * delay  # u(-delay) .. u(-1)
    control = 0.0
    positions = np.zeros((n, scenario.plant.n_masses))
    for k in range(n):
        command = command_sample(coefficients, k, h)
        measured = plant.measured_positions_m(k)
        exogenous = command
        if scenario.controller.exogenous_signal == 'first_position':
            exogenous = measured[0]
        if k % scenario.controller.decimation == 0:
            control = controller.step(command - measured[performance], exogenous)
        computed.append(control)
        positions[k] = plant.positions_m
        plant.step(computed[k])  # u(k - delay): index k of the list
    return np.array(computed[delay:]), positions


@pytest.mark.parametrize(('name', 'duration_s'), [('example_5_1', 0.4), ('example_6_2', 0.5)])
def test_engine_with_a_one_sample_delay_equals_a_plain_loop_to_the_last_bit(name, duration_s):
    # Same kernels and arithmetic as the engine, the delay done apart: equal exactly. A chunk
    # of 0.1 s puts the delay line across chunk boundaries; example_6_2 is decimated (36) and
    # 2-DOF, so the delay is a fraction of its control period.
    scenario = _delayed(load_scenario(resolve_scenario(name)))
    controls, positions = _stepwise_delayed(scenario, duration_s, 1)
    result = simulate(scenario, duration_s=duration_s, chunk_s=0.1)
    assert np.array_equal(result.control_n, controls)
    assert np.array_equal(result.positions_m, positions)
    undelayed = simulate(load_scenario(resolve_scenario(name)), duration_s=duration_s)
    assert not np.array_equal(result.positions_m, undelayed.positions_m)


def test_delay_zero_is_the_default_and_the_plain_loop_of_the_paper():
    scenario = load_scenario(resolve_scenario('example_5_1'))
    assert scenario.loop == LoopConfig() and scenario.loop.actuation_delay_samples == 0
    controls, positions = _stepwise_delayed(scenario, 0.3, 0)
    result = simulate(_delayed(scenario, 0), duration_s=0.3)
    assert np.array_equal(result.control_n, controls)
    assert np.array_equal(result.positions_m, positions)


def test_metrics_only_run_with_a_delay_equals_the_full_run():
    scenario = _delayed(load_scenario(resolve_scenario('example_5_1')))
    full = analyse(simulate(scenario, duration_s=1.0, chunk_s=0.3))
    folded = analyse(simulate_metrics(scenario, duration_s=1.0, chunk_s=0.3))
    assert json.dumps(full, sort_keys=True) == json.dumps(folded, sort_keys=True)


def test_the_filter_of_a_delayed_loop_is_the_plants_shifted_by_one_sample():
    # Eq. (21) with d + 1: G_f = H_1 q^-2 at decimation 1; at decimation 36 (example_6_2) the
    # delay is 1 of 36 fine samples: a new last tap, about 1/36 of the plant's sampled path.
    scenario = load_scenario(resolve_scenario('example_5_1'))
    plain = build_controller(scenario).filter_numerator
    delayed = build_controller(_delayed(scenario)).filter_numerator
    assert np.array_equal(delayed, np.r_[0.0, plain])
    chain = load_scenario(resolve_scenario('example_6_2'))
    plain = build_controller(chain).filter_numerator
    delayed = build_controller(_delayed(chain)).filter_numerator
    assert delayed.size == plain.size + 1
    assert np.sum(delayed) == pytest.approx(np.sum(plain), rel=1e-9)  # the same static gain
