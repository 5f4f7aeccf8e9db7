"""Tests of the generalized Maxwell-slip (GMS) kernel against analytic expectations.

References: the closed-form element laws (stick, exponential slide), the Maxwell-slip play
operator it reduces to for a flat Stribeck curve, the wiping-out property of presliding
hysteresis (Al-Bender, Lampaert and Swevers 2005) with LuGre as the contrast, and a bound from
the nonnegative impulse response of a critically damped oscillator. Tolerances are derived
where they are used; EPS is the float64 unit roundoff.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit
from scipy.linalg import expm

from rcac_friction_ros.core.friction import lugre, maxwell_slip
from rcac_friction_ros.core.friction.gms import GmsConfig, at_rest, stribeck_force_n, update
from rcac_friction_ros.core.spec import ConfigError

pytestmark = pytest.mark.numerical

# Deterministic hypothesis runs: no example database, derandomized search.
PROPERTY_SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, database=None)

EPS = np.finfo(np.float64).eps
STEP_S = 1e-3  # h = 1 ms


@njit
def drive(params, state, increments_m, steps_s, elements_peak_n):
    """Force after every increment; ``elements_peak_n[i]`` gets the largest |F_i| seen."""
    n_elements = int(params[0])
    forces_n = np.empty(increments_m.size)
    for k in range(increments_m.size):
        forces_n[k] = update(params, state, increments_m[k], steps_s[k])
        for i in range(n_elements):
            elements_peak_n[i] = max(elements_peak_n[i], abs(state[i]))
    return forces_n


def run(config: GmsConfig, increments_m, steps_s=STEP_S, state=None):
    """(forces, final state, peak |F_i|) of ``config`` driven from ``state`` (default relaxed)."""
    increments_m = np.asarray(increments_m, dtype=np.float64)
    steps_s = np.broadcast_to(np.asarray(steps_s, dtype=np.float64), increments_m.shape).copy()
    state = config.relaxed_state() if state is None else state
    peaks_n = np.zeros(config.n_elements)
    forces_n = drive(config.params(), state, increments_m, steps_s, peaks_n)
    return forces_n, state, peaks_n


def element_limits_n(config: GmsConfig) -> np.ndarray:
    """alpha_i max(F_S, F_C): no element force can exceed it (module docstring)."""
    peak_n = max(config.stiction_force_n, config.coulomb_force_n)
    return np.asarray(config.gms_element_fraction) * peak_n


def breakaway_travel_m(config: GmsConfig) -> float:
    """The largest stick travel from F_i = 0 to a limit, max_i alpha_i max(F_S, F_C) / k_i."""
    return float(np.max(element_limits_n(config) / config.gms_element_stiffness_n_per_m))


def legs(points_m, step_m: float) -> np.ndarray:
    """Increments of +-step_m walking from 0 through the points (each a multiple of step_m)."""
    increments, position = [], 0
    for point in np.rint(np.asarray(points_m) / step_m).astype(int):
        increments.append(np.full(abs(point - position), math.copysign(step_m, point - position)))
        position = point
    return np.concatenate(increments)


# --------------------------------------------------------------------------------------------
# 1. Presliding hysteresis: nonlocal memory, wiping out
# --------------------------------------------------------------------------------------------

# On the branch descending from P = 100 um (all elements sliding) reverse at A = 60 um up to
# B = 85 um and back, then go on to Q = -100 um. Break-away displacements of the default
# elements are alpha_i F_S / k_i = 3.75, 10, 22.5, 60 um, so elements 1 and 2 slide within the
# minor loop: it is a real hysteresis loop, not an elastic excursion.
PEAK_M, TURN_A_M, TURN_B_M, END_M = 100e-6, 60e-6, 85e-6, -100e-6
LOOP_STEP_M = 1e-8
LOOP_SPEED_MPS = 1e-6  # v / v_s = 1e-3: quasi-static, the same |v| (hence s(v)) on every leg


def minor_loop_forces(update_kernel, params, state_size):
    """Forces along 0 -> P -> A -> B -> A -> Q and along 0 -> P -> A -> Q; index of A."""
    dt_s = LOOP_STEP_M / LOOP_SPEED_MPS

    def drive_path(points_m):
        increments_m = legs(points_m, LOOP_STEP_M)
        state = np.zeros(state_size)
        return np.array([update_kernel(params, state, dq, dt_s) for dq in increments_m])

    with_loop = drive_path([PEAK_M, TURN_A_M, TURN_B_M, TURN_A_M, END_M])
    without_loop = drive_path([PEAK_M, TURN_A_M, END_M])
    first_a = round((2 * PEAK_M - TURN_A_M) / LOOP_STEP_M) - 1
    loop_steps = 2 * round((TURN_B_M - TURN_A_M) / LOOP_STEP_M)
    return with_loop, without_loop, first_a, loop_steps


def test_minor_loop_closes_and_is_wiped_out():
    # Each element is a stop operator at fixed s, so at A each F_i is back to its value at the
    # first visit and the path beyond A cannot tell the loop happened. The only error is the
    # rounding of the 5000 stick increments of the loop, each <= 2 ulp of |F_i| <= 1.5 N:
    # 5000 * 2 * 1.5 * EPS = 3.3e-12 N.
    config = GmsConfig()
    with_loop, without_loop, first_a, loop_steps = minor_loop_forces(
        update, config.params(), config.state_size()
    )
    tolerance_n = loop_steps * 2.0 * 1.5 * EPS
    loop = with_loop[first_a : first_a + loop_steps + 1]
    # The turning values: stop operators at s = s(v) on the outer branch descending from P,
    # after the 14000 steps to A (rounding 14000 * 2 * 1.5 * EPS = 9.3e-12 N; 1e-11 N).
    stiffness = np.asarray(config.gms_element_stiffness_n_per_m)
    limits_n = np.asarray(config.gms_element_fraction) * stribeck_force_n(
        config.params(), LOOP_SPEED_MPS
    )
    at_a_n = np.maximum(limits_n - stiffness * (PEAK_M - TURN_A_M), -limits_n)
    at_b_n = np.minimum(at_a_n + stiffness * (TURN_B_M - TURN_A_M), limits_n)
    viscous_n = config.viscous_n_s_per_m * LOOP_SPEED_MPS  # arriving at A descending, B rising
    assert loop[0] == pytest.approx(at_a_n.sum() - viscous_n, abs=1e-11)  # -0.60 N
    assert loop.max() == pytest.approx(at_b_n.sum() + viscous_n, abs=1e-11)  # +1.05 N
    assert loop.max() - loop[0] > 1.0  # 1.65 N: elements 1 and 2 slide in the minor loop
    assert abs(loop[-1] - loop[0]) <= tolerance_n  # minor loop closes (measured 0.0 N)
    after_loop = with_loop[first_a + loop_steps :]
    np.testing.assert_allclose(after_loop, without_loop[first_a:], rtol=0.0, atol=tolerance_n)


def test_lugre_does_not_close_the_same_minor_loop():
    # Contrast: LuGre's single bristle state cannot store the reversal points; on the same path
    # it misses A by 0.26 N (measured) and stays off the outer branch after A (GMS: 0).
    config = lugre.LugreConfig()
    with_loop, without_loop, first_a, loop_steps = minor_loop_forces(
        lugre.update, config.params(), 1
    )
    assert abs(with_loop[first_a + loop_steps] - with_loop[first_a]) > 0.1
    after_loop = with_loop[first_a + loop_steps :]
    assert np.max(np.abs(after_loop - without_loop[first_a:])) > 0.1


# --------------------------------------------------------------------------------------------
# 2. Steady sliding: F -> sgn(v) s(v) + sigma_2 v
# --------------------------------------------------------------------------------------------


def steady_force_n(config: GmsConfig, velocity_mps: float) -> float:
    """sgn(v) s(v) + sigma_2 v with s(v) = F_C + (F_S - F_C) exp(-|v/v_s|^delta)."""
    ratio = abs(velocity_mps / config.stribeck_velocity_mps)
    stribeck_n = config.coulomb_force_n + (
        config.stiction_force_n - config.coulomb_force_n
    ) * math.exp(-(ratio**config.stribeck_shape_exponent))
    return math.copysign(stribeck_n, velocity_mps) + config.viscous_n_s_per_m * velocity_mps


@pytest.mark.parametrize('velocity_mps', [1e-4, 1e-3, 1e-2, 1.0, -1e-4, -1e-3, -1e-2, -1.0])
def test_steady_sliding_from_rest_reaches_stribeck_curve(velocity_mps):
    # From rest element i sticks for the travel alpha_i s / k_i (<= 60 um) and then sits at
    # its limit sgn(v) alpha_i s exactly (the fixed point of the slide law): after that travel
    # F is a sum of 4 exactly placed limits, rounding 4 EPS * 1.5 N < 2e-15 N; 1e-14 N.
    config = GmsConfig()
    dq_m = velocity_mps * STEP_S
    n_steps = int(breakaway_travel_m(config) / abs(dq_m)) + 2
    forces_n, _, _ = run(config, np.full(n_steps + 10, dq_m))
    np.testing.assert_allclose(
        forces_n[n_steps:], steady_force_n(config, velocity_mps), rtol=0.0, atol=1e-14
    )


@pytest.mark.parametrize('direction', [1.0, -1.0])
@pytest.mark.parametrize(('from_mps', 'to_mps'), [(1e-2, 1e-4), (1e-4, 1e-2), (3e-3, 1e-3)])
def test_velocity_step_relaxes_exponentially_to_new_stribeck_level(direction, from_mps, to_mps):
    # Every element slides in the same direction with the same rate C / s(v) (the slide law),
    # so the element sum relaxes as one exponential:
    # sum F_i(t) - sgn s2 = sgn (s1 - s2) exp(-C t / s2). The kernel applies exp(-C h / s2)
    # per step, so after k <= 200 steps it differs from the closed form by <= k ulps of
    # |s1 - s2| < 0.5 N: 200 * 0.5 * EPS = 2.2e-14 N; 1e-13 N. The literal slide law
    # sgn(v) C (alpha - F / s) runs away for v < 0 and fails the negative cases.
    config = GmsConfig()
    v1, v2 = direction * from_mps, direction * to_mps
    settle_steps = int(breakaway_travel_m(config) / (from_mps * STEP_S)) + 2
    forces_n, state, _ = run(config, np.full(settle_steps, v1 * STEP_S))
    assert forces_n[-1] == pytest.approx(steady_force_n(config, v1), abs=1e-14)
    forces_n, _, _ = run(config, np.full(200, v2 * STEP_S), state=state)
    params = config.params()
    s1, s2 = stribeck_force_n(params, v1), stribeck_force_n(params, v2)
    times_s = STEP_S * np.arange(1, 201)
    expected_n = direction * (
        s2 + (s1 - s2) * np.exp(-config.gms_attraction_n_per_s * times_s / s2)
    ) + (config.viscous_n_s_per_m * v2)
    np.testing.assert_allclose(forces_n, expected_n, rtol=0.0, atol=1e-13)
    assert abs(forces_n[0] - forces_n[-1]) > 0.1 * abs(s1 - s2)  # the transient is visible


def test_reversal_from_a_higher_stribeck_level_sticks():
    # An element sliding at -alpha F_S (slow), reversed at 0.1 m/s where s = F_C, starts beyond
    # its limit on the far side; it sticks and unloads at k dq until it reaches +alpha s (module
    # docstring). The reading "|F_i| >= alpha_i s: slide" would relax it at C (alpha - F / s)
    # = 2500 N/s instead, 0.025 N per step against the stick's 0.01 N. 100 stick increments
    # round to <= 100 ulps of 1.5 N = 3.3e-14 N; 1e-13 N.
    config = GmsConfig(
        gms_element_stiffness_n_per_m=(1e4,), gms_element_fraction=(1.0,), viscous_n_s_per_m=0.0
    )
    slow_forces_n, state, _ = run(config, np.full(200, -1e-6), 0.1)  # v = -1e-5 m/s
    start_n = slow_forces_n[-1]
    assert start_n == pytest.approx(-stribeck_force_n(config.params(), -1e-5), abs=1e-14)
    forces_n, _, _ = run(config, np.full(100, 1e-6), 1e-5, state=state)  # v = +0.1 m/s
    expected_n = start_n + 1e4 * 1e-6 * np.arange(1, 101)
    np.testing.assert_allclose(forces_n, expected_n, rtol=0.0, atol=1e-13)


# --------------------------------------------------------------------------------------------
# 3. Flat Stribeck curve: Maxwell-slip play operators
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize('attraction_n_per_s', [1e3, 1e12])
@pytest.mark.parametrize(
    ('stiffness_n_per_m', 'fraction'),
    [((2.0e4,), (1.0,)), ((4.0e4, 3.0e4, 2.0e4, 1.0e4), (0.1, 0.2, 0.3, 0.4))],
)
def test_flat_stribeck_curve_reduces_to_maxwell_slip(
    attraction_n_per_s, stiffness_n_per_m, fraction
):
    # F_S = F_C: element i enters the slide at its fixed point alpha_i F_C and stays there, so
    # it is a play operator with lambda_i = k_i and Delta_i = alpha_i F_C / k_i for any C
    # (C = 1e12 N/s is the instantaneous limit: exp(-C h / F_C) underflows to 0). Random
    # motion: legs of 20 steps of up to 0.3 deadband each, random direction or a pause, random
    # h in [0.1, 10] ms. The two kernels round
    # differently (sum of k dq vs k (q - q_i)); each step costs <= 4 ulps of k |q|max, so
    # 2000 * 4 * EPS * k |q|max bounds the difference: 6e-11 to 1e-10 N (measured 1.3e-14 N).
    rng = np.random.default_rng(20250317)
    coulomb_n = 0.8
    config = GmsConfig(
        coulomb_force_n=coulomb_n,
        stiction_force_n=coulomb_n,
        viscous_n_s_per_m=0.0,
        gms_attraction_n_per_s=attraction_n_per_s,
        gms_element_stiffness_n_per_m=stiffness_n_per_m,
        gms_element_fraction=fraction,
    )
    deadband_m = np.asarray(fraction) * coulomb_n / np.asarray(stiffness_n_per_m)
    n_steps = 2000
    increments_m = rng.uniform(0.0, 0.3, n_steps) * deadband_m.max()
    increments_m *= rng.integers(-1, 2, n_steps // 20).repeat(20)  # legs of 20, pauses
    steps_s = rng.uniform(1e-4, 1e-2, n_steps)
    forces_n, _, _ = run(config, increments_m, steps_s)

    reference = maxwell_slip.MaxwellSlipConfig(
        element_stiffness_n_per_m=stiffness_n_per_m, element_deadband_m=tuple(deadband_m)
    )
    params, state = reference.params(), reference.relaxed_state()
    expected_n = np.array(
        [
            maxwell_slip.update(params, state, dq, dt)
            for dq, dt in zip(increments_m, steps_s, strict=True)
        ]
    )
    reach_m = np.max(np.abs(np.cumsum(increments_m)))
    tolerance_n = n_steps * 4.0 * EPS * max(stiffness_n_per_m) * reach_m
    np.testing.assert_allclose(forces_n, expected_n, rtol=0.0, atol=tolerance_n)
    assert np.ptp(expected_n) > coulomb_n  # the motion crosses the loop, not only presliding


# --------------------------------------------------------------------------------------------
# 4. Stability at h = 1 ms
# --------------------------------------------------------------------------------------------

STABILITY_CONFIGS = [
    GmsConfig(),
    GmsConfig(viscous_n_s_per_m=0.0, gms_attraction_n_per_s=1e12),
    GmsConfig(coulomb_force_n=2.0, stiction_force_n=0.5, stribeck_shape_exponent=0.5),
]


@pytest.mark.parametrize('config', STABILITY_CONFIGS)
def test_large_random_velocities_keep_element_forces_bounded(config):
    # 1e5 steps of 1 ms with |v| log-uniform in [1e-6, 1e4] m/s, random signs, 10 % pauses.
    # Every update is a convex combination or a stick move that stops at the limit, so
    # |F_i| <= alpha_i max(F_S, F_C) up to the rounding of the last combination (4 ulps).
    rng = np.random.default_rng(7)
    n_steps = 100_000
    increments_m = rng.choice([-1.0, 1.0], n_steps) * 10.0 ** rng.uniform(-9.0, 1.0, n_steps)
    increments_m[rng.random(n_steps) < 0.1] = 0.0
    forces_n, state, peaks_n = run(config, increments_m)
    assert np.all(np.isfinite(forces_n)) and np.all(np.isfinite(state))
    assert np.all(peaks_n <= element_limits_n(config) * (1.0 + 4.0 * EPS))
    elements_n = forces_n - config.viscous_n_s_per_m * increments_m / STEP_S
    bound_n = max(config.stiction_force_n, config.coulomb_force_n)
    assert np.max(np.abs(elements_n)) <= bound_n * (1.0 + 1e-12)
    assert np.max(peaks_n / element_limits_n(config)) > 0.9  # limits approached (0.986-1)


@njit
def mass_spring_run(params, a_d, b_d, forcing_n, step_s, elements_peak_n):
    """Exact ZOH steps of M x'' = u - K x - c x' - F with F held over the step (as the plant
    does), friction advanced by each step's displacement; (max |x|, max |v_mean|)."""
    n_elements = int(params[0])
    state = np.zeros(2 * n_elements)
    position, velocity, friction_n = 0.0, 0.0, 0.0
    position_peak, velocity_peak = 0.0, 0.0
    for k in range(forcing_n.size):
        net_n = forcing_n[k] - friction_n
        new_position = a_d[0, 0] * position + a_d[0, 1] * velocity + b_d[0] * net_n
        velocity = a_d[1, 0] * position + a_d[1, 1] * velocity + b_d[1] * net_n
        dq = new_position - position
        position = new_position
        friction_n = update(params, state, dq, step_s)
        position_peak = max(position_peak, abs(position))
        velocity_peak = max(velocity_peak, abs(dq / step_s))
        for i in range(n_elements):
            elements_peak_n[i] = max(elements_peak_n[i], abs(state[i]))
    return position_peak, velocity_peak


