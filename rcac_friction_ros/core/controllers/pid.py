"""PID baseline: u = K_p e + I + K_d d_f + K_ff r, clipped to +-force_limit_n.

Follows the conventions of ros-controls/control_toolbox's ``Pid`` (ROS 2 Jazzy), at the constant
control period h_c = decimation h. At controller instant k, with the error e(k) = z(k) =
r(k) - y(k) (m):

    p(k)  = K_p e(k)                                          proportional
    i(k)  = I(k),  I(k+1) = clamp(I(k) + K_i h_c e(k), i_min, i_max)    integral (i-term form)
    v(k)  = (s(k) - s(k-1)) / h_c,  s = e or s = -y = e - r  backward difference
    d_f(k) = a_f d_f(k-1) + (1 - a_f) v(k),  a_f = exp(-h_c / T_f)      filtered rate (m/s)
    d(k)  = K_d d_f(k),  ff(k) = K_ff r(k)
    u_unsat(k) = p + i + d + ff,  u(k) = clamp(u_unsat, -u_max, u_max) if saturation_enabled

Integral. The gain sits inside the sum (control_toolbox's i-term, I in N). u(k) uses I(k), the
errors e(0..k-1); e(k) is integrated after u(k) is known (control_toolbox's order for its
none / conditional_integration strategies): forward Euler, I(z) / E(z) = K_i h_c / (z - 1),
and the saturation of u(k) can decide on e(k) without an algebraic loop. I always stays in
[integral_min_n, integral_max_n]. Anti-windup ``antiwindup``:

- 'none': e(k) is always integrated (windup bounded by the clamp only);
- 'conditional_integration': e(k) is not integrated while u(k) is saturated and e(k) pushes
  further into that limit (u_unsat > u_max and e > 0, or u_unsat < -u_max and e < 0; with the
  symmetric limit this is control_toolbox's test "saturated and e u_unsat > 0"). Without
  ``saturation_enabled`` u is never saturated and both strategies coincide.

Derivative. d_f is the first-order low-pass 1 / (T_f s + 1) of the error rate, discretised
ramp-invariant (first-order hold) so that D(z) = (1 - a_f) (z - 1) / (h_c (z - a_f)): exact
when s is linear between samples (on s = A t, d_f(k) = A (1 - a_f^k), the continuous filter's
response sampled). T_f = 0 gives a_f = 0, the raw difference v(k) exactly. The first sample
after reset has no predecessor: v = 0 there.

Where this differs from control_toolbox's Pid:

- the derivative is filtered (T_f; 0 is its raw difference) and may act on the measurement,
  s = -y, instead of the error (no derivative kick on a command step);
- no derivative kick after reset (control_toolbox takes e(-1) = 0, a first rate e(0) / dt);
- feedforward K_ff r, and a symmetric output limit (control_toolbox: u_min, u_max);
- strategies 'none' and 'conditional_integration' only (no 'back_calculation', no deprecated
  'legacy'); no error deadband (control_toolbox stops integrating for |e| <= machine epsilon);
- finite integral limits, default +-1000 N (control_toolbox: +-inf);
- a fixed period h_c instead of a dt per call;
- a non-finite z or r returns the last output and a status, the state untouched (the RCAC
  policy ``on_nonfinite``); control_toolbox returns NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from ..kernel_call import on_first_call
from ..phasor import angle_deg
from ..plant import PlantConfig
from ..spec import ConfigError, section, setting, validate
from .base import (
    CONTROLLER_RESPONSE_KEYS,
    STATUS_NONFINITE_INPUT,
    STATUS_NONFINITE_OUTPUT,
    STATUS_OK,
    ControllerConfigBase,
    ControllerNumericalError,
    apply_nonfinite_policy,
    auto_force_factor_setting,
    auto_settings_setting,
    decimation_setting,
    force_limit_setting,
    on_nonfinite_setting,
    saturation_setting,
)
from .nominal import NominalModelConfig

TYPE = 'pid'
ANTIWINDUP_STRATEGIES = ('conditional_integration', 'none')
DERIVATIVE_SOURCES = ('error', 'measurement')
RECORD_LABELS = (
    'p_term_n',
    'i_term_n',
    'd_term_n',
    'feedforward_n',
    'filtered_error_rate_mps',
    'unsaturated_control_n',
    'control_n',
    'integral_n',
)
"""The record: the four terms of the last output u(k), d_f(k), u_unsat(k), u(k), and I(k+1)
(the integral the next output uses; it differs from i_term_n by K_i h_c e(k) unless frozen).
With derivative_source 'measurement' the rate is that of -y."""
RECORD_SIZE = len(RECORD_LABELS)


class PidNumericalError(ControllerNumericalError):
    """A non-finite input or output under policy 'error' (the state was left unchanged)."""


class PidSettings(NamedTuple):
    """The fixed settings the kernel reads (from :class:`PidConfig` and h_c)."""

    proportional_gain_n_per_m: float  # K_p
    integral_gain_n_per_m_s: float  # K_i
    derivative_gain_n_s_per_m: float  # K_d
    feedforward_gain_n_per_m: float  # K_ff
    control_period_s: float  # h_c
    derivative_pole: float  # a_f = exp(-h_c / T_f), 0 for T_f = 0
    integral_min_n: float  # i_min
    integral_max_n: float  # i_max
    force_limit_n: float  # u_max, inf without saturation
    conditional_integration: bool
    derivative_on_measurement: bool  # s = -y = e - r instead of s = e


class PidArrays(NamedTuple):
    """Everything :func:`pid_step` reads and writes; each state array has shape (1,)."""

    settings: PidSettings
    integral_n: np.ndarray  # I(k+1): the i-term of the next output
    previous_input_m: np.ndarray  # s(k), the differentiated signal
    has_previous_input: np.ndarray  # bool: s(k) is valid (False after reset)
    error_rate_mps: np.ndarray  # d_f(k)
    control_n: np.ndarray  # u(k), the last output (returned on a non-finite step)
    p_term_n: np.ndarray  # p(k)
    i_term_n: np.ndarray  # i(k) = I(k)
    d_term_n: np.ndarray  # d(k)
    feedforward_n: np.ndarray  # ff(k)
    unsaturated_control_n: np.ndarray  # u_unsat(k)


_STATE_FIELDS = PidArrays._fields[1:]


@njit(cache=True)
def pid_step(arrays, performance_m, exogenous, reference_m):
    """One controller instant: u(k) (N) from z(k) = e(k) (m) and r(k) (m); (u, status).

    ``arrays`` is :attr:`PidController.kernel_arrays`; ``exogenous`` is not used. A non-finite
    z or r (STATUS_NONFINITE_INPUT) or u_unsat (STATUS_NONFINITE_OUTPUT, an overflow) returns
    the last output u(k-1) and leaves every state array as it was. No allocation.
    """
    settings = arrays.settings
    if not (math.isfinite(performance_m) and math.isfinite(reference_m)):
        return arrays.control_n[0], STATUS_NONFINITE_INPUT
    error = performance_m
    h_c = settings.control_period_s

    p_term = settings.proportional_gain_n_per_m * error
    i_term = arrays.integral_n[0]
    signal = error - reference_m if settings.derivative_on_measurement else error  # s(k)
    rate = 0.0  # v(k) = (s(k) - s(k-1)) / h_c
    if arrays.has_previous_input[0]:
        rate = (signal - arrays.previous_input_m[0]) / h_c
    pole = settings.derivative_pole
    filtered_rate = pole * arrays.error_rate_mps[0] + (1.0 - pole) * rate  # d_f(k)
    d_term = settings.derivative_gain_n_s_per_m * filtered_rate
    feedforward = settings.feedforward_gain_n_per_m * reference_m
    unsaturated = p_term + i_term + d_term + feedforward
    if not math.isfinite(unsaturated):
        return arrays.control_n[0], STATUS_NONFINITE_OUTPUT
    limit = settings.force_limit_n
    control = min(max(unsaturated, -limit), limit)

    # I(k+1): integrate e(k) unless u(k) is saturated and e(k) pushes further into the limit
    pushing = (unsaturated > limit and error > 0.0) or (unsaturated < -limit and error < 0.0)
    integral = i_term
    if not (settings.conditional_integration and pushing):
        integral += settings.integral_gain_n_per_m_s * h_c * error
    integral = min(max(integral, settings.integral_min_n), settings.integral_max_n)

    arrays.integral_n[0] = integral
    arrays.previous_input_m[0] = signal
    arrays.has_previous_input[0] = True
    arrays.error_rate_mps[0] = filtered_rate
    arrays.control_n[0] = control
    arrays.p_term_n[0] = p_term
    arrays.i_term_n[0] = i_term
    arrays.d_term_n[0] = d_term
    arrays.feedforward_n[0] = feedforward
    arrays.unsaturated_control_n[0] = unsaturated
    return control, STATUS_OK


@njit(cache=True)
def pid_record(arrays, out):
    """The record (:data:`RECORD_LABELS`, in that order) into ``out[0:RECORD_SIZE]``."""
    out[0] = arrays.p_term_n[0]
    out[1] = arrays.i_term_n[0]
    out[2] = arrays.d_term_n[0]
    out[3] = arrays.feedforward_n[0]
    out[4] = arrays.error_rate_mps[0]
    out[5] = arrays.unsaturated_control_n[0]
    out[6] = arrays.control_n[0]
    out[7] = arrays.integral_n[0]


@dataclass(frozen=True)
class PidConfig(ControllerConfigBase):
    """PID settings, validated on construction (each field's spec says what it may be).

    Gains are >= 0: with z = r - y and a positive force-to-position path, positive gains
    oppose the error. Every gain defaults to 0, as in control_toolbox: a PID given no gains
    applies no force rather than an untuned one that could destabilise an unknown plant (a
    scenario gives the gains, or gets them from the settings rule of :mod:`.pid_rule`).
    ``on_nonfinite`` 'error' raises PidNumericalError, 'hold' goes on with u(k) = u(k-1);
    either way the state is unchanged.
    """

    controller_type = TYPE
    proportional_gain_n_per_m: float = setting(
        0.0, 'Proportional gain: p = K_p e', unit='N/m', symbol='K_p', low=0.0
    )
    integral_gain_n_per_m_s: float = setting(
        0.0,
        'Integral gain: the i-term I accumulates K_i h_c e per control period',
        unit='N/(m s)',
        symbol='K_i',
        low=0.0,
    )
    derivative_gain_n_s_per_m: float = setting(
        0.0,
        'Derivative gain: d = K_d d_f, d_f the filtered rate',
        unit='N s/m',
        symbol='K_d',
        low=0.0,
    )
    derivative_filter_time_s: float = setting(
        0.0,
        'Time constant of the first-order low-pass of the rate, pole exp(-h_c / T_f)',
        unit='s',
        symbol='T_f',
        low=0.0,
        note='0: raw backward difference',
    )
    derivative_source: str = setting(
        'error',
        'Differentiated signal: error e = r - y, or measurement -y (no kick on command steps)',
        choices=DERIVATIVE_SOURCES,
    )
    feedforward_gain_n_per_m: float = setting(
        0.0, 'Command feedforward: ff = K_ff r', unit='N/m', symbol='K_ff', low=0.0
    )
    integral_min_n: float = setting(
        -1000.0, 'Lower clamp of the i-term I', unit='N', symbol='i_min', high=0.0
    )
    integral_max_n: float = setting(
        1000.0, 'Upper clamp of the i-term I', unit='N', symbol='i_max', low=0.0
    )
    antiwindup: str = setting(
        'conditional_integration',
        'conditional_integration: no integration while u is saturated and e pushes further; '
        'none: always integrate (the clamp still applies)',
        choices=ANTIWINDUP_STRATEGIES,
    )
    saturation_enabled: bool = saturation_setting()
    force_limit_n: float = force_limit_setting()
    on_nonfinite: str = on_nonfinite_setting()
    decimation: int = decimation_setting()
    auto_settings: bool = auto_settings_setting(
        'the gains (a triple closed-loop pole), the rate filter and the force bound (one mass '
        'only; core/controllers/pid_rule.py)'
    )
    auto_force_factor: float = auto_force_factor_setting()
    nominal_model: NominalModelConfig = section(
        NominalModelConfig, "The linear model the settings rule reads; default: the plant's own"
    )
    derived: tuple[str, ...] = ()
    """The settings the rule filled (auto_settings; set by the scenario loader, not a
    setting): a dumped scenario leaves them out, so they follow its model and command."""

    def __post_init__(self):
        validate(self)
        if (
            self.integral_gain_n_per_m_s > 0.0
            and self.integral_min_n == 0.0
            and self.integral_max_n == 0.0
        ):
            raise ConfigError(
                'integral_max_n',
                self.integral_max_n,
                '> 0 (or integral_min_n < 0) when integral_gain_n_per_m_s > 0',
                'a [0, 0] clamp disables the integral',
            )

    def record_labels(self) -> tuple[str, ...]:
        return RECORD_LABELS


@dataclass
class PidController:
    """PID as a callable object: ``step(performance_m, exogenous, reference_m) -> control_n``.

    ``control_period_s`` is h_c = decimation h. The arrays are the kernel's own and keep their
    identity across :meth:`reset`, so the offline engine and the ROS controller node run
    identical arithmetic on them.
    """

    config: PidConfig
    control_period_s: float
    kernel_arrays: PidArrays = field(init=False, repr=False)
    held_samples: int = field(init=False, default=0)

    def __post_init__(self):
        h_c = self.control_period_s
        if isinstance(h_c, bool) or not isinstance(h_c, (int, float, np.integer, np.floating)):
            raise ConfigError('control_period_s', h_c, '> 0 (finite)')
        h_c = float(h_c)
        if not (math.isfinite(h_c) and h_c > 0.0):
            raise ConfigError('control_period_s', h_c, '> 0 (finite)')
        self.control_period_s = h_c
        cfg = self.config
        filter_time_s = cfg.derivative_filter_time_s
        settings = PidSettings(
            proportional_gain_n_per_m=cfg.proportional_gain_n_per_m,
            integral_gain_n_per_m_s=cfg.integral_gain_n_per_m_s,
            derivative_gain_n_s_per_m=cfg.derivative_gain_n_s_per_m,
            feedforward_gain_n_per_m=cfg.feedforward_gain_n_per_m,
            control_period_s=h_c,
            derivative_pole=math.exp(-h_c / filter_time_s) if filter_time_s > 0.0 else 0.0,
            integral_min_n=cfg.integral_min_n,
            integral_max_n=cfg.integral_max_n,
            force_limit_n=cfg.force_limit_n if cfg.saturation_enabled else math.inf,
            conditional_integration=cfg.antiwindup == 'conditional_integration',
            derivative_on_measurement=cfg.derivative_source == 'measurement',
        )
        state = {name: np.zeros(1) for name in _STATE_FIELDS}
        state['has_previous_input'] = np.zeros(1, dtype=np.bool_)
        self.kernel_arrays = PidArrays(settings=settings, **state)
        on_first_call(self, '_step', pid_step, self.kernel_arrays, 0.0, 0.0, 0.0)
        on_first_call(self, '_record', pid_record, self.kernel_arrays, np.empty(RECORD_SIZE))

    def describe(self) -> str:
        """One line for a log: the controller and its gains."""
        c = self.config
        return (
            f'PID K_p = {c.proportional_gain_n_per_m:g} N/m, K_i = {c.integral_gain_n_per_m_s:g} '
            f'N/(m s), K_d = {c.derivative_gain_n_s_per_m:g} N s/m'
        )

    def reset(self) -> str:
        """Zero integral, rate, terms and last output; no previous sample (in place). Returns
        what was done, in words."""
        for name in _STATE_FIELDS:
            getattr(self.kernel_arrays, name)[0] = 0
        self.held_samples = 0
        return 'integral, derivative filter and last output cleared'

    @property
    def adaptation_enabled(self) -> bool:
        """Always False: PID has fixed gains."""
        return False

    def set_adaptation(self, enabled: bool) -> str:
        """A no-op; the message says so."""
        return f'PID does not adapt: set_adaptation({bool(enabled)}) changed nothing'

    def record_labels(self) -> tuple[str, ...]:
        return RECORD_LABELS

    def record(self) -> np.ndarray:
        """The :data:`RECORD_LABELS` values now (a new array)."""
        out = np.empty(RECORD_SIZE)
        self._record(self.kernel_arrays, out)
        return out

    def step(self, performance_m: float, exogenous: float, reference_m: float) -> float:
        """Take z(k) (m), w(k) (unused) and r(k) (m); return u(k) (N).

        Raises
        ------
        PidNumericalError
            Under policy 'error', for a non-finite z or r or an overflowing output; the state
            is unchanged (under 'hold' the last output is returned and counted).
        """
        control, status = self._step(
            self.kernel_arrays, float(performance_m), float(exogenous), float(reference_m)
        )
        if status == STATUS_OK:
            return control
        inputs = f'z = {performance_m!r}, r = {reference_m!r}'
        return apply_nonfinite_policy(self, control, status, PidNumericalError, inputs)


def build(
    config: PidConfig, plant: PlantConfig, actuation_delay_samples: int = 0
) -> PidController:
    """PID at the control period decimation h (neither the plant model nor the computation
    delay is used; the settings rule, :mod:`.pid_rule`, accounts for the delay)."""
    return PidController(config, config.decimation * plant.sample_period_s)


def frequency_response(
    config: PidConfig, control_period_s: float, omega_per_sample_rad: float
) -> tuple[complex, complex]:
    """(U/Z, U/R beyond Z) of the unsaturated PID at the tone W = Omega h_c (rad per sample).

    With q = e^{jW}: I = K_i h_c q^-1 / (1 - q^-1) e (integral of the errors up to k-1),
    D(q) = (1 - a_f)(1 - q^-1) / (h_c (1 - a_f q^-1)), so U/Z = K_p + I + K_d D and the
    direct path from r is K_ff (minus K_d D when the derivative acts on -y = e - r).
    """
    h_c = control_period_s
    delay = np.exp(-1j * omega_per_sample_rad)
    pole = 0.0
    if config.derivative_filter_time_s > 0.0:
        pole = math.exp(-h_c / config.derivative_filter_time_s)
    derivative = (1.0 - pole) * (1.0 - delay) / (h_c * (1.0 - pole * delay))
    integral = config.integral_gain_n_per_m_s * h_c * delay / (1.0 - delay)
    d_path = config.derivative_gain_n_s_per_m * derivative
    u_over_z = config.proportional_gain_n_per_m + integral + d_path
    u_over_r = complex(config.feedforward_gain_n_per_m)
    if config.derivative_source == 'measurement':
        u_over_r -= d_path
    return complex(u_over_z), u_over_r


TONE_RESPONSE_TITLE = 'PID controller, U = C(q) Z + (direct path from r) W, W = r (its gains)'
"""What :func:`tone_response` describes, in one line (the heading of rcac-sim's table)."""


def tone_response(
    config: PidConfig,
    final_record: np.ndarray,
    control_period_s: float,
    omega_per_sample_rad: float,
    phasors,
) -> dict:
    """The PID's own response at the tone W (rad per control sample), from its gains
    (:func:`frequency_response`): U/Z and, when it has one, U/W, the direct path from r. It
    has no poles to report and no residual (``final_record`` and ``phasors`` are not used)."""
    u_over_z, u_over_r = frequency_response(config, control_period_s, omega_per_sample_rad)
    response = dict.fromkeys(('controller_residual', *CONTROLLER_RESPONSE_KEYS))
    response['controller_gain_uz'] = abs(u_over_z)
    response['controller_phase_uz_deg'] = angle_deg(u_over_z)
    if u_over_r != 0.0:
        response['controller_gain_uw'] = abs(u_over_r)
        response['controller_phase_uw_deg'] = angle_deg(u_over_r)
    return response


CONFIG = PidConfig
"""The config class of this controller (the registry reads it)."""
