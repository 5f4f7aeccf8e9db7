"""Scenario files: ROS 2 parameter-file YAML <-> :class:`~.engine.Scenario`.

A scenario file is an ordinary ROS 2 parameter file, so the offline tools and the ROS nodes
(``--ros-args --params-file``) read the very same file::

    /**:                     # or a node name, e.g. plant_simulator:
      ros__parameters:
        scenario:   {name, description, duration_s, theta_record_period_s}
        plant:      {masses_kg, spring_stiffness_n_per_m, damping_n_s_per_m, ...}
        friction:
          mass_1:   {model, <the fields of that model>}
          mass_2:   {...}    # 2-DOF only
        command:    {kind, amplitudes_m, frequencies_rad_s, phases_rad, ...}
        controller: {order, form, alpha, control_weight, ...}

Parameter names are the dotted paths (``controller.alpha``). Missing keys take the defaults
of the dataclasses (:class:`~.friction.FrictionConfig`, :class:`~.plant.PlantConfig`,
:class:`~.commands.CommandConfig`, :class:`~.rcac.RcacConfig`, :class:`~.engine.Scenario`),
except for the required ones: ``scenario.name``, ``plant.masses_kg``,
``friction.mass_<i>.model`` for every mass, and ``command.amplitudes_m`` and
``command.frequencies_rad_s`` for a harmonic command. :func:`parameter_schema` lists every key.

Validation is strict, and every failure is a :class:`ScenarioError` naming the file, the dotted
key and what is allowed: unknown keys (with the closest known key), wrong types (an int is
accepted for a float, nothing else is converted), keys of a friction model other than the one
selected, and every range check of the dataclasses. There is one validation path:
:func:`load_scenario` flattens the file and calls :func:`scenario_from_parameters`, which a
ROS node calls with the values of its declared parameters.
"""

from __future__ import annotations

import array
import dataclasses
import difflib
import functools
import numbers
import os
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml

from .commands import COMMAND_KINDS, CommandConfig
from .engine import Scenario
from .friction import MODEL_KINDS, MODEL_PARAMETERS, FrictionConfig
from .plant import DISCRETISATIONS, PlantConfig
from .rcac import EXOGENOUS_SIGNALS, FILTER_MODES, FORMS, NONFINITE_POLICIES, RcacConfig

PACKAGE = 'rcac_friction_ros'
WILDCARD_NODE = '/**'
MAX_MASSES = 2

# The FrictionConfig fields each model uses (the layout of FrictionConfig.params()).
FRICTION_MODEL_FIELDS = MODEL_PARAMETERS

# Parameter types, named as ROS 2 names them; from the dataclass annotations.
_TYPE_OF_ANNOTATION = {
    'float': 'double',
    'int': 'integer',
    'bool': 'bool',
    'str': 'string',
    'tuple[float, ...]': 'double_array',
}
_TYPE_PHRASE = {
    'double': 'a number',
    'integer': 'an integer',
    'bool': 'true or false',
    'string': 'a string',
    'double_array': 'a list of numbers',
}


class ScenarioError(ValueError):
    """An invalid scenario file or parameter set.

    Attributes
    ----------
    key : the dotted parameter name at fault, or None when the error concerns the whole file.
    """

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


@dataclasses.dataclass(frozen=True)
class ParameterSpec:
    """One scenario parameter: what ROS parameter descriptors and the docs are built from.

    Attributes
    ----------
    name : dotted parameter name, e.g. ``controller.alpha``.
    type : 'double', 'integer', 'bool', 'string' or 'double_array' (ROS 2 parameter types).
    default : value taken when the key is missing; None when required or conditional.
    allowed : the allowed values or range, as the validation error states it.
    description : one line, with the paper's symbol and equation.
    required : '' when optional, else when the key is required (e.g. 'always').
    choices : the allowed strings of an enumerated parameter.
    models : for friction keys, the friction models that use the key.
    default_note : what a missing key means when there is no fixed default.
    """

    name: str
    type: str
    default: object
    allowed: str
    description: str
    required: str = ''
    choices: tuple[str, ...] = ()
    models: tuple[str, ...] = ()
    default_note: str = ''


