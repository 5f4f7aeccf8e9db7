"""``command_generator``: the position command r(k) as a ROS 2 node.

Publishes ``/command/reference`` (geometry_msgs/PointStamped, stamp k h, ``point.x`` = r(k) in
m) from :meth:`~rcac_friction_ros.core.commands.CommandConfig.at_sample`, the arithmetic of the
offline engine.

- ``lockstep``: r(k) is published ahead of need, up to ``lead_samples`` beyond the last /clock
  seen (r(0) .. r(lead_samples - 1) before the first), so r(k) is already at the controller when
  measurement(k) arrives.
- ``realtime``: r(k) is published ahead of the wall clock (k h from the first sample), up to
  ``lead_samples`` beyond the sample that is due; the controller takes r(k) by its stamp.

Either way the node works in bursts: every ``publish_period_s`` it takes the /clock messages
received meanwhile (lockstep; inboxes.RawInbox, no wake-up per sample) and publishes what is
called for, so neither it nor its subscribers are woken once per sample.

Before the first sample the node waits until the reference topic has
``expected_reference_subscribers`` subscribers (controller + recorder), so none is lost.

Lockstep: a /clock that is malformed, off the k h grid, beyond the run or not the next sample
is dropped, counted and reported (``/rcac/events``). A restarted command joins a run under
way at the first /clock it sees, and a repeated /clock (the plant's resume handshake, when a
restarted controller or command subscribes) has the references from that sample on published
again; so does a subscriber that joins the reference topic while no /clock comes.

A world that changes mid-run (core/events.py): a ``command.*`` change, scheduled
(``scenario.events``) or live (its settable parameters, nodes/live_changes.py), holds for r(k)
from the first sample k published after it is due (a scheduled one: its own sample; a live
one: the next sample not yet published, up to ``lead_samples`` ahead of the loop); each is
published on ``/rcac/changes``.
"""

from __future__ import annotations

import bisect
import time

from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from ..core import events as world_events
from ..core import kernels, loop
from ..core.commands import command_sample
from ..interface import cdr, events, exit_codes
from ..interface import topics as run_topics
from ..interface.changes import ChangeSchedule
from ..interface.protocol import ClockFollower
from . import (
    declarations,
    faults,
    inboxes,
    live_changes,
    messages,
    node_main,
    parameters,
    ros_topics,
    sim_clock,
    spinning,
)

NODE = declarations.COMMAND
NODE_NAME = NODE.name
WAITING_NOTICE_S = 5.0


