"""The bundled change demonstrations (config/change_*.yaml, docs/changes.md): each loads with
its event, its PID twin has the same plant, command, duration and event, and an event changes
a run from its sample on and not before."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.scenarios import list_examples, load_scenario, resolve_scenario

CONFIG = Path(__file__).resolve().parents[1] / 'config'
DEMOS = ('change_chain', 'change_frequency', 'change_friction_x3', 'change_payload')
"""The demos of docs/changes.md (scripts/change_demos.py DEMOS): RCAC files and their _pid."""
KEYS = {  # demo -> the keys its single event changes
    'change_friction_x3': {
        'friction.mass_1.coulomb_force_n',
        'friction.mass_1.dahl_stiffness_n_per_m',
    },
    'change_payload': {'plant.masses_kg'},
    'change_frequency': {'command.frequencies_rad_s'},
    'change_chain': {'plant.masses_kg'},
}


def test_the_bundled_change_demos_are_these_four_pairs():
    bundled = {name for name in list_examples() if name.startswith('change_')}
    assert bundled == {*DEMOS, *(f'{demo}_pid' for demo in DEMOS)}
    assert set(KEYS) == set(DEMOS)


@pytest.mark.parametrize('demo', DEMOS)
def test_a_demo_and_its_pid_twin_load_with_the_same_event(demo):
    rcac = load_scenario(CONFIG / f'{demo}.yaml')
    pid = load_scenario(CONFIG / f'{demo}_pid.yaml')
    assert rcac.controller.controller_type == 'rcac' and rcac.controller.auto_settings
    assert pid.controller.controller_type == 'pid'
    assert pid.controller.auto_settings == (rcac.plant.n_masses == 1)  # a chain: no PID rule
    (event,) = rcac.events
    assert {key for key, _ in event.changes} == KEYS[demo]
    assert pid.events == rcac.events
    assert (pid.plant, pid.command, pid.duration_s) == (rcac.plant, rcac.command, rcac.duration_s)
    # the event in the middle: at least one command period on each side
    event_s = event.sample * rcac.plant.sample_period_s
    assert rcac.command.period_s() <= event_s <= rcac.duration_s - rcac.command.period_s()


def test_the_frequency_step_keeps_the_command_continuous():
    scenario = load_scenario(resolve_scenario('change_frequency'))
    (event,) = scenario.events
    t_s = event.sample * scenario.plant.sample_period_s
    before = scenario.command
    after = dataclasses.replace(
        before, frequencies_rad_s=dict(event.changes)['command.frequencies_rad_s']
    )
    # both phases are whole turns at the step (4 pi and 12 pi): r = 0 on both sides, up to the
    # rounding of sin at 12 pi (about 12 pi eps = 4e-15, times A = 5 m)
    for command in (before, after):
        assert abs(float(command.evaluate(t_s))) <= 1e-12


@pytest.mark.numerical
def test_the_friction_change_acts_from_its_sample_on_and_not_before():
    # A shortened friction x3 demo, its event moved into the run (sample k_e), against the run
    # without the event. core/events.py: the plant's step over [k_e, k_e + 1] is the first with
    # the new friction parameters, and the force acting over it is the one the old parameters
    # left, F_f(k_e); so F_f first differs at k_e + 1 and the positions at k_e + 2. Every history
    # before the event sample (and these up to where the change can reach) is equal to the bit.
    scenario = load_scenario(resolve_scenario('change_friction_x3')).with_duration(0.4)
    (event,) = scenario.events
    k_e = 250
    changed = dataclasses.replace(scenario, events=(dataclasses.replace(event, sample=k_e),))
    without = dataclasses.replace(scenario, events=())
    with_event, plain = simulate(changed), simulate(without)
    assert with_event.stopped_early == plain.stopped_early == ''
    names = ('positions_m', 'velocities_mps', 'friction_n', 'command_m', 'control_n')
    for name in (*names, 'performance_m'):
        ours, theirs = getattr(with_event, name), getattr(plain, name)
        assert np.array_equal(ours[:k_e], theirs[:k_e]), name
    first_change = {}
    for name in names:
        differs = np.flatnonzero(getattr(with_event, name) != getattr(plain, name))
        first_change[name] = int(differs[0]) if differs.size else None
    assert first_change['friction_n'] == k_e + 1
    assert first_change['positions_m'] == first_change['velocities_mps'] == k_e + 2
    assert first_change['command_m'] is None
    assert first_change['control_n'] is None or first_change['control_n'] >= k_e + 2


@pytest.mark.parametrize('name', [*DEMOS, *(f'{demo}_pid' for demo in DEMOS)])
def test_a_ros_node_reads_the_demo_with_its_event(name):
    # the same files are the nodes' parameter files: rcl's parser gives the event's keys as the
    # loader reads them, and the parameters a node receives load as the same scenario
    from ros_harness import params_file_parameters

    from rcac_friction_ros.scenarios import scenario_from_parameters

    path = CONFIG / f'{name}.yaml'
    received = {key: p.value for key, p in params_file_parameters(path).items()}
    sections = ('scenario', 'plant', 'friction', 'command', 'loop', 'controller')
    received = {  # the scenario's keys (not the node's own), arrays as lists
        key: list(value) if isinstance(value, (list, tuple)) or hasattr(value, 'tolist') else value
        for key, value in received.items()
        if key.partition('.')[0] in sections
    }
    assert any(key.startswith('scenario.events.') for key in received)
    assert scenario_from_parameters(received, source=name) == load_scenario(path)
