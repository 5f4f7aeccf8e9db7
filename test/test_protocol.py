"""The plant's, controller's and command's protocols, driven without ROS (interface/protocol.py):
the timing rules, input validation, silent peers, overload and divergence."""

from __future__ import annotations

import ast
import inspect
import math
from collections import deque
from pathlib import Path

import pytest

from rcac_friction_ros.interface import events, exit_codes
from rcac_friction_ros.interface.protocol import (
    REPORT_POLL_S,
    WAIT,
    ClockFollower,
    ControllerAnswers,
    LockstepPlant,
    Measurement,
    PlantLimits,
    PlantProtocol,
    RealtimePlant,
    Tick,
)

MS = 1_000_000  # the sample period of these tests (ns)


def _lockstep(n=3, timeout_s=2.0, first_s=30.0, **limits) -> LockstepPlant:
    return LockstepPlant(n, MS, timeout_s, first_s, PlantLimits(**limits))


def _realtime(n=10, **settings) -> RealtimePlant:
    limits = PlantLimits(**settings.pop('limits', {}))
    return RealtimePlant(n, MS, 0.0005, limits=limits, **settings)


# ------------------------------------------------------------------ one plant interface


def test_both_plants_have_the_same_methods_and_signatures():
    for name in ('published', 'on_force', 'is_due', 'on_tick'):
        lockstep, realtime = getattr(LockstepPlant, name), getattr(RealtimePlant, name)
        assert inspect.signature(lockstep) == inspect.signature(realtime), name
    for plant in (_lockstep(), _realtime()):
        assert isinstance(plant, PlantProtocol) and not plant.silent
        assert plant.non_finite_handling  # what the node's report of a NaN force says
    with pytest.raises(TypeError):
        PlantProtocol()  # the interface alone is not a plant


def _run_through_the_interface(plant: PlantProtocol, n: int) -> list[float]:
    """Drive ``plant`` as the node does, with no branch on its mode, every 0.5 ms; the
    controller answers y(k) at once with force(k) = k + 1 N. The forces of the steps taken."""
    applied, unanswered, now_s = [], deque(), 0.0

    def step(force_n):  # the node's _advance: step, then publish k + 1 unless at the end
        applied.append(force_n)
        if not plant.finished and plant.k + 1 < n:
            publish(plant.k + 1)

    def publish(k):  # the node's _publish_sample
        unanswered.append(k)
        held = plant.published(k, now_s)
        if held is not None:
            step(held)

    publish(0)
    if isinstance(plant, RealtimePlant):
        plant.start(now_s)  # discovery, not the sample path: the clock starts once
    for tick in range(1, 1000):
        while unanswered:
            k = unanswered.popleft()
            force_n = plant.on_force(k * MS, k + 1.0, now_s)
            if force_n is not None:
                step(force_n)
        if plant.finished:
            break
        now_s = tick * 0.0005
        force_n = plant.on_tick(now_s).force_n
        if force_n is not None:
            step(force_n)
    return applied


@pytest.mark.parametrize('delay', [0, 1])
def test_both_plants_step_with_the_same_forces_through_the_same_calls(delay):
    """A controller that is never late: lockstep and realtime apply force(j - delta) over
    [j, j + 1], force(j) = 0 for j < 0, driven by one loop that does not ask the mode."""
    n = 6
    lockstep = LockstepPlant(n, MS, 2.0, 30.0, PlantLimits(), actuation_delay=delay)
    realtime = _realtime(n=n, actuation_delay=delay)
    expected = [max(j - delay + 1.0, 0.0) for j in range(n)]
    assert _run_through_the_interface(lockstep, n) == expected
    assert _run_through_the_interface(realtime, n) == expected
    assert lockstep.finished and realtime.finished
    assert lockstep.fault is None and realtime.fault is None
    assert (realtime.counts.missing, realtime.counts.late) == (0, 0)


def test_a_tick_says_when_to_tick_again():
    lockstep = _lockstep()
    lockstep.published(0, now_s=0.0)
    assert lockstep.on_tick(now_s=29.0) == Tick(None, pytest.approx(1.0))  # never a step
    assert not lockstep.is_due(1e9)  # a lockstep step comes with its force
    realtime = _realtime(n=1)
    realtime.published(0, 0.0)
    realtime.start(now_s=1.0)
    assert not realtime.is_due(1.0009)
    assert realtime.on_tick(1.0009) == Tick(None, pytest.approx(0.0001))
    assert realtime.is_due(1.001) and realtime.on_tick(1.001) == Tick(0.0, 0.0)
    assert realtime.finished and realtime.on_tick(2.0) == Tick(None, 0.0)


