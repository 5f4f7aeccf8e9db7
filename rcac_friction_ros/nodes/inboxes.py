"""Inboxes: raw subscriptions a node takes from when it is ready, not an executor per message."""

from __future__ import annotations

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

INBOX_SUFFIX = '_inbox'


def take_raw(subscription) -> tuple[bytes, dict] | None:
    """The next message of a raw ``subscription`` and its info (``received_timestamp``: ns on
    the system clock; ``publication_sequence_number``), or None when there is none.

    The one use of ``Subscription.handle.take_message``: rclpy has no public take outside an
    executor. test/test_rclpy_internals.py fails when rclpy changes it.
    """
    with subscription.handle:
        return subscription.handle.take_message(subscription.msg_type, True)


def inbox_node(node: Node) -> Node:
    """A companion node that no executor spins, for :class:`RawInbox` subscriptions (an
    executor would take their messages itself, one wake-up each). Same namespace and remaps;
    no parameter services, no /rosout, and ``use_sim_time`` off whatever the command line says
    (rclpy would give it a /clock subscription of its own: one more /clock subscriber, which
    the plant's discovery would count)."""
    return Node(
        node.get_name() + INBOX_SUFFIX,
        context=node.context,
        namespace=node.get_namespace(),
        start_parameter_services=False,
        enable_rosout=False,
        parameter_overrides=[Parameter('use_sim_time', value=False)],
    )


class RawInbox:
    """A raw subscription whose messages the node takes when it is ready for them, several at
    a time, instead of being woken for each (about 80 us of CPU per message woken for on a
    2-core VM, 15-40 us taken in batches: bench/bench_ros.py). The messages wait in the reader
    history (reliable, keep-last ``qos.depth``) meanwhile."""

    def __init__(self, owner: Node, msg_type, topic: str, qos: QoSProfile):
        self._owner = owner
        self.subscription = owner.create_subscription(
            msg_type, topic, _taken_by_the_inbox, qos, raw=True
        )

    def close(self) -> None:
        """Drop the subscription (what it still holds is lost)."""
        self._owner.destroy_subscription(self.subscription)

    @property
    def topic_name(self) -> str:
        return self.subscription.topic_name

    def get_publisher_count(self) -> int:
        return self.subscription.get_publisher_count()

    def take(self) -> bytes | None:
        """The next message's bytes, or None."""
        taken = take_raw(self.subscription)
        return None if taken is None else taken[0]

    def take_with_info(self) -> tuple[bytes, dict] | None:
        return take_raw(self.subscription)


class InboxOwner:
    """Mixin, before ``Node``, for a node that takes inputs through :class:`RawInbox` es:
    :meth:`inbox` makes one on the node's companion (:func:`inbox_node`, made at the first),
    which :meth:`destroy_node` destroys with the node."""

    _inbox_companion: Node | None = None

    def inbox(self, msg_type, topic: str, qos: QoSProfile) -> RawInbox:
        if self._inbox_companion is None:
            self._inbox_companion = inbox_node(self)
        return RawInbox(self._inbox_companion, msg_type, topic, qos)

    def destroy_node(self) -> None:
        if self._inbox_companion is not None:
            self._inbox_companion.destroy_node()
            self._inbox_companion = None
        super().destroy_node()


def _taken_by_the_inbox(_data: bytes) -> None:  # pragma: no cover - no executor spins it
    raise AssertionError('an inbox subscription is taken by its node, not by an executor')
