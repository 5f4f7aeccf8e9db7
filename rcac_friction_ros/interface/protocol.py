"""The lockstep and realtime protocols of plant, controller and command, as plain state machines.

No ROS here: a node feeds these objects what arrives (a force, a measurement, a reference, a
clock) with its stamp in integer nanoseconds and the monotonic time, does what they return
(step the plant and publish the next sample, publish the answer to a measurement), and logs and
publishes the :class:`Notice` objects they leave in ``notices`` (fault events,
interface/events.py). They never call back into the node.

Both plants have one interface, :class:`PlantProtocol` (the node picks the mode once, when it
builds the protocol): :meth:`~PlantProtocol.published` (sample k is out),
:meth:`~PlantProtocol.on_force` (a force came), :meth:`~PlantProtocol.on_tick` (the node's
tick), each returning the force to step with now or None.
docs/ros_interface.md describes the protocols and the fault table; test/test_protocol.py drives
them without ROS.

Every input is validated before use (:func:`stamp_problem`, :func:`value_problem`): a stamp off
the k h grid, outside the run or outside the sample window, a non-finite value, a position list
of the wrong length or a duplicate is dropped and counted per reason (``dropped``); it never
steps, stalls or steers the machine.

Computation delay delta (``loop.actuation_delay_samples``, core/loop.py; both plants take it
as ``actuation_delay``): the step over [j, j + 1] applies force(j - delta), the force stamped
(j - delta) h, and force(j) = 0 for j < 0. delta = 0 is the paper's timing: the step over
[k, k + 1] applies force(k).

Plant, lockstep (:class:`LockstepPlant`): the plant is the clock. After publishing sample k it
waits for force(k - delta), the force its next step needs (delta = 0: the force stamped k h;
delta = 1: it publishes y(k), steps over [k, k + 1] with force(k - 1), already held, publishes
y(k + 1), and only then waits for force(k); for k < delta it steps at once with 0); forces are
taken in order, any other stamp is dropped. After the last step it still waits for the forces
no step uses (delta = 1: force(n - 1), the answer to the last measurement), so that the
recording of a run is complete when the plant ends it. With no valid force within
``force_timeout_s`` (sample 0: ``first_force_timeout_s``, which also covers the rest of the
graph starting) the controller is silent: ``on_silence`` 'stop' ends the run (fault
PEER_LOST) once a peer has reported why, or after as long again without a report, 'wait'
keeps the simulated time still until the force comes.

Plant, realtime (:class:`RealtimePlant`): sample k is due at start + k h on the wall clock;
at the deadline of sample j + 1 the step over [j, j + 1] is taken with force(j - delta) if it
has arrived (with the forces received up to then), else with the newest valid force older
than it (zero-order hold); a force for a later sample (delta = 1: force(j), which may come
before deadline j + 1) is held until its own step. So force(k) answers measurement(k) within
delta + 1 periods: it is needed by the deadline of sample k + delta + 1 (delta = 1: k + 2,
a full period of jitter tolerated). Counted: deadline misses (published later than due +
tolerance), missing forces (the step over [j, j + 1] taken before force(j - delta) arrived;
``counts.first_missing_sample`` is the first such j - delta) and late forces (a force(i) that
arrives after the step that needed it, over [i + delta, i + delta + 1], was taken;
``counts.first_late_sample`` the first such i): with delta = 0 these are the counts of a force
for the sample just published and of a force for a sample already stepped past. No valid
force for
``force_timeout_s`` (before the first: ``first_force_timeout_s``) of the plant's own running
time is a silent controller (a gap between two ticks beyond a period and the deadline tolerance
is the plant's loop starved, its process or a composed loop's one thread: the controller had no
chance to answer in it, so the gap is not counted; a dead controller is then seen that much
later): 'stop' ends the run, 'wait' applies ``fault_force_n`` until forces come back. A
budget window with more deadline misses or missing forces than ``overload_budget`` of its
samples ends the run (fault OVERLOAD).

Both plants end the run (fault DIVERGED) on a valid force beyond ``max_force_n`` (not applied)
or a position beyond ``max_position_m``.

Controller (:class:`ControllerAnswers`): measurements are answered in order. In lockstep a
measurement at an update instant waits for r(k) (references of the run are buffered by sample
and dropped once answered; a wait beyond ``reference_timeout_s`` is reported once); in realtime
it is answered at once, with r(k) if it is there, else the newest r(j), j < k (a command that
publishes on the wall clock may be a little behind; only later ones: the force is held); before
the command's first reference nothing is answered (the newest measurement waits), so the
plant's clock, which waits for force(0), starts only once the command is there. The command
is silent when it is not ahead (no r(j), j >= k) and its newest reference is older than
``reference_timeout_s`` (r(n - 1), the command's last, is held to the end); then the
measurement is not answered at all: the plant sees a silent controller and applies its fault
force. Answers also wait until the node's subscribers are there (the node says so with
each call, ``publish_ready``).

Command, lockstep (:class:`ClockFollower`): which references to publish for each /clock.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from . import events, exit_codes

STOP = 'stop'
WAIT = 'wait'
REPORT_POLL_S = 0.02  # how often a stopping lockstep plant looks for a peer's report
ON_SILENCE = (STOP, WAIT)


class Notice(NamedTuple):
    """Something a node logs once and publishes as a fault event."""

    fault: str  # one of events.FAULTS
    sample: int
    detail: str


class Fault(NamedTuple):
    """Why a run ends early, and with which exit status."""

    fault: str
    exit_code: int
    sample: int
    detail: str


def stamp_problem(stamp_ns: int, period_ns: int, n_samples: int) -> str | None:
    """The drop reason of a stamp: off the k h grid, or outside samples 0 .. n - 1."""
    if stamp_ns % period_ns:
        return events.OFF_GRID
    if not 0 <= stamp_ns // period_ns < n_samples:
        return events.OUT_OF_WINDOW
    return None


def value_problem(values: Sequence[float], length: int | None = None) -> str | None:
    """The drop reason of a list of values: the wrong length, or a NaN / infinity."""
    if length is not None and len(values) != length:
        return events.WRONG_LENGTH
    if not all(math.isfinite(value) for value in values):
        return events.NON_FINITE
    return None


@dataclass
class Drops:
    """Dropped inputs per reason; :meth:`add` returns the count of that reason so far."""

    by_reason: dict[str, int] = field(default_factory=dict)
    last: str | None = None  # the reason of the latest drop
    total: int = 0  # every reason (a node compares it around a call: did that call drop?)

    def add(self, reason: str) -> int:
        count = self.by_reason.get(reason, 0) + 1
        self.by_reason[reason] = count
        self.last = reason
        self.total += 1
        return count


@dataclass(frozen=True)
class PlantLimits:
    """What the plant does on a silent controller, and its safety bounds."""

    on_silence: str = STOP
    fault_force_n: float = (
        0.0  # realtime, 'wait': the force applied while the controller is silent
    )
    max_force_n: float = 1e5  # a valid force beyond this ends the run (DIVERGED)
    max_position_m: float = 1e3  # a position beyond this (or not finite) ends the run


@dataclass
class PlantCounts:
    """What went wrong with the forces, by kind."""

    rejected: int = 0  # non-finite forces
    stray: int = 0  # lockstep: a force for another sample than the one waited for
    timeouts: int = 0  # silences: no valid force within the timeout
    late: int = 0  # realtime: a force(i) that came after the step needing it was taken
    missing: int = 0  # realtime: a step over [j, j + 1] taken before force(j - delta) came
    first_late_sample: int = -1  # realtime: i of the first late force(i); -1: none
    first_missing_sample: int = -1  # realtime: j - delta of the first missing force; -1: none
    deadline_misses: int = 0  # realtime: a sample published later than due + tolerance
    fault_force_steps: int = 0  # realtime: steps taken with fault_force_n
    dropped: Drops = field(default_factory=Drops)  # every force not used, by reason


class Tick(NamedTuple):
    """What a plant's tick says: the force of a step to take now, and when to tick again."""

    force_n: float | None  # step the plant with this force now (then tick again); None: no step
    wait_s: float  # the seconds until the next tick is needed