class CommandNode(inboxes.InboxOwner, Node):
    """The command generator; :meth:`run` spins it until SIGINT / SIGTERM."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        params = parameters.declare_node_parameters(self, NODE.parameters)
        self._params = params
        owner = world_events.COMMAND
        scenario = parameters.declare_scenario(self, params['duration_s'], settable=owner)
        # CommandConfig.at_sample's arithmetic, with its coefficient vector built once per
        # command: r(k) from the segment whose first sample is the last <= k
        self._segment_starts = [0]
        self._segments = [scenario.command.coefficients()]
        # lockstep: the /clock taken below also drives the node clock (sim_clock.own_sim_clock);
        # rclpy's own /clock subscription is dropped before the compile (the plant counts them)
        lockstep = params['mode'] == declarations.LOCKSTEP
        self._set_sim_time = sim_clock.own_sim_clock(self) if lockstep else None
        # compiled (or loaded from numba's cache) before the node shows itself to its peers
        kernels_s = node_main.compile_kernels(self, lambda: kernels.command_kernels(scenario))
        self._h = scenario.plant.sample_period_s
        self._period_ns = loop.sample_period_ns(self._h)
        self._n = scenario.n_samples
        self._lockstep = params['mode'] == declarations.LOCKSTEP
        self._lead = params['lead_samples']
        self._publisher = self.create_publisher(
            PointStamped, params['reference_topic'], ros_topics.DATA_QOS
        )
        self._clock_inbox = None
        if self._lockstep:
            self._clock_inbox = self.inbox(Clock, run_topics.CLOCK, ros_topics.CLOCK_QOS)
        self._period_s = params['publish_period_s']
        self._reference_wire = cdr.PointStampedEncoder(params['reference_frame_id'])  # cdr.py
        self._faults = faults.FaultReporter(self, params['events_topic'])
        self._changes = ChangeSchedule(scenario, owner, self.get_name())
        self._live = live_changes.LiveChanges(
            self,
            self._changes,
            params['changes_topic'],
            self._faults,
            parameters.settable_keys(owner, scenario.plant.n_masses),
            self._last_published,
        )
        self._newest = -1  # the newest sample published
        # lockstep: which references each /clock calls for (interface/protocol.py)
        self._clock_follower = ClockFollower(self._n, self._period_ns, self._lead)
        self._new_subscribers = None  # lockstep: faults.NewSubscriberWatch once ready
        self._next_k = 0  # realtime: the next sample to publish
        self._ready = False
        self._start_s = 0.0
        self._waiting = spinning.Deadline(WAITING_NOTICE_S)
        self._noticed_waiting = False
        self.get_logger().info(
            f'{scenario.name}: {scenario.command.kind} command, {self._n} samples, '
            f'{params["mode"]}'
        )
        node_main.report_ready(self, kernels_s)

    def run(self) -> int:
        """Spin until SIGINT / SIGTERM; exit code 0."""
        spinning.spin_polled(self, self.tick)
        return exit_codes.OK

    def tick(self) -> float:
        """Wait for the subscribers, then take the clocks (lockstep) and publish what is
        called for; the time to the next tick (s)."""
        if not self._ready:
            if not self._subscribers_ready():
                return 0.01
            self._start_s = time.monotonic()
            if self._lockstep:
                self._publish_clocked()
        if self._lockstep:
            self._take_clocks()
            return self._period_s
        if self._next_k >= self._n:
            return 0.1
        return self._realtime_tick()

    def _take_clocks(self) -> None:
        """Lockstep: every /clock received since the last look, in order; then one burst of
        what they call for. While no clock comes (the loop stands still), a subscriber that
        joins gets the references from the last clock on again (the plant's repeated /clock
        can reach this node before its publisher is matched with a restarted controller)."""
        take = self._clock_inbox.take
        taken = 0
        while (data := take()) is not None:
            self._on_clock(data)
            taken += 1
        if self._new_subscribers is None:
            self._new_subscribers = faults.NewSubscriberWatch(self, (self._publisher,))
        elif not taken and self._new_subscribers.joined():
            start = self._clock_follower.resend()
            self.get_logger().info(
                f'references from sample {start} on sent again (a new subscriber)'
            )
        self._publish_clocked()

    def _subscribers_ready(self) -> bool:
        count = self._publisher.get_subscription_count()
        expected = self._params['expected_reference_subscribers']
        self._ready = count >= expected
        if not self._ready and not self._noticed_waiting and self._waiting.expired():
            self._noticed_waiting = True
            self.get_logger().warning(
                f'still waiting for subscribers: {self._publisher.topic_name} has {count} of '
                f'{expected}'
            )
        return self._ready

    def _on_clock(self, data: bytes) -> None:
        """A rosgraph_msgs/Clock as CDR bytes (raw subscription)."""
        try:
            sec, nanosec = messages.read_clock(data)
        except messages.MalformedMessageError as error:
            self._drop(events.MALFORMED, -1, str(error))
            return
        stamp_ns = sec * loop.NS_PER_S + nanosec
        dropped = self._clock_follower.on_clock(stamp_ns)
        if dropped is not None:
            self._drop(dropped, stamp_ns, f'stamped {stamp_ns} ns')
            return
        if self._set_sim_time is not None:
            self._set_sim_time(sec, nanosec)

    def _drop(self, reason: str, stamp_ns: int, detail: str) -> None:
        self._faults.dropped(reason, 'a /clock', stamp_ns // self._period_ns, detail)

    def _publish_clocked(self) -> None:
        """Lockstep: publish what the clock calls for."""
        samples = self._clock_follower.to_publish()
        if samples:
            self._publish_samples(samples)
            self._clock_follower.published(samples[-1])

    def _realtime_tick(self) -> float:
        """Publish up to lead_samples beyond the sample due at start + k h; time to the next
        burst."""
        due = int((time.monotonic() - self._start_s) / self._h)
        self._publish_until(due + self._lead - 1)
        return self._period_s

    def _publish_until(self, last_k: int) -> None:
        """Realtime: publish r(next_k) .. r(last_k), never beyond the last sample of the run."""
        samples = range(self._next_k, min(last_k, self._n - 1) + 1)
        if samples:
            self._publish_samples(samples)
            self._next_k = samples[-1] + 1

    def _publish_samples(self, samples: range) -> None:
        encode, publish = self._reference_wire.encode, self._publisher.publish
        h, period_ns = self._h, self._period_ns
        coefficients = self._coefficients_at(samples[0])
        for k in samples:
            if k > self._newest:
                self._newest = k
                if k >= self._changes.next_sample:
                    self._apply_changes(k)
                    coefficients = self._segments[-1]
            elif k in self._segment_starts:  # a resend crosses a change
                coefficients = self._coefficients_at(k)
            publish(encode(loop.stamp_ns(k, period_ns), command_sample(coefficients, k, h)))

    def _coefficients_at(self, k: int):
        """The command coefficients of r(k) (core/commands.py)."""
        return self._segments[bisect.bisect_right(self._segment_starts, k) - 1]

    def _apply_changes(self, k: int) -> None:
        """The changes due at sample k: r(k) on from the new command; each on /rcac/changes."""
        applied = self._changes.due(k)
        if any(not change.refused for change in applied):
            self._segment_starts.append(k)
            self._segments.append(self._changes.world.command.coefficients())
        for change in applied:
            self._live.applied(change)

    def _last_published(self) -> int:
        return self._newest


def main(args=None) -> int:
    """Console script ``command_generator``: run the node; the exit code."""
    return node_main.run_node(NODE_NAME, CommandNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
