"""The CDR codec (interface/cdr.py) against rclpy's and rosbags' own CDR.

Encoders and templates must put on the wire exactly what a typed publish of the same message
puts there (captured by a raw subscription in this process), but for the alignment padding,
which rmw leaves as its reused buffer had it; readers must return the fields of whatever
rclpy serialises, whose padding bytes are not zeroed, for any frame_id and name lengths (every
alignment case), and of a big-endian payload; other encapsulations go to rclpy on the node side
(nodes/messages.py). A template's frame id is the node parameter's (interface/layouts.py):
every template, with frame ids that leave the bytes after the string at each alignment
(length with the NUL 1, 2, 3, 4 mod 4), equals rclpy's serialisation of the typed message.
"""

from __future__ import annotations

import math
import struct

import numpy as np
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
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from rcac_friction_ros.core import loop
from rcac_friction_ros.interface import cdr
from rcac_friction_ros.interface.layouts import (
    MAX_FRAME_ID_LENGTH,
    WORLD_FRAME,
    adaptation_dimensions,
    adaptation_fields,
    adaptation_size,
    frame_id_problem,
    mass_names,
)
from rcac_friction_ros.interface.topics import typestore
from rcac_friction_ros.nodes import declarations, messages, sim_clock, spinning

VALUES = [0.0, -0.0, 1.5, -2.25e-300, 1e300, math.pi, math.inf, -math.inf, math.nan]
STAMPS = [(0, 0), (1, 2), (2_147_483_647, 999_999_999), (-5, 7)]
FRAME_IDS = ['', 'a', 'ab', 'abc', 'abcd', 'base_link']
# non-empty, the CDR string (length + 1 NUL) 2, 3, 4, 5 (= 1 mod 4), 6, 8 bytes long: the field
# after it (a uint32 count or a double aligned to 8) starts after 0 .. 3 bytes of padding
NODE_FRAME_IDS = ['a', 'ab', 'abc', 'abcd', WORLD_FRAME, 'mass_1_']


def _ns(stamp: tuple[int, int]) -> int:
    """The stamp (sec, nanosec) in integer ns, as the encoders take it and the readers give
    it."""
    return stamp[0] * loop.NS_PER_S + stamp[1]


def _bits(values) -> list[bytes]:
    return [struct.pack('<d', value) for value in values]


def _same_wire_bytes(encoder, ours: bytes, typed: bytes) -> bool:
    """Equal in length and in every byte but the padding, which must be zero in ours
    (``encoder``: an encoder or a template, anything with ``padding_offsets``)."""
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
            deadline = spinning.Deadline(10.0)
            while publisher.get_subscription_count() < 1 and not deadline.expired():
                executor.spin_once(timeout_sec=0.05)
            channels[message_type] = (publisher, received)
        publisher, received = channels[message_type]
        before = len(received)
        publisher.publish(msg)
        deadline = spinning.Deadline(10.0)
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
    encoder = cdr.ClockEncoder()
    assert _same_wire_bytes(encoder, encoder.encode(_ns(stamp)), wire_capture(msg))


@pytest.mark.parametrize('frame_id', ['', *NODE_FRAME_IDS])
@pytest.mark.parametrize('n_masses', [1, 2, 3])
def test_joint_state_bytes_equal_a_typed_publish(wire_capture, n_masses, frame_id):
    names = [f'mass_{i + 1}' for i in range(n_masses)]
    measurement = cdr.JointStateEncoder(names, n_masses, frame_id=frame_id)
    truth = cdr.JointStateEncoder(names, n_masses, n_masses, n_masses, frame_id=frame_id)
    for index, stamp in enumerate(STAMPS):
        values = [VALUES[(index + j) % len(VALUES)] for j in range(3 * n_masses)]
        position = values[:n_masses]
        velocity = values[n_masses : 2 * n_masses]
        effort = values[2 * n_masses :]
        typed = wire_capture(_joint_state(names, stamp, position, frame_id=frame_id))
        assert _same_wire_bytes(measurement, measurement.encode(_ns(stamp), position), typed)
        typed = wire_capture(_joint_state(names, stamp, position, velocity, effort, frame_id))
        ours = truth.encode(_ns(stamp), position, velocity, effort)
        assert _same_wire_bytes(truth, ours, typed)


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_stamped_bytes_equal_a_typed_publish(wire_capture, frame_id):
    for stamp, value in zip(STAMPS, VALUES, strict=False):
        point = PointStamped()
        point.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
        point.header.frame_id = frame_id
        point.point.x = value
        encoder = cdr.PointStampedEncoder(frame_id)
        assert _same_wire_bytes(encoder, encoder.encode(_ns(stamp), value), wire_capture(point))
        wrench = WrenchStamped()
        wrench.header = point.header
        wrench.wrench.force.x = value
        encoder = cdr.WrenchStampedEncoder(frame_id)
        assert _same_wire_bytes(encoder, encoder.encode(_ns(stamp), value), wire_capture(wrench))