class PlantProtocol(ABC):
    """The plant's protocol, lockstep or realtime behind the same methods: the node calls
    :meth:`published`, :meth:`on_force` and :meth:`on_tick`, and steps the plant with the
    force they return (None: no step now), without asking which mode it runs.

    Attributes shared by both: ``k`` (the sample published last, -1 before the start),
    ``finished``, ``fault``, ``counts``, ``notices``, ``silent`` (the controller is silent and
    the run goes on: lockstep, the simulated time stands still; realtime, ``fault_force_n``
    is applied), ``peer_reported`` (a peer has said why it is silent; set by the node) and
    ``non_finite_handling`` (what the plant does after a non-finite force, for its report).
    """

    n_samples: int
    period_ns: int
    limits: PlantLimits
    counts: PlantCounts
    k: int
    fault: Fault | None
    notices: list[Notice]
    finished: bool
    peer_reported: bool
    non_finite_handling: str

    @abstractmethod
    def published(self, k: int, now_s: float) -> float | None:
        """Sample k was published at ``now_s`` (monotonic s); the force to step with now, or
        None."""

    @abstractmethod
    def on_force(self, stamp_ns: int, force_n: float, now_s: float) -> float | None:
        """A force stamped ``stamp_ns`` (N), received at ``now_s`` (monotonic s); the force to
        step with now, or None."""

    @abstractmethod
    def is_due(self, now_s: float) -> bool:
        """Whether a step is due on the wall clock at ``now_s`` (the node then hands over the
        forces received until now before :meth:`on_tick`)."""

    @abstractmethod
    def on_tick(self, now_s: float) -> Tick:
        """The node's tick at ``now_s``: timeouts, and the step due now, if any."""

    @property
    @abstractmethod
    def silent(self) -> bool:
        """The controller is silent and the run goes on (``on_silence`` 'wait')."""

    def _checked_force(self, stamp_ns: int, force_n: float) -> int | None:
        """The sample of a force with a valid stamp and value, or None (dropped, counted)."""
        reason = stamp_problem(stamp_ns, self.period_ns, self.n_samples)
        if reason is None and not math.isfinite(force_n):
            reason = events.NON_FINITE
            self.counts.rejected += 1
        if reason is not None:
            self.counts.dropped.add(reason)
            return None
        return stamp_ns // self.period_ns

    def _within_limit(self, k: int, force_n: float) -> bool:
        """A force about to be used: beyond ``max_force_n`` it is not, and the run ends."""
        if abs(force_n) <= self.limits.max_force_n:
            return True
        self.counts.dropped.add(events.OUT_OF_RANGE)
        self._end(
            events.DIVERGED,
            exit_codes.DIVERGED,
            f'force {force_n!r} N for sample {k} is beyond max_force_n '
            f'{self.limits.max_force_n:g} N: not applied',
        )
        return False

    def check_positions(self, positions_m: Sequence[float]) -> None:
        """After a step: a position beyond ``max_position_m`` (or not finite) ends the run."""
        bound = self.limits.max_position_m
        if all(abs(q) <= bound for q in positions_m):  # False for NaN
            return
        self._end(
            events.DIVERGED,
            exit_codes.DIVERGED,
            f'positions {list(positions_m)} m beyond max_position_m {bound:g} m',
        )

    def _end(self, fault: str, exit_code: int, detail: str) -> None:
        if self.fault is None:
            self.fault = Fault(fault, exit_code, self.k, detail)
            self.notices.append(Notice(fault, self.k, detail))
        self.finished = True


