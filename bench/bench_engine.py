"""Speed of the compiled closed loop, of one RCAC update and of the numba compile step (issue 11).

Prints, for this machine and its load, each target of issue 11 with its measured value and
PASS/FAIL:

1. offline engine steps/s (1 step = one plant sample, h = 1 ms) of ``engine.simulate``:
   Example 5.2 (LuGre, n_c = 20; target >= 300,000) and Example 6.1 (2-DOF, n_c = 5, controller
   every ``decimation`` samples; target >= 3,000,000), each the median of 3 runs of 100 s
   simulated (``--quick``: 10 s) after a warm-up call, every run's value printed; beside it the
   plain numpy twin (``numpy_reference.simulate_reference``, one run of 5 s, quick 1 s) and the
   ratio;
2. 600 s of every 1-DOF example in <= 2 s including start-up: the wall time of a fresh process
   running the console script as a user would, ``rcac-sim NAME --duration 600``, median of 3
   per example after one warm-up process run (numba's cache warm), and the same with
   ``--metrics-only``; judged on the plain run (quick: one run of ``--duration 60``, no
   verdict);
3. one RCAC update at n_c = 20 (Example 5.2), from a fresh controller on the engine's own z(k),
   w(k): (a) ``rcac_step`` inside a compiled loop, mean per update (median of 3 runs of 50,000
   updates, quick 5,000) and the p99 of per-burst means over bursts of 100 updates timed from
   Python (target mean <= 3 us); (b) ``RcacController.step`` called from Python in a closed
   lockstep loop with ``Plant.step``, each call timed, mean and p99 (target mean <= 5 us),
   with the timer's own overhead;
4. the three implementations of that update on one z, w sequence (5,000 updates, quick 1,000):
   ``rcac_step`` in a compiled loop, ``RcacController.step`` from Python and the plain numpy
   restatement ``numpy_reference.ReferenceRcac.step``, interleaved in 5 rounds (median per
   implementation) so that the machine's load affects them alike, and the ratios;
5. the first-call time (numba compile or cache load) in a fresh interpreter with a cold
   ``NUMBA_CACHE_DIR`` and again with that cache warm.

Usage: ``python bench/bench_engine.py [--quick] [--json FILE]`` (several minutes; --quick about
one with a warm numba cache).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit

from rcac_friction_ros.core.commands import command_sample
from rcac_friction_ros.core.controllers.rcac.kernel import rcac_step
from rcac_friction_ros.core.engine import build_controller, simulate
from rcac_friction_ros.core.plant import Plant
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import LoadWatch, bench_parser, finish, machine_entry, print_header  # noqa: E402
from numpy_reference import ReferenceRcac, simulate_reference  # noqa: E402

RCAC_SIM = Path(sys.executable).parent / 'rcac-sim'
TARGET_STEPS_PER_S = {'example_5_2': 300_000.0, 'example_6_1': 3_000_000.0}
ONE_DOF_EXAMPLES = (
    'example_5_1',
    'example_5_2',
    'example_5_3',
    'example_5_4_dahl',
    'example_5_4_lugre',
)
TARGET_CLI_WALL_S = 2.0  # for 600 s simulated, start-up included
CLI_SIMULATED_S = 600.0
RCAC_SCENARIO = 'example_5_2'  # n_c = 20
TARGET_KERNEL_US = 3.0  # mean rcac_step in a compiled loop
TARGET_PYTHON_STEP_US = 5.0  # mean RcacController.step called from Python
BURST_UPDATES = 100

_FIRST_CALL_SCRIPT = """
import json, time
t0 = time.perf_counter()
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario
scenario = load_scenario(resolve_scenario('example_5_1'))
t1 = time.perf_counter()
simulate(scenario, duration_s=0.1)
t2 = time.perf_counter()
print(json.dumps({'import_s': t1 - t0, 'first_simulate_s': t2 - t1}))
"""


def _scenario(name: str):
    return load_scenario(resolve_scenario(name))


def _wall_s(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def _verdict(passed: bool | None) -> str:
    return 'no verdict (quick)' if passed is None else ('PASS' if passed else 'FAIL')


def closed_loop_throughput(name: str, engine_s: float, reference_s: float, runs: int) -> dict:
    """Steps/s of the compiled engine (each of ``runs``, and their median) and of the numpy
    twin (one run)."""
    scenario = _scenario(name)
    h = scenario.plant.sample_period_s
    simulate(scenario, duration_s=0.1)  # warm-up: compile or load the cached kernels
    walls = [_wall_s(lambda: simulate(scenario, duration_s=engine_s)) for _ in range(runs)]
    rates = [round(engine_s / h) / wall for wall in walls]
    reference_wall = _wall_s(lambda: simulate_reference(scenario, reference_s))
    rate = statistics.median(rates)
    reference_rate = round(reference_s / h) / reference_wall
    target = TARGET_STEPS_PER_S[name]
    return {
        'scenario': name,
        'order': scenario.controller.order,
        'decimation': scenario.controller.decimation,
        'engine_simulated_s': engine_s,
        'engine_wall_s_each': walls,
        'engine_steps_per_s_each': rates,
        'engine_steps_per_s': rate,
        'reference_simulated_s': reference_s,
        'reference_wall_s': reference_wall,
        'reference_steps_per_s': reference_rate,
        'ratio': rate / reference_rate,
        'target_steps_per_s': target,
        'passed': rate >= target,
    }


def _run_cli(name: str, simulated_s: float, metrics_only: bool) -> float:
    """Wall time (s) of one ``rcac-sim NAME --duration S`` process, spawn to exit."""
    command = [str(RCAC_SIM), name, '--duration', f'{simulated_s:g}']
    if metrics_only:
        command.append('--metrics-only')
    start = time.perf_counter()
    done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ['(no stderr)']
        raise RuntimeError(f'{" ".join(command)} returned {done.returncode}: {tail[0]}')
    return wall


def cli_wall_times(names: tuple[str, ...], simulated_s: float, runs: int, judge: bool) -> list:
    """Per example: wall times of ``runs`` plain and ``--metrics-only`` CLI runs (alternated,
    after one warm-up run of each), their medians and, with ``judge``, the verdict."""
    rows = []
    for name in names:
        _run_cli(name, 1.0, metrics_only=False)  # warm-up: numba cache loaded (or compiled)
        _run_cli(name, 1.0, metrics_only=True)
        plain, metrics_only = [], []
        for _ in range(runs):
            plain.append(_run_cli(name, simulated_s, metrics_only=False))
            metrics_only.append(_run_cli(name, simulated_s, metrics_only=True))
        wall = statistics.median(plain)
        rows.append(
            {
                'scenario': name,
                'simulated_s': simulated_s,
                'wall_s_each': plain,
                'wall_s': wall,
                'metrics_only_wall_s_each': metrics_only,
                'metrics_only_wall_s': statistics.median(metrics_only),
                'passed': wall <= TARGET_CLI_WALL_S if judge else None,
            }
        )
    return rows


def engine_sequence(scenario, updates: int) -> tuple[np.ndarray, np.ndarray]:
    """z(k), w(k) at the controller's updates of ``engine.simulate`` (every ``decimation``
    samples): the inputs a fresh controller sees in the engine's own closed loop."""
    decimation = scenario.controller.decimation
    recorded = simulate(scenario, duration_s=updates * decimation * scenario.plant.sample_period_s)
    z = recorded.performance_m[::decimation][:updates]
    if scenario.controller.exogenous_signal == 'command':
        w = recorded.command_m[::decimation][:updates]
    else:  # 'first_position'
        w = recorded.positions_m[::decimation, 0][:updates]
    return np.ascontiguousarray(z), np.ascontiguousarray(w)


