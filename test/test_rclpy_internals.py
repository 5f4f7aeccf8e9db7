"""What the nodes rely on in rclpy beyond its documented use: these fail when rclpy changes it.

- ``sim_clock.own_sim_clock`` / ``drop_time_source_clock`` (public API: ``Node.subscriptions``,
  ``Subscription.callback``, ``destroy_subscription``): under ``use_sim_time`` rclpy's
  TimeSource subscribes the node to /clock; afterwards the node has no /clock subscription, a
  /clock published by others no longer moves its clock, and ``get_clock()`` follows the setter.
- ``parameters._parameter_overrides`` (the private ``Node._parameter_overrides``, the one private
  attribute the package reads): the values of ``-p`` and ``--params-file``.
- ``inboxes.take_raw`` (``Subscription.handle.take_message``, no public take outside an
  executor): the next message's bytes and info, None when there is none.

Each test runs on a context and ROS domain of its own (no subprocess; waits are polls with
deadlines).
"""

from __future__ import annotations

import time

import rclpy
import rclpy.context
import rclpy.time
from conftest import allocate_domain_id
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from rcac_friction_ros.interface import topics as run_topics
from rcac_friction_ros.nodes import inboxes, parameters, sim_clock, spinning

DISCOVERY_S = 10.0  # two nodes of one process match in well under a second here


def _context(*args: str) -> rclpy.context.Context:
    context = rclpy.context.Context()
    rclpy.init(
        args=['test', *args],
        context=context,
        domain_id=allocate_domain_id(),
        signal_handler_options=SignalHandlerOptions.NO,
    )
    return context


def _clock_subscriptions(node: Node) -> list:
    return [sub for sub in node.subscriptions if sub.topic_name == run_topics.CLOCK]


def _now_ns(node: Node) -> int:
    return node.get_clock().now().nanoseconds


def _spin_until(executor, condition, timeout_s: float, what: str) -> None:
    deadline = spinning.Deadline(timeout_s)
    while not condition():
        assert not deadline.expired(), f'timed out after {timeout_s:g} s waiting for {what}'
        executor.spin_once(timeout_sec=0.01)


def test_own_sim_clock_drops_rclpys_clock_subscription_and_the_clock_follows_the_setter():
    context = _context()
    sim = Node(
        'sim_time_node',
        context=context,
        parameter_overrides=[Parameter('use_sim_time', Parameter.Type.BOOL, True)],
    )
    peer = Node('clock_publisher', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sim)
    try:
        assert len(_clock_subscriptions(sim)) == 1  # rclpy's TimeSource, under use_sim_time
        publisher = peer.create_publisher(Clock, run_topics.CLOCK, QoSProfile(depth=10))

        def publish(sec: int) -> None:
            message = Clock()
            message.clock.sec = sec
            publisher.publish(message)

        # control: while rclpy's subscription is there, a /clock moves the node's clock
        def moved_to_3_s() -> bool:
            publish(3)
            return _now_ns(sim) == 3_000_000_000

        _spin_until(executor, moved_to_3_s, DISCOVERY_S, "rclpy's /clock subscription")

        set_sim_time = sim_clock.own_sim_clock(sim)

        assert set_sim_time is not None
        assert _clock_subscriptions(sim) == []
        set_sim_time(12, 345)
        assert _now_ns(sim) == 12_000_000_345
        assert sim.get_clock().ros_time_is_active
        deadline = spinning.Deadline(0.5)  # /clock of 5 s for half a second: nobody takes it
        while not deadline.expired():
            publish(5)
            executor.spin_once(timeout_sec=0.01)
        assert _now_ns(sim) == 12_000_000_345
        assert publisher.get_subscription_count() == 0
    finally:
        executor.shutdown()
        sim.destroy_node()
        peer.destroy_node()
        rclpy.shutdown(context=context)


def test_own_sim_clock_without_sim_time_changes_nothing():
    context = _context()
    node = Node('wall_time_node', context=context)
    try:
        subscriptions = list(node.subscriptions)
        assert sim_clock.own_sim_clock(node) is None
        assert list(node.subscriptions) == subscriptions
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_parameter_overrides_are_the_values_of_p_and_the_params_file(tmp_path):
    params_file = tmp_path / 'params.yaml'
    params_file.write_text(
        'overrides_probe:\n'
        '  ros__parameters:\n'
        '    plant.masses_kg: [1.0, 2.0]\n'
        '    controler.alpha: 3.0\n'
        '/**:\n'
        '  ros__parameters:\n'
        '    shared_name: everyone\n',
        encoding='utf-8',
    )
    context = _context(
        '--ros-args', '--params-file', str(params_file), '-p', 'duration_s:=2.5', '-p', 'k:=7'
    )
    node = Node('overrides_probe', context=context)
    try:
        given = {
            name: parameter.value
            for name, parameter in parameters._parameter_overrides(node).items()
        }
        assert given['duration_s'] == 2.5
        assert given['k'] == 7
        assert list(given['plant.masses_kg']) == [1.0, 2.0]
        assert given['controler.alpha'] == 3.0  # misspelt keys are there, to be named
        assert given['shared_name'] == 'everyone'
        assert all(
            isinstance(parameter, Parameter)
            for parameter in parameters._parameter_overrides(node).values()
        )
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def test_take_raw_takes_the_next_message_and_none_when_there_is_none():
    context = _context()
    node = Node('inbox_owner', context=context)
    peer = Node('inbox_publisher', context=context)
    try:
        inbox = inboxes.RawInbox(node, String, '/inbox_probe', QoSProfile(depth=10))
        publisher = peer.create_publisher(String, '/inbox_probe', QoSProfile(depth=10))
        deadline = spinning.Deadline(DISCOVERY_S)
        while publisher.get_subscription_count() < 1:
            assert not deadline.expired(), 'the inbox subscription never matched'
            time.sleep(0.01)  # polling the match with a deadline
        assert inboxes.take_raw(inbox.subscription) is None
        publisher.publish(String(data='hello'))
        deadline = spinning.Deadline(DISCOVERY_S)
        while (taken := inboxes.take_raw(inbox.subscription)) is None:
            assert not deadline.expired(), 'the message never arrived'
            time.sleep(0.001)  # polling the reader history with a deadline
        data, info = taken
        assert isinstance(data, bytes) and b'hello' in data
        assert info['publication_sequence_number'] >= 1 and info['received_timestamp'] > 0
        assert inboxes.take_raw(inbox.subscription) is None
    finally:
        node.destroy_node()
        peer.destroy_node()
        rclpy.shutdown(context=context)