@dataclass
class LockstepPlant(PlantProtocol):
    """Which force the lockstep plant applies, and when (see the module docstring).

    ``k`` is the sample published last (-1 before the start), ``awaited_k`` the sample of the
    force waited for (k - ``actuation_delay`` while the run steps; forces come in order);
    :meth:`published` is called when sample k is published, :meth:`on_force` with every force,
    :meth:`on_tick` from the node's timer. :meth:`published` and :meth:`on_force` return the
    force to apply over sample k (then the node steps, and publishes k + 1 unless k + 1 is
    the run's end), or None: :meth:`published` returns 0.0 for k < actuation_delay (force(k -
    delta) = 0 is held from the start), :meth:`on_force` None for a force no step uses (after
    the last step; :attr:`finished` once every force of the run is in). :meth:`on_tick` never
    steps: the steps come with the forces.
    """

    non_finite_handling = 'waiting for a valid force for this step'

    n_samples: int
    period_ns: int
    force_timeout_s: float
    first_force_timeout_s: float
    limits: PlantLimits = field(default_factory=PlantLimits)
    actuation_delay: int = 0  # delta: the step over [k, k + 1] applies force(k - delta)
    k: int = -1
    awaited_k: int = 0  # the sample of the force waited for
    finished: bool = False
    fault: Fault | None = None
    silent_since_s: float | None = None  # 'wait': the controller is silent since then
    counts: PlantCounts = field(default_factory=PlantCounts)
    notices: list[Notice] = field(default_factory=list)
    peer_reported: bool = False  # a peer has said why it is silent (set by the node)
    _wait_until_s: float = math.inf
    _report_grace: bool = False  # past the timeout, waiting for a peer's report

    @property
    def silent(self) -> bool:
        return self.silent_since_s is not None

    def published(self, k: int, now_s: float) -> float | None:
        """Sample k was published at ``now_s`` (monotonic s): wait for force(k - delta), the
        force of the step over [k, k + 1]; for k < delta that is 0, returned: step now."""
        self.k = k
        self._wait_until_s = now_s + self.wait_s()
        self._report_grace = False
        return 0.0 if k < self.actuation_delay else None

    def on_force(self, stamp_ns: int, force_n: float, now_s: float) -> float | None:
        """A force stamped ``stamp_ns``: the force to apply now, or None (``now_s`` unused:
        the timeout counts from the publication)."""
        k = self._checked_force(stamp_ns, force_n)
        if k is None or self.finished or self.k < 0:
            return None
        if k != self.awaited_k:
            self.counts.stray += 1
            wanted = self.awaited_k
            self.counts.dropped.add(events.DUPLICATE if k < wanted else events.OUT_OF_WINDOW)
            return None
        if not self._within_limit(k, force_n):
            return None
        if self.silent_since_s is not None:
            self.silent_since_s = None
            self.notices.append(Notice(events.PEER_RESUMED, k, 'a valid force arrived'))
        self.awaited_k = k + 1
        self._report_grace = False
        if self.awaited_k >= self.n_samples:
            self.finished = True  # every force of the run is in
        if self.k + 1 < self.n_samples:
            self._wait_until_s = -math.inf  # nothing to wait for until the next publish
        # else the forces after the last step: waited for from the last publish on
        if k + self.actuation_delay >= self.n_samples:
            return None  # answers the last measurement(s): no step of the run uses it
        return force_n

    def is_due(self, now_s: float) -> bool:
        """Never: a lockstep step is due when its force comes, not at a time."""
        return False

    def on_tick(self, now_s: float) -> Tick:
        """Check the force timeout; never a step, and the seconds until the next tick.

        'stop' with no peer report yet waits as long again (``wait_s``) for one: a controller
        that is alive says why it does not answer (its command is silent), and on a loaded
        machine that report may come after the timeout. A report (:attr:`peer_reported`)
        ends that wait at the next tick; a force in it goes on as usual.
        """
        return Tick(None, self._check_timeout(now_s))

    def _check_timeout(self, now_s: float) -> float:
        """The force timeout of :meth:`on_tick`; the seconds until the next tick."""
        if self.finished or self.k < 0 or self.silent_since_s is not None:
            return 0.1
        if self._report_grace and not self.peer_reported and now_s < self._wait_until_s:
            return min(self._wait_until_s - now_s, REPORT_POLL_S)
        if not self._report_grace and now_s < self._wait_until_s:
            return self._wait_until_s - now_s
        if self.limits.on_silence == STOP and not self._report_grace and not self.peer_reported:
            self._report_grace = True
            self._wait_until_s = now_s + self.wait_s()
            return REPORT_POLL_S
        self.counts.timeouts += 1
        detail = f'no valid force for sample {self.awaited_k} within {self.wait_s():g} s'
        if self._report_grace and not self.peer_reported:
            detail += f' (and {self.wait_s():g} s more for a report of why)'
        if self.limits.on_silence == STOP:
            self._end(events.PEER_SILENT, exit_codes.PEER_LOST, detail)
        else:
            self.silent_since_s = now_s
            self.notices.append(Notice(events.PEER_SILENT, self.k, detail + ': waiting'))
        return 0.1

    def wait_s(self) -> float:
        """How long the plant waits for the force awaited (s): the first one also covers the
        rest of the graph starting."""
        return self.first_force_timeout_s if self.awaited_k == 0 else self.force_timeout_s


