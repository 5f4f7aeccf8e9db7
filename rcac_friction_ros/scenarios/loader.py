"""Scenario files: ROS 2 parameter-file YAML <-> :class:`~rcac_friction_ros.core.config.Scenario`.

A scenario file is an ordinary ROS 2 parameter file, so the offline tools and the ROS nodes
(``--ros-args --params-file``) read the very same file::

    /**:                     # or a node name, e.g. plant_simulator:
      ros__parameters:
        scenario:   {name, description, duration_s, theta_record_period_s}
        plant:      {masses_kg, spring_stiffness_n_per_m, ..., actuated_mass, performance_mass}
        friction:
          mass_1:   {model, <the settings of that model>}
          mass_2:   {...}    # one block per mass
        command:    {kind, amplitudes_m, frequencies_rad_s, phases_rad, ...}
        loop:       {actuation_delay_samples}   # 0 (default): u(k) acts over [k, k+1]
        controller: {type, <the settings of that controller type>}   # type: rcac (default)

Parameter names are the dotted paths (``controller.alpha``); :func:`~.schema.parameter_schema`
lists every key. Missing keys take the defaults of the settings' specs, except for the required
ones: ``scenario.name``, ``plant.masses_kg``, ``friction.mass_<i>.model`` for every mass, and
``command.amplitudes_m`` and ``command.frequencies_rad_s`` for a harmonic command.

Validation is strict, and every failure is a :class:`ScenarioError` naming the file, the dotted
key and what is allowed: unknown keys (with the closest known key), wrong types (an int is
accepted for a float, nothing else is converted), keys of a friction model (controller type)
other than the one selected, and every range check of the configs, whose
:class:`~rcac_friction_ros.core.spec.ConfigError` carries the field as data. There is one
validation path: :func:`load_scenario` flattens the file and calls
:func:`scenario_from_parameters`, which a ROS node calls with its declared parameters' values.
"""

from __future__ import annotations

import array
import dataclasses
import difflib
import functools
import numbers
import os
import re
import stat
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np
import yaml

from ..core.commands import CommandConfig
from ..core.config import CONTROLLER_CLASSES, Scenario
from ..core.controllers import auto_settings, pid_rule
from ..core.controllers.registry import build_controller
from ..core.events import ALLOWED_TEXT, ScenarioEvent, owner_of
from ..core.friction import CONFIG_CLASSES as FRICTION_CLASSES
from ..core.loop import LoopConfig
from ..core.plant import PlantConfig
from ..core.spec import ConfigError, construct, field_specs, setting_value
from ..output_files import write_output
from .errors import PACKAGE, ScenarioError
from .schema import (
    DEFAULT_CONTROLLER,
    EVENT_TIMES,
    EVENTS_PREFIX,
    ParameterSpec,
    event_key_spec,
    parameter_schema,
    top_sections,
)

WILDCARD_NODE = '/**'
MAX_MASSES = 100
MAX_FILE_BYTES = 1_000_000
"""A scenario file is a few kB; a larger one is refused before it is parsed."""
MAX_LIST_ITEMS = 10_000
"""Longest list converted at all (the settings' own limits are lower)."""
_MASS_KEY = re.compile(r'^friction\.mass_(\d+)(?:\.|$)')


def allowed_values_text(spec: ParameterSpec) -> str:
    """What a value of ``spec`` must be: its type and its allowed values, in one phrase."""
    return spec.allowed_with_type


# ----------------------------------------------------------------------------- value types


def _invalid(source: str, key: str, value, allowed: str, hint: str = '') -> ScenarioError:
    message = f'{source}: {key} = {value!r} is invalid: allowed {allowed}'
    return ScenarioError(message + (f'; {hint}' if hint else ''), key)


_YAML_UNREADABLE_FLOAT = re.compile(r'^([-+]?)(\d+)(?:\.(\d*))?[eE]([-+]?)(\d+)$')


def _yaml_float_spelling(text: str) -> str | None:
    """'1e5' -> '1.0e+5': how to write a float that PyYAML (YAML 1.1) reads as a string."""
    match = _YAML_UNREADABLE_FLOAT.match(text.strip())
    if match is None:
        return None
    sign, whole, fraction, exponent_sign, exponent = match.groups()
    return f'{sign}{whole}.{fraction or "0"}e{exponent_sign or "+"}{exponent}'