@njit(cache=False)
def _rcac_kernel_loop(controller_arrays, z, w, out):
    """u(k) = rcac_step(z(k), w(k)) for every k, into ``out``; compiled, the kernel alone."""
    for k in range(z.shape[0]):
        control, _ = rcac_step(controller_arrays, z[k], w[k])
        out[k] = control


def kernel_cost(name: str, updates: int, runs: int) -> dict:
    """rcac_step in a compiled loop: mean per update of ``runs`` runs over ``updates`` updates,
    and the per-burst means of bursts of BURST_UPDATES, each burst one call timed from Python."""
    scenario = _scenario(name)
    z, w = engine_sequence(scenario, updates)
    out = np.empty(updates)
    _rcac_kernel_loop(build_controller(scenario).kernel_arrays, z, w, out)  # compile
    means_us = []
    for _ in range(runs):
        arrays = build_controller(scenario).kernel_arrays
        start = time.perf_counter()
        _rcac_kernel_loop(arrays, z, w, out)
        means_us.append((time.perf_counter() - start) / updates * 1e6)
    arrays = build_controller(scenario).kernel_arrays
    bursts = [
        (z[start : start + BURST_UPDATES], w[start : start + BURST_UPDATES], out[start:])
        for start in range(0, updates - BURST_UPDATES + 1, BURST_UPDATES)
    ]
    clock = time.perf_counter_ns
    burst_ns = np.empty(len(bursts), dtype=np.int64)
    for i, (z_burst, w_burst, out_burst) in enumerate(bursts):
        t0 = clock()
        _rcac_kernel_loop(arrays, z_burst, w_burst, out_burst)
        burst_ns[i] = clock() - t0
    burst_us = burst_ns / BURST_UPDATES / 1e3
    mean_us = statistics.median(means_us)
    return {
        'scenario': name,
        'order': scenario.controller.order,
        'updates': updates,
        'mean_us_each': means_us,
        'mean_us': mean_us,
        'bursts': len(bursts),
        'burst_mean_p50_us': float(np.percentile(burst_us, 50)),
        'burst_mean_p99_us': float(np.percentile(burst_us, 99)),
        'target_mean_us': TARGET_KERNEL_US,
        'passed': mean_us <= TARGET_KERNEL_US,
    }


