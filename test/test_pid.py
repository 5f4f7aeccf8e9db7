"""PID baseline: each term against its equation, anti-windup, safety, and a closed loop."""

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

from rcac_friction_ros.core.controllers.pid import (
    RECORD_LABELS,
    RECORD_SIZE,
    TYPE,
    PidConfig,
    PidController,
    PidNumericalError,
    build,
    pid_step,
)
from rcac_friction_ros.core.plant import PlantConfig
from rcac_friction_ros.core.spec import ConfigError

pytestmark = pytest.mark.numerical

# A dyadic control period: K_i h_c e and k h_c are then exact binary fractions, so sums of
# them are exact and the tests below can compare with ==.
H_DYADIC_S = 2.0**-10


def _record(controller):
    return dict(zip(RECORD_LABELS, controller.record(), strict=True))


def _run(controller, errors, references=None):
    """Outputs u(k) and records for e(k) (and r(k), default 0)."""
    references = np.zeros(len(errors)) if references is None else references
    controls, records = [], []
    for e, r in zip(errors, references, strict=True):
        controls.append(controller.step(e, 0.0, r))
        records.append(controller.record())
    return np.array(controls), np.array(records)


def _state(controller):
    """Copies of every array the kernel writes."""
    arrays = controller.kernel_arrays
    return {name: getattr(arrays, name).copy() for name in arrays._fields[1:]}


def test_proportional_only_then_feedforward_adds_kff_r():
    # No integral, no derivative: u = K_p z, then u = K_p z + K_ff r; the kernel adds the
    # exact zeros of the other terms, so the sums agree to the bit.
    rng = np.random.default_rng(3)
    errors, references = rng.normal(size=50), rng.normal(size=50)
    proportional = PidController(PidConfig(proportional_gain_n_per_m=3.7), 0.001)
    controls, _ = _run(proportional, errors, references)
    np.testing.assert_array_equal(controls, 3.7 * errors)
    config = PidConfig(proportional_gain_n_per_m=3.7, feedforward_gain_n_per_m=1.3)
    controls, records = _run(PidController(config, 0.001), errors, references)
    np.testing.assert_array_equal(controls, 3.7 * errors + 1.3 * references)
    np.testing.assert_array_equal(
        records[:, RECORD_LABELS.index('feedforward_n')], 1.3 * references
    )


def test_integral_grows_by_ki_e_hc_per_step_and_stops_at_its_clamps():
    # K_i h_c e = 8 * 2^-10 * 0.5 = 2^-8 exactly. u(k) uses the errors e(0..k-1), so
    # u(k) = k 2^-8 until i_max = 0.25 = 64 * 2^-8; then e = -0.5 runs it down to i_min.
    increment = 8.0 * H_DYADIC_S * 0.5
    config = PidConfig(integral_gain_n_per_m_s=8.0, integral_max_n=0.25, integral_min_n=-0.125)
    controller = PidController(config, H_DYADIC_S)
    controls, records = _run(controller, np.full(100, 0.5))
    k = np.arange(100)
    np.testing.assert_array_equal(controls, np.minimum(k * increment, 0.25))
    np.testing.assert_array_equal(records[:, RECORD_LABELS.index('i_term_n')], controls)
    np.testing.assert_array_equal(
        records[:, RECORD_LABELS.index('integral_n')], np.minimum((k + 1) * increment, 0.25)
    )
    controls, _ = _run(controller, np.full(200, -0.5))
    later = np.arange(200)
    np.testing.assert_array_equal(controls, np.maximum(0.25 - later * increment, -0.125))


