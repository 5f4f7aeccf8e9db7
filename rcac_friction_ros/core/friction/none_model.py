"""No friction: F = 0."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from ..spec import validate
from .base import FrictionConfigBase

NAME = 'none'
TITLE = 'No friction'


@dataclass(frozen=True)
class NoFrictionConfig(FrictionConfigBase):
    """A frictionless contact (no settings)."""

    model = NAME

    def __post_init__(self):
        validate(self)

    def params(self) -> np.ndarray:
        return np.zeros(0)

    def force_bound_n(self) -> float:
        return 0.0

    def update_work_ns(self) -> float:
        return 0.0


@njit(cache=True)
def update(params, state, dq_m, dt_s):
    return 0.0


@njit(cache=True)
def at_rest(params, state):
    return 0.0


CONFIG = NoFrictionConfig
"""The config class of this model (the registry reads it)."""