def _summary_us(samples_ns: np.ndarray) -> dict:
    return {
        'mean_us': float(samples_ns.mean()) / 1e3,
        'p50_us': float(np.percentile(samples_ns, 50)) / 1e3,
        'p99_us': float(np.percentile(samples_ns, 99)) / 1e3,
        'max_us': float(samples_ns.max()) / 1e3,
    }


def per_call_cost(name: str, calls: int) -> dict:
    """Each RcacController.step and Plant.step of a Python lockstep loop, timed one by one."""
    scenario = _scenario(name)
    if scenario.controller.decimation != 1 or scenario.controller.exogenous_signal != 'command':
        raise ValueError(f'{name}: per_call_cost needs decimation 1 and exogenous w = r')
    plant = Plant(scenario.plant)
    controller = build_controller(scenario)
    h = scenario.plant.sample_period_s
    coefficients = scenario.command.coefficients()
    commands = np.array([command_sample(coefficients, k, h) for k in range(calls)])
    controller.step(0.0, 0.0)  # first calls outside the timing (dispatch, type resolution)
    plant.step(0.0)
    controller.reset()
    plant.reset()
    clock = time.perf_counter_ns
    rcac_ns = np.empty(calls, dtype=np.int64)
    plant_ns = np.empty(calls, dtype=np.int64)
    output = 2 * scenario.plant.performance_index
    for k in range(calls):
        command = float(commands[k])
        t0 = clock()
        control = controller.step(command - plant.state[output], command)
        t1 = clock()
        plant.step(control)
        t2 = clock()
        rcac_ns[k] = t1 - t0
        plant_ns[k] = t2 - t1
    timer = np.empty(10000, dtype=np.int64)
    for i in range(timer.size):
        t0 = clock()
        timer[i] = clock() - t0
    rcac = _summary_us(rcac_ns)
    return {
        'scenario': name,
        'order': scenario.controller.order,
        'calls': calls,
        'rcac_step': rcac,
        'plant_step': _summary_us(plant_ns),
        'timer_overhead_us': float(timer.mean()) / 1e3,
        'target_mean_us': TARGET_PYTHON_STEP_US,
        'passed': rcac['mean_us'] <= TARGET_PYTHON_STEP_US,
    }


