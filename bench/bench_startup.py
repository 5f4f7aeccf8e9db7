"""Start-up time of ``rcac-sim`` and of the ROS nodes (issue 11).

Prints, for this machine and its load, each time as the median (min-max) of N runs
(N = 5, ``--quick``: 3; the cold cache 3 and 1), against its target with PASS/FAIL:

1. ``rcac-sim --list``: wall time from spawning the console script to its exit (<= 0.3 s);
2. ``rcac-sim example_5_2 --duration 0.1`` with numba's cache warm (one run first warms it),
   spawn to exit (<= 1.0 s); and with a cold cache, a fresh ``NUMBA_CACHE_DIR`` each run
   (reported, no target: it compiles the engine's loop). For 1. and 2. also the process's
   CPU time (user + system), which depends less on the machine's load than its wall time;
3. every node's console script, with its kernels warm (one run first): the time from
   spawning the process to the moment an outside rclpy node (this process, a unique
   ``ROS_DOMAIN_ID``, ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) sees one of the node's own
   topic endpoints (a publisher or subscription other than /rosout and /parameter_events,
   of the node or of its ``<name>_inbox`` companion, which holds the raw subscriptions) in
   the graph: "ready to discover" (<= 1.5 s). The nodes create those endpoints after
   their kernels are loaded (core/kernels.py), while their name is in the graph from the
   ``Node`` constructor on, so the moment the name is seen and the node's own ``ready
   after`` log line (its wall-clock log stamp less the spawn time) are printed beside it.
   live_view has no topic endpoint before a Foxglove client subscribes: its moment is the
   first accepted connection to its WebSocket port once its name is in the graph.
   "discovery lag" is the seen time less the log line's: a few tens of ms below 0 when the
   graph shows the endpoints at once (the log line comes after them), up to about 2.5 s
   more when Fast DDS discovers the participant only at its next periodic announcement
   (every 3 s; a bare rclpy node shows the same).
   The graph is polled every 2 ms with a deadline; each node is stopped with SIGINT and gone
   from the graph before the next start;
4. the top 8 imports by cumulative time of ``python -X importtime`` (us) for the
   ``rcac-sim`` module (``--list``, and a 0.1 s run: what the run imports) and for each node
   module (its import).

Usage: ``python bench/bench_startup.py [--quick] [--json FILE]`` (about 2 min; --quick 1 min).
"""

from __future__ import annotations

import fcntl
import os
import platform
import random
import re
import resource
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import LoadWatch, bench_parser, cpu_name, finish, print_header  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
SCENARIO = 'example_5_2'
TARGET_LIST_S = 0.3
TARGET_SIM_S = 1.0
TARGET_NODE_S = 1.5
NODE_DEADLINE_S = 60.0  # a node whose endpoints are not in the graph by then failed
GONE_DEADLINE_S = 20.0  # a stopped node leaves the graph within this
POLL_S = 0.002
IMPORT_TOP = 8
STANDARD_TOPICS = {'/rosout', '/parameter_events'}
INBOX_SUFFIX = '_inbox'  # nodes/inboxes.py INBOX_SUFFIX (not imported: no numba here)
DOMAINS = range(60, 102)  # ROS_DOMAIN_ID values whose ports are safe on Linux (test/conftest.py)
_READY = re.compile(r'\[INFO\] \[(\d+\.\d+)\] \[[^]]+\]: ready after (\d+\.\d) s')

# (console script, module, node name, extra parameters); {tmp}, {run} and {port} filled in
NODES = (
    ('plant_simulator', 'plant_node', 'plant_simulator', ('discovery_timeout_s:=600.0',)),
    ('rcac_controller', 'controller_node', 'rcac_controller', ()),
    ('command_generator', 'command_node', 'command_generator', ()),
    ('mcap_recorder', 'recorder_node', 'mcap_recorder', ('output:={tmp}/recording_{run}',)),
    (
        'mcap_replay',
        'replay_node',
        'mcap_replay',
        ('bag:={tmp}/replay.mcap', 'wait_for_subscribers:=1', 'subscriber_wait_timeout_s:=600.0'),
    ),
    ('live_view', 'live_view_node', 'live_view', ('port:={port}',)),
)


def summary(values: list[float]) -> dict:
    return {
        'median': statistics.median(values),
        'min': min(values),
        'max': max(values),
        'each': values,
    }


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def wall_times(command: list[str], runs: int, env: dict | None = None) -> list[float]:
    """Wall time (s) of ``command`` from its spawn to its exit, ``runs`` times."""
    return [wall_and_cpu(command, env)[0] for _ in range(runs)]


def wall_and_cpu(command: list[str], env: dict | None = None) -> tuple[float, float]:
    """(wall time, CPU time user + system) of one run of ``command`` (s); the CPU time depends
    less on the machine's load than the wall time."""
    cpu_s, started_s = _children_cpu_s(), time.perf_counter()
    subprocess.run(command, env=env, check=True, capture_output=True)
    return time.perf_counter() - started_s, _children_cpu_s() - cpu_s