def _choices(values) -> str:
    """The allowed text of an enumeration, worded as the dataclasses word it."""
    return ', '.join(values)


# Per section: dataclass field -> (allowed, description). Order is the order in files and docs.
_SCENARIO_DOCS = {
    'name': ('non-empty string', 'Scenario name; a bundled file is named after it'),
    'description': ('any string', 'Free text describing the experiment'),
    'duration_s': ('> 0', 'Simulated time (s)'),
    'theta_record_period_s': ('>= plant.sample_period_s', 'Period of the theta(k) record (s)'),
}
_PLANT_DOCS = {
    'masses_kg': (
        '1 or 2 masses, each > 0',
        'M, Eq. (2), or [M1, M2] of Sec. VI (kg); the control force acts on the first mass',
    ),
    'spring_stiffness_n_per_m': ('>= 0 (finite)', 'K of every link, Eq. (2) (N/m)'),
    'damping_n_s_per_m': ('>= 0 (finite)', 'C of every link, Eq. (2) (N s/m)'),
    'sample_period_s': ('> 0', 'h, sample period of measurement and control, Eq. (12) (s)'),
    'discretisation': (
        _choices(DISCRETISATIONS),
        'euler: forward Euler as printed, Eqs. (12)-(17); zoh: exact zero-order hold',
    ),
    'substeps': ('integer 1..100000', 'Sub-steps per sample coupling friction and plant'),
}
_FRICTION_DOCS = {
    'model': (
        _choices(MODEL_KINDS),
        'Friction on this mass: Dahl Eq. (6), LuGre Eqs. (7)-(9), Maxwell-slip Eqs. (10)-(11), '
        'a static map, or none',
    ),
    'dahl_stiffness_n_per_m': ('> 0 (finite)', 'sigma of Eq. (6), slope at F_f = 0 (N/m)'),
    'coulomb_force_n': ('> 0 (finite)', 'f_C of Eqs. (6) and (9) and of the static map (N)'),
    'dahl_shape_exponent': ('>= 1', 'epsilon of Eq. (6), shape of the hysteresis loop'),
    'stiction_force_n': ('>= 0 (> 0 for lugre)', 'f_s of Eq. (9) and of the static map (N)'),
    'stribeck_velocity_mps': ('> 0 (finite)', 'v_s of Eq. (9) and of the static map (m/s)'),
    'bristle_stiffness_n_per_m': ('> 0 (finite)', 'sigma_1 of Eqs. (8)-(9) (N/m)'),
    'bristle_damping_n_s_per_m': ('>= 0', 'sigma_2 of Eq. (8) (N s/m)'),
    'viscous_n_s_per_m': (
        '>= 0',
        'sigma_3 of Eq. (8), viscous friction (the paper says "mass"); static map (N s/m)',
    ),
    'element_stiffness_n_per_m': (
        'at least one element, each > 0 (finite)',
        'lambda_i of Eq. (10), one per element (N/m)',
    ),
    'element_deadband_m': (
        'one per element, each >= 0 (finite)',
        'Delta_i of Eq. (11), half-width of the play of element i (m)',
    ),
}
_COMMAND_DOCS = {
    'kind': (
        _choices(COMMAND_KINDS),
        'harmonic: r(t) = offset + sum_i A_i sin(omega_i t + phi_i); step: offset + height',
    ),
    'amplitudes_m': ('finite numbers, at least one (harmonic)', 'A_i of each tone (m)'),
    'frequencies_rad_s': ('one per amplitude, each > 0', 'omega_i of each tone (rad/s)'),
    'phases_rad': ('one per amplitude, finite', 'phi_i of each tone (rad)'),
    'offset_m': ('finite', 'Constant added to the command (m)'),
    'step_height_m': ('finite', 'Height of the step command (m)'),
    'step_time_s': ('>= 0', 'Time of the step (s)'),
}
_CONTROLLER_DOCS = {
    'order': ('integer 1..200', 'n_c of Eqs. (19)/(34); theta has 3 n_c entries'),
    'form': (
        _choices(FORMS),
        'paper: target form of Eqs. (20)-(22), alpha and R_u dimensionless; standard: plant '
        'units (README, "RCAC forms")',
    ),
    'alpha': ('> 0 (finite)', 'alpha of P_0 = alpha I, Eq. (22)'),
    'theta0': ('a finite number', 'theta_0 of Eq. (20), initial value of every entry of theta'),
    'control_weight': (
        '>= 0 (finite)',
        'R_u, control weight of the retrospective cost (not in the paper), scaled per form',
    ),
    'forgetting_factor': ('(0, 1]', 'lambda of the RLS update, 1: none (not in the paper)'),
    'exogenous_signal': (
        _choices(EXOGENOUS_SIGNALS),
        'Third regressor block: command r, Eq. (19), or first_position q1, Eq. (34)',
    ),
    'relative_degree': (
        'integer 0..20 (0: from the Markov parameters)',
        'd of the path u -> z used by G_f',
    ),
    'filter_terms': ('integer 1..20', 'Markov parameters in G_f, from H_d on'),
    'filter_mode': (
        _choices(FILTER_MODES),
        'markov: G_f = sum_i H_i q^-i; numerator: sampled numerator of u -> z',
    ),
    'filter_pole_rad_s': (
        '>= 0 (finite)',
        'omega_f (rad/s): G_f = N(q) / (q - p)^m, p = exp(-omega_f h_c); 0: FIR G_f (not in the '
        'paper)',
    ),
    'markov_parameters': (
        'finite numbers',
        'H_1, H_2, ... of u -> z, sign included; omitted: from the nominal model',
    ),
    'saturation_enabled': ('true or false', 'Clip the control force to force_limit_n'),
    'force_limit_n': ('> 0 (finite)', 'Limit of the control force magnitude (N)'),
    'on_nonfinite': (
        _choices(NONFINITE_POLICIES),
        'error: stop on a non-finite value; hold: keep the last theta, P and u',
    ),
    'decimation': ('integer 1..1000', 'The controller runs every decimation plant samples'),
    'use_current_sample': (
        'true or false',
        'false: z and w enter the regressor from lag 1, Eq. (19); true: from lag 0',
    ),
}
_CHOICES = {
    'plant.discretisation': tuple(DISCRETISATIONS),
    'command.kind': tuple(COMMAND_KINDS),
    'controller.form': tuple(FORMS),
    'controller.exogenous_signal': tuple(EXOGENOUS_SIGNALS),
    'controller.filter_mode': tuple(FILTER_MODES),
    'controller.on_nonfinite': tuple(NONFINITE_POLICIES),
}
_HARMONIC_ONLY = "when command.kind is 'harmonic'"
_REQUIRED = {
    'scenario.name': 'always',
    'plant.masses_kg': 'always',
    'friction.mass_1.model': 'always',
    'friction.mass_2.model': 'when plant.masses_kg has 2 masses',
    'command.amplitudes_m': _HARMONIC_ONLY,
    'command.frequencies_rad_s': _HARMONIC_ONLY,
}
_DEFAULT_NOTES = {
    'command.amplitudes_m': 'no tones (step)',
    'command.frequencies_rad_s': 'no tones (step)',
    'command.phases_rad': '0.0 for every tone',
}
# Parameter sections -> the dataclass whose fields they hold.
_SECTIONS = (
    ('scenario', Scenario, _SCENARIO_DOCS),
    ('plant', PlantConfig, _PLANT_DOCS),
    *((f'friction.mass_{i}', FrictionConfig, _FRICTION_DOCS) for i in range(1, MAX_MASSES + 1)),
    ('command', CommandConfig, _COMMAND_DOCS),
    ('controller', RcacConfig, _CONTROLLER_DOCS),
)


