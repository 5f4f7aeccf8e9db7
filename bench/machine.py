"""Facts about the machine a benchmark ran on: CPU name, CPU-seconds used (Linux /proc)."""

from __future__ import annotations

import os
import platform
import resource
from pathlib import Path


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
