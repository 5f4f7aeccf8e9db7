"""Phasor arithmetic shared by the analysis (core/analysis.py) and the controllers' own
responses at a tone (``tone_response`` of each controller, controllers/registry.py)."""

from __future__ import annotations

import math

import numpy as np


def sum_of_products(a: np.ndarray, b: np.ndarray) -> complex | float:
    """sum_k a_k b_k without BLAS: correctly rounded products, then numpy's pairwise sum.

    BLAS dot kernels peel to the data's alignment, so their bits depend on where an array lies
    in memory (seen with OpenBLAS's SSE3 kernels on a row view of the theta records); this is
    the same for the same values wherever they are, so a full run and a metrics-only run,
    whose buffers differ, give the same metrics.
    """
    return np.sum(a * b)


def angle_deg(value: complex) -> float:
    """The angle of ``value`` (deg), in (-180, 180]."""
    return math.degrees(math.atan2(value.imag, value.real))


def ratio_or_none(numerator: complex, denominator: complex) -> complex | None:
    """numerator / denominator, None when the denominator is exactly 0."""
    return numerator / denominator if denominator != 0.0 else None
