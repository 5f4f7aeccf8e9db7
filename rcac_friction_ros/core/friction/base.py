"""What every friction model shares: the config base, the shared settings, the kernel contract.

A model is one module of this package holding

- ``NAME`` (the ``friction.mass_<i>.model`` value),
- a frozen config dataclass (a :class:`FrictionConfigBase`) whose fields are declared with
  :func:`~rcac_friction_ros.core.spec.setting` (or the shared declarations below),
- ``update(params, state, dq_m, dt_s) -> force_n`` and ``at_rest(params, state) -> force_n``,
  numba kernels on the flat ``params`` / ``state`` vectors of its config,

and one entry in :mod:`.registry`. Every model is advanced by the displacement increment
``dq_m`` over an interval of length ``dt_s`` (motion linear in between, velocity
``dq_m / dt_s``) and returns the friction force at the end of the interval, in the sign of
Eq. (2): positive when it opposes positive motion.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..spec import MAGNITUDE_LIMIT, SMALLEST_MAGNITUDE, setting

UPDATE_WORK_NS = 60.0
"""One update of a model without elements (Dahl, LuGre, static), rounded up (ns): measured
5 to 55 ns above the frictionless plant sub-step, LuGre (two exponentials) the slowest."""


class FrictionConfigBase:
    """Methods every model config has; a model overrides what differs."""

    model: ClassVar[str]

    def params(self) -> np.ndarray:
        """Flat parameter vector in the layout the model's kernels read."""
        raise NotImplementedError

    def state_size(self) -> int:
        return 1

    def relaxed_state(self, position_m: float = 0.0) -> np.ndarray:
        """Zero force at ``position_m``."""
        return np.zeros(self.state_size())

    def force_bound_n(self) -> float:
        """Largest |F| the model can produce from a relaxed start (inf: rate dependent)."""
        return math.inf

    def update_work_ns(self) -> float:
        """Estimated time of one ``update`` kernel call (ns, the reference machine of
        ``core.config.MAX_WORK_S``); a model with elements overrides it."""
        return UPDATE_WORK_NS


# Settings shared by several models: declared once, used by name in each config. Every
# physical setting of a model lies within SMALLEST_MAGNITUDE (or 0) .. MAGNITUDE_LIMIT
# (core/spec.py), so that no product in a kernel overflows.
def coulomb_force_n():
    return setting(
        1.0,
        'Coulomb friction level: f_C of Eqs. (6) and (9) and of the static map',
        unit='N',
        symbol='f_C',
        low=SMALLEST_MAGNITUDE,
        high=MAGNITUDE_LIMIT,
    )


def stiction_force_n(positive: bool = False):
    return setting(
        1.5,
        'Break-away (stiction) level: f_s of Eq. (9) and of the static map',
        unit='N',
        symbol='f_s',
        low=SMALLEST_MAGNITUDE if positive else 0.0,
        high=MAGNITUDE_LIMIT,
    )


def stribeck_velocity_mps():
    return setting(
        0.001,
        'Stribeck velocity: v_s of Eq. (9) and of the static map',
        unit='m/s',
        symbol='v_s',
        low=SMALLEST_MAGNITUDE,
        high=MAGNITUDE_LIMIT,
    )


def viscous_n_s_per_m():
    return setting(
        0.4,
        'Viscous friction coefficient: sigma_3 of Eq. (8) (the paper says "mass"), and of the '
        'static map',
        unit='N s/m',
        symbol='sigma_3',
        low=0.0,
        high=MAGNITUDE_LIMIT,
    )
