"""Generalized Maxwell-slip (GMS) friction: N rate-dependent elastoplastic elements.

Lampaert, Al-Bender and Swevers, "A generalized Maxwell-slip friction model appropriate for
control purposes", IEEE TAC 48(4), 2003; Al-Bender, Lampaert and Swevers, "The generalized
Maxwell-slip model: a novel model for friction simulation and compensation", IEEE TAC 50(11),
2005.

Element i (stiffness k_i, fraction alpha_i, sum alpha_i = 1) holds a force F_i. With the
Stribeck curve s(v) = F_C + (F_S - F_C) exp(-|v / v_s|^delta):

- sticking: dF_i/dt = k_i v, until sgn(v) F_i reaches alpha_i s(v);
- sliding: dF_i/dt = C (sgn(v) alpha_i - F_i / s(v)), until v reverses, when it sticks again;

and the friction force is F = sum_i F_i + sigma_2 v, positive when it opposes positive motion
(a stuck element displaced by +q holds +k_i q). Settings: F_C ``coulomb_force_n``, F_S
``stiction_force_n``, v_s ``stribeck_velocity_mps``, delta ``stribeck_shape_exponent``,
sigma_2 ``viscous_n_s_per_m`` (the package's sigma_3 of LuGre), k_i, alpha_i and C the
``gms_*`` settings.

Slide law. The papers print the sliding law as dF_i/dt = sgn(v) C (alpha_i - F_i / s(v)).
Read literally with s(v) > 0 this is right for v > 0 (F_i relaxes to +alpha_i s at the rate
C / s) but not for v < 0: there it is dF_i/dt = (C / s)(F_i - alpha_i s), whose equilibrium
+alpha_i s is repelling, so an element entering the slide at -alpha_i s runs away to
-infinity. This module uses the odd-symmetric reading dF_i/dt = C (sgn(v) alpha_i - F_i / s(v)):
equal to the printed law for v > 0, its mirror image for v < 0, and equal to
sgn(v) C (alpha_i - |F_i| / s(v)) whenever F_i has the sign of v. A sliding element then
relaxes toward sgn(v) alpha_i s(v) with the time constant s(v) / C, the same for every element.

Start of the slide. An element starts sliding when sgn(v) F_i >= alpha_i s(v), i.e. at its
limit in the direction of motion. An element beyond its limit on the far side (sliding at
-alpha_i s(v_1), then reversed at a speed where s(v_2) < s(v_1)) sticks as the model says an
element does after a reversal, and is unloaded at the rate k_i v; reading the switch as
|F_i| >= alpha_i s(v) would make it slide at once, toward the opposite limit.

Discretisation, exact for a velocity v = dq / dt constant over the interval (so s is constant):

- a sliding element whose direction is opposite to sgn(dq) sticks again first;
- a sticking element moves by k_i dq; if it reaches its limit within the interval it sticks for
  the travel (sgn(dq) alpha_i s - F_i) / k_i and slides for the rest, which it spends at the
  fixed point sgn(dq) alpha_i s of the slide law, so it ends exactly there;
- an element sliding from the start of the interval (or starting it at or beyond its limit)
  follows the exact solution of the linear slide law,
  F_i(dt) = F_eq + (F_i - F_eq) exp(-C dt / s), F_eq = sgn(dq) alpha_i s;
- dq = 0 is a pause, not a reversal: nothing changes (the sliding flags are kept) and the
  force is sum_i F_i.

Each update is a convex combination of the old force and +-alpha_i s, or a stick move that
stops at the limit, so |F_i| <= alpha_i max(F_S, F_C) for every step size and velocity
(unconditionally stable). The attraction rate C must be finite (the settings refuse inf);
the instantaneous limit is reached to rounding once C dt / s > 745, where the exponential
underflows to 0. With a flat Stribeck curve (F_S = F_C) an element enters the slide at its
fixed point, so C has no effect and each element is a Maxwell-slip play operator of stiffness
k_i and deadband alpha_i F_C / k_i.

params = [N, F_C, F_S, v_s, delta, sigma_2, C, k_1..k_N, alpha_1..alpha_N];
state = [F_1..F_N (N), mode_1..mode_N], mode_i = 0 sticking, +1 / -1 sliding in that direction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..spec import MAGNITUDE_LIMIT, SMALLEST_MAGNITUDE, ConfigError, setting, validate
from .base import (
    FrictionConfigBase,
    coulomb_force_n,
    stiction_force_n,
    stribeck_velocity_mps,
    viscous_n_s_per_m,
)

NAME = 'gms'
TITLE = 'Generalized Maxwell-slip (GMS)'

FRACTION_SUM_TOLERANCE = 1e-9  # |sum alpha_i - 1| allowed (rounding of decimal fractions)

# Indices into params (layout in the module docstring); the elements start at _ELEMENTS.
_N, _COULOMB, _STICTION, _STRIBECK, _SHAPE, _VISCOUS, _ATTRACTION, _ELEMENTS = range(8)


@dataclass(frozen=True)
class GmsConfig(FrictionConfigBase):
    """Settings of the GMS model (Lampaert et al. 2003; Al-Bender et al. 2005).

    The defaults follow the package's LuGre values (F_C = 1 N, F_S = 1.5 N, v_s = 1 mm/s,
    sigma_2 = 0.4 N s/m, bristle stiffness 1e5 N/m): the four element stiffnesses add up to
    1e5 N/m, so the initial presliding stiffness equals LuGre's, and with the fractions the
    break-away displacements alpha_i F_S / k_i are 3.75, 10, 22.5 and 60 um, a smooth
    presliding curve spanning LuGre's f_s / sigma_1 = 15 um. C = 1000 N/s gives the slide
    relaxation time s(v) / C of 1 ms (at F_C) to 1.5 ms (at F_S).
    """

    model = NAME

    coulomb_force_n: float = coulomb_force_n()
    stiction_force_n: float = stiction_force_n(positive=True)  # s(v) > 0 for every v
    stribeck_velocity_mps: float = stribeck_velocity_mps()
    stribeck_shape_exponent: float = setting(
        2.0,
        'Stribeck shape exponent: delta of s(v) = F_C + (F_S - F_C) exp(-|v/v_s|^delta)',
        symbol='delta',
        low=SMALLEST_MAGNITUDE,
        high=MAGNITUDE_LIMIT,
    )
    viscous_n_s_per_m: float = viscous_n_s_per_m()
    gms_element_stiffness_n_per_m: tuple[float, ...] = setting(
        (4.0e4, 3.0e4, 2.0e4, 1.0e4),
        'GMS element stiffnesses: k_i, the sticking slope dF_i/dq of element i',
        unit='N/m',
        symbol='k_i',
        low=SMALLEST_MAGNITUDE,
        high=MAGNITUDE_LIMIT,
        min_items=1,
        max_items=1000,
    )
    gms_element_fraction: tuple[float, ...] = setting(
        (0.1, 0.2, 0.3, 0.4),
        'GMS element fractions: alpha_i, element i slides at alpha_i s(v); one per element, '
        'summing to 1',
        symbol='alpha_i',
        low=0.0,
        low_open=True,
        high=1.0,
        min_items=1,
        max_items=1000,
    )
    gms_attraction_n_per_s: float = setting(
        1000.0,
        'GMS attraction rate: C of the sliding law dF_i/dt = C (sgn(v) alpha_i - F_i/s(v))',
        unit='N/s',
        symbol='C',
        low=SMALLEST_MAGNITUDE,
        high=MAGNITUDE_LIMIT,
    )

    def __post_init__(self):
        validate(self)
        n_elements = len(self.gms_element_stiffness_n_per_m)
        fractions = self.gms_element_fraction
        if len(fractions) != n_elements:
            raise ConfigError(
                'gms_element_fraction',
                fractions,
                f'{n_elements} values, one per element, summing to 1',
                f'{len(fractions)} values for {n_elements} elements',
            )
        total = math.fsum(fractions)
        if abs(total - 1.0) > FRACTION_SUM_TOLERANCE:
            raise ConfigError(
                'gms_element_fraction',
                fractions,
                f'values summing to 1 (within {FRACTION_SUM_TOLERANCE:g})',
                f'they sum to {total!r}',
            )

    @property
    def n_elements(self) -> int:
        return len(self.gms_element_stiffness_n_per_m)

    def params(self) -> np.ndarray:
        """[N, F_C, F_S, v_s, delta, sigma_2, C, k_1..k_N, alpha_1..alpha_N]."""
        values = [
            self.n_elements,
            self.coulomb_force_n,
            self.stiction_force_n,
            self.stribeck_velocity_mps,
            self.stribeck_shape_exponent,
            self.viscous_n_s_per_m,
            self.gms_attraction_n_per_s,
            *self.gms_element_stiffness_n_per_m,
            *self.gms_element_fraction,
        ]
        return np.asarray(values, dtype=np.float64)

    def state_size(self) -> int:
        """2 N: the element forces, then the element modes."""
        return 2 * self.n_elements

    def relaxed_state(self, position_m: float = 0.0) -> np.ndarray:
        """Zero force, every element sticking.

        The state holds element forces, not positions, so ``position_m`` does not enter.
        """
        return np.zeros(self.state_size())

    def force_bound_n(self) -> float:
        """max(F_S, F_C) without viscous friction, inf with it (sigma_2 v is unbounded).

        From a relaxed start |F_i| <= alpha_i max(F_S, F_C) (module docstring), and the
        fractions sum to 1.
        """
        if self.viscous_n_s_per_m > 0.0:
            return math.inf
        return max(self.stiction_force_n, self.coulomb_force_n)

    def update_work_ns(self) -> float:
        """60 ns + 2.5 ns per element, rounded up from 2.2 ns per element (1000 elements:
        2.2 us per update, measured with ``core.config.MAX_WORK_S``)."""
        return 60.0 + 2.5 * self.n_elements


@njit(cache=True)
def stribeck_force_n(params, velocity_mps):
    """s(v) = F_C + (F_S - F_C) exp(-|v / v_s|^delta), in N (> 0).

    Never below min(F_C, F_S): with F_S far below F_C the sum cancels to 0 when rounded (F_C =
    1e50, F_S = 1e-50), and s divides the slide law's rate.
    """
    coulomb, stiction = params[_COULOMB], params[_STICTION]
    ratio = abs(velocity_mps / params[_STRIBECK])
    level = coulomb + (stiction - coulomb) * math.exp(-(ratio ** params[_SHAPE]))
    return max(level, min(coulomb, stiction))


@njit(cache=True)
def update(params, state, dq_m, dt_s):
    """Advance the elements by ``dq_m`` over ``dt_s`` (> 0); return F (N) at the end.

    Exact for the constant velocity v = dq_m / dt_s (module docstring); updates ``state`` in
    place; F = sum_i F_i + sigma_2 v.
    """
    if dq_m == 0.0:
        return at_rest(params, state)
    n_elements = int(params[_N])
    velocity = dq_m / dt_s
    direction = 1.0 if dq_m > 0.0 else -1.0
    stribeck = stribeck_force_n(params, velocity)
    decay = math.exp(-params[_ATTRACTION] * dt_s / stribeck)  # slide law over the interval
    total = 0.0
    for i in range(n_elements):
        stiffness = params[_ELEMENTS + i]
        limit = params[_ELEMENTS + n_elements + i] * stribeck  # alpha_i s(v)
        force = state[i]
        mode = state[n_elements + i]
        if mode == -direction:  # velocity reversal: sticks again
            mode = 0.0
        if mode == 0.0 and direction * force < limit:
            trial = force + stiffness * dq_m
            if direction * trial < limit:
                force = trial  # sticks for the whole interval
            else:
                force = direction * limit  # reaches the limit; slides at the fixed point
                mode = direction
        else:  # sliding the whole interval: exact solution of the linear slide law
            target = direction * limit
            force = target + (force - target) * decay
            mode = direction
        state[i] = force
        state[n_elements + i] = mode
        total += force
    return total + params[_VISCOUS] * velocity


@njit(cache=True)
def at_rest(params, state):
    """Force held by the elements when not moving: sum_i F_i (N)."""
    total = 0.0
    for i in range(int(params[_N])):
        total += state[i]
    return total


CONFIG = GmsConfig
"""The config class of this model (the registry reads it)."""
