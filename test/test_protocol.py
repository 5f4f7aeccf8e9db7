"""The plant's and the controller's protocols, driven without ROS (interface/protocol.py)."""

from __future__ import annotations

import math

import pytest

from rcac_friction_ros.interface.protocol import (
    ControllerAnswers,
    LockstepPlant,
    RealtimePlant,
)

# ------------------------------------------------------------------------- lockstep plant


def test_lockstep_plant_applies_the_force_of_the_sample_it_waits_for():
    plant = LockstepPlant(n_samples=3, force_timeout_s=2.0, first_force_timeout_s=30.0)
    assert plant.on_force(0, 1.0) is None  # nothing published yet
    plant.publish(0, now_s=0.0)
    assert plant.on_tick(now_s=29.9) == (None, pytest.approx(0.1))  # sample 0: 30 s
    assert plant.on_force(1, 5.0) is None and plant.counts.stray == 1  # a stray
    assert plant.on_force(0, math.nan) is None and plant.counts.rejected == 1  # still waiting
    assert plant.on_force(0, 2.0) == 2.0
    plant.publish(1, now_s=30.0)
    assert plant.on_tick(now_s=31.0) == (None, pytest.approx(1.0))  # later samples: 2 s
    assert plant.on_force(0, 9.0) is None and plant.counts.stray == 2  # a duplicate of 0
    assert plant.on_tick(now_s=32.0) == (2.0, 0.0)  # timeout: the last valid force
    assert plant.counts.timeouts == 1 and not plant.finished
    plant.publish(2, now_s=32.0)
    assert plant.on_force(2, 3.0) == 3.0 and plant.finished
    assert plant.on_force(2, 4.0) is None  # after the end: ignored
    assert plant.on_tick(now_s=99.0) == (None, 0.0)


def test_lockstep_plant_waits_past_rejected_forces_until_its_timeout():
    plant = LockstepPlant(n_samples=10, force_timeout_s=1.0, first_force_timeout_s=1.0)
    plant.publish(0, now_s=0.0)
    for _ in range(5):
        assert plant.on_force(0, math.inf) is None
    assert plant.on_tick(now_s=0.5)[0] is None
    assert plant.on_tick(now_s=1.0) == (0.0, 0.0)  # no valid force ever: 0 N
    assert (plant.counts.rejected, plant.counts.timeouts) == (5, 1)


# ------------------------------------------------------------------------- realtime plant


def test_realtime_plant_steps_on_deadlines_with_the_newest_valid_force():
    plant = RealtimePlant(n_samples=4, sample_period_s=0.001, deadline_tolerance_s=0.0005)
    plant.start(now_s=10.0)
    assert plant.step_due(10.0009) is None  # sample 1 due at 10.001
    plant.on_force(0, 1.0)
    assert plant.step_due(10.001) == 1.0 and plant.counts.missing == 0
    plant.published(1)
    plant.on_force(3, 7.0)  # a force from the future is still the newest
    plant.on_force(0, 2.0)  # late: for a sample already stepped past
    assert plant.counts.late == 1
    assert plant.step_due(10.0030) == 7.0  # due 10.002, 1 ms late: a miss
    assert plant.counts.deadline_misses == 1
    plant.published(2)
    plant.on_force(2, math.nan)
    assert plant.counts.rejected == 1
    assert plant.step_due(10.0030) == 7.0 and plant.finished is False
    plant.published(3)
    assert plant.step_due(10.004) == 7.0 and plant.finished  # the last sample
    assert plant.step_due(11.0) is None


def test_realtime_plant_counts_a_missing_force():
    plant = RealtimePlant(n_samples=10, sample_period_s=0.001, deadline_tolerance_s=0.0005)
    plant.start(now_s=0.0)
    assert plant.step_due(0.001) == 0.0  # no force yet: hold 0 N
    assert plant.counts.missing == 1


# --------------------------------------------------------------------------- controller


def _answers(protocol: ControllerAnswers, ready=True):
    answers = []
    while (answer := protocol.next_answer(lambda: ready)) is not None:
        answers.append((answer.k, answer.measurement, answer.reference_m))
    return answers


def test_lockstep_controller_answers_in_order_once_each_reference_is_there():
    protocol = ControllerAnswers(lockstep=True, updates_at=lambda k: k % 2 == 0)
    protocol.add_measurement(0, 'y0')
    protocol.add_measurement(1, 'y1')
    assert _answers(protocol) == []  # r(0) missing: 0 waits, and 1 behind it
    protocol.add_reference(0, 10.0)
    assert _answers(protocol) == [(0, 'y0', 10.0), (1, 'y1', None)]  # 1: not an update
    protocol.add_reference(3, 13.0)
    protocol.add_reference(2, 12.0)  # out of order
    protocol.add_measurement(2, 'y2')
    assert _answers(protocol, ready=False) == []  # subscribers not there: wait
    assert protocol.pending == 1
    assert _answers(protocol) == [(2, 'y2', 12.0)]
    protocol.add_measurement(4, 'y4')
    protocol.add_reference(4, 14.0)
    assert _answers(protocol) == [(4, 'y4', 14.0)]
    assert protocol._references == {}  # r(3) dropped: older than an answered sample


def test_realtime_controller_answers_at_once_with_the_latest_reference():
    protocol = ControllerAnswers(lockstep=False, updates_at=lambda k: True)
    protocol.add_measurement(0, 'y0')
    assert _answers(protocol) == [(0, 'y0', None)]  # no reference yet: hold
    protocol.add_reference(5, 1.0)
    protocol.add_reference(2, 2.0)  # the latest received wins, whatever its stamp
    protocol.add_measurement(1, 'y1')
    assert _answers(protocol) == [(1, 'y1', 2.0)]
