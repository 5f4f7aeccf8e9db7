"""The nodes' ``main()``: rclpy.init, build the node, run it, clean up, the exit status.

Also what a node does around its start and its run: the ``--rt-priority`` request before
rclpy.init, the kernel compile in its constructor, the ready line, the heap frozen before the
run (:func:`run_node`).
"""

from __future__ import annotations

import gc
import sys
import time
from collections.abc import Callable, Sequence

import rclpy
import rclpy.logging
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ..interface import exit_codes
from ..scenarios import ScenarioError
from . import realtime, startup
from .parameter_docs import node_help
from .parameter_spec import NodeParameterError

_rt_priority = [0]  # this process's --rt-priority (run_node), 0: none
_memory_locked = [False]


def rt_priority() -> int:
    """The ``--rt-priority`` this process was started with (0: none)."""
    return _rt_priority[0]


def request_rt_priority(name: str, argv: Sequence[str]) -> str | None:
    """``--rt-priority N`` in ``argv``: SCHED_FIFO N for this process, before rclpy.init
    (nodes/realtime.py); the warning to log when it was refused, else None.

    Raises
    ------
    realtime.PriorityOptionError
        On a malformed option (the caller logs it as a fatal line).
    """
    priority = realtime.priority_from_argv(argv)
    if not priority:
        return None
    refused = realtime.request_fifo(priority)
    if refused:
        return f'{realtime.OPTION} {priority}: {refused}; running on the normal scheduler'
    _rt_priority[0] = priority
    return None


def lock_for_the_run(node: Node, arrays: Sequence = ()) -> None:
    """At the start of a run under ``--rt-priority``: every thread of the process under
    SCHED_FIFO (again), its memory locked and the loop's ``arrays`` written once
    (nodes/realtime.py), once per process; one warning when refused. Without
    ``--rt-priority`` nothing is done."""
    if not _rt_priority[0] or _memory_locked[0]:
        return
    _memory_locked[0] = True
    # again for every thread: one created meanwhile by a thread under the normal scheduler
    # (the compile, realtime.normal_scheduling) has that one's policy
    realtime.request_fifo(_rt_priority[0])
    refused = realtime.lock_memory()
    if refused:
        node.get_logger().warning(f'{realtime.OPTION}: {refused}; running on without')
        return
    touched = realtime.prefault(arrays)
    node.get_logger().info(
        f'{realtime.OPTION} {_rt_priority[0]}: SCHED_FIFO, memory locked '
        f'({touched / 1e6:.1f} MB of loop arrays pre-faulted)'
    )


def init_or_report(name: str, args: Sequence[str] | None, **options) -> bool:
    """rclpy.init; False (one fatal line logged) when rcl refuses the arguments, e.g. a params
    file that does not exist or does not parse. An init that fails after a stop signal is a
    stop (one info line; :func:`run_node` exits 0)."""
    try:
        rclpy.init(args=args, **options)
    except Exception as error:  # RCLError: rcl's own message names the file
        text = ' '.join(str(error).split())
        logger = rclpy.logging.get_logger(name)
        if startup.stop_requested():
            logger.info(f'stopped during rclpy.init ({text})')
        else:
            logger.fatal(f'{name}: cannot start: {text}')
        return False
    return True


def compile_kernels(node: Node, compile_all: Callable[[], object]) -> float:
    """Run ``compile_all()``, which compiles (or loads from numba's cache) the node's kernels by
    calling each once; the seconds it took.

    Called in the constructor before the node creates its publishers and subscriptions, so its
    peers see it only once it is ready, and no sample waits for a compile. A stop signal
    meanwhile abandons the compile at once (nodes/startup.py: :class:`StopBeforeStart`, a cold
    compile takes up to a minute): the node is destroyed and :func:`run_node` exits 0.
    """
    started_s = time.monotonic()
    try:
        with startup.interruptible(), realtime.normal_scheduling():
            compile_all()
    except startup.StopBeforeStart:
        Node.destroy_node(node)  # rclpy's part: a subclass's override expects a whole node
        raise
    return time.monotonic() - started_s


