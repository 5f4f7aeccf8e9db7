"""Tests of the sampled plants, Eqs. (1)-(5), (12)-(17) and Section VI, against analytic results.

References: closed-form step responses of M q'' + C q' + K q = F, a high-order ODE solver
(DOP853) for the 2-DOF chain, Taylor expansions of the sampled Markov parameters, and the
continuous energy balance dE/dt = -(dissipated power) <= 0. Tolerances are justified where
they are used.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rcac_friction_ros.core.friction import FrictionConfigBase, friction_config
from rcac_friction_ros.core.plant import (
    Plant,
    PlantConfig,
    continuous_model,
    control_period_model,
    discretise,
    markov_parameters,
    plant_step,
)

pytestmark = pytest.mark.numerical

NO_FRICTION = friction_config()
H_S = 1.0e-3  # the paper's sample period h (s)


def one_dof(damping: float = 2.0, **overrides) -> PlantConfig:
    """M = 1 kg, K = 1 N/m, no friction unless overridden."""
    fields = dict(masses_kg=(1.0,), spring_stiffness_n_per_m=1.0, damping_n_s_per_m=damping)
    fields.update(overrides)
    return PlantConfig(**fields)


# Distinct values so that a swapped M1/M2 or K/C in the model cannot go unnoticed.
M1_KG, M2_KG, K_N_PER_M, C_N_S_PER_M = 1.5, 0.7, 2.3, 0.4


def two_dof(**overrides) -> PlantConfig:
    fields = dict(
        masses_kg=(M1_KG, M2_KG),
        spring_stiffness_n_per_m=K_N_PER_M,
        damping_n_s_per_m=C_N_S_PER_M,
        friction=(NO_FRICTION, NO_FRICTION),
    )
    fields.update(overrides)
    return PlantConfig(**fields)


def step_response_m(mass, damping, stiffness, force_n, times_s) -> np.ndarray:
    """q(t) of M q'' + C q' + K q = F from rest (underdamped or critically damped)."""
    omega_n = math.sqrt(stiffness / mass)
    zeta = damping / (2.0 * math.sqrt(stiffness * mass))
    static = force_n / stiffness
    if zeta == 1.0:
        return static * (1.0 - np.exp(-omega_n * times_s) * (1.0 + omega_n * times_s))
    assert zeta < 1.0
    root = math.sqrt(1.0 - zeta * zeta)
    omega_d = omega_n * root
    decay = np.exp(-zeta * omega_n * times_s)
    return static * (
        1.0 - decay * (np.cos(omega_d * times_s) + zeta / root * np.sin(omega_d * times_s))
    )


def run(plant: Plant, forces_n) -> np.ndarray:
    """State x(k), k = 0..n, under the force sequence; row 0 is the state before any step."""
    states = [plant.state.copy()]
    for force in forces_n:
        plant.step(force)
        states.append(plant.state.copy())
    return np.array(states)


# ---------------------------------------------------------------- linear part, 1-DOF


@pytest.mark.parametrize('damping', [1.0, 2.0], ids=['underdamped', 'critical'])
def test_zoh_sampling_is_exact_for_a_constant_force(damping):
    # ZOH sampling is the exact solution map for a force held over the sample, so the only
    # error is rounding. (a) Per-step rounding of ~1e-16 m is forgotten only at the rate
    # 1 - |eig A| = zeta omega_n h = 5e-4, so it accumulates over ~2000 steps: ~2e-13 m.
    # (b) The computed A, B carry relative errors of ~1e-16, which move the fixed point
    # (I - A)^-1 B F by ~1e-16 / |I - A| = 1e-16 / (h |Ac|) ~ 1e-13 m. Measured: 4e-14 m
    # (C = 1), 1.3e-14 m (C = 2). Tolerance 1e-12 m on q ~ 1 m, ~10x the estimate.
    force_n, n_steps = 1.0, 10_000
    states = run(Plant(one_dof(damping, discretisation='zoh')), [force_n] * n_steps)
    times_s = np.arange(n_steps + 1) * H_S
    expected = step_response_m(1.0, damping, 1.0, force_n, times_s)
    assert np.max(np.abs(states[:, 0] - expected)) < 1e-12


