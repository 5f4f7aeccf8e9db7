"""One declaration per setting: type, default, range, unit, paper symbol and doc.

A config dataclass declares each field with :func:`setting`; the :class:`Spec` in the field's
metadata is the single source from which

- validation (:func:`validate`, called from ``__post_init__``) checks the value,
- the error (:class:`ConfigError`, carrying field, value and allowed values as data) is worded,
- the scenario schema and ``docs/scenario_schema.md`` are generated,
- the ROS 2 parameter descriptors (type, ``FloatingPointRange`` / ``IntegerRange``) are built.

Parameter types are named as ROS 2 names them: 'double', 'integer', 'bool', 'string',
'double_array'. Cross-field rules (one deadband per element, ...) stay in ``__post_init__``
and raise :class:`ConfigError` too.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
from dataclasses import dataclass

SPEC = 'spec'  # the field-metadata key
SECTION = 'section'  # the field-metadata key of a nested block of settings (:func:`section`)
MAGNITUDE_LIMIT = 1e50
"""Largest magnitude of a friction setting (N, N/m, N s/m, m/s, m, ...) and of the motion that
``rcac-friction`` drives a model along; SMALLEST_MAGNITUDE is the smallest positive one. Far
beyond physical values, and tight enough that the products a model forms of a few of them
(sigma_2 |v| f_s / f_C of LuGre, 1e200 at most) stay finite: every model gives finite forces for
every accepted setting and motion (test_finite_results.py)."""
SMALLEST_MAGNITUDE = 1e-50
TYPES = ('double', 'integer', 'bool', 'string', 'double_array')
_NO_VALUE = object()


class ConfigError(ValueError):
    """A setting outside its allowed values.

    Attributes
    ----------
    field : the field at fault (a dotted name once a section has prefixed it), or '' when the
        error concerns a whole config.
    value : the rejected value (absent: None and ``has_value`` False).
    allowed : what is allowed, as a phrase ('> 0 (finite)', 'integer 1..200', ...).
    reason : why, when more than "outside allowed" ('3 values, one per element').
    """

    def __init__(self, field: str, value=_NO_VALUE, allowed: str = '', reason: str = ''):
        self.field = field
        self.has_value = value is not _NO_VALUE
        self.value = value if self.has_value else None
        self.allowed = allowed
        self.reason = reason
        super().__init__(self.body())

    def body(self) -> str:
        """The message: ``field = value is invalid[, reason]: allowed ...``."""
        subject = f'{self.field} = {self.value!r}' if self.has_value else self.field
        reason = f', {self.reason}' if self.reason else ''
        allowed = f': allowed {self.allowed}' if self.allowed else ''
        return f'{subject} is invalid{reason}{allowed}'

    def prefixed(self, prefix: str) -> ConfigError:
        """The same error with ``prefix.`` before the field (a section naming its key)."""
        field = f'{prefix}.{self.field}' if self.field else prefix
        value = self.value if self.has_value else _NO_VALUE
        return ConfigError(field, value, self.allowed, self.reason)


@dataclass(frozen=True)
class Spec:
    """What one setting may be and means.

    Attributes
    ----------
    doc : one line, with the paper's symbol and equation where there is one.
    unit : SI unit ('N/m', 's', ...), '' for dimensionless.
    symbol : the paper's (or the literature's) symbol, e.g. 'sigma_1'.
    low, high : closed or open bounds (None: unbounded); for arrays, of every element.
    low_open, high_open : whether the bound itself is excluded.
    choices : the allowed strings of an enumeration.
    min_items, max_items : arrays: at least / at most this many elements (None: no limit).
    non_empty : strings: refuse ''.
    note : appended to the allowed phrase, e.g. '0: from the Markov parameters'.
    required : '' when optional; 'always' or the condition under which a key must be given.
    default_note : what a missing key means when no fixed default applies.
    type : ROS 2 parameter type; filled from the field's annotation by :func:`field_specs`.
    """

    doc: str
    unit: str = ''
    symbol: str = ''
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple[str, ...] = ()
    min_items: int = 0
    max_items: int | None = None
    non_empty: bool = False
    note: str = ''
    required: str = ''
    default_note: str = ''
    type: str = ''

    # ------------------------------------------------------------------ wording

    def range_text(self) -> str:
        """The numeric range alone: '> 0', '>= 1', '(0, 1]', '1..200', ''."""
        low, high = self.low, self.high
        if self.type == 'integer' and low is not None and high is not None:
            return f'{_number(low)}..{_number(high)}'
        if low is not None and high is not None:
            left = '(' if self.low_open else '['
            right = ')' if self.high_open else ']'
            return f'{left}{_number(low)}, {_number(high)}{right}'
        if low is not None:
            return f'{">" if self.low_open else ">="} {_number(low)}'
        if high is not None:
            return f'{"<" if self.high_open else "<="} {_number(high)}'
        return ''

    def allowed_text(self) -> str:
        """The allowed values in one phrase, as errors, docs and ROS descriptors state them."""
        note = f' ({self.note})' if self.note else ''
        if self.choices:
            return ', '.join(self.choices) + note
        if self.type == 'bool':
            return 'true or false'
        if self.type == 'string':
            return ('non-empty string' if self.non_empty else 'any string') + note
        if self.type == 'integer':
            bounds = self.range_text()
            return (f'integer {bounds}' if bounds else 'an integer') + note
        bounds = self.range_text()
        finite = f'{bounds} (finite)' if bounds else 'a finite number'
        if self.type == 'double_array':
            count = f'at least {_count(self.min_items)}, ' if self.min_items else ''
            if self.max_items is not None and self.min_items:
                count = f'{self.min_items}..{self.max_items} values, '
            elif self.max_items is not None:
                count = f'at most {self.max_items} values, '
            return f'{count}each {finite}' + note if bounds else f'{count}finite numbers' + note
        return finite + note

    def type_phrase(self) -> str:
        """The allowed values with the type in front, for a value of the wrong type."""
        allowed = self.allowed_text()
        if self.choices or self.type in ('bool', 'integer') or self.type == 'string':
            return allowed if not self.choices else 'one of ' + allowed
        lead = 'a number' if self.type == 'double' else 'a list of numbers'
        return f'{lead}, {allowed}'

    # ------------------------------------------------------------------ checking

    def number_ok(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        if self.high is not None:
            return value < self.high if self.high_open else value <= self.high
        return True

    def check(self, name: str, value):
        """``value`` converted to this setting's type (int -> float, list -> tuple).

        Raises
        ------
        ConfigError
            When the value has the wrong type or is outside the allowed values.
        """
        if value is None and self.default_note and self.type != 'double_array':
            return None  # a scalar without a fixed default: None means the default note
        if self.type == 'bool':
            if not _is_bool(value):
                raise ConfigError(name, value, self.allowed_text())
            return bool(value)
        if self.type == 'string':
            if not isinstance(value, str) or (self.non_empty and not value.strip()):
                raise ConfigError(name, value, self.allowed_text())
            if self.choices and value not in self.choices:
                raise ConfigError(name, value, self.allowed_text())
            return value
        if self.type == 'integer':
            if not _is_integer(value) or not self.number_ok(_as_finite_float(value)):
                raise ConfigError(name, value, self.allowed_text())
            return int(value)
        if self.type == 'double':
            if not _is_real(value) or not self.number_ok(_as_finite_float(value)):
                raise ConfigError(name, value, self.allowed_text())
            return float(value)
        if self.type == 'double_array':
            try:
                items = tuple(value)
            except TypeError:
                raise ConfigError(name, value, self.allowed_text()) from None
            if isinstance(value, str) or not all(_is_real(item) for item in items):
                raise ConfigError(name, value, self.allowed_text())
            converted = tuple(_as_finite_float(item) for item in items)
            too_many = self.max_items is not None and len(converted) > self.max_items
            if too_many or len(converted) < self.min_items:
                raise ConfigError(name, converted, self.allowed_text())
            if not all(map(self.number_ok, converted)):
                raise ConfigError(name, converted, self.allowed_text())
            return converted
        raise TypeError(f'{name}: unknown setting type {self.type!r}')


def _as_finite_float(value) -> float:
    """float(value), or nan for an integer too large for a float (e.g. 10**400)."""
    try:
        return float(value)
    except OverflowError:
        return math.nan


def _number(value: float) -> str:
    if float(value).is_integer() and abs(value) < 1e15:
        return str(int(value))
    return repr(float(value))


def _count(n: int) -> str:
    return 'one' if n == 1 else str(n)


def _is_numpy(value, *type_names: str) -> bool:
    """``value`` is a numpy scalar of one of ``type_names``. numpy is not imported for it (a
    node's ``--help`` declares its parameters with these specs): before numpy is imported, no
    value can be one of its scalars."""
    numpy = sys.modules.get('numpy')
    return numpy is not None and isinstance(
        value, tuple(getattr(numpy, name) for name in type_names)
    )


def _is_bool(value) -> bool:
    return isinstance(value, bool) or _is_numpy(value, 'bool_')


def _is_integer(value) -> bool:
    return (isinstance(value, int) or _is_numpy(value, 'integer')) and not _is_bool(value)


def _is_real(value) -> bool:
    return (
        isinstance(value, (int, float)) or _is_numpy(value, 'integer', 'floating')
    ) and not _is_bool(value)


_TYPE_OF_ANNOTATION = {
    'float': 'double',
    'int': 'integer',
    'bool': 'bool',
    'str': 'string',
    'tuple[float, ...]': 'double_array',
    'float | None': 'double',  # None: the setting's default_note
    'str | None': 'string',
}


def setting(default, doc: str, **spec):
    """A dataclass field with a default and its :class:`Spec` (keywords of Spec)."""
    return dataclasses.field(default=default, metadata={SPEC: Spec(doc=doc, **spec)})


@dataclass(frozen=True)
class FieldSpec:
    """A declared field of a config class: name, spec (type filled in) and default."""

    name: str
    spec: Spec
    default: object


def section(config_class: type, doc: str):
    """A dataclass field holding a nested block of settings (a frozen config dataclass whose
    defaults make the field's default). Its settings are named ``<field>.<setting>``."""
    return dataclasses.field(default_factory=config_class, metadata={SECTION: doc})


def _sections(config_class: type) -> dict[str, type]:
    """The nested blocks of ``config_class``: field name -> config class."""
    return {
        field.name: field.default_factory
        for field in dataclasses.fields(config_class)
        if SECTION in field.metadata
    }


@functools.cache
def field_specs(config_class: type) -> dict[str, FieldSpec]:
    """The fields of ``config_class`` declared with :func:`setting`, in declaration order; the
    settings of a nested block (:func:`section`) under dotted names, ``block.setting``."""
    found = {}
    for field in dataclasses.fields(config_class):
        if SECTION in field.metadata:
            for name, declared in field_specs(field.default_factory).items():
                dotted = f'{field.name}.{name}'
                found[dotted] = dataclasses.replace(declared, name=dotted)
            continue
        spec = field.metadata.get(SPEC)
        if spec is None:
            continue
        type_name = spec.type or _TYPE_OF_ANNOTATION[str(field.type)]
        spec = dataclasses.replace(spec, type=type_name)
        default = field.default if field.default is not dataclasses.MISSING else None
        found[field.name] = FieldSpec(field.name, spec, default)
    return found


def validate(config) -> None:
    """Check and convert every declared field of a frozen dataclass instance, in order.

    Call from ``__post_init__``; values are written back converted (int -> float, lists ->
    tuples of float).

    Raises
    ------
    ConfigError
        For the first field outside its allowed values.
    """
    for name, declared in field_specs(type(config)).items():
        if '.' in name:  # a nested block's setting: the block validated it
            continue
        value = declared.spec.check(name, getattr(config, name))
        object.__setattr__(config, name, value)
    for name, block_class in _sections(type(config)).items():
        if not isinstance(getattr(config, name), block_class):
            raise ConfigError(name, getattr(config, name), f'a {block_class.__name__}')


def setting_value(config, dotted_name: str):
    """The value of a setting of ``config`` named as :func:`field_specs` names it."""
    value = config
    for part in dotted_name.split('.'):
        value = getattr(value, part)
    return value


def construct(config_class: type, fields: dict):
    """``config_class(**fields)`` with the settings of nested blocks given by dotted name
    (``{'nominal_model.masses_kg': ...}``); a block's error names its dotted field."""
    plain = {name: value for name, value in fields.items() if '.' not in name}
    for block, block_class in _sections(config_class).items():
        start = block + '.'
        nested = {n[len(start) :]: v for n, v in fields.items() if n.startswith(start)}
        if nested:
            try:
                plain[block] = construct(block_class, nested)
            except ConfigError as error:
                raise error.prefixed(block) from error
    unknown = sorted(n for n in fields if '.' in n and n.split('.')[0] not in plain)
    if unknown:
        raise TypeError(f'{config_class.__name__}: unknown settings {", ".join(unknown)}')
    return config_class(**plain)
