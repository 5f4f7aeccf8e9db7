"""A plain per-step numpy twin of :func:`rcac_friction_ros.core.engine.simulate` (no numba).

The same closed loop as the compiled engine, written the textbook way so that the two can be
cross-checked (``test/test_numpy_reference.py``) and timed against each other
(``bench/bench_engine.py``):

- plant: x <- A_d x + B_d f over each of ``substeps`` sub-steps, f = u e_1 - Ff held over the
  sub-step, with (A_d, B_d) taken from :class:`~rcac_friction_ros.core.plant.Plant`;
- friction: the per-step formulas of Section II re-implemented in Python from the
  :mod:`~rcac_friction_ros.core.friction` config fields (Dahl exact update along a
  monotone increment, LuGre exponential bristle update, Maxwell-slip play operators, static map);
- command r(k) = offset + sum_i A_i sin(omega_i k h + phi_i) (or a step);
- RCAC with *conventional* recursive least squares on P (not Potter's square root):
  P <- P / lambda, then for each row (a, b): P a, theta += P a (b - a' theta) / (1 + a' P a),
  P <- P - P a a' P / (1 + a' P a), rows a1 = s Phi_f, b1 = s (u_f - z) and
  a2 = sqrt(R_u) Phi, b2 = 0 (rcac.py documents the cost and the scaling s), with
  Phi_f = G_f Phi and u_f = G_f u filtered by G_f = N(q^-1) / D(q^-1) (FIR when D = 1).

Only the numerator of the filter G_f (a design-time quantity) is taken from the package
(:func:`~rcac_friction_ros.core.engine.nominal_filter`); its optional denominator
(1 - p q^-1)^m, p = exp(-omega_f h_c) (``filter_pole_rad_s``), and everything evaluated per
sample are re-implemented here. The twin differs from the engine only by rounding (square-root vs
conventional covariance update, numpy's summation order vs the kernels' fixed order).
"""

from __future__ import annotations

import math

import numpy as np

from rcac_friction_ros.core.config import Scenario
from rcac_friction_ros.core.controllers.rcac.filter_design import nominal_filter
from rcac_friction_ros.core.plant import Plant


class ReferenceFriction:
    """One friction model of Section II, stepped by the displacement over one sub-step."""

    def __init__(self, config):
        self.config = config
        self.force_n = 0.0  # Dahl state F (N)
        self.deflection_m = 0.0  # LuGre bristle state m (m)
        self.position_m = 0.0  # Maxwell-slip: q and the element positions q_i (m)
        self.elements_m = np.zeros(len(getattr(config, 'element_stiffness_n_per_m', ())))

    def update(self, dq_m: float, dt_s: float) -> float:
        """Advance by ``dq_m`` over ``dt_s``; return the force (N) at the end of the interval."""
        model = self.config.model
        if model == 'dahl':
            return self._dahl(dq_m)
        if model == 'lugre':
            return self._lugre(dq_m, dt_s)
        if model == 'maxwell_slip':
            return self._maxwell_slip(dq_m)
        if model == 'static':
            return self._static(dq_m, dt_s)
        return 0.0

    def _dahl(self, dq_m: float) -> float:
        # dF/dq = sigma |1 - F/fC sgn(dq)|^eps sgn(1 - F/fC sgn(dq)); with w = 1 - s F/fC and
        # travel xi = |dq|: dw/dxi = -(sigma/fC) |w|^eps sgn(w), solved in closed form.
        cfg = self.config
        if dq_m == 0.0:
            return self.force_n
        direction = math.copysign(1.0, dq_m)
        travel = abs(dq_m)
        w0 = 1.0 - direction * self.force_n / cfg.coulomb_force_n
        decay = cfg.dahl_stiffness_n_per_m * travel / cfg.coulomb_force_n
        eps = cfg.dahl_shape_exponent
        if eps == 1.0:
            w = w0 * math.exp(-decay)  # w = w0 exp(-sigma xi / fC)
        elif w0 == 0.0:
            w = 0.0
        else:  # |w|^(1-eps) = |w0|^(1-eps) + (eps-1) sigma xi / fC
            p = eps - 1.0
            w = math.copysign((abs(w0) ** -p + p * decay) ** (-1.0 / p), w0)
        self.force_n = direction * cfg.coulomb_force_n * (1.0 - w)
        return self.force_n

    def _lugre(self, dq_m: float, dt_s: float) -> float:
        # Eq. (7): dm/dt = v - |v| m / rho(v), linear in m for constant v over the interval:
        # m(t + dt) = m_ss + (m - m_ss) exp(-|v| dt / rho), m_ss = sgn(v) rho.
        cfg = self.config
        sigma1 = cfg.bristle_stiffness_n_per_m
        if dq_m == 0.0:
            return sigma1 * self.deflection_m
        v = dq_m / dt_s
        rho = (
            cfg.coulomb_force_n
            + (cfg.stiction_force_n - cfg.coulomb_force_n)
            * math.exp(-((v / cfg.stribeck_velocity_mps) ** 2))
        ) / sigma1  # Eq. (9)
        steady = math.copysign(rho, v)
        self.deflection_m = steady + (self.deflection_m - steady) * math.exp(-abs(dq_m) / rho)
        rate = v - abs(v) * self.deflection_m / rho
        # Eq. (8): F = sigma1 m + sigma2 dm/dt + sigma3 v
        return (
            sigma1 * self.deflection_m
            + cfg.bristle_damping_n_s_per_m * rate
            + cfg.viscous_n_s_per_m * v
        )

    def _maxwell_slip(self, dq_m: float) -> float:
        # Eq. (11): q_i = clip(q_i, q - Delta_i, q + Delta_i); Eq. (10): F = sum lambda_i (q - q_i)
        cfg = self.config
        self.position_m += dq_m
        q = self.position_m
        deadband = np.asarray(cfg.element_deadband_m)
        self.elements_m = np.clip(self.elements_m, q - deadband, q + deadband)
        return float(np.asarray(cfg.element_stiffness_n_per_m) @ (q - self.elements_m))

    def _static(self, dq_m: float, dt_s: float) -> float:
        cfg = self.config
        if dq_m == 0.0:
            return 0.0
        v = dq_m / dt_s
        magnitude = cfg.coulomb_force_n + (cfg.stiction_force_n - cfg.coulomb_force_n) * math.exp(
            -((v / cfg.stribeck_velocity_mps) ** 2)
        )
        return math.copysign(magnitude, v) + cfg.viscous_n_s_per_m * v