@pytest.mark.parametrize('config', STABILITY_CONFIGS)
def test_mass_spring_with_gms_is_bounded_at_1_ms(config):
    # M = 1 kg, K = 1 N/m, c = 2 N s/m (critically damped: impulse response t exp(-t) >= 0 with
    # integral 1/K), 100 s at h = 1 ms, u = 3 sin(0.2 pi t) + white noise (sd 1 N): stick-slip at
    # every reversal. With the net force held over each step the ZOH kernel is >= 0 too, so
    # |x| <= max |u - F| / K <= (max |u| + max(F_S, F_C) + sigma_2 max |v|) / K.
    mass_kg, spring_n_per_m, damping_n_s_per_m = 1.0, 1.0, 2.0
    a = np.array([[0.0, 1.0], [-spring_n_per_m / mass_kg, -damping_n_s_per_m / mass_kg]])
    augmented = np.zeros((3, 3))
    augmented[:2, :2], augmented[1, 2] = a, 1.0 / mass_kg
    discrete = expm(augmented * STEP_S)
    a_d, b_d = discrete[:2, :2].copy(), discrete[:2, 2].copy()
    rng = np.random.default_rng(11)
    times_s = STEP_S * np.arange(100_000)
    forcing_n = 3.0 * np.sin(0.2 * math.pi * times_s) + rng.standard_normal(times_s.size)
    peaks_n = np.zeros(config.n_elements)
    position_peak_m, velocity_peak_mps = mass_spring_run(
        config.params(), a_d, b_d, forcing_n, STEP_S, peaks_n
    )
    friction_peak_n = max(config.stiction_force_n, config.coulomb_force_n)
    bound_m = (
        np.max(np.abs(forcing_n)) + friction_peak_n + config.viscous_n_s_per_m * velocity_peak_mps
    ) / spring_n_per_m
    assert math.isfinite(position_peak_m) and position_peak_m <= bound_m
    assert position_peak_m > 0.4  # it does slide (measured 0.50 to 1.38 m)
    assert np.all(peaks_n <= element_limits_n(config) * (1.0 + 4.0 * EPS))


