"""Tests of the Section IV analysis (Eqs. (23)-(30)) and of the figure.

Synthetic runs are built directly as SimulationResult objects with analytic signals, so every
expected value is known in closed form; one end-to-end run checks the pipeline on the engine.
"""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import scipy.optimize

from rcac_friction_ros.cli.report import format_table
from rcac_friction_ros.core.analysis import (
    analyse,
    dominant_frequency_rad_s,
    measured_tone,
    settling_time_s,
    tone_phasor,
    whole_periods_window,
    wrap_deg,
)
from rcac_friction_ros.core.commands import CommandConfig
from rcac_friction_ros.core.config import Scenario
from rcac_friction_ros.core.controllers.rcac.config import RcacConfig
from rcac_friction_ros.core.controllers.rcac.response import (
    INTERNAL_MODEL_THRESHOLD,
    controller_denominator_abs,
    controller_response,
)
from rcac_friction_ros.core.engine import SimulationResult, simulate
from rcac_friction_ros.core.friction import friction_config
from rcac_friction_ros.core.plant import PlantConfig

pytestmark = pytest.mark.numerical

SAMPLE_S = 1.0e-3
PERIOD_S = 20.0  # Examples 5.x: r = 5 sin(pi/10 t)
OMEGA_RAD_S = 2.0 * math.pi / PERIOD_S
# Rounding only: the projection is exact for whole periods (Notes of tone_phasor). Each of the
# N = 2e4 terms carries ~1e-16 relative error and the phase argument omega t <= 15 rad ~2e-15
# absolute; their random-walk sum is ~ sqrt(N) 1e-16 ~ 1e-14 (3e-15 observed). 1e-12 leaves a
# factor of ~100 and still catches any leakage, which would be >= 1e-5 here.
ROUNDING_TOL = 1.0e-12


def make_scenario(
    command: CommandConfig, duration_s: float, order: int = 2, decimation: int = 1
) -> Scenario:
    return Scenario(
        name='synthetic',
        plant=PlantConfig(friction=(friction_config(model='dahl'),)),
        command=command,
        controller=RcacConfig(order=order, decimation=decimation),
        duration_s=duration_s,
    )


def synthetic_result(
    scenario: Scenario, command_m, control_n, output_m, final_theta=None
) -> SimulationResult:
    """A SimulationResult of one mass from given r, u, y histories (theta held constant)."""
    n = scenario.n_samples
    times_s = np.arange(n) * SAMPLE_S
    theta = np.zeros(scenario.controller.n_theta) if final_theta is None else final_theta
    theta_times_s = times_s[::10]
    positions = np.asarray(output_m, dtype=float).reshape(n, 1)
    return SimulationResult(
        scenario=scenario,
        times_s=times_s,
        command_m=np.asarray(command_m, dtype=float),
        positions_m=positions,
        velocities_mps=np.zeros((n, 1)),
        friction_n=np.zeros((n, 1)),
        control_n=np.asarray(control_n, dtype=float),
        performance_m=np.asarray(command_m, dtype=float) - positions[:, 0],
        record_times_s=theta_times_s,
        record=np.column_stack(
            [np.zeros(theta_times_s.size), np.tile(theta, (theta_times_s.size, 1))]
        ),
        final_record=np.r_[0.0, np.asarray(theta, float)],
        record_labels=scenario.controller.record_labels(),
    )


def sine(amplitude, omega_rad_s, phase_rad, times_s):
    return amplitude * np.sin(omega_rad_s * times_s + phase_rad)


def angle_error_rad(a_rad: float, b_rad: float) -> float:
    return abs(math.remainder(a_rad - b_rad, 2.0 * math.pi))


# --- tone phasor and dominant frequency ------------------------------------------------------


