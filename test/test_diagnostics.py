"""interface/diagnostics.py: the statistics and levels of /diagnostics, ROS-free.

Levels at their thresholds (docs/ros_interface.md, "Health on /diagnostics"), the values as
strings, the percentiles against numpy's, the budget against RealtimePlant's own check.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from rcac_friction_ros.interface import diagnostics as health
from rcac_friction_ros.interface.diagnostics import (
    ERROR,
    OK,
    WARN,
    ControllerState,
    DurationStats,
    PlantState,
    Reading,
    budget_used,
    controller_status,
    plant_status,
    realtime_window_counts,
)
from rcac_friction_ros.interface.protocol import RealtimePlant

PLANT_REALTIME_KEYS = [
    'samples_per_s',
    'samples',
    'process_cpu_ms_per_sample',
    'thread_cpu_ms_per_sample',
    'process_cpu_percent',
    'period_p50_ms',
    'period_p99_ms',
    'period_max_ms',
    'deadline_misses',
    'late_forces',
    'missing_forces',
    'deadline_misses_total',
    'late_forces_total',
    'missing_forces_total',
    'overload_budget_used',
    'dropped_forces_total',
]


def _second(samples: int = 1000, **counts: int) -> tuple[Reading, Reading]:
    """Two readings 1 s apart, ``samples`` later, 0.25 s of process CPU, 0.2 s of thread CPU."""
    before = Reading(10.0, 2.0, 1.0, 500)
    return before, Reading(11.0, 2.25, 1.2, 500 + samples, **counts)


def test_plant_realtime_values_are_the_periods_numbers_as_strings():
    before, now = _second(misses=3, late=1, missing=2, dropped=7)
    state = PlantState(True, periods_ms=(1.0, 1.25, 3.5), budget_used=0.1)
    status = plant_status(before, now, state)
    values = dict(status.values)
    assert [key for key, _ in status.values] == PLANT_REALTIME_KEYS
    assert values['samples_per_s'] == '1000' and values['samples'] == '1500'
    assert values['process_cpu_ms_per_sample'] == '0.25'  # 0.25 s / 1000 samples
    assert values['thread_cpu_ms_per_sample'] == '0.2'
    assert values['process_cpu_percent'] == '25'
    assert (values['period_p50_ms'], values['period_p99_ms'], values['period_max_ms']) == (
        '1',
        '1.25',
        '3.5',
    )
    assert (values['deadline_misses'], values['late_forces'], values['missing_forces']) == (
        '3',
        '1',
        '2',
    )
    assert values['overload_budget_used'] == '0.1' and values['dropped_forces_total'] == '7'
    assert (status.level, status.message) == (OK, '1000 samples/s')
    assert status.level_name == 'OK'


def test_plant_realtime_warns_beyond_one_percent_of_misses_or_missing_forces():
    limit = int(health.WARN_FRACTION * 1000)  # 10 of 1000 samples: still OK
    for key in ('misses', 'missing'):
        at_limit = plant_status(*_second(**{key: limit}), PlantState(True, budget_used=0.0))
        assert at_limit.level == OK, at_limit
        beyond = plant_status(*_second(**{key: limit + 1}), PlantState(True, budget_used=0.0))
        assert beyond.level == WARN, beyond
        assert f'{limit + 1} ' in beyond.message and 'in 1000 samples' in beyond.message
    both = plant_status(*_second(misses=20, missing=30), PlantState(True, budget_used=0.0))
    assert both.message == '20 deadline misses and 30 missing forces in 1000 samples'


def test_plant_realtime_budget_warns_at_half_and_is_an_error_beyond_all_of_it():
    levels = {
        used: plant_status(*_second(), PlantState(True, budget_used=used)).level
        for used in (0.49, health.BUDGET_WARN, 1.0, 1.0001, math.inf)
    }
    assert levels == {0.49: OK, 0.5: WARN, 1.0: WARN, 1.0001: ERROR, math.inf: ERROR}
    exhausted = plant_status(*_second(), PlantState(True, budget_used=1.5))
    assert exhausted.message == 'overload budget exhausted (150% of it in the current window)'


def test_plant_fault_is_an_error_silence_a_warning_and_lockstep_has_rate_and_cpu_only():
    fault = plant_status(*_second(), PlantState(True, finished=True, fault='overload: 60 of'))
    assert (fault.level, fault.message) == (ERROR, 'run ended by a fault: overload: 60 of')
    silent = plant_status(*_second(0), PlantState(False, controller_silent=True))
    assert silent.level == WARN and silent.message.startswith('controller silent')
    lockstep = plant_status(*_second(misses=999), PlantState(False))
    assert [key for key, _ in lockstep.values] == [
        *PLANT_REALTIME_KEYS[:5],
        'dropped_forces_total',
    ]
    assert lockstep.level == OK  # misses are a realtime notion
    waiting = plant_status(*_second(0), PlantState(True, started=False))
    assert (waiting.level, waiting.message) == (OK, 'waiting for discovery and the first force')
    assert dict(waiting.values)['process_cpu_ms_per_sample'] == 'nan'  # no samples: undefined
    assert dict(waiting.values)['period_p50_ms'] == 'nan'
    done = plant_status(*_second(200), PlantState(False, finished=True))
    assert (done.level, done.message) == (OK, 'run complete: 200 samples in the last 1.0 s')


def test_controller_values_and_levels():
    before, now = _second(dropped=0, errors=0)
    state = ControllerState(
        update_s=(20e-6, 18e-6, 60e-6, 0.2e-3),
        force_limit_now_n=12.5,
        saturated_fraction=0.1,
        peak_to_rms=3.0,
    )
    status = controller_status(before, now, state)
    values = dict(status.values)
    assert values['answers_per_s'] == '1000' and values['samples'] == '1500'
    assert values['update_mean_ms'] == '0.02' and values['update_p99_ms'] == '0.06'
    assert values['update_max_ms'] == '0.2' and values['force_limit_now_n'] == '12.5'
    assert values['saturated'] == 'false' and values['misuse_events_total'] == '0'
    assert (status.level, status.message) == (OK, '1000 answers/s')

    def level(state=state, **counts):
        return controller_status(before, Reading(11.0, 2.25, 1.2, 1500, **counts), state)

    assert level(errors=1).level == ERROR
    assert level(dropped=1).level == WARN and '1 inputs dropped' in level(dropped=1).message
    half = health.SATURATED_FRACTION
    saturated = ControllerState(saturated_fraction=half + 0.01)
    assert level(ControllerState(saturated_fraction=half)).level == OK  # at it: not beyond
    assert level(saturated).level == WARN and level(saturated).message.startswith('saturated')
    assert dict(level(saturated).values)['saturated'] == 'true'
    assert level(ControllerState(peak_to_rms=health.SPIKE_RATIO)).level == OK
    assert level(ControllerState(peak_to_rms=health.SPIKE_RATIO + 1)).level == WARN
    assert level(ControllerState(silent_peers=1)).level == WARN
    finished = ControllerState(silent_peers=1, finished=True)  # the plant has finished: fine
    assert (level(finished).level, level(finished).message) == (
        OK,
        'run complete: 1500 measurements answered',
    )
    unset = controller_status(*_second(0), ControllerState(started=False))
    assert unset.message == 'waiting for the first measurement'
    assert dict(unset.values)['update_p50_ms'] == 'nan'
    assert dict(unset.values)['force_limit_now_n'] == 'nan'  # no limit: not a number


@pytest.mark.parametrize('n', [1, 2, 7, 100, 1001])
def test_duration_stats_percentiles_equal_numpys(n):
    values = np.random.default_rng(n).exponential(1e-4, n)
    stats = DurationStats()
    for value in values:
        stats.add(float(value))
    mean, p50, p99, peak = stats.summary()
    assert stats.count == n
    assert mean == pytest.approx(values.mean(), rel=1e-12)
    assert p50 == pytest.approx(np.percentile(values, 50.0), rel=1e-12)
    assert p99 == pytest.approx(np.percentile(values, 99.0), rel=1e-12)
    assert peak == values.max()
    stats.clear()
    assert stats.count == 0 and all(math.isnan(value) for value in stats.summary())


def test_duration_stats_beyond_its_capacity_keeps_count_mean_and_max():
    stats = DurationStats(capacity=3)
    for value in (1.0, 2.0, 3.0, 10.0):
        stats.add(value)
    mean, p50, _, peak = stats.summary()
    assert (stats.count, mean, p50, peak) == (4, 4.0, 2.0, 10.0)  # p50 of the first three
    with pytest.raises(ValueError, match='capacity'):
        DurationStats(capacity=0)


def test_budget_used_is_the_fraction_realtime_plant_checks_against():
    assert budget_used(25, 10, 0.05, 1000) == 0.5  # 25 of the 50 allowed
    assert budget_used(0, 50, 0.05, 1000) == 1.0  # at the budget: no overload yet
    assert budget_used(0, 0, 0.0, 1000) == 0.0 and budget_used(1, 0, 0.0, 1000) == math.inf
    # the protocol's own window: 51 misses of 1000 samples end the run, 50 do not
    for misses, overloaded in ((50, False), (51, True)):
        plant = RealtimePlant(1_000_000, 1_000_000, 0.0005, 1.0, 1.0, 0.05, 1000)
        plant.published(0, 0.0)
        plant.start(0.0)
        plant.on_force(0, 0.0, 0.0)
        for k in range(999):
            late_s = 0.002 if k < misses else 0.0
            assert plant.on_tick(plant.due_s() + late_s).force_n is not None
            plant.published(k + 1, plant.due_s())
            plant.on_force((k + 1) * 1_000_000, 0.0, plant.due_s())
        window = realtime_window_counts(plant)
        assert window == (misses, 0, 999)
        assert (budget_used(window[0], window[1], 0.05, 1000) > 1.0) == overloaded
        plant.on_tick(plant.due_s())  # the 1000th step closes the window
        assert (plant.fault is not None) == overloaded


def test_status_is_cheap_enough_to_build_once_a_second():
    """Building a status costs well under a millisecond (measured: about 20 us); the per-sample
    part is DurationStats.add (measured about 0.2 us)."""
    stats = DurationStats()
    start = time.perf_counter()
    for _ in range(1000):
        stats.add(1e-5)
    add_us = (time.perf_counter() - start) * 1e3
    start = time.perf_counter()
    for _ in range(100):
        plant_status(*_second(), PlantState(True, periods_ms=(1.0, 1.1, 2.0), budget_used=0.0))
        controller_status(*_second(), ControllerState(update_s=stats.summary()))
    build_us = (time.perf_counter() - start) * 1e4
    print(f'\nDurationStats.add {add_us:.2f} us; both statuses {build_us:.0f} us')
    assert add_us < 20.0 and build_us < 5000.0  # generous: a loaded 2-core machine
