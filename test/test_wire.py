"""The nodes' byte templates and raw readers (nodes/wire.py) against rclpy's own CDR.

Encoders must put on the wire exactly what a typed publish of the same message puts there
(captured by a raw subscription in this process), but for the alignment padding, which rmw
leaves as its reused buffer had it; readers must return the fields of whatever
rclpy serialises, whose padding bytes are not zeroed, for any frame_id and name lengths (every
alignment case), and of a big-endian payload.
"""

from __future__ import annotations

import math
import struct

import pytest
import rclpy
import rclpy.context
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.experimental import EventsExecutor
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from rcac_friction_ros.nodes import common, wire

VALUES = [0.0, -0.0, 1.5, -2.25e-300, 1e300, math.pi, math.inf, -math.inf, math.nan]
STAMPS = [(0, 0), (1, 2), (2_147_483_647, 999_999_999), (-5, 7)]
FRAME_IDS = ['', 'a', 'ab', 'abc', 'abcd', 'base_link']


def _bits(values) -> list[bytes]:
    return [struct.pack('<d', value) for value in values]


def _same_wire_bytes(encoder, ours: bytes, typed: bytes) -> bool:
    """Equal in length and in every byte but the padding, which must be zero in ours."""
    typed = bytearray(typed)
    for offset in encoder.padding_offsets:
        assert ours[offset] == 0
        if offset < len(typed):
            typed[offset] = 0
    return ours == bytes(typed)


@pytest.fixture(scope='module')
def wire_capture():
    """publish(msg) -> the bytes a raw subscriber in this process receives."""
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('wire_capture', context=context)
    executor = EventsExecutor(context=context)
    executor.add_node(node)
    channels = {}

    def capture(msg) -> bytes:
        message_type = type(msg)
        if message_type not in channels:
            topic = f'/wire_test/{message_type.__name__}'
            received: list[bytes] = []
            node.create_subscription(message_type, topic, received.append, 10, raw=True)
            publisher = node.create_publisher(message_type, topic, 10)
            deadline = common.Deadline(10.0)
            while publisher.get_subscription_count() < 1 and not deadline.expired():
                executor.spin_once(timeout_sec=0.05)
            channels[message_type] = (publisher, received)
        publisher, received = channels[message_type]
        before = len(received)
        publisher.publish(msg)
        deadline = common.Deadline(10.0)
        while len(received) == before and not deadline.expired():
            executor.spin_once(timeout_sec=0.05)
        assert len(received) == before + 1, 'no message captured'
        return received[-1]

    try:
        yield capture
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)


def _joint_state(names, stamp, position, velocity=(), effort=(), frame_id='') -> JointState:
    msg = JointState(
        name=list(names), position=list(position), velocity=list(velocity), effort=list(effort)
    )
    msg.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
    msg.header.frame_id = frame_id
    return msg


# ------------------------------------------------------------------ encoders = typed publish


@pytest.mark.parametrize('stamp', STAMPS)
def test_clock_bytes_equal_a_typed_publish(wire_capture, stamp):
    msg = Clock(clock=Time(sec=stamp[0], nanosec=stamp[1]))
    encoder = wire.ClockEncoder()
    assert _same_wire_bytes(encoder, encoder.encode(*stamp), wire_capture(msg))


@pytest.mark.parametrize('n_masses', [1, 2, 3])
def test_joint_state_bytes_equal_a_typed_publish(wire_capture, n_masses):
    names = [f'mass_{i + 1}' for i in range(n_masses)]
    measurement = wire.JointStateEncoder(names, n_masses)
    truth = wire.JointStateEncoder(names, n_masses, n_masses, n_masses)
    for index, stamp in enumerate(STAMPS):
        values = [VALUES[(index + j) % len(VALUES)] for j in range(3 * n_masses)]
        position = values[:n_masses]
        velocity = values[n_masses : 2 * n_masses]
        effort = values[2 * n_masses :]
        typed = wire_capture(_joint_state(names, stamp, position))
        assert _same_wire_bytes(measurement, measurement.encode(*stamp, position), typed)
        typed = wire_capture(_joint_state(names, stamp, position, velocity, effort))
        ours = truth.encode(*stamp, position, velocity, effort)
        assert _same_wire_bytes(truth, ours, typed)


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_stamped_bytes_equal_a_typed_publish(wire_capture, frame_id):
    for stamp, value in zip(STAMPS, VALUES, strict=False):
        point = PointStamped()
        point.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
        point.header.frame_id = frame_id
        point.point.x = value
        encoder = wire.PointStampedEncoder(frame_id)
        assert _same_wire_bytes(encoder, encoder.encode(*stamp, value), wire_capture(point))
        wrench = WrenchStamped()
        wrench.header = point.header
        wrench.wrench.force.x = value
        encoder = wire.WrenchStampedEncoder(frame_id)
        assert _same_wire_bytes(encoder, encoder.encode(*stamp, value), wire_capture(wrench))