def test_tone_phasor_recovers_amplitude_and_phase_over_whole_periods():
    rng = np.random.default_rng(20240501)
    times_s = (25_000 + np.arange(20_000)) * SAMPLE_S  # the last period of a 45 s run
    for _ in range(20):
        amplitude = rng.uniform(0.5, 5.0)
        phase_rad = rng.uniform(-math.pi, math.pi)
        harmonic = int(rng.integers(1, 5))
        omega = harmonic * OMEGA_RAD_S
        # an offset and another whole-period tone must not leak into the phasor
        signal = (
            sine(amplitude, omega, phase_rad, times_s)
            + 0.3
            + 1.5 * np.cos(7 * OMEGA_RAD_S * times_s)
        )
        phasor = tone_phasor(signal, times_s, omega)
        assert abs(abs(phasor) - amplitude) <= ROUNDING_TOL * amplitude
        # Re{X e^{j w t}} = A sin(w t + p) means angle(X) = p - 90 deg
        assert angle_error_rad(np.angle(phasor), phase_rad - math.pi / 2) <= ROUNDING_TOL


def test_tone_phasor_leaks_over_a_partial_period():
    times_s = np.arange(15_000) * SAMPLE_S  # 3/4 of a period: not exact, by design
    phasor = tone_phasor(np.sin(OMEGA_RAD_S * times_s), times_s, OMEGA_RAD_S)
    assert abs(abs(phasor) - 1.0) > 1e-3


def test_whole_periods_window_takes_the_last_periods():
    assert whole_periods_window(45_000, SAMPLE_S, PERIOD_S) == slice(25_000, 45_000)
    assert whole_periods_window(45_000, SAMPLE_S, PERIOD_S, n_periods=None) == slice(5_000, 45_000)
    assert whole_periods_window(19_999, SAMPLE_S, PERIOD_S) is None


def test_dominant_frequency_is_the_largest_tone_on_its_bin():
    times_s = np.arange(50_000) * SAMPLE_S  # 2.5 periods; period_s trims to the last 2
    signal = 4.0 + 0.8 * np.sin(OMEGA_RAD_S * times_s) + 2.0 * np.sin(3 * OMEGA_RAD_S * times_s)
    found = dominant_frequency_rad_s(signal, SAMPLE_S, period_s=PERIOD_S)
    # whole periods put the tone exactly on bin 6 of 40000: 2 pi 6 / 40 s, to rounding
    assert found == pytest.approx(3 * OMEGA_RAD_S, rel=1e-12)
    with pytest.raises(ValueError, match='shorter than one period'):
        dominant_frequency_rad_s(signal[:1000], SAMPLE_S, period_s=PERIOD_S)


# --- G_ur, G_uy, Eqs. (23)-(30) --------------------------------------------------------------


def test_gain_and_phase_of_a_known_linear_relation():
    times_s = np.arange(20_000) * SAMPLE_S
    phase_ur_rad, phase_uy_rad = math.radians(37.0), math.radians(-52.0)
    command = sine(5.0, OMEGA_RAD_S, 0.0, times_s)
    control = sine(5.0 * 1.3, OMEGA_RAD_S, phase_ur_rad, times_s)  # u = 1.3 r, 37 deg ahead
    output = sine(5.0 * 0.5, OMEGA_RAD_S, math.radians(-15.0), times_s)
    tone = measured_tone(times_s, command, control, output, OMEGA_RAD_S)
    # y = 0.5 r delayed by 15 deg: G_ur G_uy = 0.5 e^{-j 15 deg}, so G_uy = 0.5/1.3 at -52 deg
    assert tone['gain_ur'] == pytest.approx(1.3, rel=ROUNDING_TOL)
    assert tone['phase_ur_deg'] == pytest.approx(37.0, abs=1e-10)
    assert tone['gain_uy'] == pytest.approx(0.5 / 1.3, rel=ROUNDING_TOL)
    assert tone['phase_uy_deg'] == pytest.approx(math.degrees(phase_uy_rad), abs=1e-10)
    assert tone['phase_sum_deg'] == pytest.approx(-15.0, abs=1e-10)
    assert tone['gain_product'] == pytest.approx(0.5, rel=ROUNDING_TOL)
    # |Z/R| = |1 - 0.5 e^{-j 15 deg}|, Eq. (28)
    expected_error = abs(1.0 - 0.5 * np.exp(-1j * math.radians(15.0)))
    assert tone['error_gain'] == pytest.approx(expected_error, rel=ROUNDING_TOL)