def _number_hint(value: str) -> str:
    spelling = _yaml_float_spelling(value)
    if spelling is not None:
        return (
            f'YAML reads {value} as a string (a float needs a dot and a signed exponent): '
            f'write {spelling}'
        )
    try:
        float(value)
    except ValueError:
        return ''
    return 'write the number without quotes'


def _is_bool(value) -> bool:
    return isinstance(value, (bool, np.bool_))


def _as_float(source: str, key: str, value, spec: ParameterSpec) -> float:
    if isinstance(value, numbers.Real) and not _is_bool(value):
        try:
            return float(value)
        except OverflowError:  # an integer beyond the range of a double (e.g. 10**400)
            raise _invalid(source, key, value, allowed_values_text(spec)) from None
    hint = _number_hint(value) if isinstance(value, str) else ''
    raise _invalid(source, key, value, allowed_values_text(spec), hint)


def _as_int(source: str, key: str, value, spec: ParameterSpec) -> int:
    if isinstance(value, numbers.Integral) and not _is_bool(value):
        return int(value)
    hint = ''
    if isinstance(value, numbers.Real) and not _is_bool(value) and float(value).is_integer():
        hint = f'write {int(value)} without a decimal point'
    elif isinstance(value, str):
        hint = _number_hint(value)
    raise _invalid(source, key, value, allowed_values_text(spec), hint)


def _as_bool(source: str, key: str, value, spec: ParameterSpec) -> bool:
    if _is_bool(value):
        return bool(value)
    quoted = isinstance(value, str) and value.lower() in ('true', 'false')
    hint = 'write it without quotes' if quoted else ''
    raise _invalid(source, key, value, allowed_values_text(spec), hint)


def _as_string(source: str, key: str, value, spec: ParameterSpec) -> str:
    if isinstance(value, str):
        return value
    hint = f"quote it: '{value}'" if isinstance(value, numbers.Number) else ''
    raise _invalid(source, key, value, allowed_values_text(spec), hint)


def _as_float_list(source: str, key: str, value, spec: ParameterSpec) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple, array.array, np.ndarray)):
        raise _invalid(source, key, value, allowed_values_text(spec), 'e.g. [1.0]')
    limit = (spec.spec.max_items if spec.spec else None) or MAX_LIST_ITEMS
    if len(value) > limit:
        raise ScenarioError(
            f'{source}: {key} has {len(value):,} values: allowed at most {limit:,}', key
        )
    try:
        return tuple(
            _as_float(source, f'{key}[{index}]', item, spec) for index, item in enumerate(value)
        )
    except ScenarioError as error:
        error.key = key
        raise


_CONVERTERS = {
    'double': _as_float,
    'integer': _as_int,
    'bool': _as_bool,
    'string': _as_string,
    'double_array': _as_float_list,
}


# ------------------------------------------------------------------------------ key checks


def _unknown_key(source: str, key: str, schema: dict[str, ParameterSpec]) -> ScenarioError:
    """The error for an unknown key: the closest known key and the keys of its section."""
    if any(name.startswith(key + '.') for name in schema):
        return ScenarioError(f'{source}: {key} is a section: allowed a mapping of parameters', key)
    section, _, leaf = key.rpartition('.')
    same_leaf = [name for name in schema if name.rpartition('.')[2] == leaf]
    close = same_leaf or difflib.get_close_matches(key, list(schema), n=1, cutoff=0.6)
    suggestion = f'did you mean {close[0]}? ' if close else ''
    in_section = [name.rpartition('.')[2] for name in schema if name.startswith(section + '.')]
    if in_section:
        allowed = f'allowed in {section}: {", ".join(in_section)}'
    else:
        allowed = f'allowed sections: {", ".join(top_sections())}'
    return ScenarioError(f'{source}: {key} is not a known parameter: {suggestion}({allowed})', key)


