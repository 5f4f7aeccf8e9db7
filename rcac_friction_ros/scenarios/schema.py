"""The scenario parameters by dotted name, generated from the core's setting specs.

Sections and the config types whose declared settings they hold:

- ``scenario``: :class:`~rcac_friction_ros.core.config.Scenario`
- ``plant``: :class:`~rcac_friction_ros.core.plant.PlantConfig`
- ``friction.mass_<i>``: ``model``, then the settings of every friction model (a block may
  only hold those of its ``model``)
- ``command``: :class:`~rcac_friction_ros.core.commands.CommandConfig`
- ``loop``: :class:`~rcac_friction_ros.core.loop.LoopConfig` (the computation delay)
- ``controller``: ``type``, then the settings of every controller (a block may only hold
  those of its ``type``)

Nothing is written here twice: type, default, range, unit, symbol and doc come from the
:class:`~rcac_friction_ros.core.spec.Spec` of each field.
"""

from __future__ import annotations

import dataclasses
import functools

from ..core import events
from ..core.commands import CommandConfig
from ..core.config import CONTROLLER_CLASSES, Scenario
from ..core.friction import CONFIG_CLASSES as FRICTION_CLASSES
from ..core.loop import LoopConfig
from ..core.plant import PlantConfig
from ..core.spec import Spec, field_specs

DEFAULT_CONTROLLER = 'rcac'
DOCUMENTED_MASSES = 2
"""Masses for which :func:`parameter_schema` lists friction keys unless told otherwise."""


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
    unit, symbol : SI unit and the paper's symbol ('' when none).
    required : '' when optional, else when the key is required (e.g. 'always').
    choices : the allowed strings of an enumerated parameter.
    models : for friction and controller keys, the models / types that use the key.
    default_note : what a missing key means when there is no fixed default.
    spec : the core setting spec (None for the discriminators ``model`` and ``type``); with
        keys shared by several models, that of the first.
    """

    name: str
    type: str
    default: object
    allowed: str
    description: str
    unit: str = ''
    symbol: str = ''
    required: str = ''
    choices: tuple[str, ...] = ()
    models: tuple[str, ...] = ()
    default_note: str = ''
    spec: Spec | None = None

    @property
    def allowed_with_type(self) -> str:
        """What a value must be, type included, in one phrase (for a value of a wrong type)."""
        if self.spec is not None:
            return self.spec.type_phrase()
        return 'one of ' + ', '.join(self.choices)

    @property
    def bounds(self) -> tuple[float | None, float | None]:
        """(low, high) shared by every model using the key; (None, None) if they differ."""
        return (None, None) if self.spec is None else (self.spec.low, self.spec.high)


def _default(value) -> object:
    return list(value) if isinstance(value, tuple) else value


def _parameter(name: str, spec: Spec, default, models: tuple[str, ...] = ()) -> ParameterSpec:
    required = spec.required
    if required or spec.default_note:
        default = None
    return ParameterSpec(
        name=name,
        type=spec.type,
        default=_default(default),
        allowed=spec.allowed_text(),
        description=spec.doc,
        unit=spec.unit,
        symbol=spec.symbol,
        required=required,
        choices=spec.choices,
        models=models,
        default_note=spec.default_note,
        spec=spec,
    )


def _plain_section(prefix: str, config_class: type) -> list[ParameterSpec]:
    return [
        _parameter(f'{prefix}.{name}', declared.spec, declared.default)
        for name, declared in field_specs(config_class).items()
    ]


def _variant_section(
    prefix: str, key: str, classes: dict[str, type], default: str | None, doc: str, required: str
) -> list[ParameterSpec]:
    """A section selected by ``key`` (``model``, ``type``): the key, then every variant's
    settings once, with the variants that use each; differing ranges are listed per variant."""
    names = tuple(classes)
    selector = ParameterSpec(
        name=f'{prefix}.{key}',
        type='string',
        default=None if required else default,
        allowed=', '.join(names),
        description=doc,
        required=required,
        choices=names,
    )
    users: dict[str, list[str]] = {}
    declared_by: dict[str, list] = {}
    for variant, config_class in classes.items():
        for name, declared in field_specs(config_class).items():
            users.setdefault(name, []).append(variant)
            declared_by.setdefault(name, []).append(declared)
    specs = [selector]
    for name, variants in users.items():
        first = declared_by[name][0]
        parameter = _parameter(f'{prefix}.{name}', first.spec, first.default, tuple(variants))
        texts = {d.spec.allowed_text() for d in declared_by[name]}
        if len(texts) > 1:
            allowed = '; '.join(
                f'{d.spec.allowed_text()} ({v})'
                for v, d in zip(variants, declared_by[name], strict=True)
            )
            parameter = dataclasses.replace(parameter, allowed=allowed, spec=None)
        specs.append(parameter)
    return specs


_FRICTION_DOC = (
    'Friction on this mass: Dahl Eq. (6), LuGre Eqs. (7)-(9), Maxwell-slip Eqs. (10)-(11), '
    'GMS, a static map, or none'
)


def friction_section(index: int) -> list[ParameterSpec]:
    """The keys of ``friction.mass_<index>``."""
    return _variant_section(
        f'friction.mass_{index}', 'model', FRICTION_CLASSES, None, _FRICTION_DOC, 'always'
    )


@functools.cache
def _schema(n_masses: int) -> dict[str, ParameterSpec]:
    scenario_specs = _plain_section('scenario', Scenario)
    specs = [
        *scenario_specs,
        *_plain_section('plant', PlantConfig),
        *(spec for i in range(1, n_masses + 1) for spec in friction_section(i)),
        *_plain_section('command', CommandConfig),
        *_plain_section('loop', LoopConfig),
        *_variant_section(
            'controller',
            'type',
            CONTROLLER_CLASSES,
            DEFAULT_CONTROLLER,
            'rcac: retrospective cost adaptive control, Eqs. (19)-(22); pid: the PID baseline',
            '',
        ),
    ]
    return {spec.name: spec for spec in specs}


def parameter_schema(n_masses: int = DOCUMENTED_MASSES) -> dict[str, ParameterSpec]:
    """Every scenario parameter, by dotted name, in file order.

    Parameters
    ----------
    n_masses : number of masses whose friction blocks are listed (``friction.mass_1`` ..).

    Returns
    -------
    dict
        ``{dotted name: ParameterSpec}``.
    """
    return dict(_schema(max(1, int(n_masses))))


@functools.cache
def top_sections() -> tuple[str, ...]:
    """The scenario's top-level sections (``scenario``, ``plant``, ...), in file order."""
    return tuple(dict.fromkeys(name.partition('.')[0] for name in _schema(1)))


