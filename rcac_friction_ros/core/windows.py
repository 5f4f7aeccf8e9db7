"""The windows and hold durations the steady and settling metrics share.

:mod:`.metric_fold` and :mod:`.analysis` (the metrics of a whole run) and :mod:`.segments`
(the metrics of each segment between events) take their windows and their "settled means:
inside for at least" duration from here, so that a run and a segment are measured alike.
"""

from __future__ import annotations

HOLD_TOLERANCE = 1e-12
"""A hold of ``held_s`` counts for ``min_hold_s`` when ``held_s >= min_hold_s (1 - this)``:
sample times k h differ from their sums by rounding."""


def whole_periods_window(
    n_samples: int, sample_period_s: float, period_s: float, n_periods: int | None = 1
) -> slice | None:
    """Slice of the last ``n_periods`` whole command periods of a run (None: all that fit).

    Parameters
    ----------
    n_samples : length of the run (samples).
    sample_period_s : h (s).
    period_s : command period T (s), e.g. ``CommandConfig.period_s()``.
    n_periods : periods in the window, or None for as many as fit.

    Returns
    -------
    slice or None
        ``slice(n_samples - n_periods * round(T / h), n_samples)``; None when the run is
        shorter than the window (or than one period).
    """
    period_samples = int(round(period_s / sample_period_s))
    fitting = n_samples // period_samples if period_samples > 0 else 0
    count = fitting if n_periods is None else n_periods
    if period_samples < 1 or fitting < 1 or count > fitting:
        return None
    return slice(n_samples - count * period_samples, n_samples)


def settling_hold_s(duration_s: float, period_s: float | None, window_s: float | None) -> float:
    """How long |z| must stay in a band to count as settled (s).

    One command period T when the record lasts at least T: a T-periodic error that leaves the
    band at all does so in every window of length T, so a hold of T rejects an oscillation that
    merely passes near zero. Half the record when it is shorter than T. For a step command
    (``period_s`` None) the steady window ``window_s`` (0 without one).

    Parameters
    ----------
    duration_s : length of the record (s): the run, or a segment between events.
    period_s : the command period T (s), None for a step.
    window_s : the steady window of the record (s), used for a step.
    """
    if period_s is None:
        return window_s or 0.0
    return period_s if duration_s >= period_s else 0.5 * duration_s


def held_long_enough(held_s: float, min_hold_s: float) -> bool:
    """Whether inside the band for ``held_s`` counts as inside for ``min_hold_s`` (s)."""
    return held_s >= min_hold_s * (1.0 - HOLD_TOLERANCE)


__all__ = ['HOLD_TOLERANCE', 'held_long_enough', 'settling_hold_s', 'whole_periods_window']
