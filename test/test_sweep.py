"""rcac-sweep: spec checks, a local sweep equal to running each point directly, the same table
from a Dask cluster, resume after a kill, the plots, and the helpers they rest on.

The sweeps vary Example 5.2 with its command at pi rad/s (a 2 s period), so that a few seconds
of simulated time have steady metrics. Worker processes load the kernels from numba's cache
(compiling them once when it is cold): every wait below is generous for a loaded machine.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rcac_friction_ros.cli.sweep import main
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.controllers.auto_settings import RULE_ALPHA
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.scenarios import scenario_from_parameters
from rcac_friction_ros.sweep import (
    SweepError,
    SweepProgress,
    expand_points,
    load_sweep_spec,
    non_dominated,
    read_log,
    sweep_hash,
)
from rcac_friction_ros.sweep.worker import RUN_COLUMNS

# one pytest-xdist worker runs them all: they share the local sweep (a module fixture), and
# two sweeps of two worker processes each at once would only slow a two-core machine down
pytestmark = [pytest.mark.xdist_group('sweep'), pytest.mark.numerical]

REPO = Path(__file__).resolve().parents[1]
STARTUP_TIMEOUT_S = 300.0
FAST_BASE = """\
base: example_5_2
duration_s: {duration_s}
set:
  command.frequencies_rad_s: [3.141592653589793]  # a 2 s period
"""
GRID_SPEC = (
    FAST_BASE.format(duration_s=4.0)
    + """\
grid:
  command.amplitudes_m: {scale: [0.5, 2]}
  controller.alpha: [0.005, 0.02]
"""
)
RESUME_POINTS = 10
RESUME_SPEC = (
    FAST_BASE.format(duration_s=40.0)
    + f"""\
grid:
  controller.alpha: {{geomspace: [0.002, 0.05, {RESUME_POINTS}]}}
"""
)


def _write(directory: Path, text: str, name: str = 'sweep.yaml') -> Path:
    path = directory / name
    path.write_text(text, encoding='utf-8')
    return path


def _table(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / 'table.jsonl').read_text().splitlines()]


def _results(rows: list[dict]) -> list[dict]:
    """The rows without the columns that say how a point ran (time, worker)."""
    return [{k: v for k, v in row.items() if k not in RUN_COLUMNS} for row in rows]


def _assert_rows_equal_direct_runs(spec_path: Path, rows: list[dict]) -> None:
    """Every row holds its point's settings and, bit for bit, what simulate + analyse (the
    metrics of rcac-sim --json) give for the point's scenario run here, in this process."""
    points = expand_points(load_sweep_spec(spec_path))
    assert [row['point_id'] for row in rows] == [point.point_id for point in points]
    for point, row in zip(points, rows, strict=True):
        expected = analyse(simulate(scenario_from_parameters(point.parameters)))
        assert row['status'] == 'ok', row['error']
        for key, value in point.settings.items():
            assert row[key] == value, key
        tones = expected.pop('tones')
        assert tones, 'the sweep must produce tone metrics'
        for key, value in expected.items():
            assert row[key] == value, (point.point_id, key)
        for index, tone in enumerate(tones, start=1):
            for key, value in tone.items():
                assert row[f'tone_{index}_{key}'] == value, (point.point_id, index, key)


@pytest.fixture(scope='module')
def local_sweep(tmp_path_factory):
    """(spec path, sweep directory) of GRID_SPEC run on two local worker processes."""
    root = tmp_path_factory.mktemp('local_sweep')
    spec_path = _write(root, GRID_SPEC)
    out = root / 'out'
    assert main([str(spec_path), '--out', str(out), '--workers', '2']) == 0
    return spec_path, out


# ------------------------------------------------------------------------------ bad specs