def section_variants() -> dict[str, tuple[str, dict[str, type]]]:
    """Sections selected by a key: prefix pattern -> (selector key, variant classes)."""
    return {
        'friction.mass_': ('model', FRICTION_CLASSES),
        'controller': ('type', CONTROLLER_CLASSES),
    }


EVENTS_PREFIX = 'scenario.events.'
"""``scenario.events.<name>.<key>``: the keys of the event ``name`` (core/events.py)."""
EVENT_TIMES = {
    'at_s': Spec(
        'When the event applies: the sample nearest to this time (t = k h)',
        unit='s',
        low=0.0,
        low_open=True,
        type='double',
        note='give at_s or at_sample',
    ),
    'at_sample': Spec(
        'When the event applies: sample k (the changes hold from k on)',
        low=1,
        type='integer',
        note='give at_s or at_sample',
    ),
}


@functools.cache
def _event_schema(n_masses: int) -> dict[str, ParameterSpec]:
    prefix = EVENTS_PREFIX + '<name>.'
    specs = [_parameter(prefix + name, spec, None) for name, spec in EVENT_TIMES.items()]
    for key, spec in parameter_schema(n_masses).items():
        try:
            events.owner_of(key)
        except ValueError:
            continue
        specs.append(dataclasses.replace(spec, name=prefix + key, default=None, required=''))
    controller = events.CONTROLLER_SPECS.items()
    specs += [_parameter(prefix + key, spec, None) for key, spec in controller]
    return {spec.name: spec for spec in specs}


def event_schema(n_masses: int = DOCUMENTED_MASSES) -> dict[str, ParameterSpec]:
    """The keys an event ``scenario.events.<name>`` may hold: its time (``at_s`` or
    ``at_sample``) and every key that can change mid-run, with the unit and range of the
    setting it changes, by dotted name (``<name>`` literally)."""
    return dict(_event_schema(max(1, int(n_masses))))


def event_key_spec(key: str, n_masses: int) -> ParameterSpec | None:
    """The spec of a changeable ``key`` (``plant.masses_kg``) for a plant of ``n_masses``, or
    of an event time (``at_s``); None for any other key."""
    return _event_schema(max(1, int(n_masses))).get(EVENTS_PREFIX + '<name>.' + key)
