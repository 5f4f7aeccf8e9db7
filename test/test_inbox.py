"""inboxes.RawInbox / inboxes.take_raw: messages taken by the node, in batches, not by an executor.

``take_raw`` is the package's one use of rclpy's subscription handle outside an executor
(``Subscription.handle.take_message``); these tests fail when rclpy changes it.
"""

import time

import pytest
from conftest import allocate_domain_id
from geometry_msgs.msg import PointStamped
from rclpy.serialization import deserialize_message, serialize_message

from rcac_friction_ros.nodes import inboxes, ros_topics, spinning

MATCH_TIMEOUT_S = 10.0  # discovery on one machine takes well under a second
DELIVERY_TIMEOUT_S = 5.0


@pytest.fixture
def graph():
    from ros_harness import Graph

    graph = Graph(allocate_domain_id())
    try:
        yield graph
    finally:
        graph.close()


def _point(k: int) -> bytes:
    message = PointStamped()
    message.header.stamp.sec = k
    message.point.x = float(k)
    return serialize_message(message)


def test_an_inbox_takes_every_message_in_order_with_its_receive_time_and_sequence(graph):
    inbox_node = inboxes.inbox_node(graph.node)
    try:
        inbox = inboxes.RawInbox(inbox_node, PointStamped, '/inbox_test', ros_topics.DATA_QOS)
        publisher = graph.node.create_publisher(PointStamped, '/inbox_test', ros_topics.DATA_QOS)
        graph.spin_until(
            lambda: publisher.get_subscription_count() == 1 and inbox.get_publisher_count() == 1,
            MATCH_TIMEOUT_S,
            'the inbox to match',
        )
        assert inbox_node.get_name() == 'test_graph' + inboxes.INBOX_SUFFIX
        assert inbox.take() is None  # nothing yet
        before_ns = time.time_ns()
        for k in range(300):  # a burst: the reader history holds them until taken
            publisher.publish(_point(k))
        taken = []
        deadline = spinning.Deadline(DELIVERY_TIMEOUT_S)
        while len(taken) < 300 and not deadline.expired():
            item = inbox.take_with_info()
            if item is None:
                graph.executor.spin_once(timeout_sec=0.001)  # never takes the inbox's
                continue
            taken.append(item)
        assert [deserialize_message(data, PointStamped).point.x for data, _ in taken] == [
            float(k) for k in range(300)
        ]
        sequence = [info['publication_sequence_number'] for _, info in taken]
        assert sequence == list(range(sequence[0], sequence[0] + 300))
        received_ns = [info['received_timestamp'] for _, info in taken]
        assert received_ns == sorted(received_ns)
        # the middleware's receive stamp is the system clock, as time.time_ns
        assert before_ns <= received_ns[0] <= received_ns[-1] <= time.time_ns()
        assert inbox.take() is None
    finally:
        inbox_node.destroy_node()


def test_sleep_until_waits_for_the_deadline_and_no_longer_than_asked():
    for spin_s in (0.0, 0.0002):
        start = time.monotonic()
        spinning.sleep_until(start + 0.005, spin_s)
        elapsed = time.monotonic() - start
        assert elapsed >= 0.005
        assert elapsed < 0.5  # a loaded machine may be late, never by the whole wait again
    start = time.monotonic()
    spinning.sleep_until(start - 1.0)  # in the past: returns at once
    assert time.monotonic() - start < 0.5