def test_an_encoder_refuses_a_sequence_of_the_wrong_length():
    encoder = cdr.JointStateEncoder(['mass_1'], 1)
    with pytest.raises(struct.error):
        encoder.encode(0, [1.0, 2.0])


# --------------------------------------------------------------- readers of rclpy's bytes


@pytest.mark.parametrize('frame_id', FRAME_IDS)
def test_readers_return_the_fields_rclpy_serialised(frame_id):
    for stamp, value in zip(STAMPS, VALUES, strict=False):
        point = PointStamped()
        point.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
        point.header.frame_id = frame_id
        point.point.x, point.point.y, point.point.z = value, 7.0, 8.0
        stamp_ns, x = cdr.read_point_x(serialize_message(point))
        assert stamp_ns == _ns(stamp) and _bits([x]) == _bits([value])
        wrench = WrenchStamped()
        wrench.header = point.header
        wrench.wrench.force.x, wrench.wrench.torque.z = value, 9.0
        stamp_ns, force = cdr.read_force_x(serialize_message(wrench))
        assert stamp_ns == _ns(stamp) and _bits([force]) == _bits([value])
    assert cdr.read_clock(serialize_message(Clock(clock=Time(sec=3, nanosec=4)))) == (3, 4)


@pytest.mark.parametrize('frame_id', FRAME_IDS)
@pytest.mark.parametrize('names', [[], ['q'], ['mass_1'], ['a', 'bcde'], ['joint_1', 'j2', 'x']])
def test_joint_positions_are_read_for_any_names_and_frame_id(frame_id, names):
    for count in (0, 1, 2, 5):
        position = VALUES[:count]
        msg = _joint_state(names, (12, 34), position, [1.0] * count, [2.0], frame_id)
        stamp_ns, read = cdr.read_joint_positions(serialize_message(msg))
        assert stamp_ns == 12 * loop.NS_PER_S + 34 and _bits(read) == _bits(position)


def test_big_endian_payloads_are_read():
    clock = b'\x00\x00\x00\x00' + struct.pack('>iI', 5, 6)
    assert cdr.read_clock(clock) == (5, 6)
    # header (stamp, frame_id 'ab': length 3), pad to 8 from the body start, three doubles
    point = b'\x00\x00\x00\x00' + struct.pack('>iII', 5, 6, 3) + b'ab\x00' + bytes(1)
    point += struct.pack('>ddd', -1.25, 2.0, 3.0)
    assert cdr.read_point_x(point) == (5 * loop.NS_PER_S + 6, -1.25)
    joint = b'\x00\x00\x00\x00' + struct.pack('>iII', 5, 6, 1) + b'\x00' + bytes(3)
    joint += struct.pack('>II', 1, 2) + b'q\x00' + bytes(2)  # one name 'q'
    joint += struct.pack('>I', 2) + struct.pack('>dd', 0.5, -0.5)  # body offset 32: aligned
    assert cdr.read_joint_positions(joint) == (5 * loop.NS_PER_S + 6, (0.5, -0.5))


def test_other_encapsulations_are_refused_by_the_codec_and_read_by_rclpy_in_the_nodes():
    # PLAIN_CDR2 little endian: doubles aligned to 4, so point.x sits at body offset 20 here
    # (XCDR1 would put it at 24)
    body = struct.pack('<iII', 5, 6, 5) + b'abcd\x00' + bytes(3)
    body += struct.pack('<ddd', -1.25, 2.0, 3.0)
    point, wrench = b'\x00\x07\x00\x00' + body, b'\x00\x07\x00\x00' + body + bytes(24)
    for read, data in ((cdr.read_point_x, point), (cdr.read_force_x, wrench)):
        with pytest.raises(cdr.EncapsulationError, match='0007 is not plain CDR'):
            read(data)
    assert messages.read_point_x(point) == (5 * loop.NS_PER_S + 6, -1.25)
    assert messages.read_force_x(wrench) == (5 * loop.NS_PER_S + 6, -1.25)
    clock = b'\x00\x07\x00\x00' + struct.pack('<iI', 3, 4)
    assert messages.read_clock(clock) == (3, 4)
    joint = b'\x00\x07\x00\x00' + struct.pack('<iII', 5, 6, 1) + bytes(4)  # frame_id ''
    joint += struct.pack('<II', 1, 2) + b'q\x00' + bytes(2)  # one name 'q'
    joint += struct.pack('<I', 1) + struct.pack('<d', 0.5) + struct.pack('<II', 0, 0)
    assert messages.read_joint_positions(joint) == (5 * loop.NS_PER_S + 6, (0.5,))
    assert cdr.leading_time_ns(clock) is None


