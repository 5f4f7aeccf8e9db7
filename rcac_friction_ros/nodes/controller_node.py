"""``rcac_controller``: the scenario's controller (RCAC, or the PID baseline) as a ROS 2 node.

Answers every measurement (``/plant/measurement``, stamp k h) with a force
(``/controller/force``, the same stamp), computed by the controller of ``controller.type``
(:mod:`rcac_friction_ros.core.controllers`) from z(k) = r(k) - y(k), w(k) and r(k) as
:mod:`rcac_friction_ros.core.loop` defines them (y the performance mass, w r(k) or a mass
position); r(k) comes from ``/command/reference``. With ``controller.decimation`` d the
controller updates at k % d == 0 and repeats its last force in between (one force message per
sample either way).

- ``lockstep``: r(k) is buffered by stamp and measurement(k) is answered once r(k) is held,
  so the loop computes exactly what the offline engine computes.
- ``realtime``: measurement(k) is answered at once, with r(k) if it is there, else the newest
  r(j), j < k.

The command sends the references ahead, in bursts: they are taken when a measurement comes
(inboxes.RawInbox; lockstep, while one waits for its r(k): every REFERENCE_POLL_S), so nothing
wakes the node for them.

Every input is validated before use (interface/protocol.py): a malformed payload, a stamp off
the k h grid or beyond the run, a measurement without one finite position per mass, one that
is not the next sample (lockstep) or not newer than the last (realtime), a second reference for
a sample (or one older than the reference held, realtime) is dropped, counted per reason,
logged with a rate limit and published as a fault event on ``/rcac/events``. A command silent
for ``reference_timeout_s`` (lockstep: r(k) does not come) or ``realtime_reference_timeout_s``
(realtime: it is not ahead of sample k and its newest reference is that old) is reported
once; in realtime no force is published until references come back (before the first
reference the held force is), so the plant sees a silent controller and applies its fault
force (docs/ros_interface.md, fault table).

Hardware-agnostic: topic names, ``force_sign`` and ``measurement_sign`` are parameters; force
limits and Markov parameters are the scenario's ``controller.*`` keys. The controller's record
(RCAC: k, trace P, theta; PID: k and its terms) goes to ``/controller/adaptation``. Services:
``~/reset`` (std_srvs/Trigger: the controller back to its initial state) and
``~/set_adaptation`` (std_srvs/SetBool; a PID does not adapt, and the answer says so), each
the live parameter ``controller.reset`` / ``controller.adaptation`` set: applied before the
next u and recorded on ``/rcac/changes``. A
non-finite controller value is logged and the last finite force is held: the node never
publishes a non-finite force.

Misuse (core/misuse.py, issue 17): every force published goes through a
:class:`~rcac_friction_ros.core.misuse.MisuseMonitor` (O(1) per sample: running RMS and peak of
u, a ring buffer of at-limit flags). A start-up spike (peak |u| > 100 x RMS u of the run so
far) and, with ``controller.saturation_enabled``, saturation (|u| at ``force_limit_n`` in more
than half of the last steady-metric window: one command period, the last 10 % of the run for a
step) are each published once as a fault event (``startup_spike``, ``saturated``) the sample
they first trip, with the one-line message naming the setting to look at; a check re-arms
once its quantity has fallen to half its threshold. ``~/reset`` starts the monitor afresh.

A world that changes mid-run (core/events.py): ``controller.adaptation`` and
``controller.reset``, scheduled (``scenario.events``) or live (the settable parameters of the
same names, nodes/live_changes.py; a reset set true is set back to false once done), apply
before the first measurement k at or after their sample is answered (before u(k); with a
decimation the next update instant uses them), and are published on ``/rcac/changes``. A
reset also restarts the misuse checks, as ``~/reset`` does.
"""

from __future__ import annotations

import math
import time

from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from std_srvs.srv import SetBool, Trigger

from ..core import events as world_events
from ..core import kernels, loop
from ..core.controllers.base import ControllerNumericalError
from ..core.engine import build_controller
from ..core.loop import SampleSemantics
from ..core.metric_fold import metric_window, metric_window_label
from ..core.misuse import MisuseMonitor
from ..interface import cdr, events, exit_codes
from ..interface.changes import ChangeSchedule
from ..interface.diagnostics import (
    ControllerState,
    DurationStats,
    Reading,
    Status,
    controller_status,
)
from ..interface.layouts import adaptation_dimensions
from ..interface.protocol import ControllerAnswers, Measurement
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
from .diagnostics import DiagnosticsPublisher, reading_now

