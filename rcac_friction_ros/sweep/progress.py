"""Progress of a sweep on stderr: points done of the total, failures, elapsed time, ETA."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO


def duration_text(seconds: float) -> str:
    """'42 s', '3 min 05 s', '2 h 07 min'."""
    seconds = max(0.0, seconds)
    if seconds < 60.0:
        return f'{seconds:.0f} s'
    minutes, whole_seconds = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return f'{minutes} min {whole_seconds:02d} s'
    hours, minutes = divmod(minutes, 60)
    return f'{hours} h {minutes:02d} min'


class SweepProgress:
    """Prints ``done/total`` lines to ``stream`` (default: stderr) at most once per
    ``interval_s`` of ``clock`` (s), and the last one always.

    The ETA extrapolates this run's rate (points finished since :meth:`start`) to the points
    left; points finished by an earlier run count as done but not in the rate.
    """

    def __init__(
        self,
        label: str,
        total: int,
        already_done: int,
        stream: TextIO | None = None,
        interval_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ):
        self._label, self._total, self._already = label, total, already_done
        self._stream = stream if stream is not None else sys.stderr
        self._interval_s, self._clock = interval_s, clock
        self._done = self._failed = 0
        self._start_s = self._last_s = clock()

    def start(self) -> None:
        """The points start now (after the set-up): the rate counts from here."""
        self._start_s = self._clock()

    def point_finished(self, failed: bool) -> None:
        self._done += 1
        self._failed += failed
        now_s = self._clock()
        if now_s - self._last_s >= self._interval_s or self._already + self._done == self._total:
            self._last_s = now_s
            self._stream.write(self.line() + '\n')
            self._stream.flush()

    def line(self) -> str:
        elapsed_s = self._clock() - self._start_s
        done = self._already + self._done
        text = f'{self._label}: {done}/{self._total} points'
        if self._failed:
            text += f' ({self._failed} failed)'
        text += f', {duration_text(elapsed_s)} elapsed'
        left = self._total - done
        if left and self._done:
            text += f', ETA {duration_text(elapsed_s / self._done * left)}'
        return text
