"""A node's fault events (interface/events.py) on ``/rcac/events``, and the resume handshake.

:class:`FaultReporter` logs and publishes them, rate-limiting dropped inputs;
:class:`NewSubscriberWatch` tells a node standing still for a silent peer that one joined.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence

from rclpy.node import Node
from std_msgs.msg import String

from ..interface import events as run_events
from ..interface import topics as run_topics
from ..interface.protocol import Notice
from .ros_topics import EVENT_QOS

EVENT_INTERVAL_S = 1.0  # a dropped-message event of one reason at most this often


class FaultReporter:
    """Logs and publishes a node's fault events (interface/events.py) on ``/rcac/events``.

    Dropped inputs are rate-limited to one log line and one event per reason per
    EVENT_INTERVAL_S (each carries the exact count so far); state changes (a peer silent or
    back, a fault that ends the run) always go out.
    """

    def __init__(self, node: Node, topic: str = run_topics.EVENTS):
        self._node = node
        self._publisher = node.create_publisher(String, topic, EVENT_QOS)
        self.counts: dict[str, int] = {}
        self._next_s: dict[str, float] = {}

    def report(self, fault: str, sample: int, detail: str, level: str = 'warning') -> None:
        """Always log and publish (a state change)."""
        self._emit(fault, sample, detail, level, self._count(fault))

    def dropped(self, reason: str, what: str, sample: int, detail: str = '') -> None:
        """A dropped input: counted; logged and published at most once per interval."""
        count = self._count(reason)
        now = time.monotonic()
        if now < self._next_s.get(reason, -math.inf):
            return
        self._next_s[reason] = now + EVENT_INTERVAL_S
        text = f'dropped {what} ({reason})' + (f': {detail}' if detail else '')
        self._emit(reason, sample, text, 'warning', count)

    def notices(self, notices: list[Notice], level: str = 'warning') -> None:
        """Report and clear the notices a protocol left (interface/protocol.py)."""
        while notices:
            notice = notices.pop(0)
            self.report(notice.fault, notice.sample, notice.detail, level)

    def _count(self, fault: str) -> int:
        count = self.counts[fault] = self.counts.get(fault, 0) + 1
        return count

    def _emit(self, fault: str, sample: int, detail: str, level: str, count: int) -> None:
        suffix = f' ({count} so far)' if count > 1 else ''
        text = f'{fault} at sample {sample}: {detail}{suffix}'
        logger = self._node.get_logger()
        # rclpy refuses one call site logging at several severities: one call per level
        if level == 'error':
            logger.error(text)
        elif level == 'info':
            logger.info(text)
        else:
            logger.warning(text)
        event = run_events.Event(self._node.get_name(), fault, int(sample), count, detail)
        message = String()
        message.data = event.to_json()
        try:
            self._publisher.publish(message)
        except Exception:  # the context is shutting down: the log line is there
            if self._node.context.ok():
                raise


class NewSubscriberWatch:
    """Whether a subscriber joined the topics of ``publishers`` since the last look: the resume
    handshake of the plant and the command. Two signs, either is enough: a new endpoint GID in
    the graph (a restarted node that replaces a dead one between two looks is seen too), and a
    publisher's matched-subscription count that grew. The graph can show a subscriber before
    its publisher is matched with it, and a volatile subscriber gets only what is published
    after the match: the count's rise comes at the match. Only called while the loop stands
    still."""

    def __init__(self, node: Node, publishers: Sequence):
        self._node = node
        self._publishers = tuple(publishers)
        self._known = self._gids()
        self._counts = self._matched()

    def _gids(self) -> set[tuple]:
        return {
            tuple(info.endpoint_gid)
            for publisher in self._publishers
            for info in self._node.get_subscriptions_info_by_topic(publisher.topic_name)
        }

    def _matched(self) -> tuple[int, ...]:
        return tuple(publisher.get_subscription_count() for publisher in self._publishers)

    def joined(self) -> bool:
        gids, counts = self._gids(), self._matched()
        grew = any(now > before for now, before in zip(counts, self._counts, strict=True))
        new = grew or bool(gids - self._known)
        self._known, self._counts = gids, counts
        return new
