"""Tests of the friction kernels of Section II (Eqs. (6)-(11)) against analytic expectations.

References are closed forms, a high-order ODE solver (DOP853), analytic bounds and error
formulas, and explicit Euler as the counterexample for LuGre. Tolerances are justified where
they are used; "rounding" tolerances are a few thousand ulps of O(1) N forces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from rcac_friction_ros.core.friction import FrictionConfigBase, FrictionModel, friction_config

pytestmark = pytest.mark.numerical

# Deterministic hypothesis runs: no example database, derandomized search.
PROPERTY_SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None)

PAPER_DAHL = friction_config(model='dahl')
PAPER_LUGRE = friction_config(model='lugre')
PAPER_MAXWELL_SLIP = friction_config(model='maxwell_slip')
PAPER_STATIC = friction_config(model='static')

ROUNDING_N = 1e-12  # absolute tolerance for O(1) N forces after O(1e4) float operations


def drive(config: FrictionConfigBase, times_s, positions_m) -> np.ndarray:
    """Force at every sample of a piecewise-linear motion, from the relaxed state at q(0)."""
    positions_m = np.asarray(positions_m, dtype=float)
    model = FrictionModel(config, position_m=float(positions_m[0]))
    return model.response(np.asarray(times_s, dtype=float), positions_m)


def sine_motion(amplitude_m: float, period_s: float, step_s: float, n_steps: int):
    """Samples t_k = k h, q_k = A sin(2 pi t_k / T), k = 0..n_steps."""
    times_s = np.arange(n_steps + 1) * step_s
    return times_s, amplitude_m * np.sin(2.0 * math.pi * times_s / period_s)


def loop_work_j(positions_m: np.ndarray, forces_n: np.ndarray) -> float:
    """Trapezoidal approximation of the work integral of F dq along the sampled path (J)."""
    return float(np.sum(0.5 * (forces_n[1:] + forces_n[:-1]) * np.diff(positions_m)))


def stribeck_curve_force_n(config: FrictionConfigBase, velocity_mps: float) -> float:
    """sgn(v) (fC + (fs - fC) exp(-(v/vs)^2)) + sigma3 v: the static map, and the steady LuGre
    force (Eqs. (7)-(9) with mdot = 0: sgn(v) sigma1 rho(v) + sigma3 v)."""
    ratio = velocity_mps / config.stribeck_velocity_mps
    magnitude = config.coulomb_force_n + (
        config.stiction_force_n - config.coulomb_force_n
    ) * math.exp(-ratio * ratio)
    return math.copysign(magnitude, velocity_mps) + config.viscous_n_s_per_m * velocity_mps


# Random piecewise-linear motions: random waypoints, each reached in a random number of
# uniform 1 ms samples (reversals anywhere, increments from tiny to 10 m).
waypoints_m = st.lists(st.floats(-5.0, 5.0), min_size=1, max_size=8)
samples_per_leg = st.lists(st.integers(1, 20), min_size=8, max_size=8)


def piecewise_linear_motion(waypoints, counts, step_s: float = 1e-3):
    """Sampled motion from q = 0 through the waypoints; linear in between, uniform steps."""
    positions = [0.0]
    for target, count in zip(waypoints, counts, strict=False):
        positions.extend(np.linspace(positions[-1], target, count + 1)[1:])
    positions_m = np.asarray(positions)
    return np.arange(positions_m.size) * step_s, positions_m


# --------------------------------------------------------------------------------------------
# Dahl, Eq. (6) with sgn(qdot)
# --------------------------------------------------------------------------------------------


@PROPERTY_SETTINGS
@given(
    waypoints=waypoints_m,
    counts=samples_per_leg,
    stiffness=st.floats(0.01, 100.0),
    coulomb=st.floats(0.01, 100.0),
    exponent=st.floats(1.0, 5.0),
)
def test_dahl_force_bounded_by_coulomb_from_rest(waypoints, counts, stiffness, coulomb, exponent):
    # From F = 0, w = 1 - s F / fC starts in [0, 2] and every update keeps it there, so |F| <= fC.
    config = friction_config(
        model='dahl',
        dahl_stiffness_n_per_m=stiffness,
        coulomb_force_n=coulomb,
        dahl_shape_exponent=exponent,
    )
    times_s, positions_m = piecewise_linear_motion(waypoints, counts)
    forces_n = drive(config, times_s, positions_m)
    assert np.all(np.isfinite(forces_n))
    assert np.max(np.abs(forces_n)) <= coulomb * (1.0 + 1e-12)


@pytest.mark.parametrize('direction', [1.0, -1.0])
def test_dahl_unit_exponent_matches_closed_form_on_monotone_motion(direction):
    # eps = 1, monotone from rest: dF/dq = sigma (1 - s F/fC), F = s fC (1 - exp(-sigma |q|/fC)).
    rng = np.random.default_rng(20240601)
    increments_m = rng.uniform(0.0, 0.05, size=400)  # uneven steps, total about 10 m
    positions_m = direction * np.concatenate(([0.0], np.cumsum(increments_m)))
    times_s = np.arange(positions_m.size) * 1e-3
    forces_n = drive(PAPER_DAHL, times_s, positions_m)
    sigma, coulomb = PAPER_DAHL.dahl_stiffness_n_per_m, PAPER_DAHL.coulomb_force_n
    expected_n = direction * coulomb * (-np.expm1(-sigma * np.abs(positions_m) / coulomb))
    np.testing.assert_allclose(forces_n, expected_n, rtol=0.0, atol=ROUNDING_N)


def dahl_reference_force_n(config: FrictionConfigBase, positions_m: np.ndarray) -> np.ndarray:
    """Integrate dF/dq = sigma |w|^eps sgn(w), w = 1 - F sgn(dq) / fC, with DOP853 leg by leg.

    Within each monotone interval sgn(dq) is constant, so the right-hand side is smooth in q.
    """
    sigma = config.dahl_stiffness_n_per_m
    coulomb = config.coulomb_force_n
    exponent = config.dahl_shape_exponent
    forces_n = np.zeros(positions_m.size)
    for k in range(1, positions_m.size):
        start, end = positions_m[k - 1], positions_m[k]
        if end == start:
            forces_n[k] = forces_n[k - 1]
            continue
        direction = 1.0 if end > start else -1.0

        def slope(_q, force, direction=direction):
            w = 1.0 - force * direction / coulomb
            return sigma * np.abs(w) ** exponent * np.sign(w)

        solution = solve_ivp(
            slope, (start, end), [forces_n[k - 1]], method='DOP853', rtol=1e-12, atol=1e-13
        )
        forces_n[k] = solution.y[0, -1]
    return forces_n


@PROPERTY_SETTINGS
@given(
    waypoints=st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=5),
    stiffness=st.floats(0.1, 5.0),
    exponent=st.floats(1.0, 4.0),
)
def test_dahl_general_exponent_matches_ode_solution(waypoints, stiffness, exponent):
    # The kernel integrates Eq. (6) exactly per increment; DOP853 at rtol 1e-12 over at most
    # five legs of |F| <= 1 N differs from the exact solution by well under 1e-9 N.
    config = friction_config(
        model='dahl', dahl_stiffness_n_per_m=stiffness, dahl_shape_exponent=exponent
    )
    positions_m = np.concatenate(([0.0], waypoints))
    times_s = np.arange(positions_m.size) * 1e-3
    forces_n = drive(config, times_s, positions_m)
    np.testing.assert_allclose(
        forces_n, dahl_reference_force_n(config, positions_m), rtol=0.0, atol=1e-9
    )


@pytest.mark.parametrize('exponent', [1.0, 1.5, 3.0])
@pytest.mark.parametrize('n_pieces', [2, 7, 1000])
def test_dahl_split_increment_is_exact(exponent, n_pieces):
    # Eq. (6) is rate independent and the update exact, so one increment equals n pieces of it.
    config = friction_config(model='dahl', dahl_shape_exponent=exponent)
    whole = FrictionModel(config)
    pieces = FrictionModel(config)
    whole.update(0.8, 1.0)  # a loaded, unsaturated state, then reverse
    pieces.update(0.8, 1.0)
    whole_force_n = whole.update(-2.5, 1.0)
    for _ in range(n_pieces):
        pieces_force_n = pieces.update(-2.5 / n_pieces, 1.0 / n_pieces)
    assert pieces_force_n == pytest.approx(whole_force_n, abs=ROUNDING_N)


@pytest.mark.parametrize('excess', [1e-6, 1e-9, 1e-13, 2.0**-52])
def test_dahl_exponent_just_above_one_approaches_unit_exponent(excess):
    # The eps > 1 closed form tends to the eps = 1 one; dF/d(eps) is O(1) N here, so the
    # difference must be O(excess) N. (A direct |w|^(1-eps) evaluation returned F = 0 for
    # eps = 1 + 2^-52.)
    path_m = [0.5, -0.2, 3.0, -1.0]
    unit = FrictionModel(PAPER_DAHL)
    near = FrictionModel(friction_config(model='dahl', dahl_shape_exponent=1.0 + excess))
    for dq_m in path_m:
        assert near.update(dq_m, 1.0) == pytest.approx(
            unit.update(dq_m, 1.0), abs=10.0 * excess + ROUNDING_N
        )


# --------------------------------------------------------------------------------------------
# Maxwell-slip, Eqs. (10)-(11)
# --------------------------------------------------------------------------------------------


@PROPERTY_SETTINGS
@given(
    waypoints=waypoints_m,
    counts=samples_per_leg,
    elements=st.lists(
        st.tuples(st.floats(0.01, 10.0), st.floats(0.0, 2.0)), min_size=1, max_size=6
    ),
)
def test_maxwell_slip_force_bounded_by_element_capacity(waypoints, counts, elements):
    # Each element keeps |q - q_i| <= Delta_i (Eq. (11)), so |F| <= sum lambda_i Delta_i.
    stiffness, deadband = zip(*elements, strict=True)
    config = friction_config(
        model='maxwell_slip', element_stiffness_n_per_m=stiffness, element_deadband_m=deadband
    )
    times_s, positions_m = piecewise_linear_motion(waypoints, counts)
    forces_n = drive(config, times_s, positions_m)
    # q - (q - Delta) rounds to Delta within a few ulps of |q| <= 5 m.
    slack_n = sum(stiffness) * 8.0 * np.spacing(5.0)
    assert np.max(np.abs(forces_n)) <= config.force_bound_n() + slack_n


@pytest.mark.parametrize('config', [PAPER_MAXWELL_SLIP, PAPER_DAHL], ids=['maxwell_slip', 'dahl'])
def test_rate_independent_models_ignore_time_stamps(config):
    # Same path, different (random, uneven) time stamps: bit-identical forces.
    times_s, positions_m = sine_motion(1.5, 1.0, 1e-3, 3000)
    rng = np.random.default_rng(7)
    other_times_s = np.concatenate(([0.0], np.cumsum(rng.uniform(1e-6, 10.0, size=3000))))
    np.testing.assert_array_equal(
        drive(config, times_s, positions_m), drive(config, other_times_s, positions_m)
    )


@pytest.mark.parametrize('direction', [1.0, -1.0])
def test_maxwell_slip_virgin_curve(direction):
    # From relaxed elements, element i carries lambda_i min(x, Delta_i) after travel x, so the
    # virgin curve is F(x) = s sum lambda_i min(x, Delta_i): slope sum lambda_i = 1.8 N/m at
    # the start, flat at sum lambda_i Delta_i = 1.05 N once x >= max Delta_i = 1 m.
    stiffness = np.array(PAPER_MAXWELL_SLIP.element_stiffness_n_per_m)
    deadband = np.array(PAPER_MAXWELL_SLIP.element_deadband_m)
    start_m = 0.3  # elements relaxed at q(0), which need not be zero
    travel_m = np.linspace(0.0, 1.5, 301)
    positions_m = start_m + direction * travel_m
    forces_n = drive(PAPER_MAXWELL_SLIP, np.arange(travel_m.size) * 1e-3, positions_m)
    expected_n = direction * np.minimum.outer(travel_m, deadband) @ stiffness
    np.testing.assert_allclose(forces_n, expected_n, rtol=0.0, atol=ROUNDING_N)

    model = FrictionModel(PAPER_MAXWELL_SLIP, position_m=start_m)
    small_step_m = 1e-4
    initial_slope = model.update(direction * small_step_m, 1e-3) / (direction * small_step_m)
    assert initial_slope == pytest.approx(stiffness.sum(), rel=1e-9)  # rounding of 1e-4 m


# --------------------------------------------------------------------------------------------
# LuGre, Eqs. (7)-(9)
# --------------------------------------------------------------------------------------------

LUGRE_VELOCITIES_MPS = [1e-5, 1e-4, 1e-3, 3e-3, 1e-2, 1e-1, 1.0, 10.0]


@pytest.mark.parametrize('direction', [1.0, -1.0])
@pytest.mark.parametrize('speed_mps', LUGRE_VELOCITIES_MPS)
def test_lugre_steady_force_is_stribeck_curve(speed_mps, direction):
    # At constant v the bristle state relaxes like exp(-travel / rho(v)); after 40 rho of travel
    # the transient is below e^-40 of sigma1 rho, so F equals the steady curve to rounding.
    config = PAPER_LUGRE
    velocity_mps = direction * speed_mps
    step_s = 1e-3
    largest_rho_m = max(config.coulomb_force_n, config.stiction_force_n) / (
        config.bristle_stiffness_n_per_m
    )
    n_steps = max(200, math.ceil(40.0 * largest_rho_m / (speed_mps * step_s)))
    times_s = np.arange(n_steps + 1) * step_s
    forces_n = drive(config, times_s, velocity_mps * times_s)
    assert forces_n[-1] == pytest.approx(
        stribeck_curve_force_n(config, velocity_mps), rel=1e-9, abs=1e-12
    )


def lugre_force_bound_n(config: FrictionConfigBase, speed_mps: float) -> float:
    """|F| bound at |v| <= speed: the steady-curve ceiling plus the sigma2 transient.

    The exponential update keeps |m| <= rho_max = max(fC, fs) / sigma1 (m is a convex
    combination of m and +-rho(v)), hence |mdot| = |v - |v| m / rho| <= |v| (1 + rho_max/rho_min)
    and |F| <= max(fC, fs) + sigma2 |v| (1 + max(fC, fs) / min(fC, fs)) + sigma3 |v|.
    """
    high = max(config.coulomb_force_n, config.stiction_force_n)
    low = min(config.coulomb_force_n, config.stiction_force_n)
    return (
        high
        + config.bristle_damping_n_s_per_m * speed_mps * (1.0 + high / low)
        + config.viscous_n_s_per_m * speed_mps
    )


@PROPERTY_SETTINGS
@given(velocities_mps=st.lists(st.floats(-10.0, 10.0), min_size=1, max_size=300))
def test_lugre_stable_at_one_millisecond_up_to_ten_meters_per_second(velocities_mps):
    config = PAPER_LUGRE
    model = FrictionModel(config)
    rho_max_m = config.stiction_force_n / config.bristle_stiffness_n_per_m
    bound_n = lugre_force_bound_n(config, 10.0)
    for velocity_mps in velocities_mps:
        force_n = model.update(velocity_mps * 1e-3, 1e-3)
        assert math.isfinite(force_n)
        assert abs(force_n) <= bound_n
        assert abs(model.state[0]) <= rho_max_m * (1.0 + 1e-12)


def explicit_euler_lugre(config: FrictionConfigBase, times_s, positions_m) -> np.ndarray:
    """Eq. (7) by forward Euler, m(k+1) = m(k) + h mdot(k), force from Eq. (8): the naive way."""
    sigma1 = config.bristle_stiffness_n_per_m
    sigma2 = config.bristle_damping_n_s_per_m
    sigma3 = config.viscous_n_s_per_m
    forces_n = np.zeros(positions_m.size)
    deflection_m = 0.0
    with np.errstate(over='ignore', invalid='ignore'):
        for k in range(1, positions_m.size):
            step_s = times_s[k] - times_s[k - 1]
            velocity_mps = (positions_m[k] - positions_m[k - 1]) / step_s
            ratio = velocity_mps / config.stribeck_velocity_mps
            rho_m = (
                config.coulomb_force_n
                + (config.stiction_force_n - config.coulomb_force_n) * math.exp(-ratio * ratio)
            ) / sigma1
            deflection_m = deflection_m + step_s * (
                velocity_mps - abs(velocity_mps) * deflection_m / rho_m
            )
            rate_mps = velocity_mps - abs(velocity_mps) * deflection_m / rho_m
            forces_n[k] = sigma1 * deflection_m + sigma2 * rate_mps + sigma3 * velocity_mps
            if not abs(forces_n[k]) < 1e12:
                forces_n[k:] = np.inf
                break
    return forces_n


def test_lugre_kernel_stable_where_explicit_euler_diverges():
    # The paper's command, q = 5 sin(pi t / 10) m, at h = 1 ms. Euler's growth factor on m is
    # 1 - h |v| / rho ~ 1 - 1e-3 * 1.6 / 1e-5 = -159: it diverges within a few samples. The
    # exponential update stays within the a-priori bound at every sample.
    config = PAPER_LUGRE
    step_s = 1e-3
    times_s = np.arange(1001) * step_s
    positions_m = 5.0 * np.sin(math.pi / 10.0 * times_s)
    bound_n = lugre_force_bound_n(config, 5.0 * math.pi / 10.0)

    kernel_n = drive(config, times_s, positions_m)
    euler_n = explicit_euler_lugre(config, times_s, positions_m)

    assert np.max(np.abs(kernel_n)) <= bound_n
    diverged = np.flatnonzero(~(np.abs(euler_n) <= bound_n))
    assert diverged.size > 0, 'explicit Euler was expected to diverge'
    divergence_time_s = times_s[diverged[0]]
    assert divergence_time_s <= 2 * step_s  # measured: the first sample already, F ~ -8e4 N
    assert not np.all(np.isfinite(euler_n))  # and past 1e12 N within 5 samples


# --------------------------------------------------------------------------------------------
# Static map and 'none'
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize('velocity_mps', [-2.0, -1e-3, -2e-4, 1e-6, 5e-4, 1e-3, 0.3, 4.0])
def test_static_model_is_the_stribeck_map(velocity_mps):
    model = FrictionModel(PAPER_STATIC)
    model.update(-0.7, 0.1)  # memoryless: history does not matter
    force_n = model.update(velocity_mps * 0.01, 0.01)
    assert force_n == pytest.approx(stribeck_curve_force_n(PAPER_STATIC, velocity_mps), rel=1e-12)


def test_static_model_is_zero_at_rest():
    model = FrictionModel(PAPER_STATIC)
    model.update(0.2, 0.1)
    assert model.update(0.0, 0.1) == 0.0


def test_none_model_returns_zero():
    model = FrictionModel(friction_config(model='none'))
    times_s, positions_m = sine_motion(3.0, 1.0, 1e-3, 500)
    assert np.all(model.response(times_s, positions_m) == 0.0)
    assert model.update(1.0, 1e-3) == 0.0


# --------------------------------------------------------------------------------------------
# Energy: a full cycle dissipates
# --------------------------------------------------------------------------------------------


def dahl_leg_work_j(config: FrictionConfigBase, start_force_n: float, travel_m: float, direction):
    """Work of F along one monotone eps = 1 Dahl leg and the force at its end (closed form)."""
    coulomb = config.coulomb_force_n
    rate = config.dahl_stiffness_n_per_m / coulomb
    w0 = 1.0 - direction * start_force_n / coulomb
    work_j = coulomb * (travel_m + w0 * math.expm1(-rate * travel_m) / rate)
    end_force_n = direction * coulomb * (1.0 - w0 * math.exp(-rate * travel_m))
    return work_j, end_force_n


def test_dahl_second_cycle_dissipation_matches_closed_form():
    amplitude_m, n_per_cycle = 2.0, 4000  # samples hit the extrema exactly
    times_s, positions_m = sine_motion(amplitude_m, 1.0, 1.0 / n_per_cycle, 2 * n_per_cycle)
    forces_n = drive(PAPER_DAHL, times_s, positions_m)
    second_cycle = slice(n_per_cycle, 2 * n_per_cycle + 1)
    measured_j = loop_work_j(positions_m[second_cycle], forces_n[second_cycle])

    # Monotone legs of two cycles from q = 0: 0 -> A -> -A -> 0 | 0 -> A -> -A -> 0.
    legs = [(1.0, -2.0, 1.0), (1.0, -2.0, 1.0)]
    force_n, works_j = 0.0, []
    for cycle in legs:
        for travel_in_amplitudes in cycle:
            direction = math.copysign(1.0, travel_in_amplitudes)
            work_j, force_n = dahl_leg_work_j(
                PAPER_DAHL, force_n, abs(travel_in_amplitudes) * amplitude_m, direction
            )
            works_j.append(work_j)
    expected_j = sum(works_j[3:])
    # Trapezoid error <= (path length 4A) dq_max^2 max|F''| / 12 with |F''| <= 2 sigma^2 / fC.
    sigma, coulomb = PAPER_DAHL.dahl_stiffness_n_per_m, PAPER_DAHL.coulomb_force_n
    dq_max_m = amplitude_m * 2.0 * math.pi / n_per_cycle
    tolerance_j = 4.0 * amplitude_m * dq_max_m**2 * 2.0 * sigma**2 / coulomb / 12.0
    assert expected_j > 0.0
    assert measured_j == pytest.approx(expected_j, abs=tolerance_j)


def test_maxwell_slip_second_cycle_dissipation_is_loop_area():
    # Between +-A each element with Delta_i < A traces an elastoplastic parallelogram of
    # height 2 lambda_i Delta_i and width 2 (A - Delta_i): area 4 lambda_i Delta_i (A - Delta_i).
    amplitude_m, n_per_cycle = 1.5, 4000
    times_s, positions_m = sine_motion(amplitude_m, 1.0, 1.0 / n_per_cycle, 2 * n_per_cycle)
    forces_n = drive(PAPER_MAXWELL_SLIP, times_s, positions_m)
    second_cycle = slice(n_per_cycle, 2 * n_per_cycle + 1)
    measured_j = loop_work_j(positions_m[second_cycle], forces_n[second_cycle])
    stiffness = np.array(PAPER_MAXWELL_SLIP.element_stiffness_n_per_m)
    deadband = np.array(PAPER_MAXWELL_SLIP.element_deadband_m)
    expected_j = float(np.sum(4.0 * stiffness * deadband * np.maximum(amplitude_m - deadband, 0)))
    # The trapezoid is exact except in the samples holding a slope kink (2 per element per
    # cycle), each off by at most lambda_i dq_max^2 / 4.
    dq_max_m = amplitude_m * 2.0 * math.pi / n_per_cycle
    tolerance_j = 2.0 * stiffness.sum() * dq_max_m**2 / 4.0
    assert measured_j == pytest.approx(expected_j, abs=tolerance_j)


@pytest.mark.parametrize('viscous_n_s_per_m', [0.0, 0.4])
@pytest.mark.parametrize('model', ['lugre', 'static'])
def test_rate_dependent_models_dissipate_over_a_cycle(model, viscous_n_s_per_m):
    # Lower bound: the sliding force never drops below min(fC, fs) = fC, so a cycle of path
    # length 4A costs at least 4 fC A, plus the viscous part sigma3 * integral v^2 dt.
    config = friction_config(model=model, viscous_n_s_per_m=viscous_n_s_per_m)
    amplitude_m, period_s, n_per_cycle = 0.05, 1.0, 4000
    times_s, positions_m = sine_motion(
        amplitude_m, period_s, period_s / n_per_cycle, 2 * n_per_cycle
    )
    forces_n = drive(config, times_s, positions_m)
    second_cycle = slice(n_per_cycle, 2 * n_per_cycle + 1)
    measured_j = loop_work_j(positions_m[second_cycle], forces_n[second_cycle])
    angular_rate = 2.0 * math.pi / period_s
    viscous_work_j = viscous_n_s_per_m * math.pi * amplitude_m**2 * angular_rate
    coulomb_work_j = 4.0 * config.coulomb_force_n * amplitude_m
    assert measured_j > 0.0
    assert measured_j >= 0.99 * (coulomb_work_j + viscous_work_j)
    # Upper bound: at most fs on the same path plus the viscous part (LuGre: + 5 % for the
    # sigma2 transients at the reversals).
    stiction_work_j = 4.0 * config.stiction_force_n * amplitude_m
    assert measured_j <= 1.05 * (stiction_work_j + viscous_work_j)


# --------------------------------------------------------------------------------------------
# Convergence as the step shrinks, q = A sin(w t)
# --------------------------------------------------------------------------------------------
#
# Rate-independent models (Dahl, Maxwell-slip) are exact for the sampled piecewise-linear
# path, so the only error against continuous motion is that the path turns at the sample
# nearest to an extremum instead of at q = +-A. The grids refine by 3 (h0 = T/50, h0/3, ...):
# with T/4 = 12.5 h0 every extremum then sits midway between two samples at every level, the
# turning point is missed by exactly A (1 - cos(w h / 2)) ~ A (w h)^2 / 8, and the error is a
# clean O(h^2). (Halving would sample the extrema exactly from h0/2 on, making the error zero.)

PERIOD_S = 1.0
COARSE_STEP_S = PERIOD_S / 50.0
N_COARSE_STEPS = 100  # two periods
N_LEVELS = 5


def refined_runs(
    config: FrictionConfigBase,
    amplitude_m: float,
    refinement: int,
    coarse_step_s: float = COARSE_STEP_S,
    n_coarse_steps: int = N_COARSE_STEPS,
):
    """Forces at the coarse-grid instants for steps coarse_step_s / refinement**j."""
    forces_at_common_n = []
    for level in range(N_LEVELS):
        factor = refinement**level
        times_s, positions_m = sine_motion(
            amplitude_m, PERIOD_S, coarse_step_s / factor, n_coarse_steps * factor
        )
        forces_at_common_n.append(drive(config, times_s, positions_m)[::factor])
    return np.array(forces_at_common_n), times_s[::factor]


def measured_orders(errors: np.ndarray, refinement: int) -> np.ndarray:
    return np.log(errors[:-1] / errors[1:]) / math.log(refinement)


def continuous_dahl_force_n(config: FrictionConfigBase, amplitude_m: float, times_s: np.ndarray):
    """eps = 1 Dahl force for continuous q = A sin(w t) from rest, leg by leg in closed form."""
    rate = config.dahl_stiffness_n_per_m / config.coulomb_force_n
    positions_m = amplitude_m * np.sin(2.0 * math.pi * times_s / PERIOD_S)
    forces_n = np.empty_like(times_s)
    leg_start_s, leg_start_m, leg_start_force_n, direction = 0.0, 0.0, 0.0, 1.0
    while leg_start_s <= times_s[-1]:
        leg_end_s = PERIOD_S / 4.0 if leg_start_s == 0.0 else leg_start_s + PERIOD_S / 2.0
        in_leg = (times_s >= leg_start_s) & (times_s <= leg_end_s)
        w0 = 1.0 - direction * leg_start_force_n / config.coulomb_force_n
        travel_m = np.abs(positions_m[in_leg] - leg_start_m)
        forces_n[in_leg] = direction * config.coulomb_force_n * (1 - w0 * np.exp(-rate * travel_m))
        travel_m = abs(direction * amplitude_m - leg_start_m)
        leg_start_force_n = (
            direction * config.coulomb_force_n * (1.0 - w0 * math.exp(-rate * travel_m))
        )
        leg_start_s, leg_start_m, direction = leg_end_s, direction * amplitude_m, -direction
    return forces_n


def test_dahl_converges_to_continuous_motion_at_second_order():
    amplitude_m = 2.0
    forces_n, common_times_s = refined_runs(PAPER_DAHL, amplitude_m, 3)
    exact_n = continuous_dahl_force_n(PAPER_DAHL, amplitude_m, common_times_s)
    errors_n = np.max(np.abs(forces_n - exact_n), axis=1)
    assert np.all(np.diff(errors_n) < 0.0)
    # Leading error term c h^2 with corrections O(h^4): the order is 2 to within 1 %.
    np.testing.assert_allclose(measured_orders(errors_n, 3), 2.0, atol=0.02)


def test_maxwell_slip_error_is_the_missed_turning_point():
    # After a turning point every element that slid there is offset by the miss
    # dA = A (1 - cos(w h / 2)) = 2 A sin^2(w h / 4), so the largest force error is
    # sum lambda_i dA exactly (A = 1.5 m exceeds every Delta_i: all four elements slide).
    amplitude_m = 1.5
    forces_n, common_times_s = refined_runs(PAPER_MAXWELL_SLIP, amplitude_m, 3)
    # Continuous reference: rate independence + exact updates => inserting the extrema into
    # a sample grid gives the continuous-motion force at the samples.
    extrema_s = PERIOD_S / 4.0 + PERIOD_S / 2.0 * np.arange(4)
    reference_times_s = np.sort(np.concatenate((common_times_s, extrema_s)))
    reference_m = amplitude_m * np.sin(2.0 * math.pi * reference_times_s / PERIOD_S)
    reference_m[np.isin(reference_times_s, extrema_s)] = np.tile([1.0, -1.0], 2) * amplitude_m
    reference_n = drive(PAPER_MAXWELL_SLIP, reference_times_s, reference_m)
    exact_n = reference_n[~np.isin(reference_times_s, extrema_s)]
    errors_n = np.max(np.abs(forces_n - exact_n), axis=1)

    steps_s = COARSE_STEP_S / 3.0 ** np.arange(N_LEVELS)
    angular_rate = 2.0 * math.pi / PERIOD_S
    missed_m = 2.0 * amplitude_m * np.sin(angular_rate * steps_s / 4.0) ** 2
    total_stiffness = sum(PAPER_MAXWELL_SLIP.element_stiffness_n_per_m)
    # rtol: rounding of O(1) N forces against errors >= 1e-6 N.
    np.testing.assert_allclose(errors_n, total_stiffness * missed_m, rtol=1e-6)
    np.testing.assert_allclose(measured_orders(errors_n, 3), 2.0, atol=0.01)


@pytest.mark.parametrize('model', ['lugre', 'static'])
def test_rate_dependent_models_converge_at_first_order(model):
    # The force at t_k uses the interval velocity (q_k - q_(k-1)) / h = v(t_k) - a h / 2 + ...,
    # an O(h) error in v that Eq. (8) (sigma2, sigma3, rho(v)) carries to F: first order.
    # Self-convergence with halving: d_j = max |F_h - F_(h/2)| at the coarse instants.
    # Two periods of 1 cm at 1 Hz (63 mm/s peak, four reversals), h = 1 ms ... 1/16 ms.
    config = friction_config(model=model)
    forces_n, _ = refined_runs(config, 0.01, 2, 1e-3, 2000)
    differences_n = np.max(np.abs(np.diff(forces_n, axis=0)), axis=1)
    assert np.all(np.diff(differences_n) < 0.0)
    orders = measured_orders(differences_n, 2)
    assert np.all((orders > 0.9) & (orders < 1.1)), orders


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ('overrides', 'key'),
    [
        ({'model': 'dahl', 'dahl_stiffness_n_per_m': -0.75}, 'dahl_stiffness_n_per_m'),
        ({'model': 'dahl', 'dahl_shape_exponent': 0.5}, 'dahl_shape_exponent'),
        ({'model': 'dahl', 'coulomb_force_n': 0.0}, 'coulomb_force_n'),
        ({'model': 'lugre', 'bristle_stiffness_n_per_m': -1.0}, 'bristle_stiffness_n_per_m'),
        ({'model': 'lugre', 'bristle_damping_n_s_per_m': -1.0}, 'bristle_damping_n_s_per_m'),
        ({'model': 'lugre', 'stribeck_velocity_mps': float('nan')}, 'stribeck_velocity_mps'),
        ({'model': 'lugre', 'stiction_force_n': 0.0}, 'stiction_force_n'),  # rho(0) = 0
        ({'model': 'static', 'viscous_n_s_per_m': -0.1}, 'viscous_n_s_per_m'),
        (
            {'model': 'maxwell_slip', 'element_deadband_m': (0.5, 1.0, 0.5)},
            'element_deadband_m',
        ),
        (
            {'model': 'maxwell_slip', 'element_stiffness_n_per_m': (1.0, -0.3, 0.1, 0.4)},
            'element_stiffness_n_per_m',
        ),
        ({'model': 'coulomb'}, 'model'),
    ],
)
def test_bad_parameters_raise_naming_the_key(overrides, key):
    with pytest.raises(ValueError, match=key):
        friction_config(**overrides)


def test_update_rejects_non_positive_step():
    with pytest.raises(ValueError, match='dt_s'):
        FrictionModel(PAPER_LUGRE).update(1e-3, 0.0)
