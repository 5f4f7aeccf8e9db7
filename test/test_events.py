"""scenario.events: changes at exact samples offline, refused keys and values, files."""

import dataclasses

import numpy as np
import pytest

from rcac_friction_ros.core import events
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.commands import command_sample
from rcac_friction_ros.core.engine import build_controller, simulate, simulate_metrics
from rcac_friction_ros.core.events import ScenarioEvent, World
from rcac_friction_ros.core.plant import Plant
from rcac_friction_ros.core.spec import ConfigError
from rcac_friction_ros.scenarios import ScenarioError, load_scenario, resolve_scenario
from rcac_friction_ros.scenarios.loader import (
    parameters_from_yaml,
    scenario_from_parameters,
    scenario_to_parameters,
    scenario_yaml,
)

pytestmark = pytest.mark.numerical

K_E = 300  # the event sample of these tests (0.3 s at h = 1 ms)


def _with_events(name: str, *changes_at: tuple[int, tuple], duration_s: float = 0.8):
    scenario = load_scenario(resolve_scenario(name)).with_duration(duration_s)
    made = tuple(
        ScenarioEvent(k, tuple(changes), f'e{i}') for i, (k, changes) in enumerate(changes_at)
    )
    return dataclasses.replace(scenario, events=made)


def _stepwise_with_events(scenario):
    """An independent loop: sample by sample through Plant.step and the controller's step;
    at an event a NEW Plant is built for the changed config and given the old one's state,
    friction states and forces, the command is rebuilt, the controller reset / frozen by its
    own methods (not core.events' appliers)."""
    plant = Plant(scenario.plant)
    controller = build_controller(scenario)
    command = scenario.command
    h = scenario.plant.sample_period_s
    n = scenario.n_samples
    world = events.world_of(scenario)
    by_sample = {event.sample: event for event in scenario.events}
    control = 0.0
    controls, positions, commands = np.zeros(n), np.zeros((n, plant.config.n_masses)), np.zeros(n)
    for k in range(n):
        if k in by_sample:
            world = world.changed(by_sample[k].changes)
            fresh = Plant(world.plant)
            for name in ('state', 'friction_states', 'friction_forces_n'):
                getattr(fresh, name)[:] = getattr(plant, name)
            plant, command = fresh, world.command
            for key, value in by_sample[k].changes:
                if key == events.RESET:
                    controller.reset()
                elif key == events.ADAPTATION:
                    controller.set_adaptation(value)
        commands[k] = command_sample(command.coefficients(), k, h)
        measured = plant.measured_positions_m(k)
        control = controller.step(commands[k] - measured[-1], commands[k])
        controls[k], positions[k] = control, plant.positions_m
        plant.step(control)
    return commands, controls, positions


CHANGES = {
    'friction': (('friction.mass_1.coulomb_force_n', 3.0),),
    'mass': (('plant.masses_kg', (2.0,)),),
    'spring_damping': (
        ('plant.spring_stiffness_n_per_m', 4.0),
        ('plant.damping_n_s_per_m', 0.5),
    ),
    'command': (('command.amplitudes_m', (2.0,)), ('command.frequencies_rad_s', (3.0,))),
    'noise': (('plant.measurement_noise_m', 1e-3), ('plant.quantization_m', 1e-4)),
    'reset': ((events.RESET, True),),
    'freeze': ((events.ADAPTATION, False),),
}


@pytest.mark.parametrize('what', list(CHANGES))
def test_an_event_applies_at_its_sample_as_an_independent_loop_does_to_the_last_bit(what):
    scenario = _with_events('example_5_1', (K_E, CHANGES[what]))
    result = simulate(scenario)
    commands, controls, positions = _stepwise_with_events(scenario)
    np.testing.assert_array_equal(result.command_m, commands)
    np.testing.assert_array_equal(result.control_n, controls)
    np.testing.assert_array_equal(result.positions_m, positions)
    # nothing changes before the event's sample, something from it on
    plain = simulate(dataclasses.replace(scenario, events=()))
    np.testing.assert_array_equal(result.positions_m[: K_E + 1], plain.positions_m[: K_E + 1])
    np.testing.assert_array_equal(result.control_n[:K_E], plain.control_n[:K_E])
    changed = not np.array_equal(result.control_n[K_E:], plain.control_n[K_E:])
    assert changed or not np.array_equal(result.positions_m[K_E:], plain.positions_m[K_E:])