@pytest.mark.parametrize('damping', [1.0, 2.0], ids=['underdamped', 'critical'])
def test_forward_euler_converges_with_order_one_in_the_substeps(damping):
    # Eqs. (12)-(17) with h / substeps: global error O(h / substeps). Measured max errors over
    # 10 s: 3.9e-4 .. 2.4e-5 m (C = 1), 1.5e-4 .. 9.7e-6 m (C = 2), each halving exactly.
    force_n, n_steps = 1.0, 10_000
    times_s = np.arange(n_steps + 1) * H_S
    expected = step_response_m(1.0, damping, 1.0, force_n, times_s)
    errors = []
    for substeps in (1, 2, 4, 8, 16):
        config = one_dof(damping, discretisation='euler', substeps=substeps)
        states = run(Plant(config), [force_n] * n_steps)
        errors.append(np.max(np.abs(states[:, 0] - expected)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 0.9) & (orders < 1.1)), orders
    assert 1e-5 < errors[0] < 1e-3  # h = 1 ms: O(h) error well above rounding


# ---------------------------------------------------------------- 2-DOF chain, Section VI


def test_continuous_chain_matches_the_hand_written_equations():
    # wall-(K, C)-M1-(K, C)-M2, force F on M1 (x = [q1, v1, q2, v2]):
    #   M1 v1' = -K q1 - C v1 + K (q2 - q1) + C (v2 - v1) + F1
    #   M2 v2' = -K (q2 - q1) - C (v2 - v1) + F2
    m1, m2, k, c = M1_KG, M2_KG, K_N_PER_M, C_N_S_PER_M
    expected_a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-2.0 * k / m1, -2.0 * c / m1, k / m1, c / m1],
            [0.0, 0.0, 0.0, 1.0],
            [k / m2, c / m2, -k / m2, -c / m2],
        ]
    )
    expected_b = np.array([[0.0, 0.0], [1.0 / m1, 0.0], [0.0, 0.0], [0.0, 1.0 / m2]])
    a_c, b_c = continuous_model(two_dof())
    np.testing.assert_allclose(a_c, expected_a, rtol=1e-15, atol=0.0)
    np.testing.assert_allclose(b_c, expected_b, rtol=1e-15, atol=0.0)
    # and the 1-DOF case is Eq. (4)
    a_1, b_1 = continuous_model(one_dof(3.0, masses_kg=(2.0,), spring_stiffness_n_per_m=5.0))
    np.testing.assert_allclose(a_1, [[0.0, 1.0], [-2.5, -1.5]], rtol=1e-15)
    np.testing.assert_allclose(b_1, [[0.0], [0.5]], rtol=1e-15)


def test_zoh_chain_matches_an_ode_solver_under_a_constant_force():
    # DOP853 with rtol 1e-11 has a global error of a few 1e-11 on O(1) states (measured
    # 3.4e-11); the ZOH map is exact to ~1e-13 (see the 1-DOF test). Tolerance 1e-9. At
    # rtol 1e-13 the difference falls below 1e-11: the residual is the solver's, not ZOH's.
    force_n, n_steps = 1.0, 10_000
    config = two_dof(discretisation='zoh')
    states = run(Plant(config), [force_n] * n_steps)
    a_c, b_c = continuous_model(config)
    times_s = np.arange(n_steps + 1) * H_S
    for rtol, tolerance in ((1e-11, 1e-9), (1e-13, 1e-11)):
        solution = solve_ivp(
            lambda _t, x: a_c @ x + b_c[:, 0] * force_n,
            (0.0, times_s[-1]),
            np.zeros(4),
            method='DOP853',
            rtol=rtol,
            atol=1e-15,
            t_eval=times_s,
        )
        assert solution.success
        assert np.max(np.abs(solution.y.T - states)) < tolerance
    # static deflection: q1 = q2 = F / K (the second link carries no load)
    np.testing.assert_allclose(
        np.linalg.solve(-a_c, b_c[:, 0] * force_n)[0::2], [force_n / K_N_PER_M] * 2, rtol=1e-14
    )


# ---------------------------------------------------------------- Markov parameters


