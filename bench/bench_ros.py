"""Speed, timing and CPU of the ROS 2 nodes (Example 5.1: 1-DOF, Dahl, h = 1 ms, n_c = 20).

Prints, for this machine and its load:

(a) lockstep steps/s with plant, controller and command as three processes plus a recorder
    process (the real ``mcap_recorder`` when it starts and finishes its file, else a stand-in
    that subscribes raw to the same topics); target >= 3,000 steps/s; and the CPU per sample;
(b) the same nodes composed in ONE process (``loop_container``, nodes/loop_container.py: one
    EventsExecutor calling every node's ``tick``) beside the same recorder process; target
    >= 8,000 steps/s;
(c) realtime on the wall clock, 60 s, the median of ``--runs`` (3) runs, in the layout of
    ``--layout`` (composed, the realtime default of run_experiment.sh, or processes): CPU per
    sample summed over every process of the run, recorder included (target <= 0.35 ms), plant
    period jitter p99 (p99 of the period minus h; target <= 0.2 ms), plant deadline misses
    (target <= 0.1 %), late or missing control forces (the force a step needs not there when
    the step is due; target <= 0.5 % with ``loop.actuation_delay_samples`` 0, <= 0.05 % with
    1 (``--delay 1``) or with ``--rt-priority``), recorder drops (target 0) and convergence
    (rcac-analyze of the recording: RMS z / A over the last period <= 1e-3), from the plant's
    ``/plant/timing`` topic and its summary line. The plant runs with the overload budget and
    the divergence bounds off, so a bad run is measured rather than stopped, except with
    ``--busy-loops N``: then N busy loops run beside the run, the plant keeps its budget, and
    the exit status and the plant's one-line reason are reported;
(d) the controller's compute per sample at n_c = 20, in-process, fed the offline run's own
    signals: ``RcacController.step`` alone, and the node's measurement path (decoding the CDR
    bytes, the callback: z and w, the step, the force message) with the publishers stubbed
    (target p99 <= 100 us) and with real publishing (no subscribers).

CPU per sample: user + system time of every thread of the four processes (/proc), between the
plant's first and last progress lines (one a second), over the samples between them; the
busiest threads are listed. The lockstep rate is the plant's own (its summary: samples after
the first force over the time since it, so start-up and discovery are left out). Each run has
a ROS domain of its own (``--domain-id``, else the first unused one found),
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_LOG_DIR`` in a temporary directory;
every child process is stopped at the end (SIGINT, then SIGKILL after 10 s). Progress goes to
stderr, the table to stdout.

Usage: ``python bench/bench_ros.py [--quick] [--json FILE] [--only abcd] [--runs N]
[--layout composed|processes] [--delay 0|1] [--rt-priority N] [--busy-loops N]
[--recorder auto|mcap|standin] [--keep-logs]``.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import LoadWatch, cpu_name, print_load  # noqa: E402

from rcac_friction_ros.interface import summary  # noqa: E402
from rcac_friction_ros.interface.topics import CLOCK, DEFAULT_TOPICS  # noqa: E402

SCENARIO = 'example_5_1'
TARGET_LOCKSTEP_PROCESSES = 3_000.0  # steps/s
TARGET_LOCKSTEP_COMPOSED = 8_000.0  # steps/s
TARGET_JITTER_P99_MS = 0.2
TARGET_DEADLINE_MISS_FRACTION = 0.001
TARGET_MISSING_FORCE_FRACTION = 0.005  # loop.actuation_delay_samples 0, normal scheduler
TARGET_MISSING_FORCE_FRACTION_STRICT = 0.0005  # delay 1, or --rt-priority
TARGET_BUSY_LATE_FRACTION = 0.01  # with a busy loop beside the run: or an overload stop
TARGET_CPU_MS_PER_SAMPLE = 0.35  # realtime, summed over every process of the run
TARGET_RMS_Z_OVER_A = 1e-3  # realtime converges as offline does (offline 5.1: 1.88e-4 at 60 s)
TARGET_COMPUTE_P99_US = 100.0
START_TIMEOUT_S = 60.0  # five interpreters importing numba and rclpy on two cores
STOP_TIMEOUT_S = 10.0
PROGRESS_EVERY_S = 5.0
WARM_UP_SAMPLES = 2_000  # (d): calls before the timed ones

_RECORDED = tuple((spec.name, spec.per_sample) for spec in DEFAULT_TOPICS)
"""(topic, one message per sample) of every topic the recorder stand-in takes."""

_RECORDER_TOPIC = re.compile(
    r'\]: (?P<topic>/\S+): (?P<messages>\d+) messages, (?P<missing>\d+) missing, '
    r'(?P<duplicates>\d+) duplicates'
)
_RECORDER_TOTAL = re.compile(
    r'wrote (?P<messages>\d+) messages to (?P<path>\S+): (?P<missing>\d+) missing, '
    r'(?P<duplicates>\d+) duplicate'
)


def _sample_period_s(params_file: Path) -> float:
    from rcac_friction_ros.scenarios import load_scenario

    return load_scenario(params_file).plant.sample_period_s


def _progress(text: str) -> None:
    print(f'[bench_ros] {text}', file=sys.stderr, flush=True)


# ------------------------------------------------------------------------ child processes


class Children:
    """Child processes with their logs; :meth:`stop_all` (also on exit) ends every one."""

    def __init__(self, log_dir: Path, env: dict[str, str]):
        self.log_dir = log_dir
        self.env = env
        self._children: dict[str, tuple[subprocess.Popen, Path, Path]] = {}
        self.killed = False

    def start(self, name: str, command: list[str]) -> subprocess.Popen:
        """Start ``command``; stderr (the ROS log) to NAME.log, stdout to NAME.out."""
        log, out = self.log_dir / f'{name}.log', self.log_dir / f'{name}.out'
        with log.open('wb') as err_file, out.open('wb') as out_file:
            process = subprocess.Popen(command, env=self.env, stdout=out_file, stderr=err_file)
        self._children[name] = (process, log, out)
        return process

    def log(self, name: str) -> str:
        return self._children[name][1].read_text(encoding='utf-8', errors='replace')

    def out(self, name: str) -> str:
        return self._children[name][2].read_text(encoding='utf-8', errors='replace')

    def tail(self, name: str, lines: int = 8) -> str:
        text = (self.log(name) + self.out(name)).strip().splitlines()
        return '\n'.join(f'    {line}' for line in text[-lines:])

    def returncode(self, name: str) -> int | None:
        return self._children[name][0].poll()

    def pid(self, name: str) -> int:
        return self._children[name][0].pid

    def has(self, name: str) -> bool:
        return name in self._children

    def stop(self, names: list[str] | None = None) -> None:
        """SIGINT to the running ones, wait up to STOP_TIMEOUT_S each, then SIGKILL."""
        chosen = [self._children[name][0] for name in (names or list(self._children))]
        for process in chosen:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for process in chosen:
            try:
                process.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
                self.killed = True

    def stop_all(self) -> None:
        self.stop()
        if self.killed:  # SIGKILLed participants leave Fast DDS segments behind
            fastdds = Path(sys.executable).with_name('fastdds')
            if fastdds.exists():
                subprocess.run([str(fastdds), 'shm', 'clean'], env=self.env, check=False)

    def __enter__(self) -> Children:
        return self

    def __exit__(self, *exc) -> None:
        self.stop_all()


def _node_command(
    module: str, params_file: Path, *overrides: str, options: tuple[str, ...] = ()
) -> list[str]:
    command = [sys.executable, '-m', f'rcac_friction_ros.nodes.{module}', *options]
    command += ['--ros-args', '--params-file', str(params_file)]
    for override in overrides:
        command += ['-p', override]
    return command


def _worker_command(worker: str, params_file: Path, *extra: str) -> list[str]:
    script = str(Path(__file__).resolve())
    return [sys.executable, script, '--worker', worker, '--params-file', str(params_file), *extra]


def _wait_for(
    children: Children, name: str, timeout_s: float, label: str, report=None, poll=None
) -> int:
    """Wait for child ``name`` to exit, printing progress every PROGRESS_EVERY_S and calling
    ``poll()`` every 50 ms; its exit code."""
    start = time.monotonic()
    next_note = start + PROGRESS_EVERY_S
    while True:
        if poll is not None:
            poll()
        code = children.returncode(name)
        if code is not None:
            return code
        now = time.monotonic()
        if now - start > timeout_s:
            raise RuntimeError(
                f'{label}: {name} still running after {timeout_s:.0f} s\n{children.tail(name)}'
            )
        if now >= next_note:
            note = report() if report is not None else ''
            _progress(f'{label}: {now - start:.0f} s{note}')
            next_note = now + PROGRESS_EVERY_S
        time.sleep(0.05)


def _parse_plant(text: str) -> dict:
    """The plant's ``summary: {json}`` line (keys of rcac_friction_ros/interface/summary.py)."""
    result = summary.parse_summary(text)
    if result is None:
        raise RuntimeError('no summary line in the plant log:\n' + text[-2000:])
    return result


