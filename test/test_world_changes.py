"""What the nodes do with a world that changes mid-run, without ROS (interface/changes.py), and
the recording's side of it (recording/changes.py, the reader, the sensor of an event)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rcac_friction_ros.core import events
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.events import ScenarioEvent
from rcac_friction_ros.core.spec import ConfigError
from rcac_friction_ros.interface.changes import (
    LIVE,
    NEVER,
    SCHEDULED,
    AppliedChange,
    ChangeSchedule,
    events_from_changes,
    parse_change,
)
from rcac_friction_ros.recording import load_run, write_result_to_mcap
from rcac_friction_ros.recording.changes import with_applied_events
from rcac_friction_ros.recording.metadata import RecordingError
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

HEAVIER = ScenarioEvent(
    300,
    (('plant.masses_kg', (1.5,)), ('friction.mass_1.coulomb_force_n', 2.0)),
    'heavier',
)
NOISY = ScenarioEvent(
    300, (('plant.measurement_noise_m', 1e-3), ('command.offset_m', 0.5)), 'noisy'
)
FREEZE = ScenarioEvent(500, ((events.ADAPTATION, False),), 'freeze')


def _scenario(*scheduled: ScenarioEvent):
    base = load_scenario(resolve_scenario('example_5_1')).with_duration(1.0)
    return dataclasses.replace(base, events=scheduled)


def _run(schedule: ChangeSchedule, samples: range) -> list[AppliedChange]:
    """What a node applies over ``samples``: due() whenever k reaches next_sample."""
    applied = []
    for k in samples:
        if k >= schedule.next_sample:
            applied += schedule.due(k)
    return applied


def test_each_node_applies_its_own_changes_of_an_event_at_its_sample():
    scenario = _scenario(HEAVIER, NOISY, FREEZE)
    plant = ChangeSchedule(scenario, events.PLANT, 'plant_simulator')
    command = ChangeSchedule(scenario, events.COMMAND, 'command_generator')
    controller = ChangeSchedule(scenario, events.CONTROLLER, 'rcac_controller')
    assert (plant.next_sample, command.next_sample, controller.next_sample) == (300, 300, 500)
    applied = [_run(schedule, range(1000)) for schedule in (plant, command, controller)]
    assert [[(c.sample, c.name, c.source) for c in one] for one in applied] == [
        [(300, 'heavier', SCHEDULED), (300, 'noisy', SCHEDULED)],
        [(300, 'noisy', SCHEDULED)],
        [(500, 'freeze', SCHEDULED)],
    ]
    assert applied[1][0].changes == (('command.offset_m', 0.5),)
    assert plant.world.plant == events.world_at(scenario, 999).plant  # its own part
    assert plant.world.plant.sensor.noise_m == 1e-3 and not controller.world.adaptation
    assert plant.next_sample == command.next_sample == controller.next_sample == NEVER
    # what the nodes publish rebuilds the scenario's events (the recording reader's)
    published = [parse_change(change.to_json()) for one in applied for change in one]
    assert events_from_changes(published) == scenario.events


def test_a_live_change_is_checked_queued_for_the_next_sample_and_applied_once():
    scenario = _scenario(HEAVIER)
    plant = ChangeSchedule(scenario, events.PLANT, 'plant_simulator')
    typed = plant.propose([('friction.mass_1.coulomb_force_n', 3)])  # an integer: 3.0
    assert typed == (('friction.mass_1.coulomb_force_n', 3.0),)
    assert plant.next_sample == 1  # due at whatever sample comes next, 1 at the earliest
    assert plant.due(0) == []  # sample 0 is the scenario's
    (change,) = plant.due(120)
    assert (change.sample, change.name, change.source, change.refused) == (
        120,
        'live_120',
        LIVE,
        '',
    )
    assert plant.world.plant.friction[0].coulomb_force_n == 3.0
    assert plant.next_sample == 300  # the scheduled one is still to come
    (later,) = _run(plant, range(121, 1000))
    assert later.name == 'heavier' and plant.world.plant.friction[0].coulomb_force_n == 2.0


@pytest.mark.parametrize(
    ('owner', 'changes', 'message'),
    [
        (events.PLANT, [('plant.masses_kg', [-1.0])], 'plant.masses_kg = (-1.0,) is invalid'),
        (events.PLANT, [('plant.masses_kg', [1.0, 2.0])], 'the number of masses cannot change'),
        (events.PLANT, [('plant.sample_period_s', 0.002)], 'it cannot change mid-run'),
        (events.PLANT, [('command.offset_m', 1.0)], 'command_generator applies it'),
        (events.PLANT, [('friction.mass_1.stribeck_velocity_mps', 1.0)], 'a setting of its'),
        (events.COMMAND, [('command.amplitudes_m', [1.0, 2.0])], 'one per amplitude'),
        (events.CONTROLLER, [(events.RESET, False)], 'true (a reset'),
    ],
)
def test_a_refused_live_change_names_the_key_and_changes_nothing(owner, changes, message):
    schedule = ChangeSchedule(_scenario(), owner, 'node')
    world = schedule.world
    with pytest.raises(ConfigError, match=message.replace('(', r'\(').replace(')', r'\)')):
        schedule.propose(changes)
    assert schedule.next_sample == NEVER and schedule.due(5) == [] and schedule.world == world


def test_a_pid_does_not_adapt_but_resets():
    scenario = load_scenario(resolve_scenario('example_5_1_pid'))
    controller = ChangeSchedule(scenario, events.CONTROLLER, 'rcac_controller')
    assert not controller.adapts
    with pytest.raises(ConfigError, match='does not adapt'):
        controller.propose([(events.ADAPTATION, False)])
    assert controller.propose([(events.RESET, True)]) == ((events.RESET, True),)


def test_changes_merge_by_sample_and_name_and_leave_refused_and_repeated_ones_out():
    changes = [
        AppliedChange('rcac_controller', 40, 'live_40', LIVE, ((events.RESET, True),)),
        AppliedChange('plant_simulator', 40, 'live_40', LIVE, (('plant.masses_kg', (2.0,)),)),
        AppliedChange('plant_simulator', 40, 'live_40', LIVE, (('plant.masses_kg', (2.0,)),)),
        AppliedChange('plant_simulator', 40, 'hit', SCHEDULED, (('plant.masses_kg', (3.0,)),)),
        AppliedChange('plant_simulator', 7, 'live_7', LIVE, (('plant.masses_kg', (-1.0,)),), 'no'),
    ]
    assert events_from_changes(changes) == (
        ScenarioEvent(40, (('plant.masses_kg', (3.0,)),), 'hit'),  # scheduled first
        ScenarioEvent(40, ((events.RESET, True), ('plant.masses_kg', (2.0,))), 'live_40'),
    )


def test_a_change_round_trips_through_its_json_and_garbage_is_no_change():
    change = AppliedChange('n', 3, 'live_3', LIVE, (('plant.masses_kg', (2.0,)),), 'why')
    assert json.loads(change.to_json())['changes'] == {'plant.masses_kg': [2.0]}
    assert parse_change(change.to_json()) == change
    for text in ('', '[]', '{"node": "n"}', '{"node": 1, "sample": 3}', 'x' * 10):
        assert parse_change(text) is None
    bad = json.loads(change.to_json()) | {'source': 'elsewhere'}
    assert parse_change(json.dumps(bad)) is None


def test_recorded_changes_no_scenario_would_accept_are_a_recording_error():
    change = AppliedChange('n', 3, 'live_3', LIVE, (('plant.masses_kg', (-2.0,)),))
    with pytest.raises(RecordingError, match=r'/rcac/changes: .*plant\.masses_kg'):
        with_applied_events(_scenario(), [change], 'bag')


def test_the_measured_positions_follow_the_sensor_of_an_event():
    scenario = _scenario(NOISY)
    result = simulate(scenario)
    measured = result.measured_positions_m
    assert np.array_equal(measured[:300], result.positions_m[:300])  # ideal before
    assert not np.array_equal(measured[300:], result.positions_m[300:])
    segments = events.plant_segments(scenario, 1000)
    assert [(first, stop) for first, stop, _ in segments] == [(0, 300), (300, 1000)]
    assert events.plant_segments(scenario, 300)[-1][:2] == (0, 300)  # a shorter run


def test_an_offline_recording_keeps_its_scenario_events_and_reads_back_the_true_positions(
    tmp_path,
):
    # no /rcac/changes in the bag: the scenario's events stand; the sensor of an event makes
    # the reader take the true positions from the ground truth, not the measurement
    result = simulate(_scenario(NOISY, FREEZE))
    write_result_to_mcap(result, tmp_path / 'bag')
    loaded = load_run(tmp_path / 'bag')
    assert loaded.changes is None
    assert loaded.result.scenario.events == result.scenario.events
    assert np.array_equal(loaded.result.positions_m, result.positions_m)
    assert np.array_equal(loaded.result.control_n, result.control_n)
