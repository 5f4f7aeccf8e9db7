"""``plant_simulator``: the mass-spring plant with friction as a ROS 2 node.

Steps :class:`~rcac_friction_ros.core.plant.Plant` once per sample h and publishes the measured
positions (``/plant/measurement``: through the scenario's sensor, ``plant.measurement_noise_m``
and ``plant.quantization_m``, core/sensor.py, as the offline engine's controller sees them), the
ground truth (``/plant/ground_truth``: the true positions) and, in lockstep, the simulated time
(``/clock``); applies the force of ``/controller/force`` (docs/ros_interface.md).

- ``lockstep`` (default): the plant is the clock. For each k it publishes /clock, measurement(k)
  and ground truth(k), waits for the force stamped k h, then steps. A run is deterministic and
  equals the offline engine to the last bit.
- ``realtime``: the plant steps on the wall clock at 1/h with absolute deadlines (no drift),
  applying the latest force received (zero-order hold), and publishes ``/plant/timing``. The
  clock starts once the force answering sample 0 has arrived (within ``discovery_timeout_s``).

Every force is validated before use (interface/protocol.py): a malformed payload, a NaN or
infinite value, a stamp off the k h grid, beyond the run, ahead of the plant or (lockstep) for
another sample is dropped, counted per reason, logged with a rate limit and published as a
fault event on ``/rcac/events``. No valid force within ``force_timeout_s`` (lockstep, sample 0:
``discovery_timeout_s``) or ``realtime_force_timeout_s`` is a silent controller:
``on_silence: stop`` ends the run with exit status 3 naming it (lockstep: once a peer has said
why, or after as long again without a report), ``wait`` keeps the simulated
time still (lockstep) or applies ``fault_force_n`` (realtime) until forces come back; a
restarted controller or command rejoins (the plant re-sends the current sample when a new
subscriber appears). Realtime overload beyond ``overload_budget`` ends the run (status 4); a
force beyond ``max_force_n`` or a position beyond ``max_position_m`` too (status 5). The
fault table is in docs/ros_interface.md.
The node exits after its last sample (0) or a fault with a one-line summary, then the same
numbers as ``summary: {json}`` (interface/summary.py).

A world that changes mid-run (core/events.py): the plant's ``plant.*`` and ``friction.*``
changes, scheduled (``scenario.events``) or live (its settable parameters,
nodes/live_changes.py), apply when sample k is published: y(k) is measured with the new
sensor and the step over [k, k + 1] uses the new model (state kept); each is published on
``/rcac/changes``.
"""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import WrenchStamped
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from ..core import events as world_events
from ..core import kernels, loop
from ..core.plant import Plant
from ..core.sensor import is_ideal
from ..interface import cdr, events, exit_codes, summary
from ..interface import topics as run_topics
from ..interface.changes import ChangeSchedule
from ..interface.diagnostics import (
    PlantState,
    Reading,
    Status,
    budget_used,
    plant_status,
    realtime_window_counts,
)
from ..interface.layouts import FIELD_DIMENSION, TIMING_FIELDS, mass_names
from ..interface.protocol import LockstepPlant, PlantLimits, RealtimePlant
from . import (
    declarations,
    faults,
    inboxes,
    live_changes,
    messages,
    node_main,
    parameters,
    realtime,
    ros_topics,
    sim_clock,
    spinning,
)
from .diagnostics import DiagnosticsPublisher, reading_now

NODE = declarations.PLANT
NODE_NAME = NODE.name
ACK_TIMEOUT_S = 5.0
"""At the end: wait up to this long in all for the last samples to be acknowledged. Fast DDS
readers acknowledge (and ask for a lost sample again) on the writer's heartbeat, every 3 s, so
a shorter wait (it was 2 s) let the plant exit before a sample dropped on a loaded machine was
repaired: the in-test recorder of a lockstep test once had 185 of 500 measurements."""
FIRST_FORCE_POLL_S = 0.0005  # realtime, before the clock starts: look this often for force(0)
DISCOVERY_REPORT_S = 5.0  # while discovery waits: a line naming what it waits for this often


