"""Reproduction of every paper example: the targets of docs/reproduction.md, asserted.

Targets (docs/reproduction.md): 1-DOF, RMS z over the last period <= 1e-3 of the amplitude,
|phase_sum| <= 0.05 deg, |gain_product - 1| <= 1e-3; 2-DOF, RMS z <= 1e-2 of the amplitude and
peak |u| <= 1000 N after the first second, here over the whole run, with M1 within 20 m
(the steady motion itself needs about 9.5 m in 6.1 and 5.9 m in 6.2). Each run uses its
scenario's own duration (five command periods for 5.x, six for 6.x), long enough for the metrics
of the last period.
"""

import dataclasses

import numpy as np
import pytest

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

pytestmark = pytest.mark.numerical

ONE_DOF = ['example_5_1', 'example_5_2', 'example_5_3', 'example_5_4_dahl', 'example_5_4_lugre']
TWO_DOF = ['example_6_1', 'example_6_2']


def _analysed(name):
    result = simulate(load_scenario(resolve_scenario(name)))
    assert result.stopped_early == ''
    return result, analyse(result)


@pytest.mark.parametrize('name', ONE_DOF)
def test_one_dof_example_meets_the_tracking_and_phase_targets(name):
    _, metrics = _analysed(name)
    assert metrics['rms_z_over_amplitude_last_period'] <= 1e-3
    (tone,) = metrics['tones']
    assert abs(tone['phase_sum_deg']) <= 0.05
    assert abs(tone['gain_product'] - 1.0) <= 1e-3
    assert metrics['t_1pct_s'] is not None and metrics['t_1pct_s'] < 5.0


@pytest.mark.parametrize('name', TWO_DOF)
def test_two_dof_example_meets_the_tracking_and_force_targets(name):
    result, metrics = _analysed(name)
    assert metrics['rms_z_over_amplitude_last_period'] <= 1e-2
    assert metrics['peak_abs_u_n'] <= 1000.0
    assert np.max(np.abs(result.positions_m[:, 0])) <= 20.0
    assert len(metrics['tones']) == 2


@pytest.mark.parametrize('name', ONE_DOF)
def test_the_update_as_printed_is_unstable(name):
    # Finding (docs/reproduction.md): Eqs. (20)-(22) with the paper's alpha and no control
    # weight drive |z| beyond ten times the command amplitude within 20 ms in every 1-DOF example.
    scenario = load_scenario(resolve_scenario(name))
    printed = dataclasses.replace(scenario.controller, control_weight=0.0)
    result = simulate(dataclasses.replace(scenario, controller=printed), duration_s=0.05)
    amplitude = scenario.command.amplitude_m
    beyond = np.flatnonzero(np.abs(result.performance_m) > 10.0 * amplitude)
    assert beyond.size and result.times_s[beyond[0]] <= 0.02


@pytest.mark.parametrize('name', TWO_DOF)
def test_two_dof_fir_filter_tracks_closer_but_with_a_violent_start(name):
    # Finding (docs/reproduction.md, "2-DOF"): without the filter pole (a FIR G_f, the RCAC
    # default) the controller tracks ten times closer but its start-up transient exceeds 1e6 N.
    scenario = load_scenario(resolve_scenario(name))
    fir = dataclasses.replace(
        scenario.controller,
        form='paper',
        alpha=10.0,
        control_weight=1e-5,
        filter_pole_rad_s=0.0,
        decimation=12,
    )
    result = simulate(dataclasses.replace(scenario, controller=fir))
    metrics = analyse(result)
    assert metrics['rms_z_over_amplitude_last_period'] <= 1e-3
    assert metrics['peak_abs_u_after_1s_n'] <= 1000.0
    assert metrics['peak_abs_u_n'] > 1e6


def test_converged_one_dof_controller_is_no_internal_model():
    # Finding (docs/reproduction.md): the tracking holds (Eqs. (29)-(30)) but the controller's
    # denominator 1 - M(e^{jW}) is far from zero at the command tone: no internal model of the
    # command.
    _, metrics = _analysed('example_5_1')
    (tone,) = metrics['tones']
    assert tone['controller_denominator_abs'] > 0.5
    assert tone['internal_model'] is False