def test_euler_one_dof_markov_parameters():
    # A = I + h Ac, B = h Bc = [0; h/M] (Eq. (15)): H1 = [1 0] B = 0,
    # H2 = [1 0] A B = [1 h] [0; h/M] = h^2 / M, exactly (rounding only).
    mass = 2.0
    markov = markov_parameters(one_dof(3.0, masses_kg=(mass,), discretisation='euler'), 3)
    assert markov[0] == 0.0
    assert markov[1] == pytest.approx(H_S**2 / mass, rel=1e-12)


@pytest.mark.parametrize('step_s', [1e-2, 1e-3, 1e-4])
def test_zoh_one_dof_first_markov_parameter(step_s):
    # H1 = [1 0] int_0^h exp(Ac s) ds Bc = sum_k Cc Ac^k Bc h^(k+1) / (k+1)!
    #    = h^2 / (2M) - C h^3 / (6 M^2) + (C^2 / M^3 - K / M^2) h^4 / 24 + O(h^5),
    # since Cc Bc = 0, Cc Ac Bc = 1/M, Cc Ac^2 Bc = -C/M^2, Cc Ac^3 Bc = C^2/M^3 - K/M^2.
    # Relative degree 1 (H1 != 0), unlike Euler's 2. Checked term by term: the leading term
    # to O(h) relative, and the remainder after three terms is O(h^5), i.e. relative O(h^3).
    mass, damping, stiffness = 2.0, 3.0, 5.0
    config = one_dof(
        damping,
        masses_kg=(mass,),
        spring_stiffness_n_per_m=stiffness,
        sample_period_s=step_s,
        discretisation='zoh',
    )
    h1 = markov_parameters(config, 1)[0]
    leading = step_s**2 / (2.0 * mass)
    second = -damping * step_s**3 / (6.0 * mass**2)
    third = (damping**2 / mass**3 - stiffness / mass**2) * step_s**4 / 24.0
    assert h1 == pytest.approx(leading, rel=2.0 * step_s)  # C/M h / 3 = 0.5 h
    assert (h1 - leading) / second == pytest.approx(1.0, rel=step_s)  # (C/M - K/C) h / 4
    # remainder O(h^5) = O(h) of the third term (measured 0.033 of it at h = 1e-2)
    assert abs(h1 - leading - second - third) < 10.0 * step_s * abs(third) + 1e-16 * leading


def test_euler_two_dof_markov_parameters():
    # A = I + h Ac, B = h Bc e1 = [0, h/M1, 0, 0]^T, output q2 (row [0 0 1 0]).
    #   H1 = q2 of B = 0.
    #   AB = B + h Ac B: q2 of AB = 0 + h (v2 of B) = 0, v2 of AB = 0 + h (C/M2)(h/M1),
    #   because the only term of v2' that sees v1 is the damper, C (v1 - v2) / M2; the
    #   spring K (q1 - q2) / M2 sees q1, which B leaves at 0. So H2 = 0, and
    #   H3 = q2 of A (AB) = q2 of AB + h (v2 of AB) = h^3 C / (M1 M2)  (C, not K).
    # The spring enters one step later, at H4 (checked: K changes H4, not H3).
    config = two_dof(discretisation='euler')
    markov = markov_parameters(config, 4)
    assert markov[0] == 0.0 and markov[1] == 0.0
    assert markov[2] == pytest.approx(H_S**3 * C_N_S_PER_M / (M1_KG * M2_KG), rel=1e-12)
    stiffer = markov_parameters(two_dof(discretisation='euler', spring_stiffness_n_per_m=9.0), 4)
    assert stiffer[2] == pytest.approx(markov[2], rel=1e-12)
    assert abs(stiffer[3] - markov[3]) > 1e-3 * abs(markov[3])