def timed(command: list[str], runs: int, env: dict | None = None) -> dict:
    """:func:`summary` of the wall times of ``runs`` runs, with the CPU times' as ``cpu``."""
    pairs = [wall_and_cpu(command, env) for _ in range(runs)]
    return {**summary([wall for wall, _ in pairs]), 'cpu': summary([cpu for _, cpu in pairs])}


def import_top(args: list[str], top: int = IMPORT_TOP) -> list[tuple[str, int]]:
    """(module, cumulative us) of the ``top`` slowest imports of ``python -X importtime ARGS``."""
    done = subprocess.run(
        [sys.executable, '-X', 'importtime', *args], capture_output=True, text=True, check=True
    )
    rows = []
    for line in done.stderr.splitlines():
        if line.startswith('import time:') and '|' in line:
            _, cumulative, name = line.split('|')
            if cumulative.strip().isdigit():
                rows.append((name.strip(), int(cumulative)))
    return sorted(rows, key=lambda row: -row[1])[:top]


def cli_times(runs: int, cold_runs: int) -> dict:
    sim = [str(BIN / 'rcac-sim'), SCENARIO, '--duration', '0.1']
    wall_times(sim, 1)  # warms the cache (the default one, core/_jit_cache.py)
    cold = []
    for _ in range(cold_runs):
        with tempfile.TemporaryDirectory(prefix='numba_cache_') as cache_dir:
            cold += wall_times(sim, 1, {**os.environ, 'NUMBA_CACHE_DIR': cache_dir})
    return {
        'list': timed([str(BIN / 'rcac-sim'), '--list'], runs),
        'sim_warm': timed(sim, runs),
        'sim_cold': summary(cold),
    }


def _lock_domain() -> tuple[int, object]:
    """A ROS domain ID nobody else uses now (the lock files of test/conftest.py), held."""
    candidates = list(DOMAINS)
    random.shuffle(candidates)
    for domain in candidates:
        lock = open(f'/tmp/rcac_friction_ros_domain_{domain}.lock', 'w')  # noqa: SIM115
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return domain, lock
    raise RuntimeError('no free ROS domain ID')


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def _own_endpoints(observer, name: str) -> bool:
    """Whether the graph shows a publisher or subscription on the own topics of node ``name``
    or of its inbox companion (``<name>_inbox``, nodes/inboxes.py: the raw subscriptions)."""
    for node in (name, name + INBOX_SUFFIX):
        try:
            publishers = observer.get_publisher_names_and_types_by_node(node, '/')
            subscriptions = observer.get_subscriber_names_and_types_by_node(node, '/')
        except Exception:  # rclpy's NodeNameNonExistentError: not discovered yet
            continue
        if any(topic not in STANDARD_TOPICS for topic, _ in publishers + subscriptions):
            return True
    return False


def _in_graph(observer, name: str) -> bool:
    return (name, '/') in observer.get_node_names_and_namespaces()


def _serving(port: int) -> bool:
    """Whether a TCP connection to ``127.0.0.1:port`` is accepted (live_view's WebSocket)."""
    try:
        socket.create_connection(('127.0.0.1', port), timeout=0.05).close()
    except OSError:
        return False
    return True


def _start_once(
    observer, command: list[str], name: str, env: dict, log: Path, port: int | None
) -> dict:
    """Spawn ``command``, poll the graph until its own endpoints show (``port``: until the
    node is in the graph and serves on that port), stop it; the times."""
    with log.open('wb') as output:
        spawned_wall_s = time.time()
        spawned_s = time.perf_counter()
        process = subprocess.Popen(command, env=env, stdout=output, stderr=subprocess.STDOUT)
    name_s = endpoints_s = None
    deadline_s = spawned_s + NODE_DEADLINE_S
    try:
        while time.perf_counter() < deadline_s and process.poll() is None:
            now_s = time.perf_counter() - spawned_s
            if name_s is None and _in_graph(observer, name):
                name_s = now_s
            if name_s is not None and (
                _serving(port) if port is not None else _own_endpoints(observer, name)
            ):
                endpoints_s = now_s
                break
            time.sleep(POLL_S)  # the poll period, not a synchronisation
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=GONE_DEADLINE_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    gone_by_s = time.perf_counter() + GONE_DEADLINE_S
    while _in_graph(observer, name) and time.perf_counter() < gone_by_s:
        time.sleep(POLL_S)
    if endpoints_s is None:
        raise RuntimeError(f'{name} never showed its endpoints: {log.read_text()[-2000:]}')
    ready = _READY.search(log.read_text(errors='replace'))
    ready_log_s = float(ready.group(1)) - spawned_wall_s if ready else None
    return {
        'discoverable_s': endpoints_s,
        'name_seen_s': name_s,
        'ready_log_s': ready_log_s,
        'ready_after_s': float(ready.group(2)) if ready else None,
        'discovery_lag_s': endpoints_s - ready_log_s if ready else None,
    }


