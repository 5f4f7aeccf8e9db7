"""What a worker process runs for one point: build its scenario, simulate, take the metrics.

The metrics are :func:`~rcac_friction_ros.core.analysis.analyse`'s, exactly what
``rcac-sim --json`` writes, flattened into one row: the per-tone list becomes
``tone_<i>_<name>`` (i from 1). A point that raises is a row with status 'error' and the
error's text; a run that stops early (non-finite values) keeps its metrics, status 'stopped'.
A point needs only the metrics: it runs :func:`~rcac_friction_ros.core.engine.simulate_metrics`
(memory independent of the duration; the same metrics as a full run, to the bit).
The functions here take and return plain data (dicts, lists, numbers, strings), so a local
process pool and a Dask cluster pickle the same things.
"""

from __future__ import annotations

import multiprocessing.connection
import os
import signal
import socket
import threading
import time

from ..core import kernels
from ..core.analysis import analyse
from ..core.engine import simulate_metrics
from ..scenarios import scenario_from_parameters

STATUS_OK = 'ok'
STATUS_STOPPED = 'stopped'  # the run stopped early: a non-finite controller value or plant
STATUS_ERROR = 'error'  # building the scenario or the run raised
RUN_COLUMNS = ('wall_s', 'worker', 'finished_unix_s')
"""Columns that say how the point ran (not what it gave): they differ between runs."""

_stop_request = None  # a multiprocessing Event in a local pool's worker (see local_worker_init)


class PointInterrupted(Exception):  # noqa: N818 (a stop request, not an error)
    """The sweep is stopping: the point was abandoned mid-run (and is not recorded)."""


def flat_metrics(analysis: dict) -> dict:
    """:func:`analyse`'s dict in one level: every scalar, then ``tone_<i>_<name>`` per tone."""
    flat = {key: value for key, value in analysis.items() if key != 'tones'}
    for index, tone in enumerate(analysis.get('tones') or [], start=1):
        flat.update({f'tone_{index}_{name}': value for name, value in tone.items()})
    return flat


def _stop_check(_fraction: float) -> None:
    """simulate's progress callback: abandon the run when the sweep is stopping."""
    if _stop_request is not None and _stop_request.is_set():
        raise PointInterrupted


def run_point(parameters: dict, source: str) -> dict:
    """Run one point; its row: status, error text, the metrics, and the run columns.

    Parameters
    ----------
    parameters : the point's flat dotted scenario parameters.
    source : how a message about its scenario starts (the spec and the point).

    Raises
    ------
    PointInterrupted
        Only when the local pool running it is stopping; every other failure is a row.
    """
    started_s = time.monotonic()
    try:
        scenario = scenario_from_parameters(parameters, source)
        result = simulate_metrics(scenario, progress=_stop_check)
        row = {'status': STATUS_STOPPED if result.stopped_early else STATUS_OK}
        row['error'] = result.stopped_early
        row |= flat_metrics(analyse(result))
    except PointInterrupted:
        raise
    except Exception as error:  # the point's failure, recorded; the sweep goes on
        row = {'status': STATUS_ERROR, 'error': f'{type(error).__name__}: {error}'}
    row['wall_s'] = time.monotonic() - started_s
    row['worker'] = f'{socket.gethostname()}:{os.getpid()}'
    row['finished_unix_s'] = time.time()
    return row


def warm_up(parameters: dict) -> str:
    """Compile (or load from numba's cache) the engine's kernels for the scenario of
    ``parameters``, once per process; '' or the error's text (the points then report it)."""
    try:
        kernels.engine_kernels(scenario_from_parameters(parameters, 'warm-up'))
    except Exception as error:
        return f'{type(error).__name__}: {error}'
    return ''


def _exit_with_parent(parent_sentinel: int) -> None:
    """Exit when the sweep's process is gone (killed: nothing stops the pool then)."""
    multiprocessing.connection.wait([parent_sentinel])
    os._exit(1)


def local_worker_init(stop_request, warm_up_parameters: dict) -> None:
    """Initializer of a local pool's worker process: Ctrl-C is the sweep process's to handle
    (it stops the pool through ``stop_request``), the worker dies with the sweep process, and
    the kernels are compiled before the first point."""
    global _stop_request
    _stop_request = stop_request
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_exit_with_parent, args=(parent.sentinel,), daemon=True).start()
    warm_up(warm_up_parameters)
