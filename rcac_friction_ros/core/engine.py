"""Offline closed loop: plant + friction + controller + command in one compiled loop.

Each sample follows :mod:`.loop` (z = r - y, w, update instants, hold; the controller sees
the measured positions of :mod:`.sensor`, the histories keep the true ones); x(k+1) =
plant(x(k), u(k - delta)) (Eq. (16)/(31); delta = ``loop.actuation_delay_samples``, 0: the
paper's x(k+1) = plant(x(k), u(k)); u(j) = 0 for j < 0). The loop calls the same kernels
(``plant_step``, the controller's step through ``controller_step``, ``command_sample``,
``measured_position``) that :class:`~.plant.Plant`, the controller classes and the ROS nodes
call per sample.

The events of ``scenario.events`` (:mod:`.events`) apply between chunks: a chunk ends before
each event's sample k_e, the plant, sensor, command and controller are changed, and the loop
goes on from k_e; a run without events is chunked as before, to the bit.

Two ways to run, one compiled loop (``_run_chunk``, chunk by chunk):

- :func:`simulate` keeps the whole histories (a :class:`SimulationResult`, O(run) memory);
- :func:`simulate_metrics` keeps only what :func:`~.analysis.analyse` needs (a
  :class:`MetricsResult`): each chunk is run into chunk-sized buffers and folded into a
  :class:`~.metric_fold.MetricFold`, O(chunk + metric window) memory. analyse() gives the
  same metrics of both to the bit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from . import events
from .config import Scenario
from .controllers.base import STATUS_OK, STATUS_TEXT
from .controllers.registry import build_controller as _build
from .controllers.registry import controller_record, controller_step
from .loop import LoopSettings, loop_settings, sample_signals
from .metric_fold import MetricFold, MetricInputs
from .plant import Plant, plant_step
from .sensor import measure_positions

__all__ = [
    'STATUS_NONFINITE_PLANT',
    'MetricsResult',
    'SimulationResult',
    'build_controller',
    'simulate',
    'simulate_metrics',
]

STATUS_NONFINITE_PLANT = 100
"""The loop's status when the plant's state or a friction force is no longer finite."""
_STOP_TEXT = {
    **STATUS_TEXT,
    STATUS_NONFINITE_PLANT: 'non-finite plant state or friction force (the plant diverged)',
}


def build_controller(scenario: Scenario):
    """The scenario's controller, for its nominal model (the plant's own) and its loop's
    computation delay (``loop.actuation_delay_samples``)."""
    return _build(scenario.controller, scenario.plant, scenario.loop.actuation_delay_samples)


class _ControllerFacts:
    """What a result says of its controller (needs ``scenario`` and ``final_record``)."""

    @property
    def adapts(self) -> bool:
        """Whether the controller is RCAC (it records theta)."""
        return self.scenario.controller.controller_type == 'rcac'

    @property
    def final_theta(self) -> np.ndarray:
        self._require_rcac('final_theta')
        return self.final_record[1:]

    def _require_rcac(self, name: str) -> None:
        if not self.adapts:
            kind = self.scenario.controller.controller_type
            raise AttributeError(f'{name}: a {kind} controller has no theta (see record)')


@dataclass
class SimulationResult(_ControllerFacts):
    """Time histories of one run; time on axis 0, SI units.

    positions_m, velocities_mps, friction_n : (n, n_masses) at each sample k (friction Ff(k)
    acting over [k, k+1)); the true positions, as ``performance_m`` is z = r - the true y
    (:attr:`measured_positions_m`: what the controller saw). control_n : (n,) u(k), computed
    from y(k) (held between update instants); it acts over [k + delta, k + delta + 1] (delta =
    ``scenario.loop.actuation_delay_samples``). record : (n_records,
    len(record_labels)) controller records at ``record_times_s`` (RCAC: trace P, theta);
    ``final_record`` after the last sample.
    """

    scenario: Scenario
    times_s: np.ndarray
    command_m: np.ndarray
    positions_m: np.ndarray
    velocities_mps: np.ndarray
    friction_n: np.ndarray
    control_n: np.ndarray
    performance_m: np.ndarray
    record_times_s: np.ndarray
    record: np.ndarray
    final_record: np.ndarray
    record_labels: tuple[str, ...]
    held_samples: int = 0
    stopped_early: str = ''

    @property
    def output_m(self) -> np.ndarray:
        """The performance position y (of the performance mass)."""
        return self.positions_m[:, self.scenario.plant.performance_index]

    @property
    def measured_positions_m(self) -> np.ndarray:
        """(n, n_masses) the positions as the sensor reported them to the controller (and on
        /plant/measurement): a pure function of the true positions, the sample index and the
        scenario's ``plant`` sensor keys (:mod:`.sensor`; those of its events from their
        samples on), recomputed, not stored."""
        positions = self.positions_m
        if not self.scenario.events:
            return measure_positions(self.scenario.plant.sensor, positions)
        out = np.empty_like(positions, dtype=np.float64)
        for first, stop, plant in events.plant_segments(self.scenario, positions.shape[0]):
            out[first:stop] = measure_positions(plant.sensor, positions[first:stop], first)
        return out

    def metric_inputs(self) -> MetricInputs:
        """What :func:`~.analysis.analyse` reads: the histories folded as one chunk."""
        fold = MetricFold(self.scenario, self.times_s.size)
        fold.add_samples(
            self.times_s, self.command_m, self.positions_m, self.control_n, self.performance_m
        )
        fold.add_records(self.record_times_s, self.record)
        return fold.finish()

    # RCAC's record is [trace P, theta]: its parts by name
    @property
    def theta_times_s(self) -> np.ndarray:
        return self.record_times_s

    @property
    def theta(self) -> np.ndarray:
        """(n_records, 3 n_c) theta(k) of RCAC."""
        self._require_rcac('theta')
        return self.record[:, 1:]

    @property
    def covariance_trace(self) -> np.ndarray:
        self._require_rcac('covariance_trace')
        return self.record[:, 0]


@dataclass
class MetricsResult(_ControllerFacts):
    """A metrics-only run (:func:`simulate_metrics`): what :func:`~.analysis.analyse` needs.

    ``inputs`` holds the last samples of the run (at most the longest metric window, at least
    2), the controller records of the last command period and the reductions over the whole
    run (:class:`~.metric_fold.MetricInputs`); its size does not grow with the duration.
    ``final_record`` is the controller's record after the last sample.
    """

    scenario: Scenario
    inputs: MetricInputs
    final_record: np.ndarray
    record_labels: tuple[str, ...]
    held_samples: int = 0
    stopped_early: str = ''

    @property
    def n_samples(self) -> int:
        """Samples computed (fewer than the scenario's when the run stopped early)."""
        return self.inputs.n_samples

    def metric_inputs(self) -> MetricInputs:
        """What :func:`~.analysis.analyse` reads (folded during the run)."""
        return self.inputs


class _Histories(NamedTuple):
    """The loop's output arrays, filled per sample."""

    command: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    friction: np.ndarray
    control: np.ndarray
    performance: np.ndarray
    record: np.ndarray
    last_control: np.ndarray  # (1,) u held between update instants
    held_samples: np.ndarray  # (1,) int64
    delayed_control: np.ndarray  # (max(delta, 1),) u(k - delta) .. u(k - 1), slot k % delta


def _histories(
    n_samples: int, n_masses: int, n_rows: int, n_labels: int, delay: int = 0
) -> _Histories:
    """Zeroed histories for ``n_samples`` samples and ``n_rows`` controller records, and the
    delay line of a computation delay of ``delay`` samples (u(j) = 0 for j < 0)."""
    return _Histories(
        command=np.zeros(n_samples),
        positions=np.zeros((n_samples, n_masses)),
        velocities=np.zeros((n_samples, n_masses)),
        friction=np.zeros((n_samples, n_masses)),
        control=np.zeros(n_samples),
        performance=np.zeros(n_samples),
        record=np.zeros((n_rows, n_labels)),
        last_control=np.zeros(1),
        held_samples=np.zeros(1, dtype=np.int64),
        delayed_control=np.zeros(max(delay, 1)),
    )


def _from_sample(out: _Histories, k: int) -> _Histories:
    """``out`` with its per-sample histories starting at sample k (views; records whole)."""
    per_sample = ('command', 'positions', 'velocities', 'friction', 'control', 'performance')
    return out._replace(**{name: getattr(out, name)[k:] for name in per_sample})


@njit(cache=True, inline='always')
def _plant_finite(state, friction_forces):
    """Whether every state entry and friction force is finite."""
    for i in range(state.shape[0]):
        if not math.isfinite(state[i]):
            return False
    for j in range(friction_forces.shape[0]):
        if not math.isfinite(friction_forces[j]):
            return False
    return True


@njit(cache=True)
def _run_chunk(k_start, n_steps, settings, command_coeffs, plant, controller, out, first_row):
    """Run samples k_start .. k_start + n_steps - 1; returns (samples done, status).

    Sample k goes to row k - k_start of the histories in ``out`` and a controller record at
    k to row k // record_every - first_row of ``out.record``: the histories may hold the
    whole run (k_start = first_row = 0 for its first chunk, then continuing) or one chunk.

    ``controller`` is the active controller's kernel arrays; their type selects its step
    (``controllers.registry``), so numba compiles one loop per controller type. A plant step
    that leaves a non-finite state or friction force ends the chunk after that sample
    (STATUS_NONFINITE_PLANT), whatever the controller's policy: the histories stay finite.

    The plant advances with u(k - delta), delta = ``settings.actuation_delay``: the delay line
    ``out.delayed_control`` holds u(k - delta) in slot k % delta until sample k takes it and
    puts u(k) there (delta = 0: u(k) itself, Eq. (16)).
    """
    state, friction_forces = plant.state, plant.friction_forces_n
    out_command, out_control, out_performance = out.command, out.control, out.performance
    out_positions, out_velocities, out_friction = out.positions, out.velocities, out.friction
    out_record, last_control = out.record, out.last_control
    delayed_control, delay = out.delayed_control, settings.actuation_delay
    n_masses = friction_forces.shape[0]
    decimation, record_every = settings.decimation, settings.record_every
    update_phase, record_phase = k_start % decimation, k_start % record_every  # k mod each
    for s in range(n_steps):
        k = k_start + s
        command, performance, measured, exogenous = sample_signals(
            settings, command_coeffs, state, k
        )
        if update_phase == 0:  # the controller sees the measured z and w, the histories the true
            control, status = controller_step(controller, measured, exogenous, command)
            if status != STATUS_OK:
                if settings.stop_on_nonfinite:
                    return s, status
                out.held_samples[0] += 1
            last_control[0] = control
        out_command[s] = command
        out_control[s] = last_control[0]
        out_performance[s] = performance
        for j in range(n_masses):
            out_positions[s, j] = state[2 * j]
            out_velocities[s, j] = state[2 * j + 1]
            out_friction[s, j] = friction_forces[j]
        if record_phase == 0:
            controller_record(controller, out_record[k // record_every - first_row])
        update_phase = 0 if update_phase == decimation - 1 else update_phase + 1
        record_phase = 0 if record_phase == record_every - 1 else record_phase + 1
        applied = last_control[0]  # u(k), or with a delay u(k - delta) from the delay line
        if delay > 0:
            slot = k % delay
            applied, delayed_control[slot] = delayed_control[slot], last_control[0]
        plant_step(plant, applied)
        if not _plant_finite(state, friction_forces):
            return s + 1, STATUS_NONFINITE_PLANT
    return n_steps, STATUS_OK


class _Loop(NamedTuple):
    """One offline run's scenario (its duration applied), plant, controller and loop."""

    scenario: Scenario
    plant: Plant
    controller: object  # the scenario's controller (controllers.registry)
    settings: LoopSettings
    chunk: int  # samples per chunk of the compiled loop


def _loop(scenario: Scenario, duration_s: float | None, chunk_s: float) -> _Loop:
    if duration_s is not None:
        scenario = scenario.with_duration(duration_s)
    chunk = max(1, int(round(chunk_s / scenario.plant.sample_period_s)))
    return _Loop(
        scenario, Plant(scenario.plant), build_controller(scenario), loop_settings(scenario), chunk
    )


def _run_chunks(
    loop: _Loop,
    buffers: Callable[[int], tuple[_Histories, int]],
    after_chunk: Callable[[int, int], None] | None,
    progress: Callable[[float], None] | None,
) -> tuple[int, str]:
    """Run the loop in chunks of ``loop.chunk`` samples; (samples done, why it stopped or '').

    ``buffers(k_start)`` gives the histories and first record row the chunk starting at
    k_start writes (see ``_run_chunk``); ``after_chunk(k_start, samples_run)`` is called after
    every chunk, the last one of a stopped run too; then ``progress(fraction)``.
    """
    scenario, plant, controller, settings, chunk = loop
    command_coeffs = scenario.command.coefficients()
    h = scenario.plant.sample_period_s
    n = scenario.n_samples
    pending = [event for event in scenario.events if event.sample < n]  # in sample order
    world = events.world_of(scenario)
    done = 0
    while done < n:
        while pending and pending[0].sample == done:  # before sample k_e (core/events.py)
            event = pending.pop(0)
            world = world.changed(event.changes)  # checked at load: never raises here
            if event.owned_by(events.PLANT):
                plant.reconfigure(world.plant)
                settings = settings._replace(sensor=world.plant.sensor)
            if event.owned_by(events.COMMAND):
                command_coeffs = world.command.coefficients()
            events.apply_to_controller(controller, event.owned_by(events.CONTROLLER))
        until = pending[0].sample if pending else n
        steps = min(chunk, until - done)
        out, first_row = buffers(done)
        ran, status = _run_chunk(
            done,
            steps,
            settings,
            command_coeffs,
            plant.kernel_arrays,
            controller.kernel_arrays,
            out,
            first_row,
        )
        if after_chunk is not None:
            after_chunk(done, ran)
        done += ran
        if status != STATUS_OK:
            return done, f'{_STOP_TEXT[status]} at t = {done * h:.3f} s'
        if progress is not None:
            progress(done / n)
    return done, ''


def simulate(
    scenario: Scenario,
    duration_s: float | None = None,
    progress: Callable[[float], None] | None = None,
    chunk_s: float = 10.0,
) -> SimulationResult:
    """Run the closed loop offline; ``progress(fraction)`` is called after every chunk.

    On a non-finite controller value under policy 'error', or a plant state or friction force
    that is no longer finite (the plant diverged; under either policy), the run stops there and
    ``stopped_early`` says why; the histories are truncated to the samples computed. Memory
    grows with the duration; :func:`simulate_metrics` runs the same loop for the metrics only.
    """
    loop = _loop(scenario, duration_s, chunk_s)
    scenario, controller, every = loop.scenario, loop.controller, loop.settings.record_every
    h = scenario.plant.sample_period_s
    n = scenario.n_samples
    labels = controller.record_labels()
    delay = loop.settings.actuation_delay
    out = _histories(n, scenario.plant.n_masses, (n - 1) // every + 1, len(labels), delay)
    keep, stopped = _run_chunks(loop, lambda k: (_from_sample(out, k), 0), None, progress)
    rows = (keep - 1) // every + 1 if keep else 0
    return SimulationResult(
        scenario=scenario,
        times_s=np.arange(keep) * h,
        command_m=out.command[:keep],
        positions_m=out.positions[:keep],
        velocities_mps=out.velocities[:keep],
        friction_n=out.friction[:keep],
        control_n=out.control[:keep],
        performance_m=out.performance[:keep],
        record_times_s=np.arange(rows) * every * h,
        record=out.record[:rows],
        final_record=controller.record(),
        record_labels=labels,
        held_samples=int(out.held_samples[0]),
        stopped_early=stopped,
    )


def simulate_metrics(
    scenario: Scenario,
    duration_s: float | None = None,
    progress: Callable[[float], None] | None = None,
    chunk_s: float = 10.0,
) -> MetricsResult:
    """Run the closed loop offline keeping only what :func:`~.analysis.analyse` needs.

    The same compiled loop as :func:`simulate`, run chunk by chunk into buffers of
    ``chunk_s`` of samples that are folded (:class:`~.metric_fold.MetricFold`) after every
    chunk and reused: memory is O(chunk + metric window), whatever the duration, and
    ``analyse`` of the result equals ``analyse`` of :func:`simulate`'s to the bit (early
    stops included). Parameters, progress and stopping as :func:`simulate`.
    """
    loop = _loop(scenario, duration_s, chunk_s)
    scenario, controller, every = loop.scenario, loop.controller, loop.settings.record_every
    h = scenario.plant.sample_period_s
    labels = controller.record_labels()
    delay = loop.settings.actuation_delay
    out = _histories(
        loop.chunk, scenario.plant.n_masses, loop.chunk // every + 2, len(labels), delay
    )
    fold = MetricFold(scenario, scenario.n_samples)

    def first_row(k_start: int) -> int:  # the record of the first k >= k_start, k % every == 0
        return -(-k_start // every)

    def fold_chunk(k_start: int, ran: int) -> None:
        fold.add_samples(
            np.arange(k_start, k_start + ran) * h,
            out.command[:ran],
            out.positions[:ran],
            out.control[:ran],
            out.performance[:ran],
        )
        row = first_row(k_start)
        rows = (k_start + ran - 1) // every + 1 - row if ran else 0
        fold.add_records(np.arange(row, row + rows) * every * h, out.record[:rows])

    _, stopped = _run_chunks(loop, lambda k: (out, first_row(k)), fold_chunk, progress)
    return MetricsResult(
        scenario=scenario,
        inputs=fold.finish(),
        final_record=controller.record(),
        record_labels=labels,
        held_samples=int(out.held_samples[0]),
        stopped_early=stopped,
    )