def _section_specs(prefix: str, config_class: type, docs: dict) -> list[ParameterSpec]:
    """The specs of one section: type and default from the dataclass, the rest from ``docs``."""
    fields = {field.name: field for field in dataclasses.fields(config_class)}
    specs = []
    for name, (allowed, description) in docs.items():
        field = fields[name]
        key = f'{prefix}.{name}'
        default = field.default if field.default is not dataclasses.MISSING else None
        if key in _REQUIRED or key in _DEFAULT_NOTES:
            default = None
        if isinstance(default, tuple):
            default = list(default)
        models = ()
        if prefix.startswith('friction.') and name != 'model':
            models = tuple(m for m, used in FRICTION_MODEL_FIELDS.items() if name in used)
        choices = tuple(MODEL_KINDS) if name == 'model' else _CHOICES.get(key, ())
        specs.append(
            ParameterSpec(
                name=key,
                type=_TYPE_OF_ANNOTATION[str(field.type)],
                default=default,
                allowed=allowed,
                description=description,
                required=_REQUIRED.get(key, ''),
                choices=choices,
                models=models,
                default_note=_DEFAULT_NOTES.get(key, ''),
            )
        )
    return specs


@functools.cache
def _schema() -> dict[str, ParameterSpec]:
    specs = [spec for section in _SECTIONS for spec in _section_specs(*section)]
    return {spec.name: spec for spec in specs}