@dataclass
class RealtimePlant(PlantProtocol):
    """Which samples the realtime plant steps, with which force (see the module docstring).

    :meth:`start` starts the clock (the node calls it once force(0) is there,
    :attr:`answered_first`); then :meth:`on_tick` at the deadline of sample k + 1 returns the
    force of the step over [k, k + 1], and :meth:`published` is told of k + 1 unless
    :attr:`finished`. :meth:`published` and :meth:`on_force` never step.
    """

    non_finite_handling = 'holding the last valid force'

    n_samples: int
    period_ns: int
    deadline_tolerance_s: float
    force_timeout_s: float = 0.05
    first_force_timeout_s: float = 30.0
    overload_budget: float = 1.0  # fraction of a window's samples; 1: never an overload
    budget_window: int = 1000  # samples
    limits: PlantLimits = field(default_factory=PlantLimits)
    actuation_delay: int = 0  # delta: the step over [k, k + 1] applies force(k - delta)
    k: int = -1
    finished: bool = False
    fault: Fault | None = None
    silent: bool = False  # 'wait': fault_force_n is applied
    peer_reported: bool = False  # unused: a silence is the timeout alone
    last_valid_force_n: float = 0.0
    counts: PlantCounts = field(default_factory=PlantCounts)
    notices: list[Notice] = field(default_factory=list)
    start_s: float = 0.0
    _latest_force_k: int = -1  # the force held for the next step (<= its sample k - delta)
    _newest_force_k: int = -1  # the newest valid force taken (held, or ahead of its step)
    _ahead: dict = field(default_factory=dict)  # sample -> force, for steps still to come
    _last_force_s: float = 0.0  # the silence clock: the last valid force, plus the stalls since
    _last_tick_s: float = 0.0  # when on_tick last ran
    _window_misses: int = 0
    _window_missing: int = 0
    _window_steps: int = 0
    _closed_window: tuple[int, int, int] = (0, 0, 0)  # the last window's counts

    @property
    def sample_period_s(self) -> float:
        return self.period_ns * 1e-9

    @property
    def answered_first(self) -> bool:
        """A valid force for sample 0 is there (the node starts the clock after it; with a
        delay it is applied over [delta, delta + 1], the first steps apply 0)."""
        return self._newest_force_k >= 0

    def start(self, now_s: float) -> None:
        """The clock of the run starts at ``now_s`` (sample 0 published, see
        :meth:`published`; its force may be there already)."""
        self.start_s = self._last_force_s = self._last_tick_s = now_s
        self.k = 0
        if self.n_samples <= 0:
            self.finished = True

    def on_force(self, stamp_ns: int, force_n: float, now_s: float) -> float | None:
        """A force stamped ``stamp_ns``, received at ``now_s``: held for the next step if it
        is that step's force(k - delta) or newer than the one held, kept for its own step if
        it is for a later one (delta > 0), else only counted; None: the steps come at the
        deadlines (:meth:`on_tick`)."""
        k = self._checked_force(stamp_ns, force_n)
        if k is None or self.finished or self.k < 0:
            return
        if k > self.k:  # no force answers a sample that has not been published
            self.counts.dropped.add(events.OUT_OF_WINDOW)
            return
        needed = self.k - self.actuation_delay  # the force of the next step, over [k, k + 1]
        if k < needed:  # its step is past
            self.counts.late += 1
            if self.counts.first_late_sample < 0:
                self.counts.first_late_sample = k
        if k <= needed:
            if k <= self._latest_force_k:
                return  # older than, or a duplicate of, the one held
            if not self._within_limit(k, force_n):
                return
            self._latest_force_k = k
            self.last_valid_force_n = force_n
        else:  # ahead of its step (delta > 0): kept until it comes
            if k in self._ahead:
                return  # a duplicate
            if not self._within_limit(k, force_n):
                return
            self._ahead[k] = force_n
        self._newest_force_k = max(self._newest_force_k, k)
        self._last_force_s = now_s
        if self.silent:
            self.silent = False
            self.notices.append(Notice(events.PEER_RESUMED, self.k, 'valid forces again'))

    def due_s(self) -> float:
        """When the next sample is due (monotonic s)."""
        return self.start_s + (self.k + 1) * self.sample_period_s

    def is_due(self, now_s: float) -> bool:
        """Sample k + 1 is due at ``now_s`` (its deadline has passed) and the run goes on."""
        return not self.finished and self.k >= 0 and now_s >= self.due_s()

    def on_tick(self, now_s: float) -> Tick:
        """If sample k + 1 is due at ``now_s``: the force of the step over [k, k + 1] (the
        node steps, then calls :meth:`published` with k + 1 unless :attr:`finished`), no wait;
        else no step, and the seconds until it is due (0 once the run is over)."""
        if self.finished or self.k < 0:
            return Tick(None, 0.0)
        self._excuse_own_stall(now_s)
        if now_s < self.due_s():
            return Tick(None, self.due_s() - now_s)
        return Tick(self._step(now_s), 0.0)

    def _step(self, now_s: float) -> float | None:
        """The step due at ``now_s``: count the misses; its force, None if a fault ended the
        run."""
        counts = self.counts
        miss = now_s - self.due_s() > self.deadline_tolerance_s
        counts.deadline_misses += miss
        self._check_silence(now_s)
        if self.finished:
            return None
        needed = self.k - self.actuation_delay  # this step, over [k, k + 1], applies it
        self._hold_forces_up_to(needed)
        if self.silent:
            counts.fault_force_steps += 1
            force_n = self.limits.fault_force_n
        else:
            # force(k - delta) has not arrived (force(j) = 0 for j < 0 is always there)
            missing = 0 <= needed and self._latest_force_k < needed
            counts.missing += missing
            if missing and counts.first_missing_sample < 0:
                counts.first_missing_sample = needed
            # before the first force, silence (first_force_timeout_s) decides, not the budget
            self._window_missing += missing and self._newest_force_k >= 0
            force_n = self.last_valid_force_n
        self._window_misses += miss
        self._window_steps += 1
        if self._window_steps >= self.budget_window:
            self._check_budget()
        if self.k + 1 >= self.n_samples:
            self.finished = True
        return force_n

    def _hold_forces_up_to(self, needed: int) -> None:
        """The forces kept ahead of their steps whose step has come: the newest is held."""
        for sample in sorted(j for j in self._ahead if j <= needed):
            force_n = self._ahead.pop(sample)
            if sample > self._latest_force_k:
                self._latest_force_k, self.last_valid_force_n = sample, force_n

    def _excuse_own_stall(self, now_s: float) -> None:
        """A gap since the last tick beyond a period and the deadline tolerance is the
        plant's own loop not running: the silence clock does not count it (at most up to
        ``now_s``)."""
        stall_s = now_s - self._last_tick_s - self.sample_period_s - self.deadline_tolerance_s
        if stall_s > 0.0:
            self._last_force_s = min(now_s, self._last_force_s + stall_s)
        self._last_tick_s = now_s

    def _check_silence(self, now_s: float) -> None:
        if self.silent:
            return
        timeout_s = (
            self.force_timeout_s if self._newest_force_k >= 0 else self.first_force_timeout_s
        )
        if now_s - self._last_force_s <= timeout_s:
            return
        self.counts.timeouts += 1
        detail = f'no valid force for {now_s - self._last_force_s:.3f} s (timeout {timeout_s:g} s)'
        if self.limits.on_silence == STOP:
            self._end(events.PEER_SILENT, exit_codes.PEER_LOST, detail)
            return
        self.silent = True
        self.notices.append(
            Notice(
                events.FAULT_FORCE,
                self.k,
                f'{detail}: applying fault_force_n {self.limits.fault_force_n:g} N',
            )
        )

    def window_counts(self) -> tuple[int, int, int]:
        """(deadline misses, missing forces, samples) of the current budget window, or of the
        window just closed while the current one has no sample yet (a fault that ended the
        run closed it)."""
        if self._window_steps:
            return (self._window_misses, self._window_missing, self._window_steps)
        return self._closed_window

    def _check_budget(self) -> None:
        """At the end of a budget window: more misses than the budget allows end the run."""
        allowed = self.overload_budget * self._window_steps
        misses, missing, steps = self._window_misses, self._window_missing, self._window_steps
        self._closed_window = (misses, missing, steps)
        self._window_misses = self._window_missing = self._window_steps = 0
        if misses <= allowed and missing <= allowed:
            return
        self._end(
            events.OVERLOAD,
            exit_codes.OVERLOAD,
            f'{misses} deadline misses and {missing} missing forces in the last {steps} samples, '
            f'budget {self.overload_budget:.1%} ({allowed:.0f})',
        )

    def published(self, k: int, now_s: float) -> float | None:
        """Sample k (the one after the step) was published; never a step (``now_s`` unused:
        the deadlines count from :meth:`start`)."""
        self.k = k