def test_the_node_side_readers_equal_the_codec_on_xcdr1():
    for data, name in (
        (cdr.ClockEncoder().encode(7 * loop.NS_PER_S + 8), 'read_clock'),
        (cdr.PointStampedEncoder().encode(-7 * loop.NS_PER_S + 8, 1.5), 'read_point_x'),
        (cdr.WrenchStampedEncoder().encode(7 * loop.NS_PER_S + 8, -2.5), 'read_force_x'),
        (cdr.JointStateEncoder(['a', 'b'], 2).encode(8, [1.0, 2.0]), 'read_joint_positions'),
    ):
        assert getattr(messages, name)(data) == getattr(cdr, name)(data)


@pytest.mark.parametrize('stamp', STAMPS)
def test_a_stamp_goes_through_an_encoder_and_a_reader_unchanged(stamp):
    """The nodes keep a stamp in integer ns from the reader to the encoder: (sec, nanosec)
    only on the wire, nanosec in 0 .. 1e9 also for a stamp before 1970."""
    stamp_ns = _ns(stamp)
    assert cdr.read_clock(cdr.ClockEncoder().encode(stamp_ns)) == stamp
    assert cdr.read_point_x(cdr.PointStampedEncoder().encode(stamp_ns, 1.5)) == (stamp_ns, 1.5)
    assert cdr.read_force_x(cdr.WrenchStampedEncoder('w').encode(stamp_ns, 2.5)) == (
        stamp_ns,
        2.5,
    )
    joint = cdr.JointStateEncoder(['a'], 1, 1, 1).encode(stamp_ns, [0.5], [1.0], [2.0])
    assert cdr.read_joint_positions(joint) == (stamp_ns, (0.5,))
    assert cdr.leading_time_ns(joint) == stamp_ns


def test_stamps_are_exact_integer_nanoseconds():
    period_ns = loop.sample_period_ns(0.001)
    for k in (0, 1, 999, 1000, 123_456_789):
        stamp = sim_clock.stamp_at(k, period_ns)
        assert loop.split_ns(loop.stamp_ns(k, period_ns)) == (stamp.sec, stamp.nanosec)
        encoded = cdr.ClockEncoder().encode(loop.stamp_ns(k, period_ns))
        assert loop.sample_of_ns(cdr.leading_time_ns(encoded), period_ns) == k
        assert sim_clock.sample_of(stamp, period_ns) == k


# ----------------------------------------------------------- templates, layouts, columns


RECORD_LABELS = [
    ('trace_p', *(f'theta_{i + 1}' for i in range(6))),
    ('p_term', 'i_term', 'd_term', 'integral'),
    (),
]


@pytest.mark.parametrize('record_labels', RECORD_LABELS)
def test_the_adaptation_template_equals_the_controllers_typed_publish(wire_capture, record_labels):
    """The offline writer's /controller/adaptation is what the controller node publishes."""
    template = cdr.adaptation_template(record_labels)
    msg = Float64MultiArray()  # as controller_node.py builds it
    msg.layout.dim = [
        MultiArrayDimension(label=label, size=size, stride=stride)
        for label, size, stride in adaptation_dimensions(record_labels)
    ]
    row = [12.0, *VALUES[: len(record_labels)]]
    msg.data = row
    (ours,) = cdr.encode_columns(template, {'data': np.array([row])})
    assert _same_wire_bytes(template, ours, wire_capture(msg))