def parameter_schema() -> dict[str, ParameterSpec]:
    """Every scenario parameter, by dotted name, in file order.

    Returns
    -------
    dict
        ``{dotted name: ParameterSpec}`` with type, default, allowed values and a one-line
        description; the friction keys appear once per mass (``friction.mass_1.*``,
        ``friction.mass_2.*``).
    """
    return dict(_schema())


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


def allowed_values_text(spec: ParameterSpec) -> str:
    """What a value of ``spec`` must be: its type and its allowed values, in one phrase."""
    if spec.choices:
        return 'one of ' + ', '.join(spec.choices)
    if spec.type == 'bool' or (spec.type == 'string' and 'string' in spec.allowed):
        return spec.allowed
    if spec.type == 'integer' and spec.allowed.startswith('integer'):
        return spec.allowed
    return f'{_TYPE_PHRASE[spec.type]}, {spec.allowed}'


def _as_float(source: str, key: str, value, spec: ParameterSpec) -> float:
    if isinstance(value, numbers.Real) and not _is_bool(value):
        return float(value)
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


def _unknown_key(source: str, key: str) -> ScenarioError:
    """The error for an unknown key: the closest known key and the keys of its section."""
    schema = _schema()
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
        top = dict.fromkeys(name.partition('.')[0] for name in schema)
        allowed = f'allowed sections: {", ".join(top)}'
    return ScenarioError(f'{source}: {key} is not a known parameter: {suggestion}({allowed})', key)


def _typed_parameters(params: Mapping[str, object], source: str) -> dict[str, object]:
    """Check every key is known and every value has its key's type; ints become floats."""
    schema = _schema()
    typed = {}
    for key, value in params.items():
        if not isinstance(key, str):
            raise ScenarioError(f'{source}: parameter name {key!r} is invalid: allowed a string')
        spec = schema.get(key)
        if spec is None:
            raise _unknown_key(source, key)
        typed[key] = _CONVERTERS[spec.type](source, key, value, spec)
    return typed


def _require(source: str, typed: dict, key: str, condition: str = '') -> object:
    if key not in typed:
        spec = _schema()[key]
        reason = f' ({condition})' if condition else ''
        raise ScenarioError(
            f'{source}: {key} is required{reason}: allowed {allowed_values_text(spec)}', key
        )
    return typed[key]


def _section(typed: dict, prefix: str) -> dict[str, object]:
    """The parameters under ``prefix.`` with the prefix removed."""
    start = prefix + '.'
    return {key[len(start) :]: value for key, value in typed.items() if key.startswith(start)}