def report_ready(node: Node, kernels_s: float = 0.0) -> None:
    """The last line of a constructor: ``ready after X s (kernels Y s)``, X since the process
    started. The node's own timeouts (discovery, waiting notices) count from here."""
    node.get_logger().info(
        f'ready after {startup.process_age_s():.1f} s (kernels {kernels_s:.1f} s)'
    )


def _caused_by_stop(error: Exception) -> bool:
    """Whether ``error`` came from a shutdown in progress: raised once the context is shut down
    (e.g. RCLError 'publisher's context is invalid'), or rclpy's own raised once a stop was
    requested (an rcl call interrupted by the signal)."""
    from_rclpy = type(error).__module__.split('.')[0] == 'rclpy'
    return not rclpy.ok() or (from_rclpy and startup.stop_requested())


def freeze_heap() -> None:
    """Before a node's run: collect once, then move every object allocated so far (imports,
    numba's compiled kernels, the node) to the garbage collector's permanent generation.
    Without it, a full collection scans them all in the middle of the run: 64-85 ms on the
    2-core VM, beyond the realtime force timeout (measured with gc.callbacks)."""
    gc.collect()
    gc.freeze()


def run_node(
    name: str,
    create: Callable[[], Node],
    args: Sequence[str] | None = None,
    fatal: tuple[type[Exception], ...] = (),
) -> int:
    """The standard main(): init, build the node, ``node.run()``, clean up; the exit code.

    A bad parameter (NodeParameterError, ScenarioError, or one of ``fatal``) or params file is
    logged as one fatal line naming it and what is allowed, and returns 1. ``-h`` / ``--help``
    before any ``--ros-args`` prints the node's help and returns 0 (``python -m``; the console
    scripts print it before their imports, nodes/startup.py). SIGINT / SIGTERM /
    SIGHUP return 0 at any moment: the stop handlers are in place before rclpy.init (the
    console scripts install them before their imports, nodes/startup.py); a stop requested
    before or while the node is built ends it without starting its run (a kernel compile is
    abandoned); an rclpy error raised once the stop is requested or the context is shutting
    down is a clean stop too. ``node.run()`` returns its own status (interface/exit_codes.py).
    """
    startup.install_stop_handlers()
    if startup.wants_help(sys.argv[1:] if args is None else args):  # as the console scripts
        sys.stdout.write(node_help(name))
        return exit_codes.OK
    logger = rclpy.logging.get_logger(name)
    try:  # before rclpy.init: the middleware's threads inherit the policy
        refused = request_rt_priority(name, sys.argv[1:] if args is None else args)
    except realtime.PriorityOptionError as error:
        logger.fatal(f'{name}: {error}')
        return exit_codes.FAILURE
    if not init_or_report(name, args, signal_handler_options=SignalHandlerOptions.NO):
        return exit_codes.OK if startup.stop_requested() else exit_codes.FAILURE
    if refused:
        logger.warning(refused)
    node = None
    try:
        if not startup.stop_requested():
            node = create()
        if startup.stop_requested():
            logger.info('stopped before the run (a stop signal during start-up)')
            return exit_codes.OK
        freeze_heap()
        return node.run()
    except startup.StopBeforeStart as stop:
        logger.info(f'stopped during start-up ({stop})')
        return exit_codes.OK
    except (NodeParameterError, ScenarioError, *fatal) as error:
        logger.fatal(str(error))
        return exit_codes.FAILURE
    except (KeyboardInterrupt, ExternalShutdownException):
        return exit_codes.OK
    except Exception as error:
        if _caused_by_stop(error):
            logger.info(f'stopped ({type(error).__name__} after the stop request: {error})')
            return exit_codes.OK
        raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