def _schema_for(params: Mapping[str, object]) -> dict[str, ParameterSpec]:
    """The schema listing friction blocks up to the highest mass the parameters mention."""
    masses = params.get('plant.masses_kg')
    count = len(masses) if isinstance(masses, (list, tuple, array.array, np.ndarray)) else 1
    for key in params:
        match = _MASS_KEY.match(key) if isinstance(key, str) else None
        if match and len(match.group(1)) <= 3:
            count = max(count, int(match.group(1)))
    return parameter_schema(min(max(count, 1), MAX_MASSES))


def _typed_parameters(params: Mapping[str, object], source: str) -> dict[str, object]:
    """Check every key is known and every value has its key's type; ints become floats."""
    schema = _schema_for(params)
    typed = {}
    for key, value in params.items():
        if not isinstance(key, str):
            raise ScenarioError(f'{source}: parameter name {key!r} is invalid: allowed a string')
        spec = schema.get(key)
        if spec is None:
            raise _unknown_key(source, key, schema)
        typed[key] = _CONVERTERS[spec.type](source, key, value, spec)
    return typed


def _require(source: str, typed: dict, key: str, condition: str = '') -> object:
    if key not in typed:
        spec = parameter_schema(MAX_MASSES)[key]
        reason = f' ({condition})' if condition else ''
        raise ScenarioError(
            f'{source}: {key} is required{reason}: allowed {allowed_values_text(spec)}', key
        )
    return typed[key]


def _section(typed: dict, prefix: str) -> dict[str, object]:
    """The parameters under ``prefix.`` with the prefix removed."""
    start = prefix + '.'
    return {key[len(start) :]: value for key, value in typed.items() if key.startswith(start)}


def _build(source: str, prefix: str, factory, **fields):
    """``factory(**fields)``; its ConfigError re-raised as a ScenarioError with the dotted key."""
    try:
        return factory(**fields)
    except ConfigError as error:
        top_level = error.field.partition('.')[0] in top_sections()  # already a dotted key
        named = error if top_level else error.prefixed(prefix)
        raise ScenarioError(f'{source}: {named.body()}', named.field) from error


# ------------------------------------------------------------------------------ sections


def _variant(source: str, typed: dict, prefix: str, selector: str, variant: str, classes):
    """The config of the section ``prefix`` whose ``selector`` chose ``variant``."""
    fields = _section(typed, prefix)
    fields.pop(selector, None)
    if variant not in classes:
        raise _invalid(source, f'{prefix}.{selector}', variant, ', '.join(classes))
    used = tuple(field_specs(classes[variant]))
    for name in fields:
        if name not in used:
            owners = ', '.join(v for v, c in classes.items() if name in field_specs(c))
            allowed = ', '.join(used) if used else 'no other parameters'
            raise ScenarioError(
                f'{source}: {prefix}.{name} is a parameter of {selector} {owners}, not of '
                f'{prefix}.{selector} = {variant!r}: allowed for {variant!r}: {allowed}',
                f'{prefix}.{name}',
            )
    return _build(source, prefix, lambda: construct(classes[variant], fields))


def _mass_count(n_masses: int) -> str:
    return f'plant.masses_kg has {n_masses} mass' + ('es' if n_masses > 1 else '')


def _friction_config(source: str, typed: dict, index: int, n_masses: int):
    prefix = f'friction.mass_{index}'
    model = _require(source, typed, f'{prefix}.model', f'one per mass; {_mass_count(n_masses)}')
    return _variant(source, typed, prefix, 'model', model, FRICTION_CLASSES)


def _plant_config(source: str, typed: dict) -> PlantConfig:
    fields = _section(typed, 'plant')
    masses = _require(source, typed, 'plant.masses_kg')
    masses_spec = field_specs(PlantConfig)['masses_kg'].spec
    if not 1 <= len(masses) <= (masses_spec.max_items or MAX_MASSES):
        raise _invalid(source, 'plant.masses_kg', list(masses), masses_spec.allowed_text())
    n_masses = len(masses)
    mentioned = {int(m.group(1)) for m in map(_MASS_KEY.match, typed) if m}
    for index in sorted(i for i in mentioned if i > n_masses or i < 1):
        extra = sorted(_section(typed, f'friction.mass_{index}'))
        key = f'friction.mass_{index}.{extra[0]}' if extra else f'friction.mass_{index}'
        sections = ', '.join(f'friction.mass_{i}' for i in range(1, n_masses + 1))
        raise ScenarioError(
            f'{source}: {key} is invalid, {_mass_count(n_masses)}: allowed {sections}', key
        )
    friction = tuple(_friction_config(source, typed, i, n_masses) for i in range(1, n_masses + 1))
    return _build(source, 'plant', PlantConfig, friction=friction, **fields)


