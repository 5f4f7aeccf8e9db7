"""Screen the recorded messages of one topic: decode what decodes, set the rest aside by reason.

A recording may hold messages the run should not have had: a truncated payload, positions of
the wrong number of masses, NaN, a stamp off the k h grid or outside the run's samples, a
second message for a sample. The reader drops them, counts them per reason (the names of
:data:`~rcac_friction_ros.interface.events.DROP_REASONS`) and analyses the rest, so one bad
message costs one sample, not the bag. Reasons are checked in the order malformed,
wrong_length, non_finite, off_grid, out_of_window, duplicate; a message counts for the first.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..core.loop import NS_PER_S
from ..interface.cdr import CLOCK_MSGTYPE, CdrError, MessageLayout, walk
from ..interface.events import (
    DUPLICATE,
    MALFORMED,
    NON_FINITE,
    OFF_GRID,
    OUT_OF_WINDOW,
    WRONG_LENGTH,
)


@dataclass
class Screened:
    """The messages of one topic that passed, and what was dropped.

    Attributes
    ----------
    samples : k of each message taken (distinct, 0 <= k < n_samples), in file order.
    columns : field name -> values of the messages taken, one row each (as ``samples``).
    dropped : reason -> messages dropped for it.
    messages : messages screened.
    """

    samples: np.ndarray
    columns: dict[str, np.ndarray]
    dropped: Counter = field(default_factory=Counter)
    messages: int = 0


def _matches(layout: MessageLayout, counts: Mapping[str, int | None]) -> bool:
    """Whether every wanted field is there with the wanted element count (None: a scalar)."""
    for name, count in counts.items():
        found = layout.fields.get(name)
        if found is None or found.count != count:
            return False
    return True


def _field_values(block: np.ndarray, layout: MessageLayout, name: str) -> np.ndarray:
    """The values of field ``name`` in the rows of ``block`` (messages of ``layout``)."""
    found = layout.fields[name]
    count = 1 if found.count is None else found.count
    size = int(found.kind[1]) * count
    raw = block[:, found.offset : found.offset + size].copy()
    values = raw.view(layout.order + found.kind).astype(found.kind)
    return values[:, 0] if found.count is None else values


def decode_valid(
    msgtype: str, messages: Sequence[bytes], counts: Mapping[str, int | None]
) -> tuple[np.ndarray, dict[str, np.ndarray], Counter]:
    """The fields ``counts`` names of every message that is CDR of ``msgtype`` with those
    element counts.

    As :func:`~rcac_friction_ros.interface.cdr.decode_columns`: the first message of each byte
    length that walks gives the layout of all messages of that length with the same byte order,
    lengths and counts, which are sliced at once; any other message is walked on its own.

    Returns
    -------
    (rows, columns, dropped): indices of the decoded messages (ascending), field -> values for
    them, and the number of malformed and wrong_length messages.
    """
    dropped: Counter = Counter()
    parts: list[tuple[np.ndarray, dict[str, np.ndarray]]] = []
    by_length: dict[int, list[int]] = {}
    for index, data in enumerate(messages):
        by_length.setdefault(len(data), []).append(index)

    def take(rows: np.ndarray, block: np.ndarray, layout: MessageLayout) -> None:
        if _matches(layout, counts):
            parts.append((rows, {name: _field_values(block, layout, name) for name in counts}))
        else:
            dropped[WRONG_LENGTH] += rows.size

    for length, indices in by_length.items():
        layout = None
        for position, index in enumerate(indices):
            try:
                layout = walk(msgtype, messages[index])
            except CdrError:
                dropped[MALFORMED] += 1
                continue
            indices = indices[position:]
            break
        if layout is None:
            continue
        rows = np.asarray(indices, dtype=np.intp)
        block = np.frombuffer(b''.join(messages[i] for i in indices), np.uint8)
        block = block.reshape(rows.size, length)
        same = np.all(block[:, :2] == block[0, :2], axis=1)
        for offset, value in layout.counts:
            same &= block[:, offset : offset + 4].copy().view(layout.order + 'u4')[:, 0] == value
        take(rows[same], block[same], layout)
        for index in rows[~same]:
            try:
                own = walk(msgtype, messages[index])
            except CdrError:
                dropped[MALFORMED] += 1
                continue
            single = np.frombuffer(messages[index], np.uint8).reshape(1, length)
            take(np.asarray([index], dtype=np.intp), single, own)

    if not parts:
        empty = {name: np.zeros((0,) if c is None else (0, c)) for name, c in counts.items()}
        return np.zeros(0, dtype=np.intp), empty, dropped
    rows = np.concatenate([part_rows for part_rows, _ in parts])
    order = np.argsort(rows, kind='stable')
    columns = {
        name: np.concatenate([values[name] for _, values in parts])[order] for name in counts
    }
    return rows[order], columns, dropped


def _keep(
    keep: np.ndarray, reason: str, dropped: Counter, rows: np.ndarray, columns: dict
) -> tuple[np.ndarray, dict]:
    dropped[reason] += int(np.count_nonzero(~keep))
    return rows[keep], {name: values[keep] for name, values in columns.items()}


def _finite_rows(columns: Mapping[str, np.ndarray], fields: Sequence[str], n: int) -> np.ndarray:
    finite = np.ones(n, dtype=bool)
    for name in fields:
        values = columns[name]
        finite &= np.isfinite(values).reshape(n, -1).all(axis=1)
    return finite


def _first_per_sample(
    k: np.ndarray, dropped: Counter, rows: np.ndarray, columns: dict
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Keep the first message (in file order) of each k; the others are duplicates."""
    first = np.zeros(k.size, dtype=bool)
    first[np.unique(k, return_index=True)[1]] = True
    rows, columns = _keep(first, DUPLICATE, dropped, rows, columns)
    return k[first], rows, columns


