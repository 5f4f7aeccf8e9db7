"""A world that changes mid-run, as the nodes apply it (core/events.py) and tell the run.

Each loop node applies the changes it owns (:func:`~rcac_friction_ros.core.events.owner_of`):
the scenario's events (``scheduled``) and the ones set as ROS parameters while it runs
(``live``), each at one of its samples, and publishes every one it applied (or refused) on
``/rcac/changes`` (interface/topics.py): one std_msgs/String holding one JSON object,
:class:`AppliedChange` (``node``, ``sample``, ``name``, ``source``, ``changes`` as {key:
value}, and ``refused``, the reason, for a live change that was not applied).

:class:`ChangeSchedule` is one node's part, ROS-free: the node asks it, at each sample k it is
about to handle, whether something is due (one comparison with :attr:`~ChangeSchedule.
next_sample` per sample), and :func:`events_from_changes` rebuilds the events a run applied
from what its nodes published (the recording reader's).
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from ..core.events import (
    ADAPTATION,
    COMMAND,
    CONTROLLER,
    PLANT,
    RESET,
    ScenarioEvent,
    World,
    owner_of,
    world_of,
)
from ..core.spec import ConfigError
from .events import json_object

SCHEDULED, LIVE = 'scheduled', 'live'
SOURCES = (SCHEDULED, LIVE)
NODE_OF = {PLANT: 'plant_simulator', COMMAND: 'command_generator', CONTROLLER: 'rcac_controller'}
"""The node that applies an owner's changes (nodes/declarations.py names)."""
NEVER = math.inf  # next_sample when nothing is due
FIRST_LIVE_SAMPLE = 1  # a live change accepted before the run holds from sample 1 (0 is the
# scenario's own: an event cannot be at sample 0, core/events.py)


@dataclass(frozen=True)
class AppliedChange:
    """What one node changed (or refused to change) at one of its samples.

    Attributes
    ----------
    node : the node's name.
    sample : the sample k from which the change holds (the plant: y(k) and the step over
        [k, k + 1]; the command: r(k) on; the controller: before u(k)); for a refused change
        the node's current sample (-1 before the first).
    name : the event's (``scenario.events.<name>``), ``live_<k>`` for a live change.
    source : ``scheduled`` or ``live``.
    changes : ((dotted key, value), ...), the values as the settings' specs type them.
    refused : why a live change was not applied ('' when it was).
    """

    node: str
    sample: int
    name: str
    source: str
    changes: tuple[tuple[str, object], ...]
    refused: str = ''

    def to_json(self) -> str:
        values = {  # in this order, the changes in theirs (no sort_keys)
            'node': self.node,
            'sample': int(self.sample),
            'name': self.name,
            'source': self.source,
            'changes': {key: _json_value(value) for key, value in self.changes},
        }
        if self.refused:
            values['refused'] = self.refused
        return json.dumps(values)

    def describe(self) -> str:
        """One line for a log: 'live_120 (live) at sample 120: key = value, ...'."""
        changes = ', '.join(f'{key} = {value!r}' for key, value in self.changes)
        if self.refused:
            return f'refused {self.source} change {changes}: {self.refused}'
        return f'{self.name} ({self.source}) at sample {self.sample}: {changes}'


def _json_value(value):
    return list(value) if isinstance(value, tuple) else value


def _from_json(value):
    return tuple(value) if isinstance(value, list) else value


def parse_change(text: str) -> AppliedChange | None:
    """The change in ``text``, or None when it is not one (a foreign or garbled message)."""
    values = json_object(text)
    if values is None:
        return None
    node, name, source = values.get('node'), values.get('name'), values.get('source')
    sample, changes = values.get('sample'), values.get('changes')
    refused = values.get('refused', '')
    if not all(isinstance(v, str) for v in (node, name, refused)) or source not in SOURCES:
        return None
    if not isinstance(sample, int) or isinstance(sample, bool) or not isinstance(changes, dict):
        return None
    pairs = tuple((str(key), _from_json(value)) for key, value in changes.items())
    return AppliedChange(node, sample, name, source, pairs, refused)


def live_name(sample: int) -> str:
    """The name of the live changes applied at ``sample`` (an event name of the loader)."""
    return f'live_{sample}'


def checked_changes(
    world: World, changes: Sequence[tuple[str, object]], owner: str, adapts: bool
) -> tuple[World, tuple[tuple[str, object], ...]]:
    """(the world after ``changes``, the changes with their values typed by their specs):
    what ``owner``'s node accepts live.

    Raises
    ------
    ConfigError
        Naming the key: one that cannot change mid-run, one another node applies, a value
        that is refused, an adaptation change of a controller that does not adapt.
    """
    for key, _ in changes:
        key_owner = owner_of(key)
        if key_owner != owner:
            raise ConfigError(
                key, reason=f'{NODE_OF[key_owner]} applies it', allowed=f'{owner} keys here'
            )
        if key == ADAPTATION and not adapts:
            raise ConfigError(key, allowed=f'{RESET} (this controller does not adapt)')
    typed = world.typed(changes)
    return world.changed(typed), typed