def test_perfect_tracking_satisfies_eqs_29_and_30():
    scenario = make_scenario(CommandConfig(), duration_s=45.0)
    times_s = np.arange(scenario.n_samples) * SAMPLE_S
    command = CommandConfig().evaluate(times_s)
    control = sine(7.0, OMEGA_RAD_S, math.radians(25.0), times_s) + 0.2
    analysis = analyse(synthetic_result(scenario, command, control, command))
    (tone,) = analysis['tones']
    assert tone['phase_ur_deg'] == pytest.approx(25.0, abs=1e-10)
    assert tone['phase_uy_deg'] == pytest.approx(-25.0, abs=1e-10)
    assert tone['phase_sum_deg'] == pytest.approx(0.0, abs=1e-10)
    assert tone['gain_product'] == pytest.approx(1.0, rel=ROUNDING_TOL)
    assert analysis['rms_z_over_amplitude_last_period'] == 0.0
    assert analysis['t_1pct_s'] == 0.0
    assert analysis['dominant_frequency_rad_s'] == pytest.approx(OMEGA_RAD_S, rel=1e-12)
    assert analysis['rms_u_last_period_n'] == pytest.approx(
        math.sqrt(7.0**2 / 2 + 0.2**2), rel=1e-12
    )


def test_phase_sum_wraps_to_half_open_interval():
    assert wrap_deg(180.0) == 180.0
    assert wrap_deg(-180.0) == 180.0
    assert wrap_deg(190.0) == pytest.approx(-170.0)
    assert wrap_deg(-350.0) == pytest.approx(10.0)


# --- settling times --------------------------------------------------------------------------


def test_settling_time_of_a_monotonic_decay_is_the_bound_crossing():
    times_s = np.arange(20_000) * SAMPLE_S
    tau_s, amplitude = 1.7, 5.0
    error = amplitude * np.exp(-times_s / tau_s)
    for fraction in (0.05, 0.01):
        crossing_s = tau_s * math.log(1.0 / fraction)  # A e^{-t/tau} = fraction A
        settled_s = settling_time_s(times_s, error, fraction * amplitude)
        # the first sample at or after the crossing: within one sample period, never before
        assert crossing_s < settled_s <= crossing_s + SAMPLE_S + 1e-12


def test_settling_time_of_a_decaying_oscillation_matches_the_last_crossing():
    times_s = np.arange(30_000) * SAMPLE_S
    amplitude, tau_s, omega = 5.0, 2.0, 7.0
    error = amplitude * np.exp(-times_s / tau_s) * np.sin(omega * times_s)
    band = 0.01 * amplitude

    def envelope_excess(t):
        return amplitude * math.exp(-t / tau_s) * abs(math.sin(omega * t)) - band

    # lobe n of |sin| spans [n pi, (n+1) pi]/omega and peaks at (n pi + atan(omega tau))/omega
    def lobe_peak_s(n):
        return (n * math.pi + math.atan(omega * tau_s)) / omega

    last_lobe = max(n for n in range(200) if envelope_excess(lobe_peak_s(n)) > 0.0)
    assert envelope_excess(lobe_peak_s(last_lobe + 1)) < 0.0
    crossing_s = scipy.optimize.brentq(
        envelope_excess, lobe_peak_s(last_lobe), (last_lobe + 1) * math.pi / omega, xtol=1e-14
    )
    settled_s = settling_time_s(times_s, error, band)
    assert crossing_s < settled_s <= crossing_s + SAMPLE_S + 1e-12


def test_settling_time_is_none_when_never_settling():
    times_s = np.arange(20_000) * SAMPLE_S
    persistent = 5.0 * np.sin(10 * OMEGA_RAD_S * times_s)  # period 2 s, ends at a zero
    band = 0.05 * 5.0
    # without a hold the last ~16 samples near the zero crossing look settled
    assert settling_time_s(times_s, persistent, band) == pytest.approx(19.985)
    assert settling_time_s(times_s, persistent, band, min_hold_s=2.0) is None
    growing = 1e-3 * np.exp(times_s)
    assert settling_time_s(times_s, growing, 0.01) is None
    assert settling_time_s(times_s, np.zeros_like(times_s), 0.01, min_hold_s=2.0) == 0.0
    assert settling_time_s(times_s[:0], times_s[:0], 0.01) is None