def _command_config(source: str, typed: dict) -> CommandConfig:
    fields = _section(typed, 'command')
    kind = fields.setdefault('kind', CommandConfig.kind)
    for name in ('amplitudes_m', 'frequencies_rad_s'):
        if kind == 'harmonic':
            _require(source, typed, f'command.{name}', "when command.kind is 'harmonic'")
        fields.setdefault(name, ())
    fields.setdefault('phases_rad', (0.0,) * len(fields['amplitudes_m']))
    return _build(source, 'command', CommandConfig, **fields)


def _controller_config(source: str, typed: dict):
    kind = typed.get('controller.type', DEFAULT_CONTROLLER)
    return _variant(source, typed, 'controller', 'type', kind, CONTROLLER_CLASSES)


class _SettingsRule(NamedTuple):
    """A controller type's settings rule: the keys it derives, its values, and whether a
    scenario that gives none of the keys gets it."""

    keys: Callable  # (plant) -> tuple of config fields
    derive: Callable  # (plant, command, config, given, actuation_delay_samples) -> Derived...
    by_default: Callable  # (plant) -> bool


SETTINGS_RULES = {
    'rcac': _SettingsRule(
        auto_settings.rule_keys, auto_settings.derived_settings, lambda plant: True
    ),
    'pid': _SettingsRule(
        pid_rule.rule_keys, pid_rule.derived_settings, pid_rule.applies_by_default
    ),
}
"""controller.type -> its settings rule (auto_settings.py for RCAC, pid_rule.py for PID)."""


def rule_by_default(controller, plant, explicit) -> bool:
    """Whether the settings rule applies to a scenario that does not set
    ``controller.auto_settings``: it gives none of the settings the rule derives (a scenario
    that tunes the controller by hand gets what it says; docs/control.md, "Settings from the
    model")."""
    rule = SETTINGS_RULES.get(controller.controller_type)
    if rule is None or 'controller.auto_settings' in explicit or not rule.by_default(plant):
        return False
    return not any(f'controller.{key}' in explicit for key in rule.keys(plant))


def _with_derived_settings(
    source: str, controller, plant, command, loop: LoopConfig, explicit
) -> object:
    """``controller`` with the settings rule's values (controller.auto_settings) for every
    derived key not in ``explicit`` (the keys the scenario gives itself); a scenario that gives
    neither auto_settings nor any derived key gets the rule too (:func:`rule_by_default`).
    The rule sees the loop's computation delay (``loop.actuation_delay_samples``)."""
    if rule_by_default(controller, plant, explicit):
        controller = dataclasses.replace(controller, auto_settings=True)
    if not getattr(controller, 'auto_settings', False):
        return controller
    rule = SETTINGS_RULES[controller.controller_type]
    given = frozenset(k.removeprefix('controller.') for k in explicit)
    delay = loop.actuation_delay_samples
    derived = _build(
        source, 'controller', lambda: rule.derive(plant, command, controller, given, delay)
    )
    fields = {k: v for k, v in derived.values.items() if k not in given}
    return _build(
        source,
        'controller',
        lambda: dataclasses.replace(controller, **fields, derived=tuple(fields)),
    )


