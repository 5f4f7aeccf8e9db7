"""Maxwell-slip friction, Eqs. (10)-(11): N elastoplastic elements, each a play operator."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..spec import MAGNITUDE_LIMIT, SMALLEST_MAGNITUDE, ConfigError, setting, validate
from .base import FrictionConfigBase

NAME = 'maxwell_slip'
TITLE = 'Maxwell-slip'


@dataclass(frozen=True)
class MaxwellSlipConfig(FrictionConfigBase):
    """Element i: stiffness lambda_i, play half-width Delta_i; F = sum_i lambda_i (q - q_i)."""

    model = NAME
    element_stiffness_n_per_m: tuple[float, ...] = setting(
        (1.0, 0.3, 0.1, 0.4),
        'lambda_i of Eq. (10), one per element',
        unit='N/m',
        symbol='lambda_i',
        low=SMALLEST_MAGNITUDE,
        high=MAGNITUDE_LIMIT,
        min_items=1,
        max_items=1000,
    )
    element_deadband_m: tuple[float, ...] = setting(
        (0.5, 1.0, 0.5, 0.5),
        'Delta_i of Eq. (11), half-width of the play of element i',
        unit='m',
        symbol='Delta_i',
        low=0.0,
        high=MAGNITUDE_LIMIT,
        max_items=1000,
        note='one per element',
    )

    def __post_init__(self):
        validate(self)
        n_elements = len(self.element_stiffness_n_per_m)
        if len(self.element_deadband_m) != n_elements:
            raise ConfigError(
                'element_deadband_m',
                self.element_deadband_m,
                f'{n_elements} values (one per element)',
            )

    def params(self) -> np.ndarray:
        """[N, lambda_1..lambda_N (N/m), Delta_1..Delta_N (m)]."""
        return np.array(
            [
                len(self.element_stiffness_n_per_m),
                *self.element_stiffness_n_per_m,
                *self.element_deadband_m,
            ],
            dtype=np.float64,
        )

    def state_size(self) -> int:
        return 1 + len(self.element_stiffness_n_per_m)

    def relaxed_state(self, position_m: float = 0.0) -> np.ndarray:
        """Every element at ``position_m``: zero force."""
        return np.full(self.state_size(), float(position_m))

    def force_bound_n(self) -> float:
        return float(np.dot(self.element_stiffness_n_per_m, self.element_deadband_m))

    def update_work_ns(self) -> float:
        """20 ns + 1 ns per element, rounded up from 0.85 ns per element (1000 elements:
        873 ns per update, measured with ``core.config.MAX_WORK_S``)."""
        return 20.0 + 1.0 * len(self.element_stiffness_n_per_m)


@njit(cache=True)
def update(params, state, dq_m, dt_s):
    """Element i sits at q_i within [q - Delta_i, q + Delta_i] and is dragged along when q
    reaches the edge of its deadband (Eq. (11)); F = sum_i lambda_i (q - q_i) (Eq. (10)).
    Rate independent, so exact for any increment. state = [q, q_1..q_N] (m)."""
    n_elements = int(params[0])
    position = state[0] + dq_m
    state[0] = position
    force = 0.0
    for i in range(n_elements):
        stiffness = params[1 + i]
        deadband = params[1 + n_elements + i]
        element = state[1 + i]
        if element < position - deadband:
            element = position - deadband
        elif element > position + deadband:
            element = position + deadband
        state[1 + i] = element
        force += stiffness * (position - element)
    return force


@njit(cache=True)
def at_rest(params, state):
    force = 0.0
    n_elements = int(params[0])
    for i in range(n_elements):
        force += params[1 + i] * (state[0] - state[1 + i])
    return force


CONFIG = MaxwellSlipConfig
"""The config class of this model (the registry reads it)."""
