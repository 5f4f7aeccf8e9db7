"""Sweep spec files: read, check every field, resolve the base scenario (docs/sweep.md).

::

    base: example_5_2          # a bundled example, or a scenario file relative to this file
    duration_s: 100.0          # optional: every point's simulated duration (s)
    description: ...           # optional
    set:                       # optional: fixed changes to the base, before the varied keys
      command.frequencies_rad_s: [0.6283185307179586]
    grid:                      # optional: the Cartesian product of these keys' values
      command.amplitudes_m: {scale: [0.2, 1, 5]}
      plant.masses_kg: [[0.2], [1.0], [5.0]]
    random:                    # optional: samples, each combined with every grid point
      seed: 1
      samples: 20
      keys:
        controller.alpha: {log_uniform: [1.0e-3, 1.0e-1]}

At least one of grid and random varies a key; a key is varied in one of them only. Keys are
the scenario's dotted parameter names (docs/scenario_schema.md); the value forms are those of
:mod:`.forms`. Numbers may be written ``1e-3`` here (YAML 1.2), unlike in scenario files.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..scenarios import (
    ScenarioError,
    load_scenario,
    parameter_schema,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)
from ..scenarios.loader import SETTINGS_RULES, StrictLoader
from .forms import KeyContext, KeyValues, SweepError, grid_values, random_values

_AUTO_SETTINGS_KEY = 'controller.auto_settings'
TOP_LEVEL_FIELDS = ('base', 'duration_s', 'description', 'set', 'grid', 'random')
RANDOM_FIELDS = ('seed', 'samples', 'keys')
MAX_POINTS = 100_000
MAX_SPEC_BYTES = 1_000_000
_DURATION_KEY = 'scenario.duration_s'
_MASS_KEY = re.compile(r'^friction\.mass_(\d{1,3})(?:\.|$)')


class SpecLoader(StrictLoader):
    """The scenario files' strict loader, reading ``1e-3`` as a float (YAML 1.2) too."""

    DOCUMENT = 'a sweep spec'


SpecLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$'),
    list('-+0123456789'),
)


@dataclass(frozen=True)
class VariedKey:
    """One varied key and its values (grid: the axis; random: one value per sample)."""

    key: str
    values: KeyValues


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec.

    Attributes
    ----------
    source : the spec file's name, at the start of every message about it.
    base_path : the base scenario file.
    base_parameters : the base's flat dotted parameters, ``duration_s`` and ``set`` applied
        (what ``scale`` multiplies).
    grid : the grid keys in spec order (the first varies slowest).
    random : the random keys in spec order, each with ``samples`` values.
    samples : number of random samples (0 without a random section).
    description : free text.
    """

    source: str
    base_path: Path
    base_parameters: dict
    grid: tuple[VariedKey, ...]
    random: tuple[VariedKey, ...]
    samples: int
    description: str = ''

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(varied.key for varied in self.grid + self.random)

    @property
    def point_count(self) -> int:
        count = max(self.samples, 1)
        for varied in self.grid:
            count *= len(varied.values.values)
        return count


def _read_document(path: Path) -> Mapping:
    source = path.name
    try:
        if path.stat().st_size > MAX_SPEC_BYTES:
            raise SweepError(f'{source}: too large for a sweep spec: allowed {MAX_SPEC_BYTES:,} B')
        text = path.read_text(encoding='utf-8')
    except OSError as error:
        raise SweepError(f'{source}: cannot read {path}: {error.strerror}') from error
    except UnicodeDecodeError as error:
        raise SweepError(f'{source}: not UTF-8 text (byte {error.start})') from error
    try:
        document = yaml.load(text, Loader=SpecLoader)  # a SafeLoader subclass
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        problem = getattr(error, 'problem', None) or str(error).splitlines()[0]
        raise SweepError(f'{source}: not valid YAML: {problem}{where}') from error
    if not isinstance(document, Mapping):
        raise SweepError(f'{source}: not a sweep spec: allowed a mapping with {TOP_LEVEL_FIELDS}')
    for field in document:
        if field not in TOP_LEVEL_FIELDS:
            raise SweepError(
                f'{source}: {field!r} is not a sweep spec field: allowed '
                + ', '.join(TOP_LEVEL_FIELDS)
            )
    return document


def _base_path(source: str, base, spec_dir: Path) -> Path:
    """A name without '/' or '.yaml' is a bundled example; anything else a path relative to
    the spec file's directory."""
    if not isinstance(base, str) or not base:
        raise SweepError(f'{source}: base = {base!r} is invalid: allowed an example name or path')
    try:
        if '/' not in base and not base.endswith(('.yaml', '.yml')):
            return resolve_scenario(base)
        path = spec_dir / Path(base).expanduser()
        if not path.is_file():
            raise SweepError(f'{source}: base {base}: no such file {path}')
        return path
    except ScenarioError as error:
        raise SweepError(f'{source}: base: {error}') from error