def cross_implementation(name: str, updates: int, rounds: int) -> dict:
    """us per update of the three RCAC implementations on one z, w sequence, each run from a
    fresh controller; ``rounds`` rounds, the three in turn (order rotated), median per one."""
    scenario = _scenario(name)
    z, w = engine_sequence(scenario, updates)
    z_list, w_list = z.tolist(), w.tolist()

    def compiled() -> tuple[float, np.ndarray]:
        arrays, out = build_controller(scenario).kernel_arrays, np.empty(updates)
        start = time.perf_counter()
        _rcac_kernel_loop(arrays, z, w, out)
        return time.perf_counter() - start, out

    def from_python(controller) -> tuple[float, np.ndarray]:
        step, out = controller.step, [0.0] * updates
        start = time.perf_counter()
        for k in range(updates):
            out[k] = step(z_list[k], w_list[k])
        return time.perf_counter() - start, np.array(out)

    runners = {
        'compiled': compiled,
        'python': lambda: from_python(build_controller(scenario)),
        'numpy': lambda: from_python(ReferenceRcac(scenario)),
    }
    for runner in runners.values():  # warm-up: compile, first-call dispatch
        runner()
    keys = list(runners)
    walls = {key: [] for key in keys}
    controls = {}
    for r in range(rounds):
        for key in keys[r % len(keys) :] + keys[: r % len(keys)]:
            wall, controls[key] = runners[key]()
            walls[key].append(wall / updates * 1e6)
    per_update = {key: statistics.median(values) for key, values in walls.items()}
    scale = float(np.max(np.abs(controls['numpy'])))
    return {
        'scenario': name,
        'order': scenario.controller.order,
        'updates': updates,
        'rounds': rounds,
        'us_per_update_each': walls,
        'us_per_update': per_update,
        'numpy_over_compiled': per_update['numpy'] / per_update['compiled'],
        'numpy_over_python': per_update['numpy'] / per_update['python'],
        'max_rel_du_compiled': float(np.max(np.abs(controls['compiled'] - controls['numpy'])))
        / scale,
        'max_rel_du_python': float(np.max(np.abs(controls['python'] - controls['numpy']))) / scale,
    }