class ReferenceRcac:
    """RCAC, Eqs. (19)-(22), with conventional RLS on P; histories as documented in rcac.py."""

    def __init__(self, scenario: Scenario):
        cfg = scenario.controller
        self.config = cfg
        # G_f(q) = N(q^-1) / D(q^-1), N = sum_i n_i q^-i, D = 1 + sum_j d_j q^-j
        self.numerator = np.asarray(nominal_filter(scenario.plant, cfg), dtype=np.float64)
        self.denominator = _filter_denominator(
            cfg.filter_pole_rad_s,
            self.numerator.size,
            cfg.decimation * scenario.plant.sample_period_s,
        )
        leading = self.numerator[np.flatnonzero(self.numerator)[0]]
        self.scale = 1.0 / leading if cfg.form == 'paper' else 1.0  # s
        self.sqrt_weight = math.sqrt(cfg.control_weight)  # sqrt(R_u)
        self.limit = cfg.force_limit_n if cfg.saturation_enabled else math.inf
        n = cfg.n_theta
        self.theta = np.full(n, cfg.theta0)
        self.covariance = cfg.alpha * np.eye(n)  # P0 = alpha I
        self.regressor = np.zeros(n)  # Phi(k) = [u(k-1..k-nc), z(k-1..k-nc), w(k-1..k-nc)]
        self.phi_history = np.zeros((self.numerator.size, n))  # row i: Phi(k-1-i)
        self.u_history = np.zeros(self.numerator.size)  # entry i: u(k-1-i)
        self.phi_f_history = np.zeros((self.denominator.size, n))  # row j: Phi_f(k-1-j)
        self.u_f_history = np.zeros(self.denominator.size)  # entry j: u_f(k-1-j)

    def _push(self, block: int, value: float) -> None:
        """Shift block (0: u, 1: z, 2: w) of Phi by one lag and insert ``value`` at lag 0/1."""
        order = self.config.order
        segment = self.regressor[block * order : (block + 1) * order]
        segment[1:] = segment[:-1].copy()
        segment[0] = value

    def _rls_row(self, row: np.ndarray, target: float) -> None:
        """theta += P a (b - a' theta)/(1 + a' P a);  P = P - P a a' P / (1 + a' P a)."""
        p_a = self.covariance @ row
        denominator = 1.0 + row @ p_a
        self.theta = self.theta + p_a * ((target - row @ self.theta) / denominator)
        self.covariance = self.covariance - np.outer(p_a, p_a) / denominator

    def step(self, performance: float, exogenous: float) -> float:
        """Take z(k), w(k); update theta; return u(k) = theta(k)' Phi(k), saturated."""
        cfg = self.config
        if cfg.use_current_sample:  # z(k), w(k) enter Phi(k) at lag 0
            self._push(1, performance)
            self._push(2, exogenous)
        self.covariance = self.covariance / cfg.forgetting_factor  # P <- P / lambda
        # Phi_f(k) = sum_i n_i Phi(k-i) - sum_j d_j Phi_f(k-j); u_f(k) likewise
        phi_f = self.numerator @ self.phi_history - self.denominator @ self.phi_f_history
        u_f = self.numerator @ self.u_history - self.denominator @ self.u_f_history
        if self.denominator.size:
            self.phi_f_history[1:] = self.phi_f_history[:-1].copy()
            self.phi_f_history[0] = phi_f
            self.u_f_history[1:] = self.u_f_history[:-1].copy()
            self.u_f_history[0] = u_f
        self._rls_row(self.scale * phi_f, self.scale * (u_f - performance))
        if self.sqrt_weight != 0.0:
            self._rls_row(self.sqrt_weight * self.regressor, 0.0)
        if not (np.all(np.isfinite(self.theta)) and np.all(np.isfinite(self.covariance))):
            raise ArithmeticError('numpy reference: non-finite theta or P')
        control = float(np.clip(self.theta @ self.regressor, -self.limit, self.limit))
        self.phi_history[1:] = self.phi_history[:-1].copy()
        self.phi_history[0] = self.regressor
        self.u_history[1:] = self.u_history[:-1].copy()
        self.u_history[0] = control
        self._push(0, control)
        if not cfg.use_current_sample:  # z(k), w(k) enter Phi(k+1) at lag 1
            self._push(1, performance)
            self._push(2, exogenous)
        return control