def scenario_from_parameters(
    params: Mapping[str, object], source: str = 'parameters', explicit=None
) -> Scenario:
    """Build and validate a Scenario from a flat dict of dotted parameter names.

    Parameters
    ----------
    params : ``{'plant.masses_kg': [1.0], 'controller.alpha': 0.1, ...}``, e.g. the values of
        a ROS node's declared parameters; missing keys take the settings' defaults.
    source : named at the start of every error message (a file name, a node name).
    explicit : the keys the scenario gives itself (default: every key of ``params``); with
        ``controller.auto_settings`` the rule fills the derived keys not among them (a node's
        parameters hold declared defaults too).

    Raises
    ------
    ScenarioError
        On an unknown key, a wrong type, a missing required key, a key of another friction
        model or controller type, any value the configs reject, or a controller that cannot
        be built for the plant (G_f); the message names ``source``, the dotted key and the
        allowed values.
    """
    event_params = {k: v for k, v in params.items() if _is_event_key(k)}
    params = {k: v for k, v in params.items() if not _is_event_key(k)}
    typed = _typed_parameters(params, source)
    _require(source, typed, 'scenario.name')
    plant = _plant_config(source, typed)
    command = _command_config(source, typed)
    controller = _controller_config(source, typed)
    loop = _build(source, 'loop', LoopConfig, **_section(typed, 'loop'))
    explicit = typed.keys() if explicit is None else explicit
    controller = _with_derived_settings(source, controller, plant, command, loop, explicit)
    scenario = _build(
        source,
        'scenario',
        Scenario,
        plant=plant,
        command=command,
        controller=controller,
        loop=loop,
        **_section(typed, 'scenario'),
    )
    # the controller must exist for this plant (G_f from its nominal model and the loop's
    # delay): fail at load, naming the key, not when a run starts
    delay = loop.actuation_delay_samples
    _build(source, 'controller', lambda: build_controller(controller, plant, delay))
    if event_params:
        events = _events(source, event_params, plant)
        scenario = _build(source, 'scenario', lambda: dataclasses.replace(scenario, events=events))
    return scenario


# ---------------------------------------------------------------------------------- events

_EVENT_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*$')


def _is_event_key(key) -> bool:
    return isinstance(key, str) and key.startswith(EVENTS_PREFIX)


def _events(source: str, params: Mapping[str, object], plant: PlantConfig):
    """The events of ``scenario.events.<name>.<key>`` parameters, in the order named."""
    grouped: dict[str, dict[str, object]] = {}
    for key, value in params.items():
        name, _, rest = key[len(EVENTS_PREFIX) :].partition('.')
        if not _EVENT_NAME.match(name) or not rest:
            raise ScenarioError(
                f'{source}: {key} is invalid: allowed scenario.events.<name>.<key>, a name of '
                'letters, digits and _ holding at_s or at_sample and the keys to change',
                key,
            )
        grouped.setdefault(name, {})[rest] = value
    return tuple(_event(source, name, given, plant) for name, given in grouped.items())


def _event(source: str, name: str, given: dict[str, object], plant: PlantConfig):
    prefix = f'{EVENTS_PREFIX}{name}'
    times = [key for key in EVENT_TIMES if key in given]
    if len(times) != 1:
        raise ScenarioError(
            f'{source}: {prefix} is invalid, {len(times)} times given: allowed exactly one '
            'of at_s (s) and at_sample',
            prefix,
        )
    changes = []
    for key, value in given.items():
        spec = event_key_spec(key, plant.n_masses)
        if key not in EVENT_TIMES:
            try:
                owner_of(key)
            except ConfigError:
                raise ScenarioError(
                    f'{source}: {prefix}.{key} cannot change mid-run: allowed {ALLOWED_TEXT}',
                    f'{prefix}.{key}',
                ) from None
        if spec is None:  # a friction key of no mass or no model (owner_of took the pattern)
            raise ScenarioError(
                f'{source}: {prefix}.{key} is not a setting of friction.mass_1..'
                f'{plant.n_masses} ({_mass_count(plant.n_masses)}): allowed {ALLOWED_TEXT}',
                f'{prefix}.{key}',
            )
        typed = _CONVERTERS[spec.type](source, f'{prefix}.{key}', value, spec)
        if key in EVENT_TIMES:
            given[key] = _build(source, prefix, functools.partial(spec.spec.check, key, typed))
        else:
            changes.append((key, typed))
    if 'at_sample' in given:
        sample = given['at_sample']
    else:
        sample = int(round(given['at_s'] / plant.sample_period_s))
        if sample < 1:
            raise _invalid(
                source,
                f'{prefix}.at_s',
                given['at_s'],
                f'>= {plant.sample_period_s / 2:g} s (at least sample 1 of h = '
                f'{plant.sample_period_s:g} s)',
            )
    return ScenarioEvent(sample, tuple(changes), name)