def first_call_times() -> dict:
    """First simulate() call in a fresh interpreter: cold NUMBA_CACHE_DIR, then warm."""
    results = {}
    with tempfile.TemporaryDirectory(prefix='numba_cache_') as cache_dir:
        env = {**os.environ, 'NUMBA_CACHE_DIR': cache_dir}
        for label in ('cold', 'warm'):
            start = time.perf_counter()
            completed = subprocess.run(
                [sys.executable, '-c', _FIRST_CALL_SCRIPT],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            timing = json.loads(completed.stdout.strip().splitlines()[-1])
            timing['process_wall_s'] = time.perf_counter() - start
            results[label] = timing
    return results


def _print_throughput(report: dict) -> None:
    rows = report['throughput']
    print(
        '\n1. offline engine steps/s (1 step = one plant sample, h = 1 ms), median of '
        f'{len(rows[0]["engine_steps_per_s_each"])} runs of {rows[0]["engine_simulated_s"]:g} s '
        'simulated after a warm-up call'
    )
    for row in rows:
        each = ' '.join(f'{rate:,.0f}' for rate in row['engine_steps_per_s_each'])
        print(
            f'   {row["scenario"]} n_c={row["order"]} dec={row["decimation"]}: '
            f'{row["engine_steps_per_s"]:,.0f} (runs {each}); target >= '
            f'{row["target_steps_per_s"]:,.0f}: {_verdict(row["passed"])}'
        )
        print(
            f'      numpy twin, one run of {row["reference_simulated_s"]:g} s: '
            f'{row["reference_steps_per_s"]:,.0f} steps/s; engine / twin {row["ratio"]:.0f}x'
        )


def _print_cli(report: dict) -> None:
    rows = report['cli']
    simulated_s = rows[0]['simulated_s']
    runs = len(rows[0]['wall_s_each'])
    print(
        f'\n2. {CLI_SIMULATED_S:g} s of every 1-DOF example in <= {TARGET_CLI_WALL_S:g} s '
        f'including start-up: `rcac-sim NAME --duration {simulated_s:g}` in a fresh process, '
        f'wall s, {f"median of {runs}" if runs > 1 else "one run"} after a warm-up run; '
        + ('judged on the plain run' if rows[0]['passed'] is not None else 'quick: no verdict')
    )
    print(f'   {"example":<20}{"plain (runs)":<30}{"--metrics-only (runs)":<30}verdict')
    for row in rows:
        plain = f'{row["wall_s"]:.2f} (' + ' '.join(f'{t:.2f}' for t in row['wall_s_each']) + ')'
        lean = (
            f'{row["metrics_only_wall_s"]:.2f} ('
            + ' '.join(f'{t:.2f}' for t in row['metrics_only_wall_s_each'])
            + ')'
        )
        print(f'   {row["scenario"]:<20}{plain:<30}{lean:<30}{_verdict(row["passed"])}')


def _print_rcac(report: dict) -> None:
    kernel, calls = report['kernel'], report['per_call']
    print(
        f'\n3. RCAC step at n_c = {kernel["order"]} ({kernel["scenario"]}), from a fresh '
        "controller on the engine's own z(k), w(k)"
    )
    each = ' '.join(f'{mean:.2f}' for mean in kernel['mean_us_each'])
    print(
        f'   (a) rcac_step in a compiled loop: mean {kernel["mean_us"]:.2f} us per update '
        f'(median of {len(kernel["mean_us_each"])} runs of {kernel["updates"]:,} updates: '
        f'{each}); target mean <= {kernel["target_mean_us"]:g} us: {_verdict(kernel["passed"])}'
    )
    print(
        f'       per-burst means, {kernel["bursts"]} bursts of {BURST_UPDATES} updates each '
        f'timed from Python (call included): p50 {kernel["burst_mean_p50_us"]:.2f} us, '
        f'p99 {kernel["burst_mean_p99_us"]:.2f} us'
    )
    rcac, plant = calls['rcac_step'], calls['plant_step']
    print(
        f'   (b) RcacController.step from Python, {calls["calls"]:,} calls each timed in closed '
        f'lockstep with Plant.step: mean {rcac["mean_us"]:.2f} us, p99 {rcac["p99_us"]:.2f} us; '
        f'target mean <= {calls["target_mean_us"]:g} us: {_verdict(calls["passed"])}'
    )
    print(
        f'       (timer overhead {calls["timer_overhead_us"]:.3f} us included); Plant.step '
        f'mean {plant["mean_us"]:.2f} us, p99 {plant["p99_us"]:.2f} us'
    )


def _print_cross(report: dict) -> None:
    cross = report['cross']
    print(
        f'\n4. one RCAC update, three implementations on the same z, w ({cross["updates"]:,} '
        f'updates of {cross["scenario"]}, n_c = {cross["order"]}), median of {cross["rounds"]} '
        'interleaved rounds (the three take turns each round, so load hits them alike)'
    )
    labels = (
        ('compiled', 'rcac_step in a compiled loop'),
        ('python', 'RcacController.step from Python'),
        ('numpy', 'numpy_reference.ReferenceRcac.step'),
    )
    numpy_us = cross['us_per_update']['numpy']
    for key, label in labels:
        us = cross['us_per_update'][key]
        print(f'   {label:<38}{us:>9.2f} us/update   numpy / this {numpy_us / us:>6.1f}x')
    print(
        '   u vs the numpy restatement, max |du| / max |u|: compiled '
        f'{cross["max_rel_du_compiled"]:.1e}, from Python {cross["max_rel_du_python"]:.1e}'
    )


def _print_report(report: dict) -> None:
    print_header(report)
    _print_throughput(report)
    _print_cli(report)
    _print_rcac(report)
    _print_cross(report)
    first = report['first_call']
    print('\n5. first simulate() call in a fresh interpreter (example_5_1, 0.1 s simulated)')
    for label in ('cold', 'warm'):
        timing = first[label]
        print(
            f'   {label} numba cache: first call {timing["first_simulate_s"]:6.2f} s, '
            f'import {timing["import_s"]:.2f} s, process {timing["process_wall_s"]:.2f} s'
        )


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, 'short smoke run (~1 min)')
    args = parser.parse_args(argv)

    quick = args.quick
    report = {
        'quick': quick,
        'machine': machine_entry(numpy=np.__version__, numba=numba.__version__),
    }
    watch = LoadWatch()
    engine_s, reference_s = (10.0, 1.0) if quick else (100.0, 5.0)
    report['throughput'] = [
        closed_loop_throughput(name, engine_s, reference_s, runs=3)
        for name in ('example_5_2', 'example_6_1')
    ]
    report['cli'] = cli_wall_times(
        ONE_DOF_EXAMPLES,
        60.0 if quick else CLI_SIMULATED_S,
        runs=1 if quick else 3,
        judge=not quick,
    )
    report['kernel'] = kernel_cost(RCAC_SCENARIO, 5_000 if quick else 50_000, runs=3)
    report['per_call'] = per_call_cost(RCAC_SCENARIO, 10_000 if quick else 100_000)
    report['cross'] = cross_implementation(RCAC_SCENARIO, 1_000 if quick else 5_000, rounds=5)
    report['first_call'] = first_call_times()
    return finish(report, watch, _print_report, args.json)


if __name__ == '__main__':
    sys.exit(main())
