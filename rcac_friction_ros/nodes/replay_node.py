"""``mcap_replay``: publish a recording back onto its topics, rosbag2-style.

Messages go out as recorded (raw CDR bytes) in log-time order, with the recorded spacing of log
times divided by ``rate``, or back to back with ``as_fast_as_possible``. ``topics`` selects
topics (default all); ``publish_clock`` publishes ``/clock`` with each new log time, less the
recording's log-time offset (its ``log_time`` metadata record: a lockstep bag's log times are
t0 + k h, the /clock is k h, as recorded), before the messages that carry it (the recorded
/clock is then not replayed). The pacing uses differences of log times only. Publishers
offer the QoS recorded for the topic. Before the first message the node waits until every
replayed topic has ``wait_for_subscribers`` subscribers (or fails after
``subscriber_wait_timeout_s``).

As fast as possible means back to back, without flow control (as ``ros2 bag play``): a
keep-last subscriber that takes messages more slowly than they arrive loses the oldest beyond
its depth, so give it the depth it needs. (Waiting for acknowledgements in between would
throttle the replay to one batch per DDS heartbeat period, about 3 s with Fast DDS defaults.)

After the last message the node waits until the subscribers have acknowledged everything (at
most ``ack_timeout_s``), so messages lost on the way can still be repaired, then exits 0. With
Fast DDS a reader acknowledges only when a heartbeat asks (every 3 s), so a clean run waits up
to 3 s, and a repair (heartbeat, resend, the next heartbeat) up to 6 s: on a loaded machine a
burst of 900 messages lost its last 195-387 to a subscriber in 3 of 15 runs, not repaired
within the old 5 s. The default, 15 s, covers two repairs in a row.

The bag is checked before the first message (every chunk against its CRC): a file that is not
a recording, is damaged, or has a bad metadata.yaml gives one fatal line naming the file and
exit 2 (USAGE); an unfinished one (a killed recorder) is replayed as far as it is intact, with
a warning naming ``rcac-recover``, which makes it a complete bag.
"""

from __future__ import annotations

import time

from builtin_interfaces.msg import Time
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from ..core.loop import split_ns
from ..interface import exit_codes
from ..interface.topics import CLOCK, CLOCK_QOS_DEPTH, DATA_QOS_DEPTH
from ..recording.metadata import RecordingError
from ..recording.reader import (
    iter_messages,
    locate_recording,
    recording_topics,
    scan_recording,
    scanned_log_time_offset_ns,
)
from . import declarations, node_main, parameter_spec, parameters, ros_topics, spinning, startup

NODE = declarations.REPLAY
NODE_NAME = NODE.name
TOPICS_PARAMETER = declarations.TOPICS_PARAMETER
SLICE_S = 0.05  # longest uninterrupted wait: shutdown is noticed within this


_RELIABILITY = {
    'reliable': ReliabilityPolicy.RELIABLE,
    'best_effort': ReliabilityPolicy.BEST_EFFORT,
}
_DURABILITY = {
    'volatile': DurabilityPolicy.VOLATILE,
    'transient_local': DurabilityPolicy.TRANSIENT_LOCAL,
}


def replay_qos(offered: tuple[dict, ...], default_depth: int = DATA_QOS_DEPTH) -> QoSProfile:
    """The publisher profile for a topic recorded with ``offered`` profiles (rosbag2 YAML):
    the first one's reliability and durability, keep-last with its depth (``default_depth``
    when the recorded history is unknown, as rmw reports it for remote publishers)."""
    profile = offered[0] if offered else {}
    depth = profile.get('depth') or 0
    if profile.get('history') != 'keep_last' or depth < 1:
        depth = default_depth
    return QoSProfile(
        reliability=_RELIABILITY.get(profile.get('reliability'), ReliabilityPolicy.RELIABLE),
        history=HistoryPolicy.KEEP_LAST,
        depth=int(depth),
        durability=_DURABILITY.get(profile.get('durability'), DurabilityPolicy.VOLATILE),
    )


def _time(nanoseconds: int) -> Time:
    sec, nanosec = split_ns(int(nanoseconds))
    return Time(sec=sec, nanosec=nanosec)