@pytest.mark.parametrize(
    'antiwindup, integral_max_n',
    [('none', 100.0), ('none', 0.75), ('conditional_integration', 100.0)],
)
def test_windup_time_after_the_error_changes_sign(antiwindup, integral_max_n):
    # PI with |u| <= L = 1.1 N: e = 2 m for N1 = 1000 samples, then e = -0.5 m.
    # Increments d1 = K_i h_c 2 = 2^-6, d2 = K_i h_c 0.5 = 2^-8 N per sample.
    # At the switch the integral is I_end:
    #   none: min(N1 d1, i_max) (15.625 N unless clamped at 0.75 N);
    #   conditional: frozen at the first n d1 with K_p 2 + n d1 > L, n = floor((L - 0.5)/d1)
    #   + 1 = 39 (u saturated and e > 0 from then on), capped by i_max.
    # After the switch u(N1 + m) = -K_p 0.5 + I_end - m d2 stays at L while it exceeds L:
    # for ceil((I_end - K_p 0.5 - L) / d2) samples (3686.4 -> 3687, 3.6 s of windup, for
    # 'none' unclamped; none for the others). The quotients are far from integers, so the
    # count does not hinge on rounding.
    k_p, k_i, limit, n_first = 0.25, 8.0, 1.1, 1000
    d1, d2 = k_i * H_DYADIC_S * 2.0, k_i * H_DYADIC_S * 0.5
    config = PidConfig(
        proportional_gain_n_per_m=k_p,
        integral_gain_n_per_m_s=k_i,
        integral_max_n=integral_max_n,
        antiwindup=antiwindup,
        saturation_enabled=True,
        force_limit_n=limit,
    )
    controller = PidController(config, H_DYADIC_S)
    _run(controller, np.full(n_first, 2.0))
    if antiwindup == 'none':
        integral_end = min(n_first * d1, integral_max_n)
    else:
        integral_end = min((math.floor((limit - k_p * 2.0) / d1) + 1) * d1, integral_max_n)
    assert _record(controller)['integral_n'] == integral_end
    controls, _ = _run(controller, np.full(5000, -0.5))
    expected_saturated = max(0, math.ceil((integral_end - k_p * 0.5 - limit) / d2))
    saturated = int(np.argmax(controls < limit))
    assert saturated == expected_saturated
    if antiwindup == 'none' and integral_max_n == 100.0:
        assert saturated == 3687
    else:  # left saturation at the first sample after the sign change
        assert controls[0] == pytest.approx(-k_p * 0.5 + integral_end, abs=1e-15)


def test_filtered_rate_on_a_ramp_is_the_continuous_filter_response():
    # e(k) = A k h_c with A = 0.5 m/s (exact: k 2^-11). The ramp-invariant filter must give
    # d_f(k) = A (1 - a_f^k), a_f = exp(-h_c/T_f): the continuous response A (1 - exp(-t/T_f))
    # at t = k h_c. a_f^k differs from exp(-t/T_f) by <= k eps relative (one rounding of a_f
    # raised to k, k <= 2048: 2.3e-13) and the recursion adds <= 2 eps A / (1 - a_f) (~2e-15),
    # hence atol 1e-12. After 2048 samples (~100 T_f) d_f has converged to A.
    slope_mps, filter_time_s = 0.5, 0.02
    config = PidConfig(derivative_gain_n_s_per_m=1.0, derivative_filter_time_s=filter_time_s)
    k = np.arange(2048)
    _, records = _run(PidController(config, H_DYADIC_S), slope_mps * k * H_DYADIC_S)
    rate = records[:, RECORD_LABELS.index('filtered_error_rate_mps')]
    expected = slope_mps * (1.0 - np.exp(-k * H_DYADIC_S / filter_time_s))
    np.testing.assert_allclose(rate, expected, rtol=0.0, atol=1e-12)
    assert rate[-1] == pytest.approx(slope_mps, abs=1e-15)
    np.testing.assert_array_equal(records[:, RECORD_LABELS.index('d_term_n')], rate)


def test_zero_filter_time_gives_the_raw_backward_difference():
    # T_f = 0: d(k) = K_d (e(k) - e(k-1)) / h_c to the bit, and 0 at the first sample after
    # reset (no previous sample: no derivative kick).
    rng = np.random.default_rng(11)
    errors = rng.normal(size=200)
    config = PidConfig(derivative_gain_n_s_per_m=1.5)
    controls, records = _run(PidController(config, 0.001), errors)
    expected = np.r_[0.0, 1.5 * ((errors[1:] - errors[:-1]) / 0.001)]
    np.testing.assert_array_equal(controls, expected)
    np.testing.assert_array_equal(records[:, RECORD_LABELS.index('d_term_n')], expected)


