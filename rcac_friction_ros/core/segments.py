"""Metrics per segment of a run whose world changes mid-run (``scenario.events``, :mod:`.events`).

The events that apply (those at a sample 0 < k < n of a run of n samples,
:func:`~.events.event_samples`) cut the run into segments [0, k_1), [k_1, k_2), ...,
[k_last, n); events at the same sample make one boundary. Each segment is measured as
:func:`~.analysis.analyse` measures a whole run, with the command *in effect* there
(:func:`~.events.scenario_at` at its first sample):

- A, the amplitude of that command (``CommandConfig.amplitude_m``: the sum of the tone
  amplitudes, or the step height), scales z = r - y (Eq. (18)) as in the whole-run metrics;
- the steady window is the segment's last command period (z of a converged loop is
  T-periodic, so one whole period gives its RMS without a partial-period bias and is where
  the tone metrics of Eqs. (23)-(30) are taken for a whole run). A segment shorter than one
  period, or a step command (no period), uses its last half instead: the half furthest from
  the event, the counterpart of the last 10 % of a run that a step's whole-run metrics use.
  ``window`` says which (``'last_period'`` or ``'last_half'``);
- over that window: RMS z / A, max |z| / A and RMS u (N);
- peak |u| (N) and peak |z| / A over the whole segment: what an event costs in force and in
  error is its transient.

Per event (the segment that starts at it): the time from the event's sample to the first
sample from which |z| <= 0.01 A holds for at least ``settling_hold_s``: the rule of the
whole-run settling times (:func:`~.windows.settling_hold_s`, one period of the command in
effect; for a segment measured over its last half, that half), the hold complete within the
segment; None when |z| does not re-enter so within the segment. A hold of a full period
rejects an error that only passes through zero (a T-periodic error leaving the band does so
in every period). Also, for comparison with the segment before: that segment's peak |u| over
its steady window (its last period before the event) and its RMS z / A.

The metrics are folded chunk by chunk (:class:`SegmentFold`, exact under any split, as
:class:`~.metric_fold.MetricFold` is), so a full history, a metrics-only run and a recording
(whose ``SimulationResult`` is rebuilt from the messages; a missing sample is NaN and counts
as outside the band) give the same numbers; :func:`segment_metrics` folds whole arrays.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .events import event_samples, scenario_at
from .windows import held_long_enough, settling_hold_s, whole_periods_window

REENTRY_BAND = 0.01
"""The re-entry band after an event, as a fraction of the amplitude A in effect."""

LAST_PERIOD, LAST_HALF = 'last_period', 'last_half'
"""The steady window of a segment: its last command period, or its last half."""

_WINDOW_PEAK = 'window_peak_abs_u_n'  # max |u| over a segment's window: the next one's 'before'


@dataclass(frozen=True)
class SegmentMetrics:
    """The metrics of one segment [start_sample, stop_sample) (see the module docstring).

    Attributes
    ----------
    start_sample, stop_sample : the segment's samples (stop excluded).
    start_s, stop_s : their times k h (s).
    events : names of the events applied at ``start_sample`` (empty for the first segment).
    amplitude_m : A of the command in effect (m).
    period_s : its period T (s), None for a step.
    window : ``'last_period'`` or ``'last_half'``; ``window_s`` its length (s).
    rms_z_over_amplitude, max_abs_z_over_amplitude : over the window (None for A = 0).
    rms_u_n : RMS u over the window (N).
    peak_abs_u_n : max |u| over the segment (N).
    peak_abs_z_over_amplitude : max |z| / A over the segment (None for A = 0).
    settling_hold_s : how long |z| must stay inside the band to count as re-entered (s).
    reentry_1pct_s : time from the event to the re-entry into |z| <= 0.01 A (s); None for the
        first segment, for A = 0, or when |z| does not re-enter within the segment.
    peak_abs_u_before_n, rms_z_over_amplitude_before : the previous segment's max |u| and
        RMS z / A over its window (None for the first segment).
    """

    start_sample: int
    stop_sample: int
    start_s: float
    stop_s: float
    events: tuple[str, ...]
    amplitude_m: float
    period_s: float | None
    window: str
    window_s: float
    rms_z_over_amplitude: float | None
    max_abs_z_over_amplitude: float | None
    rms_u_n: float
    peak_abs_u_n: float
    peak_abs_z_over_amplitude: float | None
    settling_hold_s: float
    reentry_1pct_s: float | None
    peak_abs_u_before_n: float | None
    rms_z_over_amplitude_before: float | None

    def to_dict(self) -> dict:
        """The fields as a dict (``events`` a list)."""
        return {**asdict(self), 'events': list(self.events)}


def segment_bounds(scenario, n_samples: int) -> list[tuple[int, int]]:
    """[(0, k_1), (k_1, k_2), ..., (k_last, n_samples)] at the distinct samples 0 < k <
    n_samples where events of ``scenario`` apply; [(0, n_samples)] without any."""
    starts = [0, *event_samples(scenario.events, n_samples)]
    return list(zip(starts, [*starts[1:], n_samples], strict=True))


def segment_window(scenario, start: int, stop: int) -> tuple[slice, str]:
    """(the steady window in sample indices, ``'last_period'`` or ``'last_half'``) of the
    segment [start, stop) under ``scenario``'s command (the one in effect there)."""
    length = stop - start
    command = scenario.command
    if command.kind != 'step':
        window = whole_periods_window(length, scenario.plant.sample_period_s, command.period_s())
        if window is not None:
            return slice(start + window.start, stop), LAST_PERIOD
    return slice(stop - max(1, (length + 1) // 2), stop), LAST_HALF


def _hold_samples(hold_s: float, h_s: float) -> int:
    """The fewest samples m >= 1 whose span m h counts as a hold of ``hold_s`` (the last
    sample holds for one sample period, as in the whole-run settling times)."""
    m = max(1, math.ceil(hold_s / h_s))
    while m > 1 and held_long_enough((m - 1) * h_s, hold_s):
        m -= 1
    while not held_long_enough(m * h_s, hold_s):
        m += 1
    return m


def _relative(value: float, scale: float) -> float | None:
    return None if scale == 0.0 else value / scale


class _Segment:
    """One segment's fold: the tail of z and u its window can need, peak |u|, and the runs
    of samples inside the re-entry band."""

    def __init__(self, scenario, start: int, stop: int, names: tuple[str, ...]):
        self.scenario = scenario_at(scenario, start)
        self.start, self.stop, self.names = start, stop, names
        self.h_s = scenario.plant.sample_period_s
        window, _ = segment_window(self.scenario, start, stop)
        self.tail = window.stop - window.start  # a shorter segment's window is no longer
        self.z, self.u = np.zeros(0), np.zeros(0)
        self.peak_u = self.peak_z = None
        self.amplitude_m = self.scenario.command.amplitude_m
        # first_reach[m]: the first sample of the first run of >= m samples inside the band
        # (-1: none yet), for every m up to the hold of the whole segment (a segment cut
        # short by an early stop holds for less); kept for the segments after an event
        self.first_reach = None
        if names and self.amplitude_m != 0.0:
            self.first_reach = np.full(self._hold(stop)[1] + 1, -1, dtype=np.int64)
        self.run_length = self.best = 0

    def _hold(self, stop: int) -> tuple[float, int]:
        """(settling_hold_s, in samples) of the segment [start, stop)."""
        window, kind = segment_window(self.scenario, self.start, stop)
        period_s = self.scenario.command.period_s() if kind == LAST_PERIOD else None
        window_s = (window.stop - window.start) * self.h_s
        hold_s = settling_hold_s((stop - self.start) * self.h_s, period_s, window_s)
        return hold_s, _hold_samples(hold_s, self.h_s)

    def add(self, k_start: int, z: np.ndarray, u: np.ndarray) -> None:
        """Fold in samples k_start .., all inside the segment."""
        chunk_peak = np.max(np.abs(u))  # NaN-propagating, as the whole-run peak
        self.peak_u = chunk_peak if self.peak_u is None else np.maximum(self.peak_u, chunk_peak)
        z_peak = np.max(np.abs(z))
        self.peak_z = z_peak if self.peak_z is None else np.maximum(self.peak_z, z_peak)
        self.z = np.concatenate((self.z, z))[-self.tail :]
        self.u = np.concatenate((self.u, u))[-self.tail :]
        if self.first_reach is not None and self.best < self.first_reach.size - 1:
            self._add_runs(k_start, z)

    def _add_runs(self, k_start: int, z: np.ndarray) -> None:
        """Runs inside |z| <= 0.01 A (NaN outside): each sample's run length and start, and
        where a run first grows longer than any before (its lengths are then consecutive:
        one new first_reach entry per such sample)."""
        inside = np.abs(z) <= REENTRY_BAND * self.amplitude_m
        index = np.arange(z.size)
        last_outside = np.maximum.accumulate(np.where(inside, -1, index))
        carried = last_outside < 0  # inside since before this chunk (or since its start)
        run_length = index - last_outside
        run_length[carried] += self.run_length
        run_start = np.where(carried, k_start - self.run_length, k_start + last_outside + 1)
        longest_before = np.maximum.accumulate(np.concatenate(([self.best], run_length)))[:-1]
        record = run_length > longest_before
        lengths = run_length[record]
        fits = lengths < self.first_reach.size
        self.first_reach[lengths[fits]] = run_start[record][fits]
        self.run_length = int(run_length[-1])
        self.best = max(self.best, int(run_length.max()))

    def finish(self, stop: int) -> dict:
        """The segment's own metrics, cut at ``stop`` (<= its nominal stop)."""
        window, kind = segment_window(self.scenario, self.start, stop)
        count = window.stop - window.start
        z, u = self.z[-count:], self.u[-count:]
        hold_s, hold_samples = self._hold(stop)
        reentry_s = None
        if self.first_reach is not None and hold_samples < self.first_reach.size:
            first = int(self.first_reach[hold_samples])
            reentry_s = None if first < 0 else (first - self.start) * self.h_s
        command = self.scenario.command
        rms_z = math.sqrt(float(np.mean(np.square(z))))
        return {
            'start_sample': self.start,
            'stop_sample': stop,
            'start_s': self.start * self.h_s,
            'stop_s': stop * self.h_s,
            'events': self.names,
            'amplitude_m': self.amplitude_m,
            'period_s': None if command.kind == 'step' else command.period_s(),
            'window': kind,
            'window_s': count * self.h_s,
            'rms_z_over_amplitude': _relative(rms_z, self.amplitude_m),
            'max_abs_z_over_amplitude': _relative(float(np.max(np.abs(z))), self.amplitude_m),
            'rms_u_n': math.sqrt(float(np.mean(np.square(u)))),
            'peak_abs_u_n': float(self.peak_u),
            'peak_abs_z_over_amplitude': _relative(float(self.peak_z), self.amplitude_m),
            'settling_hold_s': hold_s,
            'reentry_1pct_s': reentry_s,
            _WINDOW_PEAK: float(np.max(np.abs(u))),
        }


class SegmentFold:
    """The :class:`SegmentMetrics` of a run from consecutive chunks of its z and u.

    Parameters
    ----------
    scenario : the run's scenario, with its events.
    max_samples : the most samples the run can have; a run that stops earlier (an early stop,
        a recording cut short) ends its segments at its last sample, and events from there on
        never applied.
    """

    def __init__(self, scenario, max_samples: int):
        names: dict[int, list[str]] = {}
        for event in scenario.events:
            names.setdefault(event.sample, []).append(event.name or 'event')
        self._segments = [
            _Segment(scenario, start, stop, tuple(names.get(start, ())) if start else ())
            for start, stop in segment_bounds(scenario, max_samples)
        ]
        self._n = 0

    def add(self, performance_m: np.ndarray, control_n: np.ndarray) -> None:
        """Fold in the next samples of z (m) and u (N), (N,) each, N >= 0."""
        n_new = len(performance_m)
        for segment in self._segments:
            first, last = max(segment.start, self._n), min(segment.stop, self._n + n_new)
            if first < last:
                rows = slice(first - self._n, last - self._n)
                segment.add(first, performance_m[rows], control_n[rows])
        self._n += n_new

    def finish(self) -> tuple[SegmentMetrics, ...]:
        """The metrics of the segments of the samples folded so far (none for no sample)."""
        found = []
        for segment in self._segments:
            if segment.start >= self._n:
                break
            found.append(segment.finish(min(segment.stop, self._n)))
        metrics = []
        for i, values in enumerate(found):
            before = found[i - 1] if i else {}
            metrics.append(
                SegmentMetrics(
                    **{key: value for key, value in values.items() if key != _WINDOW_PEAK},
                    peak_abs_u_before_n=before.get(_WINDOW_PEAK),
                    rms_z_over_amplitude_before=before.get('rms_z_over_amplitude'),
                )
            )
        return tuple(metrics)


def segment_metrics(
    scenario, performance_m: np.ndarray, control_n: np.ndarray
) -> tuple[SegmentMetrics, ...]:
    """The per-segment metrics of a run of ``scenario`` from its whole histories.

    Parameters
    ----------
    scenario : the run's scenario with its events (a recording's, as the file holds it).
    performance_m : (n,) z(k) = r(k) - y(k) (m), Eq. (18), samples 0 .. n - 1 (NaN: a missing
        sample, outside the band).
    control_n : (n,) u(k) (N).

    Returns
    -------
    tuple of SegmentMetrics
        One per segment, in order (one for a run without applied events).
    """
    z, u = np.asarray(performance_m, dtype=np.float64), np.asarray(control_n, dtype=np.float64)
    if z.shape != u.shape or z.ndim != 1:
        raise ValueError(f'performance_m {z.shape} and control_n {u.shape}: equal 1-D allowed')
    fold = SegmentFold(scenario, z.size)
    fold.add(z, u)
    return fold.finish()


__all__ = [
    'LAST_HALF',
    'LAST_PERIOD',
    'REENTRY_BAND',
    'SegmentFold',
    'SegmentMetrics',
    'segment_bounds',
    'segment_metrics',
    'segment_window',
]