def screen_stamped(
    msgtype: str,
    messages: Sequence[bytes],
    counts: Mapping[str, int | None],
    sample_period_ns: int,
    n_samples: int,
) -> Screened:
    """Messages that start with a Header (or, rosgraph_msgs/Clock, a Time): their sample k from
    the stamp, the fields ``counts`` names (float fields must be finite)."""
    prefix = 'clock' if msgtype == CLOCK_MSGTYPE else 'stamp'
    wanted = {f'{prefix}_sec': None, f'{prefix}_nanosec': None, **counts}
    rows, columns, dropped = decode_valid(msgtype, messages, wanted)
    floats = [name for name in counts if counts[name] is not None]
    rows, columns = _keep(
        _finite_rows(columns, floats, rows.size), NON_FINITE, dropped, rows, columns
    )
    stamps = columns[f'{prefix}_sec'].astype(np.int64) * NS_PER_S
    stamps += columns[f'{prefix}_nanosec'].astype(np.int64)
    k = (stamps + sample_period_ns // 2) // sample_period_ns
    on_grid = k * sample_period_ns == stamps
    rows, columns = _keep(on_grid, OFF_GRID, dropped, rows, columns)
    k = k[on_grid]
    inside = (k >= 0) & (k < n_samples)
    rows, columns = _keep(inside, OUT_OF_WINDOW, dropped, rows, columns)
    k, rows, columns = _first_per_sample(k[inside], dropped, rows, columns)
    return Screened(k, {name: columns[name] for name in counts}, dropped, len(messages))


def screen_indexed(msgtype: str, messages: Sequence[bytes], size: int, n_samples: int) -> Screened:
    """std_msgs/Float64MultiArray messages data = [k, values...] of ``size`` doubles: k must be
    an integer sample of the run. ``columns['data']`` holds whole rows."""
    rows, columns, dropped = decode_valid(msgtype, messages, {'data': size})
    data = columns['data']
    finite = np.isfinite(data).all(axis=1)
    rows, columns = _keep(finite, NON_FINITE, dropped, rows, {'data': data})
    data = columns['data']
    k_float = data[:, 0]
    integral = np.floor(k_float) == k_float
    rows, columns = _keep(integral, OFF_GRID, dropped, rows, columns)
    k_float = k_float[integral]
    inside = (k_float >= 0) & (k_float < n_samples)
    rows, columns = _keep(inside, OUT_OF_WINDOW, dropped, rows, columns)
    k = k_float[inside].astype(np.int64)
    k, rows, columns = _first_per_sample(k, dropped, rows, columns)
    return Screened(k, columns, dropped, len(messages))


__all__ = ['Screened', 'decode_valid', 'screen_indexed', 'screen_stamped']
