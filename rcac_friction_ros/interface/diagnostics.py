"""Node health for ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): statistics and levels.

ROS-free: the nodes (nodes/diagnostics.py) read their counters once per diagnostics period
into a reading (cumulative counts, monotonic wall time, CPU times), and :func:`plant_status` /
:func:`controller_status` turn two consecutive readings and the node's state into one
:class:`Status`: a level (:data:`OK`, :data:`WARN`, :data:`ERROR`, the values of
diagnostic_msgs/DiagnosticStatus), a one-line message and the ``values`` as (key, string)
pairs. Nothing here runs per sample except :meth:`DurationStats.add` (O(1): a list append, a
sum, a max); everything else runs once per period. The keys and levels are documented in
docs/ros_interface.md ("Health on /diagnostics").

Levels
------
Plant (realtime): ERROR when a fault ended the run or the current overload-budget window has
used more than its budget (the run ends at the window's end); WARN when the controller is
silent (``on_silence: wait``: the fault force is applied), when deadline misses or missing
forces exceed :data:`WARN_FRACTION` of the period's samples, or when the current window has
used :data:`BUDGET_WARN` of its budget; else OK. Plant (lockstep): rate and CPU only; ERROR on
a fault, WARN while the controller is silent past ``force_timeout_s``, else OK.
Controller: ERROR when the controller raised a numerical error in the period (the last finite
force is held); WARN while a peer is silent (before the run's last sample), when inputs were
dropped in the period, or when a misuse condition of core/misuse.py holds now (peak |u| beyond
``SPIKE_RATIO`` x RMS u; |u| at the limit in more than ``SATURATED_FRACTION`` of the last
steady window); else OK.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from ..core.misuse import SATURATED_FRACTION, SPIKE_RATIO

OK = 0
WARN = 1
ERROR = 2
STALE = 3
"""diagnostic_msgs/DiagnosticStatus levels (its byte constants)."""
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}

WARN_FRACTION = 0.01
"""WARN when more than this fraction of a period's samples missed their deadline, or had no
force (realtime plant): 10 in one second at 1 kHz, a fifth of the default budget (5 %)."""
BUDGET_WARN = 0.5
"""WARN when the current overload-budget window has used this fraction of its budget."""
DURATION_CAPACITY = 10_000
"""Durations kept per period for the percentiles (10 s of updates at 1 kHz); beyond it only
the count, sum and maximum go on."""


@dataclass(frozen=True)
class Status:
    """One DiagnosticStatus, ROS-free: level, one-line message, (key, value string) pairs."""

    level: int
    message: str
    values: tuple[tuple[str, str], ...]

    @property
    def level_name(self) -> str:
        return LEVEL_NAMES[self.level]


def number(value: float | None) -> str:
    """A value as the KeyValue string: 6 significant digits, ``nan`` for None."""
    if value is None:
        return 'nan'
    return f'{value:.6g}'


def percentile(sorted_values: Sequence[float], q: float) -> float:
    """The ``q`` th percentile (0..100) of ascending ``sorted_values`` by linear interpolation
    between closest ranks (numpy.percentile's default method); NaN when empty."""
    if not sorted_values:
        return math.nan
    position = (len(sorted_values) - 1) * q / 100.0
    below = math.floor(position)
    above = min(below + 1, len(sorted_values) - 1)
    fraction = position - below
    return sorted_values[below] + (sorted_values[above] - sorted_values[below]) * fraction


class DurationStats:
    """Durations (s) of one period: :meth:`add` per event is O(1); :meth:`summary` once.

    Keeps up to ``capacity`` values for the percentiles and, beyond it, the count, sum and
    maximum of all.
    """

    def __init__(self, capacity: int = DURATION_CAPACITY):
        if capacity < 1:
            raise ValueError(f'capacity = {capacity!r} is invalid: allowed an integer >= 1')
        self._capacity = capacity
        self.clear()

    def clear(self) -> None:
        """Start a new period."""
        self._values: list[float] = []
        self._count = 0
        self._sum_s = 0.0
        self._max_s = 0.0

    def add(self, duration_s: float) -> None:
        self._count += 1
        self._sum_s += duration_s
        if duration_s > self._max_s:
            self._max_s = duration_s
        if len(self._values) < self._capacity:
            self._values.append(duration_s)

    @property
    def count(self) -> int:
        return self._count

    def summary(self) -> tuple[float, float, float, float]:
        """(mean, p50, p99, max) in s of the period so far; NaN each when it is empty."""
        if not self._count:
            return (math.nan, math.nan, math.nan, math.nan)
        values = sorted(self._values)
        return (
            self._sum_s / self._count,
            percentile(values, 50.0),
            percentile(values, 99.0),
            self._max_s,
        )


def budget_used(misses: int, missing: int, overload_budget: float, window_samples: int) -> float:
    """The fraction of the overload budget the worse of deadline misses and missing forces has
    used in a budget window of ``window_samples`` (RealtimePlant: more than
    ``overload_budget * window_samples`` of either ends the run: a value above 1). A budget of
    0 is used up (inf) by the first miss."""
    worst = max(misses, missing)
    allowed = overload_budget * window_samples
    if allowed <= 0.0:
        return 0.0 if worst == 0 else math.inf
    return worst / allowed


def realtime_window_counts(plant) -> tuple[int, int, int]:
    """(deadline misses, missing forces, samples) of a
    :class:`~rcac_friction_ros.interface.protocol.RealtimePlant`'s current budget window (the
    one just closed while the current one is empty: :meth:`RealtimePlant.window_counts`)."""
    return plant.window_counts()


@dataclass(frozen=True)
class Reading:
    """A node's cumulative counters at one instant.

    Attributes
    ----------
    wall_s : monotonic wall time (s).
    process_cpu_s : CPU time of the whole process (``time.process_time``: every node and
        middleware thread of the process; nodes composed in one process share it).
    thread_cpu_s : CPU time of the thread that spins the node (``time.thread_time``).
    samples : samples stepped (plant) or measurements answered (controller) so far.
    misses, late, missing : realtime plant: deadline misses, late forces, missing forces.
    dropped : inputs dropped (every reason).
    errors : controller: numerical errors (the last finite force held).
    """

    wall_s: float
    process_cpu_s: float
    thread_cpu_s: float
    samples: int
    misses: int = 0
    late: int = 0
    missing: int = 0
    dropped: int = 0
    errors: int = 0


@dataclass(frozen=True)
class _Period:
    """What happened between two readings."""

    duration_s: float
    samples: int
    rate_hz: float
    process_cpu_ms_per_sample: float | None
    thread_cpu_ms_per_sample: float | None
    process_cpu_percent: float

    @classmethod
    def between(cls, before: Reading, now: Reading) -> _Period:
        duration_s = max(now.wall_s - before.wall_s, 1e-9)
        samples = now.samples - before.samples
        process_s = now.process_cpu_s - before.process_cpu_s
        thread_s = now.thread_cpu_s - before.thread_cpu_s
        return cls(
            duration_s,
            samples,
            samples / duration_s,
            process_s * 1e3 / samples if samples else None,
            thread_s * 1e3 / samples if samples else None,
            100.0 * process_s / duration_s,
        )

    def values(self, total: int, rate_key: str) -> list[tuple[str, str]]:
        return [
            (rate_key, number(self.rate_hz)),
            ('samples', str(total)),
            ('process_cpu_ms_per_sample', number(self.process_cpu_ms_per_sample)),
            ('thread_cpu_ms_per_sample', number(self.thread_cpu_ms_per_sample)),
            ('process_cpu_percent', number(self.process_cpu_percent)),
        ]


@dataclass(frozen=True)
class PlantState:
    """The plant's state at a reading (not counters).

    Attributes
    ----------
    realtime : the timing mode is realtime.
    started : sample 0 is out and (realtime) the clock runs.
    finished : the run is over (its last sample, or a fault).
    fault : the fault that ended the run, one line (``overload: ...``); None.
    controller_silent : no valid force within the timeout (``on_silence: wait``; lockstep:
        the simulated time stands still, realtime: the fault force is applied).
    periods_ms : realtime: p50, p99 and max of the sample periods of the period (ms).
    budget_used : realtime: :func:`budget_used` of the current budget window.
    """

    realtime: bool
    started: bool = True
    finished: bool = False
    fault: str | None = None
    controller_silent: bool = False
    periods_ms: tuple[float, float, float] | None = None
    budget_used: float | None = None


def plant_status(before: Reading, now: Reading, state: PlantState) -> Status:
    """The plant's health over the period from ``before`` to ``now`` (see the module
    docstring for the levels)."""
    period = _Period.between(before, now)
    values = period.values(now.samples, 'samples_per_s')
    misses = now.misses - before.misses
    missing = now.missing - before.missing
    late = now.late - before.late
    if state.realtime:
        p50, p99, peak = state.periods_ms or (math.nan, math.nan, math.nan)
        values += [
            ('period_p50_ms', number(p50)),
            ('period_p99_ms', number(p99)),
            ('period_max_ms', number(peak)),
            ('deadline_misses', str(misses)),
            ('late_forces', str(late)),
            ('missing_forces', str(missing)),
            ('deadline_misses_total', str(now.misses)),
            ('late_forces_total', str(now.late)),
            ('missing_forces_total', str(now.missing)),
            ('overload_budget_used', number(state.budget_used)),
        ]
    values.append(('dropped_forces_total', str(now.dropped)))
    level, message = _plant_level(period, state, misses, missing)
    return Status(level, message, tuple(values))


def _plant_level(period: _Period, state: PlantState, misses: int, missing: int):
    if state.fault is not None:
        return ERROR, f'run ended by a fault: {state.fault}'
    used = state.budget_used
    if state.realtime and used is not None and used > 1.0:
        return ERROR, f'overload budget exhausted ({used:.0%} of it in the current window)'
    if state.controller_silent:
        return WARN, 'controller silent: no valid force within its timeout'
    if state.finished:
        return OK, f'run complete: {period.samples} samples in the last {period.duration_s:.1f} s'
    if not state.started:
        return OK, 'waiting for discovery and the first force'
    if state.realtime:
        problems = []
        if period.samples and misses > WARN_FRACTION * period.samples:
            problems.append(f'{misses} deadline misses')
        if period.samples and missing > WARN_FRACTION * period.samples:
            problems.append(f'{missing} missing forces')
        if problems:
            return WARN, ' and '.join(problems) + f' in {period.samples} samples'
        if used is not None and used >= BUDGET_WARN:
            return WARN, f'{used:.0%} of the overload budget used in the current window'
    return OK, f'{period.rate_hz:.0f} samples/s'


@dataclass(frozen=True)
class ControllerState:
    """The controller's state at a reading (not counters).

    Attributes
    ----------
    started : it has answered a measurement.
    finished : it has answered the run's last sample.
    silent_peers : peers silent now (its ``peer_silent`` events not followed by a
        ``peer_resumed``).
    update_s : (mean, p50, p99, max) of the controller updates of the period (s,
        :meth:`DurationStats.summary`).
    force_limit_now_n : the force limit now (RCAC's growing bound), None without one.
    saturated_fraction : share of the last steady window with |u| at the limit (core/misuse.py);
        None without the check or before the window is full.
    peak_to_rms : peak |u| / RMS u of the run so far; None before any force.
    misuse_events : ``startup_spike`` and ``saturated`` events so far.
    """

    started: bool = True
    finished: bool = False
    silent_peers: int = 0
    update_s: tuple[float, float, float, float] = (math.nan,) * 4
    force_limit_now_n: float | None = None
    saturated_fraction: float | None = None
    peak_to_rms: float | None = None
    misuse_events: int = 0


def controller_status(before: Reading, now: Reading, state: ControllerState) -> Status:
    """The controller's health over the period from ``before`` to ``now`` (see the module
    docstring for the levels)."""
    period = _Period.between(before, now)
    values = period.values(now.samples, 'answers_per_s')
    dropped = now.dropped - before.dropped
    errors = now.errors - before.errors
    mean_s, p50_s, p99_s, max_s = state.update_s
    saturated = (
        state.saturated_fraction is not None and state.saturated_fraction > SATURATED_FRACTION
    )
    spike = state.peak_to_rms is not None and state.peak_to_rms > SPIKE_RATIO
    values += [
        ('update_mean_ms', number(mean_s * 1e3)),
        ('update_p50_ms', number(p50_s * 1e3)),
        ('update_p99_ms', number(p99_s * 1e3)),
        ('update_max_ms', number(max_s * 1e3)),
        ('dropped_inputs', str(dropped)),
        ('dropped_inputs_total', str(now.dropped)),
        ('numerical_errors_total', str(now.errors)),
        ('force_limit_now_n', number(state.force_limit_now_n)),
        ('saturated_fraction', number(state.saturated_fraction)),
        ('peak_to_rms_u', number(state.peak_to_rms)),
        ('saturated', str(saturated).lower()),
        ('misuse_events_total', str(state.misuse_events)),
    ]
    if errors:
        level, message = ERROR, f'{errors} numerical errors: the last finite force is held'
    elif state.silent_peers and not state.finished:
        level, message = WARN, f'{state.silent_peers} peer(s) silent (see /rcac/events)'
    elif saturated:
        level, message = WARN, f'saturated: |u| at the limit in {state.saturated_fraction:.0%}'
        message += ' of the last steady window'
    elif spike:
        level, message = WARN, f'start-up spike: peak |u| = {state.peak_to_rms:.0f} x RMS u'
    elif dropped:
        level, message = WARN, f'{dropped} inputs dropped in the last {period.duration_s:.1f} s'
    elif state.finished:
        level, message = OK, f'run complete: {now.samples} measurements answered'
    elif not state.started:
        level, message = OK, 'waiting for the first measurement'
    else:
        level, message = OK, f'{period.rate_hz:.0f} answers/s'
    return Status(level, message, tuple(values))


__all__ = [
    'BUDGET_WARN',
    'DURATION_CAPACITY',
    'ERROR',
    'LEVEL_NAMES',
    'OK',
    'STALE',
    'WARN',
    'WARN_FRACTION',
    'ControllerState',
    'DurationStats',
    'PlantState',
    'Reading',
    'Status',
    'budget_used',
    'controller_status',
    'number',
    'percentile',
    'plant_status',
    'realtime_window_counts',
]
