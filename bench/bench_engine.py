"""Speed of the compiled closed loop, the per-sample node path and the numba compile step.

Prints, for this machine and its load:

1. closed-loop steps per second (one step = one plant sample of h = 1 ms) of the compiled
   ``engine.simulate`` (best of 3 after a warm-up) against the plain numpy twin
   (``numpy_reference.simulate_reference``) for Example 5.2 (LuGre, n_c = 20) and Example 6.1
   (2-DOF, n_c = 5, controller every `decimation` samples), and their ratio;
2. the cost of one ``RcacController.step`` (n_c = 20) and one ``Plant.step`` called from Python
   the way a ROS node calls them (closed loop in lockstep, each call timed), mean and p99;
   and, for comparison, one ``rcac_step`` inside a compiled loop (the kernel alone);
3. the wall time of a 600 s simulated run of Example 5.1 (median of 3) against the 5 s
   target (PASS/FAIL);
4. the first-call time (numba compile or cache load) in a fresh interpreter with a cold
   ``NUMBA_CACHE_DIR`` and again with that cache warm.

Usage: ``python bench/bench_engine.py [--quick] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit

from rcac_friction_ros.core.commands import command_sample
from rcac_friction_ros.core.controllers.rcac import rcac_step
from rcac_friction_ros.core.engine import build_controller, simulate
from rcac_friction_ros.core.plant import Plant
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import LoadWatch, cpu_name, print_load  # noqa: E402
from numpy_reference import simulate_reference  # noqa: E402

TARGET_WALL_S = 5.0  # 600 s simulated of Example 5.1 at h = 1 ms: >= 120,000 steps/s
TARGET_SIMULATED_S = 600.0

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


def _best_of(runs: int, function) -> float:
    best = float('inf')
    for _ in range(runs):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def closed_loop_throughput(name: str, engine_s: float, reference_s: float, runs: int) -> dict:
    """Steps/s of the compiled engine (best of ``runs``) and of the numpy twin (one run)."""
    scenario = _scenario(name)
    h = scenario.plant.sample_period_s
    simulate(scenario, duration_s=0.1)  # warm-up: compile or load the cached kernels
    engine_wall = _best_of(runs, lambda: simulate(scenario, duration_s=engine_s))
    reference_wall = _best_of(1, lambda: simulate_reference(scenario, reference_s))
    engine_rate = round(engine_s / h) / engine_wall
    reference_rate = round(reference_s / h) / reference_wall
    return {
        'scenario': name,
        'order': scenario.controller.order,
        'decimation': scenario.controller.decimation,
        'engine_simulated_s': engine_s,
        'engine_wall_s': engine_wall,
        'engine_steps_per_s': engine_rate,
        'reference_simulated_s': reference_s,
        'reference_wall_s': reference_wall,
        'reference_steps_per_s': reference_rate,
        'ratio': engine_rate / reference_rate,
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
    last = 2 * (scenario.plant.n_masses - 1)
    for k in range(calls):
        command = float(commands[k])
        t0 = clock()
        control = controller.step(command - plant.state[last], command)
        t1 = clock()
        plant.step(control)
        t2 = clock()
        rcac_ns[k] = t1 - t0
        plant_ns[k] = t2 - t1
    timer = np.empty(10000, dtype=np.int64)
    for i in range(timer.size):
        t0 = clock()
        timer[i] = clock() - t0
    return {
        'scenario': name,
        'order': scenario.controller.order,
        'calls': calls,
        'rcac_step': _summary_us(rcac_ns),
        'plant_step': _summary_us(plant_ns),
        'timer_overhead_us': float(timer.mean()) / 1e3,
    }


@njit(cache=False)
def _rcac_kernel_loop(controller_arrays, z, w):
    total = 0.0
    for k in range(z.shape[0]):
        control, _ = rcac_step(controller_arrays, z[k], w[k])
        total += control
    return total


def kernel_cost(name: str, calls: int) -> dict:
    """Mean cost of one rcac_step in a compiled loop fed with the engine's own z(k), r(k)."""
    scenario = _scenario(name)
    recorded = simulate(scenario, duration_s=calls * scenario.plant.sample_period_s)
    z = np.ascontiguousarray(recorded.performance_m)
    w = np.ascontiguousarray(recorded.command_m)

    def run():
        c = build_controller(scenario)
        _rcac_kernel_loop(c.kernel_arrays, z, w)

    run()  # compile
    wall = _best_of(3, run)
    return {'scenario': name, 'calls': calls, 'rcac_kernel_mean_us': wall / calls * 1e6}