def test_the_plant_changes_with_the_step_from_the_event_sample_and_the_command_at_it():
    scenario = _with_events('example_5_1', (K_E, CHANGES['friction'] + CHANGES['command']))
    result, plain = simulate(scenario), simulate(dataclasses.replace(scenario, events=()))
    h = scenario.plant.sample_period_s
    new = events.world_at(scenario, K_E).command
    assert result.command_m[K_E - 1] == plain.command_m[K_E - 1]
    assert (
        result.command_m[K_E]
        == command_sample(new.coefficients(), K_E, h)
        != (plain.command_m[K_E])
    )
    # y(k_e) is the old plant's step over [k_e - 1, k_e]; the step over [k_e, k_e + 1] is new
    assert result.friction_n[K_E, 0] == plain.friction_n[K_E, 0]
    assert result.friction_n[K_E + 1, 0] != plain.friction_n[K_E + 1, 0]


def test_a_frozen_controller_keeps_theta_and_a_reset_restarts_it():
    scenario = _with_events('example_5_1', (K_E, CHANGES['freeze']), (500, CHANGES['reset']))
    result = simulate(scenario)
    every = int(round(scenario.theta_record_period_s / scenario.plant.sample_period_s))
    frozen = result.theta[K_E // every : 500 // every]
    assert np.all(frozen == frozen[0]) and np.any(frozen[0] != 0.0)
    assert not np.array_equal(result.theta[K_E // every - 1], frozen[0])  # adapting before
    # the reset at 500: theta restarts from theta_0 = 0 (one update later it is tiny)
    restarted = result.theta[500 // every]
    assert np.max(np.abs(restarted)) < 1e-3 * np.max(np.abs(frozen[0]))


def test_the_metrics_only_run_equals_the_full_run_with_events():
    scenario = _with_events('example_6_2', (K_E, (('plant.masses_kg', (1.0, 2.0)),)))
    full, folded = simulate(scenario), simulate_metrics(scenario)
    assert analyse(full) == analyse(folded)


def test_the_measured_positions_follow_the_sensor_each_event_sets():
    scenario = _with_events('example_5_1', (K_E, CHANGES['noise']))
    result = simulate(scenario)
    measured = result.measured_positions_m
    np.testing.assert_array_equal(measured[:K_E], result.positions_m[:K_E])  # ideal before
    after = measured[K_E:, 0] - result.positions_m[K_E:, 0]
    assert 0.5e-3 < np.std(after) < 2e-3  # sigma 1e-3 m from the event on


def test_an_event_at_or_after_the_end_of_a_shortened_run_never_applies():
    scenario = _with_events('example_5_1', (800, CHANGES['friction']), duration_s=0.8)
    assert scenario.events[0].sample == scenario.n_samples
    plain = simulate(dataclasses.replace(scenario, events=()))
    np.testing.assert_array_equal(simulate(scenario).positions_m, plain.positions_m)


def test_events_apply_in_sample_order_each_checked_against_the_world_before_it():
    two_tones = (
        ('command.amplitudes_m', (1.0, 2.0)),
        ('command.frequencies_rad_s', (1.0, 2.0)),
        ('command.phases_rad', (0.0, 0.0)),
    )
    scenario = _with_events(
        'example_5_1', (500, (('command.amplitudes_m', (3.0, 4.0)),)), (K_E, two_tones)
    )
    assert [event.sample for event in scenario.events] == [K_E, 500]
    assert events.world_at(scenario, 499).command.amplitudes_m == (1.0, 2.0)
    assert events.world_at(scenario, 500).command.amplitudes_m == (3.0, 4.0)
    assert events.scenario_at(scenario, 0) is scenario
    with pytest.raises(ConfigError, match=r'scenario\.events\.e0\.command\.frequencies_rad_s'):
        _with_events('example_5_1', (K_E, (('command.amplitudes_m', (3.0, 4.0)),)))


# ------------------------------------------------------------------------------ files

FILE = """
/**:
  ros__parameters:
    scenario:
      name: changes
      duration_s: 2.0
      events:
{events}
    plant:
      masses_kg: [1.0]
    friction:
      mass_1:
        model: dahl
    command:
      amplitudes_m: [1.0]
      frequencies_rad_s: [3.0]
"""


def _load(events_yaml: str, controller: str = ''):
    import yaml

    text = FILE.format(events=events_yaml) + controller
    return scenario_from_parameters(parameters_from_yaml(yaml.safe_load(text), 'f.yaml'), 'f.yaml')


def test_a_file_s_events_load_and_are_written_back_to_the_same_scenario():
    scenario = _load(
        """        friction_x3:
          at_s: 1.0
          friction:
            mass_1:
              coulomb_force_n: 3.0
        freeze:
          at_sample: 1500
          controller.adaptation: false"""
    )
    assert scenario.events == (
        ScenarioEvent(1000, (('friction.mass_1.coulomb_force_n', 3.0),), 'friction_x3'),
        ScenarioEvent(1500, ((events.ADAPTATION, False),), 'freeze'),
    )
    again = scenario_from_parameters(scenario_to_parameters(scenario), 'again')
    assert again == scenario
    assert 'friction_x3:\n          at_sample: 1000' in scenario_yaml(scenario)


def test_a_run_without_events_writes_no_events_section():
    scenario = load_scenario(resolve_scenario('example_5_1'))
    assert scenario.events == ()
    assert not any(key.startswith('scenario.events') for key in scenario_to_parameters(scenario))


ALLOWED = 'allowed plant.masses_kg, plant.spring_stiffness_n_per_m'

REFUSED = [
    ('plant.sample_period_s: 0.002', 'a.plant.sample_period_s cannot change mid-run: ' + ALLOWED),
    ('friction.mass_1.model: lugre', 'a.friction.mass_1.model cannot change mid-run'),
    ('controller.alpha: 0.2', 'a.controller.alpha cannot change mid-run'),
    ('loop.actuation_delay_samples: 1', 'a.loop.actuation_delay_samples cannot change mid-run'),
    ('plant.masses_kg: [-1.0]', 'a.plant.masses_kg = (-1.0,) is invalid: allowed'),
    ('plant.masses_kg: [1.0, 2.0]', 'the number of masses cannot change mid-run'),
    ('plant.damping_n_s_per_m: "3"', 'write the number without quotes'),
    ('friction.mass_1.bristle_stiffness_n_per_m: 2.0', "a setting of its model 'dahl'"),
    ('friction.mass_2.coulomb_force_n: 2.0', 'is not a setting of friction.mass_1..1'),
    ('command.frequencies_rad_s: [0.0]', 'each > 0'),
    ('command.amplitudes_m: [1.0, 2.0]', 'frequencies_rad_s is invalid, 1 values'),
    ('controller.reset: false', 'allowed true (a reset; false changes nothing)'),
]


@pytest.mark.parametrize(('line', 'message'), REFUSED, ids=[r[0].split(':')[0] for r in REFUSED])
def test_a_key_that_cannot_change_or_a_bad_value_is_refused_at_load_in_one_line(line, message):
    with pytest.raises(ScenarioError) as refused:
        _load(f'        a:\n          at_s: 1.0\n          {line}')
    text = str(refused.value)
    assert '\n' not in text and text.startswith('f.yaml: scenario.events.a')
    assert message in text


@pytest.mark.parametrize(
    ('block', 'message'),
    [
        ('a:\n          plant.damping_n_s_per_m: 3.0', '0 times given'),
        (
            'a:\n          at_s: 1.0\n          at_sample: 5\n'
            '          plant.damping_n_s_per_m: 3.0',
            '2 times given',
        ),
        (
            'a:\n          at_s: 0.0001\n          plant.damping_n_s_per_m: 3.0',
            'at least sample 1',
        ),
        ('a:\n          at_sample: 0\n          plant.damping_n_s_per_m: 3.0', 'integer >= 1'),
        ('a:\n          at_s: 1.0', 'at least one change'),
    ],
    ids=['no_time', 'two_times', 'before_sample_1', 'sample_0', 'no_change'],
)
def test_an_event_needs_one_time_from_sample_1_and_a_change(block, message):
    with pytest.raises(ScenarioError, match=message):
        _load('        ' + block)


def test_a_pid_controller_may_be_reset_but_has_no_adaptation_to_switch():
    pid = '    controller:\n      type: pid\n'
    scenario = _load('        r:\n          at_s: 1.0\n          controller.reset: true', pid)
    assert scenario.events[0].changes == ((events.RESET, True),)
    with pytest.raises(ScenarioError, match='a pid controller does not adapt'):
        _load('        f:\n          at_s: 1.0\n          controller.adaptation: false', pid)


def test_a_world_refuses_an_invalid_change_and_stays_as_it_was():
    world = events.world_of(load_scenario(resolve_scenario('example_5_1')))
    with pytest.raises(ConfigError, match='plant.masses_kg'):
        world.changed((('plant.masses_kg', (0.0,)),))
    assert world.plant.masses_kg == (1.0,)  # frozen: nothing half-applied
    assert isinstance(world.changed(()), World)
