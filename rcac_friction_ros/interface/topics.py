"""The topics of a run (docs/ros_interface.md), their message types, QoS and definitions.

ROS-free: message definitions and type hashes come from ``rosbags``' Jazzy type store, which
matches what the Jazzy wheels report (``RIHS01_...`` of ``get_publishers_info_by_topic``).
``rosbags`` is imported only when the type store is first needed (:func:`typestore`): the loop
nodes import this module for the topic names and QoS depths and load nothing of the recording
stack (test/test_dependencies.py checks it).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

CLOCK = '/clock'
MEASUREMENT = '/plant/measurement'
GROUND_TRUTH = '/plant/ground_truth'
REFERENCE = '/command/reference'
FORCE = '/controller/force'
ADAPTATION = '/controller/adaptation'
TIMING = '/plant/timing'
EVENTS = '/rcac/events'
"""Fault events (std_msgs/String, one JSON object each: node, sample, fault, detail), rare."""
CHANGES = '/rcac/changes'
"""The changes of the world each node applies (std_msgs/String, one JSON object each:
interface/changes.py), rare; transient local, so a subscriber that joins late gets them."""
DIAGNOSTICS = '/diagnostics'
"""Node health (diagnostic_msgs/DiagnosticArray, the ROS convention): plant and controller,
once a second each (interface/diagnostics.py)."""

DATA_QOS_DEPTH = 1000
"""Keep-last depth of every data topic (reliable, volatile): nothing is lost at 1 kHz."""
CLOCK_QOS_DEPTH = DATA_QOS_DEPTH
"""/clock is recorded per sample too (lockstep): the same depth, a lagging reader loses none."""
DIAGNOSTICS_QOS_DEPTH = 10
"""/diagnostics: reliable, keep-last 10 (about 1 message per node and second)."""
CHANGES_QOS_DEPTH = 1000
"""/rcac/changes: reliable, keep-last 1000, transient local (a change is kept for a recorder
whose subscription is matched after it: the command applies a change up to lead_samples
ahead, before the run starts for a change early in it)."""
TRANSIENT_LOCAL = 'transient_local'


@dataclass(frozen=True)
class TopicSpec:
    """One recorded topic.

    Attributes
    ----------
    name : topic name, e.g. ``/plant/measurement``.
    msgtype : ``pkg/msg/Type``.
    depth : keep-last depth the publishers offer (reliable, volatile).
    per_sample : one message per plant sample k (stamp k h): gaps and duplicates are checked.
    only_in : the timing mode (``lockstep`` / ``realtime``) in which alone the topic is
        published; None: both.
    durability : ``volatile``, or ``transient_local`` (the publishers keep their last
        ``depth`` messages for a subscriber that joins late).
    """

    name: str
    msgtype: str
    depth: int = DATA_QOS_DEPTH
    per_sample: bool = False
    only_in: str | None = None
    durability: str = 'volatile'

    def published_in(self, mode: str) -> bool:
        """Whether a run in timing mode ``mode`` publishes this topic."""
        return self.only_in in (None, mode)


DEFAULT_TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(
        CLOCK, 'rosgraph_msgs/msg/Clock', CLOCK_QOS_DEPTH, per_sample=True, only_in='lockstep'
    ),
    TopicSpec(MEASUREMENT, 'sensor_msgs/msg/JointState', per_sample=True),
    TopicSpec(GROUND_TRUTH, 'sensor_msgs/msg/JointState', per_sample=True),
    TopicSpec(REFERENCE, 'geometry_msgs/msg/PointStamped', per_sample=True),
    TopicSpec(FORCE, 'geometry_msgs/msg/WrenchStamped', per_sample=True),
    TopicSpec(ADAPTATION, 'std_msgs/msg/Float64MultiArray'),
    TopicSpec(TIMING, 'std_msgs/msg/Float64MultiArray', only_in='realtime'),
    TopicSpec(EVENTS, 'std_msgs/msg/String'),
    TopicSpec(CHANGES, 'std_msgs/msg/String', CHANGES_QOS_DEPTH, durability=TRANSIENT_LOCAL),
    TopicSpec(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', DIAGNOSTICS_QOS_DEPTH),
)
DEFAULT_TOPIC_NAMES: tuple[str, ...] = tuple(spec.name for spec in DEFAULT_TOPICS)
_DEFAULTS_BY_NAME = {spec.name: spec for spec in DEFAULT_TOPICS}

RUN_TOPICS = (REFERENCE, MEASUREMENT, GROUND_TRUTH, FORCE, ADAPTATION)
"""The topics :func:`~rcac_friction_ros.recording.reader.read_run` needs."""


@functools.cache
def typestore():
    """rosbags' ROS 2 Jazzy type store (message definitions, hashes, CDR (de)serialisation)."""
    from rosbags.typesys import Stores, get_typestore  # lazy: the loop nodes never need it

    return get_typestore(Stores.ROS2_JAZZY)


