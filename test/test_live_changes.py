"""Live changes of the world in a realtime run (nodes/live_changes.py, ``rcac-set``): a mass
set on the plant mid-run is applied at a sample, recorded on /rcac/changes and re-run offline
from the recording; a refused value is refused with its reason and a fault event, and the run
goes on. The value parsing of ``rcac-set`` is tested without ROS."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from ros_harness import Experiment, assert_nothing_left

from rcac_friction_ros.cli.analyze import main as analyze_main
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.events import ScenarioEvent
from rcac_friction_ros.interface import exit_codes
from rcac_friction_ros.interface.parameter_values import (
    ParameterValueError,
    parse_pairs,
    typed_for,
)
from rcac_friction_ros.nodes import set_client
from rcac_friction_ros.recording import load_run
from rcac_friction_ros.scenarios import dump_scenario, load_scenario, resolve_scenario

HEAVIER = (('plant.masses_kg', (3.0,)),)
REALTIME_RTOL = 0.05  # 10 times the worst difference measured on a run that kept its timing
CLEAN_FRACTION = 0.1  # a realtime run with at most this fraction of its forces missing
NEGATIVE_MASS = 'plant.masses_kg = (-1.0,) is invalid: allowed 1..100 values, each > 0 (finite)'


def test_values_are_read_as_a_params_file_writes_them():
    assert parse_pairs(['a.b', '3', 'c', '[1, 2.5]', 'd', 'true', 'e', 'harmonic']) == [
        ('a.b', 3),
        ('c', [1, 2.5]),
        ('d', True),
        ('e', 'harmonic'),
    ]
    assert typed_for(3, 'double') == 3.0 and isinstance(typed_for(3, 'double'), float)
    assert typed_for([1, 2.5], 'double_array') == [1.0, 2.5]
    assert typed_for(3, 'integer') == 3 and typed_for(True, 'double') is True
    for words in (['a'], ['a', '1', 'a', '2'], ['a', '{b: 1}'], ['a', '[[1]]']):
        with pytest.raises(ParameterValueError):
            parse_pairs(words)


def test_rcac_set_says_what_is_wrong_with_its_arguments_and_loads_no_ros(tmp_path):
    probe = (
        'import sys; from rcac_friction_ros.nodes.set_client import main\n'
        'status = main(["plant_simulator", "plant.masses_kg"])\n'
        'print(status, sorted(m for m in sys.modules if m.split(".")[0] == "rclpy"))'
    )
    done = subprocess.run(
        [sys.executable, '-c', probe], capture_output=True, text=True, check=False, timeout=60
    )
    assert done.stdout.split() == [str(exit_codes.USAGE), '[]'], done.stderr
    assert 'rcac-set: error: allowed KEY VALUE' in done.stderr


def test_rcac_set_names_the_missing_service_and_the_domain(monkeypatch, capsys):
    monkeypatch.setenv('ROS_DOMAIN_ID', '101')  # no node of any test: nothing answers
    status = set_client.main(['no_such_node', 'plant.masses_kg', '[2.0]', '--timeout', '0.5'])
    assert status == exit_codes.FAILURE
    assert capsys.readouterr().err.startswith(
        'rcac-set: no service /no_such_node/get_parameter_types within 0.5 s on ROS_DOMAIN_ID=101'
    )


def _fast_example(tmp_path) -> str:
    """Example 5.1 with r = 1 sin(pi t): a 2 s period, so that an 8 s run has whole periods
    after a change made about 3 s in (the per-segment metrics' window)."""
    scenario = load_scenario(resolve_scenario('example_5_1'))
    command = dataclasses.replace(
        scenario.command, amplitudes_m=(1.0,), frequencies_rad_s=(math.pi,)
    )
    path = tmp_path / 'fast_example.yaml'
    dump_scenario(dataclasses.replace(scenario, command=command, name='fast_example'), path)
    return str(path)


def test_a_mass_set_live_mid_run_is_recorded_at_its_sample_and_replayed_offline(tmp_path):
    # what is checked is the change, not the timing: the overload budget, the silence and the
    # divergence bounds are off, as in test_experiment.py's realtime recording test
    run = Experiment(
        tmp_path,
        '--mode',
        'realtime',
        '--duration',
        '8',
        *('--node-param', 'plant', 'overload_budget:=1.0'),
        *('--node-param', 'plant', 'max_force_n:=1e300'),
        *('--node-param', 'plant', 'max_position_m:=1e300'),
        *('--node-param', 'plant', 'realtime_force_timeout_s:=30.0'),
        *('--node-param', 'plant', 'progress_period_s:=0.2'),
        scenario=_fast_example(tmp_path),
    )
    run.wait_for_progress(at_least_samples=1)  # under way: force(0) is in, the clock runs
    environment = {'ROS_DOMAIN_ID': str(run.domain_id)}
    with pytest.MonkeyPatch.context() as patch:
        for name, value in environment.items():
            patch.setenv(name, value)
        accepted = set_client.set_parameters('plant_simulator', [('plant.masses_kg', [3])], 30.0)
    assert accepted == exit_codes.OK, run.output()
    refused = subprocess.run(  # the console script's path, a value the plant refuses
        [sys.executable, '-m', 'rcac_friction_ros.nodes.set_client', '--domain']
        + [str(run.domain_id), 'plant_simulator', 'plant.masses_kg', '[-1.0]', '--timeout', '30'],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert refused.returncode == exit_codes.FAILURE, refused.stderr + run.output()
    assert refused.stdout.strip() == f'plant_simulator: refused: {NEGATIVE_MASS}'
    assert run.wait() == 0, run.output()  # the run went on to its end

    loaded = load_run(run.recording)
    assert loaded.complete, loaded.problems()
    assert loaded.result.times_s.size == 8000
    applied, refusal = loaded.changes
    assert (applied.node, applied.source, applied.changes) == ('plant_simulator', 'live', HEAVIER)
    assert 1 <= applied.sample < 8000 and not applied.refused
    assert refusal.refused == NEGATIVE_MASS and refusal.sample >= applied.sample
    assert loaded.events.counts['change_refused'] == {'plant_simulator': 1}
    k = applied.sample
    scenario = loaded.result.scenario
    assert scenario.events == (ScenarioEvent(k, HEAVIER, f'live_{k}'),)
    log = run.plant_log.read_text(encoding='utf-8')
    assert f'change applied: live_{k} (live) at sample {k}: plant.masses_kg = (3.0,)' in log

    # --compare-offline re-runs the recorded events: equal to the bit up to the first force
    # the realtime plant missed (from there the runs part: docs/ros_interface.md, timing)
    report = tmp_path / 'report.json'
    assert analyze_main([str(run.recording), '--compare-offline', '--json', str(report)]) == 0
    comparison = json.loads(report.read_text())['compare_offline']
    timing = comparison['timing']
    faults = [s for s in (timing['first_missing_sample'], timing['first_late_sample']) if s >= 0]
    first_fault = min(faults, default=None)
    first_difference = comparison['first_difference_sample']
    print(f'\nlive change at sample {k}; timing {timing}; first difference {first_difference}')
    if first_fault is None:
        assert first_difference == -1  # nothing late or missing: bit-identical
    else:
        assert first_difference == -1 or first_difference > first_fault
    if first_fault is None or first_fault > k + 1:  # the change's own step is in the exact part
        recorded = loaded.result
        without = simulate(dataclasses.replace(scenario, events=()), duration_s=8.0)
        same = recorded.positions_m[: k + 2] == without.positions_m[: k + 2]
        assert same[: k + 1].all() and not same[k + 1].all()  # the step over [k, k + 1]
        with_event = simulate(scenario, duration_s=8.0)
        assert np.array_equal(recorded.positions_m[: k + 2], with_event.positions_m[: k + 2])
    # the metrics of the offline re-run with the recorded events are the realtime run's within
    # the realtime tolerance, REALTIME_RTOL, where the run kept its timing (at most
    # CLEAN_FRACTION of its forces missing; measured: 1.4 % missing, 4.8e-3 relative; beside
    # a busy loop 6.8 %, 1.5e-4); an overloaded run is compared above up to its first timing
    # fault only (beside two busy loops: 37 % missing, RMS z / A 0.17 against 0.0041 offline)
    realtime, offline = analyse(loaded.result), analyse(simulate(scenario, duration_s=8.0))
    got, want = (m['segments'][1]['rms_z_over_amplitude'] for m in (realtime, offline))
    faulty = timing['missing_forces']  # a late force is missing at its step too
    print(f'RMS z / A after the change: realtime {got:.6g}, offline {want:.6g}')
    if faulty <= CLEAN_FRACTION * loaded.result.times_s.size:
        assert abs(got - want) <= REALTIME_RTOL * want, (got, want, timing)
    assert_nothing_left(run)