# --------------------------------------------------------------------------------------------
# 5. Config validation
# --------------------------------------------------------------------------------------------


def test_config_layout():
    config = GmsConfig()
    assert config.model == 'gms'
    np.testing.assert_array_equal(
        config.params(),
        [4, 1.0, 1.5, 1e-3, 2.0, 0.4, 1e3, 4e4, 3e4, 2e4, 1e4, 0.1, 0.2, 0.3, 0.4],
    )
    np.testing.assert_array_equal(config.relaxed_state(0.3), np.zeros(8))
    assert config.force_bound_n() == math.inf  # sigma_2 v is unbounded
    assert GmsConfig(viscous_n_s_per_m=0.0).force_bound_n() == 1.5
    assert sum(config.gms_element_stiffness_n_per_m) == 1e5  # LuGre's bristle stiffness


@pytest.mark.parametrize(
    ('settings_', 'field'),
    [
        ({'gms_element_fraction': (0.5, 0.5)}, 'gms_element_fraction'),  # 2 for 4 elements
        ({'gms_element_fraction': (0.1, 0.2, 0.3, 0.3)}, 'gms_element_fraction'),  # sum 0.9
        ({'gms_element_fraction': (0.1, 0.2, 0.3, 0.4 + 1e-8)}, 'gms_element_fraction'),
        ({'gms_element_fraction': (0.0, 0.3, 0.3, 0.4)}, 'gms_element_fraction'),
        ({'gms_element_fraction': (-0.1, 0.4, 0.3, 0.4)}, 'gms_element_fraction'),
        ({'gms_element_stiffness_n_per_m': ()}, 'gms_element_stiffness_n_per_m'),
        (
            {'gms_element_stiffness_n_per_m': (1e4, -1e4, 1e4, 1e4)},
            'gms_element_stiffness_n_per_m',
        ),
        ({'gms_element_stiffness_n_per_m': 'stiff'}, 'gms_element_stiffness_n_per_m'),
        ({'coulomb_force_n': -1.0}, 'coulomb_force_n'),
        ({'stiction_force_n': 0.0}, 'stiction_force_n'),
        ({'stribeck_velocity_mps': 0.0}, 'stribeck_velocity_mps'),
        ({'stribeck_shape_exponent': -2.0}, 'stribeck_shape_exponent'),
        ({'viscous_n_s_per_m': -0.1}, 'viscous_n_s_per_m'),
        ({'gms_attraction_n_per_s': 0.0}, 'gms_attraction_n_per_s'),
        ({'gms_attraction_n_per_s': math.inf}, 'gms_attraction_n_per_s'),
        ({'gms_attraction_n_per_s': math.nan}, 'gms_attraction_n_per_s'),
    ],
)
def test_invalid_settings_name_the_field(settings_, field):
    with pytest.raises(ConfigError) as error:
        GmsConfig(**settings_)
    assert error.value.field == field


