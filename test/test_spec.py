"""One spec per setting (core/spec.py): wording, checking, conversion, structured errors."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from rcac_friction_ros.core.spec import ConfigError, Spec, field_specs, setting, validate


@dataclass(frozen=True)
class Example:
    gain: float = setting(1.0, 'a gain', unit='N/m', symbol='K', low=0.0, low_open=True)
    count: int = setting(2, 'a count', low=1, high=5)
    ratio: float = setting(0.5, 'a ratio', low=0.0, low_open=True, high=1.0)
    values: tuple[float, ...] = setting((1.0,), 'values', low=0.0, min_items=1, max_items=3)
    choice: str = setting('a', 'a choice', choices=('a', 'b'))
    flag: bool = setting(False, 'a flag')
    plain: float = 0.0  # not declared: not checked

    def __post_init__(self):
        validate(self)


@pytest.mark.parametrize(
    ('name', 'allowed'),
    [
        ('gain', '> 0 (finite)'),
        ('count', 'integer 1..5'),
        ('ratio', '(0, 1] (finite)'),
        ('values', '1..3 values, each >= 0 (finite)'),
        ('choice', 'a, b'),
        ('flag', 'true or false'),
    ],
)
def test_allowed_text_is_worded_from_the_spec(name, allowed):
    spec = field_specs(Example)[name].spec
    assert spec.allowed_text() == allowed


def test_field_specs_take_type_default_and_unit_from_the_declaration():
    specs = field_specs(Example)
    assert list(specs) == ['gain', 'count', 'ratio', 'values', 'choice', 'flag']
    assert [s.spec.type for s in specs.values()] == [
        'double',
        'integer',
        'double',
        'double_array',
        'string',
        'bool',
    ]
    assert (specs['gain'].default, specs['gain'].spec.unit, specs['gain'].spec.symbol) == (
        1.0,
        'N/m',
        'K',
    )


def test_validate_converts_ints_and_lists():
    example = Example(gain=2, values=[1, 2.5])
    assert example.gain == 2.0 and isinstance(example.gain, float)
    assert example.values == (1.0, 2.5)
    assert Example(count=np.int64(3)).count == 3


@pytest.mark.parametrize(
    ('overrides', 'field', 'value'),
    [
        ({'gain': 0.0}, 'gain', 0.0),
        ({'gain': math.nan}, 'gain', math.nan),
        ({'gain': True}, 'gain', True),
        ({'gain': '1.0'}, 'gain', '1.0'),
        ({'count': 6}, 'count', 6),
        ({'count': 2.0}, 'count', 2.0),
        ({'count': True}, 'count', True),
        ({'ratio': 1.5}, 'ratio', 1.5),
        ({'values': ()}, 'values', ()),
        ({'values': (1.0,) * 4}, 'values', (1.0,) * 4),
        ({'values': (1.0, -1.0)}, 'values', (1.0, -1.0)),
        ({'values': 'abc'}, 'values', 'abc'),
        ({'choice': 'c'}, 'choice', 'c'),
        ({'flag': 1}, 'flag', 1),
    ],
)
def test_an_invalid_value_raises_a_config_error_with_the_field_as_data(overrides, field, value):
    with pytest.raises(ConfigError) as raised:
        Example(**overrides)
    error = raised.value
    assert error.field == field
    assert error.allowed == field_specs(Example)[field].spec.allowed_text()
    assert error.value == value or (value != value and error.value != error.value)
    assert str(error) == f'{field} = {error.value!r} is invalid: allowed {error.allowed}'


def test_a_prefixed_error_names_the_dotted_key_and_keeps_the_rest():
    error = ConfigError('alpha', -1.0, '> 0 (finite)').prefixed('controller')
    assert (error.field, error.value, error.allowed) == ('controller.alpha', -1.0, '> 0 (finite)')
    assert str(error) == 'controller.alpha = -1.0 is invalid: allowed > 0 (finite)'
    reasoned = ConfigError('friction', reason='1 models', allowed='one per mass (2)')
    assert not reasoned.has_value
    assert str(reasoned) == 'friction is invalid, 1 models: allowed one per mass (2)'


def test_type_phrase_leads_with_the_type_for_numbers():
    assert Spec('x', type='double', low=0.0).type_phrase() == 'a number, >= 0 (finite)'
    assert Spec('x', type='double_array').type_phrase() == 'a list of numbers, finite numbers'
    assert Spec('x', type='string', choices=('a',)).type_phrase() == 'one of a'
    assert Spec('x', type='integer', low=0, high=9).type_phrase() == 'integer 0..9'