# ------------------------------------------------------------------------- lockstep plant


def test_lockstep_plant_applies_the_force_of_the_sample_it_waits_for():
    plant = _lockstep()
    assert plant.on_force(0, 1.0, 0.0) is None  # nothing published yet
    plant.published(0, now_s=0.0)
    assert plant.on_tick(now_s=29.9).wait_s == pytest.approx(0.1)  # sample 0: 30 s
    assert plant.on_force(1 * MS, 5.0, 0.0) is None and plant.counts.stray == 1  # ahead
    assert plant.on_force(0, math.nan, 0.0) is None and plant.counts.rejected == 1  # still waiting
    assert plant.on_force(0, 2.0, 0.0) == 2.0
    plant.published(1, now_s=30.0)
    assert plant.on_tick(now_s=31.0).wait_s == pytest.approx(1.0)  # later samples: 2 s
    assert plant.on_force(0, 9.0, 0.0) is None and plant.counts.stray == 2  # a duplicate of 0
    assert plant.on_force(1 * MS, 3.0, 0.0) == 3.0
    plant.published(2, now_s=31.0)
    assert plant.on_force(2 * MS, 3.0, 0.0) == 3.0 and plant.finished and plant.fault is None
    assert plant.on_force(2 * MS, 4.0, 0.0) is None  # after the end: ignored
    assert plant.counts.dropped.by_reason == {
        events.OUT_OF_WINDOW: 1,
        events.NON_FINITE: 1,
        events.DUPLICATE: 1,
    }


