"""The readers of the nodes' raw subscriptions: the codec's (interface/cdr.py), and rclpy's
deserialiser for a payload in any other encapsulation than XCDR1.

No ROS 2 Jazzy rmw writes another one, so the fallback is cold, but a raw subscription hands
over whatever a matched writer sent, and rclpy reads e.g. XCDR2 (test/test_cdr.py), so a foreign
publisher is still understood rather than misread. A payload neither can read (truncated,
garbled) raises :class:`MalformedMessageError`, which the nodes count and drop.
"""

from __future__ import annotations

import struct

from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ..core.loop import NS_PER_S
from ..interface import cdr
from ..interface.cdr import CdrError, EncapsulationError


class MalformedMessageError(ValueError):
    """A payload that is not a readable message of the topic's type."""


_UNREADABLE = (CdrError, struct.error, IndexError, OverflowError, MemoryError)


def _foreign(data: bytes, message_type):
    """rclpy's reading of a payload the codec does not take (another encapsulation)."""
    try:
        return deserialize_message(data, message_type)
    except Exception as error:  # rclpy raises RCLError, RuntimeError, ... on garbage
        raise MalformedMessageError(f'{type(error).__name__}: {error}') from None


def read_clock(data: bytes) -> tuple[int, int]:
    """(sec, nanosec) of a rosgraph_msgs/Clock."""
    try:
        return cdr.read_clock(data)
    except EncapsulationError:
        clock = _foreign(data, Clock).clock
        return clock.sec, clock.nanosec
    except _UNREADABLE as error:
        raise MalformedMessageError(str(error)) from None


def _stamp_ns(header) -> int:
    """The stamp of a message object's std_msgs/Header (ns)."""
    return header.stamp.sec * NS_PER_S + header.stamp.nanosec


def read_point_x(data: bytes) -> tuple[int, float]:
    """(stamp_ns, point.x) of a geometry_msgs/PointStamped."""
    try:
        return cdr.read_point_x(data)
    except EncapsulationError:
        msg = _foreign(data, PointStamped)
        return _stamp_ns(msg.header), msg.point.x
    except _UNREADABLE as error:
        raise MalformedMessageError(str(error)) from None


def read_force_x(data: bytes) -> tuple[int, float]:
    """(stamp_ns, wrench.force.x) of a geometry_msgs/WrenchStamped."""
    try:
        return cdr.read_force_x(data)
    except EncapsulationError:
        msg = _foreign(data, WrenchStamped)
        return _stamp_ns(msg.header), msg.wrench.force.x
    except _UNREADABLE as error:
        raise MalformedMessageError(str(error)) from None


def read_joint_positions(data: bytes) -> tuple[int, tuple[float, ...]]:
    """(stamp_ns, position) of a sensor_msgs/JointState."""
    try:
        return cdr.read_joint_positions(data)
    except EncapsulationError:
        msg = _foreign(data, JointState)
        return _stamp_ns(msg.header), tuple(msg.position)
    except _UNREADABLE as error:
        raise MalformedMessageError(str(error)) from None
