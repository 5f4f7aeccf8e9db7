"""Contact friction models of Section II, one module each, behind one registry.

Dahl (:mod:`.dahl`, Eq. (6)), LuGre (:mod:`.lugre`, Eqs. (7)-(9)), Maxwell-slip
(:mod:`.maxwell_slip`, Eqs. (10)-(11)), the generalized Maxwell-slip model (:mod:`.gms`,
not in the paper), a static map (:mod:`.static`) and none. The per-step
math lives in numba kernels on flat ``float64`` vectors (``params``, ``state``) so that the
offline engine and the ROS nodes run the same code; :class:`FrictionModel` is the stateful
Python face of one model, :func:`friction_config` builds a model's config by name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ..spec import ConfigError, field_specs
from .base import FrictionConfigBase
from .registry import (
    CONFIG_CLASSES,
    KIND_OF,
    MODEL_NAMES,
    TITLES,
    friction_at_rest,
    friction_update,
)


def friction_config(model: str = 'none', **settings) -> FrictionConfigBase:
    """The validated config of friction model ``model`` with the given settings.

    Raises
    ------
    ConfigError
        On an unknown model, a setting the model does not have, or an invalid value.
    """
    config_class = CONFIG_CLASSES.get(model) if isinstance(model, str) else None
    if config_class is None:
        raise ConfigError('model', model, ', '.join(MODEL_NAMES))
    known = field_specs(config_class)
    for name in settings:
        if name not in known:
            allowed = ', '.join(known) if known else 'no other settings'
            raise ConfigError(name, reason=f'not a setting of model {model!r}', allowed=allowed)
    return config_class(**settings)


def kind_of(config: FrictionConfigBase) -> int:
    """The kernel code of ``config``'s model."""
    return KIND_OF[config.model]


@njit(cache=True)
def friction_response(kind, params, state, positions_m, times_s):
    """Drive a model along sampled motion; force at every sample (force[0] from state)."""
    forces = np.empty(positions_m.shape[0])
    forces[0] = friction_at_rest(kind, params, state)
    for k in range(1, positions_m.shape[0]):
        dq = positions_m[k] - positions_m[k - 1]
        forces[k] = friction_update(kind, params, state, dq, times_s[k] - times_s[k - 1])
    return forces


@dataclass
class FrictionModel:
    """A stateful friction model: ``update(dq_m, dt_s) -> force_n``, ``reset(position_m)``."""

    config: FrictionConfigBase
    position_m: float = 0.0
    _params: np.ndarray = field(init=False, repr=False)
    _state: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self._params = self.config.params()
        self.reset(self.position_m)

    def reset(self, position_m: float = 0.0) -> None:
        self._state = self.config.relaxed_state(position_m)

    def update(self, dq_m: float, dt_s: float) -> float:
        """Move by ``dq_m`` (m) over ``dt_s`` (s, > 0); return the friction force (N)."""
        if not dt_s > 0.0:
            raise ValueError(f'dt_s = {dt_s!r} is invalid: allowed > 0')
        return friction_update(
            kind_of(self.config), self._params, self._state, float(dq_m), float(dt_s)
        )

    def response(self, times_s: np.ndarray, positions_m: np.ndarray) -> np.ndarray:
        """Force at every sample of a motion linear between samples, from the current state."""
        times_s = np.ascontiguousarray(times_s, dtype=np.float64)
        positions_m = np.ascontiguousarray(positions_m, dtype=np.float64)
        if times_s.shape != positions_m.shape or times_s.ndim != 1:
            raise ValueError('times_s and positions_m must be 1-D arrays of equal length')
        if np.any(np.diff(times_s) <= 0.0):
            raise ValueError('times_s must be strictly increasing')
        return friction_response(
            kind_of(self.config), self._params, self._state, positions_m, times_s
        )

    @property
    def state(self) -> np.ndarray:
        return self._state.copy()


__all__ = [
    'CONFIG_CLASSES',
    'FrictionConfigBase',
    'FrictionModel',
    'MODEL_NAMES',
    'TITLES',
    'friction_config',
    'friction_response',
    'friction_update',
    'kind_of',
]