def known_msgtype(msgtype: str) -> bool:
    return msgtype in typestore().fielddefs


@functools.cache
def message_definition(msgtype: str) -> str:
    """The ``ros2msg`` schema text rosbag2 writes: the type's .msg, then each dependency after
    a line of 80 '=' and ``MSG: pkg/Type``."""
    text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return text


@functools.cache
def type_hash(msgtype: str) -> str:
    """``RIHS01_<sha256>`` type description hash (REP 2011), as rosbag2 stores it."""
    return typestore().hash_rihs01(msgtype)


def parse_topic_entry(entry: str) -> TopicSpec:
    """``NAME`` (a topic of docs/ros_interface.md) or ``NAME:pkg/msg/Type``.

    Raises
    ------
    ValueError
        On an unknown name without a type, a malformed or unknown type.
    """
    name, sep, msgtype = entry.strip().partition(':')
    if not name.startswith('/') or ' ' in name:
        raise ValueError(f'topic {entry!r} is invalid: allowed /name or /name:pkg/msg/Type')
    if not sep:
        if name not in _DEFAULTS_BY_NAME:
            raise ValueError(
                f'topic {name!r} has no default type: allowed NAME:pkg/msg/Type or one of '
                + ', '.join(DEFAULT_TOPIC_NAMES)
            )
        return _DEFAULTS_BY_NAME[name]
    if msgtype.count('/') != 2 or not known_msgtype(msgtype):
        raise ValueError(f'topic {entry!r}: type {msgtype!r} is unknown: allowed pkg/msg/Type')
    default = _DEFAULTS_BY_NAME.get(name)
    if default is not None and default.msgtype == msgtype:
        return default
    return TopicSpec(name, msgtype, per_sample=False)


def parse_topic_entries(entries) -> tuple[TopicSpec, ...]:
    """Every entry parsed (see :func:`parse_topic_entry`); a name given twice is an error."""
    specs = tuple(parse_topic_entry(entry) for entry in entries)
    names = [spec.name for spec in specs]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ValueError(f'topics given twice: {", ".join(twice)}')
    return specs


# QoS as rosbag2 (metadata version 9) writes it: enum names in lower case, durations as
# {sec, nsec}; RMW_DURATION_INFINITE is {9223372036, 854775807}.
INFINITE_NS = 9223372036854775807


def _duration(nanoseconds: int) -> dict[str, int]:
    from ..core.loop import split_ns  # here: the topic names load no numba (a node's --help)

    sec, nsec = split_ns(int(nanoseconds))
    return {'sec': sec, 'nsec': nsec}


def qos_dict(
    *,
    history: str = 'keep_last',
    depth: int = DATA_QOS_DEPTH,
    reliability: str = 'reliable',
    durability: str = 'volatile',
    deadline_ns: int = INFINITE_NS,
    lifespan_ns: int = INFINITE_NS,
    liveliness: str = 'automatic',
    liveliness_lease_duration_ns: int = INFINITE_NS,
    avoid_ros_namespace_conventions: bool = False,
) -> dict:
    """One offered QoS profile in rosbag2's version-9 YAML form."""
    return {
        'history': history,
        'depth': int(depth),
        'reliability': reliability,
        'durability': durability,
        'deadline': _duration(deadline_ns),
        'lifespan': _duration(lifespan_ns),
        'liveliness': liveliness,
        'liveliness_lease_duration': _duration(liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


def default_qos(spec: TopicSpec) -> dict:
    """The profile docs/ros_interface.md prescribes: reliable, keep-last ``spec.depth``, the
    topic's durability."""
    return qos_dict(depth=spec.depth, durability=spec.durability)


__all__ = [
    'ADAPTATION',
    'CHANGES',
    'CLOCK',
    'DEFAULT_TOPICS',
    'DEFAULT_TOPIC_NAMES',
    'DIAGNOSTICS',
    'DIAGNOSTICS_QOS_DEPTH',
    'EVENTS',
    'FORCE',
    'GROUND_TRUTH',
    'MEASUREMENT',
    'REFERENCE',
    'RUN_TOPICS',
    'TIMING',
    'TopicSpec',
    'default_qos',
    'message_definition',
    'parse_topic_entries',
    'parse_topic_entry',
    'qos_dict',
    'type_hash',
    'typestore',
]