def _build(source: str, prefix_of: dict[str, str], factory, **fields):
    """Call ``factory(**fields)``; re-raise its ValueError with the dotted key and the source.

    ``prefix_of`` maps the field name an error message starts with to its dotted prefix.
    """
    try:
        return factory(**fields)
    except ValueError as error:
        message = str(error)
        name = re.match(r'\w*', message).group(0)
        if name in prefix_of:
            key = f'{prefix_of[name]}.{name}'
            raise ScenarioError(f'{source}: {prefix_of[name]}.{message}', key) from error
        section = next(iter(prefix_of.values()), '')
        raise ScenarioError(f'{source}: {section}: {message}') from error


def _all_fields(prefix: str, config_class: type) -> dict[str, str]:
    return {field.name: prefix for field in dataclasses.fields(config_class)}


# ------------------------------------------------------------------------------ sections


def _friction_config(source: str, typed: dict, index: int, n_masses: int) -> FrictionConfig:
    prefix = f'friction.mass_{index}'
    fields = _section(typed, prefix)
    model = _require(source, typed, f'{prefix}.model', f'one per mass; {_mass_count(n_masses)}')
    if model not in MODEL_KINDS:
        raise _invalid(source, f'{prefix}.model', model, _choices(MODEL_KINDS))
    used = FRICTION_MODEL_FIELDS[model]
    for name in fields:
        if name != 'model' and name not in used:
            owners = ', '.join(_schema()[f'{prefix}.{name}'].models)
            allowed = ', '.join(used) if used else 'no other parameters'
            raise ScenarioError(
                f'{source}: {prefix}.{name} is a parameter of model {owners}, not of '
                f'{prefix}.model = {model!r}: allowed for {model!r}: {allowed}',
                f'{prefix}.{name}',
            )
    return _build(source, _all_fields(prefix, FrictionConfig), FrictionConfig, **fields)


def _mass_count(n_masses: int) -> str:
    return f'plant.masses_kg has {n_masses} mass' + ('es' if n_masses > 1 else '')


def _plant_config(source: str, typed: dict) -> PlantConfig:
    fields = _section(typed, 'plant')
    masses = _require(source, typed, 'plant.masses_kg')
    if not 1 <= len(masses) <= MAX_MASSES:
        raise _invalid(source, 'plant.masses_kg', list(masses), _PLANT_DOCS['masses_kg'][0])
    n_masses = len(masses)
    for index in range(n_masses + 1, MAX_MASSES + 1):
        extra = sorted(_section(typed, f'friction.mass_{index}'))
        if extra:
            key = f'friction.mass_{index}.{extra[0]}'
            sections = ', '.join(f'friction.mass_{i}' for i in range(1, n_masses + 1))
            raise ScenarioError(
                f'{source}: {key} is invalid, {_mass_count(n_masses)}: allowed {sections}', key
            )
    friction = tuple(_friction_config(source, typed, i, n_masses) for i in range(1, n_masses + 1))
    return _build(
        source, _all_fields('plant', PlantConfig), PlantConfig, friction=friction, **fields
    )


def _command_config(source: str, typed: dict) -> CommandConfig:
    fields = _section(typed, 'command')
    kind = fields.setdefault('kind', CommandConfig.kind)
    for name in ('amplitudes_m', 'frequencies_rad_s'):
        if kind == 'harmonic':
            _require(source, typed, f'command.{name}', _HARMONIC_ONLY)
        fields.setdefault(name, ())
    fields.setdefault('phases_rad', (0.0,) * len(fields['amplitudes_m']))
    return _build(source, _all_fields('command', CommandConfig), CommandConfig, **fields)


def scenario_from_parameters(params: Mapping[str, object], source: str = 'parameters') -> Scenario:
    """Build and validate a Scenario from a flat dict of dotted parameter names.

    Parameters
    ----------
    params : ``{'plant.masses_kg': [1.0], 'controller.alpha': 0.1, ...}``, e.g. the values of
        a ROS node's declared parameters; missing keys take the dataclass defaults.
    source : named at the start of every error message (a file name, a node name).

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        On an unknown key, a wrong type, a missing required key, a key of another friction
        model, or any value the dataclasses reject; the message names ``source``, the dotted
        key and the allowed values.
    """
    typed = _typed_parameters(params, source)
    name = _require(source, typed, 'scenario.name')
    if not name.strip():
        raise _invalid(source, 'scenario.name', name, _SCENARIO_DOCS['name'][0])
    plant = _plant_config(source, typed)
    command = _command_config(source, typed)
    controller = _build(
        source,
        _all_fields('controller', RcacConfig),
        RcacConfig,
        **_section(typed, 'controller'),
    )
    scenario_prefixes = {**_all_fields('scenario', Scenario), 'exogenous_signal': 'controller'}
    return _build(
        source,
        scenario_prefixes,
        Scenario,
        plant=plant,
        command=command,
        controller=controller,
        **_section(typed, 'scenario'),
    )


