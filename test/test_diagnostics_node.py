"""/diagnostics from the plant and controller nodes, and in the recording.

One lockstep run of 3 s (example_5_1) with the real recorder; the in-test node collects
/diagnostics. Every node on a domain of its own, synchronised by waiting on conditions with
deadlines while spinning the in-test node (test/ros_harness.py), never by sleeping.
"""

from __future__ import annotations

import signal

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.serialization import deserialize_message
from ros_harness import START_TIMEOUT_S

from rcac_friction_ros.interface.topics import DIAGNOSTICS, message_definition
from rcac_friction_ros.recording import load_run
from rcac_friction_ros.recording.reader import read_raw
from rcac_friction_ros.scenarios import resolve_scenario

PLANT = 'rcac_friction_ros: /plant_simulator'
CONTROLLER = 'rcac_friction_ros: /rcac_controller'
COMMON_KEYS = {
    'samples',
    'process_cpu_ms_per_sample',
    'thread_cpu_ms_per_sample',
    'process_cpu_percent',
}
PLANT_KEYS = COMMON_KEYS | {'samples_per_s', 'dropped_forces_total'}  # lockstep: no periods
CONTROLLER_KEYS = COMMON_KEYS | {
    'answers_per_s',
    'update_mean_ms',
    'update_p50_ms',
    'update_p99_ms',
    'update_max_ms',
    'dropped_inputs',
    'dropped_inputs_total',
    'numerical_errors_total',
    'force_limit_now_n',
    'saturated_fraction',
    'peak_to_rms_u',
    'saturated',
    'misuse_events_total',
}


def _statuses(raw: list[bytes]) -> dict[str, list[DiagnosticStatus]]:
    by_name: dict[str, list[DiagnosticStatus]] = {}
    for data in raw:
        for status in deserialize_message(data, DiagnosticArray).status:
            by_name.setdefault(status.name, []).append(status)
    return by_name


def test_plant_and_controller_report_ok_health_and_the_recording_keeps_it(ros, tmp_path):
    launcher, graph = ros
    path = resolve_scenario('example_5_1')
    received = graph.collect(DIAGNOSTICS)
    bag = tmp_path / 'recording'
    # every 0.2 s: a lockstep run of 3 s takes about 1-2 s of wall time here
    shared = ('duration_s:=3.0', 'use_sim_time:=true', 'mode:=lockstep')
    often = 'diagnostics_period_s:=0.2'
    recorder = launcher.start('recorder_node', path, f'output:={bag}', 'use_sim_time:=true')
    launcher.start('command_node', path, *shared)
    launcher.start('controller_node', path, *shared, often)
    plant = launcher.start('plant_node', path, *shared, often)
    graph.spin_until(lambda: plant.poll() is not None, START_TIMEOUT_S + 30.0, 'the plant')
    assert plant.returncode == 0, launcher.output(plant)

    def answered_all() -> bool:  # the controller's status once it has answered sample n - 1
        return any(
            dict((kv.key, kv.value) for kv in status.values).get('samples') == '3000'
            for status in _statuses(received).get(CONTROLLER, [])
        )

    graph.spin_until(answered_all, 10.0, lambda: f'the controller: {_statuses(received)}')
    statuses = _statuses(received)
    assert set(statuses) == {PLANT, CONTROLLER}, statuses
    for name, keys in ((PLANT, PLANT_KEYS), (CONTROLLER, CONTROLLER_KEYS)):
        for status in statuses[name]:
            values = {kv.key: kv.value for kv in status.values}
            assert set(values) == keys, (name, sorted(values))
            assert status.level == DiagnosticStatus.OK, (name, status.message)
            assert status.hardware_id == 'example_5_1'
    for name in (PLANT, CONTROLLER):  # pytest -s: what a mid-run status says
        status = statuses[name][len(statuses[name]) // 2]
        print(
            f'\n{name}: {status.message}; '
            + ', '.join(f'{kv.key} {kv.value}' for kv in status.values)
        )
    last_plant = {kv.key: kv.value for kv in statuses[PLANT][-1].values}
    assert statuses[PLANT][-1].message.startswith('run complete'), statuses[PLANT][-1]
    assert last_plant['samples'] == '3000'
    last = statuses[CONTROLLER][-1]
    values = {kv.key: kv.value for kv in last.values}
    assert last.message == 'run complete: 3000 measurements answered'
    during = [{kv.key: kv.value for kv in status.values} for status in statuses[CONTROLLER]]
    assert any(float(status['update_p99_ms']) > 0.0 for status in during), during  # mid-run
    assert values['force_limit_now_n'] != 'nan' and values['saturated'] == 'false'
    assert values['dropped_inputs_total'] == '0' and values['numerical_errors_total'] == '0'
    # the header stamp is the node clock: sim time k h in lockstep, within the run
    stamps = [deserialize_message(data, DiagnosticArray).header.stamp for data in received]
    assert all(stamp.sec + stamp.nanosec * 1e-9 <= 3.0 for stamp in stamps), stamps

    # the recording: /diagnostics with its schema (nested types too), nothing missing
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(timeout=30.0) == 0, launcher.output(recorder)
    log = launcher.output(recorder)
    assert '0 missing, 0 duplicate samples' in log, log
    raw = read_raw(bag, topics={DIAGNOSTICS})
    topic = raw.topics[DIAGNOSTICS]
    assert topic.msgtype == 'diagnostic_msgs/msg/DiagnosticArray' and topic.data
    names = set(_statuses(topic.data))
    assert names == {PLANT, CONTROLLER}
    schema = message_definition('diagnostic_msgs/msg/DiagnosticArray')
    assert 'MSG: diagnostic_msgs/DiagnosticStatus' in schema
    assert 'MSG: diagnostic_msgs/KeyValue' in schema
    loaded = load_run(bag)  # what rcac-analyze reads: the run, /diagnostics aside
    assert loaded.result.times_s.size == 3000
    assert not any(item.missing for item in loaded.integrity.values())
