"""Message paths of a Foxglove layout (docs/foxglove_layout.json) against a recording.

A message path names a topic and a number in its messages: ``/plant/measurement.position[0]``
(Foxglove's message path syntax; this module takes the subset the layout uses and refuses the
rest). :func:`layout_plots` lists the Plot panels of a layout and their paths in the order of
the layout's panel tree; :func:`check_path` checks a path against the ROS 2 Jazzy definition
of its topic's type (every name a field, an index only on an array or sequence, a number at the
end); :func:`path_series` evaluates paths on every message of a recording: (log time, value)
per message, as Foxglove's Plot panel draws them with ``timestampMethod: receiveTime``.
test/test_foxglove_layout.py and scripts/render_layout_preview.py use them.

The subset: a topic name (``/name/name``), then ``.field`` names and ``[i]`` indices
(``i >= 0``), then at most one modifier ``.@abs``, ``.@log10`` or ``.@negative``. Not taken:
filters ``{...}``, slices ``[a:b]``, negative indices, variables ``$x``, quoted topic names,
other modifiers.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..interface.topics import typestore
from .reader import read_raw

PLOT_PANEL = 'Plot'
PANEL_TITLE_KEY = 'foxglovePanelTitle'


def _log10(value: float) -> float:
    """log10 as JavaScript's Math.log10, which Foxglove applies: -inf at 0, NaN below."""
    if value > 0.0:
        return math.log10(value)
    return -math.inf if value == 0.0 else math.nan


MODIFIERS = {'abs': abs, 'log10': _log10, 'negative': lambda value: -value}
"""Modifiers taken (Foxglove math modifiers): name -> the function of the value."""
NUMERIC_TYPES = frozenset(
    ('bool', 'byte', 'char', 'float32', 'float64')
    + tuple(f'{sign}int{bits}' for sign in ('', 'u') for bits in (8, 16, 32, 64))
)
_TOPIC = re.compile(r'(/[A-Za-z0-9_]+)+')
_ELEMENT = re.compile(r'\.([A-Za-z][A-Za-z0-9_]*)|\[(\d+)\]')
_MODIFIER = re.compile(r'\.@([A-Za-z0-9_]+)$')


class MessagePathError(ValueError):
    """A message path outside the subset, or one that does not name a number of its type."""


@dataclass(frozen=True)
class MessagePath:
    """``/topic.field[i].sub.@modifier`` parsed: ``parts`` are field names (str) and indices
    (int) in order, ``modifier`` '' or a key of :data:`MODIFIERS`."""

    text: str
    topic: str
    parts: tuple[str | int, ...]
    modifier: str = ''


def parse_message_path(text: str) -> MessagePath:
    """The topic, fields, indices and modifier of ``text``.

    Raises
    ------
    MessagePathError
        If ``text`` is not in the subset of the module docstring.
    """
    body, modifier = text, ''
    match = _MODIFIER.search(text)
    if match:
        body, modifier = text[: match.start()], match.group(1)
        if modifier not in MODIFIERS:
            raise MessagePathError(
                f'{text!r}: modifier @{modifier} is not taken: allowed '
                + ', '.join(f'@{name}' for name in MODIFIERS)
            )
    topic_match = _TOPIC.match(body)
    if topic_match is None:
        raise MessagePathError(f'{text!r}: no topic name: allowed /topic.field[i]...')
    topic, rest = topic_match.group(0), body[topic_match.end() :]
    parts: list[str | int] = []
    position = 0
    while position < len(rest):
        element = _ELEMENT.match(rest, position)
        if element is None:
            raise MessagePathError(
                f'{text!r}: {rest[position:]!r} is not taken: allowed .field and [i] (i >= 0)'
            )
        name, index = element.groups()
        parts.append(name if name is not None else int(index))
        position = element.end()
    if not parts or not isinstance(parts[0], str):
        raise MessagePathError(f'{text!r}: no field after the topic: allowed /topic.field...')
    return MessagePath(text, topic, tuple(parts), modifier)


