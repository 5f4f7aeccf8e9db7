"""The controller node reports misuse (core/misuse.py) as one fault event on /rcac/events.

The node runs as a subprocess on a domain of its own (conftest.allocate_domain_id), driven by
the in-test node: r(k) and measurement(k) in, the forces and the events out. Synchronisation
by waiting on conditions with deadlines, never by sleeping: that no second event follows is
shown by a later drop event from the same publisher (reliable, in order), not by waiting.
"""

from __future__ import annotations

import json

import yaml
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message
from ros_harness import START_TIMEOUT_S
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from rcac_friction_ros.core import loop
from rcac_friction_ros.core.misuse import SATURATED
from rcac_friction_ros.interface import events
from rcac_friction_ros.interface import topics as run_topics
from rcac_friction_ros.nodes import ros_topics, sim_clock
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

LIMIT_N = 0.01
DURATION_S = 0.1  # 100 samples: a step command's window is the last 10 of them


def _saturating_pid(tmp_path):
    """example_5_1_pid with a step command and a 0.01 N limit: r = 1 m, y = 0 asks for kN."""
    document = yaml.safe_load(resolve_scenario('example_5_1_pid').read_text(encoding='utf-8'))
    parameters = document['/**']['ros__parameters']
    parameters['command'] = {'kind': 'step', 'step_height_m': 1.0}
    parameters['controller'].update(saturation_enabled=True, force_limit_n=LIMIT_N)
    path = tmp_path / 'saturating_pid.yaml'
    path.write_text(yaml.safe_dump(document, sort_keys=False), encoding='utf-8')
    return path


def _driven_controller(ros, path):
    """The controller node of ``path`` for DURATION_S, matched to this test's publishers:
    (its process, publish(k, positions) of r(k) = 1 m and the measurement, the forces and the
    events collected)."""
    launcher, graph = ros
    period_ns = loop.sample_period_ns(load_scenario(path).plant.sample_period_s)
    node = graph.node
    reference_pub = node.create_publisher(PointStamped, run_topics.REFERENCE, ros_topics.DATA_QOS)
    measurement_pub = node.create_publisher(
        JointState, run_topics.MEASUREMENT, ros_topics.DATA_QOS
    )
    forces = graph.collect(run_topics.FORCE)
    fault_events = graph.collect(run_topics.EVENTS)
    controller = launcher.start(
        'controller_node',
        path,
        f'duration_s:={DURATION_S}',
        'expected_force_subscribers:=1',
        'expected_adaptation_subscribers:=0',
    )
    graph.spin_until(
        lambda: (
            reference_pub.get_subscription_count() == 1
            and measurement_pub.get_subscription_count() == 1
        ),
        START_TIMEOUT_S,
        'the controller',
    )

    def publish(k: int, positions: list) -> None:
        reference = PointStamped()
        reference.header.stamp = sim_clock.stamp_at(k, period_ns)
        reference.point.x = 1.0
        reference_pub.publish(reference)
        measurement = JointState(name=['mass_1'] * len(positions), position=positions)
        measurement.header.stamp = reference.header.stamp
        measurement_pub.publish(measurement)

    return controller, publish, forces, fault_events


def _forces_at_rest(graph, publish, forces, samples: int) -> list[float]:
    """Samples 0 .. ``samples`` - 1 with y = 0, each answered before the next; the forces (N)."""
    for k in range(samples):
        publish(k, [0.0])
        graph.spin_until(lambda n=k + 1: len(forces) >= n, 10.0, f'the force of sample {k}')
    return [deserialize_message(data, WrenchStamped).wrench.force.x for data in forces]


def test_the_controller_publishes_one_saturated_event_when_the_check_first_trips(ros, tmp_path):
    launcher, graph = ros
    path = _saturating_pid(tmp_path)
    controller, publish, forces, fault_events = _driven_controller(ros, path)
    values = _forces_at_rest(graph, publish, forces, 20)
    assert values == [LIMIT_N] * 20  # at the limit from the first sample
    publish(20, [])  # dropped (wrong_length): an event after any the samples above caused

    def reported() -> list[dict]:
        return [json.loads(deserialize_message(data, String).data) for data in fault_events]

    graph.spin_until(
        lambda: any(event['fault'] == 'wrong_length' for event in reported()),
        10.0,
        'the drop event',
    )
    saturated = [event for event in reported() if event['fault'] == SATURATED]
    # the window (10 samples) is full and all at the limit at sample 9: one event, latched
    assert [(e['node'], e['sample'], e['count']) for e in saturated] == [('rcac_controller', 9, 1)]
    detail = saturated[0]['detail']
    assert detail.startswith(f'saturated: |u| at the force limit {LIMIT_N:g} N in 100.0 % ')
    assert 'the last 10 % of the run' in detail and 'controller.force_limit_n' in detail
    graph.spin_until(
        lambda: 'saturated at sample 9: saturated: ' in launcher.output(controller),
        5.0,
        'the logged event',
    )
    assert controller.poll() is None


def _stuck_rcac(tmp_path):
    """example_5_1 (RCAC) with a step command r = 1 m, a 0.01 N limit that grows by 2 after
    every 10-sample window, up to 0.04 N; the test holds y = 0: the output never follows."""
    document = yaml.safe_load(resolve_scenario('example_5_1').read_text(encoding='utf-8'))
    parameters = document['/**']['ros__parameters']
    parameters['command'] = {'kind': 'step', 'step_height_m': 1.0}
    parameters['controller'].update(
        saturation_enabled=True,
        force_limit_n=LIMIT_N,
        force_limit_growth=2.0,
        force_limit_window_s=0.01,
        force_limit_ceiling_n=4 * LIMIT_N,
    )
    path = tmp_path / 'stuck_rcac.yaml'
    path.write_text(yaml.safe_dump(document, sort_keys=False), encoding='utf-8')
    return path


def test_the_controller_reports_each_growth_of_its_force_limit(ros, tmp_path):
    """Four stuck windows in a row (samples 0-39), then each one: the limit doubles at samples
    39 and 49 and stops at its ceiling; one force_limit_grew event per growth."""
    launcher, graph = ros
    path = _stuck_rcac(tmp_path)
    _, publish, forces, fault_events = _driven_controller(ros, path)
    values = [abs(force_n) for force_n in _forces_at_rest(graph, publish, forces, 70)]
    limits = [LIMIT_N] * 40 + [2 * LIMIT_N] * 10 + [4 * LIMIT_N] * 20  # in force at sample k
    assert all(value <= limit * (1 + 1e-12) for value, limit in zip(values, limits, strict=True))
    assert max(values[50:]) == 4 * LIMIT_N  # it uses the grown limit

    def grew() -> list[dict]:
        decoded = [json.loads(deserialize_message(data, String).data) for data in fault_events]
        return [event for event in decoded if event['fault'] == events.FORCE_LIMIT_GREW]

    graph.spin_until(lambda: len(grew()) >= 2, 10.0, 'two force_limit_grew events')
    assert [(e['sample'], e['count']) for e in grew()] == [(39, 1), (49, 2)]
    assert grew()[1]['detail'].startswith('force limit 0.02 N -> 0.04 N: ')
