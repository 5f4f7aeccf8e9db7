"""The RCAC kernel: the arrays it works on, one sample (:func:`rcac_step`) and the record
(:func:`rcac_record`)."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ..base import STATUS_NONFINITE_INPUT, STATUS_NONFINITE_OUTPUT, STATUS_OK
from .force_bound import (
    BOUND_PENDING,
    BOUND_SQRT_ALPHA,
    BOUND_SQRT_WEIGHT,
    BOUND_THETA0,
    bounded_limit,
)
from .linalg import copy_row, copy_vector, dot, set_row, total
from .square_root_rls import rls_update


class RcacSettings(NamedTuple):
    """The fixed settings the kernel reads (from :class:`~.config.RcacConfig` and G_f)."""

    order: int  # n_c
    row_scale: float  # s of the retrospective row: 1/g_lead (paper form) or 1 (standard)
    sqrt_control_weight: float  # sqrt(R_u)
    forgetting_factor: float  # lambda
    force_limit_n: float  # inf without saturation
    use_current_sample: bool
    n_numerator: int  # numerator taps of G_f; the rest of filter_coeffs is its denominator


class RcacScratch(NamedTuple):
    """The kernel's (n,) scratch vectors, views of the rows of ``RcacArrays.scratch``. One
    array holds all nine because a call from Python unboxes every array of RcacArrays (about
    40 ns each, core/kernel_call.py)."""

    f1: np.ndarray  # S' a1
    g: np.ndarray  # S' a2, then f2
    s_f1: np.ndarray  # S f1
    s_g: np.ndarray  # S g, then S1 f2
    left1: np.ndarray  # c1 S f1
    left2: np.ndarray  # c2 S1 f2
    row1: np.ndarray  # retrospective row a1 = s Phi_f
    row2: np.ndarray  # control-weight row a2 = sqrt(R_u) Phi
    theta_backup: np.ndarray  # theta before the update (restored on a non-finite step)


SCRATCH_ROWS = RcacScratch._fields
"""The rows of ``RcacArrays.scratch``, in order."""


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
    scratch: np.ndarray  # (len(SCRATCH_ROWS), n) the rows of RcacScratch
    bound: np.ndarray  # (BOUND_SIZE,) the force bound and its growth window (BOUND_* indices)


@njit(cache=True, inline='always')
def scratch_rows(scratch):
    """The rows of ``scratch`` as :class:`RcacScratch` (views: no copy)."""
    return RcacScratch(
        scratch[0],
        scratch[1],
        scratch[2],
        scratch[3],
        scratch[4],
        scratch[5],
        scratch[6],
        scratch[7],
        scratch[8],
    )


@njit(cache=True)
def _push(regressor, block, order, value):
    """Shift block ``block`` (0: u, 1: z, 2: w) of the regressor by one lag, insert ``value``."""
    start = block * order
    for i in range(order - 1, 0, -1):
        regressor[start + i] = regressor[start + i - 1]
    regressor[start] = value


@njit(cache=True, inline='always')
def rcac_step(arrays, performance, exogenous, reference):
    """One RCAC sample: update theta with z(k) (Eqs. (20)-(22)), return (u(k), status).

    ``arrays`` is :attr:`~.controller.RcacController.kernel_arrays` (:class:`RcacArrays`).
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
    work = scratch_rows(arrays.scratch)
    row1, row2 = work.row1, work.row2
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
                copy_row(phi_history, n_filter + tap - 1, n_filter + tap)
                u_history[n_filter + tap] = u_history[n_filter + tap - 1]
            set_row(phi_history, n_filter, row1)
            u_history[n_filter] = filtered_u
    if adapt:
        copy_vector(theta, work.theta_backup)
        scale = settings.row_scale
        sqrt_weight = arrays.bound[BOUND_SQRT_WEIGHT]
        for i in range(n):
            row1[i] *= scale
            row2[i] = sqrt_weight * regressor[i]
        inv_root_lambda = 1.0 / math.sqrt(settings.forgetting_factor)
        target = scale * (filtered_u - performance)
        use_row2 = sqrt_weight != 0.0
        status = rls_update(arrays, work, target, 0.0, use_row2, inv_root_lambda)

    control = dot(theta, regressor)
    if status == STATUS_OK and not math.isfinite(control):
        status = STATUS_NONFINITE_OUTPUT
    if status != STATUS_OK:  # theta back to its last finite value; S was not written
        control = last_u
        if adapt:
            copy_vector(work.theta_backup, theta)
    limit = bounded_limit(arrays.bound, control, performance, reference)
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
        copy_row(phi_history, tap - 1, tap)
        u_history[tap] = u_history[tap - 1]
    if n_filter > 0:
        set_row(phi_history, 0, regressor)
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
    theta, p_sqrt = arrays.theta, arrays.p_sqrt
    column_sums = scratch_rows(arrays.scratch).left1
    n = theta.shape[0]
    for j in range(n):
        column_sums[j] = 0.0
    for i in range(n):
        for j in range(n):
            column_sums[j] += p_sqrt[i, j] * p_sqrt[i, j]
    out[0] = total(column_sums)
    for i in range(n):
        out[1 + i] = theta[i]
