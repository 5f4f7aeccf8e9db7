"""The position sensor (core/sensor.py): seeded noise, quantisation, and who sees what.

Statistical tolerances are 5 standard errors of the estimate for N independent standard
normal draws (a false failure of a good generator about once in 1.7 million; the generator
is deterministic, so a test that passes once passes always): mean 5 / sqrt(N), sample
standard deviation 5 / sqrt(2 N) relative, a fraction p of the draws 5 sqrt(p (1 - p) / N),
a correlation 5 / sqrt(N).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.engine import simulate, simulate_metrics
from rcac_friction_ros.core.plant import Plant
from rcac_friction_ros.core.sensor import SensorSettings, measure_positions
from rcac_friction_ros.recording import load_run, write_result_to_mcap
from rcac_friction_ros.scenarios import (
    ScenarioError,
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)

pytestmark = pytest.mark.numerical

N = 100_000
SIGMA_M = 1e-3
GAUSS_WITHIN_1 = math.erf(1.0 / math.sqrt(2.0))  # P(|n| <= 1) = 0.6827
GAUSS_BEYOND_3 = math.erfc(3.0 / math.sqrt(2.0))  # P(|n| > 3) = 0.0027
BOX_MULLER_BOUND = math.sqrt(-2.0 * math.log(2.0**-53))  # |n| <= 8.58: u1 >= 2^-53


def _noise(seed: int = 0, channels: int = 2, n: int = N, first: int = 0) -> np.ndarray:
    """(n, channels) noise in units of sigma: the measurement of positions at zero."""
    sensor = SensorSettings(SIGMA_M, seed, 0.0)
    return measure_positions(sensor, np.zeros((n, channels)), first) / SIGMA_M


def _with_sensor(name: str, **sensor) -> object:
    scenario = load_scenario(resolve_scenario(name))
    return dataclasses.replace(scenario, plant=dataclasses.replace(scenario.plant, **sensor))


def _within(fraction: float, p: float) -> bool:
    return abs(fraction - p) <= 5.0 * math.sqrt(p * (1.0 - p) / N)


# ---------------------------------------------------------------------------- the noise


@pytest.mark.parametrize('seed', [0, 1, 2**32 - 1])
def test_noise_is_standard_normal_in_mean_spread_and_tails(seed):
    noise = _noise(seed)
    for channel in noise.T:
        assert abs(channel.mean()) <= 5.0 / math.sqrt(N)
        assert abs(channel.std() - 1.0) <= 5.0 / math.sqrt(2 * N)
        assert _within(np.mean(np.abs(channel) <= 1.0), GAUSS_WITHIN_1)
        assert _within(np.mean(np.abs(channel) > 3.0), GAUSS_BEYOND_3)
        assert np.max(np.abs(channel)) <= BOX_MULLER_BOUND
        lag_1 = np.corrcoef(channel[:-1], channel[1:])[0, 1]  # white over k
        assert abs(lag_1) <= 5.0 / math.sqrt(N)
    across = np.corrcoef(noise[:, 0], noise[:, 1])[0, 1]  # independent across masses
    assert abs(across) <= 5.0 / math.sqrt(N)


def test_noise_is_a_function_of_seed_sample_and_channel():
    first = _noise(seed=7)
    assert np.array_equal(_noise(seed=7), first)  # same seed, same sequence
    other = _noise(seed=8)
    assert np.count_nonzero(other == first) == 0
    assert abs(np.corrcoef(other[:, 0], first[:, 0])[0, 1]) <= 5.0 / math.sqrt(N)
    # a run resumed at sample k draws what sample k drew: no state, no stream to replay
    k = 54_321
    assert np.array_equal(_noise(seed=7, n=N - k, first=k), first[k:])
    # one channel's noise does not depend on how many masses there are
    assert np.array_equal(_noise(seed=7, channels=3)[:, :2], first)


def test_plant_measures_its_state_at_sample_k_as_the_vectorised_sensor():
    scenario = _with_sensor('example_6_2', measurement_noise_m=1e-3, quantization_m=1e-4)
    plant = Plant(scenario.plant)
    truth, measured = [], []
    for k in range(300):
        truth.append(plant.positions_m)
        measured.append(plant.measured_positions_m(k))
        plant.step(math.sin(0.05 * k))
    assert np.array_equal(measured, measure_positions(scenario.plant.sensor, np.array(truth)))
    assert not np.array_equal(measured, truth)


# ------------------------------------------------------------------------- quantisation


@pytest.mark.parametrize('resolution_m', [1e-6, 3e-7, 2.0**-20, 0.1])
def test_quantised_values_are_multiples_of_the_resolution_within_half_of_it(resolution_m):
    rng = np.random.default_rng(5)
    truth = rng.normal(0.0, 1.0, (N, 1))
    noisy = measure_positions(SensorSettings(SIGMA_M, 3, 0.0), truth)
    quantised = measure_positions(SensorSettings(SIGMA_M, 3, resolution_m), truth)
    steps = np.rint(quantised / resolution_m)
    # the double nearest to resolution * integer, and quantising it again changes nothing
    assert np.array_equal(quantised, resolution_m * steps)
    assert np.array_equal(resolution_m * np.rint(quantised / resolution_m), quantised)
    assert np.array_equal(steps, np.rint(noisy / resolution_m))  # applied after the noise
    # |error| <= delta / 2, up to the rounding of the product delta * integer (half an ulp)
    error = np.abs(quantised - noisy)
    assert np.all(error <= resolution_m / 2.0 + np.spacing(np.abs(quantised)))
    assert error.max() > 0.49 * resolution_m  # and not finer than asked


def test_quantisation_rounds_half_to_even_and_passes_non_finite_values():
    sensor = SensorSettings(0.0, 0, 0.5)
    values = np.array([[0.25, 0.75, -0.25, 1.25, math.nan, math.inf, 1e300]])
    expected = [[0.0, 1.0, -0.0, 1.0, math.nan, math.inf, 1e300]]
    np.testing.assert_array_equal(measure_positions(sensor, values), expected)
    tiny = SensorSettings(0.0, 0, 1e-300)  # 1e10 / 1e-300 overflows: left as it is
    assert measure_positions(tiny, np.array([1e10]))[0] == 1e10


# ---------------------------------------------------------------- the loop and the metrics


def test_the_controller_sees_the_measurement_and_the_metrics_the_truth():
    ideal = _with_sensor('example_5_1')
    noisy = _with_sensor('example_5_1', measurement_noise_m=0.05, quantization_m=0.01)
    run = simulate(noisy, duration_s=20.0)  # one command period
    true_y = run.positions_m[:, 0]
    # the recorded z, what analyse() reads, is r - the true position
    assert np.array_equal(run.performance_m, run.command_m - true_y)
    measured_y = run.measured_positions_m[:, 0]
    assert np.array_equal(measured_y, 0.01 * np.rint(measured_y / 0.01))
    assert np.std(measured_y - true_y) > 0.04  # the noise is there ...
    # ... and the controller saw it: its forces differ from the ideal-sensor run's
    assert not np.array_equal(run.control_n, simulate(ideal, duration_s=20.0).control_n)
    metrics = analyse(run)
    amplitude = noisy.command.amplitude_m
    rms_true = math.sqrt(np.mean(np.square(run.command_m - true_y))) / amplitude
    rms_measured = math.sqrt(np.mean(np.square(run.command_m - measured_y))) / amplitude
    assert metrics['rms_z_over_amplitude_last_period'] == pytest.approx(rms_true, rel=1e-12)
    assert abs(rms_measured - rms_true) > 0.1 * rms_true
    # chunked and metrics-only: the noise of sample k does not depend on where a chunk starts
    assert analyse(simulate_metrics(noisy, duration_s=20.0, chunk_s=0.7)) == metrics


def test_ideal_sensor_measures_the_true_positions_to_the_bit():
    run = simulate(_with_sensor('example_6_2'), duration_s=0.5)
    assert np.array_equal(run.measured_positions_m, run.positions_m)


def test_a_recording_keeps_truth_and_measurement_apart(tmp_path):
    scenario = _with_sensor(
        'example_6_2', measurement_noise_m=2e-3, measurement_noise_seed=11, quantization_m=1e-3
    )
    run = simulate(scenario, duration_s=1.0)
    loaded = load_run(write_result_to_mcap(run, tmp_path / 'noisy').mcap_path)
    assert loaded.complete, loaded.problems()
    rebuilt = loaded.result
    assert rebuilt.scenario.plant.sensor == scenario.plant.sensor
    np.testing.assert_array_equal(rebuilt.positions_m, run.positions_m)  # ground truth
    np.testing.assert_array_equal(rebuilt.performance_m, run.performance_m)
    np.testing.assert_array_equal(rebuilt.measured_positions_m, run.measured_positions_m)
    assert analyse(rebuilt) == analyse(run)


# ------------------------------------------------------------------------------ bad values


@pytest.mark.parametrize(
    ('key', 'value', 'allowed'),
    [
        ('plant.measurement_noise_m', -1e-3, '[0, 1e+50] (finite) (0: none)'),
        ('plant.measurement_noise_m', math.nan, '[0, 1e+50] (finite) (0: none)'),
        ('plant.measurement_noise_m', math.inf, '[0, 1e+50] (finite) (0: none)'),
        ('plant.quantization_m', -1e-6, '[0, 1e+50] (finite) (0: not quantised)'),
        ('plant.quantization_m', math.nan, '[0, 1e+50] (finite) (0: not quantised)'),
        ('plant.measurement_noise_seed', -1, 'integer 0..4294967295'),
        ('plant.measurement_noise_seed', 2**32, 'integer 0..4294967295'),
        ('plant.measurement_noise_seed', 1.5, 'integer 0..4294967295'),
    ],
)
def test_bad_sensor_values_stop_in_one_line_naming_the_key(key, value, allowed):
    parameters = scenario_to_parameters(load_scenario(resolve_scenario('example_5_1')))
    parameters[key] = value
    with pytest.raises(ScenarioError) as raised:
        scenario_from_parameters(parameters, source='x.yaml')
    message = str(raised.value)
    assert message == f'x.yaml: {key} = {value!r} is invalid: allowed {allowed}'
    assert raised.value.key == key
