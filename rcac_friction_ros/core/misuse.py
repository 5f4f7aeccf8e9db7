"""Misuse checks (issue 17, item 6): a run whose control force says a setting is wrong.

Two checks on the control force u of a run, each giving one :class:`MisuseWarning` with a
one-line message that names the scenario keys to look at:

- **start-up spike** (:data:`STARTUP_SPIKE`): peak |u| over the run is more than
  :data:`SPIKE_RATIO` (100) times the RMS of u over the run,
  peak |u| > 100 sqrt(sum_k u(k)^2 / n). The RMS is over the whole run (every sample, the
  spike included), as "its RMS u" reads: it is defined for every run, a step or one shorter
  than a command period too. Two consequences: peak |u| <= sqrt(n) RMS u for any n samples
  (the peak is one of them), so a run of at most 10,000 samples (10 s at 1 kHz) cannot trip
  the check; and a run that keeps its spike and settles to a steady force trips it once it is
  long enough, as the steady samples dilute the spike (the paper's 1-DOF examples sit at
  20-93 x at their own 100 s; ``example_5_3_pid`` reaches 100 x after about 170 s). A run
  with u = 0 throughout (peak 0, RMS 0) does not trip it. The last period's RMS is the steady
  force instead (``rms_u_last_period_n``); it is not used here.
- **saturated** (:data:`SATURATED`): with ``controller.saturation_enabled``, |u| is at the force
  limit (|u| >= ``force_limit_n`` (1 - :data:`LIMIT_RTOL`)) in more than
  :data:`SATURATED_FRACTION` (half) of the samples of the steady-metric window
  (:func:`~.metric_fold.metric_window`: the last command period, the last 10 % of the run for
  a step); not checked without saturation or for a run shorter than the window.

Offline, :func:`misuse_warnings` takes the reductions of a finished run (``analysis.analyse``
puts them in its ``misuse`` entry; ``rcac-sim`` and ``rcac-analyze`` print each as one
``warning:`` line). Online, :class:`MisuseMonitor` folds u sample by sample in O(1) (running
sum of u^2 and peak, a ring buffer of at-limit flags over the window) and reports a check the
sample it first trips; the controller node publishes it as a fault event on ``/rcac/events``.
Non-finite values are never checked (a NaN or infinite peak or RMS: no warning).

Standard library only. ``interface/events.py`` declares the same two codes as fault codes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

STARTUP_SPIKE = 'startup_spike'
"""Code of the start-up spike check (also its fault on ``/rcac/events``)."""
SATURATED = 'saturated'
"""Code of the saturation check (also its fault on ``/rcac/events``)."""
CODES = (STARTUP_SPIKE, SATURATED)

SPIKE_RATIO = 100.0
"""Peak |u| beyond this many times the run's RMS u is a start-up spike (issue 17)."""
SATURATED_FRACTION = 0.5
"""More than this fraction of the window's samples at the force limit is saturation."""
LIMIT_RTOL = 1e-9
"""|u| >= force_limit_n (1 - LIMIT_RTOL) counts as at the limit (a clipped u equals it)."""
REARM_FACTOR = 0.5
"""Online: a tripped check re-arms once its quantity (peak / RMS u, the saturated fraction)
has fallen to this fraction of its threshold (50 x, a quarter of the window), so that a
quantity hovering at the threshold does not publish an event every few samples."""