@pytest.mark.parametrize('step_s', [1e-2, 1e-3, 1e-4])
def test_zoh_two_dof_has_relative_degree_one(step_s):
    # Continuous Markov parameters of F on M1 -> q2: Cc Bc = Cc Ac Bc = 0,
    # Cc Ac^2 Bc = v2'(0+) = C / (M1 M2) (impulse: v1 = 1/M1, damper), and
    # Cc Ac^3 Bc = v2''(0+) = [K v1 + C (v1' - v2')] / M2 = [K - C^2 (2/M1 + 1/M2)] / (M1 M2)
    # with v1' = -2C/M1^2, v2' = C/(M1 M2). Hence
    # H1 = h^3 C / (6 M1 M2) + h^4 [K - C^2 (2/M1 + 1/M2)] / (24 M1 M2) + O(h^5): nonzero, so
    # relative degree 1, with a first Markov parameter 1/6 of Euler's H3.
    m1, m2, k, c = M1_KG, M2_KG, K_N_PER_M, C_N_S_PER_M
    h1 = markov_parameters(two_dof(discretisation='zoh', sample_period_s=step_s), 1)[0]
    leading = step_s**3 * c / (6.0 * m1 * m2)
    second = step_s**4 * (k - c * c * (2.0 / m1 + 1.0 / m2)) / (24.0 * m1 * m2)
    assert h1 > 0.0
    assert h1 == pytest.approx(leading, rel=2.0 * step_s)  # second / leading = 1.16 h
    assert (h1 - leading) / second == pytest.approx(1.0, rel=10.0 * step_s)


