"""The RLS update of theta and S (P = S S') in Potter's square-root form, Eq. (22) with the
retrospective and control-weight rows."""

from __future__ import annotations

import math

from numba import njit

from ..base import STATUS_NONFINITE_OUTPUT, STATUS_NONFINITE_UPDATE, STATUS_OK
from .linalg import all_finite, dot, rank_two_update, row_combinations


@njit(cache=True, inline='always')
def rls_update(arrays, work, target1, target2, use_row2, inv_root_lambda):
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

    ``arrays`` is the kernel's :class:`~.kernel.RcacArrays` (theta, S, S', Phi(k)), ``work``
    its scratch rows (:class:`~.kernel.RcacScratch`: the rows a1, a2 in ``row1``, ``row2``).
    """
    theta, p_sqrt, p_sqrt_t, regressor = (
        arrays.theta,
        arrays.p_sqrt,
        arrays.p_sqrt_t,
        arrays.regressor,
    )
    row1, row2 = work.row1, work.row2
    f1, g, sf1, sg = work.f1, work.g, work.s_f1, work.s_g
    n = theta.shape[0]
    # f1 = S' a1, g = S' a2 (a2 = 0 without row 2: g = 0), with S / sqrt(lambda)
    row_combinations(p_sqrt, row1, row2, inv_root_lambda, f1, g)
    row_combinations(p_sqrt_t, f1, g, 1.0, sf1, sg)  # S f1, S g
    if inv_root_lambda != 1.0:
        for i in range(n):
            sf1[i] *= inv_root_lambda
            sg[i] *= inv_root_lambda
    beta1 = dot(f1, f1)
    c1 = 1.0 / (1.0 + beta1 + math.sqrt(1.0 + beta1))
    gain1 = (target1 - dot(row1, theta)) / (1.0 + beta1)
    for i in range(n):
        theta[i] += sf1[i] * gain1
    c2 = 0.0
    if use_row2:
        projection = dot(sf1, row2)  # (S f1) . a2
        for j in range(n):
            g[j] -= c1 * projection * f1[j]  # g becomes f2 = S1' a2
        cross = dot(f1, g)
        for i in range(n):
            sg[i] -= c1 * (projection + cross) * sf1[i]  # sg becomes S1 f2
        beta2 = dot(g, g)
        c2 = 1.0 / (1.0 + beta2 + math.sqrt(1.0 + beta2))
        gain2 = (target2 - dot(row2, theta)) / (1.0 + beta2)
        for i in range(n):
            theta[i] += sg[i] * gain2
        if not math.isfinite(gain2):
            return STATUS_NONFINITE_UPDATE
    else:
        for i in range(n):
            sg[i] = 0.0
    if not (math.isfinite(gain1) and math.isfinite(c1) and math.isfinite(c2)):
        return STATUS_NONFINITE_UPDATE
    if not (all_finite(sf1) and all_finite(sg) and all_finite(theta)):
        return STATUS_NONFINITE_UPDATE
    if not math.isfinite(dot(theta, regressor)):
        return STATUS_NONFINITE_OUTPUT
    # S <- S / sqrt(lambda) - c1 (S f1) f1' - c2 (S1 f2) f2', and the same for S'
    left1, left2 = work.left1, work.left2
    for i in range(n):
        left1[i] = c1 * sf1[i]
        left2[i] = c2 * sg[i]
    rank_two_update(p_sqrt, left1, left2, f1, g, inv_root_lambda)
    rank_two_update(p_sqrt_t, f1, g, left1, left2, inv_root_lambda)
    return STATUS_OK
