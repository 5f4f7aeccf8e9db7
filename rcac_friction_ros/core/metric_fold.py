"""What :func:`~.analysis.analyse` needs of a run, folded in chunk by chunk.

analyse() reads a run through a :class:`MetricInputs`:

- the last samples of the run (times, r, positions, u, z), as many as the steady-metric window
  of :func:`metric_window` can span, with the index of their first sample;
- per settling band (:data:`SETTLING_BANDS`), where |z| last left the band (:class:`BandExit`);
- peak |u| and peak |u| after t = 1 s, and the sum of u^2 over the run (its RMS u);
- the controller records of the last command period, the first record's time and the count;
- for a run with events that applied, the metrics of each segment between them
  (:class:`~.segments.SegmentFold`).

A :class:`MetricFold` builds it from consecutive chunks of the histories. Every reduction is
exact under any split (a maximum, the last sample outside a band, a tail of samples) or made
in one fixed order whatever the split (the sum of u^2, added sample after sample), so the
inputs, and the metrics, are the same to the bit however the run is cut: a full
:class:`~.engine.SimulationResult` is folded as one chunk, and a metrics-only run
(:func:`~.engine.simulate_metrics`) folds each chunk as it is computed, holding
O(chunk + window) samples instead of O(run).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Scenario
from .events import event_samples, scenario_at
from .segments import SegmentFold, SegmentMetrics
from .windows import held_long_enough, whole_periods_window

STEP_WINDOW_FRACTION = 0.1
"""Fraction of the run, at its end, over which a step command's steady metrics are taken."""

SETTLING_BANDS = {'t_5pct_s': 0.05, 't_1pct_s': 0.01}
"""Settling metrics: key -> band as a fraction of the command amplitude."""

AFTER_START_S = 1.0
"""``peak_abs_u_after_1s_n`` takes |u| at t >= this (s)."""

_RECORD_MARGIN_S = 1e-12
"""The last-period theta row is the first at t >= t_end - T - this (s), see analysis."""


def metric_window_label(scenario: Scenario) -> str:
    """What :func:`metric_window` is for this scenario's command, for a message."""
    if scenario.command.kind == 'step':
        return f'the last {100.0 * STEP_WINDOW_FRACTION:g} % of the run'
    return 'the last command period'


def metric_window(n_samples: int, scenario: Scenario) -> tuple[slice | None, float | None]:
    """(window of the steady metrics in sample indices, command period T or None for a step).

    The last whole command period; for a step command the last ``STEP_WINDOW_FRACTION`` of the
    run; None for an empty run or one shorter than a period.
    """
    command = scenario.command
    if command.kind == 'step':
        count = max(1, int(round(STEP_WINDOW_FRACTION * n_samples)))
        return (slice(n_samples - count, n_samples) if n_samples else None), None
    period_s = command.period_s()
    return whole_periods_window(n_samples, scenario.plant.sample_period_s, period_s), period_s


class BandExit:
    """Where a signal last left the band |e| <= ``band``, over consecutive chunks of samples.

    The fold behind :func:`~.analysis.settling_time_s`: it keeps the time of the sample that
    follows the last one outside the band (NaN counts as outside), whether the latest sample
    was outside, and the last two sample times.
    """

    def __init__(self, band: float):
        self.band = band
        self._settled_s: float | None = None  # None before any sample
        self._ends_outside = False
        self._last_times_s: tuple[float, ...] = ()

    def add(self, times_s: np.ndarray, error: np.ndarray) -> None:
        """Fold in the next chunk: (N,) times (s) and errors, N >= 0."""
        if len(times_s) == 0:
            return
        if self._settled_s is None or self._ends_outside:
            self._settled_s = float(times_s[0])  # inside from here, unless found outside below
            self._ends_outside = False
        outside = np.flatnonzero(~(np.abs(np.asarray(error)) <= self.band))
        if outside.size and outside[-1] == len(times_s) - 1:
            self._ends_outside = True
        elif outside.size:
            self._settled_s = float(times_s[outside[-1] + 1])
        self._last_times_s = (*self._last_times_s, *map(float, times_s[-2:]))[-2:]

    def settling_time_s(self, min_hold_s: float = 0.0) -> float | None:
        """The settling time of the samples so far (see :func:`~.analysis.settling_time_s`)."""
        if self._settled_s is None or self._ends_outside:
            return None
        last_s = self._last_times_s[-1]
        step_s = last_s - self._last_times_s[0] if len(self._last_times_s) > 1 else 0.0
        held_s = last_s - self._settled_s + step_s  # the last sample holds for one step
        return self._settled_s if held_long_enough(held_s, min_hold_s) else None