class ReplayNode(Node):
    """The player; :meth:`run` waits for subscribers, publishes everything, returns 0."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        params = parameters.declare_node_parameters(self, NODE.parameters)
        self._params = params
        self._topic_publishers = {}
        self._clock_pub = None
        self.published = {}
        bag, note = locate_recording(params['bag'])
        if note:
            self.get_logger().info(note)
        try:
            self._scans = scan_recording(bag)
        except RecordingError as error:  # run() says why and returns USAGE
            self._bag_error = f'{NODE_NAME}: bag: {error}'
            return
        self._bag_error = ''
        self._clock_offset_ns = scanned_log_time_offset_ns(self._scans)  # /clock = log - this
        for scan in self._scans:
            if not scan.readable_as_is:
                self.get_logger().warning(
                    f'{scan.path}: {scan.state} recording ({scan.problem}): replaying what is '
                    f'intact; rcac-recover {bag} writes a complete bag'
                )
        catalog = recording_topics(self._scans)
        selected = self._declare_topics(catalog)
        if params['publish_clock'] and CLOCK in selected:
            selected.remove(CLOCK)
            self.get_logger().info('publish_clock: the recorded /clock is not replayed')
        for name in selected:
            info = catalog[name]
            depth = CLOCK_QOS_DEPTH if name == CLOCK else DATA_QOS_DEPTH
            self._topic_publishers[name] = self.create_publisher(
                ros_topics.message_class(info.msgtype), name, replay_qos(info.offered_qos, depth)
            )
        if params['publish_clock']:
            self._clock_pub = self.create_publisher(
                Clock,
                CLOCK,
                QoSProfile(
                    reliability=ReliabilityPolicy.RELIABLE,
                    history=HistoryPolicy.KEEP_LAST,
                    depth=CLOCK_QOS_DEPTH,
                ),
            )
        self._message_count = sum(catalog[name].message_count for name in selected)
        self.published = dict.fromkeys(self._topic_publishers, 0)
        self.get_logger().info(
            f'replaying {self._message_count} messages on {len(selected)} topics from '
            f'{bag} ('
            + (
                'as fast as possible'
                if params['as_fast_as_possible']
                else f'rate {params["rate"]}'
            )
            + ')'
        )
        node_main.report_ready(self)

    def _declare_topics(self, catalog) -> list[str]:
        declared = NODE.parameter(TOPICS_PARAMETER)
        descriptor = ParameterDescriptor(
            name=TOPICS_PARAMETER,
            description=declared.description,
            additional_constraints=f'allowed: {declared.allowed}',
            read_only=True,
        )
        try:
            self.declare_parameter(TOPICS_PARAMETER, Parameter.Type.STRING_ARRAY, descriptor)
            wanted = list(self.get_parameter(TOPICS_PARAMETER).value)
        except ParameterUninitializedException:
            wanted = []
        except InvalidParameterTypeException as error:
            raise parameter_spec.NodeParameterError(
                f'{NODE_NAME}: {TOPICS_PARAMETER} is invalid: allowed a list of topic names',
                TOPICS_PARAMETER,
            ) from error
        wanted = [name for name in wanted if name]
        unknown = [name for name in wanted if name not in catalog]
        if unknown:
            raise parameter_spec.NodeParameterError(
                f'{NODE_NAME}: {TOPICS_PARAMETER}: {", ".join(unknown)} not recorded: allowed '
                + ', '.join(sorted(catalog)),
                TOPICS_PARAMETER,
            )
        return wanted or sorted(catalog)

    # ------------------------------------------------------------------------------- run

    def _sleep_until(self, target_s: float) -> bool:
        """Wait until time.monotonic() >= target_s; False if asked to stop first."""
        while not self._stopping():
            remaining = target_s - time.monotonic()
            if remaining <= 0.0:
                return True
            time.sleep(min(remaining, SLICE_S))
        return False

    def _wait_for_subscribers(self) -> bool:
        needed = self._params['wait_for_subscribers']
        if needed == 0:
            return True
        deadline = spinning.Deadline(self._params['subscriber_wait_timeout_s'])
        while not self._stopping():
            short = [
                name
                for name, publisher in self._topic_publishers.items()
                if publisher.get_subscription_count() < needed
            ]
            if not short:
                self.get_logger().info(
                    f'{needed} subscriber(s) on every topic after {deadline.elapsed_s():.2f} s'
                )
                return True
            if deadline.expired():
                self.get_logger().error(
                    f'fewer than {needed} subscriber(s) after {deadline.duration_s:.1f} s on: '
                    + ', '.join(short)
                )
                return False
            self._sleep_until(time.monotonic() + 0.01)
        return False

    def _acknowledged(self, publisher) -> bool:
        return publisher.wait_for_all_acked(Duration(seconds=self._params['ack_timeout_s']))

    def _stopping(self) -> bool:
        """A signal (the stop handlers of node_main.run_node) or the context's shutdown."""
        return startup.stop_requested() or not self.context.ok()

    def run(self) -> int:
        if self._bag_error:
            self.get_logger().fatal(self._bag_error)
            return exit_codes.USAGE
        if not self._wait_for_subscribers():  # a timeout, or a stop while waiting
            return exit_codes.OK if self._stopping() else exit_codes.FAILURE
        fast = self._params['as_fast_as_possible']
        rate = self._params['rate']
        start_s = time.monotonic()
        first_ns = last_clock_ns = None
        for topic, log_time_ns, data in iter_messages(
            self._scans, topics=list(self._topic_publishers)
        ):
            if self._stopping():
                break
            if first_ns is None:
                first_ns, start_s = log_time_ns, time.monotonic()
            if not fast:
                target_s = start_s + (log_time_ns - first_ns) / 1e9 / rate
                if not self._sleep_until(target_s):
                    break
            if self._clock_pub is not None and log_time_ns != last_clock_ns:
                self._clock_pub.publish(Clock(clock=_time(log_time_ns - self._clock_offset_ns)))
                last_clock_ns = log_time_ns
            self._topic_publishers[topic].publish(data)
            self.published[topic] += 1
        elapsed_s = time.monotonic() - start_s
        for topic, publisher in self._topic_publishers.items():
            if not self._stopping() and not self._acknowledged(publisher):
                self.get_logger().warning(f'{topic}: not every message acknowledged')
        total = sum(self.published.values())
        speed = f', {total / elapsed_s:.0f} messages/s' if elapsed_s > 0 and total else ''
        self.get_logger().info(f'published {total} messages in {elapsed_s:.3f} s{speed}')
        return exit_codes.OK


def main(args=None) -> int:
    """Console script ``mcap_replay``: replay a recording; the exit code (a bad bag: 2)."""
    return node_main.run_node(NODE_NAME, ReplayNode, args)


__all__ = ['ReplayNode', 'main', 'replay_qos']

if __name__ == '__main__':
    raise SystemExit(main())
