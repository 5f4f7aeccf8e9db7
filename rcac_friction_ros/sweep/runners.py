"""Where the points run: local worker processes, or the workers of a Dask cluster.

Both runners take jobs (point id, parameters, source) and yield each point's outcome as it
finishes, in any order; both run :func:`.worker.run_point`, so their rows are the same to the
bit on one machine. A runner is a context manager: leaving it (also by Ctrl-C) stops it.

- :class:`LocalRunner`: a ``ProcessPoolExecutor`` on the spawn context (a fresh interpreter
  per worker: nothing of numba's or LLVM's state is forked), each worker compiling the kernels
  once in its initializer. Stopping sets an event that the running points check after every
  chunk of simulated time, so the workers are free within about a second.
- :class:`DaskRunner`: a ``distributed.Client`` of a running scheduler (``dask scheduler``,
  ``dask worker``); each worker connected at the start gets a warm-up task first. Stopping
  cancels the points not yet started; those running finish on their workers, unrecorded.
"""

from __future__ import annotations

import multiprocessing
import os
import re
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from .forms import SweepError
from .worker import local_worker_init, run_point, warm_up

CONNECT_TIMEOUT_S = 30.0
_SCHEDULER_ADDRESS = re.compile(
    r'(?:[a-z][a-z0-9+]*://)?(?:\[[0-9a-fA-F:.]+\]|[^\s/:\[\]]+):\d{1,5}'
)


@dataclass(frozen=True)
class Job:
    """A point to run: its id, its full scenario parameters, and its message source."""

    point_id: int
    parameters: dict
    source: str


@dataclass(frozen=True)
class Outcome:
    """A finished job: its row, or why the runner could not run it (then it is not recorded,
    and a later run of the sweep tries it again)."""

    point_id: int
    row: dict | None
    failure: str = ''


class RunnerError(RuntimeError):
    """The runner cannot go on (a worker process died, the cluster went away)."""


def default_worker_count() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class LocalRunner:
    """Points in ``workers`` local processes (spawned; see the module docstring)."""

    def __init__(self, workers: int, warm_up_parameters: dict):
        self.workers = workers
        self._warm_up_parameters = warm_up_parameters
        self._context = multiprocessing.get_context('spawn')
        self._stop_request = self._context.Event()
        self._executor: ProcessPoolExecutor | None = None

    def describe(self) -> str:
        return f'{self.workers} local worker process' + ('es' if self.workers > 1 else '')

    def __enter__(self) -> LocalRunner:
        self._executor = ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=self._context,
            initializer=local_worker_init,
            initargs=(self._stop_request, self._warm_up_parameters),
        )
        return self

    def __exit__(self, *exc_info) -> None:
        self._stop_request.set()
        self._executor.shutdown(wait=True, cancel_futures=True)

    def run(self, jobs: Iterable[Job]) -> Iterator[Outcome]:
        pending = {
            self._executor.submit(run_point, job.parameters, job.source): job.point_id
            for job in jobs
        }
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                point_id = pending.pop(future)
                try:
                    yield Outcome(point_id, future.result())
                except BrokenProcessPool as error:
                    raise RunnerError(f'a worker process died ({error})') from error


class DaskRunner:
    """Points on the workers of the Dask scheduler at ``address`` (``tcp://HOST:PORT``)."""

    def __init__(self, address: str, warm_up_parameters: dict, key_prefix: str):
        self.address = address
        self._warm_up_parameters = warm_up_parameters
        self._key_prefix = key_prefix
        self._client = None
        self._futures: list = []  # held: a future nobody holds is forgotten by the scheduler

    def describe(self) -> str:
        workers = self._client.scheduler_info(n_workers=-1).get('workers', {})
        threads = sum(worker.get('nthreads', 0) for worker in workers.values())
        return f'the Dask cluster at {self.address} ({len(workers)} workers, {threads} threads)'

    def __enter__(self) -> DaskRunner:
        from distributed import Client

        if not _SCHEDULER_ADDRESS.fullmatch(self.address):  # distributed hangs on some
            raise SweepError(
                f'--scheduler {self.address} is invalid: allowed tcp://HOST:PORT (or another '
                'protocol of the cluster, e.g. tls://HOST:PORT)'
            )
        try:
            self._client = Client(self.address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError) as error:
            raise SweepError(
                f'--scheduler {self.address}: cannot connect to a Dask scheduler: {error}'
            ) from error
        return self

    def __exit__(self, *exc_info) -> None:
        try:
            if self._futures:
                self._client.cancel(self._futures)
        finally:
            self._client.close()

    def run(self, jobs: Iterable[Job]) -> Iterator[Outcome]:
        from distributed import as_completed

        workers = list(self._client.scheduler_info(n_workers=-1).get('workers', {}))
        for address in workers:  # one compile per worker process, before its first point
            warm_up_future = self._client.submit(
                warm_up, self._warm_up_parameters, workers=[address], pure=False, priority=1
            )
            self._futures.append(warm_up_future)
        point_of = {}
        points = []
        for job in jobs:
            future = self._client.submit(
                run_point,
                job.parameters,
                job.source,
                key=f'{self._key_prefix}-point-{job.point_id}',
                pure=False,
            )
            point_of[future.key] = job.point_id
            points.append(future)
        self._futures += points
        completed = as_completed(
            points, loop=self._client.loop, with_results=True, raise_errors=False
        )
        for future, result in completed:
            point_id = point_of[future.key]
            if future.status == 'finished':
                yield Outcome(point_id, result)
            else:  # the cluster's failure (a lost worker, a missing package), not the point's
                error = future.exception()
                yield Outcome(point_id, None, f'{type(error).__name__}: {error}')
            future.release()
