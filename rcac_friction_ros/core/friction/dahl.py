"""Dahl friction, Eq. (6) with sgn(qdot) restored (docs/reproduction.md, "Deviations")."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..spec import MAGNITUDE_LIMIT, SMALLEST_MAGNITUDE, setting, validate
from .base import FrictionConfigBase, coulomb_force_n

NAME = 'dahl'
TITLE = 'Dahl'


@dataclass(frozen=True)
class DahlConfig(FrictionConfigBase):
    """Dahl model dF/dxi = sigma |1 - F/f_C sgn(v)|^eps sgn(1 - F/f_C sgn(v)), Eq. (6)."""

    model = NAME
    dahl_stiffness_n_per_m: float = setting(
        0.75,
        'sigma of Eq. (6), slope of the force-deflection curve at F_f = 0',
        unit='N/m',
        symbol='sigma',
        low=SMALLEST_MAGNITUDE,
        high=MAGNITUDE_LIMIT,
    )
    coulomb_force_n: float = coulomb_force_n()
    dahl_shape_exponent: float = setting(
        1.0,
        'epsilon of Eq. (6), shape of the hysteresis loop (>= 1: Lipschitz, rate independent)',
        symbol='epsilon',
        low=1.0,
        high=MAGNITUDE_LIMIT,
    )

    def __post_init__(self):
        validate(self)

    def params(self) -> np.ndarray:
        """[sigma (N/m), f_C (N), eps]."""
        return np.array(
            [self.dahl_stiffness_n_per_m, self.coulomb_force_n, self.dahl_shape_exponent]
        )

    def force_bound_n(self) -> float:
        return self.coulomb_force_n


@njit(cache=True)
def update(params, state, dq_m, dt_s):
    """Dahl, Eq. (6) with sgn(qdot) restored, advanced exactly over one increment.

    Along a monotone increment of length xi = |dq| with direction s = sgn(dq), the
    normalised distance to saturation w = 1 - s F / fC obeys dw/dxi = -(sigma/fC) |w|^eps sgn(w),
    whose closed form is w = w0 exp(-sigma xi / fC) for eps = 1 and
    |w|^(1-eps) = |w0|^(1-eps) + (eps - 1) sigma xi / fC for eps > 1, evaluated as
    |w| = |w0| exp(-log1p(p a |w0|^p) / p), p = eps - 1, a = sigma xi / fC, which stays
    accurate as eps -> 1 (the direct power form loses all digits for eps - 1 < 1e-12).
    Rate independent: ``dt_s`` is not used. state = [F (N)].
    """
    sigma, coulomb, eps = params[0], params[1], params[2]
    force = state[0]
    if dq_m == 0.0:
        return force
    direction = 1.0 if dq_m > 0.0 else -1.0
    travel = abs(dq_m)
    w0 = 1.0 - direction * force / coulomb
    if eps == 1.0:
        w = w0 * math.exp(-sigma * travel / coulomb)
    elif w0 == 0.0:
        w = 0.0
    else:
        excess = eps - 1.0
        growth = math.log1p(excess * sigma * travel / coulomb * abs(w0) ** excess)
        w = math.copysign(abs(w0) * math.exp(-growth / excess), w0)
    force = direction * coulomb * (1.0 - w)
    state[0] = force
    return force


@njit(cache=True)
def at_rest(params, state):
    return state[0]


CONFIG = DahlConfig
"""The config class of this model (the registry reads it)."""
