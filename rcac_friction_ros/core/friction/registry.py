"""The friction models by name and kind code, and the one kernel that dispatches on the code.

Adding a model: its module in this package, one entry in ``MODELS`` and one branch in
:func:`friction_update` and :func:`friction_at_rest` (docs/architecture.md).
"""

from __future__ import annotations

from numba import njit

from . import dahl, gms, lugre, maxwell_slip, none_model, static

MODELS = (none_model, dahl, lugre, maxwell_slip, static, gms)
"""The model modules; a model's kind code is its index here."""

NONE, DAHL, LUGRE, MAXWELL_SLIP, STATIC, GMS = range(len(MODELS))
CONFIG_CLASSES = {module.NAME: module.CONFIG for module in MODELS}
MODEL_NAMES = tuple(CONFIG_CLASSES)
KIND_OF = {name: kind for kind, name in enumerate(MODEL_NAMES)}
TITLES = {module.NAME: module.TITLE for module in MODELS}


@njit(cache=True, inline='always')
def friction_update(kind, params, state, dq_m, dt_s):
    """Advance model ``kind`` by ``dq_m`` (m) over ``dt_s`` (s); the force (N) at the end."""
    if kind == DAHL:
        return dahl.update(params, state, dq_m, dt_s)
    if kind == LUGRE:
        return lugre.update(params, state, dq_m, dt_s)
    if kind == MAXWELL_SLIP:
        return maxwell_slip.update(params, state, dq_m, dt_s)
    if kind == STATIC:
        return static.update(params, state, dq_m, dt_s)
    if kind == GMS:
        return gms.update(params, state, dq_m, dt_s)
    return 0.0


@njit(cache=True)
def friction_at_rest(kind, params, state):
    """Force (N) held by the state of model ``kind`` when not moving."""
    if kind == DAHL:
        return dahl.at_rest(params, state)
    if kind == LUGRE:
        return lugre.at_rest(params, state)
    if kind == MAXWELL_SLIP:
        return maxwell_slip.at_rest(params, state)
    if kind == GMS:
        return gms.at_rest(params, state)
    return 0.0
