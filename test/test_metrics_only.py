"""Metrics-only runs (engine.simulate_metrics): analyse() gives the metrics of a full run to the
bit, and the run keeps O(chunk + metric window) samples whatever its duration."""

import dataclasses
import math
import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.commands import CommandConfig
from rcac_friction_ros.core.engine import MetricsResult, simulate, simulate_metrics
from rcac_friction_ros.core.metric_fold import MetricFold, metric_window
from rcac_friction_ros.scenarios import list_examples, load_scenario, resolve_scenario

pytestmark = pytest.mark.numerical


def _example(name):
    return load_scenario(resolve_scenario(name))


def _assert_same_metrics(scenario, duration_s=None, chunk_s=10.0):
    """analyse() of both modes, compared with == (NaN-free: analyse gives None for NaN)."""
    full = analyse(simulate(scenario, duration_s))
    metrics_only = analyse(simulate_metrics(scenario, duration_s, chunk_s=chunk_s))
    assert metrics_only == full
    return full


@pytest.mark.parametrize('name', list_examples())
def test_every_bundled_example_gives_the_full_runs_metrics_to_the_bit(name):
    _assert_same_metrics(_example(name))


@pytest.mark.parametrize('name', ['example_5_2', 'example_6_1', 'chain_3_gms'])
@pytest.mark.parametrize('chunk_s', [0.7, 3.3, 1000.0])
def test_chunks_that_split_periods_and_records_do_not_change_the_metrics(name, chunk_s):
    # 0.7 s and 3.3 s cut command periods, controller instants and theta records anywhere
    # (chain_3_gms: decimation 60); 1000 s is one chunk longer than the run
    _assert_same_metrics(_example(name), 25.0, chunk_s)


@pytest.mark.parametrize('duration_s', [0.001, 0.002, 0.5, 3.3, 9.999])
def test_a_run_shorter_than_one_period_gives_the_same_metrics(duration_s):
    analysis = _assert_same_metrics(_example('example_5_1'), duration_s, chunk_s=0.3)
    assert analysis['metric_window_s'] is None


def _diverging_plant(policy):
    """Forward Euler of K = 1e12 N/m at h = 1 ms: the plant overflows within ~100 samples."""
    scenario = _example('example_5_1_pid')
    controller = dataclasses.replace(scenario.controller, on_nonfinite=policy)
    plant = dataclasses.replace(
        scenario.plant, discretisation='euler', spring_stiffness_n_per_m=1e12
    )
    return dataclasses.replace(scenario, plant=plant, controller=controller)


def _overflowing_rcac(policy):
    """P0 = 1e300 I in the standard form: the first update overflows."""
    scenario = _example('example_5_1')
    controller = dataclasses.replace(
        scenario.controller, form='standard', alpha=1e300, on_nonfinite=policy
    )
    return dataclasses.replace(scenario, controller=controller)


@pytest.mark.parametrize('policy', ['error', 'hold'])
def test_a_diverging_plant_stops_both_runs_at_the_same_sample(policy):
    scenario = _diverging_plant(policy)
    analysis = _assert_same_metrics(scenario, 30.0, chunk_s=0.05)
    assert analysis['stopped_early'].startswith('non-finite plant state')
    assert simulate_metrics(scenario, 30.0).n_samples == simulate(scenario, 30.0).times_s.size


def test_an_rcac_stop_and_held_samples_are_the_same():
    stopped = _assert_same_metrics(_overflowing_rcac('error'), 30.0, chunk_s=0.01)
    assert stopped['stopped_early'].startswith('non-finite')
    held = _assert_same_metrics(_overflowing_rcac('hold'), 30.0, chunk_s=0.7)
    assert held['held_samples'] > 0 and held['stopped_early'] == ''


@pytest.mark.parametrize('duration_s', [0.3, 12.0, 25.0])
def test_a_step_command_gives_the_same_metrics(duration_s):
    step = CommandConfig(kind='step', step_height_m=2.0, step_time_s=0.2)
    scenario = dataclasses.replace(_example('example_5_2'), command=step)
    analysis = _assert_same_metrics(scenario, duration_s, chunk_s=0.9)
    assert analysis['period_s'] is None and analysis['tones'] == []


@pytest.mark.parametrize('name', ['example_5_2_pid', 'example_5_4_lugre_pid'])
def test_a_pid_controller_gives_the_same_metrics(name):
    analysis = _assert_same_metrics(_example(name), 35.0, chunk_s=2.9)
    assert analysis['controller'] == 'pid'
    assert analysis['theta_relative_change_last_period'] is None


