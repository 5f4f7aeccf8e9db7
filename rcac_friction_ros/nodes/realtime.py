"""Real-time scheduling of a node process: ``--rt-priority N`` (Linux; standard library only).

A loop node (plant, controller, command, or the composed ``loop_container``) started with
``--rt-priority N`` (before any ``--ros-args``):

1. :func:`request_fifo` puts the process under SCHED_FIFO at priority N *before* rclpy.init, so
   every thread the middleware creates afterwards (Fast DDS's receive, event and shared-memory
   threads) inherits it: a message wakes its receive thread ahead of every normal process.
2. While the node compiles its numba kernels (``node_main.compile_kernels``), the compiling thread
   runs under the normal scheduler (:func:`normal_scheduling`): a cold compile takes up to a
   minute of CPU and would otherwise keep a core from every normal process but the kernel's
   5 % real-time throttle (``/proc/sys/kernel/sched_rt_runtime_us``).
3. At the start of the run :func:`lock_memory` locks the process's pages (``mlockall``, current
   and future) and :func:`prefault` writes the loop's arrays once, so the loop takes no page
   fault.

Each step that the system refuses (no CAP_SYS_NICE or rtprio limit, no CAP_IPC_LOCK or a
memlock limit too small, not Linux) returns the reason; the node logs one warning and runs on
under the normal scheduler. Nothing here spins: every loop of the nodes blocks between samples,
so a SCHED_FIFO thread never holds a core it does not use.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager

OPTION = '--rt-priority'
PRIORITY_RANGE = (1, 99)
ALLOWED = f'{OPTION} N, N an integer {PRIORITY_RANGE[0]}..{PRIORITY_RANGE[1]}'

_MCL_CURRENT = 1  # sys/mman.h
_MCL_FUTURE = 2
_PR_SET_TIMERSLACK = 29  # linux/prctl.h
FINE_TIMER_SLACK_NS = 1_000
PAGE_BYTES = 4096


class PriorityOptionError(ValueError):
    """A malformed ``--rt-priority``; the message says what is allowed."""


def priority_from_argv(argv: Sequence[str]) -> int:
    """N of ``--rt-priority N`` (or ``--rt-priority=N``) before any ``--ros-args``; 0 without.

    Raises
    ------
    PriorityOptionError
        When the value is missing, not an integer, or outside 1..99.
    """
    ours = list(argv)
    if '--ros-args' in ours:
        ours = ours[: ours.index('--ros-args')]
    for index, word in enumerate(ours):
        if word == OPTION:
            text = ours[index + 1] if index + 1 < len(ours) else ''
        elif word.startswith(OPTION + '='):
            text = word[len(OPTION) + 1 :]
        else:
            continue
        try:
            priority = int(text)
        except ValueError:
            raise PriorityOptionError(f'{OPTION} {text!r}: allowed {ALLOWED}') from None
        if not PRIORITY_RANGE[0] <= priority <= PRIORITY_RANGE[1]:
            raise PriorityOptionError(f'{OPTION} {priority}: allowed {ALLOWED}')
        return priority
    return 0


def _thread_ids() -> list[int]:
    """Every thread of this process (Linux /proc; just this one elsewhere)."""
    try:
        return [int(name) for name in os.listdir('/proc/self/task')]
    except OSError:
        return [0]


def request_fifo(priority: int) -> str | None:
    """SCHED_FIFO at ``priority`` for every thread of this process, and so for every thread it
    creates later (a new thread inherits its creator's policy); None on success, else why not
    (nothing is changed then)."""
    if not hasattr(os, 'sched_setscheduler'):
        return 'SCHED_FIFO is not available on this platform'
    threads = _thread_ids()
    try:
        for thread in threads:
            os.sched_setscheduler(thread, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as error:
        for thread in threads:  # all or none
            try:
                os.sched_setscheduler(thread, os.SCHED_OTHER, os.sched_param(0))
            except OSError:
                pass
        return f'SCHED_FIFO {priority} refused ({error.strerror}): needs CAP_SYS_NICE or rtprio'
    return None


def fifo_priority() -> int:
    """This thread's SCHED_FIFO priority; 0 under another policy."""
    if not hasattr(os, 'sched_getscheduler') or os.sched_getscheduler(0) != os.SCHED_FIFO:
        return 0
    return os.sched_getparam(0).sched_priority


@contextmanager
def normal_scheduling() -> Iterator[None]:
    """This thread under SCHED_OTHER meanwhile, when it runs under SCHED_FIFO (a long
    compile must not hold a core from every normal process); restored after."""
    priority = fifo_priority()
    if priority:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    try:
        yield
    finally:
        if priority:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))


def _libc():
    return ctypes.CDLL(None, use_errno=True)


def lock_memory() -> str | None:
    """``mlockall(MCL_CURRENT | MCL_FUTURE)``: every page mapped now is faulted in and locked,
    and so is every page mapped from now on; None on success, else why not."""
    if not sys.platform.startswith('linux'):
        return 'mlockall is not available on this platform'
    try:
        libc = _libc()
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            return None
        errno = ctypes.get_errno()
    except (OSError, AttributeError) as error:
        return f'mlockall failed ({error})'
    return f'mlockall refused ({os.strerror(errno)}): needs CAP_IPC_LOCK or a larger memlock limit'


def prefault(arrays: Iterable) -> int:
    """Write every page of each numpy array once (its values are kept); the bytes touched."""
    touched = 0
    for array in arrays:
        flat = array.reshape(-1)
        if not flat.size:
            continue
        step = max(1, PAGE_BYTES // flat.itemsize)
        flat[::step] = flat[::step]
        touched += flat.nbytes
    return touched


def request_fine_timer_slack(slack_ns: int = FINE_TIMER_SLACK_NS) -> bool:
    """Linux: let this thread's timed waits end within ``slack_ns`` of their deadline.

    The kernel may end a timed wait up to the thread's timer slack late, 50 us by default,
    to batch wake-ups; the realtime loop waits for each sample's deadline. Returns False
    (nothing changed) where prctl is unavailable.
    """
    if not sys.platform.startswith('linux'):
        return False
    try:
        return _libc().prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(slack_ns), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False
