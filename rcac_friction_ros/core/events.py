"""A world that changes mid-run: events at exact samples, what may change, how it applies.

An event at sample k_e (t = k_e h) sets dotted scenario keys to new values. From sample k_e on
(the sample semantics of :mod:`.loop`):

- ``command.*``: r(k) for k >= k_e is the new command at t_k = k h (no phase continuity is
  added: give ``command.phases_rad`` for that);
- ``plant.measurement_noise_m``, ``plant.quantization_m``: the sensor of y(k), k >= k_e;
- ``plant.masses_kg`` (as many masses), ``plant.spring_stiffness_n_per_m``,
  ``plant.damping_n_s_per_m``, ``friction.mass_<i>.<setting>`` (a setting of the model the
  mass has, not the model itself): the plant's step over [k_e, k_e + 1] and after. The state
  and each friction model's internal state are kept (a Dahl force or a LuGre bristle
  deflection carries on); the friction force acting at the first sub-step is the one the old
  parameters left at the end of sample k_e - 1;
- ``controller.adaptation`` (true / false: RCAC's theta and P update on or frozen) and
  ``controller.reset`` (true: theta = theta_0, P = P_0, histories cleared; PID: integral and
  filter cleared): before u(k_e) is computed (with a decimation, that of the next update
  instant).

The controller is never told of a plant change: it is built once for the scenario's nominal
model, which is what adaptation is for. A change that would make a config invalid (a negative
mass, a plant whose sampled model is not finite, a command whose tone lists differ in length)
is refused: at load for ``scenario.events``, with the run going on unchanged and a fault
event for a live change (the nodes). Keys not listed here (the sample period, the number of
masses, the friction model, the controller's settings, ...) cannot change mid-run.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from .commands import CommandConfig
from .plant import PlantConfig
from .spec import ConfigError, Spec, field_specs

PLANT, COMMAND, CONTROLLER = 'plant', 'command', 'controller'
"""Who applies a change: the plant (its ``plant.*`` and ``friction.*`` keys), the command, the
controller (the nodes plant_simulator, command_generator, rcac_controller)."""

PLANT_KEYS = (
    'masses_kg',
    'spring_stiffness_n_per_m',
    'damping_n_s_per_m',
    'measurement_noise_m',
    'quantization_m',
)
COMMAND_KEYS = tuple(field_specs(CommandConfig))
ADAPTATION, RESET = 'controller.adaptation', 'controller.reset'
CONTROLLER_SPECS = {
    ADAPTATION: Spec(
        'RCAC: true updates theta and P (Eq. (21)), false freezes them (a fixed-gain '
        'controller from that sample on)',
        type='bool',
    ),
    RESET: Spec(
        'true: the controller restarts (RCAC: theta = theta_0, P = P_0, histories cleared; '
        'PID: integral and filter cleared)',
        type='bool',
        note='only true',
    ),
}
"""The controller's changeable keys: actions, not scenario settings."""

ALLOWED_TEXT = (
    'plant.' + ', plant.'.join(PLANT_KEYS) + ', friction.mass_<i>.<a setting of its model>, '
    'command.' + ', command.'.join(COMMAND_KEYS) + ', ' + ', '.join(CONTROLLER_SPECS)
)
"""Every key an event may set, in one phrase (the error for any other key names them)."""


def owner_of(key: str) -> str:
    """PLANT, COMMAND or CONTROLLER: who applies a change of ``key``.

    Raises
    ------
    ConfigError
        For a key that cannot change mid-run, naming the ones that can.
    """
    section, _, leaf = key.partition('.')
    if section == 'plant' and leaf in PLANT_KEYS:
        return PLANT
    if section == 'friction' and _friction_parts(key) is not None:
        return PLANT
    if section == 'command' and leaf in COMMAND_KEYS:
        return COMMAND
    if key in CONTROLLER_SPECS:
        return CONTROLLER
    raise ConfigError(key, allowed=ALLOWED_TEXT, reason='it cannot change mid-run')


def _friction_parts(key: str) -> tuple[int, str] | None:
    """(0-based mass, setting) of ``friction.mass_<i>.<setting>``, None for another key."""
    parts = key.split('.')
    if len(parts) != 3 or not parts[1].startswith('mass_') or not parts[1][5:].isdigit():
        return None
    if parts[2] == 'model':
        return None
    return int(parts[1][5:]) - 1, parts[2]