@pytest.mark.parametrize('discretisation', ['euler', 'zoh'])
@pytest.mark.parametrize('config_maker', [one_dof, two_dof], ids=['1dof', '2dof'])
def test_control_period_model_is_the_plant_composed_decimation_times(config_maker, discretisation):
    decimation, substeps = 4, 3
    config = config_maker(discretisation=discretisation, substeps=substeps)
    a_c, b_c = continuous_model(config)
    a_sub, b_sub = discretise(a_c, b_c, H_S / substeps, discretisation)
    a_step, b_step, c_out = control_period_model(config, decimation)
    # x((k+1) d h) = A^n x + sum_{i<n} A^i B u with n = d * substeps sub-steps
    n_fine = decimation * substeps
    np.testing.assert_allclose(a_step, np.linalg.matrix_power(a_sub, n_fine), rtol=1e-12)
    expected_b = sum(np.linalg.matrix_power(a_sub, i) @ b_sub[:, :1] for i in range(n_fine))
    np.testing.assert_allclose(b_step, expected_b, rtol=1e-12, atol=1e-18)
    if discretisation == 'zoh':  # ZOH composes exactly: it is ZOH at d h
        a_long, b_long = discretise(a_c, b_c, decimation * H_S, 'zoh')
        np.testing.assert_allclose(a_step, a_long, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(b_step, b_long[:, :1], rtol=1e-10, atol=1e-18)
    # and its Markov parameters are what Plant.step produces: a unit force held over the
    # first control period, then zero, sampled every d samples.
    count = 6
    forces = [1.0] * decimation + [0.0] * (decimation * (count - 1))
    states = run(Plant(config), forces)
    impulse = states[decimation::decimation, 2 * (config.n_masses - 1)]
    np.testing.assert_allclose(
        impulse, markov_parameters(config, count, decimation), rtol=1e-9, atol=1e-22
    )
    assert c_out.shape == (1, 2 * config.n_masses)


# ---------------------------------------------------------------- friction coupling


def sine_force_run(friction: FrictionConfigBase, substeps: int, duration_s: float) -> np.ndarray:
    """[q, Ff] at every sample of the 1-DOF paper plant (C = 2) under F = 3 sin(t) N."""
    plant = Plant(one_dof(2.0, substeps=substeps, friction=(friction,)))
    n_steps = int(round(duration_s / H_S))
    out = np.zeros((n_steps + 1, 2))
    for k in range(n_steps):
        out[k + 1, 0] = plant.step(3.0 * math.sin(k * H_S))[0]
        out[k + 1, 1] = plant.friction_forces_n[0]
    return out


def test_maxwell_slip_coupling_converges_with_the_substeps():
    # Maxwell-slip is rate independent and exact for any increment; the only coupling error
    # is that the friction force is held over a sub-step from its value at the sub-step's
    # start, O(h / substeps). Successive differences must therefore halve (order 1). The force
    # (3 N) exceeds the paper's total element capacity sum lambda_i Delta_i = 1.05 N, so every
    # element slips. Measured: 1.0e-4, 5.0e-5, 2.5e-5, 1.25e-5 m.
    friction = friction_config(model='maxwell_slip')
    runs = [sine_force_run(friction, substeps, 10.0) for substeps in (1, 2, 4, 8, 16)]
    positions = np.array([out[:, 0] for out in runs])
    differences = np.max(np.abs(np.diff(positions, axis=0)), axis=1)
    assert np.all(differences[1:] < differences[:-1])
    orders = np.log2(differences[:-1] / differences[1:])
    assert np.all((orders > 0.9) & (orders < 1.1)), orders
    assert differences[0] < 1e-3  # 1 ms sampling is already accurate to 0.1 mm


def test_lugre_at_one_millisecond_is_stable_and_agrees_with_substepping():
    # The bristles are stiff (sigma1 = 1e5 N/m, sigma2 = 316 N s/m on M = 1 kg, i.e.
    # h sqrt(sigma1/M) = 0.32 and h sigma2 / M = 0.32 at h = 1 ms, inside the stability
    # limit ~2 of the explicit force coupling) but the exponential bristle update is exact for
    # a constant velocity. Stable: the force stays within fs = 1.5 N (plus the viscous
    # sigma3 |v| ~ 0.2 N; measured max 1.374 N). Agreement: the coupling error is first
    # order in h / substeps, so q(1) - q(10) ~ 0.9 x (the 1-sub-step error) and q(10) - q(100)
    # must be ~10x smaller (measured 1.6e-4 m and 1.8e-5 m on a 0.9 m motion over 5 s).
    # Tolerance: 5e-4 of the motion amplitude, 3x the measured value.
    friction = friction_config(model='lugre')
    runs = {substeps: sine_force_run(friction, substeps, 5.0) for substeps in (1, 10, 100)}
    for out in runs.values():
        assert np.all(np.isfinite(out))
        assert np.max(np.abs(out[:, 1])) < 1.5 + 0.4 * 1.0  # fs + sigma3 |v|max, v < 1 m/s
    amplitude = np.max(np.abs(runs[100][:, 0]))
    assert 0.5 < amplitude < 1.5
    coarse = np.max(np.abs(runs[1][:, 0] - runs[10][:, 0]))
    fine = np.max(np.abs(runs[10][:, 0] - runs[100][:, 0]))
    assert coarse < 5e-4 * amplitude
    assert fine < 0.2 * coarse


# ---------------------------------------------------------------- Plant object


def test_plant_step_is_the_kernel_and_deterministic():
    config = two_dof(
        discretisation='zoh',
        substeps=3,
        friction=(friction_config(model='lugre'), friction_config(model='dahl')),
    )
    forces = 2.0 * np.sin(np.arange(500) * 0.01)
    plant = Plant(config)
    twin = Plant(config)
    # the kernel on independent copies of the arrays
    copies = {
        name: value.copy() if isinstance(value, np.ndarray) else value
        for name, value in plant.kernel_arrays._asdict().items()
    }
    arrays = type(plant.kernel_arrays)(**copies)
    state, friction_states = arrays.state, arrays.friction_states
    friction_forces = arrays.friction_forces_n
    assert arrays.sub_step_s == H_S / 3 and arrays.substeps == config.substeps
    for force in forces:
        positions = plant.step(force)
        twin.step(force)
        plant_step(arrays, float(force))
        assert np.array_equal(positions, state[0::2])
    assert np.array_equal(plant.state, state)
    assert np.array_equal(plant.friction_forces_n, friction_forces)
    assert np.array_equal(plant.friction_states, friction_states)
    assert np.array_equal(twin.state, plant.state)
    assert np.any(plant.friction_forces_n != 0.0)


def test_reset_restores_the_rest_state():
    config = one_dof(friction=(friction_config(model='maxwell_slip'),), substeps=2)
    plant = Plant(config)
    fresh = Plant(config)
    first = run(plant, [3.0] * 300)
    assert np.any(plant.friction_states != fresh.friction_states)
    plant.reset()
    assert np.array_equal(plant.state, np.zeros(2))
    assert np.array_equal(plant.friction_forces_n, np.zeros(1))
    assert np.array_equal(plant.friction_states, fresh.friction_states)
    assert np.array_equal(run(plant, [3.0] * 300), first)


@pytest.mark.parametrize(
    ('overrides', 'pattern'),
    [
        ({'masses_kg': (-1.0,)}, r'masses_kg = \(-1\.0,\) is invalid: allowed .*each > 0'),
        ({'masses_kg': (0.0,)}, r'masses_kg .* allowed 1\.\.100 values, each > 0'),
        ({'masses_kg': (1.0,) * 101}, r'masses_kg .* allowed 1\.\.100 values'),
        ({'masses_kg': (1.0, 1.0)}, r'friction is invalid, 1 models: allowed one per mass \(2\)'),
        ({'friction': (NO_FRICTION, NO_FRICTION)}, r'friction .* 2 models: .*one per mass \(1\)'),
        (
            {'actuated_mass': 2},
            r'actuated_mass = 2 is invalid: allowed 1\.\.1 \(one of the masses',
        ),
        ({'performance_mass': -1}, r'performance_mass = -1 is invalid: allowed integer 0\.\.1000'),
        ({'substeps': 0}, r'substeps = 0 is invalid: allowed integer 1\.\.100000'),
        ({'substeps': 2.5}, r'substeps = 2\.5 is invalid: allowed integer 1\.\.100000'),
        ({'substeps': True}, r'substeps = True is invalid: allowed integer'),
        ({'discretisation': 'rk4'}, r"discretisation = 'rk4' is invalid: allowed euler, zoh"),
        ({'sample_period_s': 0.0}, r'sample_period_s = 0\.0 is invalid: allowed > 0'),
        ({'damping_n_s_per_m': -1.0}, r'damping_n_s_per_m = -1\.0 is invalid: allowed >= 0'),
        ({'spring_stiffness_n_per_m': math.inf}, r'spring_stiffness_n_per_m = inf .* >= 0'),
    ],
)
def test_invalid_configs_name_the_key_and_the_allowed_range(overrides, pattern):
    with pytest.raises(ValueError, match=pattern):
        PlantConfig(**overrides)


def test_discretise_rejects_an_unknown_method():
    a_c, b_c = continuous_model(one_dof())
    with pytest.raises(ValueError, match=r"method = 'rk4' is invalid: allowed euler, zoh"):
        discretise(a_c, b_c, H_S, 'rk4')


# ---------------------------------------------------------------- energy


def mechanical_energy_j(config: PlantConfig, states: np.ndarray) -> np.ndarray:
    """Kinetic plus spring energy of the chain at each state row (J)."""
    masses = np.asarray(config.masses_kg)
    positions, velocities = states[:, 0::2], states[:, 1::2]
    kinetic = 0.5 * (velocities**2) @ masses
    stretch = np.diff(positions, axis=1, prepend=0.0)  # wall link, then M1-M2 link
    return kinetic + 0.5 * config.spring_stiffness_n_per_m * np.sum(stretch**2, axis=1)


@pytest.mark.parametrize('config_maker', [one_dof, two_dof], ids=['1dof', '2dof'])
def test_zoh_energy_never_increases_without_control(config_maker):
    # ZOH samples the continuous trajectory exactly, along which dE/dt = -C sum(link
    # velocity^2) <= 0. The true decrease per step stays above ~1e-10 E here; rounding of E
    # is a few ulps, so E(k+1) <= E(k) (1 + 1e-14) is a strict test.
    config = config_maker(damping_n_s_per_m=1.0, discretisation='zoh')
    plant = Plant(config)
    plant.state[0::2] = np.linspace(1.0, 0.5, config.n_masses)
    states = run(plant, [0.0] * 20_000)
    energy = mechanical_energy_j(config, states)
    assert np.all(energy[1:] <= energy[:-1] * (1.0 + 1e-14))
    assert energy[-1] < 0.1 * energy[0]


def test_euler_energy_grows_without_damping():
    # Counterexample for the paper's Euler sampling: with C = 0, A = [[1, h], [-h K/M, 1]]
    # gives K q'^2 + M v'^2 = (1 + h^2 K / M)(K q^2 + M v^2) exactly, while the continuous
    # energy is constant. ZOH keeps it constant to rounding.
    growth = 1.0 + H_S**2 * 1.0 / 1.0
    for discretisation, factor in (('euler', growth), ('zoh', 1.0)):
        config = one_dof(0.0, discretisation=discretisation)
        plant = Plant(config)
        plant.state[:] = [1.0, 0.0]
        energy = mechanical_energy_j(config, run(plant, [0.0] * 1000))
        np.testing.assert_allclose(energy[1:] / energy[:-1], factor, rtol=1e-13)
