"""The plant's end-of-run summary as data: one log line ``summary: {json}``.

The plant node logs its human-readable summary line, then this one with the same numbers under
the keys below; tools (bench/bench_ros.py) parse this line instead of the wording of the other.
Every mode has the common keys (with the dropped forces by reason and the fault that ended
the run, if any); lockstep adds the force timeouts and stray forces, realtime the
plant's period statistics and its deadline, late-force and missing-force counts.
"""

from __future__ import annotations

import json
from collections.abc import Mapping

PREFIX = 'summary: '

MODE = 'mode'  # 'lockstep' or 'realtime'
SCENARIO = 'scenario'  # the scenario's name
SAMPLES = 'samples'  # samples run
WALL_S = 'wall_s'  # wall time from publishing sample 0 to the last step (s)
FIRST_STEP_S = 'first_step_s'  # wall time from publishing sample 0 to stepping it (s)
STEPS_PER_S = 'steps_per_s'  # samples after the first over the wall time since it
REJECTED_FORCES = 'rejected_forces'  # non-finite forces received
DROPPED_FORCES = 'dropped_forces'  # {reason: count} of every force not used (events.py)
FAULT = 'fault'  # None, or the fault that ended the run early: {fault, exit_code, sample, detail}
# lockstep
FORCE_TIMEOUTS = 'force_timeouts'  # steps taken with the last valid force after a timeout
STRAY_FORCES = 'stray_forces'  # valid forces stamped for another step than the current one
# realtime: the periods between the publications of two samples, and the counts
PERIOD_P50_MS = 'period_p50_ms'
PERIOD_P99_MS = 'period_p99_ms'
PERIOD_MAX_MS = 'period_max_ms'
DEADLINE_MISSES = 'deadline_misses'  # samples published later than deadline + tolerance
LATE_FORCES = 'late_forces'  # forces that arrived after the step they answered
MISSING_FORCES = 'missing_forces'  # steps for which the answering force had not arrived
FAULT_FORCE_STEPS = 'fault_force_steps'  # steps taken with fault_force_n (silent controller)

_COMMON = (
    MODE,
    SCENARIO,
    SAMPLES,
    WALL_S,
    FIRST_STEP_S,
    STEPS_PER_S,
    REJECTED_FORCES,
    DROPPED_FORCES,
    FAULT,
)
KEYS: dict[str, tuple[str, ...]] = {
    'lockstep': (*_COMMON, FORCE_TIMEOUTS, STRAY_FORCES),
    'realtime': (
        *_COMMON,
        PERIOD_P50_MS,
        PERIOD_P99_MS,
        PERIOD_MAX_MS,
        DEADLINE_MISSES,
        LATE_FORCES,
        MISSING_FORCES,
        FAULT_FORCE_STEPS,
    ),
}
"""The keys of a summary, by timing mode."""


def summary_line(values: Mapping[str, object]) -> str:
    """``summary: {json}`` of ``values``, which must have exactly the keys of their mode.

    Raises
    ------
    ValueError
        If a key is missing or not one of :data:`KEYS` for ``values['mode']``.
    """
    mode = values.get(MODE)
    expected = KEYS.get(mode)
    if expected is None:
        raise ValueError(f'summary mode {mode!r} is invalid: allowed {", ".join(KEYS)}')
    if set(values) != set(expected):
        raise ValueError(
            f'summary keys {sorted(values)} are invalid: allowed {", ".join(expected)}'
        )
    return PREFIX + json.dumps({key: values[key] for key in expected})


def parse_summary(log: str) -> dict | None:
    """The last summary in ``log`` (log lines, e.g. ``[INFO] [...] [plant_simulator]:
    summary: {...}``), or None if there is none."""
    marker = PREFIX + '{'
    for line in reversed(log.splitlines()):
        index = line.find(marker)
        if index >= 0:
            return json.loads(line[index + len(PREFIX) :])
    return None


__all__ = ['KEYS', 'PREFIX', 'parse_summary', 'summary_line']
