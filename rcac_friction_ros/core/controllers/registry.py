"""The controllers by ``controller.type``, and the kernels that dispatch on the arrays' type.

Adding a controller: its module in this package, one entry in ``CONTROLLERS`` and
``RESPONSES`` and one branch in :func:`_step_for` and :func:`_record_for`
(docs/architecture.md). The compiled loop receives
the active controller's kernel arrays; numba compiles (and caches) one loop per arrays type,
with that controller's step inlined, so a controller costs nothing where it is not used.
"""

from __future__ import annotations

from numba import types
from numba.extending import overload

from ..plant import PlantConfig
from . import pid
from .rcac import controller as rcac_controller
from .rcac import kernel as rcac_kernel
from .rcac import response as rcac_response

CONTROLLERS = {rcac_controller.TYPE: rcac_controller, pid.TYPE: pid}
"""Module per controller type."""
RESPONSES = {rcac_controller.TYPE: rcac_response, pid.TYPE: pid}
"""Per controller type, the module of its own response at a tone (``tone_response``,
``TONE_RESPONSE_TITLE``; controllers/base.py)."""
CONFIG_CLASSES = {name: module.CONFIG for name, module in CONTROLLERS.items()}
CONTROLLER_TYPES = tuple(CONTROLLERS)


def build_controller(
    controller_config, plant_config: PlantConfig, actuation_delay_samples: int = 0
):
    """The controller of ``controller_config`` for the nominal model ``plant_config`` in a loop
    whose force acts ``actuation_delay_samples`` samples after it is computed (core/loop.py)."""
    module = CONTROLLERS[controller_config.controller_type]
    return module.build(controller_config, plant_config, actuation_delay_samples)


def tone_response(
    config, final_record, control_period_s: float, omega_per_sample_rad: float, phasors=None
) -> dict:
    """The controller's own response at the tone W = ``omega_per_sample_rad`` (rad per control
    sample, period ``control_period_s``), from its config and its ``final_record``:
    ``controller_residual`` (from ``phasors``, the measured (U, Z, W) at the controller's
    samples, an iterable; None without them) and ``base.CONTROLLER_RESPONSE_KEYS``."""
    module = RESPONSES[config.controller_type]
    return module.tone_response(
        config, final_record, control_period_s, omega_per_sample_rad, phasors
    )


def tone_response_title(controller_type: str) -> str:
    """One line saying what :func:`tone_response` gives for ``controller_type``."""
    return RESPONSES[controller_type].TONE_RESPONSE_TITLE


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
    if kind is rcac_kernel.RcacArrays:
        return lambda arrays, performance, exogenous, reference: rcac_kernel.rcac_step(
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
    if kind is rcac_kernel.RcacArrays:
        return lambda arrays, out: rcac_kernel.rcac_record(arrays, out)
    if kind is pid.PidArrays:
        return lambda arrays, out: pid.pid_record(arrays, out)
    return None