def check_path(path: MessagePath, msgtype: str) -> str:
    """The type name of the number ``path`` names in a ``msgtype`` message (ROS 2 Jazzy
    definitions): every name a field of the type reached so far, an index right after each
    array or sequence field (and nowhere else), a numeric field at the end.

    Raises
    ------
    MessagePathError
        Naming the path, the part and what the type has there.
    """
    fielddefs = typestore().fielddefs
    if msgtype not in fielddefs:
        raise MessagePathError(f'{path.text!r}: {path.topic} has type {msgtype!r}: unknown')
    current = ('NAME', msgtype)  # (node kind, detail)
    for part in path.parts:
        kind, detail = current
        if isinstance(part, int):
            if kind not in ('ARRAY', 'SEQUENCE'):
                raise MessagePathError(f'{path.text!r}: [{part}] on a field that is not an array')
            (element_kind, element_detail), length = detail
            if kind == 'ARRAY' and part >= length:
                raise MessagePathError(f'{path.text!r}: [{part}] beyond the array of {length}')
            current = (element_kind.name, element_detail)
            continue
        if kind != 'NAME':
            raise MessagePathError(
                f'{path.text!r}: .{part} on a field of type {_type_text(current)}, not a message'
            )
        fields = dict(fielddefs[detail][1])
        if part not in fields:
            raise MessagePathError(
                f'{path.text!r}: {detail} has no field {part!r}: allowed ' + ', '.join(fields)
            )
        field_kind, field_detail = fields[part]
        current = (field_kind.name, field_detail)
    kind, detail = current
    if kind != 'BASE' or detail[0] not in NUMERIC_TYPES:
        raise MessagePathError(f'{path.text!r}: ends at {_type_text(current)}, not a number')
    return detail[0]


def _type_text(node: tuple[str, object]) -> str:
    kind, detail = node
    if kind == 'BASE':
        return detail[0]
    if kind == 'NAME':
        return str(detail)
    return f'{_type_text((detail[0][0].name, detail[0][1]))}[]'


def value_of(message, path: MessagePath) -> float:
    """The number ``path`` names in ``message`` (a rosbags message object), modifier applied.

    Raises
    ------
    MessagePathError
        If an index is beyond the sequence in this message, or the value is not a number.
    """
    value = message
    for part in path.parts:
        if isinstance(part, int):
            if part >= len(value):
                raise MessagePathError(
                    f'{path.text!r}: [{part}] beyond a sequence of {len(value)} in this message'
                )
            value = value[part]
        else:
            value = getattr(value, part)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise MessagePathError(f'{path.text!r}: {value!r} is not a number')
    value = float(value)
    return MODIFIERS[path.modifier](value) if path.modifier else value


# ----------------------------------------------------------------------------------- layouts


@dataclass(frozen=True)
class PlotPanel:
    """One Plot panel: its id, title and (path, label) of each enabled series."""

    panel_id: str
    title: str
    series: tuple[tuple[str, str], ...]


def load_layout(path: str | os.PathLike) -> dict:
    """A Foxglove layout file (JSON)."""
    return json.loads(Path(path).read_text(encoding='utf-8'))


def panel_ids(node) -> list[str]:
    """The panel ids of a layout's panel tree (``layout``: an id, or a split with ``first`` and
    ``second``), first to last."""
    if isinstance(node, str):
        return [node]
    return panel_ids(node['first']) + panel_ids(node['second'])


def layout_plots(layout: dict) -> list[PlotPanel]:
    """The Plot panels of ``layout`` in the order of its panel tree."""
    panels = []
    for panel_id in panel_ids(layout['layout']):
        if panel_id.partition('!')[0] != PLOT_PANEL:
            continue
        config = layout['configById'][panel_id]
        series = tuple(
            (item['value'], item.get('label') or item['value'])
            for item in config['paths']
            if item.get('enabled', True)
        )
        panels.append(PlotPanel(panel_id, config.get(PANEL_TITLE_KEY, panel_id), series))
    return panels


# -------------------------------------------------------------------------------- recordings


def path_series(
    recording: str | os.PathLike, paths: list[str]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each path evaluated on every message of its topic in ``recording``: (log times in ns,
    int64; values, float64), in file order.

    Raises
    ------
    MessagePathError
        If a path is outside the subset, its topic is not recorded or empty, or it does not name
        a number of the topic's type (:func:`check_path`) or in one of its messages.
    RecordingError
        If the recording cannot be read (:func:`~.reader.read_raw`).
    """
    parsed = [parse_message_path(text) for text in paths]
    raw = read_raw(recording, topics={path.topic for path in parsed})
    store = typestore()
    decoded: dict[str, list] = {}  # topic -> its messages, deserialised once
    series = {}
    for path in parsed:
        topic = raw.topics.get(path.topic)
        if topic is None or not topic.data:
            raise MessagePathError(f'{path.text!r}: topic {path.topic} not in {raw.source}')
        check_path(path, topic.msgtype)
        if path.topic not in decoded:
            decoded[path.topic] = [
                store.deserialize_cdr(data, topic.msgtype) for data in topic.data
            ]
        values = np.array([value_of(message, path) for message in decoded[path.topic]])
        series[path.text] = (np.asarray(topic.log_times_ns, dtype=np.int64), values)
    return series


__all__ = [
    'MODIFIERS',
    'MessagePath',
    'MessagePathError',
    'PlotPanel',
    'check_path',
    'layout_plots',
    'load_layout',
    'panel_ids',
    'parse_message_path',
    'path_series',
    'value_of',
]
