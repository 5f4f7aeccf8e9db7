"""Fault events: what a node tells the rest of the run when something goes wrong.

Each event is one std_msgs/String on ``/rcac/events`` (interface/topics.py) holding one JSON
object: ``node`` (who saw it), ``fault`` (one of :data:`FAULTS`), ``sample`` (the node's
current sample k, or -1), ``count`` (how many of this fault the node has seen so far) and
``detail`` (one line for a person). Events are rare (rate-limited by the nodes), recorded
with the run, and reported by ``rcac-analyze``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

MAX_DETAIL_CHARS = 500

# a message dropped before use (docs/ros_interface.md, fault table), by reason
MALFORMED = 'malformed'  # not decodable (truncated, wrong encapsulation)
NON_FINITE = 'non_finite'  # NaN or infinity in a value
WRONG_LENGTH = 'wrong_length'  # not one position per mass
OFF_GRID = 'off_grid'  # stamp not on the k h grid
OUT_OF_WINDOW = 'out_of_window'  # stamp ahead of the plant, far behind it, or beyond the run
DUPLICATE = 'duplicate'  # a second message for a sample already taken
OUT_OF_RANGE = 'out_of_range'  # |value| beyond the configured bound
DROP_REASONS = (
    MALFORMED,
    NON_FINITE,
    WRONG_LENGTH,
    OFF_GRID,
    OUT_OF_WINDOW,
    DUPLICATE,
    OUT_OF_RANGE,
)

# faults of the run
PEER_SILENT = 'peer_silent'  # a peer the node needs sent nothing within its timeout
PEER_RESUMED = 'peer_resumed'  # it is back
OVERLOAD = 'overload'  # realtime budget of deadline misses / late forces exceeded
DIVERGED = 'diverged'  # |u| or |q| beyond its bound
FAULT_FORCE = 'fault_force'  # the plant applies fault_force_n
# misuse of the settings, seen in the controller's force (core/misuse.py, whose codes these
# are: the interface stays free of the core's imports, test_misuse.py checks they agree)
STARTUP_SPIKE = 'startup_spike'  # peak |u| > 100 x RMS u of the run so far
SATURATED = 'saturated'  # |u| at the force limit in more than half of the last window
MISUSE = (STARTUP_SPIKE, SATURATED)
FORCE_LIMIT_GREW = 'force_limit_grew'  # RCAC's growing force bound rose (the output was stuck)
CHANGE_REFUSED = 'change_refused'  # a live change of the world refused (interface/changes.py)
FAULTS = (
    *DROP_REASONS,
    PEER_SILENT,
    PEER_RESUMED,
    OVERLOAD,
    DIVERGED,
    FAULT_FORCE,
    *MISUSE,
    FORCE_LIMIT_GREW,
    CHANGE_REFUSED,
)


@dataclass(frozen=True)
class Event:
    node: str
    fault: str
    sample: int = -1
    count: int = 1
    detail: str = ''

    def to_json(self) -> str:
        values = asdict(self)
        values['detail'] = values['detail'][:MAX_DETAIL_CHARS]
        return json.dumps(values, sort_keys=True)


def json_object(text: str) -> dict | None:
    """The JSON object ``text`` holds, or None (not JSON, too deep, or not an object)."""
    try:
        values = json.loads(text)
    except (ValueError, RecursionError):
        return None
    return values if isinstance(values, dict) else None


def parse_event(text: str) -> Event | None:
    """The event in ``text``, or None when it is not one (a foreign or garbled message)."""
    values = json_object(text)
    if values is None:
        return None
    node, fault = values.get('node'), values.get('fault')
    sample, count = values.get('sample', -1), values.get('count', 1)
    detail = values.get('detail', '')
    if not (isinstance(node, str) and isinstance(fault, str) and isinstance(detail, str)):
        return None
    if not all(isinstance(v, int) and not isinstance(v, bool) for v in (sample, count)):
        return None
    return Event(node, fault, sample, count, detail[:MAX_DETAIL_CHARS])