NODE = declarations.CONTROLLER
NODE_NAME = NODE.name
WAITING_NOTICE_S = 5.0  # log once if the expected subscribers are still missing by then
REFERENCE_POLL_S = 0.001  # lockstep: a measurement waits for its r(k); look this often


class ControllerNode(inboxes.InboxOwner, Node):
    """The controller node; :meth:`run` spins it until SIGINT / SIGTERM."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        params = parameters.declare_node_parameters(self, NODE.parameters)
        self._params = params
        owner = world_events.CONTROLLER
        scenario = parameters.declare_scenario(self, params['duration_s'], settable=owner)
        self._scenario = scenario
        self._lockstep = params['mode'] == declarations.LOCKSTEP
        self._lock_at_start = not self._lockstep  # --rt-priority: at the first measurement
        # lockstep: the clock follows the measurement stamps, k h = the /clock the plant sent
        # just before, instead of a /clock subscription of its own (sim_clock.own_sim_clock),
        # dropped before the compile: the plant counts /clock subscribers
        self._set_sim_time = sim_clock.own_sim_clock(self) if self._lockstep else None
        self._controller = build_controller(scenario)
        # compiled (or loaded from numba's cache) before the node shows itself to its peers
        kernels_s = node_main.compile_kernels(self, lambda: kernels.controller_kernels(scenario))
        self._period_ns = loop.sample_period_ns(scenario.plant.sample_period_s)
        self._n = scenario.n_samples
        self._loop = SampleSemantics.of(scenario)
        self._force_sign = params['force_sign']
        self._measurement_sign = params['measurement_sign']
        self._adaptation_every = params['adaptation_publish_period']

        qos = ros_topics.DATA_QOS
        self._force_pub = self.create_publisher(WrenchStamped, params['force_topic'], qos)
        self._adaptation_pub = self.create_publisher(
            Float64MultiArray, params['adaptation_topic'], qos
        )
        # measurement and reference read raw, the force written from a byte template (see
        # interface/cdr.py: the same bytes on the wire, without a Python message object per
        # sample)
        # the references come ahead, in bursts: taken at each measurement (and every
        # REFERENCE_POLL_S while one waits for its r(k)), not one wake-up each (inboxes.RawInbox);
        # before the measurement subscription: a plant that re-sends sample k to a restarted
        # controller (it sees the measurement subscriber) finds the reference one there too
        self._reference_inbox = self.inbox(PointStamped, params['reference_topic'], qos)
        self.create_subscription(
            JointState, params['measurement_topic'], self._on_measurement, qos, raw=True
        )
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/set_adaptation', self._on_set_adaptation)

        # which measurement is answered when, with which r(k): interface/protocol.py
        self._answers = ControllerAnswers(
            self._lockstep,
            self._loop.updates_at,
            n_samples=self._n,
            period_ns=self._period_ns,
            n_masses=self._loop.n_masses,
            reference_timeout_s=params[
                'reference_timeout_s' if self._lockstep else 'realtime_reference_timeout_s'
            ],
            measurement_timeout_s=params['measurement_timeout_s'],
        )
        self._faults = faults.FaultReporter(self, params['events_topic'])
        # the world's changes the controller applies (core/events.py), before u(k)
        self._changes = ChangeSchedule(scenario, owner, self.get_name())
        adapts = self._changes.adapts and self._controller.adaptation_enabled
        self._live = live_changes.LiveChanges(
            self,
            self._changes,
            params['changes_topic'],
            self._faults,
            live_changes.declare_controller_actions(self, adapts),
            lambda: self._last_answered_k,
        )
        # the misuse checks on the forces published (core/misuse.py); the saturation window is
        # the steady-metric window of the whole run, as rcac-analyze takes it
        window, _ = metric_window(self._n, scenario)
        window_samples = None if window is None else window.stop - window.start
        self._misuse = MisuseMonitor(
            scenario.controller, window_samples, metric_window_label(scenario)
        )
        self._misuse_window = window_samples or 0
        self._limit_n = getattr(self._controller, 'force_limit_now_n', None)
        self._restarts = 0
        self._ceiling_n = max(
            getattr(scenario.controller, 'force_limit_ceiling_n', 0.0),
            scenario.controller.force_limit_n,
        )
        self._force_n = 0.0  # the last finite force (unsigned), held between updates
        self._ready = False  # both modes: no answer before the subscribers are there
        self._waiting = spinning.Deadline(WAITING_NOTICE_S)
        self._noticed_waiting = False
        self._errors = 0
        self._force_wire = cdr.WrenchStampedEncoder(params['force_frame_id'])
        self._adaptation = Float64MultiArray()  # one dimension over all fields, data_offset 0
        self._adaptation.layout.dim = [
            MultiArrayDimension(label=label, size=size, stride=stride)
            for label, size, stride in adaptation_dimensions(self._controller.record_labels())
        ]
        self.get_logger().info(
            f'{scenario.name}: {self._controller.describe()}, decimation '
            f'{self._loop.decimation}, {params["mode"]}'
        )
        # /diagnostics once a second from tick (nodes/diagnostics.py); per sample only the
        # counts below and the update's duration (O(1))
        self._answered = 0
        self._last_answered_k = -1
        self._update_times = DurationStats()
        self._diagnostics = DiagnosticsPublisher(
            self, params, scenario.name, self._diagnostics_reading, self._diagnostics_status
        )
        node_main.report_ready(self, kernels_s)

    def run(self) -> int:
        """Spin until SIGINT / SIGTERM; exit code 0."""
        spinning.spin_until_shutdown(self, tick=self.tick)
        return exit_codes.OK

    @property
    def last_answered_sample(self) -> int:
        """The sample of the last measurement answered (-1 before the first)."""
        return self._last_answered_k

    def tick(self) -> float:
        """:meth:`answer_tick`, and /diagnostics when due; the time to the next (s)."""
        return min(self.answer_tick(), self.housekeeping_tick())

    def housekeeping_tick(self) -> float:
        """/diagnostics when due (0.5-0.9 ms on the 2-core VM: a composed loop runs it
        right after a sample's answer, nodes/loop_container.py); the time to the next (s)."""
        return self._diagnostics.tick()

    def answer_tick(self) -> float:
        """Answer the measurements that wait (until the first answer every 10 ms: for the
        subscribers, in realtime for the command's first reference); report silent peers;
        the time until the next tick (s)."""
        answers = self._answers
        self._take_references()
        answers.on_tick(time.monotonic())
        if answers.notices:
            self._faults.notices(answers.notices)
        if answers.pending:
            self._answer(time.monotonic())
        if not self._answered:
            return 0.01
        return REFERENCE_POLL_S if answers.pending else 0.1

    # ------------------------------------------------------------------------- callbacks

    def _on_measurement(self, data: bytes) -> None:
        """A sensor_msgs/JointState as CDR bytes (raw subscription)."""
        try:
            stamp_ns, positions = messages.read_joint_positions(data)
        except messages.MalformedMessageError as error:
            self._drop(events.MALFORMED, 'a measurement', -1, str(error))
            return
        self._take_references()
        now_s = time.monotonic()
        dropped = self._answers.add_measurement(stamp_ns, positions, now_s)
        if dropped is not None:
            self._drop(dropped, 'a measurement', stamp_ns, f'{len(positions)} positions')
            return
        if self._lock_at_start:  # the run has started: the first measurement
            self._lock_at_start = False
            node_main.lock_for_the_run(self)
        if self._answers.notices:
            self._faults.notices(self._answers.notices)
        self._answer(now_s)
        if self._set_sim_time is not None:  # after the answer: off the plant's critical path
            self._set_sim_time(*loop.split_ns(stamp_ns))

    def _take_references(self) -> None:
        """The references received since the last look (lockstep: a measurement waiting for
        its r(k) is answered as soon as it is taken)."""
        take = self._reference_inbox.take
        while (data := take()) is not None:
            self._on_reference(data)

    def _on_reference(self, data: bytes) -> None:
        """A geometry_msgs/PointStamped as CDR bytes (raw subscription)."""
        try:
            stamp_ns, reference = messages.read_point_x(data)
        except messages.MalformedMessageError as error:
            self._drop(events.MALFORMED, 'a reference', -1, str(error))
            return
        now_s = time.monotonic()
        dropped = self._answers.add_reference(stamp_ns, reference, now_s)
        if dropped is not None:
            self._drop(dropped, 'a reference', stamp_ns, f'r = {reference!r} m')
            return
        if self._answers.notices:
            self._faults.notices(self._answers.notices)
        if self._lockstep and self._answers.pending:
            self._answer(now_s)

    def _drop(self, reason: str, what: str, stamp_ns: int, detail: str) -> None:
        """Count and report a dropped input (rate-limited)."""
        where = f'stamped {stamp_ns} ns, ' if stamp_ns >= 0 else ''
        self._faults.dropped(reason, what, stamp_ns // self._period_ns, where + detail)

    def _subscribers_ready(self) -> bool:
        """Wait until the force and adaptation topics have their subscribers (both modes: the
        recorder gets every force from k = 0)."""
        if not self._ready:
            self._ready = (
                self._force_pub.get_subscription_count()
                >= self._params['expected_force_subscribers']
                and self._adaptation_pub.get_subscription_count()
                >= self._params['expected_adaptation_subscribers']
            )
            if not self._ready and not self._noticed_waiting and self._waiting.expired():
                self._noticed_waiting = True
                self.get_logger().warning(
                    f'still waiting for subscribers: {self._force_pub.topic_name} has '
                    f'{self._force_pub.get_subscription_count()} of '
                    f'{self._params["expected_force_subscribers"]}, '
                    f'{self._adaptation_pub.topic_name} has '
                    f'{self._adaptation_pub.get_subscription_count()} of '
                    f'{self._params["expected_adaptation_subscribers"]}'
                )
        return self._ready

    def _answer(self, now_s: float) -> None:
        """Answer the pending measurements, in order, whose inputs are all there."""
        answers = self._answers
        ready = self._subscribers_ready()
        while (measurement := answers.next_answer(now_s, ready)) is not None:
            if measurement.k >= self._changes.next_sample:
                self._apply_changes(measurement.k)
            if measurement.reference_m is not None:  # an update instant with its r(k)
                started_s = time.perf_counter()
                self._update(measurement)
                self._update_times.add(time.perf_counter() - started_s)
            self._publish(measurement)
            self._answered += 1
            self._last_answered_k = measurement.k

    def _apply_changes(self, k: int) -> None:
        """The changes due at sample k, before u(k) (core/events.py); each on /rcac/changes."""
        for change in self._changes.due(k):
            if not change.refused:
                world_events.apply_to_controller(self._controller, change.changes)
                if any(key == world_events.RESET for key, _ in change.changes):
                    self._after_reset()
            self._live.applied(change)

    def _after_reset(self) -> None:
        """What a reset of the controller restarts in the node: the force bound's last value
        and the misuse checks."""
        self._limit_n = getattr(self._controller, 'force_limit_now_n', None)
        self._restarts = 0
        self._misuse.reset()

    # ------------------------------------------------------------------------ the update

    def _update(self, measurement: Measurement) -> None:
        """u(k) from z(k) = r(k) - y(k) and w(k) (the positions were validated: one finite
        value per mass); the last finite force on a numerical error."""
        k, reference = measurement.k, measurement.reference_m
        sign = self._measurement_sign
        positions = [sign * q for q in measurement.positions_m]
        performance, exogenous = self._loop.signals(reference, positions)
        try:
            force_n = self._controller.step(performance, exogenous, reference)
        except ControllerNumericalError as error:
            self._errors += 1
            self.get_logger().error(
                f'sample {k}: {error}; holding the last finite force {self._force_n!r} N',
                throttle_duration_sec=1.0,
            )
            return
        if not math.isfinite(force_n):
            self._errors += 1
            self.get_logger().error(
                f'sample {k}: non-finite force {force_n!r}; holding {self._force_n!r} N',
                throttle_duration_sec=1.0,
            )
            return
        self._force_n = force_n

    def _restart_note(self) -> str:
        """', learning restarted ...' when the growing bound restarted the learning."""
        restarts = getattr(self._controller, 'learning_restarts', 0)
        if restarts == self._restarts:
            return ''
        self._restarts = restarts
        return '; it follows now: learning restarted (theta0, P0) with a stiffer loop'

    def _publish(self, measurement: Measurement) -> None:
        """The force for sample k, stamped like its measurement; the adaptation state."""
        k = measurement.k
        force_n = self._force_sign * self._force_n
        self._force_pub.publish(self._force_wire.encode(measurement.stamp_ns, force_n))
        if k % self._adaptation_every == 0 or k == self._n - 1:
            self._adaptation.data = [float(k), *self._controller.record().tolist()]
            self._adaptation_pub.publish(self._adaptation)
        limit_n = getattr(self._controller, 'force_limit_now_n', None)
        if limit_n is not None and limit_n != self._limit_n:  # the growing bound rose
            self._faults.report(
                events.FORCE_LIMIT_GREW,
                k,
                f'force limit {self._limit_n:.6g} N -> {limit_n:.6g} N: the output did not follow '
                'at the limit (controller.force_limit_growth; at most '
                f'controller.force_limit_ceiling_n = {self._ceiling_n:.6g} N)'
                + self._restart_note(),
            )
            self._limit_n = limit_n
        for warning in self._misuse.update(self._force_n, limit_n):  # after the force
            self._faults.report(warning.code, k, warning.message)

    # ----------------------------------------------------------------------- diagnostics

    def _fault_count(self, *faults: str) -> int:
        counts = self._faults.counts
        return sum(counts.get(fault, 0) for fault in faults)

    def _diagnostics_reading(self) -> Reading:
        """The counters for /diagnostics (interface/diagnostics.py), read once a period."""
        return reading_now(
            self._answered, dropped=self._fault_count(*events.DROP_REASONS), errors=self._errors
        )

    def _diagnostics_status(self, before: Reading, now: Reading) -> Status:
        """The controller's status of the period from ``before`` to ``now``: the updates'
        durations of the period, the misuse quantities and the force limit now."""
        update_s = self._update_times.summary()
        self._update_times.clear()
        misuse = self._misuse
        saturated = misuse.saturated_samples
        rms_n = misuse.rms_u_n
        limit_n = getattr(self._controller, 'force_limit_now_n', None)
        config = self._scenario.controller
        if limit_n is None and config.saturation_enabled:
            limit_n = config.force_limit_n
        state = ControllerState(
            started=self._answered > 0,
            finished=self._last_answered_k == self._n - 1,
            silent_peers=self._fault_count(events.PEER_SILENT)
            - self._fault_count(events.PEER_RESUMED),
            update_s=update_s,
            force_limit_now_n=limit_n,
            saturated_fraction=None if saturated is None else saturated / self._misuse_window,
            peak_to_rms=misuse.peak_abs_u_n / rms_n if rms_n else None,
            misuse_events=self._fault_count(*events.MISUSE),
        )
        return controller_status(before, now, state)

    # ------------------------------------------------------------------------- services

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        """``controller.reset`` set true: a reset before the next u, recorded as a change."""
        return self._as_live_change(world_events.RESET, True, response)

    def _on_set_adaptation(self, request: SetBool.Request, response: SetBool.Response):
        """``controller.adaptation`` set: from the next u on, recorded as a change (a PID,
        which does not adapt, is already 'off': false changes nothing, true is refused)."""
        enabled = bool(request.data)
        if not self._changes.adapts and not enabled:
            response.success = True
            response.message = self._controller.set_adaptation(False)
            return response
        return self._as_live_change(world_events.ADAPTATION, enabled, response)

    def _as_live_change(self, key: str, value: bool, response):
        """The service as the live parameter ``key`` set to ``value`` (nodes/live_changes.py:
        checked, applied at the next sample, on /rcac/changes); the answer says which."""
        result = self.set_parameters([Parameter(key, value=value)])[0]
        response.success = result.successful
        response.message = (
            f'{key} = {str(value).lower()} from the next sample (on /rcac/changes)'
            if result.successful
            else result.reason
        )
        self.get_logger().info(f'{key} requested: {response.message}')
        return response


def main(args=None) -> int:
    """Console script ``rcac_controller``: run the node; the exit code."""
    return node_main.run_node(NODE_NAME, ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
