"""A memoryless map: Coulomb + Stribeck + viscous (the steady-state curve of Eq. (9))."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..spec import validate
from .base import (
    FrictionConfigBase,
    coulomb_force_n,
    stiction_force_n,
    stribeck_velocity_mps,
    viscous_n_s_per_m,
)

NAME = 'static'
TITLE = 'Static (Coulomb-Stribeck-viscous)'


@dataclass(frozen=True)
class StaticConfig(FrictionConfigBase):
    """F = sgn(v)(f_C + (f_s - f_C) exp(-(v/v_s)^2)) + sigma_v v, zero at rest."""

    model = NAME
    coulomb_force_n: float = coulomb_force_n()
    stiction_force_n: float = stiction_force_n()
    stribeck_velocity_mps: float = stribeck_velocity_mps()
    viscous_n_s_per_m: float = viscous_n_s_per_m()

    def __post_init__(self):
        validate(self)

    def params(self) -> np.ndarray:
        """[f_C (N), f_s (N), v_s (m/s), sigma_v (N s/m)]."""
        return np.array(
            [
                self.coulomb_force_n,
                self.stiction_force_n,
                self.stribeck_velocity_mps,
                self.viscous_n_s_per_m,
            ]
        )


@njit(cache=True)
def update(params, state, dq_m, dt_s):
    """The map at the interval's velocity dq/dt; memoryless (``state`` unused)."""
    if dq_m == 0.0:
        return 0.0
    velocity = dq_m / dt_s
    ratio = velocity / params[2]
    magnitude = params[0] + (params[1] - params[0]) * math.exp(-ratio * ratio)
    return math.copysign(magnitude, velocity) + params[3] * velocity


@njit(cache=True)
def at_rest(params, state):
    return 0.0


CONFIG = StaticConfig
"""The config class of this model (the registry reads it)."""
