"""The nodes' spin loops: one EventsExecutor, the nodes' own ticks, and how a loop stops.

A loop ends on a stop signal (SIGINT, SIGTERM, SIGHUP: nodes/startup.py sets the stop
request), when the supervisor that started the node is gone (:class:`SupervisorWatch`), or
when the context shuts down; the node then finishes its work with rclpy still up.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Mapping, Sequence

from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from . import startup

SUPERVISOR_ENV = 'RCAC_SUPERVISOR_PID'
SUPERVISOR_CHECK_S = 0.25


def _process_start_ticks(pid: int) -> str | None:
    """The start time of process ``pid`` (Linux /proc), to tell it from a reused pid."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii', errors='replace') as stat:
            return stat.read().rpartition(')')[2].split()[19]
    except (OSError, IndexError):
        return None


class SupervisorWatch:
    """Whether the process that started this node (``RCAC_SUPERVISOR_PID``, set by
    scripts/run_experiment.sh) is still alive: a node outlives no supervisor, whatever killed
    it (SIGKILL included). Without the variable nothing is watched."""

    def __init__(self, environ: Mapping[str, str] = os.environ):
        text = environ.get(SUPERVISOR_ENV, '')
        self.pid = int(text) if text.isdigit() and int(text) > 1 else None
        self._start = None if self.pid is None else _process_start_ticks(self.pid)
        self._next_check_s = -math.inf

    def gone(self) -> bool:
        if self.pid is None:
            return False
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            pass  # alive, someone else's
        start = _process_start_ticks(self.pid)
        return self._start is not None and start != self._start

    def stop_if_gone(self, logger) -> bool:
        """Called as often as convenient, looks every SUPERVISOR_CHECK_S: when the supervisor
        is gone, request the stop a signal requests (``startup.stop_requested``)."""
        now = time.monotonic()
        if self.pid is None or now < self._next_check_s:
            return False
        self._next_check_s = now + SUPERVISOR_CHECK_S
        if not self.gone():
            return False
        logger.warning(f'supervisor (pid {self.pid}) is gone: shutting down as on SIGTERM')
        self.pid = None
        startup.STOP.set()
        return True


def shutdown_flag(context) -> list[bool]:
    """``[True]`` once ``context`` shuts down (a one-element list set by its shutdown
    callback): a loop reads it per iteration instead of ``Context.ok()``, which takes a lock
    and calls into C."""
    flag = [not context.ok()]
    context.on_shutdown(lambda: flag.__setitem__(0, True))
    return flag


class Deadline:
    """A wall-clock (monotonic) deadline for waits that must not follow sim time."""

    def __init__(self, duration_s: float):
        self.start_s = time.monotonic()
        self.duration_s = duration_s

    def restart(self, duration_s: float) -> None:
        """From now, ``duration_s`` long (a new wait without a new object)."""
        self.start_s = time.monotonic()
        self.duration_s = duration_s

    def elapsed_s(self) -> float:
        return time.monotonic() - self.start_s

    def remaining_s(self) -> float:
        return self.duration_s - self.elapsed_s()

    def expired(self) -> bool:
        return self.remaining_s() <= 0.0


MAX_SPIN_WAIT_S = 0.25  # signals (handled in Python) and the supervisor: seen this late at most