def test_an_encoder_refuses_a_sequence_of_the_wrong_length():
    encoder = wire.JointStateEncoder(['mass_1'], 1)
    with pytest.raises(struct.error):
        encoder.encode(0, 0, [1.0, 2.0])


# --------------------------------------------------------------- readers of rclpy's bytes


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_readers_return_the_fields_rclpy_serialised(frame_id):
    for stamp, value in zip(STAMPS, VALUES, strict=False):
        point = PointStamped()
        point.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
        point.header.frame_id = frame_id
        point.point.x, point.point.y, point.point.z = value, 7.0, 8.0
        sec, nanosec, x = wire.read_point_x(serialize_message(point))
        assert (sec, nanosec) == stamp and _bits([x]) == _bits([value])
        wrench = WrenchStamped()
        wrench.header = point.header
        wrench.wrench.force.x, wrench.wrench.torque.z = value, 9.0
        sec, nanosec, force = wire.read_force_x(serialize_message(wrench))
        assert (sec, nanosec) == stamp and _bits([force]) == _bits([value])
    assert wire.read_clock(serialize_message(Clock(clock=Time(sec=3, nanosec=4)))) == (3, 4)


@pytest.mark.parametrize('frame_id', FRAME_IDS)
@pytest.mark.parametrize('names', [[], ['q'], ['mass_1'], ['a', 'bcde'], ['joint_1', 'j2', 'x']])
def test_joint_positions_are_read_for_any_names_and_frame_id(frame_id, names):
    for count in (0, 1, 2, 5):
        position = VALUES[:count]
        msg = _joint_state(names, (12, 34), position, [1.0] * count, [2.0], frame_id)
        sec, nanosec, read = wire.read_joint_positions(serialize_message(msg))
        assert (sec, nanosec) == (12, 34) and _bits(read) == _bits(position)


def test_big_endian_payloads_are_read():
    clock = b'\x00\x00\x00\x00' + struct.pack('>iI', 5, 6)
    assert wire.read_clock(clock) == (5, 6)
    # header (stamp, frame_id 'ab': length 3), pad to 8 from the body start, three doubles
    point = b'\x00\x00\x00\x00' + struct.pack('>iII', 5, 6, 3) + b'ab\x00' + bytes(1)
    point += struct.pack('>ddd', -1.25, 2.0, 3.0)
    assert wire.read_point_x(point) == (5, 6, -1.25)
    joint = b'\x00\x00\x00\x00' + struct.pack('>iII', 5, 6, 1) + b'\x00' + bytes(3)
    joint += struct.pack('>II', 1, 2) + b'q\x00' + bytes(2)  # one name 'q'
    joint += struct.pack('>I', 2) + struct.pack('>dd', 0.5, -0.5)  # body offset 32: aligned
    assert wire.read_joint_positions(joint) == (5, 6, (0.5, -0.5))


def test_other_encapsulations_fall_back_to_rclpy():
    # PLAIN_CDR2 little endian: doubles aligned to 4, so point.x sits at body offset 20 here
    # (XCDR1 would put it at 24)
    body = struct.pack('<iII', 5, 6, 5) + b'abcd\x00' + bytes(3)
    body += struct.pack('<ddd', -1.25, 2.0, 3.0)
    assert wire.read_point_x(b'\x00\x07\x00\x00' + body) == (5, 6, -1.25)
    assert wire.read_force_x(b'\x00\x07\x00\x00' + body + bytes(24)) == (5, 6, -1.25)


def test_stamps_are_exact_integer_nanoseconds():
    period_ns = common.sample_period_ns(0.001)
    for k in (0, 1, 999, 1000, 123_456_789):
        stamp = common.stamp_at(k, period_ns)
        assert wire.stamp_parts(k, period_ns) == (stamp.sec, stamp.nanosec)
        assert wire.sample_of_parts(stamp.sec, stamp.nanosec, period_ns) == k
        assert common.sample_of(stamp, period_ns) == k