def _recorder_command(kind: str, params_file: Path, output: Path, *overrides: str) -> list[str]:
    if kind == 'mcap':
        script = Path(sys.executable).with_name('mcap_recorder')
        command = [str(script), '--ros-args', '--params-file', str(params_file)]
        for override in (f'output:={output}', *overrides):
            command += ['-p', override]
        return command
    return _worker_command('standin', params_file, *(f'-p{o}' for o in overrides))


def _recorder_result(children: Children, kind: str, samples: int) -> dict:
    """The recorder's missing samples of the data topics (mcap: its log; stand-in: its stamps).

    /clock is left out of ``missing``: realtime runs have none, and in lockstep it is re-sent
    while a force is late (its own count is in ``topics``).
    """
    if kind == 'mcap':
        text = children.log('recorder')
        match = _RECORDER_TOTAL.search(text)
        if match is None:
            return {'kind': kind, 'ok': False, 'error': text.strip().splitlines()[-3:]}
        topics = {
            topic.group('topic'): {
                key: int(value) for key, value in topic.groupdict().items() if key != 'topic'
            }
            for topic in _RECORDER_TOPIC.finditer(text)
        }
        return {
            'kind': kind,
            'ok': children.returncode('recorder') == 0,
            'messages': int(match.group('messages')),
            'missing': sum(entry['missing'] for name, entry in topics.items() if name != CLOCK),
            'duplicates': sum(
                entry['duplicates'] for name, entry in topics.items() if name != CLOCK
            ),
            'recorder_missing_total': int(match.group('missing')),
            'topics': topics,
            'path': match.group('path'),
        }
    try:
        counts = json.loads(children.out('recorder').strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        return {'kind': kind, 'ok': False, 'error': children.tail('recorder').splitlines()}
    return {'kind': kind, 'ok': True, **_standin_drops(counts, samples)}


def _standin_drops(counts: dict, samples: int) -> dict:
    missing = sum(
        max(0, samples - counts[topic]['samples'])
        for topic, per_sample in _RECORDED
        if per_sample and topic in counts
    )
    return {
        'messages': sum(entry['messages'] for entry in counts.values()),
        'missing': missing,
        'duplicates': sum(entry.get('duplicates', 0) for entry in counts.values()),
        'topics': counts,
    }


def _recorder_kind(requested: str) -> str:
    if requested != 'auto':
        return requested
    return 'mcap' if Path(sys.executable).with_name('mcap_recorder').exists() else 'standin'


# ---------------------------------------------------------------------------- CPU per sample

_PROGRESS = re.compile(r'progress: sample (?P<sample>\d+) of')
_THREAD_NUMBER = re.compile(r'[.\d]+$')
_TICKS_PER_S = os.sysconf('SC_CLK_TCK')
LOOP_PROCESSES = ('plant', 'controller', 'command', 'loop', 'recorder')


def _thread_cpu_s(pid: int) -> dict[str, float]:
    """CPU time (user + system, s) of each thread of ``pid``, by thread name with its
    trailing number dropped (``dds.shm.1234`` -> ``dds.shm``), summed per name."""
    threads: dict[str, float] = {}
    try:
        tids = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return threads
    for tid in tids:
        try:
            with open(f'/proc/{pid}/task/{tid}/stat', encoding='ascii', errors='replace') as f:
                stat = f.read()
        except OSError:
            continue
        name = _THREAD_NUMBER.sub('', stat[stat.index('(') + 1 : stat.rindex(')')]) or 'thread'
        fields = stat.rpartition(')')[2].split()
        threads[name] = threads.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / _TICKS_PER_S
    return threads


class CpuWindow:
    """CPU of the loop's processes per thread between the plant's first and last progress
    lines (``progress_period_s`` 1 s): start-up, compilation and the end are left out."""

    def __init__(self, children: Children, plant: str = 'plant'):
        self._children = children
        self._plant = plant  # the process whose log has the plant's lines
        self._first: tuple[int, dict] | None = None
        self._last: tuple[int, dict] | None = None
        self._seen = 0

    def _snapshot(self) -> dict[str, dict[str, float]]:
        return {
            name: _thread_cpu_s(self._children.pid(name))
            for name in LOOP_PROCESSES
            if self._children.has(name)
        }

    def poll(self) -> None:
        """Snapshot at each new progress line of the plant."""
        lines = _PROGRESS.findall(self._children.log(self._plant))
        if len(lines) <= self._seen:
            return
        self._seen = len(lines)
        taken = (int(lines[-1]), self._snapshot())
        if self._first is None:
            self._first = taken
        else:
            self._last = taken

    def result(self) -> dict | None:
        """ms of CPU per sample: per process, per thread, in all; None without a window."""
        if self._first is None or self._last is None or self._last[0] <= self._first[0]:
            return None
        samples = self._last[0] - self._first[0]
        per_process, per_thread = {}, {}
        for name, threads in self._last[1].items():
            before = self._first[1].get(name, {})
            deltas = {t: cpu - before.get(t, 0.0) for t, cpu in threads.items()}
            per_process[name] = sum(deltas.values()) / samples * 1e3
            for thread, delta in deltas.items():
                per_thread[f'{name}/{thread}'] = delta / samples * 1e3
        top = dict(sorted(per_thread.items(), key=lambda item: -item[1])[:12])
        return {
            'samples': samples,
            'ms_per_sample': sum(per_process.values()),
            'per_process_ms': per_process,
            'top_threads_ms': top,
        }


def _converged(bag: Path, work: Path) -> dict:
    """rcac-analyze's metrics of a recording: RMS z / A over the last period, peak |u|."""
    out = work / f'{bag.name}_metrics.json'
    analyze = Path(sys.executable).with_name('rcac-analyze')
    done = subprocess.run(
        [str(analyze), str(bag), '--json', str(out)], capture_output=True, text=True, check=False
    )
    if not out.exists():
        return {'error': (done.stderr or done.stdout).strip().splitlines()[-1:]}
    metrics = json.loads(out.read_text())
    return {
        'rms_z_over_amplitude_last_period': metrics.get('rms_z_over_amplitude_last_period'),
        'peak_abs_u_n': metrics.get('peak_abs_u_n'),
    }


# ------------------------------------------------------------------------------ (a) + (c)


class Setup(NamedTuple):
    """One configuration of the loop: layout, scheduling, computation delay, load beside."""

    layout: str = 'processes'  # or 'composed' (loop_container)
    rt_priority: int = 0  # --rt-priority of the loop's processes; 0: the normal scheduler
    delay: int = 0  # loop.actuation_delay_samples
    busy_loops: int = 0  # busy processes beside the run (the plant keeps its budget then)

    def label(self) -> str:
        text = self.layout
        if self.rt_priority:
            text += f', SCHED_FIFO {self.rt_priority}'
        if self.delay:
            text += f', delay {self.delay}'
        if self.busy_loops:
            text += f', {self.busy_loops} busy loop(s) beside'
        return text


DEFAULT_SETUP = Setup()


def _busy_loop_command() -> list[str]:
    return [sys.executable, '-c', 'while True: pass']


def run_processes(
    params_file: Path,
    work: Path,
    env: dict,
    mode: str,
    duration_s: float,
    recorder: str,
    setup: Setup = DEFAULT_SETUP,
) -> dict:
    """Plant, controller and command (as three processes, or composed in one) and a recorder
    process, in ``mode``, as ``setup`` says."""
    n = int(round(duration_s / _sample_period_s(params_file)))
    letter = 'c' if mode == 'realtime' else ('b' if setup.layout == 'composed' else 'a')
    label = f'({letter}) {mode}, {setup.label()}, recorder {recorder}'
    run_dir = work / f'{mode}_{recorder}_{setup.layout}'
    index = 1
    while run_dir.exists():
        index += 1
        run_dir = work / f'{mode}_{recorder}_{setup.layout}_{index}'
    run_dir.mkdir()
    shared = [f'duration_s:={duration_s}', f'mode:={mode}']
    if mode == 'lockstep':
        shared.append('use_sim_time:=true')
    if setup.delay:
        shared.append(f'loop.actuation_delay_samples:={setup.delay}')
    options = (f'--rt-priority={setup.rt_priority}',) if setup.rt_priority else ()
    # measured, not stopped: an overload or a divergence is a result here (not beside busy
    # loops: there the plant's own verdict is the result)
    plant_only = ['progress_period_s:=1.0']
    if mode == 'realtime' and not setup.busy_loops:
        plant_only += ['overload_budget:=1.0', 'max_force_n:=1e300', 'max_position_m:=1e300']
    _progress(f'{label}: starting ({duration_s:g} s simulated)')
    timing_lines: list[dict] = []
    plant = 'loop' if setup.layout == 'composed' else 'plant'
    with Children(run_dir, env) as children:
        recorder_overrides = [o for o in shared if not o.startswith('mode')]
        children.start(
            'recorder',
            _recorder_command(recorder, params_file, run_dir / 'bag', *recorder_overrides),
        )
        if mode == 'realtime':
            children.start('monitor', _worker_command('monitor', params_file))
        for index in range(setup.busy_loops):
            children.start(f'busy_{index}', _busy_loop_command())
        if setup.layout == 'composed':
            only = [f'plant_simulator:{override}' for override in plant_only]
            children.start(
                'loop',
                _node_command('loop_container', params_file, *shared, *only, options=options),
            )
        else:
            children.start(
                'command', _node_command('command_node', params_file, *shared, options=options)
            )
            children.start(
                'controller',
                _node_command('controller_node', params_file, *shared, options=options),
            )
            children.start(
                'plant',
                _node_command('plant_node', params_file, *shared, *plant_only, options=options),
            )
        cpu = CpuWindow(children, plant)

        def report() -> str:
            if mode != 'realtime':
                return ''
            timing_lines[:] = _json_lines(children.out('monitor'))
            if not timing_lines:
                return ': waiting for /plant/timing'
            last = timing_lines[-1]
            return (
                f': {last["samples"]:.0f} of {n} samples, window period p99 '
                f'{last["period_p99_ms"]:.3f} ms, deadline misses {last["deadline_misses"]:.0f}, '
                f'missing forces {last["missing_forces"]:.0f}'
            )

        timeout_s = START_TIMEOUT_S + (n / 300.0 if mode == 'lockstep' else duration_s * 1.5)
        code = _wait_for(children, plant, timeout_s, label, report, cpu.poll)
        plant_log = children.log(plant)
        if code != 0 and not setup.busy_loops:
            raise RuntimeError(f'{label}: plant exit {code}\n{children.tail(plant, 20)}')
        children.stop()  # SIGINT: the recorder finishes its file
        result = {'mode': mode, 'duration_s': duration_s, 'plant': _parse_plant(plant_log)}
        result['setup'] = setup._asdict()
        result['exit_status'] = code
        result['cpu'] = cpu.result()
        result['recorder'] = _recorder_result(children, recorder, n)
        if recorder == 'mcap' and result['recorder'].get('ok'):
            result['convergence'] = _converged(run_dir / 'bag', run_dir)
        if mode == 'realtime':
            timing_lines[:] = _json_lines(children.out('monitor'))
            result['timing_topic'] = timing_lines
    _progress(f'{label}: done (exit {code})')
    return result


def _json_lines(text: str) -> list[dict]:
    lines = []
    for line in text.splitlines():
        try:
            lines.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return lines


def lockstep_processes(params_file, work, env, duration_s, recorder, layout='processes') -> dict:
    """(a), (b) with ``layout`` composed; with ``auto``, a recorder that fails is reported and
    replaced by the stand-in."""
    kind = _recorder_kind(recorder)
    setup = Setup(layout=layout)
    try:
        result = run_processes(params_file, work, env, 'lockstep', duration_s, kind, setup)
    except RuntimeError as error:
        if kind != 'mcap' or recorder != 'auto':
            raise
        _progress(f'lockstep with mcap_recorder failed, retrying with the stand-in: {error}')
        result = run_processes(params_file, work, env, 'lockstep', duration_s, 'standin', setup)
        result['mcap_recorder_error'] = str(error)
        return result
    if kind == 'mcap' and recorder == 'auto' and not result['recorder']['ok']:
        _progress('lockstep: mcap_recorder gave no result, running again with the stand-in')
        failed = result['recorder']
        result = run_processes(params_file, work, env, 'lockstep', duration_s, 'standin', setup)
        result['mcap_recorder_error'] = failed
    return result


def realtime_median(runs: list[dict]) -> dict:
    """(c) over several runs: the run whose CPU per sample is the median, with the median of
    every derived fraction and of the CPU per sample beside it."""

    def median(values):
        values = [v for v in values if v is not None and not math.isnan(v)]
        return float(np.median(values)) if values else math.nan

    keys = runs[0]['derived'].keys()
    cpu = [(run.get('cpu') or {}).get('ms_per_sample') for run in runs]
    rms = [(run.get('convergence') or {}).get('rms_z_over_amplitude_last_period') for run in runs]
    order = sorted(range(len(runs)), key=lambda i: cpu[i] if cpu[i] is not None else math.inf)
    middle = dict(runs[order[len(runs) // 2]])
    middle['median'] = {key: median([run['derived'][key] for run in runs]) for key in keys}
    middle['median']['cpu_ms_per_sample'] = median(cpu)
    middle['median']['rms_z_over_amplitude'] = median(rms)
    middle['runs'] = len(runs)
    middle['exit_statuses'] = [run['exit_status'] for run in runs]
    return middle


def realtime_processes(params_file, work, env, duration_s, recorder, setup: Setup) -> dict:
    """(c): realtime on the wall clock; jitter, misses and drops."""
    result = run_processes(params_file, work, env, 'realtime', duration_s, recorder, setup)
    plant = result['plant']
    h_ms = _sample_period_s(params_file) * 1e3
    samples = plant[summary.SAMPLES]
    windows = result['timing_topic']
    result['derived'] = {
        'achieved_hz': samples / plant[summary.WALL_S] if plant[summary.WALL_S] > 0 else 0.0,
        'jitter_p99_ms': plant[summary.PERIOD_P99_MS] - h_ms,
        'worst_window_jitter_p99_ms': (
            max(w['period_p99_ms'] for w in windows) - h_ms if windows else math.nan
        ),
        'deadline_miss_fraction': plant[summary.DEADLINE_MISSES] / samples,
        'missing_force_fraction': plant[summary.MISSING_FORCES] / samples,
        'late_force_fraction': plant[summary.LATE_FORCES] / samples,
        'timing_messages': len(windows),
    }
    return result


# -------------------------------------------------------------------------------------- (d)


def compute(params_file: Path, work: Path, env: dict, samples: int) -> dict:
    """(d) in a child process (its own rclpy context and domain)."""
    run_dir = work / 'compute'
    run_dir.mkdir()
    _progress(f'(d) controller compute, {samples:,} samples: starting')
    with Children(run_dir, env) as children:
        children.start('compute', _worker_command('compute', params_file, f'--samples={samples}'))
        code = _wait_for(children, 'compute', START_TIMEOUT_S + samples * 5e-4, '(d) compute')
        if code != 0:
            raise RuntimeError(f'(d): exit {code}\n{children.tail("compute", 20)}')
        result = json.loads(children.out('compute').strip().splitlines()[-1])
    _progress('(d) controller compute: done')
    return result


# ---------------------------------------------------------------------------------- workers


def _ros_args(params_file: Path, overrides: list[str]) -> list[str]:
    args = ['--ros-args', '--params-file', str(params_file)]
    for override in overrides:
        args += ['-p', override]
    return args


class _StandIn:
    """A recorder stand-in: raw subscriptions to the run's topics, bytes kept, stamps counted
    at the end (the cost per message of the real recorder's callback, without the file)."""

    def __init__(self, node):
        from rcac_friction_ros.nodes import ros_topics

        self.received: dict[str, list[bytes]] = {}
        for topic, _ in _RECORDED:
            buffer = self.received.setdefault(topic, [])
            node.create_subscription(
                ros_topics.run_topic_class(topic),
                topic,
                buffer.append,
                ros_topics.DATA_QOS,
                raw=True,
            )

    def counts(self) -> dict:
        from rcac_friction_ros.interface.cdr import leading_time_ns

        result = {}
        for topic, per_sample in _RECORDED:
            messages = self.received[topic]
            entry = {'messages': len(messages)}
            if per_sample:  # a Header or a Time first
                stamps = [leading_time_ns(data) for data in messages]
                entry['samples'] = len(set(stamps))
                entry['duplicates'] = len(stamps) - len(set(stamps))
            result[topic] = entry
        return result


def _spin_until_signal(node, stop) -> None:
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not stop['set'] and node.context.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def _worker_init(params_file: Path, overrides: list[str]):
    """rclpy on its own signal handlers: SIGINT / SIGTERM set a flag, the loop ends."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = {'set': False}

    def handler(*_):
        stop['set'] = True

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    rclpy.init(
        args=_ros_args(params_file, overrides), signal_handler_options=SignalHandlerOptions.NO
    )
    return stop


def worker_standin(params_file: Path, overrides: list[str]) -> int:
    import rclpy

    stop = _worker_init(params_file, overrides)
    node = rclpy.create_node('recorder_standin')
    standin = _StandIn(node)
    try:
        _spin_until_signal(node, stop)
    finally:
        print(json.dumps(standin.counts()), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def worker_monitor(params_file: Path, overrides: list[str]) -> int:
    """Print every /plant/timing message as one JSON line (field names of the plant)."""
    import rclpy
    from std_msgs.msg import Float64MultiArray

    from rcac_friction_ros.interface import topics as run_topics
    from rcac_friction_ros.interface.layouts import TIMING_FIELDS
    from rcac_friction_ros.nodes import ros_topics

    stop = _worker_init(params_file, overrides)
    node = rclpy.create_node('bench_timing_monitor')

    def on_timing(msg: Float64MultiArray) -> None:
        print(json.dumps(dict(zip(TIMING_FIELDS, msg.data, strict=False))), flush=True)

    node.create_subscription(Float64MultiArray, run_topics.TIMING, on_timing, ros_topics.DATA_QOS)
    try:
        _spin_until_signal(node, stop)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _stats_us(samples_ns: np.ndarray) -> dict:
    return {
        'mean_us': float(samples_ns.mean()) / 1e3,
        'p50_us': float(np.percentile(samples_ns, 50)) / 1e3,
        'p99_us': float(np.percentile(samples_ns, 99)) / 1e3,
        'max_us': float(samples_ns.max()) / 1e3,
    }


class _NoPublish:
    def publish(self, msg) -> None:
        pass

    def get_subscription_count(self) -> int:
        return 0


def worker_compute(params_file: Path, samples: int) -> int:
    """(d): the controller's per-sample cost in-process, fed the offline run's own signals."""
    import rclpy
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from rcac_friction_ros.core import loop
    from rcac_friction_ros.core.engine import build_controller, simulate
    from rcac_friction_ros.nodes import sim_clock
    from rcac_friction_ros.nodes.controller_node import ControllerNode
    from rcac_friction_ros.scenarios import load_scenario

    scenario = load_scenario(params_file)
    h = scenario.plant.sample_period_s
    offline = simulate(scenario, duration_s=samples * h)
    command = offline.command_m
    positions = offline.positions_m
    period_ns = loop.sample_period_ns(h)
    clock = time.perf_counter_ns

    controller = build_controller(scenario)
    controller.step(0.0, 0.0)
    controller.reset()
    step_ns = np.empty(samples, dtype=np.int64)
    z = (command - positions[:, -1]).tolist()
    w = command.tolist()
    for k in range(samples):
        t0 = clock()
        controller.step(z[k], w[k])
        step_ns[k] = clock() - t0

    rclpy.init(args=_ros_args(params_file, ['mode:=realtime', f'duration_s:={samples * h}']))
    results = {'samples': samples, 'order': scenario.controller.order}
    results['rcac_step'] = _stats_us(step_ns)
    try:
        for label, stub in (('callback_no_publish', True), ('callback_with_publish', False)):
            node = ControllerNode()
            if stub:  # the node's publishers (private): keep the conversion, skip rmw
                node._force_pub = node._adaptation_pub = _NoPublish()
            raw = _takes_bytes(node)
            references, measurements = [], []
            for k in range(samples):
                reference = PointStamped()
                reference.header.stamp = sim_clock.stamp_at(k, period_ns)
                reference.point.x = float(command[k])
                measurement = JointState(name=['mass_1'], position=[float(positions[k, 0])])
                measurement.header.stamp = reference.header.stamp
                references.append(serialize_message(reference) if raw else reference)
                measurements.append(serialize_message(measurement))
            # a typed subscription gets a message object: its decoding (rclpy's, before the
            # callback) is timed too, as deserialize_message of the same bytes
            decode = (
                (lambda data: data)
                if raw
                else (lambda data: deserialize_message(data, JointState))
            )
            callback_ns = np.empty(samples, dtype=np.int64)
            on_reference, on_measurement = node._on_reference, node._on_measurement
            for k in range(min(WARM_UP_SAMPLES, samples)):  # first calls, caches
                on_reference(references[k])
                on_measurement(decode(measurements[k]))
            node._controller.reset()
            # the prepared messages are many objects: keep the collector out of the timing
            gc.collect()
            gc.disable()
            try:
                for k in range(samples):
                    on_reference(references[k])
                    t0 = clock()
                    on_measurement(decode(measurements[k]))
                    callback_ns[k] = clock() - t0
            finally:
                gc.enable()
            results[label] = _stats_us(callback_ns)
            results[label]['raw_messages'] = raw
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
    timer = np.empty(10000, dtype=np.int64)
    for i in range(timer.size):
        t0 = clock()
        timer[i] = clock() - t0
    results['timer_overhead_us'] = float(timer.mean()) / 1e3
    print(json.dumps(results), flush=True)
    return 0


def _takes_bytes(node) -> bool:
    """Whether the controller's measurement subscription is raw (CDR bytes in the callback)."""
    for subscription in node.subscriptions:
        if subscription.topic_name.endswith('measurement'):
            return bool(getattr(subscription, 'raw', False))
    return False


# ----------------------------------------------------------------------------------- domain


def _free_domain(first: int) -> int:
    """The first ROS domain from ``first`` (1..101) on which no node answers within 1 s."""
    import rclpy
    import rclpy.context
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    for attempt in range(20):
        domain_id = 1 + (first - 1 + 37 * attempt) % 101
        context = rclpy.context.Context()
        rclpy.init(
            context=context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO
        )
        try:
            node = rclpy.create_node('bench_domain_probe', context=context)
            executor = EventsExecutor(context=context)
            executor.add_node(node)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.1)
            others = [n for n, _ in node.get_node_names_and_namespaces() if n != node.get_name()]
            executor.remove_node(node)
            executor.shutdown()
            node.destroy_node()
        finally:
            rclpy.shutdown(context=context)
        if not others:
            return domain_id
        _progress(f'domain {domain_id} is in use ({len(others)} nodes), trying another')
    raise RuntimeError('no free ROS domain found')


# ----------------------------------------------------------------------------------- report


def _verdict(passed: bool) -> str:
    return 'PASS' if passed else 'FAIL'


def _rows(report: dict) -> list[tuple[str, str, str, str]]:
    rows = []
    a = report.get('lockstep_processes')
    if a:
        rate = a['plant'][summary.STEPS_PER_S]
        recorder = a['recorder']
        rows.append(
            (
                f'(a) lockstep, 4 processes ({recorder["kind"]})',
                f'{rate:,.0f} steps/s',
                f'>= {TARGET_LOCKSTEP_PROCESSES:,.0f}',
                _verdict(rate >= TARGET_LOCKSTEP_PROCESSES),
            )
        )
        rows.append(_drops_row('    recorder drops', recorder))
        rows.append(
            _cpu_row(
                '    CPU per sample, 4 processes',
                (a.get('cpu') or {}).get('ms_per_sample'),
                target=False,
            )
        )
    b = report.get('lockstep_composed')
    if b:
        rate = b['plant'][summary.STEPS_PER_S]
        rows.append(
            (
                f'(b) lockstep, composed + recorder ({b["recorder"]["kind"]})',
                f'{rate:,.0f} steps/s',
                f'>= {TARGET_LOCKSTEP_COMPOSED:,.0f}',
                _verdict(rate >= TARGET_LOCKSTEP_COMPOSED),
            )
        )
        rows.append(_drops_row('    recorder drops', b['recorder']))
        rows.append(
            _cpu_row(
                '    CPU per sample, 2 processes',
                (b.get('cpu') or {}).get('ms_per_sample'),
                target=False,
            )
        )
    c = report.get('realtime')
    if c:
        derived, plant = c['derived'], c['plant']
        median = c.get('median', {})
        runs = c.get('runs', 1)
        setup = Setup(**c['setup'])
        rows.append(
            (
                f'(c) realtime {c["duration_s"]:g} s, {setup.label()}, median of {runs}: rate',
                f'{median.get("achieved_hz", derived["achieved_hz"]):,.1f} Hz',
                '1,000',
                '',
            )
        )
        if setup.busy_loops:
            statuses = c.get('exit_statuses', [c['exit_status']])
            fault = (plant.get(summary.FAULT) or {}).get('detail', '')
            rows.append(('    exit statuses', ', '.join(map(str, statuses)), '0 or 4', ''))
            if fault:
                rows.append(('    the plant says', fault[:60], '', ''))
        rows.append(_cpu_row('    CPU per sample, all processes', median.get('cpu_ms_per_sample')))
        rows.append(
            (
                '    period p50 / p99 / max (median run)',
                f'{plant[summary.PERIOD_P50_MS]:.3f} / {plant[summary.PERIOD_P99_MS]:.3f} / '
                f'{plant[summary.PERIOD_MAX_MS]:.2f} ms',
                '',
                '',
            )
        )
        jitter = median.get('jitter_p99_ms', derived['jitter_p99_ms'])
        rows.append(
            (
                '    jitter p99 (period p99 - h)',
                f'{jitter:.3f} ms',
                f'<= {TARGET_JITTER_P99_MS:g} ms',
                _verdict(jitter <= TARGET_JITTER_P99_MS),
            )
        )
        rows.append(
            (
                '    worst 1 s window jitter p99',
                f'{median.get("worst_window_jitter_p99_ms", math.nan):.3f} ms',
                '',
                '',
            )
        )
        strict = setup.delay or setup.rt_priority
        late_target = (
            TARGET_MISSING_FORCE_FRACTION_STRICT if strict else TARGET_MISSING_FORCE_FRACTION
        )
        if setup.busy_loops:
            late_target = TARGET_BUSY_LATE_FRACTION
        for key, label, target in (
            ('deadline_miss_fraction', '    plant deadline misses', TARGET_DEADLINE_MISS_FRACTION),
            ('missing_force_fraction', '    late or missing forces', late_target),
        ):
            fraction = median.get(key, derived[key])
            rows.append(
                (
                    label,
                    f'{fraction * 100:.2f} %',
                    f'<= {target * 100:g} %',
                    _verdict(fraction <= target),
                )
            )
        rows.append(_drops_row(f'    recorder drops ({c["recorder"]["kind"]})', c['recorder']))
        rms = median.get('rms_z_over_amplitude', math.nan)
        rows.append(
            (
                '    RMS z / A, last period',
                f'{rms:.2e}',
                f'<= {TARGET_RMS_Z_OVER_A:g}',
                _verdict(rms <= TARGET_RMS_Z_OVER_A),
            )
        )
    d = report.get('compute')
    if d:
        for key, label, target in (
            ('rcac_step', 'RcacController.step', False),
            ('callback_no_publish', 'decode + callback, no publish', True),
            ('callback_with_publish', 'decode + callback + publish', False),
        ):
            stats = d[key]
            rows.append(
                (
                    f'(d) n_c={d["order"]} {label} p50 / p99',
                    f'{stats["p50_us"]:.1f} / {stats["p99_us"]:.1f} us',
                    f'<= {TARGET_COMPUTE_P99_US:g} us' if target else '',
                    _verdict(stats['p99_us'] <= TARGET_COMPUTE_P99_US) if target else '',
                )
            )
    return rows


def _cpu_row(label: str, ms: float | None, target: bool = True) -> tuple[str, str, str, str]:
    if ms is None or math.isnan(ms):
        return (label, 'no window', '', '')
    if not target:
        return (label, f'{ms:.3f} ms', '', '')
    return (
        label,
        f'{ms:.3f} ms',
        f'<= {TARGET_CPU_MS_PER_SAMPLE:g} ms',
        _verdict(ms <= TARGET_CPU_MS_PER_SAMPLE),
    )


def _print_cpu(label: str, cpu: dict | None) -> None:
    """Where the CPU of one sample goes: per process and the busiest threads (ms)."""
    if not cpu:
        return
    processes = ', '.join(f'{name} {ms:.3f}' for name, ms in cpu['per_process_ms'].items())
    threads = ', '.join(f'{name} {ms:.3f}' for name, ms in cpu['top_threads_ms'].items())
    print(f'{label}: CPU ms per sample over {cpu["samples"]} samples: {processes}')
    print(f'    threads: {threads}')


def _drops_row(label: str, recorder: dict) -> tuple[str, str, str, str]:
    if not recorder.get('ok'):
        return (label, 'no result', '0', 'FAIL')
    missing = recorder['missing']
    text = f'{missing} missing, {recorder["duplicates"]} dup. of {recorder["messages"]:,}'
    return (label, text, '0', _verdict(missing == 0))


def _print_report(report: dict) -> None:
    machine = report['machine']
    print(
        f'\nROS 2 nodes, {report["scenario"]}; {machine["cpu"]}, {machine["cpus"]} '
        f'CPUs, python {machine["python"]}, domain {report["domain_id"]}'
    )
    share = print_load(machine)
    if share is not None and share > 0.25:
        print('WARNING: the machine was busy; numbers are pessimistic')
    if report['quick']:
        print('QUICK run: short durations, numbers are indicative only')
    rows = _rows(report)
    width = max(len(row[0]) for row in rows) + 2
    value_width = max(len(row[1]) for row in rows) + 2
    print(f'\n{"measurement":<{width}}{"value":>{value_width}}  {"target":<12}result')
    for name, value, target, verdict in rows:
        print(f'{name:<{width}}{value:>{value_width}}  {target:<12}{verdict}')
    for key in ('lockstep_processes', 'lockstep_composed'):
        entry = report.get(key)
        if entry:
            plant = entry['plant']
            print(
                f'{key}: {plant[summary.SAMPLES]} samples, first step after '
                f'{plant[summary.FIRST_STEP_S]:.2f} s, {plant[summary.WALL_S]:.2f} s in all; '
                f'force timeouts {plant[summary.FORCE_TIMEOUTS]}, stray forces '
                f'{plant[summary.STRAY_FORCES]}'
            )
    _print_cpu('(a) lockstep', (report.get('lockstep_processes') or {}).get('cpu'))
    _print_cpu('(b) lockstep, composed', (report.get('lockstep_composed') or {}).get('cpu'))
    _print_cpu('(c) realtime, median run', (report.get('realtime') or {}).get('cpu'))
    for index, run in enumerate(report.get('realtime_runs') or []):
        cpu = (run.get('cpu') or {}).get('ms_per_sample', math.nan)
        rms = (run.get('convergence') or {}).get('rms_z_over_amplitude_last_period')
        derived = run['derived']
        print(
            f'(c) run {index + 1}: CPU {cpu:.3f} ms/sample, jitter p99 '
            f'{derived["jitter_p99_ms"]:.3f} ms, deadline misses '
            f'{derived["deadline_miss_fraction"] * 100:.2f} %, missing forces '
            f'{derived["missing_force_fraction"] * 100:.2f} %, RMS z / A '
            + ('-' if rms is None else f'{rms:.2e}')
        )
    error = (report.get('lockstep_processes') or {}).get('mcap_recorder_error')
    if error:
        print(f'mcap_recorder did not give a result, the stand-in was used: {error}')


# ------------------------------------------------------------------------------------- main


def _parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='short runs (about 2 min)')
    parser.add_argument('--json', type=Path, metavar='FILE', help='also write results as JSON')
    parser.add_argument(
        '--only', default='abcd', help='which measurements, e.g. "ab" (default: abcd)'
    )
    parser.add_argument(
        '--recorder',
        choices=('auto', 'mcap', 'standin'),
        default='auto',
        help='auto: mcap_recorder if installed (stand-in if it fails); default auto',
    )
    parser.add_argument(
        '--domain-id', type=int, help='ROS_DOMAIN_ID (1..101); default: a free one'
    )
    parser.add_argument(
        '--scenario',
        default=SCENARIO,
        help=f'scenario name or file (default {SCENARIO}; the targets are for it)',
    )
    parser.add_argument(
        '--layout',
        choices=('composed', 'processes'),
        default='composed',
        help='(c): the loop composed in one process (default, the realtime default of '
        'run_experiment.sh) or one process per node',
    )
    parser.add_argument(
        '--rt-priority',
        type=int,
        default=0,
        metavar='N',
        help="(c): --rt-priority N of the loop's processes (default 0: the normal scheduler)",
    )
    parser.add_argument(
        '--delay',
        type=int,
        choices=(0, 1),
        default=0,
        help='(c): loop.actuation_delay_samples (default 0)',
    )
    parser.add_argument(
        '--busy-loops',
        type=int,
        default=0,
        metavar='N',
        help='(c): N busy loops beside the run, the overload budget on (default 0)',
    )
    parser.add_argument(
        '--runs',
        type=int,
        default=3,
        metavar='N',
        help='(c): realtime runs of 60 s; the median is reported (default 3; --quick: 1)',
    )
    parser.add_argument('--keep-logs', action='store_true', help='keep the temporary directory')
    parser.add_argument('--worker', help=argparse.SUPPRESS)
    parser.add_argument('--params-file', type=Path, help=argparse.SUPPRESS)
    parser.add_argument('--samples', type=int, default=100_000, help=argparse.SUPPRESS)
    parser.add_argument(
        '-p', dest='overrides', action='append', default=[], help=argparse.SUPPRESS
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = _parse_args(argv)
    if args.worker:
        workers = {
            'standin': lambda: worker_standin(args.params_file, args.overrides),
            'monitor': lambda: worker_monitor(args.params_file, args.overrides),
            'compute': lambda: worker_compute(args.params_file, args.samples),
        }
        return workers[args.worker]()

    from rcac_friction_ros.scenarios import resolve_scenario

    def on_sigterm(*_):
        raise KeyboardInterrupt  # run the finally blocks: children stopped, files removed

    signal.signal(signal.SIGTERM, on_sigterm)
    params_file = resolve_scenario(args.scenario)
    quick = args.quick
    work = Path(tempfile.mkdtemp(prefix='bench_ros_'))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ['ROS_LOG_DIR'] = str(work / 'ros_log')
    os.environ.pop('ROS_LOCALHOST_ONLY', None)
    report = {
        'quick': quick,
        'scenario': str(args.scenario),
        'machine': {
            'cpu': cpu_name(),
            'cpus': os.cpu_count(),
            'python': platform.python_version(),
        },
    }
    watch = LoadWatch()
    try:
        if args.domain_id is not None:
            domain_id = args.domain_id
        else:
            domain_id = _free_domain(1 + (os.getpid() * 13) % 101)
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
        report['domain_id'] = domain_id
        env = dict(os.environ)
        _progress(f'domain {domain_id}, logs in {work}')
        if 'a' in args.only:
            report['lockstep_processes'] = lockstep_processes(
                params_file, work, env, 5.0 if quick else 10.0, args.recorder
            )
        if 'b' in args.only:
            report['lockstep_composed'] = lockstep_processes(
                params_file, work, env, 10.0 if quick else 30.0, args.recorder, 'composed'
            )
        if 'c' in args.only:
            kind = _recorder_kind(args.recorder)
            setup = Setup(args.layout, args.rt_priority, args.delay, args.busy_loops)
            failed = (report.get('lockstep_processes') or {}).get('mcap_recorder_error')
            if kind == 'mcap' and failed and args.recorder == 'auto':
                kind = 'standin'
            runs = [
                realtime_processes(params_file, work, env, 30.0 if quick else 60.0, kind, setup)
                for _ in range(1 if quick else args.runs)
            ]
            report['realtime'] = realtime_median(runs)
            report['realtime_runs'] = runs
        if 'd' in args.only:
            report['compute'] = compute(params_file, work, env, 20_000 if quick else 100_000)
    except KeyboardInterrupt:
        _progress('interrupted: children stopped')
        return 130
    finally:
        if args.keep_logs:
            _progress(f'logs kept in {work}')
        else:
            shutil.rmtree(work, ignore_errors=True)
    report['machine'].update(watch.finish())
    _print_report(report)
    if args.json is not None:
        args.json.write_text(json.dumps(report, indent=2) + '\n', encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
