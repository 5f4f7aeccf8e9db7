"""Stamps and sim time: builtin_interfaces/Time of sample k, and a node's own sim clock.

Stamps are exact integer nanoseconds ``k * round(h * 1e9)`` (:mod:`rcac_friction_ros.core.loop`),
so offline and recorded times agree.
"""

from __future__ import annotations

from collections.abc import Callable

from builtin_interfaces.msg import Time
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.time import Time as RosTime
from rclpy.time_source import TimeSource

from ..core import loop


def stamp_at(k: int, period_ns: int) -> Time:
    """builtin_interfaces/Time of sample k: exactly k * period_ns nanoseconds."""
    sec, nanosec = loop.split_ns(loop.stamp_ns(k, period_ns))
    return Time(sec=sec, nanosec=nanosec)


def sample_of(stamp: Time, period_ns: int) -> int:
    """The sample index k a stamp k * period_ns stands for (nearest sample)."""
    return loop.sample_of_ns(stamp.sec * loop.NS_PER_S + stamp.nanosec, period_ns)


def own_sim_clock(node: Node) -> Callable[[int, int], None] | None:
    """Under ``use_sim_time``, drop rclpy's /clock subscription; return the clock's setter.

    rclpy's TimeSource gives every node with ``use_sim_time`` a /clock subscription of its own.
    In lockstep that is one more delivery per sample per node, about 100 us of CPU each on a
    2-core VM (test: bench/bench_ros.py), more than the node's own work. A node that knows the
    sim time anyway (the plant publishes it, the command reads /clock itself, the controller
    receives it as the measurement stamp k h) detaches that subscription and calls the returned
    ``set_sim_time(sec, nanosec)`` instead, so ``get_clock()`` still follows sim time.

    Returns None, and changes nothing, when ``use_sim_time`` is off. Public rclpy API only
    (:func:`drop_time_source_clock`); when rclpy's subscription is not found (rclpy changed),
    a warning says so and the node keeps it (test/test_rclpy_internals.py fails then).
    """
    if not node.get_parameter('use_sim_time').value:
        return None
    if not drop_time_source_clock(node):
        node.get_logger().warning(
            "use_sim_time: rclpy's own /clock subscription not found (rclpy changed?): kept, "
            'one more /clock delivery per sample'
        )
    clock = node.get_clock()  # it stays on ROS (sim) time, now set by set_sim_time

    def set_sim_time(sec: int, nanosec: int) -> None:
        clock.set_ros_time_override(
            RosTime(seconds=sec, nanoseconds=nanosec, clock_type=ClockType.ROS_TIME)
        )

    return set_sim_time


def drop_time_source_clock(node: Node) -> int:
    """Destroy the /clock subscriptions rclpy's TimeSource made for ``node``; how many.

    Found by their callback, a method of a :class:`rclpy.time_source.TimeSource`, among the
    node's public ``subscriptions`` (``Subscription.callback``), and destroyed with
    ``destroy_subscription``: public API only. The TimeSource itself stays attached to the
    node's clock; setting ``use_sim_time`` again at runtime would subscribe anew (the nodes'
    parameters are set at start). test/test_rclpy_internals.py fails when rclpy changes this.
    """
    ours = [
        subscription
        for subscription in node.subscriptions
        if isinstance(getattr(subscription.callback, '__self__', None), TimeSource)
    ]
    for subscription in ours:
        node.destroy_subscription(subscription)
    return len(ours)
