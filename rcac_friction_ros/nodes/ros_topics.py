"""The run's topics in rclpy terms: QoS profiles and message classes (docs/ros_interface.md).

The names and depths are interface/topics.py's; this module makes them rclpy objects.
"""

from __future__ import annotations

import importlib

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..interface import topics as run_topics
from ..interface.topics import CHANGES_QOS_DEPTH, CLOCK_QOS_DEPTH, DATA_QOS_DEPTH


def message_class(msgtype: str):
    """The Python class of ``pkg/msg/Type``."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def run_topic_class(topic: str):
    """The message class of a default topic of the run (docs/ros_interface.md)."""
    return message_class(run_topics.parse_topic_entry(topic).msgtype)


# Data topics: the recorder must lose nothing at 1 kHz.
DATA_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=DATA_QOS_DEPTH,
    durability=DurabilityPolicy.VOLATILE,
)
CLOCK_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=CLOCK_QOS_DEPTH,
    durability=DurabilityPolicy.VOLATILE,
)
# Fault events (/rcac/events): rare, every one kept.
EVENT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    durability=DurabilityPolicy.VOLATILE,
)
# Changes of the world (/rcac/changes): rare, every one kept for a subscriber that joins late.
CHANGES_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=CHANGES_QOS_DEPTH,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
