"""The vector and matrix loops of the RCAC kernel, each in a fixed order (reproducible to the
bit wherever the arrays lie) and without allocation."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def dot(x, y):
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
def total(x):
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
def all_finite(x):
    """Whether every entry of x is finite: x_i 0 is 0 for finite x_i and NaN otherwise, so
    the sum (no branch per entry, vectorised) is finite exactly when they all are."""
    total = 0.0
    for i in range(x.shape[0]):
        total += x[i] * 0.0
    return math.isfinite(total)


@njit(cache=True, inline='always')
def row_combinations(matrix, w1, w2, scale, out1, out2):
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
def rank_two_update(matrix, left1, left2, right1, right2, scale):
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
def copy_vector(source, target):
    """target[:] = source, element by element (numba's slice assignment allocates a
    temporary in case the two overlap)."""
    for i in range(source.shape[0]):
        target[i] = source[i]


@njit(cache=True, inline='always')
def set_row(matrix, row, vector):
    """matrix[row, :] = vector, indexed in place (a row view costs a reference count)."""
    for i in range(vector.shape[0]):
        matrix[row, i] = vector[i]


@njit(cache=True, inline='always')
def copy_row(matrix, source, target):
    """matrix[target, :] = matrix[source, :], indexed in place."""
    for i in range(matrix.shape[1]):
        matrix[target, i] = matrix[source, i]