def _parameter_value(value) -> object:
    """A dataclass value as a ROS parameter value: tuples become lists, numpy scalars plain."""
    if isinstance(value, tuple):
        return [float(item) for item in value]
    if _is_bool(value):
        return bool(value)
    return value


def _applies(key: str, scenario: Scenario) -> bool:
    """Whether ``key`` is written for ``scenario``: friction keys of existing masses and models."""
    if not key.startswith('friction.'):
        return True
    _, mass, name = key.split('.')
    index = int(mass.removeprefix('mass_'))
    if index > scenario.plant.n_masses:
        return False
    model = scenario.plant.friction[index - 1].model
    return name == 'model' or name in FRICTION_MODEL_FIELDS[model]


def _value_at(key: str, scenario: Scenario) -> object:
    section, _, name = key.rpartition('.')
    if section == 'scenario':
        return getattr(scenario, name)
    if section.startswith('friction.'):
        index = int(section.removeprefix('friction.mass_'))
        return getattr(scenario.plant.friction[index - 1], name)
    return getattr(getattr(scenario, section), name)


def scenario_to_parameters(scenario: Scenario) -> dict[str, object]:
    """The flat dotted parameters of ``scenario``; :func:`scenario_from_parameters` inverts it.

    Empty lists (``controller.markov_parameters`` by default, the tones of a step command)
    are omitted: a ROS 2 parameter file cannot hold an empty untyped array, and a missing key
    means empty for them. Friction fields the selected model does not use are not written, so
    they come back as the FrictionConfig defaults.
    """
    params = {}
    for key in _schema():
        if _applies(key, scenario):
            value = _parameter_value(_value_at(key, scenario))
            if value != []:
                params[key] = value
    return params


# ------------------------------------------------------------------------------------ files


class _StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing duplicate keys instead of keeping the last one."""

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
        text = path.read_text(encoding='utf-8')
    except OSError as error:
        raise ScenarioError(f'{source}: cannot read {path}: {error.strerror}') from error
    try:
        document = yaml.load(text, Loader=_StrictLoader)  # a SafeLoader subclass
    except yaml.YAMLError as error:
        raise ScenarioError(f'{source}: not valid YAML: {error}') from error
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
    return f'# Scenario {scenario.name}, written by {PACKAGE}.core.scenario.dump_scenario\n{body}'


def dump_scenario(scenario: Scenario, path: str | os.PathLike) -> None:
    """Write ``scenario`` as a ROS 2 parameter file that :func:`load_scenario` reads back equal.

    Floats are written the way PyYAML reads them back exactly (``1.0e-10``, never ``1e-10``).
    """
    Path(path).write_text(scenario_yaml(scenario), encoding='utf-8')


# -------------------------------------------------------------------------- bundled examples


def _installed_config_dir() -> Path | None:
    """``share/rcac_friction_ros/config`` of a colcon install, if ament_index finds one."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE)) / 'config'
    except Exception:  # not installed, no AMENT_PREFIX_PATH, or no ament_index at all
        return None


def _config_dirs() -> list[Path]:
    """Where bundled scenarios live: the source tree's config/, then the installed share/."""
    source_tree = Path(__file__).resolve().parents[2]
    candidates = []
    if (source_tree / 'package.xml').is_file():
        candidates.append(source_tree / 'config')
    candidates.append(_installed_config_dir())
    found = []
    for directory in candidates:
        if directory is not None and directory.is_dir() and directory not in found:
            found.append(directory)
    return found


