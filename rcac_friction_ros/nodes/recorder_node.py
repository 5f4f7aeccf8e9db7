"""``mcap_recorder``: record the run's topics into a rosbag2-compatible MCAP bag.

Subscribes raw (CDR bytes, no deserialisation) to every topic of ``topics`` (default: the table
of docs/ros_interface.md) and writes them to ``output``/ (``metadata.yaml`` + ``<output>_0.mcap``,
see :mod:`rcac_friction_ros.recording.writer`). Log and publish time of a message are its
receive time on the node's clock (realtime: the wall clock); under ``use_sim_time``
(lockstep: the recorded /clock sets the node's clock) the log time of a message stamped k h is
t0 + k h, t0 the wall clock at the first message (the ``log_time`` record), its publish time
t0 + its receive time on the sim clock, so the bag starts at the run's date on Foxglove's
timeline with every sample where its stamp puts it; analysis uses the header stamps (k h,
never offset). Topics the
run's timing mode does not publish (/clock in realtime, /plant/timing in lockstep) are not
waited for. The scenario parameters (the same ``--params-file`` as the other nodes), the package
version and the start time go into the file's metadata records.

The subscription callback only appends (topic, bytes, receive time) to a list; the main loop
writes the list out after every ``spin_once`` and counts, from the stamps, gaps and duplicates
of the per-sample topics (bounded by the run's n_samples: a stamp outside the run is counted,
never sized from). The file survives a SIGKILL: the writer closes the chunk being filled at
least every ``flush_period_s`` (default 0.5 s) and writes through to the OS, so after a kill at
any moment the file holds what was received until about ``flush_period_s`` before it, and
``rcac-recover`` rewrites it as a complete bag (``fsync``: on disk as well, for power loss).
/rcac/events (fault events) is recorded but not waited for: nodes publish there only on a fault;
nor are /rcac/changes (the changes of the world the nodes applied; subscribed transient local,
so a change published before the subscription matched is recorded too) and /diagnostics (node
health, once a second, recorded like events).

SIGINT / SIGTERM / SIGHUP stop the loop: the messages already received are taken and written,
the file is finished (summary, index, metadata.yaml) and the drops are reported. Exit 0, or
RECORDING_INCOMPLETE (6, interface/exit_codes.py) with one warning line when samples are
missing on a per-sample topic before its last message (or anywhere, once the run reached its
last sample): lost by the recorder, or never published (stamps cannot tell them apart). Bad
parameters (``topics:=[]``, an invalid topic name) give one fatal line and exit 1. The node
installs its own signal handlers (rclpy's are off) so that a signal never interrupts the MCAP
writer half-way through a record, and stops when run_experiment.sh (its supervisor) is gone.
"""

from __future__ import annotations

import json
import time
from datetime import UTC, datetime
from pathlib import Path

from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from .. import __version__
from ..core import loop
from ..core.config import Scenario
from ..core.loop import NS_PER_S
from ..interface import exit_codes
from ..interface.cdr import STAMP_FIRST_TYPES, leading_time_ns
from ..interface.topics import (
    CHANGES,
    CLOCK,
    DATA_QOS_DEPTH,
    DIAGNOSTICS,
    EVENTS,
    MEASUREMENT,
    TRANSIENT_LOCAL,
    TopicSpec,
    message_definition,
    qos_dict,
    type_hash,
)
from ..recording.integrity import SampleTracker
from ..recording.metadata import (
    ARRAY_FIELDS_RECORD,
    INFO_RECORD,
    SCENARIO_RECORD,
    SUMMARY_RECORD,
    RecordingError,
    array_fields_record,
    info_record,
    scenario_record,
)
from ..recording.writer import RunWriter
from . import (
    declarations,
    inboxes,
    messages,
    node_main,
    parameters,
    ros_topics,
    sim_clock,
    spinning,
)

SIM_TIME_ORIGIN = (
    'the wall clock (ns since the epoch) at the first message; the stamps and receive times '
    'are sim time'
)
WALL_CLOCK_ORIGIN = 'none: the receive times are the wall clock already'

NODE = declarations.RECORDER
NODE_NAME = NODE.name

# recorded, not waited for: events come only on a fault, changes only with a changing world;
# /diagnostics may be off (diagnostics_period_s 0) or come from other nodes
NOT_AWAITED = frozenset((EVENTS, CHANGES, DIAGNOSTICS))
PUBLISHER_CHECK_S = 0.1  # while waiting for publishers, look this often
DRAIN_EMPTY_TAKES = 2  # draining ends after this many takes in a row without a message


def subscription_qos(spec: TopicSpec) -> QoSProfile:
    """Reliable, keep-last, at least the data depth; volatile (compatible with every offer),
    or transient local for a topic whose publishers keep what a late subscriber missed
    (/rcac/changes)."""
    transient = spec.durability == TRANSIENT_LOCAL
    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        history=HistoryPolicy.KEEP_LAST,
        depth=max(spec.depth, DATA_QOS_DEPTH),
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