def long_run(name: str, simulated_s: float, runs: int) -> dict:
    """Wall times of ``runs`` long 1-DOF runs (after a warm-up); the median meets the target?"""
    scenario = _scenario(name)
    simulate(scenario, duration_s=0.1)
    walls = [_best_of(1, lambda: simulate(scenario, duration_s=simulated_s)) for _ in range(runs)]
    wall = float(np.median(walls))
    rate = round(simulated_s / scenario.plant.sample_period_s) / wall
    target_rate = round(TARGET_SIMULATED_S / scenario.plant.sample_period_s) / TARGET_WALL_S
    return {
        'scenario': name,
        'simulated_s': simulated_s,
        'wall_s_each': walls,
        'wall_s': wall,
        'steps_per_s': rate,
        'projected_600s_wall_s': TARGET_SIMULATED_S * wall / simulated_s,
        'target_steps_per_s': target_rate,
        'passed': rate >= target_rate,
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


def _print_report(report: dict) -> None:
    machine = report['machine']
    print(
        f'machine: {machine["cpu"]}, {machine["cpus"]} CPUs; python {machine["python"]}, '
        f'numpy {machine["numpy"]}, numba {machine["numba"]}'
    )
    share = print_load(machine)
    busy = share if share is not None else machine['load_end'][0]
    if busy > 0.5 * machine['cpus'] - 0.5:
        print('WARNING: the machine was busy; numbers are pessimistic')
    if report['quick']:
        print('QUICK run: short durations, numbers are indicative only')
    print('\nclosed loop, steps per second (1 step = 1 plant sample, h = 1 ms)')
    print(f'{"case":<34}{"engine":>14}{"numpy twin":>14}{"ratio":>9}')
    for row in report['throughput']:
        label = f'{row["scenario"]} n_c={row["order"]} dec={row["decimation"]}'
        print(
            f'{label:<34}{row["engine_steps_per_s"]:>14,.0f}'
            f'{row["reference_steps_per_s"]:>14,.0f}{row["ratio"]:>8.0f}x'
        )
        print(
            f'{"":<4}engine best of {report["runs"]} over {row["engine_simulated_s"]:g} s '
            f'({row["engine_wall_s"]:.3f} s wall); twin over {row["reference_simulated_s"]:g} s '
            f'({row["reference_wall_s"]:.2f} s wall)'
        )
    calls = report['per_call']
    print(
        f'\nper call from Python, {calls["scenario"]} (n_c = {calls["order"]}), '
        f'{calls["calls"]:,} calls in closed-loop lockstep (timer overhead '
        f'{calls["timer_overhead_us"]:.2f} us included)'
    )
    print(f'{"call":<28}{"mean us":>10}{"p50 us":>10}{"p99 us":>10}{"max us":>10}')
    for key, label in (('rcac_step', 'RcacController.step'), ('plant_step', 'Plant.step')):
        stats = calls[key]
        print(
            f'{label:<28}{stats["mean_us"]:>10.2f}{stats["p50_us"]:>10.2f}'
            f'{stats["p99_us"]:>10.2f}{stats["max_us"]:>10.1f}'
        )
    kernel = report['kernel']
    print(f'{"rcac_step in compiled loop":<28}{kernel["rcac_kernel_mean_us"]:>10.2f}')
    long = report['long_run']
    verdict = 'PASS' if long['passed'] else 'FAIL'
    each = ', '.join(f'{wall:.2f}' for wall in long['wall_s_each'])
    print(
        f'\n{long["scenario"]}, {long["simulated_s"]:g} s simulated, {len(long["wall_s_each"])} '
        f'run(s): {each} s wall; median {long["wall_s"]:.2f} s = '
        f'{long["steps_per_s"]:,.0f} steps/s (projected 600 s: '
        f'{long["projected_600s_wall_s"]:.2f} s)'
    )
    print(
        f'target <= {TARGET_WALL_S:g} s for 600 s (>= {long["target_steps_per_s"]:,.0f} '
        f'steps/s), judged on the median: {verdict}'
    )
    first = report['first_call']
    print('\nfirst simulate() call in a fresh interpreter (example_5_1, 0.1 s simulated)')
    for label in ('cold', 'warm'):
        timing = first[label]
        print(
            f'  {label} numba cache: first call {timing["first_simulate_s"]:6.2f} s, '
            f'import {timing["import_s"]:.2f} s, process {timing["process_wall_s"]:.2f} s'
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='short smoke run (~1 min)')
    parser.add_argument('--json', type=Path, metavar='FILE', help='also write results as JSON')
    args = parser.parse_args(argv)

    quick = args.quick
    runs = 1 if quick else 3
    report = {
        'quick': quick,
        'runs': runs,
        'machine': {
            'cpu': cpu_name(),
            'cpus': os.cpu_count(),
            'python': platform.python_version(),
            'numpy': np.__version__,
            'numba': numba.__version__,
        },
    }
    watch = LoadWatch()
    report['throughput'] = [
        closed_loop_throughput(
            'example_5_2', 10.0 if quick else 100.0, 1.0 if quick else 5.0, runs
        ),
        closed_loop_throughput(
            'example_6_1', 10.0 if quick else 60.0, 1.0 if quick else 5.0, runs
        ),
    ]
    calls = 10_000 if quick else 100_000
    report['per_call'] = per_call_cost('example_5_2', calls)
    report['kernel'] = kernel_cost('example_5_2', calls)
    report['long_run'] = long_run('example_5_1', 60.0 if quick else TARGET_SIMULATED_S, runs)
    report['first_call'] = first_call_times()
    report['machine'].update(watch.finish())
    _print_report(report)
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + '\n', encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