def list_examples() -> list[str]:
    """Names of the bundled scenario files (``config/<name>.yaml``), sorted."""
    return sorted({path.stem for directory in _config_dirs() for path in directory.glob('*.yaml')})


def resolve_scenario(name_or_path: str | os.PathLike) -> Path:
    """The scenario file meant by a path to an existing file or a bundled example name.

    ``example_5_1`` and ``example_5_1.yaml`` both name a bundled example; anything else is
    taken as a path.

    Raises
    ------
    ScenarioError
        If there is no such file and no such example; the message lists the examples.
    """
    candidate = Path(name_or_path).expanduser()
    if candidate.is_file():
        return candidate.resolve()
    if candidate.parent == Path('.') and candidate.suffix in ('', '.yaml'):
        for directory in _config_dirs():
            bundled = directory / f'{candidate.stem}.yaml'
            if bundled.is_file():
                return bundled
    examples = ', '.join(list_examples()) or 'none found'
    raise ScenarioError(
        f'{name_or_path}: no such scenario file and no bundled example of that name: '
        f'allowed a path to a file or one of: {examples}'
    )


# ------------------------------------------------------------------------------------ docs


def _markdown_value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, list):
        return '[' + ', '.join(_markdown_value(item) for item in value) + ']'
    if value == '':
        return "''"
    return str(value)


def _markdown_cell(text: str) -> str:
    return text.replace('|', '\\|')


def _markdown_row(spec: ParameterSpec) -> str:
    if spec.required:
        default = 'required' if spec.required == 'always' else f'required {spec.required}'
        if spec.default_note:
            default += f'; else {spec.default_note}'
    elif spec.default is None:
        default = spec.default_note
    else:
        default = f'`{_markdown_value(spec.default)}`'
    meaning = spec.description
    if spec.models:
        meaning += f' (used by: {", ".join(spec.models)})'
    key = spec.name.replace('mass_1', 'mass_<i>')
    cells = (f'`{key}`', spec.type, default, spec.allowed, meaning)
    return '| ' + ' | '.join(_markdown_cell(cell) for cell in cells) + ' |'


_DOCS_HEADER = """\
# Scenario file schema

<!-- Generated from rcac_friction_ros.core.scenario.parameter_schema() by schema_markdown();
     do not edit by hand. A test fails when this file and the schema disagree. -->

A scenario file is a ROS 2 parameter file: a top-level key `/**` (or a node name such as
`plant_simulator`), then `ros__parameters`, then the sections below. Parameter names are the
dotted paths (`controller.alpha`), which is also how the ROS 2 nodes declare them. Missing keys
take the defaults listed; floats are written with a decimal point (`1.0`, `1.0e+5`), because
YAML 1.1 reads `1e5` as a string and ROS 2 nodes refuse an integer for a double parameter.
The friction section holds one block per mass, `mass_1` and, for two masses, `mass_2`; a block
may only hold the parameters of its `model`. Empty lists are left out of files.
"""


def schema_markdown() -> str:
    """``docs/scenario_schema.md``: one table per section, generated from the schema."""
    lines = [_DOCS_HEADER.rstrip('\n')]
    current = None
    for spec in _schema().values():
        if spec.name.startswith('friction.mass_2.'):
            continue
        section = spec.name.rpartition('.')[0].replace('mass_1', 'mass_<i>')
        if section != current:
            current = section
            lines += [
                f'\n## `{section}`\n',
                '| Key | Type | Default | Allowed | Meaning |',
                '|---|---|---|---|---|',
            ]
        lines.append(_markdown_row(spec))
    return '\n'.join(lines) + '\n'


__all__ = [
    'FRICTION_MODEL_FIELDS',
    'allowed_values_text',
    'ParameterSpec',
    'ScenarioError',
    'dump_scenario',
    'list_examples',
    'load_scenario',
    'parameter_schema',
    'parameters_from_yaml',
    'resolve_scenario',
    'scenario_from_parameters',
    'scenario_to_parameters',
    'scenario_yaml',
    'schema_markdown',
]