def _policy_name(policy_class, value) -> str:
    """A policy (enum or its int) as rosbag2 writes it: ``keep_last``, ``reliable``..."""
    try:
        return policy_class(int(value)).name.lower()
    except ValueError:
        return 'unknown'


def offered_qos(node: Node, topic: str) -> list[dict]:
    """The QoS profiles the publishers of ``topic`` offer, as rosbag2 records them."""
    profiles = []
    for info in node.get_publishers_info_by_topic(topic):
        qos = info.qos_profile
        profiles.append(
            qos_dict(
                history=_policy_name(HistoryPolicy, qos.history),
                depth=qos.depth,
                reliability=_policy_name(ReliabilityPolicy, qos.reliability),
                durability=_policy_name(DurabilityPolicy, qos.durability),
                deadline_ns=qos.deadline.nanoseconds,
                lifespan_ns=qos.lifespan.nanoseconds,
                liveliness=_policy_name(LivelinessPolicy, qos.liveliness),
                liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
                avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
            )
        )
    return profiles


class RecorderNode(inboxes.InboxOwner, Node):
    """The recorder; :meth:`run` records until ``stop`` is set, then finishes the file."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        params = parameters.declare_node_parameters(self, NODE.parameters)
        self._params = params
        self._topics = parameters.declare_topics(
            self, NODE.parameter(declarations.TOPICS_PARAMETER)
        )
        self._scenario = self._declare_scenario(params['duration_s'])
        self._sample_period_ns = (
            loop.sample_period_ns(self._scenario.plant.sample_period_s)
            if self._scenario is not None
            else None
        )
        output = params['output'] or datetime.now(UTC).strftime('rcac_run_%Y%m%d_%H%M%S')
        sim_time = self.get_parameter('use_sim_time').value
        self._writer = RunWriter(
            Path(output).expanduser(),
            compression=params['compression'],
            chunk_size_bytes=params['chunk_size_bytes'],
            custom_data=self._custom_data(),
            flush_period_s=params['flush_period_s'],
            fsync=params['fsync'],
            # sim time: log time = t0 (the wall clock at the first message) + the stamp k h,
            # so the bag starts at the run's date on a timeline (recording/writer.py)
            log_time_offset=time.time_ns if sim_time else 0,
            log_time_origin=SIM_TIME_ORIGIN if sim_time else WALL_CLOCK_ORIGIN,
            stamp_grid=(
                (self._sample_period_ns, self._scenario.n_samples)
                if sim_time and self._scenario is not None
                else None
            ),
        ).open()
        self._take_period_s = min(params['take_period_s'], params['flush_period_s'])
        self._writer.add_metadata(
            INFO_RECORD,
            info_record(
                self._scenario,
                writer=self.get_fully_qualified_name(),
                clock='sim' if sim_time else 'ros',
                start_time_ns=time.time_ns(),
            ),
        )
        if self._scenario is not None:
            self._writer.add_metadata(SCENARIO_RECORD, scenario_record(self._scenario))
            self._writer.add_metadata(
                ARRAY_FIELDS_RECORD,
                array_fields_record(
                    self._scenario.controller.record_labels(),
                    [spec.name for spec in self._topics],
                ),
            )

        self._receive_clock = self.get_clock()
        # lockstep: the receive clock follows the recorded /clock instead of a second /clock
        # subscription of rclpy's own, which would also count as one more subscriber
        self._clock_index = next(
            (index for index, spec in enumerate(self._topics) if spec.name == CLOCK), None
        )
        self._set_sim_time = None if self._clock_index is None else sim_clock.own_sim_clock(self)
        self._mode = declarations.LOCKSTEP if sim_time else declarations.REALTIME
        # the receive time (ns) without an rclpy Time per message: the last /clock recorded
        # before it (sim time, owned above), or the system time at which the middleware
        # received it (what ROS time is without use_sim_time)
        self._sim_now_ns = 0
        if self._set_sim_time is not None:
            self._receive_ns = lambda _received_ns: self._sim_now_ns
        elif not sim_time:
            self._receive_ns = lambda received_ns: received_ns
        else:
            self._receive_ns = lambda _received_ns: self._receive_clock.now().nanoseconds
        self._pending: list[tuple[int, bytes, int]] = []
        n_samples = self._scenario.n_samples if self._scenario is not None else 0
        self._trackers = {
            spec.name: SampleTracker(spec.name, n_samples)
            for spec in self._topics
            if spec.per_sample
            and spec.published_in(self._mode)
            and spec.msgtype in STAMP_FIRST_TYPES | {'rosgraph_msgs/msg/Clock'}
        }
        self._received = dict.fromkeys((spec.name for spec in self._topics), 0)
        for spec in self._topics:  # the type store's first use costs 0.1-1 s of CPU: not at
            message_definition(spec.msgtype)  # the first message, when a stall would fill
            type_hash(spec.msgtype)  # the subscriptions' queues
        # taken every take_period_s, not by an executor callback per message (inboxes.RawInbox)
        self._inboxes = [
            self.inbox(
                ros_topics.message_class(spec.msgtype),
                spec.name,
                subscription_qos(spec),
            )
            for spec in self._topics
        ]
        self._publisher_wait = spinning.Deadline(params['publisher_wait_timeout_s'])
        self._waiting_for_publishers = True
        self._publisher_check = spinning.Deadline(0.0)
        self.get_logger().info(
            f'recording {len(self._topics)} topics to {self._writer.mcap_path}'
            + ('' if self._scenario is None else f' (scenario {self._scenario.name})')
        )
        node_main.report_ready(self)

    # ------------------------------------------------------------------------- parameters

    def _declare_scenario(self, duration_s: float) -> Scenario | None:
        scenario = parameters.declare_scenario(self, duration_s, required=False)
        if scenario is None:
            self.get_logger().warning(
                'no scenario parameters (start with --params-file config/<scenario>.yaml): '
                'the recording has no scenario record and rcac-analyze cannot read it'
            )
        return scenario

    def _custom_data(self) -> dict[str, str]:
        data = {'rcac_friction_ros.version': __version__}
        if self._scenario is not None:
            data['rcac_friction_ros.scenario'] = self._scenario.name
        return data

    # -------------------------------------------------------------------------- recording

    def _take(self) -> int:
        """Take what every topic received since the last take, in the order the middleware
        received it (its receive stamps), as if each had been delivered on arrival."""
        batch = []
        for index, inbox in enumerate(self._inboxes):
            while (taken := inbox.take_with_info()) is not None:
                data, info = taken
                batch.append((info['received_timestamp'], index, data))
        batch.sort(key=lambda item: item[0])
        for received_ns, index, data in batch:
            self._on_message(index, data, received_ns)
        return len(batch)

    def _on_message(self, index: int, data: bytes, received_ns: int) -> None:
        """Keep the bytes and the receive time (``received_ns``: the middleware's, system
        clock), nothing else."""
        if index == self._clock_index and self._set_sim_time is not None:
            try:
                sec, nanosec = messages.read_clock(data)
            except messages.MalformedMessageError:
                sec = None  # recorded as it came; the clock goes on from the last good one
            if sec is not None:
                self._set_sim_time(sec, nanosec)
                self._sim_now_ns = sec * NS_PER_S + nanosec
        self._pending.append((index, data, self._receive_ns(received_ns)))

    def _write_pending(self) -> int:
        """Write what the callbacks collected; returns the number of messages written."""
        batch, self._pending = self._pending, []
        for index, data, received_ns in batch:
            spec = self._topics[index]
            if not self._writer.has_topic(spec.name):
                self._writer.add_topic(spec, offered_qos(self, spec.name))
            self._writer.write(spec.name, data, received_ns)
            self._received[spec.name] += 1
            tracker = self._trackers.get(spec.name)
            if tracker is not None and self._sample_period_ns is not None:
                stamp = leading_time_ns(data)
                if stamp is not None:
                    tracker.add_stamp(stamp, self._sample_period_ns)
        return len(batch)

    def _check_publishers(self) -> None:
        """Until every topic has a publisher or the wait is over; log the missing ones."""
        missing = [
            spec.name
            for spec in self._topics
            if spec.published_in(self._mode)
            and spec.name not in NOT_AWAITED
            and self.count_publishers(spec.name) == 0
        ]
        if not missing:
            self.get_logger().info(
                f'every topic of a {self._mode} run has a publisher '
                f'(after {self._publisher_wait.elapsed_s():.2f} s)'
            )
            self._waiting_for_publishers = False
        elif self._publisher_wait.expired():
            self.get_logger().warning(
                f'no publisher after {self._publisher_wait.duration_s:.1f} s on: '
                + ', '.join(missing)
                + f' ({self._mode}; still subscribed: recorded if they appear)'
            )
            self._waiting_for_publishers = False

    def run(self) -> int:
        """Record until a signal or a vanished supervisor (:func:`startup.stop_requested`) or
        the context shuts down; finish; the exit status (0, or RECORDING_INCOMPLETE if
        messages were lost)."""
        try:
            spinning.spin_polled(self, self._record)  # supervisor gone: as a signal
            self._drain()
        except ExternalShutdownException:
            pass
        finally:
            lost = self.finish()
        return exit_codes.RECORDING_INCOMPLETE if lost else exit_codes.OK

    def _record(self) -> float:
        """One take: write it, flush the chunk when due, look for publishers; the time to the
        next take (s)."""
        self._take()
        self._write_pending()
        self._writer.flush_if_due()
        if self._waiting_for_publishers and self._publisher_check.expired():
            self._check_publishers()
            self._publisher_check = spinning.Deadline(PUBLISHER_CHECK_S)
        return self._take_period_s

    def _drain(self) -> None:
        """Take the messages already received: until DRAIN_EMPTY_TAKES takes in a row bring
        none (publishers that go on publishing do not keep the recorder alive), at most
        ``drain_timeout_s``."""
        deadline = spinning.Deadline(self._params['drain_timeout_s'])
        empty = 0
        while self.context.ok() and not deadline.expired() and empty < DRAIN_EMPTY_TAKES:
            self._take()
            empty = 0 if self._write_pending() else empty + 1

    # ----------------------------------------------------------------------------- finish

    def destroy_node(self) -> None:
        self.finish()  # the file complete however the node ends (node_main.run_node destroys it)
        super().destroy_node()

    def _extent(self) -> int | None:
        """Samples 0 .. last k of /plant/measurement (the run's extent), None without any."""
        if MEASUREMENT not in self._trackers:
            return None
        last = self._trackers[MEASUREMENT].last_sample()
        return None if last is None else last + 1

    def drop_report(self) -> dict[str, dict]:
        """Per topic: messages, and for per-sample topics the missing samples against 0 ..
        last k of /plant/measurement (the run's extent), gaps, duplicates, stamps off the grid
        or outside the run's n_samples."""
        extent = self._extent()
        report = {}
        for spec in self._topics:
            entry = {'messages': self._received[spec.name]}
            tracker = self._trackers.get(spec.name)
            if tracker is not None and self._sample_period_ns is not None:
                entry.update(tracker.summary(extent).as_dict())
            report[spec.name] = entry
        return report

    def lost(self, report: dict[str, dict]) -> dict[str, int]:
        """Per-sample topic -> samples lost: missing before the topic's own last message (a
        gap), or missing anywhere once the run reached its last sample (n_samples)."""
        run_ended = self._scenario is not None and self._extent() == self._scenario.n_samples
        key = 'missing' if run_ended else 'gaps'
        return {name: entry[key] for name, entry in report.items() if entry.get(key)}

    def finish(self) -> int:
        """Finish the file (idempotent): every topic registered, summary record, index;
        returns the number of samples lost (see :meth:`lost`), 0 when already finished."""
        if not self._writer.is_open:
            return 0
        self._write_pending()
        for spec in self._topics:
            if not self._writer.has_topic(spec.name):
                self._writer.add_topic(spec, offered_qos(self, spec.name) or None)
        report = self.drop_report()
        drops = sum(entry.get('missing', 0) for entry in report.values())
        duplicates = sum(entry.get('duplicates', 0) for entry in report.values())
        lost = self.lost(report)
        self._writer.add_metadata(
            SUMMARY_RECORD,
            {
                'finished': 'true',
                'finished_time_ns': str(time.time_ns()),
                'missing_total': str(drops),
                'lost_total': str(sum(lost.values())),
                'duplicates_total': str(duplicates),
                'topics': json.dumps(report),
            },
        )
        summary = self._writer.finish()
        logger = self.get_logger()
        for name, entry in report.items():
            line = f'{name}: {entry["messages"]} messages'
            if 'missing' in entry:
                line += f', {entry["missing"]} missing, {entry["duplicates"]} duplicates'
                others = {
                    reason: count
                    for reason, count in entry['dropped'].items()
                    if reason != 'duplicate'
                }
                if others:
                    line += ', ' + ', '.join(f'{count} {why}' for why, count in others.items())
            logger.info(line)
        text = (
            f'wrote {summary.message_count} messages to {summary.mcap_path}: '
            f'{drops} missing, {duplicates} duplicate samples'
        )
        (logger.warning if drops or duplicates else logger.info)(text)
        if lost:
            logger.warning(
                f'recording incomplete: {sum(lost.values())} samples missing ('
                + ', '.join(f'{name} {count}' for name, count in lost.items())
                + '; lost, or never published): exit status '
                + str(exit_codes.RECORDING_INCOMPLETE)
            )
        return sum(lost.values())


def main(args=None) -> int:
    """Console script ``mcap_recorder``: record until SIGINT / SIGTERM / SIGHUP; the exit code
    (interface/exit_codes.py). The stop handlers (node_main.run_node) only request the stop, so a
    signal never interrupts the MCAP writer mid-record; the file is finished when the node is
    destroyed, also when the stop came before the recording started."""
    return node_main.run_node(NODE_NAME, RecorderNode, args, fatal=(RecordingError,))


if __name__ == '__main__':
    raise SystemExit(main())
