"""Retrospective cost adaptive control (RCAC), Eqs. (19)-(22) and (34).

Controller, Eq. (19)/(34): u(k) = theta(k) Phi(k) with the regressor
Phi(k) = phi(k-1) = [u(k-1..k-nc), z(k-1..k-nc), w(k-1..k-nc)], w the exogenous signal
(r for the 1-DOF plant, q1 for the 2-DOF chain).

Retrospective performance (Rahman, Xie and Bernstein, IEEE CSM 2017; ref. [18]):
zhat(theta, k) = z(k) - u_f(k) + Phi_f(k) theta with u_f = G_f u, Phi_f = G_f Phi and
G_f(q) = sum_i H_i q^-i built from the Markov parameters of u -> z (sign included: z = r - y).
theta(k) minimises, recursively,

    sum_j lambda^(k-j) [s^2 zhat(theta, j)^2 + R_u (Phi(j) theta)^2]
        + lambda^k (theta - theta0)' P0^-1 (theta - theta0),   P0 = alpha I,

i.e. recursive least squares with two unit-weight rows per step, a1 = s Phi_f, b1 = s (u_f - z)
and a2 = sqrt(R_u) Phi, b2 = 0, after P <- P / lambda (forgetting acts on every term).

Two parameterisations (README, "RCAC forms"):
- ``standard``: s = 1; alpha and R_u carry the units of the plant (alpha ~ 1/H_d^2).
- ``paper``: s = 1/H_d for G_f = H_d q^-d, so row 1 is Phi(k-d) theta -> U(k-d) =
  u(k-d) - z(k)/H_d, the target form of Eqs. (20)-(22) (their k-1/k-2 typo read as k-2 in
  both places); alpha and R_u are then dimensionless. The two are the same algorithm with
  alpha_standard = alpha_paper / H_d^2 and R_u,standard = R_u,paper H_d^2. For a G_f with
  several terms (an extension), s = 1/g_lead, the leading nonzero coefficient of G_f.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from ..plant import (
    PlantConfig,
    control_period_model,
    control_period_model_work_ns,
    delayed_control_period_model,
    markov_parameters,
)
from ..spec import ConfigError, section, setting, validate
from .base import (
    STATUS_NONFINITE_INPUT,
    STATUS_NONFINITE_OUTPUT,
    STATUS_NONFINITE_UPDATE,
    STATUS_OK,
    ControllerConfigBase,
    ControllerNumericalError,
    apply_nonfinite_policy,
    auto_force_factor_setting,
    auto_settings_setting,
    decimation_setting,
    force_limit_setting,
    on_nonfinite_setting,
    saturation_setting,
)
from .nominal import NominalModelConfig, nominal_plant

TYPE = 'rcac'
FORMS = ('paper', 'standard')
EXOGENOUS_SIGNALS = ('command', 'first_position', 'actuated_position')
FILTER_MODES = ('markov', 'numerator')
RECORD_LABELS_HEAD = ('covariance_trace',)
"""The record is [trace P, theta_1 .. theta_3nc]."""
# the force bound (``bound`` of RcacArrays): the limit now, and its growth window
BOUND_LIMIT = 0  # the force limit now (N); inf without saturation
BOUND_CEILING = 1  # the most it grows to (N)
BOUND_GROWTH = 2  # factor per window that trips (1: a fixed limit)
BOUND_WINDOW = 3  # control samples per window
BOUND_COUNT = 4  # control samples of this window so far
BOUND_SATURATED = 5  # of them, samples whose unclipped force exceeded the limit
BOUND_SUM_Z2 = 6  # sum of z^2 over this window (m^2)
BOUND_SUM_R2 = 7  # sum of r^2 over this window (m^2)
BOUND_GREW = 8  # 1 after a window grew the limit, until the output follows again
BOUND_STUCK_RUN = 9  # consecutive windows that saturated with the output barely moving
BOUND_Y_MIN = 10  # the range of y = r - z over this window (m)
BOUND_Y_MAX = 11
BOUND_R_MIN = 12  # the range of r over this window (m)
BOUND_R_MAX = 13
BOUND_SQRT_WEIGHT = 14  # sqrt(R_u) now: a restart lowers it
BOUND_WEIGHT_OFFSET = 15  # rho: the loop gain is about 1 / (|H_d| (R_u + rho) / rho)
BOUND_RESTART = 16  # 1: force_limit_restart
BOUND_START_LIMIT = 17  # force_limit_n (N)
BOUND_SQRT_ALPHA = 18  # sqrt(alpha): S of P0
BOUND_THETA0 = 19  # theta0
BOUND_PENDING = 20  # 1: restart the learning at this sample
BOUND_RESTARTS = 21  # restarts so far
BOUND_SIZE = 22
BOUND_STUCK_RANGE = 0.5
"""...and the output's range over the window is below this fraction of the command's."""
BOUND_STUCK_WINDOWS = 4
"""The limit grows after this many such windows in a row (and after each one more)."""
BOUND_HEADROOM = 2.0
"""Once the output follows again after the limit grew, the limit is multiplied by this."""
BOUND_SATURATED_FRACTION = 0.5
"""A window trips when more than this fraction of its samples saturated..."""
BOUND_STUCK_ERROR = 0.5
"""...and its sum of z^2 is above this fraction of its sum of r^2 (RMS z > 0.71 RMS r: the
output barely moves)."""


class RcacSettings(NamedTuple):
    """The fixed settings the kernel reads (from :class:`RcacConfig` and G_f)."""

    order: int  # n_c
    row_scale: float  # s of the retrospective row: 1/g_lead (paper form) or 1 (standard)
    sqrt_control_weight: float  # sqrt(R_u)
    forgetting_factor: float  # lambda
    force_limit_n: float  # inf without saturation
    use_current_sample: bool
    n_numerator: int  # numerator taps of G_f; the rest of filter_coeffs is its denominator


class RcacArrays(NamedTuple):
    """Everything :func:`rcac_step` reads and writes (arrays shared with the controller)."""

    settings: RcacSettings
    adapt: np.ndarray  # (1,) 1.0: adaptation enabled, 0.0: frozen (changed at run time)
    filter_coeffs: np.ndarray  # (n_num + n_den,) numerator n_i, then denominator d_j of G_f
    theta: np.ndarray  # (n,) theta(k)
    p_sqrt: np.ndarray  # (n, n) S with P = S S'
    p_sqrt_t: np.ndarray  # (n, n) S', kept equal to p_sqrt transposed
    regressor: np.ndarray  # (n,) Phi(k)
    phi_history: np.ndarray  # (n_num + n_den, n) Phi(k-1-i), then Phi_f(k-1-j)
    u_history: np.ndarray  # (n_num + n_den,) u(k-1-i), then u_f(k-1-j)
    f1: np.ndarray  # (n,) scratch: S' a1
    g: np.ndarray  # (n,) scratch: S' a2, then f2
    s_f1: np.ndarray  # (n,) scratch: S f1
    s_g: np.ndarray  # (n,) scratch: S g, then S1 f2
    left1: np.ndarray  # (n,) scratch: c1 S f1
    left2: np.ndarray  # (n,) scratch: c2 S1 f2
    row1: np.ndarray  # (n,) scratch: retrospective row a1 = s Phi_f
    row2: np.ndarray  # (n,) scratch: control-weight row a2 = sqrt(R_u) Phi
    theta_backup: np.ndarray  # (n,) theta before the update (restored on a non-finite step)
    bound: np.ndarray  # (BOUND_SIZE,) the force bound and its growth window (BOUND_* indices)


class RcacNumericalError(ControllerNumericalError):
    """A non-finite value would have left the controller (policy 'error')."""


@njit(cache=True)
def _dot(x, y):
    """x . y with four interleaved partial sums (fixed order: reproducible)."""
    n = x.shape[0]
    s0 = s1 = s2 = s3 = 0.0
    for block in range(n // 4):
        i = 4 * block
        s0 += x[i] * y[i]
        s1 += x[i + 1] * y[i + 1]
        s2 += x[i + 2] * y[i + 2]
        s3 += x[i + 3] * y[i + 3]
    for i in range(4 * (n // 4), n):
        s0 += x[i] * y[i]
    return (s0 + s1) + (s2 + s3)


@njit(cache=True, inline='always')
def _sum(x):
    """The sum of x with four interleaved partial sums (fixed order: reproducible)."""
    n = x.shape[0]
    s0 = s1 = s2 = s3 = 0.0
    for block in range(n // 4):
        i = 4 * block
        s0 += x[i]
        s1 += x[i + 1]
        s2 += x[i + 2]
        s3 += x[i + 3]
    for i in range(4 * (n // 4), n):
        s0 += x[i]
    return (s0 + s1) + (s2 + s3)


@njit(cache=True, inline='always')
def _all_finite(x):
    """Whether every entry of x is finite: x_i 0 is 0 for finite x_i and NaN otherwise, so
    the sum (no branch per entry, vectorised) is finite exactly when they all are."""
    total = 0.0
    for i in range(x.shape[0]):
        total += x[i] * 0.0
    return math.isfinite(total)


@njit(cache=True, inline='always')
def _row_combinations(matrix, w1, w2, scale, out1, out2):
    """out1 = matrix' (scale w1), out2 = matrix' (scale w2): the rows of ``matrix`` summed in
    row order from 0, four rows per pass over the outputs (the additions of one row at a
    time, in the same order; contiguous in the inner loop, so it vectorises). Given S', it is
    S v in the order of a row-by-row product of S (x y = y x, and v 1 = v)."""
    n_rows, n_cols = matrix.shape
    for j in range(n_cols):
        out1[j] = 0.0
        out2[j] = 0.0
    n_blocked = 4 * (n_rows // 4)
    for i in range(0, n_blocked, 4):
        a0, a1, a2, a3 = w1[i] * scale, w1[i + 1] * scale, w1[i + 2] * scale, w1[i + 3] * scale
        b0, b1, b2, b3 = w2[i] * scale, w2[i + 1] * scale, w2[i + 2] * scale, w2[i + 3] * scale
        if a0 == 0.0 and a1 == 0.0 and a2 == 0.0 and a3 == 0.0:
            if b0 == 0.0 and b1 == 0.0 and b2 == 0.0 and b3 == 0.0:
                continue  # adds only zeros (an output is never -0: it starts at +0)
        for j in range(n_cols):
            x, y = out1[j], out2[j]
            e = matrix[i, j]
            x += a0 * e
            y += b0 * e
            e = matrix[i + 1, j]
            x += a1 * e
            y += b1 * e
            e = matrix[i + 2, j]
            x += a2 * e
            y += b2 * e
            e = matrix[i + 3, j]
            x += a3 * e
            y += b3 * e
            out1[j], out2[j] = x, y
    for i in range(n_blocked, n_rows):
        a, b = w1[i] * scale, w2[i] * scale
        for j in range(n_cols):
            e = matrix[i, j]
            out1[j] += a * e
            out2[j] += b * e


@njit(cache=True, inline='always')
def _rank_two_update(matrix, left1, left2, right1, right2, scale):
    """matrix <- matrix scale - (left1 right1' + left2 right2'), entry by entry as
    m scale - (l1_i r1_j + l2_i r2_j); scale 1 multiplies nothing (m 1 = m exactly)."""
    n_rows, n_cols = matrix.shape
    for i in range(n_rows):
        a, b = left1[i], left2[i]
        if scale == 1.0:
            for j in range(n_cols):
                matrix[i, j] = matrix[i, j] - (a * right1[j] + b * right2[j])
        else:
            for j in range(n_cols):
                matrix[i, j] = matrix[i, j] * scale - (a * right1[j] + b * right2[j])


@njit(cache=True, inline='always')
def _rls_update(arrays, target1, target2, use_row2, inv_root_lambda):
    """RLS with one or two unit-weight rows, in Potter's square-root form P = S S'.

    Row r applied to (theta, S): f = S' a, beta = f' f, theta += S f (b - a theta)/(1 + beta)
    (the RLS gain P a/(1 + a' P a)) and S <- S (I - c f f'), c = 1/(1 + beta + sqrt(1 + beta)).
    This gives exactly P - P a a' P/(1 + a' P a) while P = S S' stays positive definite
    whatever the rounding (I - c f f' has eigenvalues 1 and 1/sqrt(1 + beta) > 0). Row 2 is
    applied to the S left by row 1 without forming it: with g = S' a2, S g and S f1 from one
    pass over the old S, f2 = g - c1 (S f1 . a2) f1 and S1 f2 = S g - c1 [(S f1 . a2) +
    (f1 . f2)] S f1; S is then written once. Forgetting, P <- P / lambda, is folded in as
    S <- S / sqrt(lambda) (exact no-op for lambda = 1).

    S is kept twice, as ``p_sqrt`` and its transpose ``p_sqrt_t`` (equal entry by entry), so
    that both S' a (rows of S) and S f (rows of S') are sums over contiguous rows: each pass
    vectorises, with the additions in the order of a row-by-row product. Two passes over each
    (a product, then the write-back) for two rows.
    Returns a status; S is written only if it is STATUS_OK, i.e. if theta, the next control
    theta . regressor, f, S f and beta are finite (|c (S f)_i f_j| <= ||S||: a finite S stays
    finite then).
    """
    theta, p_sqrt, p_sqrt_t, regressor = (
        arrays.theta,
        arrays.p_sqrt,
        arrays.p_sqrt_t,
        arrays.regressor,
    )
    row1, row2 = arrays.row1, arrays.row2
    f1, g, sf1, sg = arrays.f1, arrays.g, arrays.s_f1, arrays.s_g
    n = theta.shape[0]
    # f1 = S' a1, g = S' a2 (a2 = 0 without row 2: g = 0), with S / sqrt(lambda)
    _row_combinations(p_sqrt, row1, row2, inv_root_lambda, f1, g)
    _row_combinations(p_sqrt_t, f1, g, 1.0, sf1, sg)  # S f1, S g
    if inv_root_lambda != 1.0:
        for i in range(n):
            sf1[i] *= inv_root_lambda
            sg[i] *= inv_root_lambda
    beta1 = _dot(f1, f1)
    c1 = 1.0 / (1.0 + beta1 + math.sqrt(1.0 + beta1))
    gain1 = (target1 - _dot(row1, theta)) / (1.0 + beta1)
    for i in range(n):
        theta[i] += sf1[i] * gain1
    c2 = 0.0
    if use_row2:
        projection = _dot(sf1, row2)  # (S f1) . a2
        for j in range(n):
            g[j] -= c1 * projection * f1[j]  # g becomes f2 = S1' a2
        cross = _dot(f1, g)
        for i in range(n):
            sg[i] -= c1 * (projection + cross) * sf1[i]  # sg becomes S1 f2
        beta2 = _dot(g, g)
        c2 = 1.0 / (1.0 + beta2 + math.sqrt(1.0 + beta2))
        gain2 = (target2 - _dot(row2, theta)) / (1.0 + beta2)
        for i in range(n):
            theta[i] += sg[i] * gain2
        if not math.isfinite(gain2):
            return STATUS_NONFINITE_UPDATE
    else:
        for i in range(n):
            sg[i] = 0.0
    if not (math.isfinite(gain1) and math.isfinite(c1) and math.isfinite(c2)):
        return STATUS_NONFINITE_UPDATE
    if not (_all_finite(sf1) and _all_finite(sg) and _all_finite(theta)):
        return STATUS_NONFINITE_UPDATE
    if not math.isfinite(_dot(theta, regressor)):
        return STATUS_NONFINITE_OUTPUT
    # S <- S / sqrt(lambda) - c1 (S f1) f1' - c2 (S1 f2) f2', and the same for S'
    left1, left2 = arrays.left1, arrays.left2
    for i in range(n):
        left1[i] = c1 * sf1[i]
        left2[i] = c2 * sg[i]
    _rank_two_update(p_sqrt, left1, left2, f1, g, inv_root_lambda)
    _rank_two_update(p_sqrt_t, f1, g, left1, left2, inv_root_lambda)
    return STATUS_OK


@njit(cache=True, inline='always')
def _copy(source, target):
    """target[:] = source, element by element (numba's slice assignment allocates a
    temporary in case the two overlap)."""
    for i in range(source.shape[0]):
        target[i] = source[i]


@njit(cache=True, inline='always')
def _set_row(matrix, row, vector):
    """matrix[row, :] = vector, indexed in place (a row view costs a reference count)."""
    for i in range(vector.shape[0]):
        matrix[row, i] = vector[i]


@njit(cache=True, inline='always')
def _copy_row(matrix, source, target):
    """matrix[target, :] = matrix[source, :], indexed in place."""
    for i in range(matrix.shape[1]):
        matrix[target, i] = matrix[source, i]


@njit(cache=True)
def _push(regressor, block, order, value):
    """Shift block ``block`` (0: u, 1: z, 2: w) of the regressor by one lag, insert ``value``."""
    start = block * order
    for i in range(order - 1, 0, -1):
        regressor[start + i] = regressor[start + i - 1]
    regressor[start] = value


@njit(cache=True, inline='always')
def _bounded_limit(bound, control, performance, reference):
    """The force limit for this sample, after counting it into the growth window. A window
    is stuck when the force saturated more than BOUND_SATURATED_FRACTION of the time while the
    output barely moved: sum z^2 above BOUND_STUCK_ERROR sum r^2 and the range of y = r - z
    below BOUND_STUCK_RANGE of the range of r (of RMS z for a constant r): a limit below what
    the motion takes, e.g. the break-away force (a mass swinging at the limit while it learns
    moves, and is not stuck).
    After BOUND_STUCK_WINDOWS stuck windows in a row the limit grows by BOUND_GROWTH per stuck
    window, up to BOUND_CEILING; the first window that is not stuck after a growth multiplies
    it by BOUND_HEADROOM and, with force_limit_restart, restarts the learning (theta0, P0) with
    (R_u + rho) / rho divided by the growth force_limit / force_limit_n: the stiffer loop the
    friction the growth revealed asks for (README, "A force bound that grows")."""
    limit = bound[BOUND_LIMIT]
    if bound[BOUND_GROWTH] == 1.0:
        return limit
    if abs(control) > limit:
        bound[BOUND_SATURATED] += 1.0
    output = reference - performance
    if bound[BOUND_COUNT] == 0.0:
        bound[BOUND_Y_MIN] = bound[BOUND_Y_MAX] = output
        bound[BOUND_R_MIN] = bound[BOUND_R_MAX] = reference
    bound[BOUND_Y_MIN] = min(bound[BOUND_Y_MIN], output)
    bound[BOUND_Y_MAX] = max(bound[BOUND_Y_MAX], output)
    bound[BOUND_R_MIN] = min(bound[BOUND_R_MIN], reference)
    bound[BOUND_R_MAX] = max(bound[BOUND_R_MAX], reference)
    bound[BOUND_SUM_Z2] += performance * performance
    bound[BOUND_SUM_R2] += reference * reference
    bound[BOUND_COUNT] += 1.0
    if bound[BOUND_COUNT] >= bound[BOUND_WINDOW]:
        output_range = bound[BOUND_Y_MAX] - bound[BOUND_Y_MIN]
        # what the output should cover: the command's range, or (a constant command) the error
        command_range = max(
            bound[BOUND_R_MAX] - bound[BOUND_R_MIN],
            math.sqrt(bound[BOUND_SUM_Z2] / bound[BOUND_COUNT]),
        )
        stuck = (
            bound[BOUND_SUM_Z2] > BOUND_STUCK_ERROR * bound[BOUND_SUM_R2]
            and output_range < BOUND_STUCK_RANGE * command_range
        )
        if stuck and bound[BOUND_SATURATED] > BOUND_SATURATED_FRACTION * bound[BOUND_COUNT]:
            bound[BOUND_STUCK_RUN] += 1.0
        else:
            bound[BOUND_STUCK_RUN] = 0.0
        if bound[BOUND_STUCK_RUN] >= BOUND_STUCK_WINDOWS:
            bound[BOUND_LIMIT] = min(limit * bound[BOUND_GROWTH], bound[BOUND_CEILING])
            bound[BOUND_GREW] = 1.0
        elif not stuck and bound[BOUND_GREW] != 0.0:  # it follows now: leave it headroom
            if bound[BOUND_RESTART] != 0.0:  # (R_u + rho) / rho over the growth, theta0, P0
                offset = bound[BOUND_WEIGHT_OFFSET]
                ratio = bound[BOUND_START_LIMIT] / limit
                weight = max((bound[BOUND_SQRT_WEIGHT] ** 2 + offset) * ratio - offset, 0.0)
                bound[BOUND_SQRT_WEIGHT] = math.sqrt(weight)
                bound[BOUND_PENDING] = 1.0
                bound[BOUND_RESTARTS] += 1.0
            bound[BOUND_LIMIT] = min(limit * BOUND_HEADROOM, bound[BOUND_CEILING])
            bound[BOUND_GREW] = 0.0
        bound[BOUND_SUM_Z2] = 0.0
        bound[BOUND_SUM_R2] = 0.0
        bound[BOUND_COUNT] = 0.0
        bound[BOUND_SATURATED] = 0.0
    return limit


@njit(cache=True, inline='always')
def rcac_step(arrays, performance, exogenous, reference):
    """One RCAC sample: update theta with z(k) (Eqs. (20)-(22)), return (u(k), status).

    ``arrays`` is :attr:`RcacController.kernel_arrays` (:class:`RcacArrays`).
    ``regressor`` holds Phi(k) = [u(k-1..), z(k-1..), w(k-1..)] (with
    ``settings.use_current_sample``: [u(k-1..), z(k..k-nc+1), w(k..k-nc+1)], the current sample
    included); ``phi_history[i]`` holds Phi(k-1-i) and ``u_history[i]`` holds u(k-1-i) for the
    numerator of G_f, the first ``settings.n_numerator`` entries n_i of ``filter_coeffs`` (of
    q^-(i+1)); the remaining entries d_j are its denominator 1 + sum_j d_j q^-(j+1), and the
    rows and entries after the numerator's hold the filtered Phi_f(k-1-j), u_f(k-1-j).
    ``p_sqrt`` is S with P = S S'. All buffers are updated in place.
    On a non-finite value theta keeps its previous value, P its last finite one, and u(k)
    = u(k-1); the status says why (the wrapper raises under policy 'error').
    """
    settings = arrays.settings
    filter_coeffs, theta = arrays.filter_coeffs, arrays.theta
    regressor, phi_history, u_history = arrays.regressor, arrays.phi_history, arrays.u_history
    order = settings.order
    n = theta.shape[0]
    n_filter = settings.n_numerator  # numerator taps; the rest of filter_coeffs: denominator
    n_den = filter_coeffs.shape[0] - n_filter
    last_u = u_history[0]
    if not (math.isfinite(performance) and math.isfinite(exogenous)):
        return last_u, STATUS_NONFINITE_INPUT
    current = settings.use_current_sample
    if current:  # z(k), w(k) enter Phi(k) before u(k) is computed
        _push(regressor, 1, order, performance)
        _push(regressor, 2, order, exogenous)

    status = STATUS_OK
    adapt = arrays.adapt[0] != 0.0
    row1, row2 = arrays.row1, arrays.row2
    filtered_u = 0.0
    if adapt or n_den > 0:  # Phi_f(k) = G_f Phi, u_f(k) = G_f u
        for i in range(n):
            row1[i] = 0.0
        for tap in range(n_filter):
            coeff = filter_coeffs[tap]
            if coeff != 0.0:
                filtered_u += coeff * u_history[tap]
                for i in range(n):
                    row1[i] += coeff * phi_history[tap, i]
        if n_den > 0:  # G_f = N / D: minus d_j Phi_f(k-j), d_j u_f(k-j); keep Phi_f(k), u_f(k)
            for tap in range(n_den):
                coeff = filter_coeffs[n_filter + tap]
                filtered_u -= coeff * u_history[n_filter + tap]
                for i in range(n):
                    row1[i] -= coeff * phi_history[n_filter + tap, i]
            for tap in range(n_den - 1, 0, -1):
                _copy_row(phi_history, n_filter + tap - 1, n_filter + tap)
                u_history[n_filter + tap] = u_history[n_filter + tap - 1]
            _set_row(phi_history, n_filter, row1)
            u_history[n_filter] = filtered_u
    if adapt:
        _copy(theta, arrays.theta_backup)
        scale = settings.row_scale
        sqrt_weight = arrays.bound[BOUND_SQRT_WEIGHT]
        for i in range(n):
            row1[i] *= scale
            row2[i] = sqrt_weight * regressor[i]
        inv_root_lambda = 1.0 / math.sqrt(settings.forgetting_factor)
        target = scale * (filtered_u - performance)
        use_row2 = sqrt_weight != 0.0
        status = _rls_update(arrays, target, 0.0, use_row2, inv_root_lambda)

    control = _dot(theta, regressor)
    if status == STATUS_OK and not math.isfinite(control):
        status = STATUS_NONFINITE_OUTPUT
    if status != STATUS_OK:  # theta back to its last finite value; S was not written
        control = last_u
        if adapt:
            _copy(arrays.theta_backup, theta)
    limit = _bounded_limit(arrays.bound, control, performance, reference)
    if arrays.bound[BOUND_PENDING] != 0.0:  # restart the learning: theta0, P0
        arrays.bound[BOUND_PENDING] = 0.0
        root = arrays.bound[BOUND_SQRT_ALPHA]
        for i in range(n):
            theta[i] = arrays.bound[BOUND_THETA0]
            for j in range(n):
                arrays.p_sqrt[i, j] = root if i == j else 0.0
                arrays.p_sqrt_t[i, j] = root if i == j else 0.0
    if control > limit:
        control = limit
    elif control < -limit:
        control = -limit

    # shift histories: Phi(k) joins phi_history, u(k), z(k), w(k) join the regressor
    for tap in range(n_filter - 1, 0, -1):
        _copy_row(phi_history, tap - 1, tap)
        u_history[tap] = u_history[tap - 1]
    if n_filter > 0:
        _set_row(phi_history, 0, regressor)
        u_history[0] = control
    _push(regressor, 0, order, control)
    if not current:
        _push(regressor, 1, order, performance)
        _push(regressor, 2, order, exogenous)
    return control, status


@njit(cache=True)
def rcac_record(arrays, out):
    """The record [trace P, theta_1 .. theta_3nc] into ``out``; trace P = ||S||_F^2, as the
    sum of S's column sums of squares (accumulated row by row: contiguous, vectorised; one
    running sum over all n^2 entries would cost n^2 addition latencies)."""
    theta, p_sqrt, column_sums = arrays.theta, arrays.p_sqrt, arrays.left1
    n = theta.shape[0]
    for j in range(n):
        column_sums[j] = 0.0
    for i in range(n):
        for j in range(n):
            column_sums[j] += p_sqrt[i, j] * p_sqrt[i, j]
    out[0] = _sum(column_sums)
    for i in range(n):
        out[1 + i] = theta[i]


@dataclass(frozen=True)
class RcacConfig(ControllerConfigBase):
    """RCAC settings, validated on construction (each field's spec says what it may be).

    ``filter_pole_rad_s`` > 0 divides G_f by (1 - p q^-1)^m, p = exp(-omega_f h_c), m the
    numerator's length (h_c the control period): G_f = N(q) / (q - p)^m, a filter with a
    moderate target instead of the FIR's deadbeat one (not in the paper). ``on_nonfinite``
    'error' raises RcacNumericalError, 'hold' goes on with u(k) = u(k-1); either way theta and
    P keep their last finite values.
    """

    controller_type = TYPE
    order: int = setting(
        20, 'n_c of Eqs. (19)/(34); theta has 3 n_c entries', symbol='n_c', low=1, high=200
    )
    form: str = setting(
        'paper',
        'paper: target form of Eqs. (20)-(22), alpha and R_u dimensionless; standard: plant '
        'units (README, "RCAC forms")',
        choices=FORMS,
    )
    alpha: float = setting(
        0.1, 'alpha of P_0 = alpha I, Eq. (22)', symbol='alpha', low=0.0, low_open=True
    )
    theta0: float = setting(
        0.0, 'theta_0 of Eq. (20), initial value of every entry of theta', symbol='theta_0'
    )
    control_weight: float = setting(
        0.0,
        'R_u, control weight of the retrospective cost (not in the paper), scaled per form',
        symbol='R_u',
        low=0.0,
    )
    forgetting_factor: float = setting(
        1.0,
        'lambda of the RLS update, 1: none (not in the paper)',
        symbol='lambda',
        low=0.0,
        low_open=True,
        high=1.0,
    )
    exogenous_signal: str = setting(
        'command',
        'Third regressor block: command r, Eq. (19); first_position q1, Eq. (34); '
        'actuated_position, the position of plant.actuated_mass',
        choices=EXOGENOUS_SIGNALS,
    )
    relative_degree: int = setting(
        0,
        'd of the path u -> z used by G_f',
        symbol='d',
        low=0,
        high=20,
        note='0: from the Markov parameters',
    )
    filter_terms: int = setting(1, 'Markov parameters in G_f, from H_d on', low=1, high=20)
    filter_mode: str = setting(
        'markov',
        'markov: G_f = sum_i H_i q^-i; numerator: sampled numerator of u -> z',
        choices=FILTER_MODES,
    )
    filter_pole_rad_s: float = setting(
        0.0,
        'omega_f: G_f = N(q) / (q - p)^m, p = exp(-omega_f h_c); 0: FIR G_f (not in the paper)',
        unit='rad/s',
        symbol='omega_f',
        low=0.0,
    )
    markov_parameters: tuple[float, ...] = setting(
        (),
        'H_1, H_2, ... of u -> z, sign included; omitted: from the nominal model',
        symbol='H_i',
        max_items=1000,
        default_note='from the nominal model',
    )
    saturation_enabled: bool = saturation_setting()
    force_limit_n: float = force_limit_setting()
    force_limit_growth: float = setting(
        1.0,
        'Factor the force limit grows by after a window in which u saturated more than half '
        'the time and sum z^2 did not fall by half (1: a fixed limit; README, "A force bound '
        'that grows")',
        low=1.0,
    )
    force_limit_window_s: float = setting(
        0.5, 'Window of the force limit growth', unit='s', low=0.0, low_open=True, high=3600.0
    )
    force_limit_restart: bool = setting(
        False,
        'Once the output follows after the force limit grew: restart the learning (theta0, P0) '
        'with (R_u + rho) / rho divided by the growth (rho = 1 in the paper form, H_d^2 in the '
        'standard form): the stiffer loop that the friction the growth revealed needs',
    )
    force_limit_ceiling_n: float = setting(
        0.0,
        'The most the force limit grows to (at least force_limit_n)',
        unit='N',
        low=0.0,
        note='0: force_limit_n (no growth)',
    )
    on_nonfinite: str = on_nonfinite_setting()
    decimation: int = decimation_setting()
    use_current_sample: bool = setting(
        False,
        'false: z and w enter the regressor from lag 1, Eq. (19); true: from lag 0',
    )
    auto_settings: bool = auto_settings_setting(
        'the force bound, control_weight and alpha (a chain: the structure too) (README, '
        '"Settings from the model")'
    )
    auto_force_factor: float = auto_force_factor_setting()
    auto_accuracy: float = setting(
        5e-5,
        'epsilon of the rule: the RMS z / A the control weight aims at',
        low=0.0,
        low_open=True,
    )
    nominal_model: NominalModelConfig = section(
        NominalModelConfig, "The linear model G_f is built from; default: the plant's own"
    )
    derived: tuple[str, ...] = ()
    """The settings the rule filled (auto_settings; set by the scenario loader, not a
    setting): a dumped scenario leaves them out, so they follow its model and command."""

    def __post_init__(self):
        validate(self)
        if not math.isfinite(self.n_theta * self.alpha):  # trace P_0, recorded from the start
            largest = np.finfo(np.float64).max / self.n_theta
            raise ConfigError(
                'alpha',
                self.alpha,
                f'<= {largest:.3g} for order {self.order} (trace P_0 = 3 n_c alpha finite)',
            )
        if self.markov_parameters and self.nominal_model != NominalModelConfig():
            raise ConfigError(
                'nominal_model',
                allowed='its defaults when markov_parameters are given (they define G_f)',
            )
        if self.filter_mode == 'numerator' and self.markov_parameters:
            raise ConfigError(
                'filter_mode',
                self.filter_mode,
                "'markov' with markov_parameters given (the numerator is the nominal model's)",
            )

    @property
    def n_theta(self) -> int:
        return 3 * self.order

    def record_labels(self) -> tuple[str, ...]:
        """Names of the recorded values: trace P, then theta_1 .. theta_3nc."""
        return (*RECORD_LABELS_HEAD, *(f'theta_{i + 1}' for i in range(self.n_theta)))

    def filter_taps_bound(self, n_masses: int) -> int:
        """At most this many taps of G_f (numerator and denominator) for ``n_masses`` masses.

        The numerator: 2 N for filter_mode 'numerator', else d + filter_terms - 1 with d at
        most the given Markov parameters or the count taken from the model
        (:func:`nominal_filter`); a filter pole adds as many denominator taps.
        """
        if self.filter_mode == 'numerator':
            numerator = 2 * n_masses
        else:
            model_count = self.relative_degree + self.filter_terms + 2 * n_masses + 2
            degree = max(self.relative_degree, len(self.markov_parameters), model_count)
            numerator = degree + self.filter_terms - 1
        return 2 * numerator if self.filter_pole_rad_s > 0.0 else numerator

    def update_work_ns(self, n_masses: int) -> float:
        """Estimated time of one RCAC step (ns): 200 + 10 n + 1.1 n^2 for n = 3 n_c (the
        square-root RLS update), plus 2 n per G_f tap (filtering and shifting Phi).

        Measured per sample with one mass, Dahl friction (loop and plant included): 1.1 us
        (n_c = 5), 4.7 us (20), 25.6 us (50), 92.6 us (100), 374 us (200).
        """
        n = self.n_theta
        return 200.0 + 10.0 * n + 1.1 * n * n + 2.0 * n * self.filter_taps_bound(n_masses)

    def build_work_ns(self, plant: PlantConfig, substeps: int) -> float:
        """G_f from the nominal model: :func:`control_period_model` once for the Markov
        parameters and once more for filter_mode 'numerator'; nothing for given ones."""
        if self.markov_parameters:
            return 0.0
        models = 2 if self.filter_mode == 'numerator' else 1
        n_fine = substeps * self.decimation
        return models * control_period_model_work_ns(plant.n_masses, n_fine)


def filter_coefficients(
    config: RcacConfig,
    markov_u_to_z: np.ndarray,
    numerator_u_to_z: np.ndarray | None = None,
    degree_shift: int = 0,
) -> np.ndarray:
    """G_f coefficients [g_1, g_2, ...] of q^-1, q^-2, ... (sign of u -> z included).

    ``markov_u_to_z`` are H_1, H_2, ...; the relative degree d is the first index whose
    |H_i| exceeds 1e-9 of the largest given (or ``config.relative_degree`` + ``degree_shift``
    if set: the control periods a computation delay adds, :func:`nominal_filter`).
    """
    markov = np.asarray(markov_u_to_z, dtype=np.float64)
    if config.filter_mode == 'numerator':
        if numerator_u_to_z is None:
            raise ValueError("filter_mode 'numerator' needs the model's sampled numerator")
        return np.asarray(numerator_u_to_z, dtype=np.float64).copy()
    given = bool(config.markov_parameters)  # else from the nominal model
    given_degree = config.relative_degree + degree_shift if config.relative_degree else 0
    degree = given_degree or relative_degree(markov)
    needed = degree + config.filter_terms - 1
    if markov.size < needed:
        raise ConfigError(
            'markov_parameters',
            tuple(markov.tolist()),
            f'at least {needed} values (relative degree {degree} + filter_terms - 1)',
            reason=f'{markov.size} values',
        )
    coeffs = np.zeros(needed)
    coeffs[degree - 1 :] = markov[degree - 1 : needed]
    if coeffs[degree - 1] == 0.0:
        field = 'markov_parameters' if given else 'relative_degree'
        value = config.markov_parameters if given else config.relative_degree
        raise ConfigError(
            field,
            value,
            'a nonzero leading Markov parameter H_d (or relative_degree 0: from the model)',
            reason=f'H_{degree} = 0',
        )
    return coeffs


def filter_denominator(config: RcacConfig, n_numerator: int, control_period_s: float):
    """d_1..d_m of (1 - p q^-1)^m, p = exp(-omega_f h_c), m = n_numerator; empty if omega_f = 0."""
    if config.filter_pole_rad_s == 0.0:
        return np.zeros(0)
    pole = math.exp(-config.filter_pole_rad_s * control_period_s)
    return np.poly(np.full(n_numerator, pole))[1:]


def relative_degree(markov: np.ndarray, rtol: float = 1e-9) -> int:
    """First index i (1-based) with |H_i| > rtol max|H|."""
    markov = np.abs(np.asarray(markov, dtype=np.float64))
    if markov.size == 0 or markov.max() == 0.0:
        raise ConfigError(
            'markov_parameters', tuple(markov.tolist()), 'a nonzero H_i', reason='all zero'
        )
    return int(np.argmax(markov > rtol * markov.max())) + 1


_MATRIX_FIELDS = ('p_sqrt', 'p_sqrt_t')
"""(n, n) fields of :class:`RcacArrays`; they open the controller's buffer."""
_SCRATCH_FIELDS = ('f1', 'g', 's_f1', 's_g', 'left1', 'left2', 'row1', 'row2', 'theta_backup')
"""(n,) scratch fields of :class:`RcacArrays`."""
_FLOAT_SETTINGS = ('row_scale', 'sqrt_control_weight', 'forgetting_factor', 'force_limit_n')
"""The float fields of :class:`RcacSettings`, at the end of the buffer; the others are
integers, in the layout."""


def _field_shapes(n: int, n_taps: int) -> dict[str, tuple[int, ...]]:
    """Shape of every array field of :class:`RcacArrays` for n = 3 n_c parameters and n_taps
    taps of G_f, in buffer order."""
    return {
        **{name: (n, n) for name in _MATRIX_FIELDS},
        'adapt': (1,),
        'filter_coeffs': (n_taps,),
        'theta': (n,),
        'regressor': (n,),
        'phi_history': (n_taps, n),
        'u_history': (n_taps,),
        **{name: (n,) for name in _SCRATCH_FIELDS},
        'bound': (BOUND_SIZE,),
    }


_BUFFER_FIELDS = tuple(_field_shapes(1, 1))
"""The array fields in buffer order; the layout holds their offsets in this order."""


@njit(cache=True, inline='always')
def _vector(buffer, offset, size):
    """The view buffer[offset : offset + size]."""
    return buffer[offset : offset + size]


@njit(cache=True, inline='always')
def _matrix(buffer, offset, rows, columns):
    """The (rows, columns) C-ordered view of buffer[offset:]."""
    return buffer[offset : offset + rows * columns].reshape(rows, columns)


@njit(cache=True)
def _rcac_step_from_python(layout, buffer, performance, exogenous, reference):
    """:func:`rcac_step` for a call from Python on the controller's one buffer.

    A numba call from Python costs about 0.3 us per array and more per tuple to type its
    arguments; one float buffer and one int layout (``RcacController._layout``: n, n_taps,
    order, use_current_sample, n_numerator, then the offset of each of ``_BUFFER_FIELDS``
    and of the float settings) keep it to two arrays. The views are the kernel arrays the
    engine is given, so both run :func:`rcac_step` on the same memory.
    """
    n, n_taps = layout[0], layout[1]
    offsets = layout[5:]
    settings_at = offsets[len(_BUFFER_FIELDS)]
    settings = RcacSettings(
        layout[2],
        buffer[settings_at],
        buffer[settings_at + 1],
        buffer[settings_at + 2],
        buffer[settings_at + 3],
        layout[3] != 0,
        layout[4],
    )
    arrays = RcacArrays(
        settings,
        _vector(buffer, offsets[2], 1),  # adapt
        _vector(buffer, offsets[3], n_taps),  # filter_coeffs
        _vector(buffer, offsets[4], n),  # theta
        _matrix(buffer, offsets[0], n, n),  # p_sqrt
        _matrix(buffer, offsets[1], n, n),  # p_sqrt_t
        _vector(buffer, offsets[5], n),  # regressor
        _matrix(buffer, offsets[6], n_taps, n),  # phi_history
        _vector(buffer, offsets[7], n_taps),  # u_history
        _vector(buffer, offsets[8], n),  # the scratch rows, in the order of _SCRATCH_FIELDS
        _vector(buffer, offsets[9], n),
        _vector(buffer, offsets[10], n),
        _vector(buffer, offsets[11], n),
        _vector(buffer, offsets[12], n),
        _vector(buffer, offsets[13], n),
        _vector(buffer, offsets[14], n),
        _vector(buffer, offsets[15], n),
        _vector(buffer, offsets[16], n),
        _vector(buffer, offsets[17], BOUND_SIZE),  # bound
    )
    return rcac_step(arrays, performance, exogenous, reference)


@dataclass
class RcacController:
    """RCAC as a callable object: ``step(performance_m, exogenous) -> control_force_n``.

    ``filter_numerator`` holds n_1, n_2, ... of G_f's numerator (of q^-1, q^-2, ...; see
    :func:`filter_coefficients`), ``filter_denominator`` d_1, d_2, ... of its denominator
    1 + sum_j d_j q^-j (empty: FIR). The arrays are the kernel's own, so the offline engine and
    the ROS controller node run identical arithmetic.
    """

    config: RcacConfig
    filter_numerator: np.ndarray
    filter_denominator: np.ndarray = field(default_factory=lambda: np.zeros(0))
    control_period_s: float = 1e-3  # h_c: the force bound's window counts control samples
    kernel_arrays: RcacArrays = field(init=False, repr=False)
    held_samples: int = field(init=False, default=0)

    def __post_init__(self):
        numerator = np.ascontiguousarray(self.filter_numerator, dtype=np.float64)
        denominator = np.ascontiguousarray(self.filter_denominator, dtype=np.float64)
        if (
            numerator.ndim != 1
            or numerator.size == 0
            or not np.all(np.isfinite(numerator))
            or not np.any(numerator != 0.0)
        ):
            raise ValueError('filter_numerator must be a non-empty finite vector, not all zero')
        if denominator.ndim != 1 or not np.all(np.isfinite(denominator)):
            raise ValueError('filter_denominator must be a finite vector')
        if denominator.size and np.max(np.abs(np.roots(np.r_[1.0, denominator]))) >= 1.0:
            raise ValueError('filter_denominator must be stable: allowed roots inside |q| < 1')
        self.filter_numerator, self.filter_denominator = numerator, denominator
        leading = numerator[np.flatnonzero(numerator)[0]]
        cfg = self.config
        self._settings = RcacSettings(
            order=cfg.order,
            row_scale=1.0 / leading if cfg.form == 'paper' else 1.0,
            sqrt_control_weight=math.sqrt(cfg.control_weight),
            forgetting_factor=cfg.forgetting_factor,
            force_limit_n=cfg.force_limit_n if cfg.saturation_enabled else math.inf,
            use_current_sample=bool(cfg.use_current_sample),
            n_numerator=numerator.size,
        )
        self._filter_coeffs = np.concatenate([numerator, denominator])
        self.reset()

    def _initial_bound(self) -> np.ndarray:
        """The ``bound`` array at reset (BOUND_* indices)."""
        cfg = self.config
        bound = np.zeros(BOUND_SIZE)
        bound[BOUND_LIMIT] = self._settings.force_limit_n
        bound[BOUND_CEILING] = max(cfg.force_limit_ceiling_n, cfg.force_limit_n)
        growing = cfg.saturation_enabled and cfg.force_limit_growth > 1.0
        bound[BOUND_GROWTH] = cfg.force_limit_growth if growing else 1.0
        bound[BOUND_WINDOW] = max(1, round(cfg.force_limit_window_s / self.control_period_s))
        bound[BOUND_SQRT_WEIGHT] = self._settings.sqrt_control_weight
        leading = self.filter_numerator[np.flatnonzero(self.filter_numerator)[0]]
        bound[BOUND_WEIGHT_OFFSET] = (self._settings.row_scale * leading) ** 2
        bound[BOUND_RESTART] = 1.0 if cfg.force_limit_restart else 0.0
        bound[BOUND_START_LIMIT] = cfg.force_limit_n
        bound[BOUND_SQRT_ALPHA] = math.sqrt(cfg.alpha)
        bound[BOUND_THETA0] = cfg.theta0
        return bound

    @property
    def learning_restarts(self) -> int:
        """How often the growing bound restarted the learning (force_limit_restart)."""
        return int(self.kernel_arrays.bound[BOUND_RESTARTS])

    @property
    def force_limit_now_n(self) -> float:
        """The force limit now (N): force_limit_n, grown (inf without saturation)."""
        return float(self.kernel_arrays.bound[BOUND_LIMIT])

    def describe(self) -> str:
        """One line for a log: the controller and its size."""
        model = self.config.nominal_model.describe()
        return f'RCAC n_c = {self.config.order}' + (f' (nominal model: {model})' if model else '')

    def reset(self) -> str:
        """theta = theta0, P = P0 = alpha I, all histories zero; adaptation enabled. Returns
        what was done, in words."""
        n = self.config.n_theta
        n_taps = self._filter_coeffs.size
        shapes = _field_shapes(n, n_taps)
        sizes = [math.prod(shape) for shape in shapes.values()]
        offsets = np.cumsum([0, *sizes])  # of each field, then of the float settings
        self._buffer = np.zeros(offsets[-1] + len(_FLOAT_SETTINGS))
        views = {
            name: self._buffer[start : start + size].reshape(shape)
            for (name, shape), start, size in zip(shapes.items(), offsets, sizes, strict=False)
        }
        views['adapt'][0] = 1.0
        views['filter_coeffs'][:] = self._filter_coeffs
        views['theta'][:] = self.config.theta0
        for name in _MATRIX_FIELDS:
            np.fill_diagonal(views[name], math.sqrt(self.config.alpha))
        views['bound'][:] = self._initial_bound()
        self._buffer[offsets[-1] :] = [getattr(self._settings, name) for name in _FLOAT_SETTINGS]
        self.kernel_arrays = RcacArrays(settings=self._settings, **views)
        cfg = self._settings
        head = [n, n_taps, cfg.order, int(cfg.use_current_sample), cfg.n_numerator]
        self._layout = np.array([*head, *offsets], dtype=np.int64)
        self.held_samples = 0
        return 'theta = theta0, P = alpha I, regressor histories cleared, adaptation enabled'

    @property
    def theta(self) -> np.ndarray:
        """theta(k), the kernel's own array (not a copy)."""
        return self.kernel_arrays.theta

    @property
    def covariance_sqrt(self) -> np.ndarray:
        """S with P = S S', the kernel's own array."""
        return self.kernel_arrays.p_sqrt

    @property
    def covariance(self) -> np.ndarray:
        """P = S S' (a new array)."""
        return self.covariance_sqrt @ self.covariance_sqrt.T

    def covariance_trace(self) -> float:
        """trace P = ||S||_F^2."""
        return float(np.sum(self.covariance_sqrt**2))

    @property
    def adaptation_enabled(self) -> bool:
        return bool(self.kernel_arrays.adapt[0] != 0.0)

    @adaptation_enabled.setter
    def adaptation_enabled(self, enabled: bool) -> None:
        self.kernel_arrays.adapt[0] = 1.0 if enabled else 0.0

    def set_adaptation(self, enabled: bool) -> str:
        """Enable or freeze the update of theta and P; what was done, in words."""
        self.adaptation_enabled = enabled
        return 'adaptation ' + ('enabled' if enabled else 'disabled')

    def record_labels(self) -> tuple[str, ...]:
        return self.config.record_labels()

    def record(self) -> np.ndarray:
        """[trace P, theta_1 .. theta_3nc] now (a new array)."""
        out = np.empty(1 + self.config.n_theta)
        rcac_record(self.kernel_arrays, out)
        return out

    def step(self, performance_m: float, exogenous: float, reference_m: float = 0.0) -> float:
        """Take z(k) (m) and w(k); return u(k) (N). Raises RcacNumericalError per policy.

        ``reference_m`` (r(k)) enters the control law only through z and, for
        exogenous_signal 'command', w; the growing force bound compares z with it.
        """
        control, status = _rcac_step_from_python(
            self._layout, self._buffer, float(performance_m), float(exogenous), float(reference_m)
        )
        if status == STATUS_OK:
            return control
        inputs = f'z = {performance_m!r}, w = {exogenous!r}'
        return apply_nonfinite_policy(self, control, status, RcacNumericalError, inputs)


def paper_to_standard(
    alpha_paper: float, control_weight_paper: float, leading_markov: float
) -> tuple[float, float]:
    """(alpha, R_u) of the standard form equivalent to the paper form's, given H_d."""
    return alpha_paper / leading_markov**2, control_weight_paper * leading_markov**2


def transfer_numerator(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Numerator coefficients (highest power first) of c (qI - a)^-1 b for one input and one
    output, over the denominator det(qI - a): det(qI - a + b c) - det(qI - a), each from the
    eigenvalues (numpy.poly), the arithmetic of scipy.signal.ss2tf with D = 0."""
    return np.poly(a - b @ c) - np.poly(a)


def nominal_filter(
    plant: PlantConfig, config: RcacConfig, actuation_delay_samples: int = 0
) -> np.ndarray:
    """Numerator of G_f for u -> z (z = r - y, hence the minus) from the nominal linear model
    (``config.nominal_model`` of ``plant``, :mod:`.nominal`).

    The path is force on the actuated mass -> position of the performance mass, sampled at the
    control period (decimation h); given ``markov_parameters`` win.

    With a computation delay delta = ``actuation_delay_samples`` (``loop``, core/loop.py: u(k)
    acts over [k + delta, k + delta + 1]) the path is the delayed one the controller sees
    (``plant.delayed_control_period_model``; at decimation 1 q^-delta times the plant, so G_f
    of Eq. (21) shifts by delta samples: H_d q^-d becomes H_d q^-(d + delta)). Given
    ``markov_parameters`` and ``relative_degree`` are the plant's, as the paper prints them:
    delta zeros go before the H_i and d counts delta more; at decimation > 1 the delay is a
    fraction of the control period, which given Markov parameters cannot carry (refused).
    """
    delay = actuation_delay_samples
    shift = delay // config.decimation  # whole control periods of delay
    if config.markov_parameters:
        if delay % config.decimation:
            raise ConfigError(
                'markov_parameters',
                config.markov_parameters,
                'none (G_f from the nominal model) with decimation > 1 and '
                'loop.actuation_delay_samples > 0',
                reason='the delay is a fraction of the control period',
            )
        markov = np.r_[np.zeros(shift), np.asarray(config.markov_parameters)]
        return filter_coefficients(config, markov, degree_shift=shift)
    plant = nominal_plant(plant, config.nominal_model)
    count = config.relative_degree + shift + config.filter_terms + 2 * plant.n_masses + 2
    markov_u_to_z = -markov_parameters(plant, count, config.decimation, delay)
    numerator = None
    if config.filter_mode == 'numerator':
        numerator = -_delayed_numerator(plant, config.decimation, delay)
    return filter_coefficients(config, markov_u_to_z, numerator, degree_shift=shift)


def _delayed_numerator(plant: PlantConfig, decimation: int, delay_samples: int) -> np.ndarray:
    """Numerator n_1, n_2, ... (of q^-1, q^-2, ...) of force -> performance position at the
    control period, over q^m (m its length): the sampled numerator of G_f's filter_mode
    'numerator'. With a computation delay, x(m+1) = A x + B_now u(m) + B_before u(m-1)
    (``plant.delayed_control_period_model``), so y / u = (q N_now(q) + N_before(q)) / (q
    det(qI - A)): one coefficient more, and N_now = 0 (exactly) when the delay is a whole
    control period."""
    if delay_samples == 0:
        return transfer_numerator(*control_period_model(plant, decimation))[1:]
    a_step, b_now, b_before, c_out = delayed_control_period_model(plant, decimation, delay_samples)
    now = transfer_numerator(a_step, b_now, c_out)[1:]
    before = transfer_numerator(a_step, b_before, c_out)[1:]
    return np.r_[now, 0.0] + np.r_[0.0, before]


def build(
    config: RcacConfig, plant: PlantConfig, actuation_delay_samples: int = 0
) -> RcacController:
    """RCAC with G_f from the nominal model at the control period (decimation h), of the path
    delayed by ``actuation_delay_samples`` (:func:`nominal_filter`)."""
    numerator = nominal_filter(plant, config, actuation_delay_samples)
    leading = numerator[np.flatnonzero(numerator)[0]] if np.any(numerator != 0.0) else 0.0
    smallest = 1.0 / np.finfo(np.float64).max  # below it, 1 / leading is not finite
    finite = np.all(np.isfinite(numerator)) and abs(leading) > smallest
    if not finite:
        given = bool(config.markov_parameters)
        raise ConfigError(
            'markov_parameters' if given else 'filter_mode',
            config.markov_parameters if given else config.filter_mode,
            'Markov parameters whose G_f is finite, with a leading one of finite inverse',
            reason='G_f is not finite' + ('' if given else " for the plant's nominal model"),
        )
    control_period_s = config.decimation * plant.sample_period_s
    denominator = filter_denominator(config, numerator.size, control_period_s)
    if denominator.size and np.max(np.abs(np.roots(np.r_[1.0, denominator]))) >= 1.0:
        # an m-fold pole: its expanded (direct-form) coefficients round to an unstable
        # polynomial once m is large (about 20 here), a perturbation of eps^(1/m)
        raise ConfigError(
            'filter_pole_rad_s',
            config.filter_pole_rad_s,
            "0 (FIR G_f), or filter_mode 'markov' (a shorter numerator)",
            reason=f'(q - p)^{denominator.size} rounds to an unstable denominator',
        )
    return RcacController(config, numerator, denominator, control_period_s)


CONFIG = RcacConfig
"""The config class of this controller (the registry reads it)."""
