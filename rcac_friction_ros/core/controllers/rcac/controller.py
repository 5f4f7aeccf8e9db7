"""RCAC as a Python object (:class:`RcacController`) and its construction from a scenario's
plant (:func:`build`): the entry of the controller registry."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...kernel_call import on_first_call
from ...plant import PlantConfig
from ...spec import ConfigError
from ..base import STATUS_OK, ControllerNumericalError, apply_nonfinite_policy
from .config import RcacConfig
from .filter_design import filter_denominator, nominal_filter
from .force_bound import (
    BOUND_CEILING,
    BOUND_GROWTH,
    BOUND_LIMIT,
    BOUND_RESTART,
    BOUND_RESTARTS,
    BOUND_SIZE,
    BOUND_SQRT_ALPHA,
    BOUND_SQRT_WEIGHT,
    BOUND_START_LIMIT,
    BOUND_THETA0,
    BOUND_WEIGHT_OFFSET,
    BOUND_WINDOW,
)
from .kernel import SCRATCH_ROWS, RcacArrays, RcacSettings, rcac_record, rcac_step


class RcacNumericalError(ControllerNumericalError):
    """A non-finite value would have left the controller (policy 'error')."""


@dataclass
class RcacController:
    """RCAC as a callable object: ``step(performance_m, exogenous) -> control_force_n``.

    ``filter_numerator`` holds n_1, n_2, ... of G_f's numerator (of q^-1, q^-2, ...; see
    :func:`~.filter_design.filter_coefficients`), ``filter_denominator`` d_1, d_2, ... of its
    denominator 1 + sum_j d_j q^-j (empty: FIR). The arrays are the kernel's own, so the
    offline engine and the ROS controller node run identical arithmetic; ``step`` and
    ``record`` call the kernels' compiled code on them (core/kernel_call.py).
    """

    config: RcacConfig
    filter_numerator: np.ndarray
    filter_denominator: np.ndarray = field(default_factory=lambda: np.zeros(0))
    control_period_s: float = 1e-3  # h_c: the force bound's window counts control samples
    kernel_arrays: RcacArrays = field(init=False, repr=False)
    held_samples: int = field(init=False, default=0)

    def __post_init__(self):
        numerator = np.ascontiguousarray(self.filter_numerator, dtype=np.float64)
        denominator = np.ascontiguousarray(self.filter_denominator, dtype=np.float64)
        if (
            numerator.ndim != 1
            or numerator.size == 0
            or not np.all(np.isfinite(numerator))
            or not np.any(numerator != 0.0)
        ):
            raise ValueError('filter_numerator must be a non-empty finite vector, not all zero')
        if denominator.ndim != 1 or not np.all(np.isfinite(denominator)):
            raise ValueError('filter_denominator must be a finite vector')
        if denominator.size and np.max(np.abs(np.roots(np.r_[1.0, denominator]))) >= 1.0:
            raise ValueError('filter_denominator must be stable: allowed roots inside |q| < 1')
        self.filter_numerator, self.filter_denominator = numerator, denominator
        leading = numerator[np.flatnonzero(numerator)[0]]
        cfg = self.config
        self._settings = RcacSettings(
            order=cfg.order,
            row_scale=1.0 / leading if cfg.form == 'paper' else 1.0,
            sqrt_control_weight=math.sqrt(cfg.control_weight),
            forgetting_factor=cfg.forgetting_factor,
            force_limit_n=cfg.force_limit_n if cfg.saturation_enabled else math.inf,
            use_current_sample=bool(cfg.use_current_sample),
            n_numerator=numerator.size,
        )
        self._filter_coeffs = np.concatenate([numerator, denominator])
        self.reset()

    def _initial_bound(self) -> np.ndarray:
        """The ``bound`` array at reset (BOUND_* indices)."""
        cfg = self.config
        bound = np.zeros(BOUND_SIZE)
        bound[BOUND_LIMIT] = self._settings.force_limit_n
        bound[BOUND_CEILING] = max(cfg.force_limit_ceiling_n, cfg.force_limit_n)
        growing = cfg.saturation_enabled and cfg.force_limit_growth > 1.0
        bound[BOUND_GROWTH] = cfg.force_limit_growth if growing else 1.0
        bound[BOUND_WINDOW] = max(1, round(cfg.force_limit_window_s / self.control_period_s))
        bound[BOUND_SQRT_WEIGHT] = self._settings.sqrt_control_weight
        leading = self.filter_numerator[np.flatnonzero(self.filter_numerator)[0]]
        bound[BOUND_WEIGHT_OFFSET] = (self._settings.row_scale * leading) ** 2
        bound[BOUND_RESTART] = 1.0 if cfg.force_limit_restart else 0.0
        bound[BOUND_START_LIMIT] = cfg.force_limit_n
        bound[BOUND_SQRT_ALPHA] = math.sqrt(cfg.alpha)
        bound[BOUND_THETA0] = cfg.theta0
        return bound

    @property
    def learning_restarts(self) -> int:
        """How often the growing bound restarted the learning (force_limit_restart)."""
        return int(self.kernel_arrays.bound[BOUND_RESTARTS])

    @property
    def force_limit_now_n(self) -> float:
        """The force limit now (N): force_limit_n, grown (inf without saturation)."""
        return float(self.kernel_arrays.bound[BOUND_LIMIT])

    def describe(self) -> str:
        """One line for a log: the controller and its size."""
        model = self.config.nominal_model.describe()
        return f'RCAC n_c = {self.config.order}' + (f' (nominal model: {model})' if model else '')

    def reset(self) -> str:
        """theta = theta0, P = P0 = alpha I, all histories zero; adaptation enabled. Returns
        what was done, in words."""
        n = self.config.n_theta
        n_taps = self._filter_coeffs.size
        root_alpha = math.sqrt(self.config.alpha)  # S0 = sqrt(alpha) I
        self.kernel_arrays = RcacArrays(
            settings=self._settings,
            adapt=np.ones(1),
            filter_coeffs=self._filter_coeffs.copy(),
            theta=np.full(n, self.config.theta0, dtype=np.float64),
            p_sqrt=_scaled_identity(n, root_alpha),
            p_sqrt_t=_scaled_identity(n, root_alpha),
            regressor=np.zeros(n),
            phi_history=np.zeros((n_taps, n)),
            u_history=np.zeros(n_taps),
            scratch=np.zeros((len(SCRATCH_ROWS), n)),
            bound=self._initial_bound(),
        )
        on_first_call(self, '_step', rcac_step, self.kernel_arrays, 0.0, 0.0, 0.0)
        on_first_call(self, '_record', rcac_record, self.kernel_arrays, np.empty(1 + n))
        self.held_samples = 0
        return 'theta = theta0, P = alpha I, regressor histories cleared, adaptation enabled'

    @property
    def theta(self) -> np.ndarray:
        """theta(k), the kernel's own array (not a copy)."""
        return self.kernel_arrays.theta

    @property
    def covariance_sqrt(self) -> np.ndarray:
        """S with P = S S', the kernel's own array."""
        return self.kernel_arrays.p_sqrt

    @property
    def covariance(self) -> np.ndarray:
        """P = S S' (a new array)."""
        return self.covariance_sqrt @ self.covariance_sqrt.T

    def covariance_trace(self) -> float:
        """trace P = ||S||_F^2."""
        return float(np.sum(self.covariance_sqrt**2))

    @property
    def adaptation_enabled(self) -> bool:
        return bool(self.kernel_arrays.adapt[0] != 0.0)

    @adaptation_enabled.setter
    def adaptation_enabled(self, enabled: bool) -> None:
        self.kernel_arrays.adapt[0] = 1.0 if enabled else 0.0

    def set_adaptation(self, enabled: bool) -> str:
        """Enable or freeze the update of theta and P; what was done, in words."""
        self.adaptation_enabled = enabled
        return 'adaptation ' + ('enabled' if enabled else 'disabled')

    def record_labels(self) -> tuple[str, ...]:
        return self.config.record_labels()

    def record(self) -> np.ndarray:
        """[trace P, theta_1 .. theta_3nc] now (a new array)."""
        out = np.empty(1 + self.config.n_theta)
        self._record(self.kernel_arrays, out)
        return out

    def step(self, performance_m: float, exogenous: float, reference_m: float = 0.0) -> float:
        """Take z(k) (m) and w(k); return u(k) (N). Raises RcacNumericalError per policy.

        ``reference_m`` (r(k)) enters the control law only through z and, for
        exogenous_signal 'command', w; the growing force bound compares z with it.
        """
        control, status = self._step(
            self.kernel_arrays, float(performance_m), float(exogenous), float(reference_m)
        )
        if status == STATUS_OK:
            return control
        inputs = f'z = {performance_m!r}, w = {exogenous!r}'
        return apply_nonfinite_policy(self, control, status, RcacNumericalError, inputs)