class Measurement(NamedTuple):
    """One measurement on the controller's path, from its arrival to its answer: sample k,
    its stamp k h (ns), the measured positions (m, one per mass) and, once it is answered,
    r(k) (m; None: not an update instant, or no reference yet: the force is held)."""

    k: int
    stamp_ns: int
    positions_m: Sequence[float]
    reference_m: float | None = None


@dataclass
class ControllerAnswers:
    """Which measurements the controller answers, in which order, with which reference."""

    lockstep: bool
    updates_at: Callable[[int], bool]
    n_samples: int = 2**62
    period_ns: int = 1
    n_masses: int | None = None  # None: any number of positions
    reference_timeout_s: float = math.inf
    measurement_timeout_s: float = math.inf  # after the first: the plant is silent
    dropped: Drops = field(default_factory=Drops)
    notices: list[Notice] = field(default_factory=list)
    _pending: deque = field(default_factory=deque)
    _references: dict = field(default_factory=dict)  # lockstep: k -> r(k)
    _in_order: bool = True  # references were added by increasing k: the first is the least
    _last_reference_k: int | None = None
    _last_taken_k: int | None = None  # the last measurement accepted
    _answered_k: int = -1  # lockstep: r(j) for j <= this is no longer needed
    _held_reference: float | None = None  # realtime: r(j) of the newest j answered or passed
    _held_k: int = -1
    _newest_reference_k: int = -1  # the largest k of any reference taken
    _reference_s: float = -math.inf  # when the latest reference arrived
    _measurement_s: float | None = None  # when the last measurement arrived
    _waiting_since_s: float | None = None  # lockstep: the first pending waits for r(k) since
    _reference_silent: bool = False
    _final_reference: bool = False  # the latest reference is r(n - 1): held to the end
    _plant_silent: bool = False

    def add_reference(self, stamp_ns: int, reference_m: float, now_s: float = 0.0) -> str | None:
        """A reference; returns the drop reason, or None when it was taken."""
        reason = stamp_problem(stamp_ns, self.period_ns, self.n_samples)
        if reason is None and not math.isfinite(reference_m):
            reason = events.NON_FINITE
        k = stamp_ns // self.period_ns
        # any sample of the run ahead of the last answered one is kept (a command leads by up
        # to 900, a replay or a controller that comes up late by any amount; realtime: a
        # command whose clock started before the plant's by that much); at most n_samples are
        # ever held
        if reason is None and k in self._references:
            reason = events.DUPLICATE
        elif reason is None and k <= (self._answered_k if self.lockstep else self._held_k):
            reason = events.DUPLICATE
        if reason is not None:
            self.dropped.add(reason)
            return reason
        self._reference_s = now_s
        self._final_reference = k == self.n_samples - 1
        if self._reference_silent:
            self._reference_silent = False
            self.notices.append(Notice(events.PEER_RESUMED, k, 'references again'))
        self._newest_reference_k = max(self._newest_reference_k, k)
        if not self.lockstep and k <= self._answered_k:  # behind the plant: the newest held
            self._held_reference, self._held_k = reference_m, k
            return None
        if self._last_reference_k is not None and k <= self._last_reference_k:
            self._in_order = False
        self._last_reference_k = k
        self._references[k] = reference_m
        return None

    def add_measurement(
        self, stamp_ns: int, positions_m: Sequence[float], now_s: float = 0.0
    ) -> str | None:
        """A measurement stamped ``stamp_ns`` with its positions (m); returns the drop reason,
        or None when it was taken (then it waits for :meth:`next_answer`)."""
        reason = stamp_problem(stamp_ns, self.period_ns, self.n_samples)
        if reason is None:
            reason = value_problem(positions_m, self.n_masses)
        k = stamp_ns // self.period_ns
        last = self._last_taken_k
        if reason is None and last is not None:
            if k <= last:
                reason = events.DUPLICATE
            elif self.lockstep and k != last + 1:
                reason = events.OUT_OF_WINDOW  # the plant publishes every sample in turn
        if reason is not None:
            self.dropped.add(reason)
            return reason
        self._last_taken_k = k
        self._measurement_s = now_s
        if self._plant_silent:
            self._plant_silent = False
            self.notices.append(Notice(events.PEER_RESUMED, k, 'measurements again'))
        self._pending.append(Measurement(k, stamp_ns, positions_m))
        return None

    @property
    def pending(self) -> int:
        return len(self._pending)

    def reference_fresh(self, now_s: float, k: int | None = None) -> bool:
        """Realtime: the command is ahead of sample ``k`` (it sent r(j), j >= k), or a
        reference arrived within ``reference_timeout_s``, or the last one of the run did (the
        command has finished; the plant's clock may have started later)."""
        if self._final_reference or now_s - self._reference_s <= self.reference_timeout_s:
            return True
        return k is not None and self._newest_reference_k >= k

    def _realtime_reference(self, k: int) -> float | None:
        """r(k), else the newest r(j), j < k (None before the first); forgets r(j <= k)."""
        newest = self._drop_references_up_to(k)
        if newest is not None:
            self._held_k, self._held_reference = newest
        return self._held_reference

    def next_answer(self, now_s: float, publish_ready: bool) -> Measurement | None:
        """The next measurement to answer, with its r(k), or None: one whose inputs are all
        there, once ``publish_ready`` (the node's subscribers are there). Realtime, with no
        fresh reference: the measurement is dropped unanswered; before the first reference
        none is answered (the newest waits), so a realtime run whose command comes up after
        the plant and controller starts its clock only once it is there."""
        while self._pending:
            sample = self._pending[0]
            k = sample.k
            reference = None
            if not self.lockstep:
                if self._newest_reference_k < 0:  # no command yet: wait, with the newest only
                    while len(self._pending) > 1:  # (the plant's clock waits for force(0))
                        self._pending.popleft()
                    return None
                if not self.reference_fresh(now_s, k):
                    self._pending.popleft()  # withheld: the plant sees a silent controller
                    continue
                if not publish_ready:
                    return None
                held = self._realtime_reference(k)  # None while only later r(j) came: hold
                self._answered_k = k
                self._pending.popleft()
                return sample._replace(reference_m=held if self.updates_at(k) else None)
            elif self.updates_at(k):
                reference = self._references.get(k)
                if reference is None:
                    if self._waiting_since_s is None:
                        self._waiting_since_s = now_s
                    return None  # wait for r(k)
                self._waiting_since_s = None
            if not publish_ready:
                return None
            self._pending.popleft()
            self._waiting_since_s = None
            if self.lockstep:
                self._answered_k = k
                self._drop_references_up_to(k)
            return sample._replace(reference_m=reference)
        return None

    def on_tick(self, now_s: float) -> None:
        """Report (once per silence) a command or a plant that went silent."""
        if not self._reference_silent:
            if self.lockstep:
                waited = self._waiting_since_s
                silent = waited is not None and now_s - waited > self.reference_timeout_s
            else:
                silent = self._measurement_s is not None and not self.reference_fresh(
                    now_s, self._last_taken_k
                )
            if silent:
                self._reference_silent = True
                k = self._pending[0].k if self._pending else (self._last_taken_k or 0)
                self.notices.append(
                    Notice(
                        events.PEER_SILENT,
                        k,
                        f'no reference within {self.reference_timeout_s:g} s: the command is '
                        'silent; no force is published until it is back',
                    )
                )
        last = self._measurement_s
        if not self._plant_silent and last is not None:
            if now_s - last > self.measurement_timeout_s:
                self._plant_silent = True
                self.notices.append(
                    Notice(
                        events.PEER_SILENT,
                        self._last_taken_k or 0,
                        f'no measurement for {self.measurement_timeout_s:g} s: the plant is '
                        'silent or finished',
                    )
                )

    def _drop_references_up_to(self, k: int) -> tuple[int, float] | None:
        """Forget r(j) for every j <= k (answered, or older than an answered sample); the
        newest forgotten (j, r(j)), None when there was none."""
        references = self._references
        newest = None
        if self._in_order:  # insertion order is key order: drop from the front
            while references:
                first = next(iter(references))
                if first > k:
                    break
                newest = (first, references.pop(first))
            return newest
        for old in sorted(j for j in references if j <= k):
            newest = (old, references.pop(old))
        keys = list(references)
        self._in_order = all(a < b for a, b in zip(keys, keys[1:], strict=False))
        self._last_reference_k = keys[-1] if keys else None
        return newest


