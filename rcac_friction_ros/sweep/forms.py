"""The value forms of a sweep spec: how one varied key's values are written.

Grid forms give a finite list of values, random forms draw ``samples`` values from a seeded
generator. A number a form makes for a number-list key (``command.amplitudes_m``) fills every
element of the base's list; ``scale`` multiplies the base value (each element of a list) by
its factors. Values are checked here for shape only (numbers where numbers are needed): their
types and ranges are the scenario's, checked when every point's scenario is built.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

GRID_FORMS = ('linspace', 'geomspace', 'scale')
RANDOM_FORMS = ('uniform', 'log_uniform', 'integers', 'choice', 'scale')
MAX_VALUES_PER_KEY = 10_000


class SweepError(ValueError):
    """An invalid sweep spec, sweep directory or sweep option; the message says where."""


@dataclass(frozen=True)
class KeyContext:
    """What a form needs to know about the key it varies.

    Attributes
    ----------
    where : the key's place in the spec for messages, e.g. ``sweep.yaml: grid.controller.alpha``.
    base_value : the key's value in the base scenario (None when the base does not set it).
    value_type : the key's parameter type: 'double', 'integer', 'double_array', 'bool', 'string'.
    """

    where: str
    base_value: object
    value_type: str


@dataclass(frozen=True)
class KeyValues:
    """The values a form gives one key: ``values[i]`` goes into the scenario; ``factors[i]``
    is the scale factor that made it (None unless the form is ``scale``)."""

    values: tuple
    factors: tuple[float, ...] | None = None


def _invalid(context: KeyContext, value, allowed: str) -> SweepError:
    return SweepError(f'{context.where} = {value!r} is invalid: allowed {allowed}')


def _is_number(value) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _finite_numbers(context: KeyContext, value, count: int, what: str) -> list[float]:
    """``value`` as ``count`` finite numbers, else a SweepError saying ``what`` was expected."""
    if (
        not isinstance(value, Sequence)
        or isinstance(value, str)
        or len(value) != count
        or not all(_is_number(item) and math.isfinite(item) for item in value)
    ):
        raise _invalid(context, value, what)
    return [float(item) for item in value]


def _single_form(context: KeyContext, form: Mapping, forms: tuple[str, ...]) -> tuple[str, object]:
    if len(form) != 1 or next(iter(form)) not in forms:
        raise _invalid(context, dict(form), 'a list of values or one of ' + ', '.join(forms))
    return next(iter(form.items()))


def _shaped(context: KeyContext, number: float):
    """A number a form made, as the key's value: every element of a number list (the base's
    length), an int for an integer key when it is one (else the scenario check refuses it)."""
    if context.value_type == 'double_array':
        if not isinstance(context.base_value, list) or not context.base_value:
            raise SweepError(
                f'{context.where}: the base sets no list to fill with a number: allowed a list '
                'of explicit lists, e.g. [[1.0], [2.0]]'
            )
        return [number] * len(context.base_value)
    if context.value_type == 'integer' and float(number).is_integer():
        return int(number)
    return number


def _scaled(context: KeyContext, factor: float):
    """The base value times ``factor`` (each element of a number list)."""
    base = context.base_value
    if context.value_type == 'double_array' and isinstance(base, list) and base:
        return [factor * element for element in base]
    if context.value_type in ('double', 'integer') and _is_number(base):
        return _shaped(context, factor * base)
    raise SweepError(
        f'{context.where}: scale needs a number or a list of numbers in the base, which has '
        f'{base!r}: allowed explicit values'
    )


# ----------------------------------------------------------------------------------- grid


def _spaced_numbers(context: KeyContext, name: str, arguments) -> list[float]:
    """``linspace: [start, stop, count]`` or ``geomspace: [start, stop, count]`` (both ends
    included; geomspace's ends > 0)."""
    what = f'{name}: [start, stop, count], count an integer >= 1'
    if (
        not isinstance(arguments, Sequence)
        or len(arguments) != 3
        or not isinstance(arguments[2], int)
        or isinstance(arguments[2], bool)
        or not 1 <= arguments[2] <= MAX_VALUES_PER_KEY
    ):
        raise _invalid(context, arguments, what)
    start, stop = _finite_numbers(context, arguments[:2], 2, what)
    count = arguments[2]
    if name == 'linspace':
        return [float(value) for value in np.linspace(start, stop, count)]
    if not (start > 0.0 and stop > 0.0):
        raise _invalid(context, arguments, 'geomspace ends > 0')
    return [float(value) for value in np.geomspace(start, stop, count)]


def _grid_numbers(context: KeyContext, form) -> list[float]:
    """Factors of a grid ``scale``: a list of numbers, or linspace / geomspace."""
    if isinstance(form, Mapping):
        name, arguments = _single_form(context, form, ('linspace', 'geomspace'))
        return _spaced_numbers(context, name, arguments)
    if isinstance(form, list) and form:
        return _finite_numbers(context, form, len(form), 'a non-empty list of numbers')
    raise _invalid(context, form, 'a non-empty list of numbers, linspace or geomspace')


def grid_values(context: KeyContext, form) -> KeyValues:
    """The values of one grid key.

    Forms: ``[v1, v2, ...]`` (the values as given), ``{linspace: [start, stop, count]}``,
    ``{geomspace: [start, stop, count]}`` and ``{scale: FACTORS}`` (FACTORS a list of numbers,
    linspace or geomspace: the base value times each).
    """
    if isinstance(form, list):
        if not form:
            raise SweepError(f'{context.where} is an empty list: allowed at least one value')
        if len(form) > MAX_VALUES_PER_KEY:
            raise SweepError(
                f'{context.where} has {len(form):,} values: allowed at most {MAX_VALUES_PER_KEY:,}'
            )
        return KeyValues(tuple(form))
    if not isinstance(form, Mapping):
        raise _invalid(context, form, 'a list of values or one of ' + ', '.join(GRID_FORMS))
    name, arguments = _single_form(context, form, GRID_FORMS)
    if name == 'scale':
        factors = _grid_numbers(context, arguments)
        return KeyValues(tuple(_scaled(context, f) for f in factors), tuple(factors))
    numbers_made = _spaced_numbers(context, name, arguments)
    return KeyValues(tuple(_shaped(context, number) for number in numbers_made))


# --------------------------------------------------------------------------------- random


def _draw_numbers(context: KeyContext, name: str, arguments, samples: int, rng) -> list:
    """``samples`` draws of ``uniform`` / ``log_uniform: [low, high]`` (floats, low < high;
    log_uniform low > 0), ``integers: [low, high]`` (both included) or ``choice: [v, ...]``."""
    if name == 'choice':
        if not isinstance(arguments, list) or not arguments:
            raise _invalid(context, arguments, 'choice: a non-empty list of values')
        return [arguments[int(index)] for index in rng.integers(0, len(arguments), samples)]
    if name == 'integers':
        ends = arguments if isinstance(arguments, list) else None
        if (
            ends is None
            or len(ends) != 2
            or not all(isinstance(end, int) and not isinstance(end, bool) for end in ends)
        ):
            raise _invalid(context, arguments, 'integers: [low, high], two integers')
        if ends[0] > ends[1]:
            raise _invalid(context, arguments, 'integers: [low, high] with low <= high')
        return [int(value) for value in rng.integers(ends[0], ends[1] + 1, samples)]
    low, high = _finite_numbers(context, arguments, 2, f'{name}: [low, high], two numbers')
    if not low < high:
        raise _invalid(context, arguments, f'{name}: [low, high] with low < high')
    if name == 'uniform':
        return [float(value) for value in rng.uniform(low, high, samples)]
    if low <= 0.0:
        raise _invalid(context, arguments, 'log_uniform: [low, high] with 0 < low < high')
    return [float(value) for value in np.exp(rng.uniform(math.log(low), math.log(high), samples))]


def random_values(context: KeyContext, form, samples: int, rng: np.random.Generator) -> KeyValues:
    """``samples`` values of one random key, drawn from ``rng``.

    Forms: ``{uniform: [low, high]}``, ``{log_uniform: [low, high]}`` (uniform in log),
    ``{integers: [low, high]}`` (both included), ``{choice: [v1, v2, ...]}`` (equally likely)
    and ``{scale: FORM}`` (the base value times factors drawn by FORM, one of the others).
    """
    if not isinstance(form, Mapping):
        raise _invalid(context, form, 'a mapping: one of ' + ', '.join(RANDOM_FORMS))
    name, arguments = _single_form(context, form, RANDOM_FORMS)
    if name == 'scale':
        if not isinstance(arguments, Mapping):
            raise _invalid(context, arguments, 'scale: uniform, log_uniform or choice')
        inner, inner_arguments = _single_form(
            context, arguments, ('uniform', 'log_uniform', 'choice')
        )
        factors = _draw_numbers(context, inner, inner_arguments, samples, rng)
        _finite_numbers(context, factors, samples, 'scale factors that are numbers')
        factors = [float(factor) for factor in factors]
        return KeyValues(tuple(_scaled(context, f) for f in factors), tuple(factors))
    drawn = _draw_numbers(context, name, arguments, samples, rng)
    if name == 'choice':
        return KeyValues(tuple(drawn))
    return KeyValues(tuple(_shaped(context, number) for number in drawn))
