"""The changes of the world a recorded run applied (/rcac/changes, interface/changes.py).

A recording with the topic holds what the plant, command and controller nodes applied, each
at its sample (scheduled events and live parameter changes alike): the run's events are those
(:func:`~rcac_friction_ros.interface.changes.events_from_changes`), not the scenario file's,
so an analysis or an offline re-run of the recording applies what the run applied. A
recording without the topic (an offline run written as a recording, or one from before it)
keeps the scenario's own events.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from ..core.config import Scenario
from ..core.spec import ConfigError
from ..interface.changes import AppliedChange, events_from_changes, parse_change
from .fault_events import read_string
from .metadata import RecordingError


def read_changes(messages: Sequence[bytes]) -> tuple[tuple[AppliedChange, ...], int]:
    """(the changes in the CDR messages of /rcac/changes, in file order; how many were not
    one)."""
    changes = []
    for data in messages:
        text = read_string(data)
        change = None if text is None else parse_change(text)
        if change is not None:
            changes.append(change)
    return tuple(changes), len(messages) - len(changes)


def with_applied_events(
    scenario: Scenario, changes: Sequence[AppliedChange], source: str
) -> Scenario:
    """``scenario`` with the events ``changes`` applied (refused ones left out).

    Raises
    ------
    RecordingError
        When they do not make events of the scenario (a change no node would have applied).
    """
    try:
        return dataclasses.replace(scenario, events=events_from_changes(changes))
    except ConfigError as error:
        raise RecordingError(f'{source}: /rcac/changes: {error}') from error


__all__ = ['read_changes', 'with_applied_events']
