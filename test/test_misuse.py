"""Misuse checks (issue 17, item 6; core/misuse.py): a start-up spike (peak |u| > 100 x the
run's RMS u) and a force sitting at its limit for more than half of the last period.

The pure checks at their thresholds, both sides; the online monitor against the offline
reductions of a real run (to the bit: both add u^2 in sample order); analyse() on short real
runs that trip each check; every bundled scenario trips none; rcac-sim and rcac-analyze print
one warning line each. The controller node's fault event is tested in test_nodes.py.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rcac_friction_ros.core import misuse
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.controllers.pid import PidConfig
from rcac_friction_ros.core.controllers.rcac.config import RcacConfig
from rcac_friction_ros.core.engine import simulate, simulate_metrics
from rcac_friction_ros.core.metric_fold import metric_window
from rcac_friction_ros.core.misuse import (
    SATURATED,
    STARTUP_SPIKE,
    MisuseMonitor,
    misuse_warnings,
    saturation_warning,
    spike_warning,
)
from rcac_friction_ros.interface import events
from rcac_friction_ros.scenarios import (
    dump_scenario,
    list_examples,
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)

RCAC = RcacConfig()
PID = PidConfig()
BOUNDED = RcacConfig(saturation_enabled=True, force_limit_n=2.0)
# example_5_3_pid with its own settings: a derivative kick of 464 N at t = 0 and 4.1 N RMS u
# once it tracks; the run's RMS passes 1/100 of the kick after about 170 s (4.56 N at 200 s)
SPIKE_RUN = ('example_5_3_pid', 200.0)


def _example(name: str):
    return load_scenario(resolve_scenario(name))


def _with_controller(scenario, **changes):
    return dataclasses.replace(
        scenario, controller=dataclasses.replace(scenario.controller, **changes)
    )


def _saturating():
    """Example 5.1 for one command period (20 s) with a 1 N limit: it needs about 5 N."""
    scenario = _example('example_5_1').with_duration(20.0)
    return _with_controller(scenario, saturation_enabled=True, force_limit_n=1.0)


# ------------------------------------------------------------------------------ pure checks


def test_the_spike_check_trips_just_above_100_times_the_rms_and_not_at_it():
    assert spike_warning(100.0, 1.0, RCAC) is None  # 100 x exactly: not more than
    above = math.nextafter(100.0, math.inf)
    warning = spike_warning(above, 1.0, RCAC)
    assert warning.code == STARTUP_SPIKE
    assert warning.numbers['ratio'] == above and warning.numbers['threshold'] == 100.0
    assert spike_warning(99.0, 1.0, RCAC) is None
    assert spike_warning(1.0e13, 2.0e3, RCAC) is not None


@pytest.mark.parametrize(
    'peak_n, rms_n',
    [(0.0, 0.0), (None, 1.0), (5.0, None), (math.nan, 1.0), (1.0, math.nan), (math.inf, 1.0)],
)
def test_no_spike_warning_for_a_zero_or_undefined_force(peak_n, rms_n):
    assert spike_warning(peak_n, rms_n, RCAC) is None


def test_the_saturation_check_trips_above_half_the_window_and_not_at_half():
    assert saturation_warning(5, 10, BOUNDED) is None
    warning = saturation_warning(6, 10, BOUNDED)
    assert warning.code == SATURATED
    assert warning.numbers == {
        'force_limit_n': 2.0,
        'saturated_samples': 6,
        'window_samples': 10,
        'fraction': 0.6,
        'threshold': 0.5,
    }
    assert saturation_warning(10_001, 20_000, BOUNDED) is not None
    assert saturation_warning(10_000, 20_000, BOUNDED) is None


def test_no_saturation_warning_without_saturation_or_without_a_window():
    assert saturation_warning(10, 10, RCAC) is None  # saturation_enabled false
    assert saturation_warning(None, 10, BOUNDED) is None
    assert saturation_warning(3, None, BOUNDED) is None
    assert saturation_warning(0, 0, BOUNDED) is None


def test_each_message_is_one_line_naming_the_settings_to_look_at():
    derived = dataclasses.replace(BOUNDED, derived=('saturation_enabled', 'force_limit_n'))
    cases = [
        (spike_warning(1e13, 1.0, RCAC), 'controller.saturation_enabled'),
        (spike_warning(1e13, 1.0, RCAC), 'controller.auto_settings'),
        (spike_warning(1e13, 1.0, RCAC), 'controller.alpha'),
        (spike_warning(1e13, 1.0, BOUNDED), 'controller.force_limit_n'),
        (spike_warning(1e13, 1.0, derived), 'controller.auto_force_factor'),
        (spike_warning(1e13, 1.0, PID), 'controller.derivative_gain_n_s_per_m'),
        (spike_warning(1e13, 1.0, PID), 'controller.derivative_source'),
        (saturation_warning(9, 10, BOUNDED), 'controller.force_limit_n'),
        (saturation_warning(9, 10, derived), 'controller.auto_force_factor'),
    ]
    for warning, key in cases:
        assert key in warning.message and key in warning.settings, (key, warning.message)
        assert '\n' not in warning.message
        assert all(setting in warning.message for setting in warning.settings)
    assert saturation_warning(9, 10, BOUNDED).settings == ('controller.force_limit_n',)
    assert misuse_warnings(1e13, 1.0, 9, 10, BOUNDED)[1].to_dict()['code'] == SATURATED


def test_the_codes_are_the_fault_codes_of_the_events_topic():
    assert (misuse.STARTUP_SPIKE, misuse.SATURATED) == events.MISUSE
    assert set(events.MISUSE) <= set(events.FAULTS)


# ---------------------------------------------------------------------------- the monitor


def test_a_force_at_the_limit_within_its_tolerance_counts_as_saturated():
    limit_n = 2.0
    monitor = MisuseMonitor(BOUNDED, window_samples=4)
    for value in (-limit_n, limit_n * (1.0 - 1e-9), limit_n * (1.0 - 2e-9), 0.0):
        monitor.update(value)
    assert monitor.saturated_samples == 2


def test_the_saturation_check_trips_once_and_rearms_after_it_cleared():
    monitor = MisuseMonitor(BOUNDED, window_samples=4)
    trips = []
    # window not full for three samples; then 4 of 4 at the limit: one event, latched
    sequence = [2.0] * 10 + [0.5] * 3 + [2.0] * 6
    for k, value in enumerate(sequence):
        trips += [(k, warning.code) for warning in monitor.update(value)]
    # 3 of 4 at the limit at k = 10 is still > 1/4, 1 of 4 at k = 12 re-arms; 3 of 4 at k = 15
    assert trips == [(3, SATURATED), (15, SATURATED)]
    monitor.reset()
    assert monitor.saturated_samples is None and monitor.samples == 0
    assert [w.code for k in range(4) for w in monitor.update(2.0)] == [SATURATED]


def test_the_spike_check_trips_once_after_enough_samples_dilute_the_spike():
    # peak 1000 N, then 1 N: ratio sqrt(n) 1000 / sqrt(1e6 + n - 1) > 100 from n = 10102
    monitor = MisuseMonitor(RCAC, window_samples=None)
    trips = []
    for k in range(30_000):
        trips += [(k, w.code) for w in monitor.update(1000.0 if k == 0 else 1.0)]
    assert trips == [(10_101, STARTUP_SPIKE)]  # sample index n - 1
    assert monitor.saturated_samples is None  # no saturation check without saturation


def test_a_run_of_zeros_trips_nothing():
    monitor = MisuseMonitor(BOUNDED, window_samples=3)
    assert [w for _ in range(20_000) for w in monitor.update(0.0)] == []
    assert monitor.rms_u_n == 0.0 and monitor.peak_abs_u_n == 0.0


@pytest.mark.numerical
@pytest.mark.parametrize('case', ['spike', 'saturated'])
def test_the_monitor_equals_the_offline_reductions_to_the_bit_and_trips_where_they_do(case):
    if case == 'spike':
        scenario = _example(SPIKE_RUN[0]).with_duration(SPIKE_RUN[1])
    else:
        scenario = _saturating()
    result = simulate(scenario)
    analysis = analyse(result)
    window, _ = metric_window(scenario.n_samples, scenario)
    monitor = MisuseMonitor(scenario.controller, window.stop - window.start)
    trips = {}
    for k, value in enumerate(result.control_n.tolist()):
        for warning in monitor.update(value):
            trips.setdefault(warning.code, k)
    assert monitor.rms_u_n == analysis['rms_u_n']
    assert monitor.peak_abs_u_n == analysis['peak_abs_u_n']
    assert monitor.saturated_samples == analysis['saturated_samples_last_period']
    assert sorted(trips) == sorted(warning['code'] for warning in analysis['misuse'])
    # the sample it trips at: the first prefix of the run whose offline check trips
    u = result.control_n
    n = np.arange(1, u.size + 1)
    if case == 'spike':
        rms = np.sqrt(np.add.accumulate(u * u) / n)
        first = int(np.flatnonzero(np.maximum.accumulate(np.abs(u)) > 100.0 * rms)[0])
        assert trips == {STARTUP_SPIKE: first}
    else:
        flags = np.abs(u) >= misuse.at_limit_n(scenario.controller.force_limit_n)
        counts = np.convolve(flags, np.ones(window.stop - window.start, dtype=int))[: u.size]
        full = n >= window.stop - window.start
        first = int(np.flatnonzero(full & (counts > (window.stop - window.start) / 2))[0])
        assert trips == {SATURATED: first}


# ------------------------------------------------------------------------ analyse() on runs


@pytest.mark.numerical
def test_a_saturating_run_warns_naming_the_force_limit_in_both_run_modes():
    scenario = _saturating()
    full = analyse(simulate(scenario))
    assert full == analyse(simulate_metrics(scenario, chunk_s=3.3))  # the fold: to the bit
    (warning,) = full['misuse']
    assert warning['code'] == SATURATED and warning['settings'] == ['controller.force_limit_n']
    assert warning['saturated_samples'] == full['saturated_samples_last_period'] > 19_000
    assert 'the last command period' in warning['message']


@pytest.mark.numerical
def test_a_limit_the_settings_rule_set_names_its_factor():
    params = scenario_to_parameters(_example('example_5_1'))
    for key in ('saturation_enabled', 'force_limit_n'):
        params.pop(f'controller.{key}')
    params.update({'controller.auto_settings': True, 'controller.auto_force_factor': 0.2})
    scenario = scenario_from_parameters(params).with_duration(20.0)
    assert 'force_limit_n' in scenario.controller.derived
    (warning,) = analyse(simulate_metrics(scenario))['misuse']
    assert warning['code'] == SATURATED
    assert warning['settings'] == ['controller.auto_force_factor', 'controller.force_limit_n']


@pytest.mark.numerical
def test_a_step_command_takes_its_steady_window():
    scenario = _saturating()
    step = dataclasses.replace(
        scenario.command, kind='step', amplitudes_m=(), frequencies_rad_s=(), phases_rad=()
    )
    analysis = analyse(simulate(dataclasses.replace(scenario, command=step), 5.0))
    (warning,) = analysis['misuse']
    assert warning['window_samples'] == 500 and 'the last 10 % of the run' in warning['message']


@pytest.mark.numerical
def test_a_start_up_spike_warns_once_the_run_dilutes_it():
    name, duration_s = SPIKE_RUN
    scenario = _example(name)
    at_own_duration = analyse(simulate_metrics(scenario))  # 100 s: 93 x, no warning
    assert at_own_duration['misuse'] == []
    longer = analyse(simulate_metrics(scenario, duration_s))
    (warning,) = longer['misuse']
    assert warning['code'] == STARTUP_SPIKE
    assert warning['ratio'] == longer['peak_abs_u_n'] / longer['rms_u_n'] > 100.0
    assert 'controller.derivative_source' in warning['message']


@pytest.mark.numerical
@pytest.mark.parametrize('name', list_examples())
def test_no_bundled_scenario_shows_misuse(name):
    analysis = analyse(simulate_metrics(_example(name)))
    assert analysis['misuse'] == [], analysis['misuse']
    assert analysis['peak_abs_u_n'] <= 100.0 * analysis['rms_u_n']


# --------------------------------------------------------------------------- the two tools


def _warnings(err: str, program: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith(f'{program}: warning: ')]


@pytest.mark.numerical
def test_rcac_sim_prints_one_warning_line_naming_the_key(tmp_path, capsys):
    from rcac_friction_ros.cli.sim import main

    path = tmp_path / 'saturating.yaml'
    dump_scenario(_saturating(), path)
    assert main([str(path), '--metrics-only']) == 0  # a warning leaves the exit code alone
    out, err = capsys.readouterr()
    (line,) = _warnings(err, 'rcac-sim')
    assert line.startswith('rcac-sim: warning: saturated: |u| at the force limit 1 N in ')
    assert line.endswith(': raise controller.force_limit_n')
    assert 'saturated' not in out

    assert main([SPIKE_RUN[0], '--duration', str(SPIKE_RUN[1]), '--metrics-only']) == 0
    (line,) = _warnings(capsys.readouterr().err, 'rcac-sim')
    assert line.startswith('rcac-sim: warning: start-up spike: peak |u| 464.3 N is 101.8 x ')
    assert 'controller.derivative_gain_n_s_per_m' in line

    assert main(['example_5_1', '--duration', '25', '--metrics-only']) == 0
    assert _warnings(capsys.readouterr().err, 'rcac-sim') == []


@pytest.mark.numerical
def test_rcac_analyze_takes_the_force_limit_from_the_recorded_scenario(tmp_path, capsys):
    from rcac_friction_ros.cli.analyze import main
    from rcac_friction_ros.recording import write_result_to_mcap

    bag = tmp_path / 'run'
    write_result_to_mcap(simulate(_saturating()), bag)
    assert main([str(bag)]) == 0
    (line,) = _warnings(capsys.readouterr().err, 'rcac-analyze')
    assert line.startswith('rcac-analyze: warning: saturated: |u| at the force limit 1 N in ')
    assert 'controller.force_limit_n' in line