def _rosbags_messages(n_masses: int, record_labels) -> dict[str, object]:
    """Zero-valued messages of the run's types, as rosbags builds them."""
    types = typestore().types
    time_zero = types['builtin_interfaces/msg/Time'](sec=0, nanosec=0)
    header = types['std_msgs/msg/Header'](stamp=time_zero, frame_id='')
    zeros = np.zeros(n_masses)
    vector = types['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
    dims = [
        types['std_msgs/msg/MultiArrayDimension'](label=label, size=size, stride=stride)
        for label, size, stride in adaptation_dimensions(record_labels)
    ]
    joint_state = types['sensor_msgs/msg/JointState']
    names = mass_names(n_masses)
    return {
        'clock': types['rosgraph_msgs/msg/Clock'](clock=time_zero),
        'point': types['geometry_msgs/msg/PointStamped'](
            header=header, point=types['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0)
        ),
        'measurement': joint_state(
            header=header, name=names, position=zeros, velocity=np.zeros(0), effort=np.zeros(0)
        ),
        'truth': joint_state(
            header=header, name=names, position=zeros, velocity=zeros, effort=zeros
        ),
        'wrench': types['geometry_msgs/msg/WrenchStamped'](
            header=header, wrench=types['geometry_msgs/msg/Wrench'](force=vector, torque=vector)
        ),
        'adaptation': types['std_msgs/msg/Float64MultiArray'](
            layout=types['std_msgs/msg/MultiArrayLayout'](dim=dims, data_offset=0),
            data=np.zeros(1 + len(record_labels)),
        ),
    }


@pytest.mark.parametrize('n_masses', [1, 2, 3])
def test_templates_equal_rosbags_serialisation(n_masses):
    names = mass_names(n_masses)
    ours = {
        'clock': cdr.message_template(cdr.CLOCK_MSGTYPE),
        'point': cdr.message_template(cdr.POINT_STAMPED_MSGTYPE),
        'measurement': cdr.message_template(
            cdr.JOINT_STATE_MSGTYPE, name=names, position=n_masses
        ),
        'truth': cdr.message_template(
            cdr.JOINT_STATE_MSGTYPE,
            name=names,
            position=n_masses,
            velocity=n_masses,
            effort=n_masses,
        ),
        'wrench': cdr.message_template(cdr.WRENCH_STAMPED_MSGTYPE),
        'adaptation': cdr.adaptation_template(RECORD_LABELS[0]),
    }
    store = typestore()
    for key, message in _rosbags_messages(n_masses, RECORD_LABELS[0]).items():
        assert ours[key].data == bytes(store.serialize_cdr(message, message.__msgtype__)), key


@pytest.mark.parametrize('frame_id', FRAME_IDS)
@pytest.mark.parametrize('names', [[], ['q'], ['a', 'bcde'], ['joint_1', 'j2', 'x']])
def test_the_walker_finds_what_the_readers_read(frame_id, names):
    data = serialize_message(_joint_state(names, (12, 34), VALUES[:2], [1.0] * 3, [], frame_id))
    position = cdr.walk(cdr.JOINT_STATE_MSGTYPE, data).fields['position']
    assert position.count == 2
    values = struct.unpack_from('<2d', data, position.offset)
    assert _bits(values) == _bits(cdr.read_joint_positions(data)[1])
    columns = cdr.decode_columns(cdr.JOINT_STATE_MSGTYPE, [data, data])
    assert columns['stamp_sec'].tolist() == [12, 12]
    assert columns['velocity'].tolist() == [[1.0] * 3] * 2
    assert columns['effort'].shape == (2, 0)


def test_bad_messages_and_values_are_refused():
    with pytest.raises(cdr.CdrError, match='no CDR layout for std_msgs/msg/String'):
        cdr.walk('std_msgs/msg/String', cdr.ClockEncoder().encode(0))
    with pytest.raises(cdr.CdrError, match='truncated'):
        cdr.walk(cdr.WRENCH_STAMPED_MSGTYPE, cdr.WrenchStampedEncoder().encode(0, 1.0)[:-1])
    with pytest.raises(cdr.EncapsulationError):
        cdr.walk(cdr.CLOCK_MSGTYPE, b'\x00\x07\x00\x00' + bytes(8))
    with pytest.raises(cdr.CdrError, match='has no field nmae'):
        cdr.message_template(cdr.JOINT_STATE_MSGTYPE, nmae=['a'])
    template = cdr.message_template(cdr.JOINT_STATE_MSGTYPE, name=['a'], position=1)
    with pytest.raises(cdr.CdrError, match=r'shape \(1, 2\) is invalid: allowed \(1, 1\)'):
        cdr.encode_columns(template, {'position': np.zeros((1, 2))})


# ------------------------------------------------------------------ frame ids in templates


def _typed_messages(names, frame_id: str, values) -> dict[str, tuple[object, cdr._Encoder, bytes]]:
    """(typed message, encoder, its bytes) of each stamped type with ``frame_id``, as the plant,
    command and controller nodes build their encoders."""
    n = len(names)
    stamp = (7, 123_456_789)
    position, velocity, effort = values[:n], values[n : 2 * n], values[2 * n : 3 * n]
    point = PointStamped()
    point.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
    point.header.frame_id = frame_id
    point.point.x = values[0]
    wrench = WrenchStamped()
    wrench.header = point.header
    wrench.wrench.force.x = values[1]
    measurement = cdr.JointStateEncoder(names, n, frame_id=frame_id)
    truth = cdr.JointStateEncoder(names, n, n, n, frame_id=frame_id)
    reference = cdr.PointStampedEncoder(frame_id)
    force = cdr.WrenchStampedEncoder(frame_id)
    return {
        'measurement': (
            _joint_state(names, stamp, position, frame_id=frame_id),
            measurement,
            measurement.encode(_ns(stamp), position),
        ),
        'ground truth': (
            _joint_state(names, stamp, position, velocity, effort, frame_id),
            truth,
            truth.encode(_ns(stamp), position, velocity, effort),
        ),
        'reference': (point, reference, reference.encode(_ns(stamp), values[0])),
        'force': (wrench, force, force.encode(_ns(stamp), values[1])),
    }


@pytest.mark.parametrize('frame_id', NODE_FRAME_IDS)
@pytest.mark.parametrize('n_masses', [1, 2, 3])
def test_templates_with_a_frame_id_equal_rclpy_serialize_message(n_masses, frame_id):
    """Every per-sample template with the frame id in it: the bytes of serialize_message (but
    for padding, which rclpy does not zero, and the spare bytes Fast CDR leaves after a message
    that ends in empty sequences), fields at the same offsets, numbers bit for bit."""
    length = len(frame_id) + 1  # the CDR string: uint32 length (with the NUL), bytes, NUL
    assert cdr.message_template(cdr.POINT_STAMPED_MSGTYPE, frame_id=frame_id).counts[0] == (
        4 + 8,
        length,
    )
    values = [VALUES[(2 + j) % len(VALUES)] for j in range(3 * n_masses)]
    for what, (typed, encoder, ours) in _typed_messages(
        mass_names(n_masses), frame_id, values
    ).items():
        serialised = serialize_message(typed)
        assert len(serialised) >= len(ours), what
        assert _same_wire_bytes(encoder, ours, serialised[: len(ours)]), what
        theirs = cdr.walk(encoder.template.msgtype, serialised)
        assert theirs.fields == encoder.template.fields, what
        assert theirs.counts == encoder.template.counts, what
    for data, read, expected in (
        (_typed_messages(['m'], frame_id, values)['reference'][2], cdr.read_point_x, values[0]),
        (_typed_messages(['m'], frame_id, values)['force'][2], cdr.read_force_x, values[1]),
    ):
        stamp_ns, value = read(data)
        assert stamp_ns == 7_123_456_789 and _bits([value]) == _bits([expected])


@pytest.mark.parametrize('frame_id', NODE_FRAME_IDS)
def test_decode_columns_reads_messages_with_a_frame_id(frame_id):
    names = mass_names(2)
    encoder = cdr.JointStateEncoder(names, 2, 2, 2, frame_id=frame_id)
    rows = [[1.5, -2.0], [3.0, 4.0]]
    messages = [encoder.encode(k, row, row, row) for k, row in enumerate(rows)]
    columns = cdr.decode_columns(cdr.JOINT_STATE_MSGTYPE, messages)
    assert columns['stamp_nanosec'].tolist() == [0, 1]
    assert columns['effort'].tolist() == rows


def test_frame_ids_are_checked_as_ros_frame_ids():
    for valid in (WORLD_FRAME, 'mass_1', 'base-link.2', 'robot/base', 'x' * MAX_FRAME_ID_LENGTH):
        assert frame_id_problem(valid) is None, valid
    for invalid, problem in (
        ('', 'empty'),
        ('/world', "starts with '/'"),
        ('my frame', "holds ' '"),
        ('tab\there', "holds '\\t'"),
        ('w\u00f6rld', "holds 'ö'"),
        ('x' * (MAX_FRAME_ID_LENGTH + 1), f'{MAX_FRAME_ID_LENGTH + 1} characters long'),
    ):
        assert frame_id_problem(invalid) == problem, invalid
    parameter = declarations.frame_id_parameter('force_frame_id', 'the force')
    assert parameter.default == WORLD_FRAME and parameter.valid(WORLD_FRAME)
    assert not parameter.valid('/world') and not parameter.valid('')
    assert "not starting with '/'" in parameter.allowed


@pytest.mark.parametrize('record_labels', RECORD_LABELS)
def test_the_adaptation_layout_is_one_dimension_over_its_named_fields(record_labels):
    size = adaptation_size(record_labels)
    assert adaptation_dimensions(record_labels) == [('field', size, size)]
    assert adaptation_fields(record_labels) == ('sample', *record_labels)
    layout = cdr.adaptation_template(record_labels)
    assert layout.fields['data'].count == size