@dataclass(frozen=True)
class MetricInputs:
    """What :func:`~.analysis.analyse` reads of a run (see the module docstring).

    Attributes
    ----------
    n_samples : samples in the run.
    first_sample : index of the first kept sample: row i of the arrays below is sample
        ``first_sample + i``; the arrays hold the samples ``first_sample .. n_samples - 1``.
    times_s, command_m, control_n, performance_m : (n_kept,) t (s), r (m), u (N), z (m).
    positions_m : (n_kept, n_masses) positions (m).
    band_exits : settling key of :data:`SETTLING_BANDS` -> its :class:`BandExit` over the
        whole z history (bands as fractions of the command amplitude).
    peak_abs_u_n, peak_abs_u_after_1s_n : max |u| over the run and over t >= 1 s (N); None
        when there is no such sample (NaN if u was NaN).
    sum_squares_u_n2 : sum of u(k)^2 over the run (N^2), added in sample order (0.0 for no
        sample; NaN if u was NaN): RMS u over the run is sqrt(sum_squares_u_n2 / n_samples).
    record_count : controller records in the run; ``record_first_time_s`` the first's time
        (None without records).
    record_times_s, record : (n_kept_records,) and (n_kept_records, n_labels): the records at
        t >= t_end - T - 1e-12 (T the command period; the last record only for a step).
    segments : the metrics of each segment between the events that applied
        (:mod:`.segments`); empty for a run without any.
    """

    n_samples: int
    first_sample: int
    times_s: np.ndarray
    command_m: np.ndarray
    positions_m: np.ndarray
    control_n: np.ndarray
    performance_m: np.ndarray
    band_exits: dict[str, BandExit]
    peak_abs_u_n: float | None
    peak_abs_u_after_1s_n: float | None
    sum_squares_u_n2: float
    record_count: int
    record_first_time_s: float | None
    record_times_s: np.ndarray
    record: np.ndarray
    segments: tuple[SegmentMetrics, ...] = ()

    def local(self, window: slice) -> slice:
        """``window`` (sample indices of the run) as rows of the kept arrays."""
        if window.start < self.first_sample:
            raise ValueError(f'{window} starts before the first kept sample {self.first_sample}')
        return slice(window.start - self.first_sample, window.stop - self.first_sample)


def _last_rows(kept: np.ndarray, new: np.ndarray, count: int) -> np.ndarray:
    """The last ``count`` rows of ``kept`` followed by ``new``, as a new array."""
    new = new[max(0, len(new) - count) :]
    from_kept = count - len(new)
    return np.concatenate((kept[max(0, len(kept) - from_kept) :], new))


