"""The controller interface: what every controller offers the loop, the nodes and the analysis.

A controller is one module of this package holding ``TYPE`` (the ``controller.type`` value), a
frozen config dataclass (a :class:`ControllerConfigBase` with ``decimation`` and
``on_nonfinite``), a numba kernel ``step(arrays, performance, exogenous, reference) ->
(control, status)`` (through :mod:`.registry`), a kernel writing its record, and a Python
class with

- ``step(performance_m, exogenous, reference_m) -> control_n``,
- ``reset() -> message``, ``describe() -> one line``, ``record() -> ndarray`` (labels:
  ``record_labels()``),
- ``adaptation_enabled`` and ``set_adaptation(enabled) -> message``,
- ``kernel_arrays``, the named arrays its kernel works on (shared, not copies);

and a function ``tone_response(config, final_record, control_period_s, omega_per_sample_rad,
phasors) -> dict`` with a one-line ``TONE_RESPONSE_TITLE``: its own response at a command tone
(``controller_residual`` and :data:`CONTROLLER_RESPONSE_KEYS`), read by the analysis through
:mod:`.registry`.

The loop semantics (z = r - y, w, update instants, hold) are not the controller's: they live in
:mod:`rcac_friction_ros.core.loop`.
"""

from __future__ import annotations

from typing import ClassVar, Protocol

import numpy as np

from ..spec import setting

STATUS_OK = 0
STATUS_NONFINITE_INPUT = 1
STATUS_NONFINITE_UPDATE = 2
STATUS_NONFINITE_OUTPUT = 3
STATUS_TEXT = {
    STATUS_NONFINITE_INPUT: 'non-finite measurement or exogenous input',
    STATUS_NONFINITE_UPDATE: 'non-finite theta or P after the update',
    STATUS_NONFINITE_OUTPUT: 'non-finite control output',
}
NONFINITE_POLICIES = ('error', 'hold')
CONTROLLER_RESPONSE_KEYS = (
    'controller_denominator_abs',
    'controller_nearest_pole_distance',
    'internal_model',
    'controller_gain_uz',
    'controller_phase_uz_deg',
    'controller_gain_uw',
    'controller_phase_uw_deg',
)
"""A controller's own response at a command tone, after its ``controller_residual`` (the
``tone_response`` of its registry entry; the analysis's ``tones``); None where it has none."""
UPDATE_WORK_NS = 100.0
"""A controller step with a fixed number of operations (PID), rounded up (ns)."""


class ControllerNumericalError(ArithmeticError):
    """A non-finite value would have left a controller (policy 'error')."""


class ControllerConfigBase:
    """What the loop reads of every controller config."""

    controller_type: ClassVar[str]
    decimation: int
    on_nonfinite: str
    exogenous_signal: str = 'command'  # a controller without a w input ignores it

    def record_labels(self) -> tuple[str, ...]:
        raise NotImplementedError

    def update_work_ns(self, n_masses: int) -> float:
        """Estimated time of one controller step (ns, the reference machine of
        ``core.config.MAX_WORK_S``) for a plant of ``n_masses``."""
        return UPDATE_WORK_NS

    def build_work_ns(self, plant, substeps: int) -> float:
        """Estimated time (ns) of building the controller for ``plant`` (a PlantConfig) run at
        ``substeps`` sub-steps a sample."""
        return 0.0


def apply_nonfinite_policy(controller, control: float, status: int, error: type, inputs: str):
    """``control`` after a kernel step under the controller's ``on_nonfinite`` policy: a
    non-finite status raises ``error`` ('error') or counts a held sample ('hold')."""
    if status == STATUS_OK:
        return control
    if controller.config.on_nonfinite == 'error':
        kind = controller.config.controller_type.upper()
        raise error(f'{kind}: {STATUS_TEXT[status]} ({inputs})')
    controller.held_samples += 1
    return control


class Controller(Protocol):
    """The Python face of a controller (see the module docstring)."""

    config: ControllerConfigBase
    held_samples: int

    def step(self, performance_m: float, exogenous: float, reference_m: float) -> float: ...

    def reset(self) -> str: ...

    def describe(self) -> str: ...

    def record(self) -> np.ndarray: ...

    def record_labels(self) -> tuple[str, ...]: ...

    def set_adaptation(self, enabled: bool) -> str: ...


# Settings every controller declares the same way.
def decimation_setting():
    return setting(
        1,
        'The controller runs every decimation plant samples (control period decimation h)',
        low=1,
        high=1000,
    )


def on_nonfinite_setting():
    return setting(
        'error',
        'error: stop on a non-finite value; hold: keep the last state and u',
        choices=NONFINITE_POLICIES,
    )


def saturation_setting():
    return setting(False, 'Clip the control force to force_limit_n')


def auto_settings_setting(what: str):
    """``auto_settings``: ``what`` names the settings the controller's rule derives."""
    return setting(
        False,
        f'Derive {what} from the nominal model and the command; given keys win',
        default_note='true when the scenario gives none of the settings the rule derives',
    )


def auto_force_factor_setting():
    return setting(
        5.0, 'c of the rule: force_limit_n = c (max |F_ff| + F_f)', low=0.0, low_open=True
    )


def force_limit_setting():
    return setting(
        1000.0, 'Limit of the control force magnitude', unit='N', low=0.0, low_open=True
    )