def test_analyse_requires_settling_for_one_command_period():
    scenario = make_scenario(CommandConfig(), duration_s=45.0)
    times_s = np.arange(scenario.n_samples) * SAMPLE_S
    command = CommandConfig().evaluate(times_s)
    # error 0.1 A for t < 30 s, then 0: settled at 30 s, but for only 15 s < T = 20 s
    late = command - np.where(times_s < 30.0, 0.5, 0.0)
    analysis = analyse(synthetic_result(scenario, command, command, late))
    assert analysis['settling_hold_s'] == PERIOD_S
    assert analysis['t_5pct_s'] is None
    early = command - np.where(times_s < 12.0, 0.5, 0.0)
    assert analyse(synthetic_result(scenario, command, command, early))['t_5pct_s'] == 12.0


# --- controller frequency response -----------------------------------------------------------


def test_controller_denominator_vanishes_for_a_pole_at_the_tone():
    rng = np.random.default_rng(7)
    order = 20
    w_rad = OMEGA_RAD_S * SAMPLE_S
    theta = rng.normal(size=3 * order)  # N and Q do not enter 1 - M
    theta[:order] = 0.0
    theta[0], theta[1] = 2.0 * math.cos(w_rad), -1.0  # z^2 - 2 cos W z + 1 = (z - e^{jW})(...)
    # |1 - 2 cos W e^{-jW} + e^{-2jW}| = 0 exactly; a few rounding errors of O(1) terms remain
    assert controller_denominator_abs(theta, w_rad) < 1e-13
    response = controller_response(theta, w_rad)
    assert response['internal_model'] is True
    # simple roots e^{+-jW}, 2 sin W ~ 6e-4 apart: np.roots is accurate to ~eps / 6e-4
    assert response['controller_nearest_pole_distance'] < 1e-10


def test_controller_response_of_zero_and_of_a_pure_delay():
    order, w_rad = 5, 0.3
    zero = controller_response(np.zeros(3 * order), w_rad)
    assert zero['controller_denominator_abs'] == 1.0
    assert zero['internal_model'] is False
    assert zero['controller_gain_uz'] == 0.0
    assert zero['controller_nearest_pole_distance'] == pytest.approx(1.0)
    # u(k) = 800 z(k-1): U/Z = 800 e^{-jW}
    theta = np.zeros(3 * order)
    theta[order] = 800.0
    delay = controller_response(theta, w_rad)
    assert delay['controller_gain_uz'] == pytest.approx(800.0, rel=1e-14)
    assert delay['controller_phase_uz_deg'] == pytest.approx(-math.degrees(w_rad), abs=1e-12)
    assert INTERNAL_MODEL_THRESHOLD < 1.0


@pytest.mark.parametrize('decimation', [1, 2])
def test_controller_residual_is_zero_when_u_obeys_the_final_theta(decimation):
    # u(k) = 800 z(k - 1 controller step) at every controller instant: Eq. (19), exactly
    scenario = make_scenario(CommandConfig(), duration_s=25.0, order=3, decimation=decimation)
    times_s = np.arange(scenario.n_samples) * SAMPLE_S
    command = CommandConfig().evaluate(times_s)
    output = sine(4.0, OMEGA_RAD_S, -0.2, times_s)
    error = command - output
    delay_s = decimation * SAMPLE_S
    error_delayed = CommandConfig().evaluate(times_s - delay_s) - sine(
        4.0, OMEGA_RAD_S, -0.2, times_s - delay_s
    )
    theta = np.zeros(9)
    theta[3] = 800.0
    result = synthetic_result(scenario, command, 800.0 * error_delayed, output, theta)
    (tone,) = analyse(result)['tones']
    assert tone['controller_residual'] < 1e-12
    wrong = synthetic_result(scenario, command, 800.0 * error, output, theta)
    assert analyse(wrong)['tones'][0]['controller_residual'] > 1e-4


# --- degenerate runs -------------------------------------------------------------------------


def test_run_shorter_than_one_period_gives_none_metrics():
    scenario = make_scenario(CommandConfig(), duration_s=5.0)
    times_s = np.arange(scenario.n_samples) * SAMPLE_S
    command = CommandConfig().evaluate(times_s)
    analysis = analyse(synthetic_result(scenario, command, command, 0.9 * command))
    json.dumps(analysis, allow_nan=False)
    for key in (
        'rms_z_over_amplitude_last_period',
        'rms_u_last_period_n',
        'dominant_frequency_rad_s',
        'metric_window_s',
    ):
        assert analysis[key] is None
    (tone,) = analysis['tones']
    assert tone['phase_sum_deg'] is None
    assert tone['controller_denominator_abs'] == 1.0  # still known from theta
    assert analysis['peak_abs_u_after_1s_n'] == pytest.approx(np.max(np.abs(command[1000:])))
    assert 'RMS z' in format_table(analysis)