def test_fraction_sum_tolerance_and_conversion():
    # Decimal fractions rarely sum to exactly 1 in binary; 1e-10 off is accepted.
    config = GmsConfig(
        gms_element_stiffness_n_per_m=[1, 2, 3], gms_element_fraction=[0.7, 0.2, 0.1 + 1e-10]
    )
    assert config.gms_element_stiffness_n_per_m == (1.0, 2.0, 3.0)
    assert config.state_size() == 6


# --------------------------------------------------------------------------------------------
# 6. Properties on random motion
# --------------------------------------------------------------------------------------------


@st.composite
def gms_configs(draw):
    n_elements = draw(st.integers(1, 5))
    weights = np.array(
        draw(st.lists(st.floats(0.05, 1.0), min_size=n_elements, max_size=n_elements))
    )
    return GmsConfig(
        coulomb_force_n=draw(st.floats(0.1, 10.0)),
        stiction_force_n=draw(st.floats(0.1, 10.0)),
        stribeck_velocity_mps=draw(st.floats(1e-5, 1e-1)),
        stribeck_shape_exponent=draw(st.floats(0.5, 3.0)),
        viscous_n_s_per_m=draw(st.floats(0.0, 1.0)),
        gms_attraction_n_per_s=draw(st.floats(1.0, 1e7)),
        gms_element_stiffness_n_per_m=tuple(
            draw(st.lists(st.floats(1e2, 1e6), min_size=n_elements, max_size=n_elements))
        ),
        gms_element_fraction=tuple(weights / weights.sum()),
    )


