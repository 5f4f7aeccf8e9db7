"""A sweep's points: the grid's Cartesian product times the random samples, each checked.

Point ids count from 0 in a fixed order: the grid's keys in spec order, the last varying
fastest, and for each grid point the random samples in draw order. A point's settings are
the varied keys' values (and, for a ``scale`` form, the factor under ``<key>:scale``); its
parameters are the base's with the varied keys replaced, what its scenario is built from.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass

from ..scenarios import ScenarioError, scenario_from_parameters
from .forms import SweepError
from .spec import SweepSpec, VariedKey

SPEC_HASH_FORMAT = 1
"""Bumped when what a point means changes, so that an old sweep directory is not resumed."""

SCALE_SUFFIX = ':scale'


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep.

    Attributes
    ----------
    point_id : its place in the sweep's order, from 0.
    settings : {varied key: value, '<key>:scale': factor for a scale form}, in spec order.
    parameters : the full flat scenario parameters of the point.
    grid_index : the index of its value along each grid key (() without a grid).
    """

    point_id: int
    settings: dict
    parameters: dict
    grid_index: tuple[int, ...] = ()


def _settings_of(varied: tuple[VariedKey, ...], indices: tuple[int, ...]) -> dict:
    settings = {}
    for key_values, index in zip(varied, indices, strict=True):
        settings[key_values.key] = key_values.values.values[index]
        if key_values.values.factors is not None:
            settings[key_values.key + SCALE_SUFFIX] = key_values.values.factors[index]
    return settings


def settings_text(settings: dict) -> str:
    """``key = value, ...`` of the varied keys, a scale form's factor as ``(x0.2)``."""
    parts = []
    for key, value in settings.items():
        if key.endswith(SCALE_SUFFIX):
            parts[-1] += f' (x{value:g})'
        else:
            parts.append(f'{key} = {value!r}')
    return ', '.join(parts)


def expand_points(spec: SweepSpec) -> list[SweepPoint]:
    """Every point of ``spec``, in point-id order (see the module docstring)."""
    grid_axes = [range(len(varied.values.values)) for varied in spec.grid]
    sample_indices = range(spec.samples) if spec.random else [None]
    points = []
    for grid_index in itertools.product(*grid_axes):
        for sample in sample_indices:
            settings = _settings_of(spec.grid, grid_index)
            if sample is not None:
                settings |= _settings_of(spec.random, (sample,) * len(spec.random))
            parameters = dict(spec.base_parameters)
            parameters.update(
                {key: value for key, value in settings.items() if not key.endswith(SCALE_SUFFIX)}
            )
            points.append(SweepPoint(len(points), settings, parameters, tuple(grid_index)))
    return points


def point_source(spec: SweepSpec, point: SweepPoint) -> str:
    """How messages about the point's scenario start: the spec, the point and its settings."""
    return f'{spec.source}: point {point.point_id} ({settings_text(point.settings)})'


def check_points(spec: SweepSpec, points: list[SweepPoint]) -> None:
    """Build every point's scenario once: the first invalid one raises a SweepError naming the
    point, its settings and the scenario key at fault (the loader's message)."""
    for point in points:
        try:
            scenario_from_parameters(point.parameters, point_source(spec, point))
        except ScenarioError as error:
            raise SweepError(str(error)) from error


def sweep_hash(points: list[SweepPoint]) -> str:
    """SHA-256 (hex) of every point's id, settings and full parameters: two specs that run
    the same points under the same settings share it, whatever their spelling."""
    document = {
        'format': SPEC_HASH_FORMAT,
        'points': [[p.point_id, p.settings, p.parameters] for p in points],
    }
    text = json.dumps(document, sort_keys=True, allow_nan=False, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()