BAD_SPECS = [
    (
        FAST_BASE.format(duration_s=4.0) + 'grid:\n  controller.alhpa: [0.1]\n',
        'controller.alhpa is not a known parameter: did you mean controller.alpha?',
    ),
    (FAST_BASE.format(duration_s=4.0) + 'grid: {}\n', 'grid is empty'),
    (
        FAST_BASE.format(duration_s=4.0) + 'grid:\n  controller.alpha: []\n',
        'grid.controller.alpha is an empty list',
    ),
    (
        FAST_BASE.format(duration_s=4.0) + 'grid:\n  controller.alpha: {linspace: [1, 2]}\n',
        'linspace: [start, stop, count]',
    ),
    (
        FAST_BASE.format(duration_s=4.0) + 'grid:\n  controller.form: {scale: [1, 2]}\n',
        'scale needs a number or a list of numbers in the base',
    ),
    (
        FAST_BASE.format(duration_s=4.0) + 'grdi:\n  controller.alpha: [0.1]\n',
        "'grdi' is not a sweep spec field",
    ),
    (FAST_BASE.format(duration_s='fast') + 'grid:\n  controller.alpha: [0.1]\n', 'duration_s'),
    (FAST_BASE.format(duration_s=4.0) + 'grid: [1, 2]\n', 'grid = [1, 2] is invalid'),
    (
        FAST_BASE.format(duration_s=4.0)
        + 'random:\n  seed: 1\n  samples: 0\n  keys:\n    controller.alpha: {uniform: [0, 1]}\n',
        'random.samples = 0 is invalid: allowed an integer >= 1',
    ),
    (
        FAST_BASE.format(duration_s=4.0)
        + 'grid:\n  controller.alpha: [0.1]\n'
        + 'random:\n  seed: 1\n  samples: 2\n  keys:\n    controller.alpha: {uniform: [0, 1]}\n',
        'controller.alpha varied in both grid and random',
    ),
    (
        FAST_BASE.format(duration_s=4.0) + 'grid:\n  plant.masses_kg: [[1.0], [-1.0]]\n',
        'point 1 (plant.masses_kg = [-1.0]): plant.masses_kg',
    ),
    (
        FAST_BASE.format(duration_s=4.0) + 'grid:\n  controller.order: {scale: [1, 1.125]}\n',
        'point 1 (controller.order = 22.5 (x1.125)): controller.order = 22.5 is invalid',
    ),
    ('base: no_such_example\ngrid:\n  controller.alpha: [0.1]\n', 'no bundled example'),
]