@PROPERTY_SETTINGS
@given(
    config=gms_configs(),
    waypoints=st.lists(st.floats(-3.0, 3.0), min_size=1, max_size=8),
    counts=st.lists(st.integers(0, 30), min_size=8, max_size=8),
    step_s=st.floats(1e-5, 1e-2),
    small_step_s=st.floats(1e-12, 1e-7),
    small_velocity_mps=st.floats(-10.0, 10.0),
)
def test_random_motion_bounded_and_continuous(
    config, waypoints, counts, step_s, small_step_s, small_velocity_mps
):
    # Waypoints in units of the largest break-away travel alpha_i max(F_S, F_C) / k_i, so the
    # motion mixes presliding and sliding; count 0 is a pause of one zero increment.
    limits_n = element_limits_n(config)
    stiffness = np.asarray(config.gms_element_stiffness_n_per_m)
    scale_m = breakaway_travel_m(config)
    increments, position = [], 0.0
    for target, count in zip(waypoints, counts, strict=False):
        target_m = target * scale_m
        increments.extend([0.0] if count == 0 else [(target_m - position) / count] * count)
        position = target_m if count else position
    forces_n, state, peaks_n = run(config, increments, step_s)
    assert np.all(np.isfinite(forces_n))
    assert np.all(peaks_n <= limits_n * (1.0 + 4.0 * EPS))

    # One small increment: a stick move changes F_i by k_i |dq|, a slide step by
    # |F_i - F_eq| (1 - exp(-C dt / s)) <= alpha_i C dt (1 + max/min(F_S, F_C)); both -> 0.
    params = config.params()
    before_n = at_rest(params, state)
    dq_m = small_velocity_mps * small_step_s
    force_n = update(params, state, dq_m, small_step_s)
    after_n = at_rest(params, state)
    assert force_n == after_n + config.viscous_n_s_per_m * (dq_m / small_step_s)
    ratio = max(config.stiction_force_n, config.coulomb_force_n) / min(
        config.stiction_force_n, config.coulomb_force_n
    )
    jump_bound_n = stiffness.sum() * abs(dq_m) + (
        config.gms_attraction_n_per_s * small_step_s * (1.0 + ratio)
    )
    rounding_n = 4.0 * config.n_elements * EPS * limits_n.sum()
    assert abs(after_n - before_n) <= jump_bound_n + rounding_n


@PROPERTY_SETTINGS
@given(config=gms_configs(), dq_m=st.floats(-1e-3, 1e-3), step_s=st.floats(1e-5, 1e-2))
def test_zero_increment_changes_nothing(config, dq_m, step_s):
    params, state = config.params(), config.relaxed_state()
    update(params, state, dq_m, step_s)
    held = state.copy()
    assert update(params, state, 0.0, step_s) == at_rest(params, state)
    np.testing.assert_array_equal(state, held)