@dataclass(frozen=True)
class ScenarioEvent:
    """Changes applied from sample ``sample`` on: ``changes`` is ((dotted key, value), ...)
    in the order given; ``name`` names it in logs, recordings and plots."""

    sample: int
    changes: tuple[tuple[str, object], ...]
    name: str = ''

    def owned_by(self, owner: str) -> tuple[tuple[str, object], ...]:
        """The changes ``owner`` (PLANT, COMMAND, CONTROLLER) applies."""
        return tuple((key, value) for key, value in self.changes if owner_of(key) == owner)

    def describe(self) -> str:
        """One line: 'name at sample k: key = value, ...'."""
        changes = ', '.join(f'{key} = {value!r}' for key, value in self.changes)
        return f'{self.name or "event"} at sample {self.sample}: {changes}'


@dataclass(frozen=True)
class World:
    """What events change, as in effect at one sample: the plant (friction included), the
    command and whether the controller adapts."""

    plant: PlantConfig
    command: CommandConfig
    adaptation: bool = True

    def changed(self, changes: Iterable[tuple[str, object]]) -> World:
        """The world after ``changes``, each checked by its setting's spec (:meth:`typed`)
        and its config.

        Raises
        ------
        ConfigError
            Naming the dotted key: one that cannot change, a value its spec refuses, or a
            config the change makes invalid (the message says why).
        """
        plant, command, adaptation = self.plant, self.command, self.adaptation
        plant_fields: dict[str, object] = {}
        friction = list(plant.friction)
        command_fields: dict[str, object] = {}
        for key, value in self.typed(changes):
            owner = owner_of(key)
            if owner == CONTROLLER:
                if key == RESET and value is not True:
                    raise ConfigError(key, value, 'true (a reset; false changes nothing)')
                adaptation = value if key == ADAPTATION else True  # a reset adapts again
                continue
            if owner == COMMAND:
                command_fields[key.partition('.')[2]] = value
                continue
            parts = _friction_parts(key)
            if parts is None:
                plant_fields[key.partition('.')[2]] = value
                continue
            index, name = parts
            friction[index] = _changed_friction(key, friction[index], name, value)
        if 'masses_kg' in plant_fields:
            _check_mass_count(plant, plant_fields['masses_kg'])
        plant = _replaced('plant', plant, plant_fields, friction=tuple(friction))
        command = _replaced('command', command, command_fields)
        return World(plant, command, adaptation)

    def typed(self, changes: Iterable[tuple[str, object]]) -> tuple[tuple[str, object], ...]:
        """``changes`` with each value checked and converted by the spec of the setting it
        changes in this world (an int for a float becomes a float, a list a tuple).

        Raises
        ------
        ConfigError
            Naming the dotted key: one that cannot change, a friction setting the mass's
            model does not have, a value its spec refuses.
        """
        return tuple((key, self.spec_of(key).check(key, value)) for key, value in changes)

    def spec_of(self, key: str) -> Spec:
        """The spec of the setting a changeable ``key`` sets in this world (a friction key:
        that of the mass's model).

        Raises
        ------
        ConfigError
            For a key that cannot change, or a friction setting of no mass or not of its
            model.
        """
        owner = owner_of(key)
        if owner == CONTROLLER:
            return CONTROLLER_SPECS[key]
        leaf = key.partition('.')[2]
        if owner == COMMAND:
            return field_specs(CommandConfig)[leaf].spec
        parts = _friction_parts(key)
        if parts is None:
            return field_specs(PlantConfig)[leaf].spec
        index, name = parts
        friction = self.plant.friction
        if not 0 <= index < len(friction):
            raise ConfigError(key, allowed=f'friction.mass_1..{len(friction)}')
        specs = field_specs(type(friction[index]))
        if name not in specs:
            allowed = ', '.join(specs) or 'no settings'
            raise ConfigError(
                key, allowed=f'a setting of its model {friction[index].model!r}: {allowed}'
            )
        return specs[name].spec


def _check_mass_count(plant: PlantConfig, masses) -> None:
    if len(masses) != plant.n_masses:
        raise ConfigError(
            'plant.masses_kg',
            list(masses),
            f'{plant.n_masses} value{"s" if plant.n_masses > 1 else ""} (the number of masses '
            'cannot change mid-run)',
        )


