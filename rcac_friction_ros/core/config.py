"""The scenario: one closed-loop experiment, as the core's types (no file format here).

A scenario is a plant with friction per mass (:mod:`.plant`, :mod:`.friction`), a command
(:mod:`.commands`), a controller (:mod:`.controllers`, selected by ``controller.type``), the
loop's timing (:class:`~.loop.LoopConfig`: the computation delay), a duration and a record
period. Each config declares its settings once
(:func:`~.spec.setting`); the scenario file package (``rcac_friction_ros.scenarios``)
reads and writes them as ROS 2 parameter files.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .commands import CommandConfig
from .controllers.registry import CONFIG_CLASSES as CONTROLLER_CLASSES
from .controllers.registry import CONTROLLER_TYPES
from .events import ScenarioEvent, checked_events
from .loop import LoopConfig
from .plant import PlantConfig
from .spec import SPEC, ConfigError, Spec, setting, validate

__all__ = ['CONTROLLER_CLASSES', 'CONTROLLER_TYPES', 'MAX_SAMPLES', 'MAX_WORK_S', 'Scenario']

MAX_SAMPLES = 20_000_000
"""Most samples of one run (5.6 h at 1 kHz): the offline histories take about 8 (5 + 3 N)
bytes a sample, 1.3 GB at this bound for one mass; beyond it a run is refused, not attempted."""

MAX_WORK_S = 120.0
"""Most estimated computation of one run (s): about what MAX_SAMPLES samples of the paper's
1-DOF examples take (RCAC n_c = 20, one mass, one sub-step: 4.5 us a sample measured, 5.8 us
estimated, 115 s at the bound). Beyond it a run is refused at load, naming the setting.

The estimate (:func:`estimated_work_s`) adds, in ns measured on the reference machine (Intel
Xeon, 2 cores, the compiled engine, best of three; 2026-12), rounded up: per sample the loop
(``LOOP_WORK_NS``), ``plant.substeps`` plant sub-steps (``PlantConfig.substep_work_ns``: 32 ns
for one frictionless mass, 84 ns with LuGre, 122 us for 100 masses) and, every ``decimation``
samples, a controller step (``update_work_ns``: RCAC n_c = 20 about 4.5 us, n_c = 200 374 us);
once per build, the controller's nominal model (``build_work_ns``: G_f sums the powers of A over
substeps x decimation fine steps in Python, about 20 us a fine step for one mass). A scenario is
built twice by rcac-sim (at load and to run), once by a node. Checked against runs of 0.03 to
15 s (1 to 100 masses, RCAC n_c up to 200, 1000 friction elements, up to 100000 sub-steps):
measured / estimated 0.3 to 1.1."""

LOOP_WORK_NS = 300.0
"""The engine loop per sample besides plant and controller (ns; PID with one mass: 365 ns a
sample in all, measured)."""
LOOP_WORK_PER_MASS_NS = 20.0
"""Writing one mass's position, velocity and friction to the histories (ns), rounded up."""
BUILDS_PER_RUN = 2
"""The controller is built at load and again by the engine (rcac-sim); a node builds once."""


def estimated_work_s(plant: PlantConfig, controller, n_samples: int, substeps: int) -> float:
    """Estimated computation (s on the reference machine of :data:`MAX_WORK_S`) of a run of
    ``n_samples`` with ``plant`` at ``substeps`` sub-steps a sample and ``controller``."""
    per_sample_ns = (
        LOOP_WORK_NS
        + LOOP_WORK_PER_MASS_NS * plant.n_masses
        + substeps * plant.substep_work_ns()
        + controller.update_work_ns(plant.n_masses) / controller.decimation
    )
    build_ns = BUILDS_PER_RUN * controller.build_work_ns(plant, substeps)
    return (n_samples * per_sample_ns + build_ns) * 1e-9


def _fitting_duration_s(plant: PlantConfig, controller, substeps: int) -> float:
    """The longest run (s) within :data:`MAX_WORK_S` at ``substeps``; 0 if none fits."""
    fixed_s = estimated_work_s(plant, controller, 0, substeps)
    per_sample_s = estimated_work_s(plant, controller, 1, substeps) - fixed_s
    samples = math.floor(max(0.0, MAX_WORK_S - fixed_s) / per_sample_s)
    return samples * plant.sample_period_s


def _rounded_down(value: float) -> float:
    """``value`` (> 0) cut to three significant digits, never rounded up."""
    scale = 10.0 ** (math.floor(math.log10(value)) - 2)
    return math.floor(value / scale) * scale


