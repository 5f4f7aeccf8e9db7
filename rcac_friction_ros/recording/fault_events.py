"""The fault events of a recording (/rcac/events, std_msgs/String, one JSON object each).

What the nodes reported during the run (:mod:`rcac_friction_ros.interface.events`), counted per
fault and node, with the first few as recorded. A recording without the topic (older bags)
has no events; a message that is not an event is counted as unreadable.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass, field

from ..interface.events import Event, parse_event

EXAMPLES_SHOWN = 5
_BYTE_ORDER = {b'\x00\x01': '<', b'\x00\x00': '>'}


def read_string(data: bytes) -> str | None:
    """The text of a CDR std_msgs/String (XCDR1, either byte order), or None if it is not."""
    order = _BYTE_ORDER.get(bytes(data[:2]))
    if order is None or len(data) < 8:
        return None
    (length,) = struct.unpack_from(order + 'I', data, 4)
    if length == 0 or 8 + length > len(data) or data[8 + length - 1] != 0:
        return None
    try:
        return bytes(data[8 : 8 + length - 1]).decode('utf-8')
    except UnicodeDecodeError:
        return None


@dataclass(frozen=True)
class EventSummary:
    """The events of a recording.

    Attributes
    ----------
    messages : messages on the events topic.
    unreadable : of those, not an event (not a String, not the JSON of an event).
    counts : fault -> node -> events received.
    reported : fault -> node -> the largest ``count`` an event carried (the node's own total).
    first : the first few events, as JSON lines.
    """

    messages: int = 0
    unreadable: int = 0
    counts: dict[str, dict[str, int]] = field(default_factory=dict)
    reported: dict[str, dict[str, int]] = field(default_factory=dict)
    first: tuple[str, ...] = ()

    @property
    def events(self) -> int:
        return self.messages - self.unreadable

    def describe(self) -> str:
        """One line: ``3 fault events: peer_silent 2 (plant_simulator 2), ...``."""
        if self.messages == 0:
            return 'no fault events'
        parts = []
        for fault, nodes in sorted(self.counts.items()):
            by_node = ', '.join(f'{node} {count}' for node, count in sorted(nodes.items()))
            parts.append(f'{fault} {sum(nodes.values())} ({by_node})')
        text = f'{self.events} fault event(s)' + (': ' + '; '.join(parts) if parts else '')
        return text + (f'; {self.unreadable} unreadable' if self.unreadable else '')

    def as_dict(self) -> dict:
        return {
            'messages': self.messages,
            'events': self.events,
            'unreadable': self.unreadable,
            'counts': self.counts,
            'reported': self.reported,
            'first': list(self.first),
        }


def summarise_events(messages: Sequence[bytes]) -> EventSummary:
    """Count the events in the CDR messages of the events topic (file order)."""
    counts: dict[str, dict[str, int]] = {}
    reported: dict[str, dict[str, int]] = {}
    first: list[str] = []
    unreadable = 0
    for data in messages:
        text = read_string(data)
        event: Event | None = None if text is None else parse_event(text)
        if event is None:
            unreadable += 1
            continue
        by_node = counts.setdefault(event.fault, {})
        by_node[event.node] = by_node.get(event.node, 0) + 1
        totals = reported.setdefault(event.fault, {})
        totals[event.node] = max(totals.get(event.node, 0), event.count)
        if len(first) < EXAMPLES_SHOWN:
            first.append(event.to_json())
    return EventSummary(len(messages), unreadable, counts, reported, tuple(first))


__all__ = ['EventSummary', 'read_string', 'summarise_events']