def test_step_command_uses_the_last_tenth_and_has_no_tones():
    command_config = CommandConfig(kind='step', step_height_m=2.0, step_time_s=1.0)
    scenario = make_scenario(command_config, duration_s=10.0)
    times_s = np.arange(scenario.n_samples) * SAMPLE_S
    command = command_config.evaluate(times_s)
    output = command - np.where(times_s < 9.0, 0.5, 0.03)  # z = 0.03 m over the last 1 s
    analysis = analyse(synthetic_result(scenario, command, np.ones_like(times_s), output))
    json.dumps(analysis, allow_nan=False)
    assert analysis['tones'] == []
    assert analysis['period_s'] is None
    assert analysis['metric_window_s'] == pytest.approx(1.0)
    assert analysis['rms_z_over_amplitude_last_period'] == pytest.approx(0.015, rel=1e-12)
    assert analysis['t_1pct_s'] is None and analysis['t_5pct_s'] == pytest.approx(9.0)


# --- end to end ------------------------------------------------------------------------------


def test_simulated_run_is_analysed_and_plotted(tmp_path):
    from rcac_friction_ros.plotting import plot_result

    scenario = Scenario(
        name='Example 5.1 (Dahl), R_u = 400',
        plant=PlantConfig(
            masses_kg=(1.0,),
            spring_stiffness_n_per_m=1.0,
            damping_n_s_per_m=2.0,
            friction=(friction_config(model='dahl'),),
        ),
        command=CommandConfig(),
        controller=RcacConfig(order=20, alpha=0.1, control_weight=400.0),
        duration_s=45.0,
    )
    result = simulate(scenario)
    analysis = analyse(result)
    text = json.dumps(analysis, allow_nan=False)
    assert json.loads(text) == analysis
    assert analysis['stopped_early'] == '' and analysis['held_samples'] == 0
    scalars = (
        'rms_z_over_amplitude_last_period',
        't_5pct_s',
        't_1pct_s',
        'peak_abs_u_n',
        'peak_abs_u_after_1s_n',
        'rms_u_last_period_n',
        'dominant_frequency_rad_s',
    )
    assert all(math.isfinite(analysis[key]) for key in scalars)
    (tone,) = analysis['tones']
    assert all(
        math.isfinite(tone[key])
        for key in (
            'phase_ur_deg',
            'phase_uy_deg',
            'phase_sum_deg',
            'gain_product',
            'controller_denominator_abs',
            'controller_gain_uz',
            'controller_phase_uz_deg',
        )
    )
    assert isinstance(tone['internal_model'], bool)
    # Y/R = 1 - Z/R with e = |Z/R|: ||Y/R| - 1| <= e and |angle(Y/R)| <= asin(e) (e < 1), so
    # Eqs. (29)-(30) are met to within the measured error; the run converges (NOTES: 1e-4 ..)
    error_gain = tone['error_gain']
    assert error_gain < 1e-2
    assert abs(tone['gain_product'] - 1.0) <= error_gain * (1 + 1e-9)
    assert abs(math.radians(tone['phase_sum_deg'])) <= math.asin(error_gain) * (1 + 1e-9)
    assert analysis['dominant_frequency_rad_s'] == pytest.approx(OMEGA_RAD_S, rel=1e-12)

    path = plot_result(result, analysis, tmp_path / 'example_5_1.png')
    data = path.read_bytes()
    assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 50_000
    table = format_table(analysis)
    assert 'Measured at each tone' in table and 'Final-theta controller' in table


def test_importing_plotting_does_not_import_matplotlib():
    code = (
        'import sys, rcac_friction_ros.plotting, rcac_friction_ros.core.analysis; '
        "assert 'matplotlib' not in sys.modules"
    )
    subprocess.run([sys.executable, '-c', code], check=True)