@pytest.mark.parametrize(('text', 'message'), BAD_SPECS)
def test_a_bad_spec_is_one_line_and_exit_2_with_nothing_written(tmp_path, capsys, text, message):
    spec_path = _write(tmp_path, text)
    out = tmp_path / 'out'
    assert main([str(spec_path), '--out', str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err.startswith('rcac-sweep: error: sweep.yaml')
    assert captured.err.count('\n') == 1, captured.err
    assert message in captured.err, captured.err
    assert not out.exists()


def test_a_directory_of_another_sweep_or_other_files_is_refused(tmp_path, capsys):
    spec_path = _write(tmp_path, GRID_SPEC)
    other = tmp_path / 'other'
    other.mkdir()
    (other / 'sweep.json').write_text(json.dumps({'spec_hash': 'f' * 64, 'spec': 'old.yaml'}))
    assert main([str(spec_path), '--out', str(other)]) == 2
    assert 'holds a sweep of another spec (old.yaml' in capsys.readouterr().err
    assert sorted(path.name for path in other.iterdir()) == ['sweep.json']
    unrelated = tmp_path / 'unrelated'
    unrelated.mkdir()
    (unrelated / 'notes.txt').write_text('mine')
    assert main([str(spec_path), '--out', str(unrelated)]) == 2
    assert 'holds files but no sweep' in capsys.readouterr().err
    assert main([str(spec_path), '--out', str(tmp_path / 'x'), '--workers', '0']) == 2
    assert '--workers 0 is invalid' in capsys.readouterr().err
    assert main([str(spec_path), '--out', str(tmp_path / 'x'), '--scheduler', 'nowhere']) == 2
    assert '--scheduler nowhere is invalid: allowed tcp://HOST:PORT' in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


def test_dry_run_lists_the_points_in_order_and_writes_nothing(tmp_path, capsys):
    spec_path = _write(tmp_path, GRID_SPEC)
    assert main([str(spec_path), '--out', str(tmp_path / 'out'), '--dry-run']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == '4 points'
    assert lines[1] == '0: command.amplitudes_m = [2.5] (x0.5), controller.alpha = 0.005'
    assert lines[4] == '3: command.amplitudes_m = [10.0] (x2), controller.alpha = 0.02'
    assert not (tmp_path / 'out').exists()


# ---------------------------------------------------------------------------- value forms


def test_forms_scale_fill_and_draw_reproducibly(tmp_path):
    text = (
        FAST_BASE.format(duration_s=4.0)
        + 'grid:\n  plant.spring_stiffness_n_per_m: {linspace: [1, 2, 3]}\n'
        + '  controller.order: {scale: [0.5, 1]}\n'
        + 'random:\n  seed: 7\n  samples: 3\n  keys:\n'
        + '    command.amplitudes_m: {log_uniform: [1e-1, 1e1]}\n'
        + '    controller.control_weight: {scale: {choice: [0.5, 2]}}\n'
    )
    spec = load_sweep_spec(_write(tmp_path, text))
    points = expand_points(spec)
    assert len(points) == 3 * 2 * 3
    assert [p.settings['plant.spring_stiffness_n_per_m'] for p in points[::6]] == [1.0, 1.5, 2.0]
    assert [p.parameters['controller.order'] for p in points[:6:3]] == [10, 20]  # ints
    amplitudes = [p.parameters['command.amplitudes_m'] for p in points[:3]]
    assert all(len(a) == 1 and 0.1 <= a[0] <= 10.0 for a in amplitudes)  # 1e-1: a float
    assert [p.parameters['command.amplitudes_m'] for p in points[3:6]] == amplitudes  # shared
    weights = {p.parameters['controller.control_weight'] for p in points}
    assert weights <= {200.0, 800.0}
    assert points[5].grid_index == (0, 1)
    again = expand_points(load_sweep_spec(_write(tmp_path, text, 'again.yaml')))
    assert sweep_hash(again) == sweep_hash(points)
    reseeded = _write(tmp_path, text.replace('seed: 7', 'seed: 8'), 'reseeded.yaml')
    other_seed = expand_points(load_sweep_spec(reseeded))
    assert sweep_hash(other_seed) != sweep_hash(points)


def test_scale_multiplies_every_element_of_a_list(tmp_path):
    text = 'base: chain_3_gms\ngrid:\n  plant.masses_kg: {scale: [2]}\n'
    spec = load_sweep_spec(_write(tmp_path, text))
    base = spec.base_parameters['plant.masses_kg']
    assert len(base) == 3
    (point,) = expand_points(spec)
    assert point.parameters['plant.masses_kg'] == [2.0 * mass for mass in base]
    assert point.settings['plant.masses_kg:scale'] == 2.0


def test_turning_the_settings_rule_on_replaces_the_bases_settings(tmp_path):
    text = (
        'base: example_5_2\nset:\n  controller.auto_settings: true\n'
        '  controller.force_limit_n: 60.0\n'
        'grid:\n  plant.masses_kg: {scale: [0.2, 5]}\n'
    )
    points = expand_points(load_sweep_spec(_write(tmp_path, text)))
    scenarios = [scenario_from_parameters(p.parameters) for p in points]
    for scenario in scenarios:  # the base's alpha 0.01 and R_u 400 give way to the rule's
        assert (
            scenario.controller.alpha == RULE_ALPHA and scenario.controller.control_weight != 400
        )
        assert scenario.controller.force_limit_n == 60.0  # set by the spec: kept
        assert scenario.controller.order == 20  # not a rule key: the base's
    weights = [s.controller.control_weight for s in scenarios]
    assert weights[1] > weights[0]  # derived for each point's own plant (heavier: smaller H_d)
    without = text.replace('  controller.auto_settings: true\n', '')
    (kept, _) = expand_points(load_sweep_spec(_write(tmp_path, without, 'bundled.yaml')))
    assert scenario_from_parameters(kept.parameters).controller.alpha == 0.01


def test_a_spec_that_does_not_exist_is_an_error(tmp_path):
    with pytest.raises(SweepError, match='no such sweep spec file'):
        load_sweep_spec(tmp_path / 'missing.yaml')


# ------------------------------------------------------------------------------ the runs


def test_a_local_sweep_equals_running_each_point_directly(local_sweep):
    spec_path, out = local_sweep
    rows = _table(out)
    assert len(rows) == 4
    _assert_rows_equal_direct_runs(spec_path, rows)
    assert len({row['worker'] for row in rows}) <= 2
    assert (
        (out / 'table.csv')
        .read_text()
        .splitlines()[0]
        .startswith(
            'point_id,status,error,command.amplitudes_m,command.amplitudes_m:scale,controller.alpha,'
        )
    )
    logged, _ = read_log(out / 'points.jsonl')
    assert sorted(logged) == [0, 1, 2, 3]


def test_the_plots_are_written(local_sweep):
    _, out = local_sweep
    for name in (
        'heat_map_rms_z_over_amplitude_last_period.png',
        'pareto_rms_z_over_amplitude_last_period_vs_peak_abs_u_n.png',
    ):
        data = (out / name).read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 10_000, name


def test_a_finished_sweep_runs_nothing_again_and_a_bad_metric_is_named(local_sweep, capsys):
    spec_path, out = local_sweep
    log_before = (out / 'points.jsonl').read_bytes()
    assert main([str(spec_path), '--out', str(out), '--heat-map', 'no_such_metric']) == 2
    err = capsys.readouterr().err
    assert '4 points, 4 finished already; running 0' in err
    assert 'no metric no_such_metric in the table' in err and 'peak_abs_u_n' in err
    assert (out / 'points.jsonl').read_bytes() == log_before


def test_a_point_that_fails_at_run_time_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    """Forward Euler with a stiff spring diverges: that point stops early (non-finite),
    keeping its metrics and the reason; the other point runs; the exit status is 1."""
    text = (
        FAST_BASE.format(duration_s=2.0)
        + '  plant.discretisation: euler\n'
        + 'grid:\n  plant.spring_stiffness_n_per_m: [1.0e+6, 1.0]\n'
    )
    spec_path = _write(tmp_path, text)
    out = tmp_path / 'out'
    assert main([str(spec_path), '--out', str(out), '--workers', '1']) == 1
    assert '1 points failed (their rows say why): [0]' in capsys.readouterr().err
    diverged, fine = _table(out)
    assert diverged['status'] == 'stopped' and 'non-finite' in diverged['error']
    assert diverged['stopped_early'] == diverged['error']
    assert diverged['peak_abs_u_n'] > 1e100
    assert fine['status'] == 'ok' and fine['error'] == ''


def test_a_point_whose_run_raises_is_a_row_with_the_error(monkeypatch):
    from rcac_friction_ros.sweep import worker

    def broken_simulate(scenario, progress=None):
        raise FloatingPointError('the engine gave up')

    monkeypatch.setattr(worker, 'simulate_metrics', broken_simulate)
    point = expand_points(load_sweep_spec(REPO / 'config/sweeps/example_5_2_amplitude_mass.yaml'))[
        0
    ]
    row = worker.run_point(point.parameters, 'test')
    assert row['status'] == 'error'
    assert row['error'] == 'FloatingPointError: the engine gave up'
    assert set(row) == {'status', 'error', *RUN_COLUMNS}


def _start(command: list[str], log: Path) -> subprocess.Popen:
    """A child in a session of its own (so its whole group can be stopped), output to log."""
    with open(log, 'wb') as stream:
        return subprocess.Popen(
            command, cwd=REPO, stdout=stream, stderr=subprocess.STDOUT, start_new_session=True
        )


def _stop_group(process: subprocess.Popen) -> None:
    """SIGTERM to the child's process group, SIGKILL to what is left after 30 s."""
    for signal_number, wait_s in ((signal.SIGTERM, 30.0), (signal.SIGKILL, 30.0)):
        try:
            os.killpg(process.pid, signal_number)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=wait_s)
            return
        except subprocess.TimeoutExpired:
            continue


@pytest.fixture
def dask_cluster(tmp_path):
    """(scheduler address, worker pids) of a scheduler and two single-thread workers on
    127.0.0.1, stopped afterwards whatever happened."""
    from distributed import Client

    scheduler_file = tmp_path / 'scheduler.json'
    cli = [sys.executable, '-m']
    processes = [
        _start(
            cli
            + ['distributed.cli.dask_scheduler', '--host', '127.0.0.1', '--port', '0']
            + ['--no-dashboard', '--scheduler-file', str(scheduler_file)],
            tmp_path / 'scheduler.log',
        )
    ]
    try:
        for index in range(2):
            processes.append(
                _start(
                    cli
                    + ['distributed.cli.dask_worker', '--scheduler-file', str(scheduler_file)]
                    + ['--no-nanny', '--nthreads', '1', '--no-dashboard']
                    + ['--local-directory', str(tmp_path / f'worker_{index}')],
                    tmp_path / f'worker_{index}.log',
                )
            )
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not scheduler_file.is_file():  # the scheduler writes it once it listens
            assert processes[0].poll() is None, (tmp_path / 'scheduler.log').read_text()
            assert time.monotonic() < deadline, 'the Dask scheduler did not start'
            time.sleep(0.1)
        with Client(scheduler_file=str(scheduler_file), timeout=60) as client:
            client.wait_for_workers(2, timeout=STARTUP_TIMEOUT_S)
            address = client.scheduler.address
        yield address, {process.pid for process in processes[1:]}
    finally:
        for process in reversed(processes):
            _stop_group(process)


def test_the_same_sweep_on_a_dask_cluster_gives_the_same_table(local_sweep, dask_cluster):
    spec_path, local_out = local_sweep
    address, worker_pids = dask_cluster
    out = spec_path.parent / 'dask_out'
    assert main([str(spec_path), '--out', str(out), '--scheduler', address]) == 0
    rows = _table(out)
    assert _results(rows) == _results(_table(local_out))
    assert {int(row['worker'].rpartition(':')[2]) for row in rows} <= worker_pids


def test_an_interrupted_sweep_resumes_without_rerunning_finished_points(tmp_path, capsys):
    spec_path = _write(tmp_path, RESUME_SPEC)
    out = tmp_path / 'out'
    log = out / 'points.jsonl'
    command = [sys.executable, '-m', 'rcac_friction_ros.cli.sweep', str(spec_path)]
    sweep = _start(command + ['--out', str(out), '--workers', '1'], tmp_path / 'first.log')
    try:
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not log.is_file() or log.read_bytes().count(b'\n') < 3:
            assert sweep.poll() is None, (tmp_path / 'first.log').read_text()
            assert time.monotonic() < deadline, 'no point finished in time'
            time.sleep(0.01)
        sweep.send_signal(signal.SIGKILL)  # a crash: no clean-up of any kind
        sweep.wait(timeout=60)
    finally:
        _stop_group(sweep)
    first_run, complete_bytes = read_log(log)
    assert 3 <= len(first_run) < RESUME_POINTS, 'the kill came too late to test a resume'
    first_lines = log.read_bytes()[:complete_bytes]

    assert main([str(spec_path), '--out', str(out), '--workers', '2']) == 0
    err = capsys.readouterr().err
    assert f'{len(first_run)} finished already; running {RESUME_POINTS - len(first_run)}' in err
    lines = log.read_bytes()
    assert lines.startswith(first_lines)  # appended to, never rewritten
    ids = [json.loads(line)['point_id'] for line in lines.splitlines()]
    assert sorted(ids) == list(range(RESUME_POINTS)), 'each point ran exactly once'
    rows = _table(out)
    for point_id, row in first_run.items():  # the same run: its worker and finishing time
        assert rows[point_id] == row
    _assert_rows_equal_direct_runs(spec_path, rows)


# -------------------------------------------------------------------------------- helpers


def test_non_dominated_matches_the_definition_with_ties():
    generator = random.Random(3)
    x = [generator.choice([1.0, 2.0, 3.0, 4.0]) for _ in range(60)]
    y = [generator.choice([1.0, 2.0, 3.0, 4.0]) for _ in range(60)]
    expected = [
        not any(x[j] <= x[i] and y[j] <= y[i] and (x[j] < x[i] or y[j] < y[i]) for j in range(60))
        for i in range(60)
    ]
    assert non_dominated(x, y) == expected
    assert 0 < sum(expected) < 60


def test_the_log_drops_a_line_cut_short_and_refuses_a_corrupt_one(tmp_path):
    log = tmp_path / 'points.jsonl'
    log.write_bytes(b'{"point_id":0,"status":"ok"}\n{"point_id":1,"sta')
    finished, complete_bytes = read_log(log)
    assert list(finished) == [0] and complete_bytes == len(b'{"point_id":0,"status":"ok"}\n')
    log.write_bytes(b'{"point_id":0}\nnot json\n{"point_id":2}\n')
    with pytest.raises(SweepError, match='line 2: not JSON'):
        read_log(log)


class _Clock:
    def __init__(self):
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def test_progress_prints_at_most_once_a_second_with_an_eta(tmp_path):
    clock = _Clock()
    lines = []

    class _Stream:
        def write(self, text):
            lines.append(text.rstrip('\n'))

        def flush(self):
            pass

    progress = SweepProgress('rcac-sweep', 10, 2, stream=_Stream(), clock=clock)
    progress.start()
    for step_s in (0.3, 0.3, 0.6, 0.1):
        clock.now_s += step_s
        progress.point_finished(failed=False)
    assert lines == ['rcac-sweep: 5/10 points, 1 s elapsed, ETA 2 s']  # 1.2 s / 3 * 5
    for _ in range(4):
        clock.now_s += 0.1
        progress.point_finished(failed=True)
    assert len(lines) == 2  # the last point is always reported
    assert lines[-1] == 'rcac-sweep: 10/10 points (4 failed), 2 s elapsed'


def test_tables_and_plots_write_through_links_and_devices_and_refuse_a_directory(
    local_sweep, tmp_path, capsys, char_device
):
    """A finished sweep copied elsewhere and run again rewrites its tables and plots: a
    symlinked table is written through (the link stays), a plot path linked to a device
    writes into the device, and a table path that is a directory is refused in one line
    before the point left runs."""
    spec_path, finished = local_sweep
    out = tmp_path / 'copy'
    shutil.copytree(finished, out)
    elsewhere = tmp_path / 'elsewhere.csv'
    (out / 'table.csv').rename(elsewhere)
    (out / 'table.csv').symlink_to(elsewhere)
    heat_map = out / 'heat_map_rms_z_over_amplitude_last_period.png'
    heat_map.unlink()
    heat_map.symlink_to(char_device)
    assert main([str(spec_path), '--out', str(out)]) == 0
    assert (out / 'table.csv').is_symlink()
    assert elsewhere.read_text() == (finished / 'table.csv').read_text()
    assert heat_map.is_symlink() and stat.S_ISCHR(os.lstat(char_device).st_mode)
    lines = (out / 'points.jsonl').read_bytes().splitlines(keepends=True)
    log = b''.join(lines[:-1])  # one point left to run
    (out / 'points.jsonl').write_bytes(log)
    (out / 'table.jsonl').unlink()
    (out / 'table.jsonl').mkdir()
    capsys.readouterr()
    assert main([str(spec_path), '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f'rcac-sweep: error: {out / "table.jsonl"}: a directory: allowed a file name'
    assert (out / 'points.jsonl').read_bytes() == log