def _kept_rows_bound(scenario) -> tuple[int, int]:
    """(samples, records) a metrics-only run may keep: the metric window (>= 2) and the
    records of one command period."""
    window, period_s = metric_window(scenario.n_samples, scenario)
    samples = max(2, 0 if window is None else window.stop - window.start)
    record_period_s = scenario.theta_record_period_s
    records = 1 if period_s is None else math.floor(period_s / record_period_s) + 2
    return samples, records


def _array_bytes(result: MetricsResult) -> int:
    inputs = result.inputs
    arrays = [value for value in vars(inputs).values() if isinstance(value, np.ndarray)]
    return sum(array.nbytes for array in arrays) + result.final_record.nbytes


@settings(max_examples=12, deadline=None)
@given(
    duration_s=st.floats(min_value=0.001, max_value=90.0),
    chunk_s=st.floats(min_value=0.05, max_value=20.0),
    name=st.sampled_from(['example_5_2', 'example_6_1']),
)
def test_a_metrics_only_result_is_bounded_by_its_window_whatever_the_duration(
    duration_s, chunk_s, name
):
    scenario = _example(name).with_duration(duration_s)
    result = simulate_metrics(scenario, chunk_s=chunk_s)
    inputs = result.inputs
    samples, records = _kept_rows_bound(scenario)
    for array in (inputs.times_s, inputs.command_m, inputs.control_n, inputs.performance_m):
        assert array.shape == (min(samples, inputs.n_samples),)
    assert inputs.positions_m.shape == (inputs.times_s.size, scenario.plant.n_masses)
    assert inputs.record.shape[0] == inputs.record_times_s.size <= records
    assert inputs.n_samples == scenario.n_samples
    assert inputs.first_sample + inputs.times_s.size == inputs.n_samples


def test_the_kept_arrays_and_the_peak_allocation_do_not_grow_with_the_duration():
    scenario = _example('example_5_2')
    simulate_metrics(scenario, 0.1)  # kernels compiled or loaded outside the measurement
    sizes, peaks = {}, {}
    for duration_s in (40.0, 400.0):
        tracemalloc.start()
        result = simulate_metrics(scenario, duration_s)
        peaks[duration_s] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        sizes[duration_s] = _array_bytes(result)
    assert sizes[400.0] == sizes[40.0]
    # chunk buffers (10 s) + the kept window: the same for 10x the duration, up to the
    # Python objects of 36 more chunks (a full 400 s run allocates over 50 MB)
    assert peaks[400.0] <= 1.05 * peaks[40.0]


def test_a_full_result_folded_as_one_chunk_equals_the_fold_in_chunks():
    scenario = _example('example_6_1').with_duration(23.0)
    result = simulate(scenario)
    whole = result.metric_inputs()
    fold = MetricFold(scenario, result.times_s.size)
    for start in range(0, result.times_s.size, 1234):
        rows = slice(start, start + 1234)
        fold.add_samples(
            result.times_s[rows],
            result.command_m[rows],
            result.positions_m[rows],
            result.control_n[rows],
            result.performance_m[rows],
        )
    fold.add_records(result.record_times_s[:7], result.record[:7])
    fold.add_records(result.record_times_s[7:], result.record[7:])
    pieces = fold.finish()
    for field in dataclasses.fields(whole):
        expected, actual = getattr(whole, field.name), getattr(pieces, field.name)
        if isinstance(expected, np.ndarray):
            assert np.array_equal(actual, expected), field.name
        elif field.name == 'band_exits':
            for key, band_exit in expected.items():
                assert actual[key].settling_time_s(10.0) == band_exit.settling_time_s(10.0)
        else:
            assert actual == expected, field.name


def test_rcac_sim_metrics_only_writes_the_same_json_and_refuses_a_plot(tmp_path, capsys):
    from rcac_friction_ros.cli.sim import main

    full, metrics_only = tmp_path / 'full.json', tmp_path / 'metrics.json'
    assert main(['example_5_1', '--duration', '12', '--json', str(full)]) == 0
    assert (
        main(['example_5_1', '--duration', '12', '--metrics-only', '--json', str(metrics_only)])
        == 0
    )
    assert metrics_only.read_text() == full.read_text()
    capsys.readouterr()
    plot = tmp_path / 'figure.png'
    assert main(['example_5_1', '--metrics-only', '--plot', str(plot)]) == 2
    assert 'not allowed with --metrics-only' in capsys.readouterr().err
    assert not plot.exists()
