"""The scenario: one closed-loop experiment, as the core's types (no file format here).

A scenario is a plant with friction per mass (:mod:`.plant`, :mod:`.friction`), a command
(:mod:`.commands`), a controller (:mod:`.controllers`, selected by ``controller.type``), a
duration and a record period. Each config declares its settings once
(:func:`~.spec.setting`); the scenario file package (``rcac_friction_ros.scenarios``)
reads and writes them as ROS 2 parameter files.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .commands import CommandConfig
from .controllers.registry import CONFIG_CLASSES as CONTROLLER_CLASSES
from .controllers.registry import CONTROLLER_TYPES
from .plant import PlantConfig
from .spec import SPEC, ConfigError, Spec, setting, validate

__all__ = ['CONTROLLER_CLASSES', 'CONTROLLER_TYPES', 'MAX_SAMPLES', 'Scenario']

MAX_SAMPLES = 20_000_000
"""Most samples of one run (5.6 h at 1 kHz): the offline histories take about 8 (5 + 3 N)
bytes a sample, 1.3 GB at this bound for one mass; beyond it a run is refused, not attempted."""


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

    def __post_init__(self):
        validate(self)
        h = self.plant.sample_period_s
        samples = self.duration_s / h
        if not samples <= MAX_SAMPLES:  # also inf (1e308 s at 1e-308 s)
            raise ConfigError(
                'duration_s',
                self.duration_s,
                f'at most {MAX_SAMPLES:,} samples of h = {h:g} s, i.e. <= {MAX_SAMPLES * h:g} s',
                reason=f'{samples:.3g} samples',
            )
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

    @property
    def n_samples(self) -> int:
        return int(round(self.duration_s / self.plant.sample_period_s))

    def with_duration(self, duration_s: float) -> Scenario:
        """The same scenario run for ``duration_s`` (s)."""
        return dataclasses.replace(self, duration_s=float(duration_s))
