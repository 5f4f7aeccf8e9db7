"""The closed-loop sample semantics, one definition for the offline engine and the ROS nodes.

Sample k, t_k = k h (h = plant.sample_period_s, stamps on the integer nanosecond grid
k round(h 1e9)):

- r(k) = command at t_k,
- y(k) = position of the performance mass, z(k) = r(k) - y(k) (Eq. (18)/(33)),
- w(k) = r(k) (exogenous_signal 'command', Eq. (19)) or the position of mass 1
  ('first_position', Eq. (34)) or of the actuated mass ('actuated_position'),
- the controller sees the measured positions (:mod:`.sensor`: noise, then quantisation; the
  true ones for the default ideal sensor) in z and w; the recorded z(k) is r(k) - the true y(k),
- at update instants, k % decimation == 0, u(k) = controller(z(k), w(k), r(k)); held in
  between (zero-order hold over the control period decimation h),
- a non-finite controller value stops the run (on_nonfinite 'error') or holds u ('hold'),
- the plant advances over [k, k+1] with u(k - delta), delta = ``loop.actuation_delay_samples``
  (:class:`LoopConfig`), u(j) = 0 for j < 0: delta = 0 is the paper's timing, x(k+1) =
  plant(x(k), u(k)) (Eqs. (16)/(31)); delta = 1 the one-sample computation delay of a digital
  controller, x(k+1) = plant(x(k), u(k-1)). The histories keep u(k) at k (what the controller
  computed from y(k), the stamp of its force message), whatever delta.

:func:`sample_signals` is the compiled form the engine's loop calls; :class:`SampleSemantics`
is the same arithmetic for the nodes, which receive positions and r(k) as messages.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from numba import njit

from .commands import command_sample
from .sensor import SensorSettings, measured_position
from .spec import setting, validate

NS_PER_S = 1_000_000_000
COMMAND_EXOGENOUS = -1  # exogenous state index meaning w = r


def sample_period_ns(sample_period_s: float) -> int:
    """round(h 1e9): the integer nanoseconds between two samples."""
    return int(round(sample_period_s * 1e9))


def stamp_ns(k: int, period_ns: int) -> int:
    """The stamp (ns) of sample k."""
    return k * period_ns


def sample_of_ns(nanoseconds: int, period_ns: int) -> int:
    """The sample k whose stamp is nearest to ``nanoseconds``."""
    return (nanoseconds + period_ns // 2) // period_ns


def split_ns(nanoseconds: int) -> tuple[int, int]:
    """(sec, nanosec) of a stamp, as builtin_interfaces/Time holds it."""
    return nanoseconds // NS_PER_S, nanoseconds % NS_PER_S


MAX_ACTUATION_DELAY_SAMPLES = 1


@dataclass(frozen=True)
class LoopConfig:
    """The loop's timing beyond the sample period (scenario section ``loop``)."""

    actuation_delay_samples: int = setting(
        0,
        'Computation delay delta: u(k), computed from y(k), acts over [k + delta, k + delta '
        '+ 1] (u(j) = 0 for j < 0); 0: the paper, Eq. (16); 1: a digital controller whose '
        'force is applied at the next sample. G_f and the settings rules model it',
        unit='samples',
        symbol='delta',
        low=0,
        high=MAX_ACTUATION_DELAY_SAMPLES,
    )

    def __post_init__(self):
        validate(self)


class LoopSettings(NamedTuple):
    """What the compiled loop needs to know of a scenario's loop."""

    sample_period_s: float  # h
    decimation: int  # the controller updates at k % decimation == 0
    performance_index: int  # state index of y: 2 (performance mass - 1)
    exogenous_index: int  # state index of w, or COMMAND_EXOGENOUS for w = r
    stop_on_nonfinite: bool  # on_nonfinite 'error'
    record_every: int  # the controller's record is taken at k % record_every == 0
    sensor: SensorSettings  # how the controller's positions are measured
    actuation_delay: int  # delta: the plant advances over [k, k+1] with u(k - delta)


def exogenous_mass_index(scenario) -> int | None:
    """0-based mass whose position is w, or None when w = r."""
    choice = scenario.controller.exogenous_signal
    if choice == 'first_position':
        return 0
    if choice == 'actuated_position':
        return scenario.plant.actuated_index
    return None


def record_every(scenario) -> int:
    """Samples between two controller records: round(theta_record_period_s / h), >= 1; a
    period longer than the run is the run's length (one record, at k = 0, either way)."""
    every = int(round(scenario.theta_record_period_s / scenario.plant.sample_period_s))
    return max(1, min(every, scenario.n_samples))


def loop_settings(scenario) -> LoopSettings:
    exogenous = exogenous_mass_index(scenario)
    return LoopSettings(
        sample_period_s=scenario.plant.sample_period_s,
        decimation=scenario.controller.decimation,
        performance_index=2 * scenario.plant.performance_index,
        exogenous_index=COMMAND_EXOGENOUS if exogenous is None else 2 * exogenous,
        stop_on_nonfinite=scenario.controller.on_nonfinite == 'error',
        record_every=record_every(scenario),
        sensor=scenario.plant.sensor,
        actuation_delay=scenario.loop.actuation_delay_samples,
    )


@njit(cache=True, inline='always')
def sample_signals(settings, command_coeffs, state, k):
    """(r(k), z(k), z_meas(k), w(k)) from the command and the plant state at sample k.

    z = r - y of the true y (recorded, the metrics'); z_meas = r - y_meas and w (a position:
    the measured one) are what the controller sees. An ideal sensor gives z_meas = z.
    """
    command = command_sample(command_coeffs, k, settings.sample_period_s)
    sensor, output_index = settings.sensor, settings.performance_index
    output = state[output_index]
    performance = command - output
    measured = command - measured_position(sensor, output, k, output_index // 2)
    if settings.exogenous_index == COMMAND_EXOGENOUS:
        exogenous = command
    else:
        channel = settings.exogenous_index // 2
        exogenous = measured_position(sensor, state[settings.exogenous_index], k, channel)
    return command, performance, measured, exogenous


@dataclass(frozen=True)
class SampleSemantics:
    """The loop of a scenario as the controller node applies it to received messages."""

    decimation: int
    performance_mass_index: int  # 0-based
    exogenous_mass_index: int | None  # 0-based, None: w = r
    n_masses: int

    @classmethod
    def of(cls, scenario) -> SampleSemantics:
        return cls(
            decimation=scenario.controller.decimation,
            performance_mass_index=scenario.plant.performance_index,
            exogenous_mass_index=exogenous_mass_index(scenario),
            n_masses=scenario.plant.n_masses,
        )

    def updates_at(self, k: int) -> bool:
        """Whether the controller computes a new u at sample k (else u is held)."""
        return k % self.decimation == 0

    def signals(self, reference_m: float, positions_m) -> tuple[float, float]:
        """(z(k), w(k)) from r(k) and the measured positions (same arithmetic as offline: the
        z_meas and w of :func:`sample_signals`)."""
        performance = reference_m - positions_m[self.performance_mass_index]
        if self.exogenous_mass_index is None:
            return performance, reference_m
        return performance, positions_m[self.exogenous_mass_index]