def _replaced(prefix: str, config, fields: Mapping[str, object], **more):
    """``config`` with ``fields`` (typed by their specs already) and ``more``; a config error
    prefixed with the section."""
    if not fields and not more:
        return config
    try:
        return dataclasses.replace(config, **fields, **more)
    except ConfigError as error:
        top_level = error.field.partition('.')[0] in ('plant', 'friction', 'command')
        raise (error if top_level else error.prefixed(prefix)) from None


def _changed_friction(key: str, friction, name: str, value):
    """``friction`` with its setting ``name`` = ``value``; its model and the sizes of its
    parameters and state stay (a setting that would resize them cannot change mid-run)."""
    changed = _replaced(key.rpartition('.')[0], friction, {name: value})
    if (
        changed.params().size != friction.params().size
        or changed.state_size() != friction.state_size()
    ):
        raise ConfigError(
            key, value, reason='it resizes the model', allowed='a value of the same size'
        )
    return changed


def world_of(scenario) -> World:
    """The world a scenario starts with."""
    return World(scenario.plant, scenario.command)


def world_at(scenario, sample: int) -> World:
    """The world in effect at ``sample``: the scenario's, with every event up to it applied."""
    world = world_of(scenario)
    for event in scenario.events:
        if event.sample > sample:
            break
        world = world.changed(event.changes)
    return world


def scenario_at(scenario, sample: int):
    """The scenario of the world in effect at ``sample``: ``scenario`` itself without events
    before the first, else its plant and command then, and no events."""
    if not any(event.sample <= sample for event in scenario.events):
        return scenario
    world = world_at(scenario, sample)
    return dataclasses.replace(scenario, plant=world.plant, command=world.command, events=())


def checked_events(scenario, events: Sequence[ScenarioEvent]) -> tuple[ScenarioEvent, ...]:
    """``events`` in sample order (stable), each checked against the world before it.

    Raises
    ------
    ConfigError
        Naming ``scenario.events.<name>.<key>`` (or ``.at_sample``): a sample before 1, a key
        that cannot change, a value that is refused, an adaptation change of a controller
        that does not adapt.
    """
    ordered = tuple(sorted(events, key=lambda event: event.sample))
    world = world_of(scenario)
    adapts = scenario.controller.controller_type == 'rcac'
    for event in ordered:
        prefix = f'scenario.events.{event.name or "event"}'
        if not isinstance(event, ScenarioEvent):
            raise ConfigError('scenario.events', event, 'ScenarioEvent values')
        if not isinstance(event.sample, int) or event.sample < 1:
            raise ConfigError(
                f'{prefix}.at_sample',
                event.sample,
                'integer >= 1 (sample 0 is the scenario itself: set the value in its section)',
            )
        if not event.changes:
            raise ConfigError(prefix, allowed='at least one change: ' + ALLOWED_TEXT)
        for key, _ in event.changes:
            if key == ADAPTATION and not adapts:
                kind = scenario.controller.controller_type
                raise ConfigError(
                    f'{prefix}.{key}', allowed=f'{RESET} (a {kind} controller does not adapt)'
                )
        try:
            world = world.changed(event.changes)
        except ConfigError as error:
            raise error.prefixed(prefix) from None
    return ordered


def apply_to_controller(controller, changes: Iterable[tuple[str, object]]) -> list[str]:
    """Apply the controller's changes (``controller.reset``, ``controller.adaptation``) to a
    built controller (its ``reset`` / ``set_adaptation``); what was done, in words."""
    done = []
    for key, value in changes:
        if key == RESET and value:
            done.append(controller.reset())
        elif key == ADAPTATION:
            done.append(controller.set_adaptation(bool(value)))
    return done


def plant_segments(scenario, n_samples: int) -> list[tuple[int, int, PlantConfig]]:
    """(first, stop, plant config) of the samples first .. stop - 1 of a run of
    ``n_samples`` over which one plant (sensor included) holds: one segment without plant
    events."""
    segments, first, world = [], 0, world_of(scenario)
    for event in scenario.events:  # in sample order
        if not event.owned_by(PLANT) or event.sample >= n_samples:
            continue
        if event.sample > first:
            segments.append((first, event.sample, world.plant))
            first = event.sample
        world = world.changed(event.changes)
    segments.append((first, n_samples, world.plant))
    return segments


def event_samples(events: Sequence[ScenarioEvent], n_samples: int) -> list[int]:
    """The distinct samples 1 .. n_samples - 1 at which ``events`` apply, in order."""
    return sorted({event.sample for event in events if 0 < event.sample < n_samples})