def _scaled_identity(n: int, value: float) -> np.ndarray:
    """value I, (n, n)."""
    matrix = np.zeros((n, n))
    np.fill_diagonal(matrix, value)
    return matrix


def build(
    config: RcacConfig, plant: PlantConfig, actuation_delay_samples: int = 0
) -> RcacController:
    """RCAC with G_f from the nominal model at the control period (decimation h), of the path
    delayed by ``actuation_delay_samples`` (:func:`nominal_filter`)."""
    numerator = nominal_filter(plant, config, actuation_delay_samples)
    leading = numerator[np.flatnonzero(numerator)[0]] if np.any(numerator != 0.0) else 0.0
    smallest = 1.0 / np.finfo(np.float64).max  # below it, 1 / leading is not finite
    finite = np.all(np.isfinite(numerator)) and abs(leading) > smallest
    if not finite:
        given = bool(config.markov_parameters)
        raise ConfigError(
            'markov_parameters' if given else 'filter_mode',
            config.markov_parameters if given else config.filter_mode,
            'Markov parameters whose G_f is finite, with a leading one of finite inverse',
            reason='G_f is not finite' + ('' if given else " for the plant's nominal model"),
        )
    control_period_s = config.decimation * plant.sample_period_s
    denominator = filter_denominator(config, numerator.size, control_period_s)
    if denominator.size and np.max(np.abs(np.roots(np.r_[1.0, denominator]))) >= 1.0:
        # an m-fold pole: its expanded (direct-form) coefficients round to an unstable
        # polynomial once m is large (about 20 here), a perturbation of eps^(1/m)
        raise ConfigError(
            'filter_pole_rad_s',
            config.filter_pole_rad_s,
            "0 (FIR G_f), or filter_mode 'markov' (a shorter numerator)",
            reason=f'(q - p)^{denominator.size} rounds to an unstable denominator',
        )
    return RcacController(config, numerator, denominator, control_period_s)


TYPE = RcacConfig.controller_type
"""The ``controller.type`` of this controller (the registry reads it)."""
CONFIG = RcacConfig
"""The config class of this controller (the registry reads it)."""
