"""The controllers by ``controller.type``, and the kernels that dispatch on the type code.

Adding a controller: its module in this package, one entry in ``CONTROLLERS``, one field in
:class:`ControllerSet` and one branch in :func:`controller_step` and :func:`controller_record`
(docs/architecture.md). The compiled loop receives every controller's arrays in one
:class:`ControllerSet` (the inactive ones as small placeholders) and the active one's code:
numba compiles one loop for all controllers, and a cached one.
"""

from __future__ import annotations

from typing import NamedTuple

from numba import njit

from ..plant import PlantConfig
from . import pid, rcac
from .pid import PidArrays
from .rcac import RcacArrays

RCAC, PID = range(2)
CONTROLLERS = {rcac.TYPE: rcac, pid.TYPE: pid}
"""Module per controller type; the type code is the position here."""
CONFIG_CLASSES = {rcac.TYPE: rcac.RcacConfig, pid.TYPE: pid.PidConfig}
CONTROLLER_TYPES = tuple(CONTROLLERS)
CODE_OF = {name: code for code, name in enumerate(CONTROLLER_TYPES)}


class ControllerSet(NamedTuple):
    """One arrays structure per controller type; only the active one is real."""

    rcac: RcacArrays
    pid: PidArrays


def build_controller(controller_config, plant_config: PlantConfig):
    """The controller of ``controller_config`` for the nominal model ``plant_config``."""
    return CONTROLLERS[controller_config.controller_type].build(controller_config, plant_config)


def controller_set(controller) -> ControllerSet:
    """``controller``'s arrays in their slot, placeholders in the others."""
    slots = {name: module.placeholder_arrays() for name, module in CONTROLLERS.items()}
    slots[controller.config.controller_type] = controller.kernel_arrays
    return ControllerSet(**slots)


@njit(cache=True, inline='always')
def controller_step(code, controllers, performance, exogenous, reference):
    """u(k) and a status from controller ``code`` (see each module's step kernel)."""
    if code == PID:
        return pid.pid_step(controllers.pid, performance, exogenous, reference)
    return rcac.rcac_step(controllers.rcac, performance, exogenous)


@njit(cache=True, inline='always')
def controller_record(code, controllers, out):
    """The record of controller ``code`` into ``out``."""
    if code == PID:
        pid.pid_record(controllers.pid, out)
    else:
        rcac.rcac_record(controllers.rcac, out)