@pytest.mark.parametrize('source, kick', [('error', 1.0 / 0.001), ('measurement', 0.0)])
def test_derivative_on_measurement_has_no_kick_on_a_command_step(source, kick):
    # y = 0.2 m + 0.3 m/s t, r steps 0 -> 1 m at k = 5 (h_c = 1 ms, T_f = 0): the rate is
    # -0.3 m/s from k = 1 on, on the error with a jump of 1 m / h_c at the step, on the
    # measurement -y without. Rounding of the differences of O(1) values over h_c: ~1e-13.
    h_c = 0.001
    positions = 0.2 + 0.3 * np.arange(10) * h_c
    references = np.r_[np.zeros(5), np.ones(5)]
    config = PidConfig(derivative_gain_n_s_per_m=1.0, derivative_source=source)
    controls, _ = _run(PidController(config, h_c), references - positions, references)
    expected = np.r_[0.0, np.full(9, -0.3)]
    expected[5] += kick
    np.testing.assert_allclose(controls, expected, rtol=0.0, atol=1e-9)


def test_output_limit():
    # |u| <= L with saturation, u = clip(K_p z); without it u = K_p z however large.
    errors = np.array([-1.0, -0.2, 0.0, 0.1, 0.5, 1e3])
    config = PidConfig(proportional_gain_n_per_m=10.0, saturation_enabled=True, force_limit_n=2.0)
    controls, records = _run(PidController(config, 0.001), errors)
    np.testing.assert_array_equal(controls, np.clip(10.0 * errors, -2.0, 2.0))
    np.testing.assert_array_equal(
        records[:, RECORD_LABELS.index('unsaturated_control_n')], 10.0 * errors
    )
    np.testing.assert_array_equal(records[:, RECORD_LABELS.index('control_n')], controls)
    free, _ = _run(PidController(PidConfig(proportional_gain_n_per_m=10.0), 0.001), errors)
    np.testing.assert_array_equal(free, 10.0 * errors)


def _pid_config(**overrides):
    gains = dict(
        proportional_gain_n_per_m=4.0,
        integral_gain_n_per_m_s=2.0,
        derivative_gain_n_s_per_m=0.5,
        derivative_filter_time_s=0.01,
        feedforward_gain_n_per_m=1.0,
        saturation_enabled=True,
        force_limit_n=50.0,
    )
    return PidConfig(**{**gains, **overrides})


@pytest.mark.parametrize(
    'performance_m, reference_m, status',
    [(math.nan, 0.1, 1), (0.1, math.inf, 1), (-math.inf, 0.1, 1), (1e308, 0.1, 3)],
)
def test_nonfinite_input_or_output_holds_the_last_output_and_state(
    performance_m, reference_m, status
):
    # Status 1 (input) or 3 (overflow of K_p z), the last output back, every state array as
    # before; the run then goes on exactly as a twin that never saw the sample.
    rng = np.random.default_rng(5)
    errors, references = rng.normal(size=30), rng.normal(size=30)
    held = PidController(_pid_config(on_nonfinite='hold'), 0.001)
    twin = PidController(_pid_config(on_nonfinite='hold'), 0.001)
    last, _ = _run(held, errors[:20], references[:20])
    _run(twin, errors[:20], references[:20])
    before = _state(held)
    assert pid_step(held.kernel_arrays, performance_m, 0.0, reference_m) == (last[-1], status)
    assert held.step(performance_m, 0.0, reference_m) == last[-1]
    assert held.held_samples == 1
    for name, value in _state(held).items():
        np.testing.assert_array_equal(value, before[name], err_msg=name)
    np.testing.assert_array_equal(
        _run(held, errors[20:], references[20:])[0], _run(twin, errors[20:], references[20:])[0]
    )

    strict = PidController(_pid_config(), 0.001)
    _run(strict, errors[:20], references[:20])
    before = _state(strict)
    with pytest.raises(PidNumericalError, match='non-finite'):
        strict.step(performance_m, 0.0, reference_m)
    for name, value in _state(strict).items():
        np.testing.assert_array_equal(value, before[name], err_msg=name)


def test_nonfinite_exogenous_is_ignored():
    # PID does not use w: a NaN there changes nothing.
    with_nan = PidController(_pid_config(), 0.001)
    plain = PidController(_pid_config(), 0.001)
    assert with_nan.step(0.3, math.nan, 0.2) == plain.step(0.3, 0.0, 0.2)


def test_reset_restores_the_initial_state_in_place():
    rng = np.random.default_rng(9)
    errors, references = rng.normal(size=40), rng.normal(size=40)
    used = PidController(_pid_config(), 0.001)
    arrays = used.kernel_arrays
    first, _ = _run(used, errors, references)
    assert any(np.any(value != 0) for value in _state(used).values())
    used.reset()
    fresh = PidController(_pid_config(), 0.001)
    assert used.kernel_arrays is arrays  # shared arrays stay valid for the engine
    for name, value in _state(used).items():
        np.testing.assert_array_equal(value, _state(fresh)[name], err_msg=name)
    np.testing.assert_array_equal(_run(used, errors, references)[0], first)


