"""``/diagnostics`` for a node: its two parameters, the publisher, the DiagnosticArray.

Thin: the statistics and the levels are interface/diagnostics.py (ROS-free). A node owns one
:class:`DiagnosticsPublisher`, gives it a function that reads its counters
(:class:`~rcac_friction_ros.interface.diagnostics.Reading`) and one that turns two readings
into a :class:`~rcac_friction_ros.interface.diagnostics.Status`, and calls :meth:`tick` from
its own tick (the time to the next publish is part of the tick's timeout). Every
``diagnostics_period_s`` of wall time (monotonic, absolute deadlines; also in lockstep) it
publishes one DiagnosticArray with one DiagnosticStatus: ``name`` ``rcac_friction_ros:
<fully qualified node name>``, ``hardware_id`` the scenario name, the level, message and
values of the status. The header stamp is the node clock's now(): sim time (k h) in lockstep.
Nothing here runs per sample but the deadline check in :meth:`tick`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..interface import topics
from ..interface.diagnostics import Reading, Status

DIAGNOSTICS_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=topics.DIAGNOSTICS_QOS_DEPTH,
    durability=DurabilityPolicy.VOLATILE,
)


def reading_now(samples: int, **counts: int) -> Reading:
    """A :class:`Reading` at this instant: monotonic time, process and thread CPU times."""
    return Reading(time.monotonic(), time.process_time(), time.thread_time(), samples, **counts)


class DiagnosticsPublisher:
    """One DiagnosticStatus every ``diagnostics_period_s`` (see the module docstring).

    Parameters
    ----------
    node : the node (its parameters ``diagnostics_topic`` and ``diagnostics_period_s`` read
        into ``params``).
    params : the node's checked parameters.
    hardware_id : the DiagnosticStatus ``hardware_id`` (the scenario name).
    read : the node's counters now.
    status : the status of the period between two readings.
    """

    def __init__(
        self,
        node: Node,
        params: dict,
        hardware_id: str,
        read: Callable[[], Reading],
        status: Callable[[Reading, Reading], Status],
    ):
        self._period_s = params['diagnostics_period_s']
        self._node = node
        self._read = read
        self._status = status
        self._publisher = None
        self._due_s = math.inf
        self.last_status: Status | None = None
        if self._period_s > 0.0:
            self._publisher = node.create_publisher(
                DiagnosticArray, params['diagnostics_topic'], DIAGNOSTICS_QOS
            )
            self._due_s = time.monotonic() + self._period_s
        self._name = f'rcac_friction_ros: {node.get_fully_qualified_name()}'
        self._hardware_id = hardware_id
        self._before = read()

    def tick(self) -> float:
        """Publish when due; the time until the next publish (s; inf when off)."""
        now_s = time.monotonic()
        if now_s < self._due_s:
            return self._due_s - now_s
        self.publish()
        self._due_s += self._period_s
        if self._due_s <= now_s:  # a stalled tick: no burst to catch up
            self._due_s = now_s + self._period_s
        return self._due_s - now_s

    def publish(self) -> None:
        """The status of the period since the last publish, now (also off the period: at the
        end of a run)."""
        if self._publisher is None:
            return
        reading = self._read()
        status = self._status(self._before, reading)
        self._before = reading
        self.last_status = status
        message = DiagnosticArray()
        message.header.stamp = self._node.get_clock().now().to_msg()
        message.status = [
            DiagnosticStatus(
                level=bytes((status.level,)),
                name=self._name,
                message=status.message,
                hardware_id=self._hardware_id,
                values=[KeyValue(key=key, value=value) for key, value in status.values],
            )
        ]
        try:
            self._publisher.publish(message)
        except Exception:  # the context is shutting down: nothing to report to
            if self._node.context.ok():
                raise