def spin_nodes_until(
    nodes: Sequence[Node],
    until: Callable[[], bool] | None = None,
    ticks: Sequence[Callable[[], float]] = (),
    timeout_sec: float = 0.1,
) -> None:
    """Spin ``nodes`` (one context) on ONE EventsExecutor until ``until()`` or shutdown.

    ``EventsExecutor.spin()`` never returns and ignores signals, so this is a loop of
    ``spin_once``. The nodes' own deadlines (discovery, force timeout, realtime samples) live in
    their ticks: every tick runs before the first ``spin_once`` and returns how long (s) its
    node can go without it; it runs again once that time has passed, and no spin waits beyond
    it (``timeout_sec`` without ticks). Callbacks never make a tick due earlier, so a tick's
    timeout must hold whatever arrives meanwhile; ticks do not run after every message, which
    keeps several nodes composed in one process (:meth:`tick` of each) cheap. ``until()`` is
    checked after every ``spin_once``, and so is ``startup.stop_requested`` (SIGINT, SIGTERM,
    SIGHUP under ``node_main.run_node``, or the supervisor gone): the loop then ends and the node
    finishes with rclpy still up. A context shut down by others ends it too (``spin_once``
    may raise ExternalShutdownException, which ``node_main.run_node`` treats as a clean exit). No
    spin waits beyond MAX_SPIN_WAIT_S, so a signal is seen within it.

    Raises
    ------
    ValueError
        When ``nodes`` is empty or the nodes are on different contexts.
    """
    if not nodes:
        raise ValueError('spin_nodes_until: no nodes')
    context = nodes[0].context
    if any(node.context is not context for node in nodes):
        raise ValueError('spin_nodes_until: the nodes must share one context')
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    ticks = tuple(ticks)
    due_s = [-math.inf] * len(ticks)  # monotonic time at which each tick runs next
    next_due_s = -math.inf if ticks else math.inf
    shut_down = shutdown_flag(context)
    stop_requested = startup.STOP.is_set
    monotonic = time.monotonic
    watch = SupervisorWatch()
    logger = nodes[0].get_logger()
    try:
        while not (shut_down[0] or stop_requested() or (until is not None and until())):
            now = monotonic()
            if now >= next_due_s:
                ran = False
                for index, tick in enumerate(ticks):
                    if now >= due_s[index]:
                        if ran:  # what the tick before published reaches this process first
                            executor.spin_once(timeout_sec=0.0)
                        wait_s = max(0.0, tick())
                        due_s[index] = monotonic() + wait_s
                        ran = True
                next_due_s = min(due_s, default=math.inf)
            watch.stop_if_gone(logger)
            # from the time now, not the pass's start: the ticks may have taken a while
            wait_s = timeout_sec if not ticks else next_due_s - monotonic()
            executor.spin_once(timeout_sec=min(MAX_SPIN_WAIT_S, max(0.0, wait_s)))
    finally:
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown()


def spin_until_shutdown(
    node: Node,
    until: Callable[[], bool] | None = None,
    tick: Callable[[], float] | None = None,
    timeout_sec: float = 0.1,
) -> None:
    """Spin one ``node`` until ``until()`` holds or the context shuts down.

    ``tick()``, when given, runs first and then whenever the timeout it returned (s) has passed;
    see :func:`spin_nodes_until`.
    """
    spin_nodes_until([node], until, () if tick is None else (tick,), timeout_sec)


def sleep_until(deadline_s: float, spin_s: float = 0.0) -> None:
    """Wait until the monotonic time ``deadline_s``: sleep, then the last ``spin_s`` busy
    (a timed sleep ends 50-300 us late on a VM; the spin costs that much CPU instead)."""
    remaining_s = deadline_s - time.monotonic() - spin_s
    if remaining_s > 0.0:
        time.sleep(remaining_s)
    monotonic = time.monotonic
    while monotonic() < deadline_s:
        pass


SERVICE_PERIOD_S = 0.1  # a polled loop spins its executor (services, events) this often
SERVICE_SPINS = 2  # ... for at most this many callbacks each time (about 0.1 ms each)


def spin_polled(
    node: Node,
    step: Callable[[], float],
    until: Callable[[], bool] | None = None,
    spin_s: float = 0.0,
) -> None:
    """Run ``node`` from a loop of ``step()`` calls instead of waiting in the executor.

    For a node that takes its inputs from :class:`RawInbox` es at times of its own choosing
    (the realtime plant at each deadline, the command every few ms). ``step()`` returns the
    time (s) until it is to run again; the thread sleeps meanwhile (:func:`sleep_until`, the
    last ``spin_s`` busy), never longer than MAX_SPIN_WAIT_S. Every SERVICE_PERIOD_S the
    executor runs the node's callbacks without waiting (services, rare subscriptions), at
    most SERVICE_SPINS of them. Stops on ``until()``, ``startup.stop_requested`` (signals, the
    supervisor gone) or a context shut down, as :func:`spin_nodes_until` does.
    """
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    shut_down = shutdown_flag(node.context)
    stop_requested = startup.STOP.is_set
    monotonic = time.monotonic
    watch = SupervisorWatch()
    logger = node.get_logger()
    service_due_s = -math.inf
    try:
        while not (shut_down[0] or stop_requested() or (until is not None and until())):
            wait_s = step()
            now = monotonic()
            if now >= service_due_s:
                service_due_s = now + SERVICE_PERIOD_S
                for _ in range(SERVICE_SPINS):
                    executor.spin_once(timeout_sec=0.0)
                watch.stop_if_gone(logger)
                if until is not None and until():
                    break
            if wait_s > 0.0:
                sleep_until(now + min(wait_s, MAX_SPIN_WAIT_S), spin_s)
    finally:
        executor.remove_node(node)
        executor.shutdown()