@dataclass(frozen=True)
class MisuseWarning:
    """One tripped check.

    Attributes
    ----------
    code : :data:`STARTUP_SPIKE` or :data:`SATURATED`.
    message : one line for a person: the numbers and the scenario keys to look at.
    settings : the dotted scenario keys the message names, in its order.
    numbers : what the check compared (start-up spike: ``peak_abs_u_n``, ``rms_u_n`` (N),
        ``ratio``, ``threshold``; saturated: ``force_limit_n`` (N), ``saturated_samples``,
        ``window_samples``, ``fraction``, ``threshold``).
    """

    code: str
    message: str
    settings: tuple[str, ...]
    numbers: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready: ``code``, ``message``, ``settings`` (a list), then the numbers."""
        return {
            'code': self.code,
            'message': self.message,
            'settings': list(self.settings),
            **self.numbers,
        }


def at_limit_n(force_limit_n: float) -> float:
    """The |u| from which u counts as at the force limit ``force_limit_n`` (N)."""
    return force_limit_n * (1.0 - LIMIT_RTOL)


def _derived(controller) -> tuple[str, ...]:
    """The settings the settings rule filled (RcacConfig.derived; none for other types)."""
    return tuple(getattr(controller, 'derived', ()))


def _spike_advice(controller) -> tuple[str, tuple[str, ...]]:
    """(advice, keys) of a start-up spike for this controller."""
    bounded = controller.saturation_enabled
    kind = controller.controller_type
    if kind == 'rcac' and not bounded:
        keys = (
            'controller.saturation_enabled',
            'controller.force_limit_n',
            'controller.auto_settings',
            'controller.alpha',
        )
        return (
            'bound the force (controller.saturation_enabled with controller.force_limit_n, or '
            'controller.auto_settings) or lower controller.alpha',
            keys,
        )
    if kind == 'rcac' and 'force_limit_n' in _derived(controller):
        keys = ('controller.auto_force_factor', 'controller.force_limit_n', 'controller.alpha')
        return (
            'lower controller.auto_force_factor (the settings rule set controller.force_limit_n '
            'from it) or controller.alpha',
            keys,
        )
    if kind == 'rcac':
        return (
            'lower controller.force_limit_n or controller.alpha',
            ('controller.force_limit_n', 'controller.alpha'),
        )
    if kind == 'pid':
        gains = ('controller.derivative_gain_n_s_per_m', 'controller.derivative_source')
        kick = (
            'controller.derivative_gain_n_s_per_m and controller.derivative_source '
            '(measurement: no kick from the command)'
        )
        if bounded:
            return f'lower controller.force_limit_n, or look at {kick}', (
                'controller.force_limit_n',
                *gains,
            )
        return (
            f'look at {kick}, or bound the force (controller.saturation_enabled, '
            'controller.force_limit_n)',
            (*gains, 'controller.saturation_enabled', 'controller.force_limit_n'),
        )
    if bounded:
        return 'lower controller.force_limit_n', ('controller.force_limit_n',)
    return (
        'bound the force (controller.saturation_enabled, controller.force_limit_n)',
        ('controller.saturation_enabled', 'controller.force_limit_n'),
    )


def spike_warning(peak_abs_u_n: float | None, rms_u_n: float | None, controller):
    """The start-up spike check: a :class:`MisuseWarning` if peak |u| > 100 RMS u, else None.

    Parameters
    ----------
    peak_abs_u_n : max |u| over the run (N); None or non-finite: not checked.
    rms_u_n : RMS of u over the run (N); None or non-finite: not checked.
    controller : the run's controller config (``controller_type``, ``saturation_enabled``,
        ``force_limit_n``, RCAC's ``derived``): which keys the message names.
    """
    if peak_abs_u_n is None or rms_u_n is None:
        return None
    if not (math.isfinite(peak_abs_u_n) and math.isfinite(rms_u_n)):
        return None
    if not peak_abs_u_n > SPIKE_RATIO * rms_u_n:  # u = 0 throughout: 0 > 0 is false
        return None
    ratio = peak_abs_u_n / rms_u_n
    advice, keys = _spike_advice(controller)
    message = (
        f"start-up spike: peak |u| {peak_abs_u_n:.4g} N is {ratio:.4g} x the run's RMS u "
        f'{rms_u_n:.4g} N (more than {SPIKE_RATIO:g} x): {advice}'
    )
    numbers = {
        'peak_abs_u_n': peak_abs_u_n,
        'rms_u_n': rms_u_n,
        'ratio': ratio,
        'threshold': SPIKE_RATIO,
    }
    return MisuseWarning(STARTUP_SPIKE, message, keys, numbers)


def saturation_warning(
    saturated_samples: int | None,
    window_samples: int | None,
    controller,
    window_label: str = 'the last command period',
):
    """The saturation check: a :class:`MisuseWarning` if more than half of the window's
    samples are at the force limit, else None.

    Parameters
    ----------
    saturated_samples : samples of the window with |u| at the limit (:func:`at_limit_n`);
        None: not checked (saturation disabled, no window).
    window_samples : samples in the window (> 0), or None.
    controller : the run's controller config (``saturation_enabled``, ``force_limit_n``,
        RCAC's ``derived``).
    window_label : what the window is, for the message (``metric_fold.metric_window_label``).
    """
    if not controller.saturation_enabled or saturated_samples is None or not window_samples:
        return None
    fraction = saturated_samples / window_samples
    if not fraction > SATURATED_FRACTION:
        return None
    limit_n = controller.force_limit_n
    if 'force_limit_n' in _derived(controller):
        advice = (
            'raise controller.auto_force_factor (the settings rule set controller.force_limit_n '
            'from it), or give controller.force_limit_n'
        )
        keys = ('controller.auto_force_factor', 'controller.force_limit_n')
    else:
        advice, keys = 'raise controller.force_limit_n', ('controller.force_limit_n',)
    message = (
        f'saturated: |u| at the force limit {limit_n:.4g} N in {100.0 * fraction:.1f} % of the '
        f'samples of {window_label} ({saturated_samples} of {window_samples}, more than '
        f'{100.0 * SATURATED_FRACTION:g} %): {advice}'
    )
    numbers = {
        'force_limit_n': limit_n,
        'saturated_samples': saturated_samples,
        'window_samples': window_samples,
        'fraction': fraction,
        'threshold': SATURATED_FRACTION,
    }
    return MisuseWarning(SATURATED, message, keys, numbers)


def misuse_warnings(
    peak_abs_u_n: float | None,
    rms_u_n: float | None,
    saturated_samples: int | None,
    window_samples: int | None,
    controller,
    window_label: str = 'the last command period',
) -> list[MisuseWarning]:
    """Both checks of a finished run (see the module docstring); the tripped ones, in the
    order start-up spike, saturated (empty: the run shows no misuse)."""
    checks = (
        spike_warning(peak_abs_u_n, rms_u_n, controller),
        saturation_warning(saturated_samples, window_samples, controller, window_label),
    )
    return [warning for warning in checks if warning is not None]


class MisuseMonitor:
    """Both checks online, one control sample at a time: ``update(u)`` returns the checks that
    trip at this sample (usually none).

    O(1) per sample and no allocation: the running sum of u^2 (added in sample order, as
    ``MetricFold`` adds a run, so at the end of a run the RMS and peak equal the offline
    run's), the running peak |u|, and a ring buffer of at-limit flags over the last
    ``window_samples`` samples with their count. The saturation check waits until the window
    is full.

    A check is reported once, the sample it first trips, then latched; it re-arms once its
    quantity has fallen to :data:`REARM_FACTOR` of its threshold (peak / RMS u <= 50, at most a
    quarter of the window at the limit) and is reported again if it trips again. Non-finite u
    is skipped (the controller node never publishes one).

    Parameters
    ----------
    controller : the controller config (``saturation_enabled``, ``force_limit_n``,
        ``controller_type``, RCAC's ``derived``).
    window_samples : samples of the saturation window (the run's steady-metric window:
        ``metric_fold.metric_window`` of the scenario's run); None or 0: no saturation check.
    window_label : what that window is, for the message.
    """

    def __init__(
        self,
        controller,
        window_samples: int | None,
        window_label: str = 'the last command period',
    ):
        self._controller = controller
        self._window = int(window_samples or 0) if controller.saturation_enabled else 0
        self._window_label = window_label
        self._at_limit_n = at_limit_n(controller.force_limit_n)
        self._flags = bytearray(self._window)
        self.reset()

    def reset(self) -> None:
        """Forget every sample: the run starts again (both checks re-armed)."""
        self._samples = 0
        self._sum_squares = 0.0
        self._peak = 0.0
        self._flags[:] = bytes(self._window)
        self._next = 0
        self._saturated = 0
        self._spike_latched = False
        self._saturation_latched = False

    @property
    def samples(self) -> int:
        """Samples folded since the start (or the last reset)."""
        return self._samples

    @property
    def peak_abs_u_n(self) -> float:
        """max |u| so far (N); 0 before any sample."""
        return self._peak

    @property
    def rms_u_n(self) -> float | None:
        """RMS of u so far (N); None before any sample."""
        return math.sqrt(self._sum_squares / self._samples) if self._samples else None

    @property
    def saturated_samples(self) -> int | None:
        """Samples of the last window at the limit; None without the check or a full window."""
        if not self._window or self._samples < self._window:
            return None
        return self._saturated

    def update(self, control_n: float, limit_n: float | None = None) -> tuple[MisuseWarning, ...]:
        """Fold in u(k) (N); the checks that trip at this sample (a tuple, usually empty).
        ``limit_n``: the force limit now, when it grows (RCAC's force_limit_growth)."""
        if not math.isfinite(control_n):
            return ()
        self._samples += 1
        self._sum_squares += control_n * control_n
        magnitude = abs(control_n)
        if magnitude > self._peak:
            self._peak = magnitude
        tripped = ()
        rms_n = math.sqrt(self._sum_squares / self._samples)
        if self._spike_latched:
            self._spike_latched = not self._peak <= REARM_FACTOR * SPIKE_RATIO * rms_n
        elif self._peak > SPIKE_RATIO * rms_n:
            self._spike_latched = True
            tripped = (spike_warning(self._peak, rms_n, self._controller),)
        if self._window:
            at_limit = self._at_limit_n if limit_n is None else at_limit_n(limit_n)
            flag = 1 if magnitude >= at_limit else 0
            slot = self._next
            self._saturated += flag - self._flags[slot]
            self._flags[slot] = flag
            self._next = slot + 1 if slot + 1 < self._window else 0
            if self._samples >= self._window:
                tripped += self._check_saturation()
        return tripped

    def _check_saturation(self) -> tuple[MisuseWarning, ...]:
        fraction = self._saturated / self._window
        if self._saturation_latched:
            self._saturation_latched = fraction > REARM_FACTOR * SATURATED_FRACTION
            return ()
        if not fraction > SATURATED_FRACTION:
            return ()
        self._saturation_latched = True
        warning = saturation_warning(
            self._saturated, self._window, self._controller, self._window_label
        )
        return (warning,)


__all__ = [
    'CODES',
    'LIMIT_RTOL',
    'REARM_FACTOR',
    'SATURATED',
    'SATURATED_FRACTION',
    'SPIKE_RATIO',
    'STARTUP_SPIKE',
    'MisuseMonitor',
    'MisuseWarning',
    'at_limit_n',
    'misuse_warnings',
    'saturation_warning',
    'spike_warning',
]