def _replay_input(path: Path) -> None:
    from rcac_friction_ros.core.engine import simulate
    from rcac_friction_ros.recording.offline import write_result_to_mcap
    from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

    scenario = load_scenario(resolve_scenario(SCENARIO))
    write_result_to_mcap(simulate(scenario.with_duration(0.1)), path)


def node_times(runs: int, tmp: Path) -> dict:
    import rclpy

    domain, lock = _lock_domain()
    env = {
        **os.environ,
        'ROS_DOMAIN_ID': str(domain),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'ROS_LOG_DIR': str(tmp / 'ros_log'),
        'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
    }
    os.environ.update(
        {key: env[key] for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    )
    _replay_input(tmp / 'replay.mcap')
    scenario = REPO / 'config' / f'{SCENARIO}.yaml'
    rclpy.init()
    observer = rclpy.create_node('startup_bench_observer')
    results = {'domain_id': domain}
    try:
        for script, _module, name, extra in NODES:
            port = _free_port() if any('{port}' in value for value in extra) else None
            rows = []
            for run in range(runs + 1):  # run 0 warms the node's kernels
                overrides = [
                    value.format(tmp=tmp, run=f'{script}_{run}', port=port) for value in extra
                ]
                command = [str(BIN / script), '--ros-args', '--params-file', str(scenario)]
                for override in overrides:
                    command += ['-p', override]
                log = tmp / f'{script}_{run}.log'
                row = _start_once(observer, command, name, env, log, port)
                if run:
                    rows.append(row)
            results[script] = {
                key: summary([row[key] for row in rows])
                for key in rows[0]
                if all(row[key] is not None for row in rows)
            }
    finally:
        observer.destroy_node()
        rclpy.try_shutdown()
        lock.close()
    return results


def import_tops() -> dict:
    tops = {
        'rcac-sim --list': import_top(['-m', 'rcac_friction_ros.cli.sim', '--list']),
        f'rcac-sim {SCENARIO} --duration 0.1': import_top(
            ['-m', 'rcac_friction_ros.cli.sim', SCENARIO, '--duration', '0.1']
        ),
        'rclpy': import_top(['-c', 'import rclpy']),
    }
    for _script, module, _name, _extra in NODES:
        tops[f'nodes.{module}'] = import_top(['-c', f'import rcac_friction_ros.nodes.{module}'])
    return tops


def _line(label: str, times: dict, target_s: float | None = None) -> str:
    text = f'{label:<44}{times["median"]:>7.3f} s  ({times["min"]:.3f}-{times["max"]:.3f})'
    if target_s is not None:
        verdict = 'PASS' if times['median'] <= target_s else 'FAIL'
        text += f'  target <= {target_s:g} s: {verdict}'
    if 'cpu' in times:
        text += f'\n{"  CPU time (user + system)":<44}{times["cpu"]["median"]:>7.3f} s'
    return text


def _print_report(report: dict) -> None:
    print_header(report, 'fewer runs')
    cli = report['cli']
    print(f'\nwall time, spawn to exit, median (min-max) of {report["runs"]} runs')
    print(_line('rcac-sim --list', cli['list'], TARGET_LIST_S))
    print(_line(f'rcac-sim {SCENARIO} --duration 0.1, warm', cli['sim_warm'], TARGET_SIM_S))
    label = f'  the same, cold cache ({report["cold_runs"]} runs)'
    print(_line(label, cli['sim_cold']))
    nodes = report['nodes']
    print(
        f'\nnodes (kernels warm, domain {nodes["domain_id"]}): spawn to its own endpoints in an '
        f"outside node's graph, median (min-max) of {report['runs']} runs"
    )
    for script, *_ in NODES:
        times = nodes[script]
        print(_line(script, times['discoverable_s'], TARGET_NODE_S))
        print(_line('  name in the graph', times['name_seen_s']))
        if 'ready_log_s' in times:
            print(_line("  its 'ready after' log line", times['ready_log_s']))
            print(_line('  discovery lag (seen less ready)', times['discovery_lag_s']))
    for label, rows in report['imports'].items():
        print(f'\npython -X importtime, {label}: top {IMPORT_TOP}, cumulative us')
        for name, cumulative in rows:
            print(f'{cumulative:>12,}  {name}')


def main(argv: list[str] | None = None) -> int:
    parser = bench_parser(__doc__, 'fewer runs (~1 min)')
    args = parser.parse_args(argv)

    runs, cold_runs = (3, 1) if args.quick else (5, 3)
    report = {
        'quick': args.quick,
        'runs': runs,
        'cold_runs': cold_runs,
        'machine': {
            'cpu': cpu_name(),
            'cpus': os.cpu_count(),
            'python': platform.python_version(),
        },
    }
    watch = LoadWatch()
    report['cli'] = cli_times(runs, cold_runs)
    with tempfile.TemporaryDirectory(prefix='bench_startup_') as tmp:
        report['nodes'] = node_times(runs, Path(tmp))
    report['imports'] = import_tops()
    return finish(report, watch, _print_report, args.json)


if __name__ == '__main__':
    sys.exit(main())