def _work_error(scenario: Scenario, work_s: float) -> ConfigError:
    """The error for a run over :data:`MAX_WORK_S`: plant.substeps if fewer sub-steps fit,
    else duration_s; the allowed text says what fits with the other settings."""
    plant, controller, n_samples = scenario.plant, scenario.controller, scenario.n_samples
    masses = f'{plant.n_masses} mass' + ('es' if plant.n_masses > 1 else '')
    reason = (
        f'an estimated {work_s:.3g} s of computation ({n_samples:,} samples x '
        f'{plant.substeps} sub-step{"s" if plant.substeps > 1 else ""}, {masses}, '
        f'{controller.controller_type})'
    )
    limit = f'at most {MAX_WORK_S:g} s of computation'

    def fits(substeps: int) -> bool:
        return estimated_work_s(plant, controller, n_samples, substeps) <= MAX_WORK_S

    duration_s = _fitting_duration_s(plant, controller, plant.substeps)
    if plant.substeps > 1 and fits(1):
        low, high = 1, plant.substeps - 1  # the most sub-steps that fit, by bisection
        while low < high:
            middle = (low + high + 1) // 2
            low, high = (middle, high) if fits(middle) else (low, middle - 1)
        shorter = f', or duration_s <= {_rounded_down(duration_s):.3g} s' if duration_s else ''
        return ConfigError(
            'plant.substeps', plant.substeps, f'at most {low} here ({limit}){shorter}', reason
        )
    if duration_s > 0.0:
        allowed = f'<= {_rounded_down(duration_s):.3g} s with this plant and controller ({limit})'
    else:
        duration_s = _fitting_duration_s(plant, controller, 1)
        allowed = f'<= {_rounded_down(duration_s):.3g} s with plant.substeps = 1 ({limit})'
    return ConfigError('duration_s', scenario.duration_s, allowed, reason)


@dataclass(frozen=True)
class Scenario:
    """One closed-loop experiment: plant with friction, command, controller, duration."""

    name: str = dataclasses.field(
        metadata={
            SPEC: Spec(
                'Scenario name; a bundled file is named after it',
                non_empty=True,
                required='always',
            )
        }
    )
    plant: PlantConfig
    command: CommandConfig
    controller: object  # a controller config (controllers.registry.CONFIG_CLASSES)
    duration_s: float = setting(100.0, 'Simulated time', unit='s', low=0.0, low_open=True)
    description: str = setting('', 'Free text describing the experiment')
    theta_record_period_s: float = setting(
        0.01,
        'Period of the controller record (RCAC: theta(k) and trace P)',
        unit='s',
        low=0.0,
        low_open=True,
        note='>= plant.sample_period_s',
    )
    loop: LoopConfig = dataclasses.field(default_factory=LoopConfig)
    """The loop's timing (section ``loop``): the computation delay."""
    events: tuple[ScenarioEvent, ...] = ()
    """``scenario.events``: changes at exact samples (core/events.py), in sample order; an
    event at or after the last sample is kept and never applies (a shortened run)."""

    def __post_init__(self):
        validate(self)
        if not isinstance(self.loop, LoopConfig):
            raise ConfigError('loop', self.loop, 'a LoopConfig')
        h = self.plant.sample_period_s
        samples = self.duration_s / h
        if not samples >= 0.5:  # n_samples rounds it to 0
            raise ConfigError(
                'duration_s',
                self.duration_s,
                f'>= {h:g} s (at least one sample of h = plant.sample_period_s)',
                reason=f'{samples:.3g} samples',
            )
        if not samples <= MAX_SAMPLES:  # also inf (1e308 s at 1e-308 s)
            raise ConfigError(
                'duration_s',
                self.duration_s,
                f'at most {MAX_SAMPLES:,} samples of h = {h:g} s, i.e. <= {MAX_SAMPLES * h:g} s',
                reason=f'{samples:.3g} samples',
            )
        work_s = estimated_work_s(self.plant, self.controller, self.n_samples, self.plant.substeps)
        if not work_s <= MAX_WORK_S:
            raise _work_error(self, work_s)
        if not self.theta_record_period_s >= h:
            raise ConfigError(
                'theta_record_period_s', self.theta_record_period_s, '>= sample_period_s'
            )
        if self.controller.exogenous_signal == 'first_position' and self.plant.n_masses < 2:
            raise ConfigError(
                'controller.exogenous_signal',
                'first_position',
                "'command' (a 1-DOF plant has no separate first mass)",
            )
        object.__setattr__(self, 'events', checked_events(self, tuple(self.events)))

    @property
    def n_samples(self) -> int:
        return int(round(self.duration_s / self.plant.sample_period_s))

    def with_duration(self, duration_s: float) -> Scenario:
        """The same scenario run for ``duration_s`` (s)."""
        return dataclasses.replace(self, duration_s=float(duration_s))