def _parameter_value(value) -> object:
    """A config value as a ROS parameter value: tuples become lists, numpy scalars plain."""
    if isinstance(value, tuple):
        return [float(item) for item in value]
    if _is_bool(value):
        return bool(value)
    return value


def scenario_to_parameters(scenario: Scenario) -> dict[str, object]:
    """The flat dotted parameters of ``scenario``; :func:`scenario_from_parameters` inverts it.

    Empty lists (``controller.markov_parameters`` by default, the tones of a step command)
    are omitted: a ROS 2 parameter file cannot hold an empty untyped array, and a missing key
    means empty for them; so are unset scalars (None, e.g. the nominal model's K, meaning the
    plant's) and the settings the rule derived (``controller.auto_settings``: they are derived
    again at load, for the model and command then). Only the settings of each block's selected
    model / type are written.
    """
    sections = [('scenario', scenario), ('plant', scenario.plant)]
    for index, friction in enumerate(scenario.plant.friction, start=1):
        sections.append((f'friction.mass_{index}', friction))
    sections += [
        ('command', scenario.command),
        ('loop', scenario.loop),
        ('controller', scenario.controller),
    ]
    params: dict[str, object] = {}
    for prefix, config in sections:
        if prefix.startswith('friction.'):
            params[f'{prefix}.model'] = config.model
        if prefix == 'controller':
            params['controller.type'] = config.controller_type
        derived = getattr(config, 'derived', ())  # the settings rule's: they follow the model
        for name in field_specs(type(config)):
            if name in derived:
                continue
            value = _parameter_value(setting_value(config, name))
            if value != [] and value is not None:
                params[f'{prefix}.{name}'] = value
    for index, event in enumerate(scenario.events, start=1):
        prefix = f'{EVENTS_PREFIX}{event.name or f"event_{index}"}'
        params[f'{prefix}.at_sample'] = event.sample
        for key, value in event.changes:
            params[f'{prefix}.{key}'] = _parameter_value(value)
    return params


# ------------------------------------------------------------------------------------ files


class StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing duplicate keys instead of keeping the last one, and
    aliases (``*name``: a scenario file has no use for them, and nested aliases make a few
    hundred bytes expand into gigabytes). ``rcac-friction`` reads its parameter files with a
    subclass naming its kind of file in ``DOCUMENT``."""

    DOCUMENT = 'a scenario file'

    def compose_node(self, parent, index):
        if self.check_event(yaml.events.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(
                None,
                None,
                f'alias *{event.anchor} is not allowed in {self.DOCUMENT}',
                event.start_mark,
            )
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if not isinstance(key, (str, int, float)):
                continue  # unhashable or odd keys: left to the key checks
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f'duplicate key {key!r}', key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep)


_FORMAT_HINT = "expected '/**:' (or a node name), then 'ros__parameters:', then the sections"


def _flatten(mapping: Mapping, prefix: str, source: str, flat: dict) -> None:
    for key, value in mapping.items():
        if not isinstance(key, str):
            raise ScenarioError(
                f'{source}: key {key!r} under {prefix or "ros__parameters"} is invalid: '
                'allowed a name (quote yes/no/on/off keys)'
            )
        name = f'{prefix}.{key}' if prefix else key
        if isinstance(value, Mapping):
            _flatten(value, name, source, flat)
        elif name in flat:
            raise ScenarioError(f'{source}: {name} is given twice', name)
        else:
            flat[name] = value


def parameters_from_yaml(document, source: str = 'parameters') -> dict[str, object]:
    """Flatten a parsed ROS 2 parameter file to ``{dotted name: value}``.

    Every node section (``/**`` first, then named nodes) is merged; a key given in two
    sections with different values is an error, since the scenario would depend on the node.
    """
    if not isinstance(document, Mapping) or not document:
        raise ScenarioError(f'{source}: not a ROS 2 parameter file: {_FORMAT_HINT}')
    nodes = sorted(document, key=lambda node: node != WILDCARD_NODE)
    merged: dict[str, object] = {}
    for node in nodes:
        section = document[node]
        if not isinstance(section, Mapping) or set(section) != {'ros__parameters'}:
            raise ScenarioError(
                f'{source}: not a ROS 2 parameter file: top-level key {node!r} must hold '
                f'exactly ros__parameters; {_FORMAT_HINT}'
            )
        parameters = section['ros__parameters']
        if not isinstance(parameters, Mapping):
            raise ScenarioError(f'{source}: {node}.ros__parameters is invalid: allowed a mapping')
        flat: dict[str, object] = {}
        _flatten(parameters, '', source, flat)
        for key, value in flat.items():
            if key in merged and merged[key] != value:
                raise ScenarioError(
                    f'{source}: {key} differs between node sections ({merged[key]!r} and '
                    f'{value!r} under {node!r}): allowed one value',
                    key,
                )
            merged[key] = value
    return merged


def _yaml_problem(error: yaml.YAMLError) -> str:
    """PyYAML's error in one line: what, and the line and column (1-based) where."""
    problem = getattr(error, 'problem', None) or str(error).splitlines()[0]
    mark = getattr(error, 'problem_mark', None)
    where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark is not None else ''
    return f'{problem}{where}'


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Read and validate a scenario file (ROS 2 parameter-file YAML).

    Raises
    ------
    ScenarioError
        If the file is missing, is not YAML or not a ROS 2 parameter file, or any parameter
        is invalid; the message starts with the file name.
    """
    path = Path(path)
    source = path.name
    try:
        status = path.stat()
        if not stat.S_ISREG(status.st_mode):
            what = 'a directory' if stat.S_ISDIR(status.st_mode) else 'not a regular file'
            raise ScenarioError(f'{source}: {what}: allowed a YAML text file')
        size = status.st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(
                f'{source}: {size:,} bytes is too large for a scenario file: allowed at most '
                f'{MAX_FILE_BYTES:,} bytes'
            )
        text = path.read_bytes().decode('utf-8')
    except OSError as error:
        raise ScenarioError(f'{source}: cannot read {path}: {error.strerror}') from error
    except UnicodeDecodeError as error:
        raise ScenarioError(
            f'{source}: not UTF-8 text (byte {error.start}): allowed a YAML text file'
        ) from error
    try:
        document = yaml.load(text, Loader=StrictLoader)  # a SafeLoader subclass
    except yaml.YAMLError as error:
        raise ScenarioError(f'{source}: not valid YAML: {_yaml_problem(error)}') from error
    except RecursionError as error:
        raise ScenarioError(f'{source}: nested too deeply: allowed a parameter file') from error
    return scenario_from_parameters(parameters_from_yaml(document, source), source)


def _nested(params: dict[str, object]) -> dict:
    tree: dict = {}
    for key, value in params.items():
        *sections, name = key.split('.')
        branch = tree
        for section in sections:
            branch = branch.setdefault(section, {})
        branch[name] = value
    return tree


class _Dumper(yaml.SafeDumper):
    """PyYAML's safe dumper writing mappings as blocks and lists inline, as the examples do."""


def _inline_list(dumper: yaml.SafeDumper, values: list) -> yaml.SequenceNode:
    return dumper.represent_sequence('tag:yaml.org,2002:seq', values, flow_style=True)


_Dumper.add_representer(list, _inline_list)


def scenario_yaml(scenario: Scenario) -> str:
    """``scenario`` as ROS 2 parameter-file YAML text (what :func:`dump_scenario` writes)."""
    document = {WILDCARD_NODE: {'ros__parameters': _nested(scenario_to_parameters(scenario))}}
    body = yaml.dump(document, Dumper=_Dumper, sort_keys=False, default_flow_style=False, width=99)
    return f'# Scenario {scenario.name}, written by {PACKAGE}.scenarios.dump_scenario\n{body}'


def dump_scenario(scenario: Scenario, path: str | os.PathLike) -> None:
    """Write ``scenario`` as a ROS 2 parameter file that :func:`load_scenario` reads back equal.

    Floats are written the way PyYAML reads them back exactly (``1.0e-10``, never ``1e-10``).
    The file is written by the rules of :mod:`~rcac_friction_ros.output_files`.
    """
    write_output(path, scenario_yaml(scenario))