def test_kernel_arrays_are_shared_and_the_kernel_matches_step():
    # The kernel stepping the controller's arrays is what step() does, to the bit.
    rng = np.random.default_rng(13)
    errors, references = rng.normal(size=30), rng.normal(size=30)
    by_kernel = PidController(_pid_config(), 0.001)
    by_step = PidController(_pid_config(), 0.001)
    for e, r in zip(errors, references, strict=True):
        control, status = pid_step(by_kernel.kernel_arrays, e, 0.0, r)
        assert status == 0
        assert control == by_step.step(e, 0.0, r)
        np.testing.assert_array_equal(by_kernel.record(), by_step.record())
    assert by_kernel.record().shape == (RECORD_SIZE,)


def test_adaptation_is_a_noop():
    controller = PidController(_pid_config(), 0.001)
    controller.step(0.2, 0.0, 0.1)
    before = _state(controller)
    assert controller.adaptation_enabled is False
    message = controller.set_adaptation(True)
    assert 'PID does not adapt' in message
    assert controller.adaptation_enabled is False
    for name, value in _state(controller).items():
        np.testing.assert_array_equal(value, before[name], err_msg=name)


def _zoh(mass_kg, stiffness_n_per_m, damping_n_s_per_m, h_s):
    """Exact zero-order-hold (A, B) of M q'' + C q' + K q = u, state [q, q']."""
    a_c = np.array([[0.0, 1.0], [-stiffness_n_per_m / mass_kg, -damping_n_s_per_m / mass_kg]])
    b_c = np.array([[0.0], [1.0 / mass_kg]])
    block = np.zeros((3, 3))
    block[:2, :2], block[:2, 2:] = a_c, b_c
    phi = scipy.linalg.expm(block * h_s)
    return phi[:2, :2], phi[:2, 2:]


