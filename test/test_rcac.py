"""RCAC, Eqs. (19)-(22): recursive update against batch least squares, forms, safety."""

import math

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from rcac_friction_ros.core.controllers.rcac.config import RcacConfig, paper_to_standard
from rcac_friction_ros.core.controllers.rcac.controller import RcacController, RcacNumericalError
from rcac_friction_ros.core.controllers.rcac.filter_design import (
    filter_coefficients,
    filter_denominator,
    relative_degree,
)
from rcac_friction_ros.core.controllers.rcac.kernel import RcacArrays, rcac_step
from rcac_friction_ros.core.spec import ConfigError

pytestmark = pytest.mark.numerical


def _assert_transpose_kept(controller):
    """The kernel keeps S twice, p_sqrt and p_sqrt_t; the second must be the first transposed
    to the bit (both are written by the same products, commuted), or S' a and S f disagree."""
    arrays = controller.kernel_arrays
    assert np.array_equal(arrays.p_sqrt_t, arrays.p_sqrt.T)


def _drive(controller, performance, exogenous):
    """Step the controller; return the regressors Phi(k) it used and its outputs u(k)."""
    regressors, controls = [], []
    for z, w in zip(performance, exogenous, strict=True):
        regressors.append(controller.kernel_arrays.regressor.copy())
        controls.append(controller.step(z, w))
        _assert_transpose_kept(controller)
    return np.array(regressors), np.array(controls)


def _batch_theta(config, coeffs, regressors, controls, performance, upto, denominator=()):
    """argmin of the retrospective cost over samples 0..upto-1, solved by lstsq (twin).

    G_f = N(q) / D(q) applied with scipy's lfilter: b = [0, n_1, ...], a = [1, d_1, ...].
    """
    n_theta = regressors.shape[1]
    rows, targets, weights = [], [], []
    lam = config.forgetting_factor
    b, a = np.r_[0.0, coeffs], np.r_[1.0, denominator]
    phi_filtered = scipy.signal.lfilter(b, a, regressors, axis=0)
    u_filtered = scipy.signal.lfilter(b, a, controls)
    for k in range(upto):
        decay = lam ** (upto - 1 - k)
        rows += [phi_filtered[k], math.sqrt(config.control_weight) * regressors[k]]
        targets += [u_filtered[k] - performance[k], 0.0]
        weights += [decay, decay]
    sqrt_w = np.sqrt(np.array(weights))[:, None]
    prior = math.sqrt(lam**upto / config.alpha) * np.eye(n_theta)
    a = np.vstack([sqrt_w * np.array(rows), prior])
    b = np.concatenate([sqrt_w[:, 0] * np.array(targets), prior @ np.full(n_theta, config.theta0)])
    return np.linalg.lstsq(a, b, rcond=None)[0]


@pytest.mark.parametrize(
    'forgetting, weight, denominator',
    [(1.0, 0.0, ()), (0.98, 0.3, ()), (1.0, 0.2, (-1.2, 0.36)), (0.99, 0.0, (-0.5,))],
)
def test_recursive_update_equals_batch_least_squares(forgetting, weight, denominator):
    # The kernel's theta(k) must be the exact minimiser of the cumulative cost (20) with the
    # standard-form rows; both are double precision on a well-conditioned problem
    # (cond ~ 1e3), so agreement to 1e-9 relative leaves a wide margin over rounding.
    rng = np.random.default_rng(7)
    config = RcacConfig(
        order=2,
        form='standard',
        alpha=2.0,
        theta0=0.1,
        control_weight=weight,
        forgetting_factor=forgetting,
    )
    coeffs = np.array([0.0, 0.8, -0.3])
    controller = RcacController(config, coeffs, np.array(denominator))
    performance = rng.normal(size=60)
    exogenous = rng.normal(size=60)
    regressors, controls = _drive(controller, performance, exogenous)
    expected = _batch_theta(
        config, coeffs, regressors, controls, performance, upto=60, denominator=denominator
    )
    np.testing.assert_allclose(controller.theta, expected, rtol=1e-9, atol=1e-12)


