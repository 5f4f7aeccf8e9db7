"""Per-segment metrics of a run whose world changes mid-run (core/segments.py), their table,
JSON and figure marks.

Synthetic histories give every expected value in closed form (segment boundaries, RMS of
whole-period sinusoids, re-entry times built into z); one offline run with a friction x3 event
checks the pipeline against a direct scan of its z, and both CLIs print and write it.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from rcac_friction_ros.cli.analyze import main as analyze_main
from rcac_friction_ros.cli.report import format_table
from rcac_friction_ros.cli.sim import main as sim_main
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.commands import CommandConfig
from rcac_friction_ros.core.config import Scenario
from rcac_friction_ros.core.controllers.rcac.config import RcacConfig
from rcac_friction_ros.core.engine import SimulationResult, simulate, simulate_metrics
from rcac_friction_ros.core.events import ScenarioEvent
from rcac_friction_ros.core.friction import friction_config
from rcac_friction_ros.core.plant import PlantConfig
from rcac_friction_ros.core.segments import (
    LAST_HALF,
    LAST_PERIOD,
    SegmentFold,
    segment_bounds,
    segment_metrics,
)
from rcac_friction_ros.scenarios import dump_scenario, load_scenario, resolve_scenario

pytestmark = pytest.mark.numerical

H_S = 1.0e-3
PERIOD_S = 1.0  # the synthetic command, r = A sin(2 pi t): 1000 samples a period
OMEGA_RAD_S = 2.0 * math.pi / PERIOD_S
# Rounding only: sum_k sin^2(2 pi k / N) over a whole period is N / 2 exactly in real
# arithmetic (N >= 3); 1000 terms of ~1e-16 relative error each leave ~1e-14. 1e-12 leaves a
# factor of 100 and catches a window that takes in a sample of another segment or a partial
# period (relative changes >= 1e-4 here).
ROUNDING_TOL = 1.0e-12


def amplitude_event(sample: int, amplitude_m: float, name: str) -> ScenarioEvent:
    return ScenarioEvent(sample, (('command.amplitudes_m', [amplitude_m]),), name)


def friction_event(sample: int, name: str) -> ScenarioEvent:
    return ScenarioEvent(sample, (('friction.mass_1.coulomb_force_n', 3.0),), name)


def make_scenario(events=(), duration_s: float = 10.0, command: CommandConfig | None = None):
    return Scenario(
        name='segments',
        plant=PlantConfig(sample_period_s=H_S, friction=(friction_config(model='dahl'),)),
        command=command or CommandConfig(amplitudes_m=(1.0,), frequencies_rad_s=(OMEGA_RAD_S,)),
        controller=RcacConfig(order=2),
        duration_s=duration_s,
        events=tuple(events),
    )


def synthetic_result(scenario: Scenario, z: np.ndarray, u: np.ndarray) -> SimulationResult:
    """A one-mass SimulationResult with r = 0 + z (y = -z): only z and u matter here."""
    n = scenario.n_samples
    times_s = np.arange(n) * H_S
    n_theta = scenario.controller.n_theta
    return SimulationResult(
        scenario=scenario,
        times_s=times_s,
        command_m=np.zeros(n),
        positions_m=-z.reshape(n, 1),
        velocities_mps=np.zeros((n, 1)),
        friction_n=np.zeros((n, 1)),
        control_n=u,
        performance_m=z,
        record_times_s=times_s[::10],
        record=np.zeros((times_s[::10].size, 1 + n_theta)),
        final_record=np.zeros(1 + n_theta),
        record_labels=scenario.controller.record_labels(),
    )


# --- boundaries --------------------------------------------------------------------------------


def test_segments_start_at_the_distinct_applied_event_samples():
    events = (
        amplitude_event(3000, 2.0, 'a'),
        friction_event(3000, 'b'),  # the same sample: one boundary, both names
        friction_event(7001, 'c'),
        amplitude_event(10_000, 3.0, 'late'),  # at the run's last sample + 1: never applies
    )
    scenario = make_scenario(events)
    assert segment_bounds(scenario, 10_000) == [(0, 3000), (3000, 7001), (7001, 10_000)]
    assert segment_bounds(scenario, 5000) == [(0, 3000), (3000, 5000)]
    assert segment_bounds(make_scenario(), 10_000) == [(0, 10_000)]
    u = np.arange(10_000, dtype=float)  # peak |u| of a segment: its last sample
    segments = segment_metrics(scenario, -u / 1000.0, u)
    assert [s.events for s in segments] == [(), ('a', 'b'), ('c',)]
    assert [s.peak_abs_u_n for s in segments] == [2999.0, 7000.0, 9999.0]
    # peak |z| / A over the whole segment, with the A in effect (1, 2, 2)
    assert [s.peak_abs_z_over_amplitude for s in segments] == [2.999, 3.5, 4.9995]
    assert [(s.start_s, s.stop_s) for s in segments] == [(0.0, 3.0), (3.0, 7.001), (7.001, 10.0)]
    assert [s.amplitude_m for s in segments] == [1.0, 2.0, 2.0]  # the command in effect


# --- metrics on known signals ------------------------------------------------------------------


def _piecewise(n: int, bounds, values) -> np.ndarray:
    signal = np.zeros(n)
    for (start, stop), value in zip(bounds, values, strict=True):
        signal[start:stop] = value(np.arange(start, stop) * H_S)
    return signal


def test_rms_and_max_over_each_segments_last_period_or_last_half():
    # A = 1 until 4 s, 2 after; the last segment (9.6 s .. 10 s) is shorter than a period
    scenario = make_scenario(
        (
            amplitude_event(4000, 2.0, 'double'),
            friction_event(7500, 'f'),
            friction_event(9600, 'g'),
        )
    )
    bounds = segment_bounds(scenario, 10_000)
    z_amplitudes = (0.01, 0.04, 0.002, 0.3)
    z = _piecewise(
        10_000, bounds, [lambda t, a=a: a * np.sin(OMEGA_RAD_S * t) for a in z_amplitudes]
    )
    u_levels = (-1.5, 2.0, 0.25, 4.0)
    u = _piecewise(10_000, bounds, [lambda t, c=c: np.full(t.size, c) for c in u_levels])
    segments = segment_metrics(scenario, z, u)
    assert [s.window for s in segments] == [LAST_PERIOD] * 3 + [LAST_HALF]
    assert [s.window_s for s in segments] == [1.0, 1.0, 1.0, 0.2]
    for segment, a, amplitude in zip(segments[:3], z_amplitudes[:3], (1.0, 2.0, 2.0), strict=True):
        expected = a / math.sqrt(2.0) / amplitude  # RMS of a sine over a whole period
        assert segment.rms_z_over_amplitude == pytest.approx(expected, rel=ROUNDING_TOL)
        # the samples of a period include t = 1/4 period, where sin = 1
        assert segment.max_abs_z_over_amplitude == pytest.approx(a / amplitude, rel=ROUNDING_TOL)
    last = segments[3]  # 400 samples from 9.6 s: its last half, 9.8 s .. 10 s (9.8..9.999)
    t = np.arange(9800, 10_000) * H_S
    expected = math.sqrt(np.mean(np.square(0.3 * np.sin(OMEGA_RAD_S * t)))) / 2.0
    assert last.rms_z_over_amplitude == pytest.approx(expected, rel=ROUNDING_TOL)
    assert last.settling_hold_s == pytest.approx(0.2)  # hold: the window, as for a step
    assert [s.rms_u_n for s in segments] == [abs(c) for c in u_levels]
    assert [s.peak_abs_u_before_n for s in segments] == [None, 1.5, 2.0, 0.25]
    before = [s.rms_z_over_amplitude_before for s in segments]
    assert before[0] is None and before[1:] == [s.rms_z_over_amplitude for s in segments[:3]]


def test_a_step_command_uses_each_segments_last_half():
    step = CommandConfig(kind='step', step_height_m=1.0)
    scenario = make_scenario((friction_event(3001, 'f'),), duration_s=5.0, command=step)
    z = np.where(np.arange(5000) < 3001, 0.5, 0.25)
    z[4000:] = 0.0  # the last half of [3001, 5000) is [4000, 5000): 1000 samples
    segments = segment_metrics(scenario, z, np.zeros(5000))
    assert [s.window for s in segments] == [LAST_HALF, LAST_HALF]
    assert [s.period_s for s in segments] == [None, None]
    assert segments[0].window_s == pytest.approx(1.501)  # ceil(3001 / 2) samples
    assert segments[1].window_s == pytest.approx(1.0)  # ceil(1999 / 2) samples
    assert segments[1].rms_z_over_amplitude == 0.0 and segments[0].rms_z_over_amplitude == 0.5
    # the hold is the window (1 s); z enters the band at 4000 and holds to the end
    assert segments[1].reentry_1pct_s == pytest.approx(0.999)


def test_reentry_is_the_first_sample_from_which_z_holds_in_the_band():
    # A = 1: band 0.01; hold = one period = 1000 samples; event at 4000
    scenario = make_scenario((friction_event(4000, 'x3'), friction_event(8000, 'never')))
    z = np.full(10_000, 0.001)
    z[4000:5234] = 0.5  # outside for 1234 samples after the event
    z[5234:5734] = 0.005  # inside for 500 samples: shorter than the hold
    z[5734:5744] = -0.02  # out again
    z[5744:6744] = 0.01  # inside (|z| <= band) for exactly the hold ...
    z[6744] = math.nan  # ... then a missing sample (outside)
    z[6745:8000] = 0.0
    z[8000:] = 0.02  # never re-enters after the second event
    z[9500:] = 0.0  # inside for 500 samples at the end: shorter than the hold
    u = np.zeros(10_000)
    u[3500], u[4100], u[8200] = -3.0, 7.5, 2.5
    first, after_x3, after_never = segment_metrics(scenario, z, u)
    assert first.reentry_1pct_s is None  # no event before the first segment
    assert after_x3.reentry_1pct_s == pytest.approx((5744 - 4000) * H_S, rel=1e-12)
    assert after_x3.settling_hold_s == 1.0
    assert after_never.reentry_1pct_s is None
    assert after_x3.peak_abs_u_n == 7.5 and after_x3.peak_abs_u_before_n == 3.0
    assert after_never.peak_abs_u_n == 2.5 and after_never.peak_abs_u_before_n == 0.0
    # one sample short of the hold: z re-enters only from 6745
    z[6743] = 0.0100001
    assert segment_metrics(scenario, z, u)[1].reentry_1pct_s == pytest.approx(2.745)


def test_a_hold_must_complete_inside_the_segment():
    scenario = make_scenario((friction_event(4000, 'a'), friction_event(6000, 'b')))
    z = np.full(10_000, 0.5)
    z[5500:] = 0.0  # inside from 5500: 500 samples in [4000, 6000), then on after 'b'
    second, third = segment_metrics(scenario, z, np.zeros(10_000))[1:]
    assert second.reentry_1pct_s is None
    assert third.reentry_1pct_s == 0.0  # inside from its first sample for the hold


def test_chunked_fold_equals_the_whole_histories_to_the_bit():
    scenario = make_scenario((friction_event(2500, 'a'), amplitude_event(6100, 0.5, 'b')))
    rng = np.random.default_rng(20)
    z = rng.normal(0.0, 0.004, 10_000)  # crosses the 1 % band often: many runs
    u = rng.normal(0.0, 1.0, 10_000)
    whole = segment_metrics(scenario, z, u)
    for _ in range(5):
        cuts = np.sort(rng.choice(np.arange(1, 10_000), size=12, replace=False))
        fold = SegmentFold(scenario, 10_000)
        for part in np.split(np.arange(10_000), cuts):
            fold.add(z[part], u[part])
        assert fold.finish() == whole
    # a run cut short (an early stop, a recording that ends): the same as a shorter record
    fold = SegmentFold(scenario, 10_000)
    fold.add(z[:7000], u[:7000])
    assert fold.finish() == segment_metrics(scenario, z[:7000], u[:7000])


# --- analysis, table, JSON, figure -------------------------------------------------------------


def test_analysis_and_table_of_a_run_without_applied_events_are_unchanged():
    rng = np.random.default_rng(3)
    z, u = rng.normal(0.0, 0.01, 10_000), rng.normal(0.0, 1.0, 10_000)
    plain = analyse(synthetic_result(make_scenario(), z, u))
    late = make_scenario((friction_event(10_000, 'after_the_end'),))  # never applies
    assert analyse(synthetic_result(late, z, u)) == plain
    assert 'segments' not in plain and 'Per segment' not in format_table(plain)
    with_event = analyse(synthetic_result(make_scenario((friction_event(5000, 'f'),)), z, u))
    assert {key: value for key, value in with_event.items() if key != 'segments'} == plain
    assert [s['start_sample'] for s in with_event['segments']] == [0, 5000]
    assert json.loads(json.dumps(with_event, allow_nan=False)) == with_event
    table = format_table(with_event)
    assert table.startswith(format_table(plain))
    assert 'Per segment between events' in table and 'Per event' in table


def test_each_applied_event_is_marked_on_every_time_panel():
    from rcac_friction_ros.plotting import EVENT_STYLE, applied_events, draw_result

    scenario = make_scenario(
        (friction_event(4000, 'x3'), amplitude_event(4000, 2.0, 'a2'), friction_event(7000, 'g'))
    )
    rng = np.random.default_rng(4)
    result = synthetic_result(scenario, rng.normal(0.0, 0.01, 10_000), np.ones(10_000))
    assert applied_events(result) == [(4.0, 'x3, a2'), (7.0, 'g')]
    _, axes = draw_result(result, analyse(result))
    assert len(axes) == 7  # (a)-(d) and (e1)-(e3)
    for ax in axes:
        marks = [
            line.get_xdata()[0]
            for line in ax.get_lines()
            if line.get_color() == EVENT_STYLE['color']
        ]
        assert marks == [4.0, 7.0]
        names = {text.get_text().strip() for text in ax.texts}
        assert {'x3, a2', 'g'} <= names
    _, plain_axes = draw_result(
        synthetic_result(make_scenario(), result.performance_m, result.control_n), analyse(result)
    )
    for ax in plain_axes:
        assert all(line.get_color() != EVENT_STYLE['color'] for line in ax.get_lines())


# --- an offline run with friction x3, and the CLIs ---------------------------------------------

FRICTION_X3_SAMPLE = 20_000


@pytest.fixture(scope='module')
def friction_x3_scenario() -> Scenario:
    """Example 5.4 (LuGre) at a period of 4 s and A = 0.1 m, 40 s, LuGre's Coulomb and
    stiction forces tripled at 20 s: the loop has converged to |z| < 0.5 % of A by then,
    leaves the 1 % band after the change and re-enters it a few seconds later."""
    scenario = load_scenario(resolve_scenario('example_5_4_lugre'))
    command = dataclasses.replace(
        scenario.command, amplitudes_m=(0.1,), frequencies_rad_s=(math.pi / 2.0,)
    )
    changes = (('friction.mass_1.coulomb_force_n', 3.0), ('friction.mass_1.stiction_force_n', 4.5))
    return dataclasses.replace(
        scenario,
        name='lugre_friction_x3',
        command=command,
        duration_s=40.0,
        events=(ScenarioEvent(FRICTION_X3_SAMPLE, changes, 'friction_x3'),),
    )


@pytest.fixture(scope='module')
def friction_x3_run(friction_x3_scenario) -> SimulationResult:
    return simulate(friction_x3_scenario)


def _reference_reentry_s(z: np.ndarray, start: int, band: float, hold: int) -> float | None:
    """A direct scan: the first k >= start with |z(k .. k + hold - 1)| <= band."""
    inside = np.abs(z[start:]) <= band
    for k in range(inside.size - hold + 1):
        if inside[k : k + hold].all():
            return k * H_S
    return None


def test_offline_friction_x3_run_reenters_the_band_and_the_table_shows_it(friction_x3_run):
    analysis = analyse(friction_x3_run)
    before, after = analysis['segments']
    assert after['events'] == ['friction_x3'] and after['start_s'] == 20.0
    assert before['max_abs_z_over_amplitude'] < 0.01  # converged before the change
    assert after['settling_hold_s'] == pytest.approx(4.0)  # one period of the command
    z = friction_x3_run.performance_m
    assert np.max(np.abs(z[FRICTION_X3_SAMPLE : FRICTION_X3_SAMPLE + 1000])) > 0.01 * 0.1
    expected = _reference_reentry_s(z, FRICTION_X3_SAMPLE, 0.01 * 0.1, 4000)
    assert expected is not None and 0.0 < expected < 20.0
    assert after['reentry_1pct_s'] == pytest.approx(expected, abs=1e-12)
    assert after['peak_abs_u_n'] > after['peak_abs_u_before_n']  # the new friction costs force
    assert after['rms_z_over_amplitude_before'] == before['rms_z_over_amplitude']
    table = format_table(analysis)
    assert f'friction_x3  20.000  {after["reentry_1pct_s"]:14.3f}' in table
    assert analyse(simulate_metrics(friction_x3_run.scenario)) == analysis  # to the bit


def test_rcac_sim_prints_and_writes_the_segments(tmp_path, capsys, friction_x3_scenario):
    path = tmp_path / 'friction_x3.yaml'
    dump_scenario(friction_x3_scenario, path)
    json_path = tmp_path / 'run.json'
    assert sim_main([str(path), '--json', str(json_path), '--metrics-only']) == 0
    out = capsys.readouterr().out
    assert 'Per segment between events' in out and 'friction_x3  20.000' in out
    segments = json.loads(json_path.read_text())['segments']
    assert segments == analyse(simulate(load_scenario(path)))['segments']


def test_rcac_analyze_prints_and_writes_the_segments_of_a_recording(
    tmp_path, capsys, friction_x3_run
):
    from rcac_friction_ros.recording import write_result_to_mcap

    bag = tmp_path / 'run.mcap'
    write_result_to_mcap(friction_x3_run, bag)
    json_path = tmp_path / 'run.json'
    assert analyze_main([str(bag), '--json', str(json_path)]) == 0
    out = capsys.readouterr().out
    assert 'Per event' in out and 'friction_x3  20.000' in out
    segments = json.loads(json_path.read_text())['segments']
    assert segments == json.loads(json.dumps(analyse(friction_x3_run)['segments']))