class PlantNode(inboxes.InboxOwner, Node):
    """The plant simulator; :meth:`run` spins it until the last sample and returns 0."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        params = parameters.declare_node_parameters(self, NODE.parameters)
        self._params = params
        owner = world_events.PLANT
        self._scenario = parameters.declare_scenario(self, params['duration_s'], settable=owner)
        self._mode = params['mode']
        self._plant = Plant(self._scenario.plant)
        self._ideal_sensor = is_ideal(self._scenario.plant.sensor)
        # compiled (or loaded from numba's cache) before the node shows itself to its peers
        kernels_s = node_main.compile_kernels(
            self, lambda: kernels.plant_kernels(self._plant.config)
        )
        self._h = self._scenario.plant.sample_period_s
        self._period_ns = loop.sample_period_ns(self._h)
        self._n = self._scenario.n_samples

        n_masses = self._scenario.plant.n_masses
        names = mass_names(n_masses)
        # per-sample messages as byte templates, the force read raw (see interface/cdr.py: the
        # same bytes on the wire, without a Python message object per sample)
        self._measurement_wire = cdr.JointStateEncoder(
            names, n_masses, frame_id=params['measurement_frame_id']
        )
        self._ground_truth_wire = cdr.JointStateEncoder(
            names, n_masses, n_masses, n_masses, frame_id=params['ground_truth_frame_id']
        )
        self._clock_wire = cdr.ClockEncoder()
        qos = ros_topics.DATA_QOS
        self._measurement_pub = self.create_publisher(JointState, params['measurement_topic'], qos)
        self._ground_truth_pub = self.create_publisher(
            JointState, params['ground_truth_topic'], qos
        )
        self._clock_pub = None
        self._timing_pub = None
        if self._mode == declarations.LOCKSTEP:
            self._clock_pub = self.create_publisher(Clock, run_topics.CLOCK, ros_topics.CLOCK_QOS)
        else:
            self._timing_pub = self.create_publisher(
                Float64MultiArray, params['timing_topic'], qos
            )
        # lockstep: woken by each force (it is the critical path); realtime: the forces are
        # taken at each deadline, without a wake-up per force (inboxes.RawInbox)
        if self._mode == declarations.LOCKSTEP:
            self._force_sub = self.create_subscription(
                WrenchStamped, params['force_topic'], self._on_force, qos, raw=True
            )
        else:
            self._force_sub = self.inbox(WrenchStamped, params['force_topic'], qos)
        self._truth_batch = params['ground_truth_batch']
        self._truth_pending: list[bytes] = []
        self._faults = faults.FaultReporter(self, params['events_topic'])
        # the world's changes the plant applies (core/events.py), at _publish_sample
        self._changes = ChangeSchedule(self._scenario, owner, self.get_name())
        self._live = live_changes.LiveChanges(
            self,
            self._changes,
            params['changes_topic'],
            self._faults,
            parameters.settable_keys(owner, n_masses),
            lambda: self._protocol.k,
        )
        # what the peers report (a controller whose command is silent), to name the silent one:
        # per node, its silences since it last reported one resumed
        self._peer_reports: dict[str, list[str]] = {}
        self.create_subscription(
            String, params['events_topic'], self._on_event, ros_topics.EVENT_QOS
        )
        # lockstep: the plant is the clock; its own clock is set when it publishes /clock
        # rather than through a subscription to itself (sim_clock.own_sim_clock)
        self._set_sim_time = (
            sim_clock.own_sim_clock(self) if self._mode == declarations.LOCKSTEP else None
        )
        if self._mode == declarations.REALTIME:
            realtime.request_fine_timer_slack()  # deadlines to the microsecond, not 50 us late

        self._started = False
        self._first_published = False  # sample 0 is out (realtime: its force awaited)
        self._discovery = spinning.Deadline(params['discovery_timeout_s'])
        self._discovery_report = spinning.Deadline(DISCOVERY_REPORT_S)
        # which force is applied when: the protocol (interface/protocol.py), ROS-free
        limits = PlantLimits(
            params['on_silence'],
            params['fault_force_n'],
            params['max_force_n'],
            params['max_position_m'],
        )
        delay = self._scenario.loop.actuation_delay_samples  # force(k) acts over [k + delay, ..]
        if self._mode == declarations.LOCKSTEP:
            self._protocol = LockstepPlant(
                self._n,
                self._period_ns,
                params['force_timeout_s'],
                params['discovery_timeout_s'],
                limits,
                actuation_delay=delay,
            )
        else:
            self._protocol = RealtimePlant(
                self._n,
                self._period_ns,
                params['deadline_tolerance_s'],
                params['realtime_force_timeout_s'],
                params['discovery_timeout_s'],
                params['overload_budget'],
                max(1, int(round(params['budget_window_s'] / self._h))),
                limits,
                actuation_delay=delay,
            )
        self._counts = self._protocol.counts
        # what the mode adds to the sample path, chosen once: lockstep, /clock with each sample
        # and the current sample re-sent while the controller is silent; realtime, the timing
        # statistics after each step
        lockstep = self._mode == declarations.LOCKSTEP
        self._publish_clock = self._publish_lockstep_clock if lockstep else _nothing
        self._while_silent = self._resend_to_new_subscribers if lockstep else _nothing
        self._after_step = _nothing if lockstep else self._count_timing
        self._new_subscribers = None  # lockstep, while silent: a new one triggers a re-send
        self._publish_s = np.zeros(max(self._n, 1))  # realtime: when each sample went out
        self._timing_from = 1
        self._timing_due = False  # a window's statistics wait for housekeeping_tick
        self._timing_every = max(1, int(round(params['timing_period_s'] / self._h)))
        self._progress = None  # Deadline of the next progress line, from the start
        self._progress_k = 0  # samples done at the last progress line
        self._run_start_s = 0.0  # sample 0 published
        self._first_step_s = 0.0  # sample 0 stepped (lockstep: the first force arrived)
        self._run_end_s = 0.0
        self.get_logger().info(
            f'{self._scenario.name}: {n_masses}-DOF, {self._n} samples of {self._h * 1e3:g} ms, '
            f'{self._mode}'
        )
        # /diagnostics once a second from tick (nodes/diagnostics.py); nothing per sample
        self._diagnostics_from = 1  # the first sample whose period is not in a status yet
        self._diagnostics = DiagnosticsPublisher(
            self, params, self._scenario.name, self._diagnostics_reading, self._diagnostics_status
        )
        node_main.report_ready(self, kernels_s)  # discovery_timeout_s counts from about here

    # ------------------------------------------------------------------------------- run

    def run(self) -> int:
        """Spin until the last sample or a signal (exit code 0), a discovery timeout (1) or a
        fault (its status, interface/exit_codes.py)."""
        try:
            if self._mode == declarations.LOCKSTEP:
                spinning.spin_until_shutdown(self, until=self.done, tick=self.tick)
            else:
                spin_s = self._params['wake_spin_s']
                spinning.spin_polled(self, self.polled_tick, until=self.done, spin_s=spin_s)
        except ExternalShutdownException:
            pass  # a signal: the summary of what was run
        return self.finish()

    def finish(self) -> int:
        """After the spin: wait for the last acks, log the summary; the exit code.

        For a process that composes this node with others on one executor
        (:func:`~rcac_friction_ros.nodes.spinning.spin_nodes_until` until :meth:`done`).
        """
        fault = self._protocol.fault
        self._diagnostics.publish()  # the run's last status (a fault: ERROR), before the acks
        self._flush_ground_truth()
        if not self._protocol.finished:
            if not self._started and self._discovery.expired():
                self.get_logger().error(
                    f'discovery timeout after {self._discovery.duration_s:g} s: '
                    + '; '.join(self._discovery_missing())
                )
                return exit_codes.FAILURE
            self.get_logger().info(f'stopped after {self._protocol.k + 1} of {self._n} samples')
            if not self._started:
                return exit_codes.OK
        else:
            # Reliable delivery repairs need the writer alive: give the subscribers (the
            # recorder) up to ACK_TIMEOUT_S in all to acknowledge the last samples.
            acks = spinning.Deadline(ACK_TIMEOUT_S)
            for publisher in (self._measurement_pub, self._ground_truth_pub):
                remaining = Duration(seconds=max(0.0, acks.remaining_s()))
                if not publisher.wait_for_all_acked(remaining):
                    self.get_logger().debug(f'{publisher.topic_name}: not acknowledged in time')
        values = self._summary_values()
        log = self.get_logger().info if fault is None else self.get_logger().error
        log(self._summary(values))
        self.get_logger().info(summary.summary_line(values))  # the same, for tools
        return exit_codes.OK if fault is None else fault.exit_code

    @property
    def last_published_sample(self) -> int:
        """The sample of the last measurement published (-1 before the first)."""
        return self._protocol.k

    def done(self) -> bool:
        """The last sample is published and stepped, a fault ended the run, or discovery timed
        out."""
        return self._protocol.finished or (not self._started and self._discovery.expired())

    def tick(self) -> float:
        """:meth:`_run_tick`, then :meth:`housekeeping_tick`; the time to the next (s)."""
        timeout_s = self._run_tick()
        return min(timeout_s, self.housekeeping_tick())

    def _run_tick(self) -> float:
        """Discovery, then the protocol's tick (lockstep timeouts, realtime deadlines); the
        time to the next (s)."""
        if not self._started:
            return self._wait_for_discovery()
        return self._sample_tick()

    @property
    def realtime(self) -> bool:
        """Whether this plant steps on the wall clock (``mode: realtime``)."""
        return self._mode == declarations.REALTIME

    def step_tick(self) -> float:
        """The loop's part of :meth:`polled_tick` alone, for a composed loop
        (nodes/loop_container.py), which runs :meth:`housekeeping_tick` after its other
        nodes' ticks: the controller's answer to the sample just published goes first."""
        if not self._started and self.realtime:
            self._take_forces()
        return self._run_tick()

    def housekeeping_tick(self) -> float:
        """What is due once a second or so and has no deadline of its own (0.5-0.9 ms each
        on the 2-core VM): the timing statistics of the last window, the progress line,
        /diagnostics; the time until the next is due (s)."""
        if self._timing_due:
            self._timing_due = False
            self._publish_timing()
        wait_s = self._diagnostics.tick()
        if self._progress is None or self._protocol.finished:
            return wait_s
        if self._progress.expired():
            self._report_progress()
        return min(wait_s, self._progress.remaining_s())

    def _report_progress(self) -> None:
        """One log line: samples done, the rate since the last line (realtime: the counts)."""
        done = self._protocol.k + 1
        elapsed_s = max(self._progress.elapsed_s(), 1e-9)
        rate = (done - self._progress_k) / elapsed_s
        self._progress_k = done
        self._progress.restart(self._params['progress_period_s'])
        text = f'progress: sample {done} of {self._n} ({100.0 * done / self._n:.0f} %), '
        text += f'{rate:.0f} steps/s'
        if self._mode == declarations.REALTIME:
            counts = self._counts
            text += (
                f', deadline misses {counts.deadline_misses}, late forces {counts.late}, '
                f'missing forces {counts.missing}'
            )
        self.get_logger().info(text)

    def _wait_for_discovery(self) -> float:
        """Until the subscribers are there, then publish sample 0; in realtime the wall clock
        starts only once the force answering sample 0 is there (the controller waits for its
        own subscribers first), so the loop and the recording are closed from k = 0."""
        realtime = self._mode == declarations.REALTIME
        if not self._first_published:
            missing = self._discovery_missing()
            if missing:
                self._report_discovery_wait(missing)
                return min(0.01, max(0.0, self._discovery.remaining_s()))
            self._first_published = True
            self._run_start_s = self._publish_s[0] = time.monotonic()
            self._publish_sample(0)
            if not realtime:
                self._begin()
                return 0.0
        if not self._protocol.answered_first:
            self._report_discovery_wait(self._discovery_missing)
            return min(FIRST_FORCE_POLL_S, max(0.0, self._discovery.remaining_s()))
        self._begin()
        node_main.lock_for_the_run(self, (self._publish_s,))  # --rt-priority
        self._publish_s[0] = time.monotonic()
        self._protocol.start(self._publish_s[0])
        return 0.0

    def _report_discovery_wait(self, missing) -> None:
        """Every DISCOVERY_REPORT_S while discovery waits, one line naming what it waits for
        (``missing``: the list, or the function that makes it): a peer that still compiles
        its kernels shows itself only once it is ready."""
        if not self._discovery_report.expired():
            return
        self._discovery_report.restart(DISCOVERY_REPORT_S)
        waiting_for = missing() if callable(missing) else missing
        self.get_logger().info(
            f'discovery: {self._discovery.elapsed_s():.0f} of {self._discovery.duration_s:g} s, '
            'waiting for ' + '; '.join(waiting_for)
        )

    def _begin(self) -> None:
        """The run is under way: progress lines from now."""
        self._started = True
        period_s = self._params['progress_period_s']
        self._progress = spinning.Deadline(period_s) if period_s > 0.0 else None

    def _discovery_missing(self) -> list[str]:
        """What discovery still waits for: subscribers of each publisher (the clock in
        lockstep, the timing topic in realtime), a publisher of the force."""
        expected = (
            (self._measurement_pub, 'expected_measurement_subscribers'),
            (self._ground_truth_pub, 'expected_ground_truth_subscribers'),
            (self._clock_pub, 'expected_clock_subscribers'),
            (self._timing_pub, 'expected_timing_subscribers'),
        )
        checks = [
            (
                publisher.get_subscription_count(),
                self._params[key],
                f'{publisher.topic_name} subscribers',
            )
            for publisher, key in expected
            if publisher is not None
        ]
        force_publishers = self._force_sub.get_publisher_count()
        checks.append((force_publishers, 1, f'{self._force_sub.topic_name} publishers'))
        if self._first_published:  # realtime: the clock waits for the first force
            answered = int(self._protocol.answered_first)
            checks.append((answered, 1, f'a force for sample 0 on {self._force_sub.topic_name}'))
        return [f'{what}: {have} of {want}' for have, want, what in checks if have < want]

    # --------------------------------------------------------------------------- samples

    def _publish_sample(self, k: int) -> None:
        """Publish measurement(k), /clock (lockstep: after the measurement, off the critical
        path plant -> controller) and ground truth(k); the changes due first."""
        if k >= self._changes.next_sample:
            self._apply_changes(k)
        stamp_ns = loop.stamp_ns(k, self._period_ns)
        now_s = self._publish_s[k] = time.monotonic()
        # lockstep: now waiting for force(k - delay); for k < the delay it is 0, held: step now
        held = self._protocol.published(k, now_s)
        plant = self._plant
        positions = plant.positions_m.tolist()
        self._protocol.check_positions(positions)
        if self._protocol.fault is not None:  # diverged: nothing more goes out
            self._report_notices()
            return
        measured = self._measured(k, positions)
        self._measurement_pub.publish(self._measurement_wire.encode(stamp_ns, measured))
        self._publish_clock(stamp_ns)
        truth = self._ground_truth_wire.encode(
            stamp_ns,
            positions,
            plant.velocities_mps.tolist(),
            plant.friction_forces_n.tolist(),
        )
        self._truth_pending.append(truth)
        if len(self._truth_pending) >= self._truth_batch:
            self._flush_ground_truth()
        if held is not None:
            self._advance(held)

    def _apply_changes(self, k: int) -> None:
        """The changes due at sample k (core/events.py): the model from the step over
        [k, k + 1] on, the sensor from y(k) on; each published on /rcac/changes."""
        applied = self._changes.due(k)
        if any(not change.refused for change in applied):
            self._plant.reconfigure(self._changes.world.plant)
            self._ideal_sensor = is_ideal(self._plant.config.sensor)
        for change in applied:
            self._live.applied(change)

    def _publish_lockstep_clock(self, stamp_ns: int) -> None:
        """Lockstep: /clock k h, and the plant's own clock set to it (sim_clock.own_sim_clock)."""
        self._clock_pub.publish(self._clock_wire.encode(stamp_ns))
        if self._set_sim_time is not None:  # the plant's own clock: k h from now on
            self._set_sim_time(*loop.split_ns(stamp_ns))

    def _measured(self, k: int, positions: list[float]) -> list[float]:
        """The positions of sample k as the sensor reports them (the true ones, as given,
        when it is ideal)."""
        if self._ideal_sensor:
            return positions
        return self._plant.measured_positions_m(k).tolist()

    def _flush_ground_truth(self) -> None:
        """Publish the ground truth messages held for the next burst."""
        publish = self._ground_truth_pub.publish
        for truth in self._truth_pending:
            publish(truth)
        self._truth_pending.clear()

    def _advance(self, force_n: float) -> None:
        """Apply ``force_n`` over the current sample, then publish the next one (unless the
        protocol says the run is finished, or this was the last step: in lockstep with a
        delay the plant then still waits for the last force(s), which no step uses)."""
        self._plant.step(force_n)
        k = self._protocol.k
        if k == 0:
            self._first_step_s = time.monotonic()
        if self._protocol.finished or k + 1 >= self._n:
            self._run_end_s = time.monotonic()
            return
        self._publish_sample(k + 1)

    def _take_forces(self) -> None:
        """Realtime: every force received since the last look, in order."""
        take = self._force_sub.take
        while (data := take()) is not None:
            self._on_force(data)

    def polled_tick(self) -> float:
        """:meth:`tick` for a loop that does not deliver the forces itself (realtime: they
        wait in an inbox): before the clock starts, with the forces received (then
        :meth:`_sample_tick` takes them before each step). The tick of
        ``spinning.spin_polled``."""
        return min(self.step_tick(), self.housekeeping_tick())

    def _on_force(self, data: bytes) -> None:
        """A geometry_msgs/WrenchStamped as CDR bytes (raw subscription)."""
        protocol = self._protocol
        try:
            stamp_ns, force_n = messages.read_force_x(data)
        except messages.MalformedMessageError as error:
            protocol.counts.dropped.add(events.MALFORMED)
            self._faults.dropped(events.MALFORMED, 'a force', protocol.k, str(error))
            return
        dropped = protocol.counts.dropped.total
        applied = protocol.on_force(stamp_ns, force_n, time.monotonic())
        if protocol.counts.dropped.total != dropped:
            self._report_drop(stamp_ns, force_n)
        if protocol.notices:
            self._report_notices()
        if applied is not None:  # lockstep: the force of the sample waited for
            self._advance(applied)

    def _report_drop(self, stamp_ns: int, force_n: float) -> None:
        reason = self._counts.dropped.last
        if reason == events.OUT_OF_RANGE:
            return  # a fault: reported with it
        k = self._protocol.k
        detail = f'{force_n!r} N stamped {stamp_ns} ns (sample {stamp_ns / self._period_ns:g})'
        if reason == events.NON_FINITE:
            detail += '; ' + self._protocol.non_finite_handling
        self._faults.dropped(reason, 'a force', k, detail)

    def _on_event(self, message: String) -> None:
        """A peer's fault event: kept (the latest per node) to name a silent peer."""
        event = events.parse_event(message.data)
        if event is not None and event.node != self.get_name():
            if event.fault == events.PEER_SILENT:
                reports = self._peer_reports.setdefault(event.node, [])
                if event.detail not in reports and len(reports) < 3:
                    reports.append(event.detail)
            elif event.fault == events.PEER_RESUMED:
                self._peer_reports.pop(event.node, None)
            # lockstep: a stop waits for a report (LockstepPlant)
            self._protocol.peer_reported = bool(self._peer_reports)

    def _report_notices(self) -> None:
        """Log and publish what the protocol noticed; a silent controller is named, with what
        it reported itself (e.g. its command is silent). A fault ends the run here."""
        if self._protocol.fault is not None and not self._run_end_s:
            self._run_end_s = time.monotonic()
        for notice in self._protocol.notices:
            detail = notice.detail
            if notice.fault in (events.PEER_SILENT, events.FAULT_FORCE):
                detail += '; ' + self._silent_peer()
            level = 'error' if self._protocol.fault is not None else 'warning'
            self._faults.report(notice.fault, notice.sample, detail, level)
        self._protocol.notices.clear()

    def _silent_peer(self) -> str:
        topic = self._force_sub.topic_name
        publishers = sorted(info.node_name for info in self.get_publishers_info_by_topic(topic))
        text = (
            f'silent peer: the controller ({topic} publishers: {", ".join(publishers) or "none"})'
        )
        for node, details in sorted(self._peer_reports.items()):
            text += f'; {node} reports: ' + '; '.join(details)
        return text

    # -------------------------------------------------------------------- the sample tick

    def _sample_tick(self) -> float:
        """The protocol's tick: every step due (realtime: each sample whose deadline start +
        k h has passed, with the forces received until then, not sooner; lockstep: none, its
        steps come with the forces), the timeouts; the time to the next tick (s)."""
        protocol = self._protocol
        was_silent = protocol.silent
        while True:
            now_s = time.monotonic()
            if protocol.is_due(now_s):
                self._take_forces()
            tick = protocol.on_tick(now_s)
            if protocol.notices:
                self._report_notices()
            if tick.force_n is None:
                break
            self._advance(tick.force_n)
            self._after_step()
        if protocol.finished:  # a fault ended the run: its timing so far goes out too
            self._after_step()
        elif protocol.fault is None and protocol.silent:
            self._while_silent(first=not was_silent)
        return tick.wait_s

    def _resend_to_new_subscribers(self, first: bool) -> None:
        """Lockstep, while the controller is silent (on_silence wait): the recording is
        complete up to the wait (the ground truth held goes out), and a subscriber that appears
        on the measurement or /clock topic (a restarted controller or command) gets the current
        sample again: /clock(k) and measurement(k); so does everyone once when the silence
        begins (a controller restarted within the timeout has missed sample k too). /clock(k)
        is not re-sent otherwise: its subscribers were there before sample 0 (discovery) and
        it is reliable, so a re-send would only be a duplicate in the recording."""
        self._flush_ground_truth()
        if first:
            publishers = (self._measurement_pub, self._clock_pub)
            self._new_subscribers = faults.NewSubscriberWatch(self, publishers)
        elif not self._new_subscribers.joined():
            return
        k = self._protocol.k
        stamp_ns = loop.stamp_ns(k, self._period_ns)
        self._clock_pub.publish(self._clock_wire.encode(stamp_ns))
        measured = self._measured(k, self._plant.positions_m.tolist())
        self._measurement_pub.publish(self._measurement_wire.encode(stamp_ns, measured))
        why = 'the silence began' if first else 'a new subscriber'
        self.get_logger().info(f'sample {k} sent again (resume: {why})')

    # -------------------------------------------------------------------------- realtime

    def _count_timing(self) -> None:
        """Realtime, after a step: the timing statistics of a full window are due (for
        housekeeping_tick, off the sample's path); at the run's end they go out now."""
        in_window = self._protocol.k - self._timing_from + 1
        if self._protocol.finished and in_window > 0:
            self._publish_timing()
        elif in_window >= self._timing_every:
            self._timing_due = True

    def _periods_ms(self, first: int, last: int) -> np.ndarray:
        """Periods between the publications of samples first-1 .. last (ms)."""
        first = max(first, 1)
        if last < first:
            return np.zeros(0)
        return np.diff(self._publish_s[first - 1 : last + 1]) * 1e3

    @staticmethod
    def _period_stats_ms(periods_ms: np.ndarray) -> tuple[float, float, float] | None:
        """(p50, p99, max) of the periods (ms); None without any."""
        if not periods_ms.size:
            return None
        p50, p99 = np.percentile(periods_ms, [50.0, 99.0])
        return float(p50), float(p99), float(periods_ms.max())

    def _timing_values(self, periods_ms: np.ndarray) -> list[float]:
        p50, p99, peak = self._period_stats_ms(periods_ms) or (0.0, 0.0, 0.0)
        samples = self._protocol.k + 1
        c = self._counts
        counts = (c.deadline_misses, c.late, c.missing, samples)
        return [p50, p99, peak, *map(float, counts)]

    def _publish_timing(self) -> None:
        k = self._protocol.k
        values = self._timing_values(self._periods_ms(self._timing_from, k))
        self._timing_from = k + 1
        msg = Float64MultiArray()
        size = len(TIMING_FIELDS)  # one dimension over the fields (interface/layouts.py)
        msg.layout.dim = [MultiArrayDimension(label=FIELD_DIMENSION, size=size, stride=size)]
        counts = self._counts  # the trailing fields of TIMING_FIELDS: -1 while there is none
        msg.data = values + [float(counts.first_missing_sample), float(counts.first_late_sample)]
        self._timing_pub.publish(msg)

    # ----------------------------------------------------------------------- diagnostics

    def _diagnostics_reading(self) -> Reading:
        """The counters for /diagnostics (interface/diagnostics.py), read once a period."""
        counts = self._counts
        return reading_now(
            max(self._protocol.k + 1, 0),
            misses=counts.deadline_misses,
            late=counts.late,
            missing=counts.missing,
            dropped=counts.dropped.total,
        )

    def _diagnostics_status(self, before: Reading, now: Reading) -> Status:
        """The plant's status of the period from ``before`` to ``now``; realtime with the
        periods of the samples published meanwhile and the current budget window."""
        protocol = self._protocol
        fault = protocol.fault
        periods_ms = used = None
        realtime = self.realtime
        if realtime:
            k = protocol.k
            periods_ms = self._period_stats_ms(self._periods_ms(self._diagnostics_from, k))
            self._diagnostics_from = max(k + 1, 1)
            misses, missing, _ = realtime_window_counts(protocol)
            used = budget_used(misses, missing, protocol.overload_budget, protocol.budget_window)
        state = PlantState(
            realtime,
            started=self._started,
            finished=protocol.finished,
            fault=None if fault is None else f'{fault.fault}: {fault.detail}',
            controller_silent=protocol.silent,
            periods_ms=periods_ms,
            budget_used=used,
        )
        return plant_status(before, now, state)

    # --------------------------------------------------------------------------- summary

    def _summary_values(self) -> dict:
        """The run's numbers under the keys of interface/summary.py."""
        if not self._run_end_s:  # a signal stopped the run
            self._run_end_s = time.monotonic()
        steady_s = max(self._run_end_s - self._first_step_s, 1e-9)
        samples = self._protocol.k + 1  # published (all n when the run is complete)
        fault = self._protocol.fault
        values = {
            summary.MODE: self._mode,
            summary.SCENARIO: self._scenario.name,
            summary.SAMPLES: samples,
            summary.WALL_S: self._run_end_s - self._run_start_s,
            summary.FIRST_STEP_S: max(0.0, self._first_step_s - self._run_start_s),
            summary.STEPS_PER_S: max(0, samples - 1) / steady_s,
            summary.REJECTED_FORCES: self._counts.rejected,
            summary.DROPPED_FORCES: dict(sorted(self._counts.dropped.by_reason.items())),
            summary.FAULT: None if fault is None else fault._asdict(),
        }
        if self._mode == declarations.LOCKSTEP:
            values[summary.FORCE_TIMEOUTS] = self._counts.timeouts
            values[summary.STRAY_FORCES] = self._counts.stray
            return values
        p50, p99, peak, misses, late, missing, _ = self._timing_values(
            self._periods_ms(1, self._protocol.k)
        )
        values[summary.PERIOD_P50_MS] = p50
        values[summary.PERIOD_P99_MS] = p99
        values[summary.PERIOD_MAX_MS] = peak
        values[summary.DEADLINE_MISSES] = int(misses)
        values[summary.LATE_FORCES] = int(late)
        values[summary.MISSING_FORCES] = int(missing)
        values[summary.FAULT_FORCE_STEPS] = self._counts.fault_force_steps
        return values

    def _summary(self, values: dict) -> str:
        """The human-readable summary line of :meth:`_summary_values`."""
        fault = values[summary.FAULT]
        if fault is not None:
            ending = f'stopped by {fault["fault"]} ({fault["detail"]})'
        else:
            ending = 'done' if self._protocol.finished else 'stopped by a signal'
        dropped = values[summary.DROPPED_FORCES]
        text = (
            f'{self._mode} run of {self._scenario.name} {ending}: '
            f'{values[summary.SAMPLES]} samples in {values[summary.WALL_S]:.2f} s '
            f'(first step after {values[summary.FIRST_STEP_S]:.3f} s, then '
            f'{values[summary.STEPS_PER_S]:.0f} steps/s), rejected forces '
            f'{values[summary.REJECTED_FORCES]}, dropped forces '
            + (', '.join(f'{reason} {n}' for reason, n in dropped.items()) or '0')
        )
        if self._mode == declarations.LOCKSTEP:
            return text + (
                f', force timeouts {values[summary.FORCE_TIMEOUTS]}, stray forces '
                f'{values[summary.STRAY_FORCES]}'
            )
        return text + (
            f', period p50 {values[summary.PERIOD_P50_MS]:.3f} ms p99 '
            f'{values[summary.PERIOD_P99_MS]:.3f} ms max {values[summary.PERIOD_MAX_MS]:.3f} ms, '
            f'deadline misses {values[summary.DEADLINE_MISSES]}, late forces '
            f'{values[summary.LATE_FORCES]}, missing forces {values[summary.MISSING_FORCES]}, '
            f'fault-force steps {values[summary.FAULT_FORCE_STEPS]}'
        )


def _nothing(*args, **kwargs) -> None:
    """What a mode does not add to the sample path."""


def main(args=None) -> int:
    """Console script ``plant_simulator``: run the node; the exit code."""
    return node_main.run_node(NODE_NAME, PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