@pytest.mark.parametrize(
    ('stamp_ns', 'reason'),
    [
        (MS // 2, events.OFF_GRID),
        (-MS, events.OUT_OF_WINDOW),
        (2_000_000_000 * 10**9, events.OUT_OF_WINDOW),  # a far-future stamp: beyond the run
    ],
)
def test_a_force_with_a_bad_stamp_is_dropped_and_counted(stamp_ns, reason):
    for plant in (_lockstep(), _realtime()):
        plant.published(0, 0.0)
        if isinstance(plant, RealtimePlant):
            plant.start(0.0)
        assert plant.on_force(stamp_ns, 1.0, 0.0) is None
        assert plant.counts.dropped.by_reason == {reason: 1} and plant.fault is None


def test_a_silent_controller_stops_the_lockstep_run_with_peer_lost():
    plant = _lockstep(n=10, timeout_s=1.0, first_s=1.0)
    plant.published(0, now_s=0.0)
    for _ in range(5):
        assert plant.on_force(0, math.inf, 0.0) is None
    assert plant.on_tick(now_s=0.5).wait_s == pytest.approx(0.5)
    plant.on_tick(now_s=1.0)  # the timeout: as long again for a report of why
    assert not plant.finished and plant.notices == []
    assert plant.on_tick(now_s=1.5).wait_s == pytest.approx(REPORT_POLL_S)
    plant.on_tick(now_s=2.0)
    assert plant.finished and plant.fault.exit_code == exit_codes.PEER_LOST
    assert plant.fault.fault == events.PEER_SILENT and plant.fault.sample == 0
    assert plant.fault.detail.endswith('within 1 s (and 1 s more for a report of why)')
    assert (plant.counts.rejected, plant.counts.timeouts) == (5, 1)
    assert [notice.fault for notice in plant.notices] == [events.PEER_SILENT]


def test_a_lockstep_plant_stops_at_once_on_a_report_and_goes_on_with_a_late_force():
    """A peer's report (the controller: its command is silent) ends the wait for one at the
    next tick, or stops at the timeout itself when it came first; a force in that wait is
    taken as usual (a slow controller on a loaded machine is not a dead one)."""
    plant = _lockstep(n=10, timeout_s=1.0, first_s=1.0)
    plant.published(0, now_s=0.0)
    plant.on_tick(now_s=1.0)
    assert plant.on_force(0, 1.0, 0.0) == 1.0 and not plant.finished  # late, in the wait
    plant.published(1, now_s=1.5)
    plant.on_tick(now_s=2.5)
    assert not plant.finished
    plant.peer_reported = True
    plant.on_tick(now_s=2.6)
    assert plant.finished and plant.fault.detail == 'no valid force for sample 1 within 1 s'
    assert plant.counts.timeouts == 1
    reported_first = _lockstep(n=10, timeout_s=1.0, first_s=1.0)
    reported_first.peer_reported = True
    reported_first.published(0, now_s=0.0)
    reported_first.on_tick(now_s=1.0)
    assert reported_first.finished and reported_first.fault.sample == 0


def test_a_lockstep_plant_told_to_wait_resumes_when_the_force_comes():
    plant = _lockstep(n=10, timeout_s=1.0, on_silence=WAIT)
    plant.published(0, 0.0)
    assert plant.on_force(0, 1.0, 0.0) == 1.0
    plant.published(1, 1.0)
    plant.on_tick(2.5)
    assert plant.silent_since_s == 2.5 and not plant.finished and plant.fault is None
    plant.on_tick(100.0)  # still waiting, reported once
    assert plant.counts.timeouts == 1
    assert plant.on_force(1 * MS, 2.0, 0.0) == 2.0 and plant.silent_since_s is None
    assert [notice.fault for notice in plant.notices] == [events.PEER_SILENT, events.PEER_RESUMED]


def test_a_force_beyond_max_force_is_not_applied_and_ends_the_run_as_diverged():
    plant = _lockstep(n=10, max_force_n=100.0)
    plant.published(0, 0.0)
    assert plant.on_force(0, 1e300, 0.0) is None
    assert plant.finished and plant.fault.exit_code == exit_codes.DIVERGED
    assert '1e+300' in plant.fault.detail


@pytest.mark.parametrize('position', [2e3, -2e3, math.nan])
def test_a_position_beyond_max_position_ends_the_run_as_diverged(position):
    plant = _lockstep(n=10)
    plant.check_positions([0.0, 1.0])
    assert plant.fault is None
    plant.check_positions([0.0, position])
    assert plant.fault.exit_code == exit_codes.DIVERGED and plant.finished


# ------------------------------------------------------------------------- realtime plant


def test_realtime_plant_steps_on_deadlines_with_the_newest_valid_force():
    plant = _realtime(n=4)
    plant.start(now_s=10.0)
    assert plant.on_tick(10.0009).force_n is None  # sample 1 due at 10.001
    plant.on_force(0, 1.0, 10.0005)
    assert plant.on_tick(10.001).force_n == 1.0 and plant.counts.missing == 0
    plant.published(1, 0.0)
    plant.on_force(3 * MS, 7.0, 10.0011)  # from the future: dropped, it cannot be an answer
    assert plant.counts.dropped.by_reason == {events.OUT_OF_WINDOW: 1}
    plant.on_force(1 * MS, 5.0, 10.0012)
    plant.on_force(0, 2.0, 10.0013)  # late, and older than the one held
    assert plant.counts.late == 1
    assert plant.on_tick(10.0030).force_n == 5.0  # due 10.002, 1 ms late: a miss
    assert plant.counts.deadline_misses == 1
    plant.published(2, 0.0)
    plant.on_force(2 * MS, math.nan, 10.0031)
    assert plant.counts.rejected == 1
    assert plant.on_tick(10.0030).force_n == 5.0 and plant.finished is False
    plant.published(3, 0.0)
    assert plant.on_tick(10.004).force_n == 5.0 and plant.finished  # the last sample
    assert plant.on_tick(11.0).force_n is None and plant.fault is None


def test_realtime_plant_counts_a_missing_force():
    plant = _realtime()
    plant.start(now_s=0.0)
    assert plant.on_tick(0.001).force_n == 0.0  # no force yet: hold 0 N
    assert plant.counts.missing == 1


def _run_realtime(plant: RealtimePlant, answer, steps: int, start_s: float = 0.0) -> None:
    """Step ``steps`` samples on time, answering sample k when ``answer(k)``."""
    for _ in range(steps):
        if plant.finished:
            return
        k = plant.k
        if answer(k):
            plant.on_force(k * MS, 1.0, start_s + k * 1e-3)
        now = plant.due_s()
        if plant.on_tick(now).force_n is not None and not plant.finished:
            plant.published(k + 1, 0.0)


def test_a_silent_realtime_controller_stops_the_run_after_its_timeout():
    plant = _realtime(n=1000, force_timeout_s=0.02)
    plant.start(0.0)
    _run_realtime(plant, lambda k: k < 100, 200)
    assert plant.fault.exit_code == exit_codes.PEER_LOST
    assert 118 <= plant.k <= 119  # 20 ms after the last force (received at 99 ms)


def test_the_plant_s_own_stall_is_not_counted_as_the_controller_s_silence():
    # a composed loop's one thread (or the plant's process) starved 100 ms: on waking the plant
    # catches up on every sample due before the controller can run; that is no silence
    plant = _realtime(n=1000, force_timeout_s=0.02)
    plant.start(0.0)
    _run_realtime(plant, lambda k: True, 10)
    woke_s = plant.due_s() + 0.1
    while plant.is_due(woke_s):
        k = plant.k
        assert plant.on_tick(woke_s).force_n is not None
        plant.published(k + 1, woke_s)
    assert plant.fault is None and plant.counts.missing == 101  # samples 10..110
    # the controller answers the newest sample once the loop runs again: the run goes on
    plant.on_force(plant.k * MS, 1.0, woke_s + 0.0005)
    assert plant.on_tick(plant.due_s()).force_n == 1.0 and plant.fault is None


def test_a_dead_controller_is_still_seen_after_its_timeout_of_running_time():
    plant = _realtime(n=1000, force_timeout_s=0.02)
    plant.start(0.0)
    _run_realtime(plant, lambda k: k < 10, 10)  # the last force received at 9 ms
    stalled_s = plant.due_s() + 0.1  # 100 ms without a tick: not counted
    while not plant.finished and plant.on_tick(stalled_s).force_n is not None:
        plant.published(plant.k + 1, stalled_s)
    assert plant.fault is None
    _run_realtime(plant, lambda k: False, 100, start_s=0.1)  # on time again, no force
    assert plant.fault.exit_code == exit_codes.PEER_LOST
    # 20 ms of running time after the last force: 9 ms + 1 ms before the stall, 19 ms after
    assert 128 <= plant.k <= 130


def test_a_realtime_plant_told_to_wait_applies_the_fault_force_then_resumes():
    plant = _realtime(
        n=1000, force_timeout_s=0.02, limits={'on_silence': WAIT, 'fault_force_n': -3.0}
    )
    plant.start(0.0)
    applied = []
    for _ in range(400):
        k = plant.k
        if k < 100 or k >= 300:
            plant.on_force(k * MS, 1.0, k * 1e-3)
        applied.append(plant.on_tick(plant.due_s()).force_n)
        plant.published(k + 1, 0.0)
    assert plant.fault is None
    assert set(applied[125:300]) == {-3.0} and set(applied[300:]) == {1.0}
    assert plant.counts.fault_force_steps == 300 - 118  # from 20 ms after the last force
    assert [n.fault for n in plant.notices] == [events.FAULT_FORCE, events.PEER_RESUMED]


def test_realtime_overload_beyond_the_budget_ends_the_run():
    plant = _realtime(n=10_000, overload_budget=0.05, budget_window=1000)
    plant.start(0.0)
    _run_realtime(plant, lambda k: k % 100 != 0, 1000)  # 1 % missing: within budget
    assert plant.fault is None
    _run_realtime(plant, lambda k: k % 10 != 0, 1000)  # 10 % missing
    assert plant.fault.exit_code == exit_codes.OVERLOAD and 1999 <= plant.k <= 2000
    assert '100 missing forces in the last 1000 samples' in plant.fault.detail
    # the window the overload closed is what the counts show now (the final /diagnostics)
    assert plant.window_counts()[1:] == (100, 1000)


def test_the_window_counts_are_the_current_window_s_then_the_closed_one_s():
    plant = _realtime(n=10_000, overload_budget=1.0, budget_window=1000)
    plant.start(0.0)
    _run_realtime(plant, lambda k: k % 100 != 0, 500)  # k = 0 has no force before it: 4
    assert plant.window_counts()[1:] == (4, 500)
    _run_realtime(plant, lambda k: True, 500)  # the window closes: none open yet
    assert plant.window_counts()[1:] == (4, 1000)
    _run_realtime(plant, lambda k: True, 10)
    assert plant.window_counts()[1:] == (0, 10)


# ------------------------------------------------------- computation delay (loop, delta)


def test_a_delayed_lockstep_plant_steps_ahead_of_the_controller_by_one_sample():
    # delta = 1: publish y(0), step with force(-1) = 0 at once, publish y(1), wait for force(0)
    plant = LockstepPlant(3, MS, 2.0, 30.0, PlantLimits(), actuation_delay=1)
    assert plant.published(0, now_s=0.0) == 0.0  # the node steps [0, 1] now
    assert plant.published(1, now_s=0.0) is None and plant.awaited_k == 0
    assert plant.on_tick(now_s=29.9).wait_s == pytest.approx(0.1)  # force(0): 30 s, the first
    assert plant.on_force(1 * MS, 5.0, 0.0) is None and plant.counts.stray == 1  # ahead
    assert plant.on_force(0, 2.0, 0.0) == 2.0  # the step over [1, 2]
    plant.published(2, now_s=30.0)
    assert plant.on_tick(now_s=31.0).wait_s == pytest.approx(1.0)  # later forces: 2 s
    assert plant.on_force(0, 9.0, 0.0) is None and plant.counts.stray == 2  # a duplicate
    assert plant.on_force(1 * MS, 3.0, 0.0) == 3.0  # the last step, over [2, 3]
    assert not plant.finished  # force(2), the answer to y(2), still comes: no step uses it
    assert plant.on_tick(now_s=31.5).wait_s == pytest.approx(0.5)  # counted from the last publish
    assert plant.on_force(2 * MS, 4.0, 0.0) is None and plant.finished and plant.fault is None
    assert plant.counts.dropped.by_reason == {events.OUT_OF_WINDOW: 1, events.DUPLICATE: 1}


def test_a_delayed_lockstep_plant_waits_for_the_last_force_with_its_timeout():
    plant = LockstepPlant(2, MS, 2.0, 30.0, PlantLimits(), actuation_delay=1)
    assert plant.published(0, now_s=0.0) == 0.0
    plant.published(1, now_s=0.0)
    assert plant.on_force(0, 1.0, 0.0) == 1.0  # the last step; force(1) is waited for
    assert plant.on_tick(now_s=30.1).wait_s == REPORT_POLL_S  # past 30 s: a report's grace
    plant.on_tick(now_s=60.2)
    assert plant.fault.exit_code == exit_codes.PEER_LOST
    assert 'no valid force for sample 1' in plant.fault.detail


def test_a_delayed_realtime_plant_needs_force_k_by_the_deadline_of_sample_k_plus_2():
    plant = _realtime(n=6, actuation_delay=1)
    plant.published(0, 0.0)
    plant.on_force(0, 1.0, 9.9)  # the answer to y(0): the clock may start
    assert plant.answered_first
    plant.start(now_s=10.0)
    assert plant.on_tick(10.001).force_n == 0.0  # [0, 1]: force(-1) = 0; force(0) kept for [1, 2]
    plant.published(1, 0.0)
    plant.on_force(1 * MS, 2.0, 10.0015)  # before its own step: kept, not applied
    assert plant.on_tick(10.002).force_n == 1.0  # [1, 2]: force(0)
    plant.published(2, 0.0)
    assert plant.on_tick(10.003).force_n == 2.0  # [2, 3]: force(1)
    plant.published(3, 0.0)
    plant.on_force(2 * MS, 3.0, 10.0035)  # after deadline 3, before 4: a period of jitter
    assert plant.on_tick(10.004).force_n == 3.0  # [3, 4]: force(2), in time
    assert (plant.counts.missing, plant.counts.late) == (0, 0)
    plant.published(4, 0.0)
    assert plant.on_tick(10.005).force_n == 3.0  # [4, 5] without force(3): force(2) held
    assert plant.counts.missing == 1 and plant.counts.first_missing_sample == 3
    plant.published(5, 0.0)
    plant.on_force(3 * MS, 4.0, 10.0051)  # after the step that needed it: late
    assert plant.counts.late == 1 and plant.counts.first_late_sample == 3
    plant.on_force(4 * MS, 5.0, 10.0052)
    assert plant.on_tick(10.006).force_n == 5.0 and plant.finished  # [5, 6]: force(4)
    assert (plant.counts.missing, plant.counts.late) == (1, 1)
    assert plant.counts.deadline_misses == 0 and plant.fault is None


def _run_with_latency(delay: int, latency_s: float, steps: int) -> tuple[RealtimePlant, list]:
    """A realtime plant whose controller answers y(k) ``latency_s`` after it is published
    (every sample on time, force(k) = k + 1 N); the forces applied, per step."""
    plant = _realtime(n=steps, actuation_delay=delay)
    plant.start(now_s=0.0)
    in_flight, applied = [(latency_s, 0)], []
    for j in range(steps):
        deadline_s = (j + 1) * 1e-3
        while in_flight and in_flight[0][0] <= deadline_s:
            arrival_s, k = in_flight.pop(0)
            plant.on_force(k * MS, k + 1.0, arrival_s)
        applied.append(plant.on_tick(deadline_s).force_n)
        if not plant.finished:
            plant.published(j + 1, 0.0)
            in_flight.append((deadline_s + latency_s, j + 1))
    return plant, applied


@pytest.mark.parametrize(
    ('delay', 'latency_s', 'missing', 'late'),
    [
        (0, 0.0005, 0, 0),  # within the period: the paper's timing holds
        (0, 0.0015, 20, 19),  # every force misses its step (the last never arrives)
        (1, 0.0015, 0, 0),  # the same controller with the delay: none late or missing
        (1, 0.0025, 19, 18),  # beyond two periods even the delay misses (step 0 needs none)
    ],
)
def test_the_delay_lets_a_force_take_one_period_more(delay, latency_s, missing, late):
    plant, applied = _run_with_latency(delay, latency_s, 20)
    counts = plant.counts
    assert (counts.missing, counts.late) == (missing, late)
    assert counts.first_missing_sample == (-1 if not missing else 0)
    assert counts.first_late_sample == (-1 if not late else 0)
    if not missing:  # the step over [j, j + 1] applied force(j - delta) = j - delta + 1 N
        assert applied == [max(j - delay + 1.0, 0.0) for j in range(20)]


# --------------------------------------------------------------------------- controller


def _answers(protocol: ControllerAnswers, ready=True, now_s=0.0):
    """(k, r(k)) of each measurement answered now; each carries its own stamp."""
    answers = []
    while (answer := protocol.next_answer(now_s, ready)) is not None:
        assert answer.stamp_ns == answer.k * MS
        answers.append((answer.k, answer.reference_m))
    return answers


def _controller(lockstep=True, **settings) -> ControllerAnswers:
    settings.setdefault('updates_at', lambda k: True)
    return ControllerAnswers(lockstep, n_samples=100, period_ns=MS, n_masses=1, **settings)


def test_lockstep_controller_answers_in_order_once_each_reference_is_there():
    protocol = _controller(updates_at=lambda k: k % 2 == 0)
    protocol.add_measurement(0, [0.0])
    protocol.add_measurement(1 * MS, [0.0])
    assert _answers(protocol) == []  # r(0) missing: 0 waits, and 1 behind it
    protocol.add_reference(0, 10.0)
    assert _answers(protocol) == [(0, 10.0), (1, None)]  # 1: not an update
    protocol.add_reference(3 * MS, 13.0)
    protocol.add_reference(2 * MS, 12.0)  # out of order
    protocol.add_measurement(2 * MS, [0.0])
    assert _answers(protocol, ready=False) == []  # subscribers not there: wait
    assert protocol.pending == 1
    assert _answers(protocol) == [(2, 12.0)]
    protocol.add_measurement(3 * MS, [0.0])
    protocol.add_measurement(4 * MS, [0.0])
    protocol.add_reference(4 * MS, 14.0)
    assert _answers(protocol) == [(3, None), (4, 14.0)]
    assert protocol._references == {}  # r(3) dropped: older than an answered sample


@pytest.mark.parametrize(
    ('stamp_ns', 'positions', 'reason'),
    [
        (0, [], events.WRONG_LENGTH),
        (0, [1.0, 2.0, 3.0], events.WRONG_LENGTH),
        (0, [math.nan], events.NON_FINITE),
        (MS // 3, [0.0], events.OFF_GRID),
        (100 * MS, [0.0], events.OUT_OF_WINDOW),  # beyond the run
        (2_000_000_000 * 10**9, [0.0], events.OUT_OF_WINDOW),
    ],
)
def test_a_bad_measurement_is_dropped_and_the_real_one_still_answered(stamp_ns, positions, reason):
    """The stall of the issue: one extra measurement published ahead of the plant."""
    protocol = _controller()
    assert protocol.add_measurement(stamp_ns, positions, 'bad') == reason
    assert protocol.add_measurement(0, [0.5]) is None
    protocol.add_reference(0, 1.0)
    assert _answers(protocol) == [(0, 1.0)]
    assert protocol.dropped.by_reason == {reason: 1}


def test_the_controller_returns_the_measurement_to_answer_as_one_value():
    """What the node publishes comes back from the protocol: sample, stamp, the positions
    kept at arrival and r(k); whether the subscribers are there is an argument, not a call
    back into the node."""
    protocol = _controller()
    assert protocol.add_measurement(0, (0.25,), now_s=0.0) is None
    assert protocol.add_measurement(0, (9.0,), now_s=0.0) == events.DUPLICATE
    protocol.add_reference(0, 1.5)
    assert protocol.next_answer(0.0, publish_ready=False) is None and protocol.pending == 1
    assert protocol.next_answer(0.0, publish_ready=True) == Measurement(0, 0, (0.25,), 1.5)
    protocol.add_measurement(1 * MS, (0.5,), now_s=0.001)
    protocol.add_reference(1 * MS, 2.5)
    answer = protocol.next_answer(0.001, publish_ready=True)
    assert (answer.k, answer.stamp_ns, answer.positions_m, answer.reference_m) == (
        1,
        MS,
        (0.5,),
        2.5,
    )
    assert protocol.next_answer(0.001, publish_ready=True) is None


def test_lockstep_measurements_must_come_in_turn_and_references_once():
    protocol = _controller()
    assert protocol.add_measurement(5 * MS, [0.0]) is None  # the first: any sample
    assert protocol.add_measurement(5 * MS, [0.0]) == events.DUPLICATE
    assert protocol.add_measurement(9 * MS, [0.0]) == events.OUT_OF_WINDOW
    assert protocol.add_reference(5 * MS, 1.0) is None
    assert protocol.add_reference(5 * MS, 2.0) == events.DUPLICATE  # the first one is kept
    assert protocol.add_reference(6 * MS, math.inf) == events.NON_FINITE
    assert _answers(protocol) == [(5, 1.0)]
    assert protocol.add_reference(5 * MS, 3.0) == events.DUPLICATE  # already answered


def test_a_realtime_controller_answers_nothing_before_the_command_and_then_the_newest():
    protocol = _controller(lockstep=False, reference_timeout_s=0.05)
    for k in range(3):  # the plant's clock runs (a controller restarted mid-run)
        protocol.add_measurement(k * MS, [0.0], now_s=0.001 * k)
        assert _answers(protocol, now_s=0.001 * k) == []
    assert protocol.pending == 1  # the newest only
    protocol.add_reference(2 * MS, 7.0, now_s=0.003)
    assert _answers(protocol, now_s=0.003) == [(2, 7.0)]


def test_realtime_controller_answers_with_r_k_by_stamp_or_the_newest_before_it():
    protocol = _controller(lockstep=False, reference_timeout_s=0.05)
    protocol.add_measurement(0, [0.0], now_s=0.0)
    assert _answers(protocol, now_s=0.0) == []  # no command yet: y0 waits
    protocol.add_reference(5 * MS, 1.0, now_s=0.01)  # the command is ahead
    assert _answers(protocol, now_s=0.01) == [(0, None)]  # no r(j), j <= 0: hold
    protocol.add_reference(2 * MS, 2.0, now_s=0.02)
    protocol.add_measurement(1 * MS, [0.0], now_s=0.03)
    assert _answers(protocol, now_s=0.03) == [(1, None)]  # no r(j), j <= 1: hold
    assert protocol.add_measurement(1 * MS, [0.0], now_s=0.03) == events.DUPLICATE
    protocol.add_measurement(2 * MS, [0.0], now_s=0.1)
    # r(2) is 80 ms old, but the command is ahead (r(5) is there): fresh
    assert _answers(protocol, now_s=0.1) == [(2, 2.0)]
    protocol.add_measurement(4 * MS, [0.0], now_s=0.1)
    assert _answers(protocol, now_s=0.1) == [(4, 2.0)]  # r(4) never came: r(2) held
    protocol.add_measurement(6 * MS, [0.0], now_s=0.1)
    assert _answers(protocol, now_s=0.1) == []  # not ahead, the newest is 90 ms old: withheld
    protocol.on_tick(0.1)
    assert [n.fault for n in protocol.notices] == [events.PEER_SILENT]
    protocol.add_reference(7 * MS, 3.0, now_s=0.11)
    assert protocol.notices[-1].fault == events.PEER_RESUMED
    protocol.add_measurement(7 * MS, [0.0], now_s=0.11)
    assert _answers(protocol, now_s=0.11) == [(7, 3.0)]
    assert protocol.add_reference(3 * MS, 9.0, now_s=0.12) == events.DUPLICATE  # before r(7)
    assert protocol.add_reference(7 * MS, 9.0, now_s=0.12) == events.DUPLICATE
    # a command behind the plant (on the wall clock, a little late): r(8) after y(8) was
    # answered is the newest held one
    protocol.add_measurement(8 * MS, [0.0], now_s=0.12)
    assert _answers(protocol, now_s=0.12) == [(8, 3.0)]
    assert protocol.add_reference(8 * MS, 4.0, now_s=0.121) is None
    protocol.add_measurement(9 * MS, [0.0], now_s=0.122)
    assert _answers(protocol, now_s=0.122) == [(9, 4.0)]
    protocol.add_reference(99 * MS, 9.0, now_s=0.2)  # the command's last: held to the end
    protocol.add_measurement(10 * MS, [0.0], now_s=10.0)
    assert _answers(protocol, now_s=10.0) == [(10, 4.0)]


def test_a_lockstep_controller_reports_a_silent_command_once():
    protocol = _controller(reference_timeout_s=1.0, measurement_timeout_s=5.0)
    protocol.add_measurement(0, [0.0], now_s=0.0)
    assert _answers(protocol, now_s=0.0) == []
    protocol.on_tick(0.9)
    assert protocol.notices == []
    protocol.on_tick(1.1)
    protocol.on_tick(2.0)
    assert [n.fault for n in protocol.notices] == [events.PEER_SILENT]
    assert 'the command is silent' in protocol.notices[0].detail
    protocol.on_tick(6.0)  # and then the plant: no measurement for 5 s
    assert 'the plant is silent' in protocol.notices[-1].detail


# ------------------------------------------------------------------------------ command


def test_the_command_follows_the_clock_in_turn_and_joins_a_run_under_way():
    clock = ClockFollower(n_samples=100, period_ns=MS, lead=3)
    assert list(clock.to_publish()) == [0, 1, 2]
    clock.published(2)
    assert clock.on_clock(0) is None and list(clock.to_publish()) == [3]
    clock.published(3)
    assert clock.on_clock(5 * MS) == events.OUT_OF_WINDOW  # a jump: not the next sample
    assert clock.on_clock(MS + 1) == events.OFF_GRID
    assert clock.on_clock(10**20) == events.OUT_OF_WINDOW
    assert clock.on_clock(1 * MS) is None and list(clock.to_publish()) == [4]
    clock.published(4)
    assert clock.on_clock(1 * MS) is None  # repeated: the resume handshake
    assert list(clock.to_publish()) == [1, 2, 3, 4]
    joined = ClockFollower(n_samples=100, period_ns=MS, lead=3)
    joined.published(2)
    assert joined.on_clock(50 * MS) is None and list(joined.to_publish()) == [50, 51, 52, 53]
    end = ClockFollower(n_samples=100, period_ns=MS, lead=3)
    end.on_clock(98 * MS)
    assert list(end.to_publish()) == [98, 99]  # never beyond the run


def test_a_subscriber_that_joins_a_standing_clock_gets_the_references_again():
    clock = ClockFollower(n_samples=100, period_ns=MS, lead=3)
    assert clock.resend() == 0 and list(clock.to_publish()) == [0, 1, 2]  # before any clock
    clock.published(2)
    assert clock.resend() == 0 and list(clock.to_publish()) == [0, 1, 2]
    clock.published(2)
    for k in range(4):
        assert clock.on_clock(k * MS) is None
    clock.published(6)
    assert list(clock.to_publish()) == []
    assert clock.resend() == 3 and list(clock.to_publish()) == [3, 4, 5, 6]
    clock.published(6)
    assert clock.on_clock(4 * MS) is None and list(clock.to_publish()) == [7]  # then on as before


# ------------------------------------------------------------- the node's sample path

SAMPLE_PATH = {
    'plant_node.py': ('_publish_sample', '_advance', '_on_force', '_report_drop', '_sample_tick'),
    'controller_node.py': ('_on_measurement', '_answer', '_update', '_publish'),
}
MODE_NAMES = {'_mode', 'realtime', '_lockstep', 'LOCKSTEP', 'REALTIME', '_clock_pub'}


@pytest.mark.parametrize('module', sorted(SAMPLE_PATH))
def test_the_nodes_sample_path_does_not_ask_the_mode(module):
    """The mode is chosen once, when a node builds its protocol: no function a sample goes
    through names it (read from the source, without ROS)."""
    path = Path(__file__).resolve().parents[1] / 'rcac_friction_ros' / 'nodes' / module
    functions = {
        node.name: node
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8')))
        if isinstance(node, ast.FunctionDef)
    }
    for name in SAMPLE_PATH[module]:
        named = {
            getattr(node, 'attr', getattr(node, 'id', None)) for node in ast.walk(functions[name])
        }
        assert not named & MODE_NAMES, (module, name, named & MODE_NAMES)