def test_closed_loop_tracking_within_the_sensitivity_bound():
    # Plant M = 1 kg, K = 1 N/m, C = 2 N s/m at h = 1 ms (exact ZOH), r = 5 sin(0.314 t).
    # Tuning rule: pole placement on the continuous loop, M s^3 + (C + K_d) s^2 + (K + K_p) s
    # + K_i = M (s + w_c)^3 with w_c = 10 rad/s: K_d = 3 M w_c - C, K_p = 3 M w_c^2 - K,
    # K_i = M w_c^3; T_f = 5 ms (filter 20 w_c above the loop), K_ff = K (static stiffness).
    # The sampled loop is exactly LTI: G(z) = ZOH plant, C(z) = K_p + K_i h/(z - 1)
    # + K_d (1 - a_f)(z - 1)/(h (z - a_f)), and e = S (1 - K_ff G) r with S = 1/(1 + G C).
    # Once the transient has decayed (|closed-loop poles|^15000 < 1e-30) e is the sinusoid
    # of amplitude 5 |S (1 - K_ff G)|(e^{j w h}): that peak bounds the RMS over any window,
    # and the window's RMS of that sinusoid predicts it (rtol 1e-6: far above the transient
    # and rounding, far below any change of the controller's arithmetic).
    mass, stiffness, damping, h = 1.0, 1.0, 2.0, 0.001
    amplitude_m, omega_rad_s, duration_s = 5.0, 0.314, 20.0
    w_c = 10.0
    k_d, k_p, k_i = 3 * mass * w_c - damping, 3 * mass * w_c**2 - stiffness, mass * w_c**3
    filter_time_s, k_ff = 0.005, stiffness
    config = PidConfig(
        proportional_gain_n_per_m=k_p,
        integral_gain_n_per_m_s=k_i,
        derivative_gain_n_s_per_m=k_d,
        derivative_filter_time_s=filter_time_s,
        feedforward_gain_n_per_m=k_ff,
    )
    controller = PidController(config, h)
    a_d, b_d = _zoh(mass, stiffness, damping, h)

    n = int(round(duration_s / h))
    times_s = np.arange(n) * h
    references = amplitude_m * np.sin(omega_rad_s * times_s)
    errors = np.empty(n)
    state = np.zeros(2)
    for k in range(n):
        errors[k] = references[k] - state[0]
        force = controller.step(errors[k], 0.0, references[k])
        state = a_d @ state + b_d[:, 0] * force

    num_g, den_g = scipy.signal.ss2tf(a_d, b_d, np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    num_g, den_g = np.trim_zeros(num_g[0], 'f'), den_g
    pole = math.exp(-h / filter_time_s)
    den_c = np.polymul([1.0, -1.0], [1.0, -pole])
    num_c = np.polyadd(
        np.polyadd(k_p * den_c, np.polymul([k_i * h], [1.0, -pole])),
        k_d * (1.0 - pole) / h * np.polymul([1.0, -1.0], [1.0, -1.0]),
    )
    characteristic = np.polyadd(np.polymul(den_g, den_c), np.polymul(num_g, num_c))
    largest_pole = np.max(np.abs(np.roots(characteristic)))
    assert largest_pole < 1.0 and largest_pole ** (0.75 * n) < 1e-30
    z = np.exp(1j * omega_rad_s * h)
    plant_response = np.polyval(num_g, z) / np.polyval(den_g, z)
    sensitivity = 1.0 / (1.0 + plant_response * np.polyval(num_c, z) / np.polyval(den_c, z))
    error_gain = sensitivity * (1.0 - k_ff * plant_response)

    window = times_s >= duration_s - 5.0
    rms_m = math.sqrt(np.mean(errors[window] ** 2))
    bound_m = amplitude_m * abs(error_gain)
    predicted = amplitude_m * np.imag(error_gain * np.exp(1j * omega_rad_s * times_s[window]))
    assert rms_m < bound_m
    assert rms_m == pytest.approx(math.sqrt(np.mean(predicted**2)), rel=1e-6)
    assert bound_m < 2e-3  # a tight loop: |S| ~ 3e-4 at 0.05 Hz


@pytest.mark.parametrize(
    'overrides, field',
    [
        (dict(proportional_gain_n_per_m=-1.0), 'proportional_gain_n_per_m'),
        (dict(proportional_gain_n_per_m=math.nan), 'proportional_gain_n_per_m'),
        (dict(integral_gain_n_per_m_s=-0.1), 'integral_gain_n_per_m_s'),
        (dict(derivative_gain_n_s_per_m=-2.0), 'derivative_gain_n_s_per_m'),
        (dict(feedforward_gain_n_per_m=-1.0), 'feedforward_gain_n_per_m'),
        (dict(derivative_filter_time_s=-0.01), 'derivative_filter_time_s'),
        (dict(antiwindup='clamp'), 'antiwindup'),
        (dict(derivative_source='velocity'), 'derivative_source'),
        (dict(integral_max_n=-1.0), 'integral_max_n'),
        (dict(integral_min_n=1.0), 'integral_min_n'),
        (dict(force_limit_n=0.0), 'force_limit_n'),
        (dict(saturation_enabled=1), 'saturation_enabled'),
        (dict(on_nonfinite='ignore'), 'on_nonfinite'),
        (dict(decimation=0), 'decimation'),
        (dict(decimation=1001), 'decimation'),
        (dict(decimation=2.0), 'decimation'),
        (
            dict(integral_gain_n_per_m_s=1.0, integral_min_n=0.0, integral_max_n=0.0),
            'integral_max_n',
        ),
    ],
)
def test_invalid_settings_name_their_field(overrides, field):
    with pytest.raises(ConfigError) as caught:
        PidConfig(**overrides)
    assert caught.value.field == field


@pytest.mark.parametrize('period_s', [0.0, -0.001, math.inf, math.nan])
def test_invalid_control_period(period_s):
    with pytest.raises(ConfigError) as caught:
        PidController(PidConfig(), period_s)
    assert caught.value.field == 'control_period_s'


def test_config_defaults_and_build():
    config = PidConfig(proportional_gain_n_per_m=2, decimation=4)
    assert config.proportional_gain_n_per_m == 2.0 and isinstance(
        config.proportional_gain_n_per_m, float
    )
    assert config.controller_type == TYPE == 'pid'
    assert config.record_labels() == RECORD_LABELS
    controller = build(config, PlantConfig(sample_period_s=0.001))
    assert controller.control_period_s == pytest.approx(0.004, rel=1e-15)
    assert PidController(PidConfig(), 0.001).step(1.0, 0.0, 1.0) == 0.0  # zero default gains
