"""The nodes' console-script entry points: stop handlers first, then the heavy imports.

A node process spends its first seconds importing rclpy and numba, then initialising rclpy,
declaring its parameters and compiling (or loading from numba's cache) its kernels. A signal
in any of these moments must end it cleanly: exit 0, no traceback, nothing left behind. So the
console scripts (setup.py) point here, and this module imports nothing but the standard
library: the stop handlers are installed before anything else of the package is imported.

- While the heavy imports run, and while a node compiles its kernels (:func:`interruptible`,
  used by ``node_main.compile_kernels``), SIGINT, SIGTERM and SIGHUP raise
  :class:`StopBeforeStart`: the work is abandoned at once (a cold numba compile takes up to a
  minute) and the process exits 0. A signal that lands in importlib's weakref callback, where
  an exception would only be printed, raises at the next call instead.
- Everywhere else (rclpy.init, the constructor's other steps, the run) a signal only sets the
  stop request (:func:`stop_requested`), which ``node_main.run_node`` and the spin loops read: a
  node whose stop was requested before its run exits 0 without starting it, a running node
  finishes its work (the plant's summary, the recorder's file) with rclpy still up.

``plant_simulator --help`` (or ``-h``, before any ``--ros-args``) prints the node's purpose
and parameters without starting ROS (:func:`wants_help`); after ``--ros-args`` it is ROS's
own. Not covered: the few tens of milliseconds between the exec and this module (the
interpreter starts, the ROS wheels' bootstrapper re-executes it); a signal there has its
default effect, before the process has opened anything.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

STARTED_S = time.monotonic()  # this module's import: the fallback for the process's age

STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ('SIGINT', 'SIGTERM', 'SIGHUP') if hasattr(signal, name)
)
STOP = threading.Event()
"""Set by the first stop signal (or by the supervisor watch of nodes/spinning.py)."""

_interruptible = [False]  # whether a stop signal raises StopBeforeStart now


class StopBeforeStart(BaseException):
    """A stop signal during start-up (imports, kernel compile): the node is not started.

    A BaseException, as KeyboardInterrupt, so that no ``except Exception`` on the way (numba's
    compiler, the imports) takes it for an error of its own."""


def _swallows_exceptions(frame) -> bool:
    """Whether an exception raised in ``frame`` would be lost: the weakref callback of
    importlib's module locks, whose exceptions Python only prints ('Exception ignored in')."""
    code = None if frame is None else frame.f_code
    return code is not None and code.co_name == 'cb' and 'importlib' in code.co_filename


def _raise_at_next_call(name: str) -> None:
    """Raise :class:`StopBeforeStart` in the next function this thread calls outside such a
    callback (a one-shot trace function; only 'call' events, no line tracing)."""
    previous = sys.gettrace()

    def trace(frame, event, _arg):
        if not _interruptible[0]:  # the interruptible stretch ended first
            sys.settrace(previous)
        elif event == 'call' and not _swallows_exceptions(frame):
            sys.settrace(previous)
            _interruptible[0] = False
            raise StopBeforeStart(name)
        return None

    sys.settrace(trace)


def _on_stop_signal(number: int, frame) -> None:
    STOP.set()
    if not _interruptible[0]:
        return
    name = signal.Signals(number).name
    if _swallows_exceptions(frame):  # raised here it would be printed and lost
        _raise_at_next_call(name)
        return
    _interruptible[0] = False  # once: a second signal while unwinding only sets STOP
    raise StopBeforeStart(name)


def install_stop_handlers() -> None:
    """SIGINT, SIGTERM and SIGHUP (a closed terminal, a supervisor's hang-up) request the stop
    (idempotent; rclpy's own handlers must be off: ``SignalHandlerOptions.NO``). SIGINT is
    handled even where the parent ignores it (bash starts background jobs so)."""
    for number in STOP_SIGNALS:
        signal.signal(number, _on_stop_signal)


def stop_requested() -> bool:
    return STOP.is_set()


@contextmanager
def interruptible() -> Iterator[None]:
    """A stretch of start-up work a stop signal abandons: inside it the signal raises
    :class:`StopBeforeStart` (raised at once when the stop was requested before). Only for work
    that holds nothing a half-done step could leave behind (imports, numba compiles: numba
    writes its cache files whole or not at all)."""
    if STOP.is_set():
        raise StopBeforeStart('stop requested before')
    previous = _interruptible[0]
    _interruptible[0] = True
    try:
        yield
    finally:
        _interruptible[0] = previous


def process_age_s() -> float:
    """Seconds since this process started (Linux /proc; elsewhere since this module's import)."""
    try:
        with open('/proc/self/stat', encoding='ascii') as stat:
            start_ticks = int(stat.read().rpartition(')')[2].split()[19])
        start_s = start_ticks / os.sysconf('SC_CLK_TCK')
        return max(0.0, time.clock_gettime(time.CLOCK_BOOTTIME) - start_s)
    except (OSError, ValueError, IndexError, AttributeError):
        return time.monotonic() - STARTED_S


def wants_help(argv: Sequence[str]) -> bool:
    """Whether ``-h`` / ``--help`` comes before any ``--ros-args`` (after it: ROS's own)."""
    ours = list(argv)
    if '--ros-args' in ours:
        ours = ours[: ours.index('--ros-args')]
    return '-h' in ours or '--help' in ours


def _quiet_exit(executable: str, reason: str) -> int:
    print(f'{executable}: stopped during start-up ({reason}): exit 0', file=sys.stderr)
    return 0


def _start(module: str, executable: str) -> int:
    """Install the stop handlers, import ``nodes.<module>`` (or print its --help), run its
    ``main()``; the exit code."""
    install_stop_handlers()
    argv = sys.argv[1:]
    try:
        with interruptible():
            if wants_help(argv):
                from .parameter_docs import node_help

                sys.stdout.write(node_help(executable))
                return 0
            node_module = importlib.import_module(f'{__package__}.{module}')
    except StopBeforeStart as stop:
        return _quiet_exit(executable, str(stop))
    except BrokenPipeError:  # --help into a pager or head that closed early
        return 0
    return node_module.main()


def plant_simulator() -> int:
    """Console script ``plant_simulator`` (nodes/plant_node.py)."""
    return _start('plant_node', 'plant_simulator')


def rcac_controller() -> int:
    """Console script ``rcac_controller`` (nodes/controller_node.py)."""
    return _start('controller_node', 'rcac_controller')


def command_generator() -> int:
    """Console script ``command_generator`` (nodes/command_node.py)."""
    return _start('command_node', 'command_generator')


def mcap_recorder() -> int:
    """Console script ``mcap_recorder`` (nodes/recorder_node.py)."""
    return _start('recorder_node', 'mcap_recorder')


def mcap_replay() -> int:
    """Console script ``mcap_replay`` (nodes/replay_node.py)."""
    return _start('replay_node', 'mcap_replay')


def live_view() -> int:
    """Console script ``live_view`` (nodes/live_view_node.py)."""
    return _start('live_view_node', 'live_view')


def loop_container() -> int:
    """Console script ``loop_container`` (nodes/loop_container.py: plant, controller and
    command composed in one process)."""
    return _start('loop_container', 'loop_container')