def test_paper_form_equals_standard_form_with_scaled_alpha_and_weight():
    # docs/reproduction.md, "RCAC forms": same algorithm with alpha_std = alpha / H^2,
    # R_u,std = R_u H^2.
    rng = np.random.default_rng(3)
    markov = -2.5e-3
    performance, exogenous = rng.normal(size=(2, 200)) * 1e-2
    paper = RcacController(
        RcacConfig(order=3, form='paper', alpha=0.1, control_weight=5.0), np.array([markov])
    )
    alpha, weight = paper_to_standard(0.1, 5.0, markov)
    standard = RcacController(
        RcacConfig(order=3, form='standard', alpha=alpha, control_weight=weight),
        np.array([markov]),
    )
    u_paper = _drive(paper, performance, exogenous)[1]
    u_standard = _drive(standard, performance, exogenous)[1]
    np.testing.assert_allclose(u_paper, u_standard, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(paper.theta, standard.theta, rtol=1e-8, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    alpha=st.floats(1e-3, 1e6),
    forgetting=st.floats(0.95, 1.0),
    weight=st.floats(0.0, 10.0),
    scale=st.floats(1e-4, 1e2),
)
def test_covariance_stays_symmetric_positive_definite(seed, alpha, forgetting, weight, scale):
    rng = np.random.default_rng(seed)
    config = RcacConfig(
        order=3,
        form='standard',
        alpha=alpha,
        forgetting_factor=forgetting,
        control_weight=weight,
        on_nonfinite='hold',
    )
    controller = RcacController(config, np.array([0.0, 0.5]))
    for z, w in rng.normal(scale=scale, size=(150, 2)):
        controller.step(z, w)
        _assert_transpose_kept(controller)
    # P = S S' is symmetric positive definite exactly when its factor S is nonsingular;
    # forming S S' and taking eigenvalues would add rounding of order 1e-16 max(eig).
    singular_values = np.linalg.svd(controller.covariance_sqrt, compute_uv=False)
    assert np.all(np.isfinite(singular_values)) and singular_values.min() > 0.0


def test_nonfinite_input_raises_under_error_policy():
    controller = RcacController(RcacConfig(order=2), np.array([1e-3]))
    controller.step(0.1, 0.2)
    with pytest.raises(RcacNumericalError, match='non-finite measurement'):
        controller.step(math.nan, 0.0)


def test_hold_policy_keeps_theta_and_last_control():
    controller = RcacController(RcacConfig(order=2, on_nonfinite='hold'), np.array([1e-3]))
    for z in (0.1, -0.2, 0.3):
        last = controller.step(z, 1.0)
    theta = controller.theta.copy()
    assert controller.step(math.inf, 1.0) == last
    assert np.array_equal(controller.theta, theta)
    assert controller.held_samples == 1


def test_hold_policy_restores_theta_and_covariance_after_overflowing_update():
    controller = RcacController(
        RcacConfig(order=2, form='standard', alpha=1e300, on_nonfinite='hold'), np.array([1.0])
    )
    restored = 0
    for z in (1.0, 2.0, 1e200, 1e250, 1e300, 1e300):
        theta, p = controller.theta.copy(), controller.covariance_sqrt.copy()
        held = controller.held_samples
        control = controller.step(z, z)
        _assert_transpose_kept(controller)  # written together, or (held) neither
        assert math.isfinite(control)
        assert np.all(np.isfinite(controller.theta))
        assert np.all(np.isfinite(controller.covariance_sqrt))
        if controller.held_samples > held:
            restored += 1
            assert np.array_equal(controller.theta, theta)
            assert np.array_equal(controller.covariance_sqrt, p)
    assert restored >= 1


def test_error_policy_raises_on_overflowing_update():
    controller = RcacController(RcacConfig(order=2, form='standard', alpha=1e300), np.array([1.0]))
    with pytest.raises(RcacNumericalError, match='non-finite'):
        for z in (1.0, 2.0, 1e200, 1e250, 1e300, 1e300):
            controller.step(z, z)


def test_saturation_limits_output():
    controller = RcacController(
        RcacConfig(order=1, theta0=1e6, saturation_enabled=True, force_limit_n=50.0),
        np.array([1e-6]),
    )
    controller.adaptation_enabled = False
    outputs = [controller.step(z, z) for z in (1.0, -1.0, 1.0, 0.0)]
    assert max(abs(u) for u in outputs) == 50.0


def test_disabled_adaptation_freezes_theta_and_reset_restores_initial_state():
    controller = RcacController(RcacConfig(order=2, theta0=0.25), np.array([1e-3]))
    controller.step(0.5, 1.0)
    controller.adaptation_enabled = False
    theta = controller.theta.copy()
    for z in (0.3, -0.1, 0.2):
        controller.step(z, 1.0)
    assert np.array_equal(controller.theta, theta)
    controller.reset()
    _assert_transpose_kept(controller)
    assert controller.adaptation_enabled
    assert np.array_equal(controller.theta, np.full(6, 0.25))
    np.testing.assert_allclose(controller.covariance, 0.1 * np.eye(6), rtol=1e-15)


def test_current_sample_option_reacts_to_present_error():
    # With use_current_sample the regressor's z block starts at z(k): u(k) = N_1 z(k).
    base = dict(order=1, theta0=0.0, form='standard')
    controller = RcacController(RcacConfig(use_current_sample=True, **base), np.array([1.0]))
    controller.adaptation_enabled = False
    controller.theta[:] = [0.0, 2.0, 0.0]
    assert controller.step(0.5, 0.0) == 1.0
    delayed = RcacController(RcacConfig(use_current_sample=False, **base), np.array([1.0]))
    delayed.adaptation_enabled = False
    delayed.theta[:] = [0.0, 2.0, 0.0]
    assert delayed.step(0.5, 0.0) == 0.0
    assert delayed.step(0.0, 0.0) == 1.0


def test_filter_denominator_is_validated_and_built_from_the_pole():
    with pytest.raises(ValueError, match='must be stable'):
        RcacController(RcacConfig(order=1), np.array([1.0]), np.array([-1.5, 0.5]))
    config = RcacConfig(filter_pole_rad_s=3.0)
    pole = math.exp(-3.0 * 0.036)
    np.testing.assert_allclose(filter_denominator(config, 2, 0.036), [-2 * pole, pole**2])
    assert filter_denominator(RcacConfig(), 4, 0.036).size == 0


def test_filter_coefficients_from_markov_parameters():
    config = RcacConfig(form='standard', filter_terms=2)
    coeffs = filter_coefficients(config, np.array([0.0, 0.0, -2e-9, -5e-9, 1.0]))
    np.testing.assert_array_equal(coeffs, [0.0, 0.0, -2e-9, -5e-9])
    assert relative_degree(np.array([1e-25, 3e-10, 1e-9])) == 2
    with pytest.raises(
        ConfigError, match=r'markov_parameters = \(1\.0, 2\.0\) is invalid, 2 values'
    ):
        filter_coefficients(RcacConfig(filter_terms=3), np.array([1.0, 2.0]))


@pytest.mark.parametrize(
    'key, value, allowed',
    [
        ('order', 0, 'integer 1..200'),
        ('order', 2.0, 'integer 1..200'),
        ('alpha', -1.0, '> 0'),
        ('forgetting_factor', 1.5, '(0, 1]'),
        ('form', 'fast', 'paper, standard'),
        ('on_nonfinite', 'ignore', 'error, hold'),
        ('decimation', 0, 'integer 1..1000'),
        ('control_weight', math.nan, '>= 0'),
    ],
)
def test_config_rejects_bad_values_naming_key_and_range(key, value, allowed):
    with pytest.raises(ValueError, match=f'{key} = .* is invalid: allowed') as info:
        RcacConfig(**{key: value})
    assert allowed in str(info.value)


def test_step_from_python_is_the_kernel_on_the_kernel_arrays():
    # RcacController.step calls rcac_step's compiled code on kernel_arrays without numba's
    # dispatch (core/kernel_call.py); a twin stepped through the dispatcher stays identical
    config = RcacConfig(order=2, control_weight=0.5)
    stepped = RcacController(config, np.array([0.0, 1.0e-3]))
    twin = RcacController(config, np.array([0.0, 1.0e-3]))
    rng = np.random.default_rng(5)
    for z, w in rng.normal(scale=1e-2, size=(40, 2)):
        control, status = rcac_step(twin.kernel_arrays, z, w, 0.0)
        assert status == 0 and stepped.step(z, w) == control
    for name in RcacArrays._fields[1:]:
        assert np.array_equal(
            getattr(stepped.kernel_arrays, name), getattr(twin.kernel_arrays, name)
        ), name
    assert not np.array_equal(stepped.theta, np.zeros(6))  # it learnt something
    assert np.array_equal(stepped.record(), np.r_[twin.covariance_trace(), twin.theta])
