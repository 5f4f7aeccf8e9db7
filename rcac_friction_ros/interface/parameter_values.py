"""The values ``rcac-set`` gives a node's parameters, read as a params file reads them.

Each value is a YAML scalar or flow list (``3.0``, ``3``, ``true``, ``[1.5, 2.0]``,
``harmonic``), as it would be written in a scenario file; an integer for a parameter whose
type is double (or an integer list for a double array) is sent as a double, as the loader
reads a file (ROS 2 itself refuses an integer for a double). ROS-free: the client is
nodes/set_client.py.
"""

from __future__ import annotations

from collections.abc import Sequence

import yaml

DOUBLE, DOUBLE_ARRAY = 'double', 'double_array'


class ParameterValueError(ValueError):
    """A key or value rcac-set cannot send (one line)."""


def parse_value(text: str):
    """``text`` as a YAML scalar or a flat list of scalars."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ParameterValueError(
            f'{text!r} is not a YAML scalar or list: {error.problem}'
        ) from None
    scalars = (bool, int, float, str)
    if isinstance(value, list) and all(isinstance(item, scalars) for item in value):
        return value
    if not isinstance(value, scalars):
        raise ParameterValueError(f'{text!r} is not a scalar or a flat list of scalars')
    return value


def parse_pairs(words: Sequence[str]) -> list[tuple[str, object]]:
    """KEY VALUE [KEY VALUE ...] as (key, value) pairs, each key once."""
    if not words or len(words) % 2:
        raise ParameterValueError('allowed KEY VALUE [KEY VALUE ...] (a value for each key)')
    keys = list(words[0::2])
    twice = sorted({key for key in keys if keys.count(key) > 1})
    if twice:
        raise ParameterValueError(f'keys given twice: {", ".join(twice)}')
    return [(key, parse_value(text)) for key, text in zip(keys, words[1::2], strict=True)]


def typed_for(value, type_name: str | None):
    """``value`` for a parameter of ROS type ``type_name`` (``double``, ``double_array``,
    ...; None: unknown, as given): integers become doubles where a double belongs."""
    is_int = isinstance(value, int) and not isinstance(value, bool)
    if type_name == DOUBLE and is_int:
        return float(value)
    if type_name == DOUBLE_ARRAY and isinstance(value, list):
        return [
            float(item) if isinstance(item, int) and not isinstance(item, bool) else item
            for item in value
        ]
    return value