@dataclass
class ClockFollower:
    """Lockstep command: the references to publish for each /clock (see the module docstring).

    The clock must advance one sample at a time, or repeat: the plant's resume handshake, after
    which the references from that sample on are published again (a restarted controller
    needs them); the first clock may be any sample (a restarted command joins a run under way).
    """

    n_samples: int
    period_ns: int
    lead: int
    next_k: int = 0  # the next reference to publish
    horizon: int = -1  # publish up to this sample
    last_clock_k: int | None = None
    dropped: Drops = field(default_factory=Drops)

    def __post_init__(self):
        self.horizon = min(self.lead - 1, self.n_samples - 1)

    def on_clock(self, stamp_ns: int) -> str | None:
        """A /clock; returns the drop reason, or None (then publish up to :attr:`horizon`)."""
        reason = stamp_problem(stamp_ns, self.period_ns, self.n_samples)
        k = stamp_ns // self.period_ns
        last = self.last_clock_k
        if reason is None and last is not None and k not in (last, last + 1):
            reason = events.DUPLICATE if k < last else events.OUT_OF_WINDOW
        if reason is not None:
            self.dropped.add(reason)
            return reason
        if last is None and k > self.next_k:
            self.next_k = k  # joined a run under way: the past is not needed
        if k == last:
            self.next_k = min(self.next_k, k)  # the resume handshake: from k on, again
        self.last_clock_k = k
        self.horizon = min(max(self.horizon, k + self.lead), self.n_samples - 1)
        return None

    def resend(self) -> int:
        """A subscriber joined while the clock stands still: publish again from the sample of
        the last clock (from 0 before the first); returns that sample."""
        start = 0 if self.last_clock_k is None else self.last_clock_k
        self.next_k = min(self.next_k, start)
        return start

    def to_publish(self) -> range:
        """The samples to publish now (then call :meth:`published` with the last)."""
        return range(self.next_k, self.horizon + 1)

    def published(self, k: int) -> None:
        self.next_k = k + 1
