"""LuGre friction, Eqs. (7)-(9), with an exponential bristle update (exact for constant v)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..spec import MAGNITUDE_LIMIT, SMALLEST_MAGNITUDE, setting, validate
from .base import (
    FrictionConfigBase,
    coulomb_force_n,
    stiction_force_n,
    stribeck_velocity_mps,
    viscous_n_s_per_m,
)

NAME = 'lugre'
TITLE = 'LuGre'


@dataclass(frozen=True)
class LugreConfig(FrictionConfigBase):
    """LuGre: bristle deflection m, Eq. (7); F = sigma_1 m + sigma_2 mdot + sigma_3 v, Eq. (8).

    f_s must be > 0: rho(0) = f_s / sigma_1 of Eq. (9) is the bristle's steady deflection.
    """

    model = NAME
    bristle_stiffness_n_per_m: float = setting(
        1.0e5,
        'sigma_1 of Eqs. (8)-(9), bristle stiffness',
        unit='N/m',
        symbol='sigma_1',
        low=SMALLEST_MAGNITUDE,
        high=MAGNITUDE_LIMIT,
    )
    bristle_damping_n_s_per_m: float = setting(
        math.sqrt(1.0e5),
        'sigma_2 of Eq. (8), bristle damping',
        unit='N s/m',
        symbol='sigma_2',
        low=0.0,
        high=MAGNITUDE_LIMIT,
    )
    viscous_n_s_per_m: float = viscous_n_s_per_m()
    coulomb_force_n: float = coulomb_force_n()
    stiction_force_n: float = stiction_force_n(positive=True)
    stribeck_velocity_mps: float = stribeck_velocity_mps()

    def __post_init__(self):
        validate(self)

    def params(self) -> np.ndarray:
        """[sigma_1 (N/m), sigma_2 (N s/m), sigma_3 (N s/m), f_C (N), f_s (N), v_s (m/s)]."""
        return np.array(
            [
                self.bristle_stiffness_n_per_m,
                self.bristle_damping_n_s_per_m,
                self.viscous_n_s_per_m,
                self.coulomb_force_n,
                self.stiction_force_n,
                self.stribeck_velocity_mps,
            ]
        )


@njit(cache=True)
def _rho(params, velocity_mps):
    """rho(v) of Eq. (9), in m: the steady bristle deflection at velocity v.

    Its force level is never below min(f_C, f_s): with f_s far below f_C the sum cancels to 0
    when rounded, and rho divides the bristle update.
    """
    sigma1, coulomb, stiction, stribeck = params[0], params[3], params[4], params[5]
    ratio = velocity_mps / stribeck
    level = coulomb + (stiction - coulomb) * math.exp(-ratio * ratio)
    return max(level, min(coulomb, stiction)) / sigma1


@njit(cache=True)
def update(params, state, dq_m, dt_s):
    """LuGre, Eqs. (7)-(9), bristle deflection m advanced exactly for constant velocity.

    With v = dq/dt constant, Eq. (7) is linear in m with rate |v|/rho(v), so
    m(t+dt) = m_ss + (m - m_ss) exp(-|dq| / rho(v)), m_ss = sgn(v) rho(v): unconditionally
    stable at any step and any velocity. The force, Eq. (8), is evaluated at the end of the
    interval: F = sigma1 m + sigma2 mdot + sigma3 v with mdot from Eq. (7). state = [m (m)].
    """
    sigma1, sigma2, sigma3 = params[0], params[1], params[2]
    deflection = state[0]
    velocity = dq_m / dt_s
    if dq_m == 0.0:
        return sigma1 * deflection
    rho = _rho(params, velocity)
    steady = rho if velocity > 0.0 else -rho
    deflection = steady + (deflection - steady) * math.exp(-abs(dq_m) / rho)
    state[0] = deflection
    deflection_rate = velocity - abs(velocity) * deflection / rho
    return sigma1 * deflection + sigma2 * deflection_rate + sigma3 * velocity


@njit(cache=True)
def at_rest(params, state):
    return params[0] * state[0]


CONFIG = LugreConfig
"""The config class of this model (the registry reads it)."""
