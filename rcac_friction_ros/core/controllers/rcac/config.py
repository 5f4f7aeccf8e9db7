"""The RCAC settings (:class:`RcacConfig`) and the two forms' relation."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...plant import PlantConfig, control_period_model_work_ns
from ...spec import ConfigError, section, setting, validate
from ..base import (
    ControllerConfigBase,
    auto_force_factor_setting,
    auto_settings_setting,
    decimation_setting,
    force_limit_setting,
    on_nonfinite_setting,
    saturation_setting,
)
from ..nominal import NominalModelConfig

TYPE = 'rcac'
FORMS = ('paper', 'standard')
EXOGENOUS_SIGNALS = ('command', 'first_position', 'actuated_position')
FILTER_MODES = ('markov', 'numerator')
RECORD_LABELS_HEAD = ('covariance_trace',)
"""The record is [trace P, theta_1 .. theta_3nc]."""


@dataclass(frozen=True)
class RcacConfig(ControllerConfigBase):
    """RCAC settings, validated on construction (each field's spec says what it may be).

    ``filter_pole_rad_s`` > 0 divides G_f by (1 - p q^-1)^m, p = exp(-omega_f h_c), m the
    numerator's length (h_c the control period): G_f = N(q) / (q - p)^m, a filter with a
    moderate target instead of the FIR's deadbeat one (not in the paper). ``on_nonfinite``
    'error' raises RcacNumericalError, 'hold' goes on with u(k) = u(k-1); either way theta and
    P keep their last finite values.
    """

    controller_type = TYPE
    order: int = setting(
        20, 'n_c of Eqs. (19)/(34); theta has 3 n_c entries', symbol='n_c', low=1, high=200
    )
    form: str = setting(
        'paper',
        'paper: target form of Eqs. (20)-(22), alpha and R_u dimensionless; standard: plant '
        'units (docs/reproduction.md, "RCAC forms")',
        choices=FORMS,
    )
    alpha: float = setting(
        0.1, 'alpha of P_0 = alpha I, Eq. (22)', symbol='alpha', low=0.0, low_open=True
    )
    theta0: float = setting(
        0.0, 'theta_0 of Eq. (20), initial value of every entry of theta', symbol='theta_0'
    )
    control_weight: float = setting(
        0.0,
        'R_u, control weight of the retrospective cost (not in the paper), scaled per form',
        symbol='R_u',
        low=0.0,
    )
    forgetting_factor: float = setting(
        1.0,
        'lambda of the RLS update, 1: none (not in the paper)',
        symbol='lambda',
        low=0.0,
        low_open=True,
        high=1.0,
    )
    exogenous_signal: str = setting(
        'command',
        'Third regressor block: command r, Eq. (19); first_position q1, Eq. (34); '
        'actuated_position, the position of plant.actuated_mass',
        choices=EXOGENOUS_SIGNALS,
    )
    relative_degree: int = setting(
        0,
        'd of the path u -> z used by G_f',
        symbol='d',
        low=0,
        high=20,
        note='0: from the Markov parameters',
    )
    filter_terms: int = setting(1, 'Markov parameters in G_f, from H_d on', low=1, high=20)
    filter_mode: str = setting(
        'markov',
        'markov: G_f = sum_i H_i q^-i; numerator: sampled numerator of u -> z',
        choices=FILTER_MODES,
    )
    filter_pole_rad_s: float = setting(
        0.0,
        'omega_f: G_f = N(q) / (q - p)^m, p = exp(-omega_f h_c); 0: FIR G_f (not in the paper)',
        unit='rad/s',
        symbol='omega_f',
        low=0.0,
    )
    markov_parameters: tuple[float, ...] = setting(
        (),
        'H_1, H_2, ... of u -> z, sign included; omitted: from the nominal model',
        symbol='H_i',
        max_items=1000,
        default_note='from the nominal model',
    )
    saturation_enabled: bool = saturation_setting()
    force_limit_n: float = force_limit_setting()
    force_limit_growth: float = setting(
        1.0,
        'Factor the force limit grows by after a window in which u saturated more than half '
        'the time and sum z^2 did not fall by half (1: a fixed limit; docs/control.md, "A '
        'force bound that grows")',
        low=1.0,
    )
    force_limit_window_s: float = setting(
        0.5, 'Window of the force limit growth', unit='s', low=0.0, low_open=True, high=3600.0
    )
    force_limit_restart: bool = setting(
        False,
        'Once the output follows after the force limit grew: restart the learning (theta0, P0) '
        'with (R_u + rho) / rho divided by the growth (rho = 1 in the paper form, H_d^2 in the '
        'standard form): the stiffer loop that the friction the growth revealed needs',
    )
    force_limit_ceiling_n: float = setting(
        0.0,
        'The most the force limit grows to (at least force_limit_n)',
        unit='N',
        low=0.0,
        note='0: force_limit_n (no growth)',
    )
    on_nonfinite: str = on_nonfinite_setting()
    decimation: int = decimation_setting()
    use_current_sample: bool = setting(
        False,
        'false: z and w enter the regressor from lag 1, Eq. (19); true: from lag 0',
    )
    auto_settings: bool = auto_settings_setting(
        'the force bound, control_weight and alpha (a chain: the structure too) '
        '(docs/control.md, "Settings from the model")'
    )
    auto_force_factor: float = auto_force_factor_setting()
    auto_accuracy: float = setting(
        5e-5,
        'epsilon of the rule: the RMS z / A the control weight aims at',
        low=0.0,
        low_open=True,
    )
    nominal_model: NominalModelConfig = section(
        NominalModelConfig, "The linear model G_f is built from; default: the plant's own"
    )
    derived: tuple[str, ...] = ()
    """The settings the rule filled (auto_settings; set by the scenario loader, not a
    setting): a dumped scenario leaves them out, so they follow its model and command."""

    def __post_init__(self):
        validate(self)
        if not math.isfinite(self.n_theta * self.alpha):  # trace P_0, recorded from the start
            largest = np.finfo(np.float64).max / self.n_theta
            raise ConfigError(
                'alpha',
                self.alpha,
                f'<= {largest:.3g} for order {self.order} (trace P_0 = 3 n_c alpha finite)',
            )
        if self.markov_parameters and self.nominal_model != NominalModelConfig():
            raise ConfigError(
                'nominal_model',
                allowed='its defaults when markov_parameters are given (they define G_f)',
            )
        if self.filter_mode == 'numerator' and self.markov_parameters:
            raise ConfigError(
                'filter_mode',
                self.filter_mode,
                "'markov' with markov_parameters given (the numerator is the nominal model's)",
            )

    @property
    def n_theta(self) -> int:
        return 3 * self.order

    def record_labels(self) -> tuple[str, ...]:
        """Names of the recorded values: trace P, then theta_1 .. theta_3nc."""
        return (*RECORD_LABELS_HEAD, *(f'theta_{i + 1}' for i in range(self.n_theta)))

    def filter_taps_bound(self, n_masses: int) -> int:
        """At most this many taps of G_f (numerator and denominator) for ``n_masses`` masses.

        The numerator: 2 N for filter_mode 'numerator', else d + filter_terms - 1 with d at
        most the given Markov parameters or the count taken from the model
        (:func:`~.filter_design.nominal_filter`); a filter pole adds as many denominator taps.
        """
        if self.filter_mode == 'numerator':
            numerator = 2 * n_masses
        else:
            model_count = self.relative_degree + self.filter_terms + 2 * n_masses + 2
            degree = max(self.relative_degree, len(self.markov_parameters), model_count)
            numerator = degree + self.filter_terms - 1
        return 2 * numerator if self.filter_pole_rad_s > 0.0 else numerator

    def update_work_ns(self, n_masses: int) -> float:
        """Estimated time of one RCAC step (ns): 200 + 10 n + 1.1 n^2 for n = 3 n_c (the
        square-root RLS update), plus 2 n per G_f tap (filtering and shifting Phi).

        Measured per sample with one mass, Dahl friction (loop and plant included): 1.1 us
        (n_c = 5), 4.7 us (20), 25.6 us (50), 92.6 us (100), 374 us (200).
        """
        n = self.n_theta
        return 200.0 + 10.0 * n + 1.1 * n * n + 2.0 * n * self.filter_taps_bound(n_masses)

    def build_work_ns(self, plant: PlantConfig, substeps: int) -> float:
        """G_f from the nominal model: :func:`control_period_model` once for the Markov
        parameters and once more for filter_mode 'numerator'; nothing for given ones."""
        if self.markov_parameters:
            return 0.0
        models = 2 if self.filter_mode == 'numerator' else 1
        n_fine = substeps * self.decimation
        return models * control_period_model_work_ns(plant.n_masses, n_fine)


def paper_to_standard(
    alpha_paper: float, control_weight_paper: float, leading_markov: float
) -> tuple[float, float]:
    """(alpha, R_u) of the standard form equivalent to the paper form's, given H_d."""
    return alpha_paper / leading_markov**2, control_weight_paper * leading_markov**2
