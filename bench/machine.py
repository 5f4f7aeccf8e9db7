"""Facts about the machine a benchmark ran on: CPU name, CPU-seconds used (Linux /proc), load."""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time
from pathlib import Path


def log(message: str) -> None:
    """A progress line on stderr (stdout keeps the results)."""
    print(message, file=sys.stderr, flush=True)


def cpu_seconds() -> tuple[float, float] | None:
    """(busy CPU-seconds of the whole machine, of this process and its children) so far."""
    try:
        fields = Path('/proc/stat').read_text().splitlines()[0].split()[1:]
    except OSError:
        return None
    ticks = os.sysconf('SC_CLK_TCK')
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(v) for v in fields[:8])
    machine = (user + nice + system + irq + softirq + steal) / ticks
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    mine = own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime
    return machine, mine


def cpu_name() -> str:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.partition(':')[2].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


class LoadWatch:
    """The machine's load over a benchmark: the load averages at its start and end, and the
    share of the CPUs other processes used meanwhile (from :func:`cpu_seconds`)."""

    def __init__(self):
        self.load_start = os.getloadavg()
        self._cpu_start = cpu_seconds()
        self._wall_start = time.perf_counter()

    def finish(self) -> dict:
        """``load_start``, ``load_end``, ``bench_wall_s`` and, where /proc tells,
        ``other_cpu_share`` (CPUs used on average by other processes)."""
        cpu_end, wall = cpu_seconds(), time.perf_counter() - self._wall_start
        result = {'load_start': self.load_start, 'load_end': os.getloadavg(), 'bench_wall_s': wall}
        if self._cpu_start is not None and cpu_end is not None:
            others = (cpu_end[0] - self._cpu_start[0]) - (cpu_end[1] - self._cpu_start[1])
            result['other_cpu_share'] = max(0.0, others) / wall
        return result


def print_load(machine: dict) -> float | None:
    """Print the load lines of a report's ``machine`` entry; the other processes' CPU share
    (None where unknown)."""
    print(
        'load average (1/5/15 min): start {:.2f} {:.2f} {:.2f}, end {:.2f} {:.2f} {:.2f}'.format(
            *machine['load_start'], *machine['load_end']
        )
    )
    share = machine.get('other_cpu_share')
    if share is not None:
        print(
            f'other processes used {share:.2f} CPUs on average during the '
            f'{machine["bench_wall_s"]:.0f} s run (of {machine["cpus"]})'
        )
    return share


def print_header(report: dict, quick_note: str = 'short durations') -> None:
    """The opening lines of a bench report: the machine, its load, a warning when others kept
    it busy, and whether this was a quick run."""
    machine = report['machine']
    versions = ''.join(
        f', {name} {machine[name]}' for name in ('numpy', 'numba') if name in machine
    )
    print(
        f'machine: {machine["cpu"]}, {machine["cpus"]} CPUs; python {machine["python"]}{versions}'
    )
    share = print_load(machine)
    busy = share if share is not None else machine['load_end'][0]
    if busy > 0.5 * machine['cpus'] - 0.5:
        print('WARNING: the machine was busy; numbers are pessimistic')
    if report['quick']:
        print(f'QUICK run: {quick_note}, numbers are indicative only')


def write_json(path, report: dict) -> None:
    """The report as JSON at ``path`` (a pathlib.Path), if one was given."""
    if path is not None:
        path.write_text(json.dumps(report, indent=2) + '\n', encoding='utf-8')


def bench_parser(doc: str, quick_help: str) -> argparse.ArgumentParser:
    """The arguments every bench takes: --quick (``quick_help`` says what it shortens) and
    --json FILE; the description is the first line of the bench's docstring ``doc``."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help=quick_help)
    parser.add_argument('--json', type=Path, metavar='FILE', help='also write results as JSON')
    return parser


def finish(report: dict, watch: LoadWatch, print_report, json_path) -> int:
    """Close the load watch into the report's machine entry, print the report, write it as
    JSON if asked; the exit status 0."""
    report['machine'].update(watch.finish())
    print_report(report)
    write_json(json_path, report)
    return 0


def machine_entry(**versions: str) -> dict:
    """A report's ``machine`` entry: the CPU, its count, Python's version and the given
    package versions (e.g. numpy=np.__version__)."""
    return {
        'cpu': cpu_name(),
        'cpus': os.cpu_count(),
        'python': platform.python_version(),
        **versions,
    }