def _filter_denominator(pole_rad_s: float, order: int, control_period_s: float) -> np.ndarray:
    """d_1..d_m of D = (1 - p q^-1)^m = sum_j C(m, j) (-p)^j q^-j, p = exp(-omega_f h_c).

    Empty for omega_f = 0 (FIR G_f).
    """
    if pole_rad_s == 0.0:
        return np.zeros(0)
    pole = math.exp(-pole_rad_s * control_period_s)
    return np.array([math.comb(order, j) * (-pole) ** j for j in range(1, order + 1)])


def _command(scenario: Scenario, k: int) -> float:
    """r(k h): offset + sum_i A_i sin(omega_i t + phi_i), or offset + a step at t_step."""
    cmd = scenario.command
    t = k * scenario.plant.sample_period_s
    if cmd.kind == 'step':
        return cmd.offset_m + (cmd.step_height_m if t >= cmd.step_time_s else 0.0)
    value = cmd.offset_m
    for amplitude, omega, phase in zip(
        cmd.amplitudes_m, cmd.frequencies_rad_s, cmd.phases_rad, strict=True
    ):
        value += amplitude * math.sin(omega * t + phase)
    return value


def simulate_reference(scenario: Scenario, duration_s: float) -> dict[str, np.ndarray]:
    """Run the closed loop of ``engine.simulate`` for ``duration_s`` (s), one Python step a sample.

    Returns
    -------
    dict with, time on axis 0 (n = round(duration_s / h) samples):
        'times_s' (n,), 'command_m' (n,), 'positions_m' (n, n_masses), 'control_n' (n,),
        'performance_m' (n,), 'final_theta' (3 n_c,), 'final_covariance' (3 n_c, 3 n_c).
        Sample k holds r(k), q(k), the u applied over [k, k+1) and z(k) = r(k) - q_last(k).
    """
    plant = Plant(scenario.plant)  # same A_d, B_d (Euler or ZOH over h / substeps)
    a_d, b_d = plant.a_d, plant.b_d
    sub_step_s = plant.sub_step_s
    substeps = scenario.plant.substeps
    n_masses = scenario.plant.n_masses
    frictions = [ReferenceFriction(f) for f in scenario.plant.friction]
    controller = ReferenceRcac(scenario)
    decimation = scenario.controller.decimation
    exogenous_is_command = scenario.controller.exogenous_signal == 'command'
    actuated_index = scenario.plant.actuated_index
    performance_index = scenario.plant.performance_index

    h = scenario.plant.sample_period_s
    n = int(round(duration_s / h))
    out_command = np.zeros(n)
    out_positions = np.zeros((n, n_masses))
    out_control = np.zeros(n)
    out_performance = np.zeros(n)

    state = np.zeros(2 * n_masses)  # [q1, v1, q2, v2]
    friction_n = np.zeros(n_masses)  # Ff of each mass at the start of the sample
    control = 0.0
    for k in range(n):
        command = _command(scenario, k)
        positions = state[0::2]
        performance = command - positions[performance_index]  # z = r - y, Eq. (18)/(33)
        exogenous = command if exogenous_is_command else positions[0]
        if k % decimation == 0:
            control = controller.step(performance, exogenous)
        out_command[k] = command
        out_positions[k] = positions
        out_control[k] = control
        out_performance[k] = performance
        for _ in range(substeps):  # x <- A_d x + B_d (u e_1 - Ff), Ff advanced by dq
            net_force = -friction_n
            net_force[actuated_index] += control
            previous = state
            state = a_d @ previous + b_d @ net_force
            for j in range(n_masses):
                friction_n[j] = frictions[j].update(state[2 * j] - previous[2 * j], sub_step_s)
    return {
        'times_s': np.arange(n) * h,
        'command_m': out_command,
        'positions_m': out_positions,
        'control_n': out_control,
        'performance_m': out_performance,
        'final_theta': controller.theta.copy(),
        'final_covariance': controller.covariance.copy(),
    }