class MetricFold:
    """Builds the :class:`MetricInputs` of a run from consecutive chunks of its histories.

    Parameters
    ----------
    scenario : the run's scenario (command, amplitude, sample period, masses).
    max_samples : the most samples the run can have; the tail kept is the longest metric
        window a run of at most that length can need (at least 2 samples: the settling hold
        reads the last sample period).
    """

    def __init__(self, scenario: Scenario, max_samples: int):
        # the steady window is that of the command in effect at the run's end, which may be
        # any of the worlds its events make (an early stop): the longest window and period
        tails, periods = [2], []
        for start in (0, *event_samples(scenario.events, max_samples)):
            window, period_s = metric_window(max_samples, scenario_at(scenario, start))
            tails.append(0 if window is None else window.stop - window.start)
            periods += [] if period_s is None else [period_s]
        self._tail = max(tails)
        self._period_s = max(periods) if periods else None
        amplitude_m = scenario.command.amplitude_m  # settling: to the band of the start's A
        self._exits = {key: BandExit(f * amplitude_m) for key, f in SETTLING_BANDS.items()}
        n_masses = scenario.plant.n_masses
        self._n = 0
        self._times, self._command = np.zeros(0), np.zeros(0)
        self._positions = np.zeros((0, n_masses))
        self._control, self._performance = np.zeros(0), np.zeros(0)
        self._peak_u = self._peak_u_after_start = None
        self._sum_squares_u = 0.0
        self._record_count, self._record_first_s = 0, None
        self._record_times, self._record = np.zeros(0), None
        applied = event_samples(scenario.events, max_samples)
        self._segments = SegmentFold(scenario, max_samples) if applied else None

    @property
    def tail_samples(self) -> int:
        """How many of the last samples are kept."""
        return self._tail

    def add_samples(
        self,
        times_s: np.ndarray,
        command_m: np.ndarray,
        positions_m: np.ndarray,
        control_n: np.ndarray,
        performance_m: np.ndarray,
    ) -> None:
        """Fold in the next samples: (N,) t, r, u, z and (N, n_masses) positions; the arrays
        may be reused by the caller afterwards (what is kept is copied)."""
        if len(times_s) == 0:
            return
        for band_exit in self._exits.values():
            band_exit.add(times_s, performance_m)
        abs_u = np.abs(control_n)
        self._peak_u = _peak(self._peak_u, abs_u)
        self._peak_u_after_start = _peak(self._peak_u_after_start, abs_u[times_s >= AFTER_START_S])
        self._sum_squares_u = _sum_in_order(self._sum_squares_u, np.square(control_n))
        if self._segments is not None:
            self._segments.add(performance_m, control_n)
        self._times = _last_rows(self._times, times_s, self._tail)
        self._command = _last_rows(self._command, command_m, self._tail)
        self._positions = _last_rows(self._positions, positions_m, self._tail)
        self._control = _last_rows(self._control, control_n, self._tail)
        self._performance = _last_rows(self._performance, performance_m, self._tail)
        self._n += len(times_s)

    def add_records(self, times_s: np.ndarray, record: np.ndarray) -> None:
        """Fold in the next controller records: (M,) times (s), (M, n_labels) rows."""
        if len(times_s) == 0:
            return
        if self._record is None:
            self._record_first_s = float(times_s[0])
            self._record = np.zeros((0, record.shape[1]))
        self._record_count += len(times_s)
        times = np.concatenate((self._record_times, times_s))
        rows = np.concatenate((self._record, record))
        if self._period_s is None:
            first = len(times) - 1
        else:  # rows before the last period's first row now are before it at the end too
            first = int(np.searchsorted(times, times[-1] - self._period_s - _RECORD_MARGIN_S))
        self._record_times, self._record = times[first:], rows[first:]

    def finish(self) -> MetricInputs:
        """The inputs of the samples and records folded so far."""
        width = 0 if self._record is None else self._record.shape[1]
        return MetricInputs(
            n_samples=self._n,
            first_sample=self._n - len(self._times),
            times_s=self._times,
            command_m=self._command,
            positions_m=self._positions,
            control_n=self._control,
            performance_m=self._performance,
            band_exits=self._exits,
            peak_abs_u_n=_float_or_none(self._peak_u),
            peak_abs_u_after_1s_n=_float_or_none(self._peak_u_after_start),
            sum_squares_u_n2=self._sum_squares_u,
            record_count=self._record_count,
            record_first_time_s=self._record_first_s,
            record_times_s=self._record_times,
            record=self._record if self._record is not None else np.zeros((0, width)),
            segments=() if self._segments is None else _applied(self._segments.finish()),
        )


def _applied(segments: tuple[SegmentMetrics, ...]) -> tuple[SegmentMetrics, ...]:
    """``segments``, or none when an early stop left a single one (no event applied)."""
    return segments if len(segments) > 1 else ()


def _peak(peak, values: np.ndarray):
    """max(peak, max(values)), NaN-propagating like np.max; None while nothing was seen."""
    if values.size == 0:
        return peak
    chunk_peak = np.max(values)
    return chunk_peak if peak is None else np.maximum(peak, chunk_peak)


def _sum_in_order(total: float, values: np.ndarray) -> float:
    """total + values[0] + values[1] + ..., one addition at a time, in order.

    The same bits however the run is cut into chunks (np.sum adds pairwise in blocks that
    depend on the array's length, so a chunked sum would differ from a whole one), and the
    same additions as a running sum kept sample by sample (``misuse.MisuseMonitor``).
    np.add.accumulate is that loop, out[i] = out[i - 1] + in[i].
    """
    if values.size == 0:
        return total
    return float(np.add.accumulate(np.concatenate(([total], values)))[-1])


def _float_or_none(value) -> float | None:
    return None if value is None else float(value)


__all__ = [
    'SETTLING_BANDS',
    'STEP_WINDOW_FRACTION',
    'BandExit',
    'MetricFold',
    'MetricInputs',
    'metric_window',
    'metric_window_label',
    'whole_periods_window',
]