def _duration(source: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0.0:
        raise SweepError(f'{source}: duration_s = {value!r} is invalid: allowed a number > 0 (s)')
    if not math.isfinite(value):
        raise SweepError(f'{source}: duration_s = {value!r} is invalid: allowed a finite number')
    return float(value)


def _check_known_key(where: str, key, base_parameters: dict, schema: dict) -> None:
    """A key that is neither the base's nor the schema's fails with the scenario loader's own
    message (its closest known key and the keys of its section)."""
    if not isinstance(key, str):
        raise SweepError(f'{where}: key {key!r} is invalid: allowed a dotted scenario key')
    if key in base_parameters or key in schema:
        return
    mass = _MASS_KEY.match(key)
    masses = base_parameters['plant.masses_kg']
    if mass is not None and int(mass.group(1)) > len(masses):
        raise SweepError(f'{where}: {key}: the base has {len(masses)} mass(es)')
    try:  # the masses first: the loader then refuses the unknown key, naming the closest
        scenario_from_parameters({'plant.masses_kg': masses, key: None}, where)
    except ScenarioError as error:
        raise SweepError(str(error)) from error
    raise SweepError(f'{where}: {key} is not a known parameter')  # not reached


def _section(source: str, document: Mapping, name: str, where: str = '') -> Mapping:
    """The non-empty mapping ``document[name]`` of scenario keys; ``where`` names it."""
    section = document.get(name)
    where = where or name
    if not isinstance(section, Mapping):
        raise SweepError(
            f'{source}: {where} = {section!r} is invalid: allowed a mapping of scenario keys'
        )
    if not section:
        raise SweepError(f'{source}: {where} is empty: allowed at least one key')
    return section


def _without_rule_keys(base, base_parameters: dict, document: Mapping) -> dict:
    """``set: {controller.auto_settings: true}`` on a base without it: the rule's settings
    replace the base's (the keys the rule derives for the base's plant are dropped, unless the
    spec itself sets or varies them)."""
    turned_on = document['set'].get(_AUTO_SETTINGS_KEY) is True
    if not turned_on or getattr(base.controller, 'auto_settings', True):
        return base_parameters
    named = set(document['set']) | set(document.get('grid') or {})
    random = document.get('random')
    if isinstance(random, Mapping) and isinstance(random.get('keys'), Mapping):
        named |= set(random['keys'])
    rule = SETTINGS_RULES.get(base.controller.controller_type)
    keys = rule.keys(base.plant) if rule is not None else ()
    dropped = {f'controller.{key}' for key in keys} - named
    return {key: value for key, value in base_parameters.items() if key not in dropped}


def _fixed_settings(source: str, document: Mapping, base_parameters: dict) -> dict:
    """The ``set`` section: {key: value} as given (checked with every point's scenario)."""
    section = _section(source, document, 'set')
    schema = parameter_schema(len(base_parameters['plant.masses_kg']))
    for key in section:
        _check_known_key(f'{source}: set', key, base_parameters, schema)
    if _DURATION_KEY in section and 'duration_s' in document:
        raise SweepError(f'{source}: duration_s and set.{_DURATION_KEY}: allowed one')
    return dict(section)


def _positive_int(source: str, name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise SweepError(f'{source}: {name} = {value!r} is invalid: allowed an integer >= {low}')
    return value


def _varied_keys(
    source: str, section_name: str, section: Mapping, base_parameters: dict, make_values
) -> tuple[VariedKey, ...]:
    schema = parameter_schema(len(base_parameters['plant.masses_kg']))
    varied = []
    for key, form in section.items():
        where = f'{source}: {section_name}.{key}'
        _check_known_key(f'{source}: {section_name}', key, base_parameters, schema)
        spec = schema.get(key)
        context = KeyContext(where, base_parameters.get(key), spec.type if spec else 'string')
        varied.append(VariedKey(key, make_values(context, form)))
    return tuple(varied)


def _random_keys(source: str, document: Mapping, base_parameters: dict):
    section = document['random']
    if not isinstance(section, Mapping):
        raise SweepError(f'{source}: random = {section!r} is invalid: allowed seed, samples, keys')
    for field in section:
        if field not in RANDOM_FIELDS:
            raise SweepError(
                f'{source}: random.{field} is not a field of random: allowed '
                + ', '.join(RANDOM_FIELDS)
            )
    for field in RANDOM_FIELDS:
        if field not in section:
            raise SweepError(f'{source}: random.{field} is required')
    seed = _positive_int(source, 'random.seed', section['seed'], 0)
    samples = _positive_int(source, 'random.samples', section['samples'], 1)
    if samples > MAX_POINTS:
        raise SweepError(f'{source}: random.samples = {samples:,}: allowed at most {MAX_POINTS:,}')
    rng = np.random.default_rng(seed)  # keys draw in spec order: the samples follow the seed
    keys = _section(source, section, 'keys', 'random.keys')
    varied = _varied_keys(
        source,
        'random.keys',
        keys,
        base_parameters,
        lambda context, form: random_values(context, form, samples, rng),
    )
    return varied, samples


def load_sweep_spec(path: str | os.PathLike) -> SweepSpec:
    """Read and check a sweep spec, and load its base scenario.

    Raises
    ------
    SweepError
        On a missing or unreadable file, an unknown field, a wrong type, an unknown key (with
        the closest known one), an empty grid, a bad value form, too many points, or an
        invalid base scenario; the message starts with the spec file's name. The points'
        scenarios are checked by :func:`~.points.expand_points`.
    """
    path = Path(path)
    source = path.name
    if not path.is_file():
        raise SweepError(f'{source}: no such sweep spec file: {path}')
    document = _read_document(path)
    if 'base' not in document:
        raise SweepError(f'{source}: base is required: a bundled example name or scenario file')
    base_path = _base_path(source, document['base'], path.resolve().parent)
    try:
        base = load_scenario(base_path)
    except ScenarioError as error:
        raise SweepError(f'{source}: base: {error}') from error
    base_parameters = scenario_to_parameters(base)
    if 'duration_s' in document:
        base_parameters[_DURATION_KEY] = _duration(source, document['duration_s'])
    if 'set' in document:
        base_parameters |= _fixed_settings(source, document, base_parameters)
        base_parameters = _without_rule_keys(base, base_parameters, document)
    description = document.get('description', '')
    if not isinstance(description, str):
        raise SweepError(f'{source}: description = {description!r} is invalid: allowed text')
    if 'grid' not in document and 'random' not in document:
        raise SweepError(f'{source}: nothing is varied: allowed a grid or a random section')
    grid = ()
    if 'grid' in document:
        grid = _varied_keys(
            source, 'grid', _section(source, document, 'grid'), base_parameters, grid_values
        )
    random, samples = ((), 0)
    if 'random' in document:
        random, samples = _random_keys(source, document, base_parameters)
    spec = SweepSpec(source, base_path, base_parameters, grid, random, samples, description)
    twice = sorted({key for key in spec.keys if spec.keys.count(key) > 1})
    if twice:
        raise SweepError(f'{source}: {", ".join(twice)} varied in both grid and random')
    if 'duration_s' in document and _DURATION_KEY in spec.keys:
        raise SweepError(f'{source}: duration_s and a varied {_DURATION_KEY}: allowed one')
    if spec.point_count > MAX_POINTS:
        raise SweepError(f'{source}: {spec.point_count:,} points: allowed at most {MAX_POINTS:,}')
    return spec
