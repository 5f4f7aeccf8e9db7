"""The plant's machine-readable summary line (interface/summary.py)."""

from __future__ import annotations

import pytest

from rcac_friction_ros.interface import summary

LOCKSTEP = {
    summary.MODE: 'lockstep',
    summary.SCENARIO: 'example_5_1',
    summary.SAMPLES: 1000,
    summary.WALL_S: 0.5123456789,
    summary.FIRST_STEP_S: 0.0123,
    summary.STEPS_PER_S: 2012.3456,
    summary.REJECTED_FORCES: 0,
    summary.DROPPED_FORCES: {'duplicate': 2},
    summary.FAULT: None,
    summary.FORCE_TIMEOUTS: 1,
    summary.STRAY_FORCES: 2,
}


def test_a_summary_line_reads_back_from_a_log_exactly():
    log = (
        '[INFO] [1.5] [plant_simulator]: lockstep run of example_5_1 done: 1000 samples ...\n'
        f'[INFO] [1.6] [plant_simulator]: {summary.summary_line(LOCKSTEP)}\n'
        '[INFO] [1.7] [rcac_controller]: shutting down\n'
    )
    assert summary.parse_summary(log) == LOCKSTEP
    assert summary.parse_summary('no summary here\n') is None


@pytest.mark.parametrize(
    ('values', 'match'),
    [
        ({**LOCKSTEP, summary.MODE: 'fast'}, "summary mode 'fast' is invalid"),
        ({**LOCKSTEP, summary.DEADLINE_MISSES: 0}, 'summary keys .* are invalid'),
        ({k: v for k, v in LOCKSTEP.items() if k != summary.SAMPLES}, 'are invalid'),
    ],
)
def test_a_summary_has_exactly_the_keys_of_its_mode(values, match):
    with pytest.raises(ValueError, match=match):
        summary.summary_line(values)