class ChangeSchedule:
    """One node's changes of the world: the scenario's events it owns and the live changes it
    accepted, each applied at one of its samples.

    The node calls :meth:`due` with the sample k it is about to handle whenever k >=
    :attr:`next_sample` (the sample of the first scheduled change, 1 while a live one waits,
    infinity when nothing is due) and applies what it returns: the scheduled changes of
    samples <= k in the scenario's order, then the live ones (one :class:`AppliedChange` named
    ``live_<k>``). :attr:`world` is the world after everything applied.

    Parameters
    ----------
    scenario : the node's scenario (its events and starting world).
    owner : ``plant``, ``command`` or ``controller`` (core/events.py).
    node : the node's name, in what it publishes.
    """

    def __init__(self, scenario, owner: str, node: str):
        self.owner = owner
        self.node = node
        self.world = world_of(scenario)
        self._adapts = scenario.controller.controller_type == 'rcac'
        self._scheduled = deque(
            (event.sample, event.name or f'event_{index}', event.owned_by(owner))
            for index, event in enumerate(scenario.events, start=1)
            if event.owned_by(owner)
        )
        self._live: list[tuple[str, object]] = []
        self._accepted = self.world  # the world once the accepted live changes apply
        self.next_sample = self._scheduled[0][0] if self._scheduled else NEVER

    @property
    def adapts(self) -> bool:
        """Whether the scenario's controller adapts (RCAC): has ``controller.adaptation``."""
        return self._adapts

    def propose(self, changes: Sequence[tuple[str, object]]) -> tuple[tuple[str, object], ...]:
        """Accept live ``changes`` for the next sample, sample 1 at the earliest (checked
        against the world with the changes accepted before); the typed changes.

        Raises
        ------
        ConfigError
            As :func:`checked_changes`: nothing is queued.
        """
        world, typed = checked_changes(self._accepted, changes, self.owner, self._adapts)
        self._accepted = world
        self._live.extend(typed)
        self.next_sample = FIRST_LIVE_SAMPLE  # scheduled samples are >= 1 too
        return typed

    def due(self, k: int) -> list[AppliedChange]:
        """What applies from sample ``k`` on, in order, :attr:`world` updated. A live change
        that a scheduled one of the same sample made invalid is returned refused."""
        applied = []
        while self._scheduled and self._scheduled[0][0] <= k:
            _, name, changes = self._scheduled.popleft()
            try:  # checked at load, but a live change before it may conflict
                self.world = self.world.changed(changes)
            except ConfigError as error:
                applied.append(AppliedChange(self.node, k, name, SCHEDULED, changes, str(error)))
                continue
            applied.append(AppliedChange(self.node, k, name, SCHEDULED, changes))
        if self._live and k >= FIRST_LIVE_SAMPLE:
            changes, self._live = tuple(self._live), []
            try:
                self.world = self.world.changed(changes)
                refused = ''
            except ConfigError as error:
                refused = str(error)
            applied.append(AppliedChange(self.node, k, live_name(k), LIVE, changes, refused))
        if not self._live:
            self._accepted = self.world
        scheduled = self._scheduled[0][0] if self._scheduled else NEVER
        self.next_sample = min(scheduled, FIRST_LIVE_SAMPLE) if self._live else scheduled
        return applied


def events_from_changes(changes: Iterable[AppliedChange]) -> tuple[ScenarioEvent, ...]:
    """The events a run applied, from its nodes' :class:`AppliedChange` records: those the
    nodes applied at one sample under one name and source merged into one event (each node's
    keys in its order; a record repeated by a node counted once), refused ones left out; in
    sample order, the scheduled before the live ones of a sample."""
    merged: dict[tuple[int, str, str], list[tuple[str, object]]] = {}
    seen = set()
    for change in changes:
        key = (change.sample, change.source, change.name)
        if change.refused or (change.node, *key) in seen:
            continue
        seen.add((change.node, *key))
        merged.setdefault(key, []).extend(change.changes)
    order = sorted(merged, key=lambda key: (key[0], key[1] != SCHEDULED))
    return tuple(
        ScenarioEvent(sample, tuple(merged[(sample, source, name)]), name)
        for sample, source, name in order
    )


__all__ = [
    'LIVE',
    'NEVER',
    'NODE_OF',
    'SCHEDULED',
    'SOURCES',
    'AppliedChange',
    'ChangeSchedule',
    'checked_changes',
    'events_from_changes',
    'live_name',
    'parse_change',
]
