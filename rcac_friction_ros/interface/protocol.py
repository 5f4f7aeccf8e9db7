"""The lockstep and realtime protocols of plant and controller, as plain state machines.

No ROS here: a node feeds these objects what arrives (a force, a measurement, a reference) and
what time it is, and does what they return (step the plant and publish the next sample, answer
a measurement). docs/ros_interface.md describes the protocols; test/test_protocol.py drives
them without ROS.

Plant, lockstep (:class:`LockstepPlant`): the plant is the clock. After publishing sample k it
waits for the force stamped k h; a force of another sample is stray (counted, ignored); a
non-finite one is rejected (counted, still waiting); once ``force_timeout_s`` has passed
(sample 0: ``first_force_timeout_s``, which also covers the rest of the graph starting), the
last valid force is applied and the timeout counted.

Plant, realtime (:class:`RealtimePlant`): sample k is due at start + k h on the wall clock;
every due sample is stepped with the latest valid force (zero-order hold), counting deadline
misses (published later than due + tolerance), late forces (a force for an older sample) and
missing forces (none for the sample just published).

Controller (:class:`ControllerAnswers`): measurements are answered in order. In lockstep a
measurement at an update instant waits for r(k) (references are buffered by sample and dropped
once answered); in realtime it is answered at once with the latest reference (none yet: the
force is held). Answers also wait until the node's subscribers are there.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class PlantCounts:
    """What went wrong with the forces, by kind."""

    rejected: int = 0  # non-finite forces
    stray: int = 0  # lockstep: a force for another sample than the one waited for
    timeouts: int = 0  # lockstep: no valid force in time, the last valid one applied
    late: int = 0  # realtime: a force for a sample already stepped past
    missing: int = 0  # realtime: no force for the sample just published when it was stepped
    deadline_misses: int = 0  # realtime: a sample published later than due + tolerance


@dataclass
class LockstepPlant:
    """Which force the lockstep plant applies, and when (see the module docstring).

    ``k`` is the sample published last (-1 before the start); :meth:`publish` is called when
    sample k is published, :meth:`on_force` with every force, :meth:`on_tick` from the node's
    timer. Both return the force to apply over sample k (then the node steps, and publishes
    k + 1 unless :attr:`finished`), or None.
    """

    n_samples: int
    force_timeout_s: float
    first_force_timeout_s: float
    k: int = -1
    finished: bool = False
    last_valid_force_n: float = 0.0
    counts: PlantCounts = field(default_factory=PlantCounts)
    _wait_until_s: float = math.inf

    def publish(self, k: int, now_s: float) -> None:
        """Sample k was published at ``now_s`` (monotonic s): wait for its force."""
        self.k = k
        timeout_s = self.first_force_timeout_s if k == 0 else self.force_timeout_s
        self._wait_until_s = now_s + timeout_s

    def on_force(self, k: int, force_n: float) -> float | None:
        """A force stamped for sample ``k``: the force to apply now, or None."""
        if not math.isfinite(force_n):
            self.counts.rejected += 1
            return None
        if self.finished or self.k < 0:
            return None
        if k != self.k:
            self.counts.stray += 1
            return None
        self.last_valid_force_n = force_n
        return self._applied(force_n)

    def on_tick(self, now_s: float) -> tuple[float | None, float]:
        """(force to apply now, the last valid one after a timeout, or None; seconds until the
        next tick is needed)."""
        if self.finished or self.k < 0:
            return None, 0.0
        if now_s >= self._wait_until_s:
            self.counts.timeouts += 1
            return self._applied(self.last_valid_force_n), 0.0
        return None, self._wait_until_s - now_s

    def wait_s(self) -> float:
        """How long the plant has waited in all for the force of sample k may last (s)."""
        return self.first_force_timeout_s if self.k == 0 else self.force_timeout_s

    def _applied(self, force_n: float) -> float:
        self._wait_until_s = -math.inf  # nothing to wait for until the next publish
        if self.k + 1 >= self.n_samples:
            self.finished = True
        return force_n


@dataclass
class RealtimePlant:
    """Which samples the realtime plant steps, with which force (see the module docstring)."""

    n_samples: int
    sample_period_s: float
    deadline_tolerance_s: float
    k: int = -1
    finished: bool = False
    last_valid_force_n: float = 0.0
    counts: PlantCounts = field(default_factory=PlantCounts)
    start_s: float = 0.0
    _latest_force_k: int = -1

    def start(self, now_s: float) -> None:
        """Sample 0 is published at ``now_s``: the clock of the run starts."""
        self.start_s = now_s
        self.k = 0
        if self.n_samples <= 0:
            self.finished = True

    def on_force(self, k: int, force_n: float) -> None:
        """A force stamped for sample ``k``; the newest valid one is held."""
        if not math.isfinite(force_n):
            self.counts.rejected += 1
            return
        if self.finished or self.k < 0:
            return
        if k < self.k:
            self.counts.late += 1
        if k > self._latest_force_k:
            self._latest_force_k = k
            self.last_valid_force_n = force_n

    def due_s(self) -> float:
        """When the next sample is due (monotonic s)."""
        return self.start_s + (self.k + 1) * self.sample_period_s

    def step_due(self, now_s: float) -> float | None:
        """If sample k + 1 is due at ``now_s``: count the misses and return the force to apply
        over sample k; the node steps, then calls :meth:`published` with k + 1 unless
        :attr:`finished`. None while it is not due."""
        if self.finished or self.k < 0 or now_s < self.due_s():
            return None
        if now_s - self.due_s() > self.deadline_tolerance_s:
            self.counts.deadline_misses += 1
        if self._latest_force_k < self.k:
            self.counts.missing += 1  # the force answering sample k has not arrived
        if self.k + 1 >= self.n_samples:
            self.finished = True
        return self.last_valid_force_n

    def published(self, k: int) -> None:
        """Sample k (the one after the step) was published."""
        self.k = k


@dataclass
class Answer:
    """A measurement to answer: its sample, what the node kept of it, and r(k) (None: hold)."""

    k: int
    measurement: object
    reference_m: float | None


@dataclass
class ControllerAnswers:
    """Which measurements the controller answers, in which order, with which reference."""

    lockstep: bool
    updates_at: Callable[[int], bool]
    _pending: deque = field(default_factory=deque)
    _references: dict = field(default_factory=dict)  # lockstep: k -> r(k)
    _in_order: bool = True  # references were added by increasing k: the first is the least
    _last_reference_k: int | None = None
    _latest_reference: float | None = None  # realtime

    def add_reference(self, k: int, reference_m: float) -> None:
        if not self.lockstep:
            self._latest_reference = reference_m
            return
        if self._last_reference_k is not None and k <= self._last_reference_k:
            self._in_order = False
        self._last_reference_k = k
        self._references[k] = reference_m

    def add_measurement(self, k: int, measurement: object) -> None:
        self._pending.append((k, measurement))

    @property
    def pending(self) -> int:
        return len(self._pending)

    def next_answer(self, ready: Callable[[], bool]) -> Answer | None:
        """The next measurement whose inputs are all there, or None; ``ready()`` tells whether
        the node's subscribers are there (asked only when an answer is otherwise possible)."""
        if not self._pending:
            return None
        k, measurement = self._pending[0]
        reference = None
        if self.updates_at(k):
            if self.lockstep:
                reference = self._references.get(k)
                if reference is None:
                    return None  # wait for r(k)
            else:
                reference = self._latest_reference
        if not ready():
            return None
        self._pending.popleft()
        if self.lockstep:
            self._drop_references_up_to(k)
        return Answer(k, measurement, reference)

    def _drop_references_up_to(self, k: int) -> None:
        """Forget r(j) for every j <= k (answered, or older than an answered sample)."""
        references = self._references
        if self._in_order:  # insertion order is key order: drop from the front
            while references:
                first = next(iter(references))
                if first > k:
                    return
                del references[first]
            return
        for old in [j for j in references if j <= k]:
            del references[old]
        keys = list(references)
        self._in_order = all(a < b for a, b in zip(keys, keys[1:], strict=False))
        self._last_reference_k = keys[-1] if keys else None
