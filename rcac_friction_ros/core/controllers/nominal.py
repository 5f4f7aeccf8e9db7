"""The nominal model: the linear plant a model-based controller believes in.

RCAC builds G_f (the Markov parameters or the sampled numerator of u -> z) from it, never from
the plant it controls. By default it is the plant's own linear part (masses, K, C,
discretisation; friction is not in G_f, only a bound on it for the settings rule,
:mod:`.auto_settings`). Each value can be given, and each scaled, so a
scenario can put the model off the truth (a mass 30 % heavier: ``mass_scale: 1.3``):

    M_nominal = mass_scale (masses_kg or plant.masses_kg), and likewise K and C.

The sample period, sub-steps, actuated and performance masses are the plant's: they are part
of the loop, not of the model.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..plant import DISCRETISATIONS, PlantConfig
from ..spec import ConfigError, setting, validate

PLANTS_OWN = "the plant's"


@dataclass(frozen=True)
class NominalModelConfig:
    """What the controller assumes of the plant's linear part (module docstring)."""

    masses_kg: tuple[float, ...] = setting(
        (),
        'M_1..M_N of the nominal model, one per mass of plant.masses_kg',
        unit='kg',
        low=0.0,
        low_open=True,
        max_items=100,
        default_note=f'{PLANTS_OWN} plant.masses_kg',
    )
    spring_stiffness_n_per_m: float | None = setting(
        None,
        'K of every link of the nominal model',
        unit='N/m',
        low=0.0,
        default_note=f'{PLANTS_OWN} plant.spring_stiffness_n_per_m',
    )
    damping_n_s_per_m: float | None = setting(
        None,
        'C of every link of the nominal model',
        unit='N s/m',
        low=0.0,
        default_note=f'{PLANTS_OWN} plant.damping_n_s_per_m',
    )
    discretisation: str | None = setting(
        None,
        'Discretisation of the nominal model (plant.discretisation)',
        choices=DISCRETISATIONS,
        default_note=f'{PLANTS_OWN} plant.discretisation',
    )
    friction_force_n: float = setting(
        0.0,
        'Bound on the friction force the controller expects (only the settings rule reads it)',
        unit='N',
        low=0.0,
        note='0: unknown',
    )
    mass_scale: float = setting(
        1.0, 'Factor on every nominal mass (model error)', low=0.0, low_open=True
    )
    stiffness_scale: float = setting(
        1.0, 'Factor on the nominal K (model error)', low=0.0, low_open=True
    )
    damping_scale: float = setting(1.0, 'Factor on the nominal C (model error)', low=0.0)

    def __post_init__(self):
        validate(self)

    def describe(self) -> str:
        """What differs from the plant, in words ('' for the plant's own model)."""
        parts = []
        if self.masses_kg:
            parts.append('M = ' + ', '.join(f'{m:g}' for m in self.masses_kg) + ' kg')
        if self.spring_stiffness_n_per_m is not None:
            parts.append(f'K = {self.spring_stiffness_n_per_m:g} N/m')
        if self.damping_n_s_per_m is not None:
            parts.append(f'C = {self.damping_n_s_per_m:g} N s/m')
        for symbol, factor in (
            ('M', self.mass_scale),
            ('K', self.stiffness_scale),
            ('C', self.damping_scale),
        ):
            if factor != 1.0:
                parts.append(f'{symbol} x{factor:g}')
        if self.discretisation is not None:
            parts.append(self.discretisation)
        if self.friction_force_n:
            parts.append(f'F_f = {self.friction_force_n:g} N')
        return ', '.join(parts)


def nominal_plant(plant: PlantConfig, model: NominalModelConfig) -> PlantConfig:
    """The plant as ``model`` describes it (the true plant when ``model`` has its defaults).

    Raises
    ------
    ConfigError
        Naming ``nominal_model.<setting>`` when the model does not fit the plant (a mass count
        that differs) or gives a plant with a non-finite discrete model.
    """
    masses = model.masses_kg or plant.masses_kg
    if len(masses) != plant.n_masses:
        raise ConfigError(
            'nominal_model.masses_kg',
            model.masses_kg,
            f'{plant.n_masses} value(s), one per mass of plant.masses_kg, or none',
        )
    stiffness = model.spring_stiffness_n_per_m
    damping = model.damping_n_s_per_m
    discretisation = model.discretisation
    try:
        return dataclasses.replace(
            plant,
            masses_kg=tuple(model.mass_scale * m for m in masses),
            spring_stiffness_n_per_m=model.stiffness_scale
            * (plant.spring_stiffness_n_per_m if stiffness is None else stiffness),
            damping_n_s_per_m=model.damping_scale
            * (plant.damping_n_s_per_m if damping is None else damping),
            discretisation=plant.discretisation if discretisation is None else discretisation,
        )
    except ConfigError as error:  # the plant's own check, worded for the model
        raise ConfigError(
            'nominal_model', allowed='a model whose discrete A and B are finite', reason=str(error)
        ) from error


__all__ = ['NominalModelConfig', 'nominal_plant']
