"""The controllers by ``controller.type``, and the kernels that dispatch on the arrays' type.

Adding a controller: its module in this package, one entry in ``CONTROLLERS`` and one branch
in :func:`_step_for` and :func:`_record_for` (docs/architecture.md). The compiled loop receives
the active controller's kernel arrays; numba compiles (and caches) one loop per arrays type,
with that controller's step inlined, so a controller costs nothing where it is not used.
"""

from __future__ import annotations

from numba import types
from numba.extending import overload

from ..plant import PlantConfig
from . import pid, rcac

CONTROLLERS = {rcac.TYPE: rcac, pid.TYPE: pid}
"""Module per controller type."""
CONFIG_CLASSES = {name: module.CONFIG for name, module in CONTROLLERS.items()}
CONTROLLER_TYPES = tuple(CONTROLLERS)


def build_controller(
    controller_config, plant_config: PlantConfig, actuation_delay_samples: int = 0
):
    """The controller of ``controller_config`` for the nominal model ``plant_config`` in a loop
    whose force acts ``actuation_delay_samples`` samples after it is computed (core/loop.py)."""
    module = CONTROLLERS[controller_config.controller_type]
    return module.build(controller_config, plant_config, actuation_delay_samples)


def controller_step(arrays, performance, exogenous, reference):
    """(u(k), status) of the controller whose kernel arrays ``arrays`` are (compiled code only:
    the implementation is chosen by the type of ``arrays``)."""
    raise NotImplementedError('controller_step is called from compiled code only')


def controller_record(arrays, out):
    """The record of the controller whose kernel arrays ``arrays`` are into ``out`` (compiled
    code only)."""
    raise NotImplementedError('controller_record is called from compiled code only')


def _arrays_class(arrays):
    return arrays.instance_class if isinstance(arrays, types.BaseNamedTuple) else None


@overload(controller_step)
def _step_for(arrays, performance, exogenous, reference):
    kind = _arrays_class(arrays)
    if kind is rcac.RcacArrays:
        return lambda arrays, performance, exogenous, reference: rcac.rcac_step(
            arrays, performance, exogenous, reference
        )
    if kind is pid.PidArrays:
        return lambda arrays, performance, exogenous, reference: pid.pid_step(
            arrays, performance, exogenous, reference
        )
    return None


@overload(controller_record)
def _record_for(arrays, out):
    kind = _arrays_class(arrays)
    if kind is rcac.RcacArrays:
        return lambda arrays, out: rcac.rcac_record(arrays, out)
    if kind is pid.PidArrays:
        return lambda arrays, out: pid.pid_record(arrays, out)
    return None
