"""G_f, the filter of the retrospective performance: from the Markov parameters or the sampled
numerator of u -> z of the nominal linear model, or from given Markov parameters."""

from __future__ import annotations

import math

import numpy as np

from ...plant import (
    PlantConfig,
    control_period_model,
    delayed_control_period_model,
    markov_parameters,
)
from ...spec import ConfigError
from ..nominal import nominal_plant
from .config import RcacConfig


def transfer_numerator(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Numerator coefficients (highest power first) of c (qI - a)^-1 b for one input and one
    output, over the denominator det(qI - a): det(qI - a + b c) - det(qI - a), each from the
    eigenvalues (numpy.poly), the arithmetic of scipy.signal.ss2tf with D = 0."""
    return np.poly(a - b @ c) - np.poly(a)


def nominal_filter(
    plant: PlantConfig, config: RcacConfig, actuation_delay_samples: int = 0
) -> np.ndarray:
    """Numerator of G_f for u -> z (z = r - y, hence the minus) from the nominal linear model
    (``config.nominal_model`` of ``plant``, :mod:`..nominal`).

    The path is force on the actuated mass -> position of the performance mass, sampled at the
    control period (decimation h); given ``markov_parameters`` win.

    With a computation delay delta = ``actuation_delay_samples`` (``loop``, core/loop.py: u(k)
    acts over [k + delta, k + delta + 1]) the path is the delayed one the controller sees
    (``plant.delayed_control_period_model``; at decimation 1 q^-delta times the plant, so G_f
    of Eq. (21) shifts by delta samples: H_d q^-d becomes H_d q^-(d + delta)). Given
    ``markov_parameters`` and ``relative_degree`` are the plant's, as the paper prints them:
    delta zeros go before the H_i and d counts delta more; at decimation > 1 the delay is a
    fraction of the control period, which given Markov parameters cannot carry (refused).
    """
    delay = actuation_delay_samples
    shift = delay // config.decimation  # whole control periods of delay
    if config.markov_parameters:
        if delay % config.decimation:
            raise ConfigError(
                'markov_parameters',
                config.markov_parameters,
                'none (G_f from the nominal model) with decimation > 1 and '
                'loop.actuation_delay_samples > 0',
                reason='the delay is a fraction of the control period',
            )
        markov = np.r_[np.zeros(shift), np.asarray(config.markov_parameters)]
        return filter_coefficients(config, markov, degree_shift=shift)
    plant = nominal_plant(plant, config.nominal_model)
    count = config.relative_degree + shift + config.filter_terms + 2 * plant.n_masses + 2
    markov_u_to_z = -markov_parameters(plant, count, config.decimation, delay)
    numerator = None
    if config.filter_mode == 'numerator':
        numerator = -_delayed_numerator(plant, config.decimation, delay)
    return filter_coefficients(config, markov_u_to_z, numerator, degree_shift=shift)


def _delayed_numerator(plant: PlantConfig, decimation: int, delay_samples: int) -> np.ndarray:
    """Numerator n_1, n_2, ... (of q^-1, q^-2, ...) of force -> performance position at the
    control period, over q^m (m its length): the sampled numerator of G_f's filter_mode
    'numerator'. With a computation delay, x(m+1) = A x + B_now u(m) + B_before u(m-1)
    (``plant.delayed_control_period_model``), so y / u = (q N_now(q) + N_before(q)) / (q
    det(qI - A)): one coefficient more, and N_now = 0 (exactly) when the delay is a whole
    control period."""
    if delay_samples == 0:
        return transfer_numerator(*control_period_model(plant, decimation))[1:]
    a_step, b_now, b_before, c_out = delayed_control_period_model(plant, decimation, delay_samples)
    now = transfer_numerator(a_step, b_now, c_out)[1:]
    before = transfer_numerator(a_step, b_before, c_out)[1:]
    return np.r_[now, 0.0] + np.r_[0.0, before]


def filter_coefficients(
    config: RcacConfig,
    markov_u_to_z: np.ndarray,
    numerator_u_to_z: np.ndarray | None = None,
    degree_shift: int = 0,
) -> np.ndarray:
    """G_f coefficients [g_1, g_2, ...] of q^-1, q^-2, ... (sign of u -> z included).

    ``markov_u_to_z`` are H_1, H_2, ...; the relative degree d is the first index whose
    |H_i| exceeds 1e-9 of the largest given (or ``config.relative_degree`` + ``degree_shift``
    if set: the control periods a computation delay adds, :func:`nominal_filter`).
    """
    markov = np.asarray(markov_u_to_z, dtype=np.float64)
    if config.filter_mode == 'numerator':
        if numerator_u_to_z is None:
            raise ValueError("filter_mode 'numerator' needs the model's sampled numerator")
        return np.asarray(numerator_u_to_z, dtype=np.float64).copy()
    given = bool(config.markov_parameters)  # else from the nominal model
    given_degree = config.relative_degree + degree_shift if config.relative_degree else 0
    degree = given_degree or relative_degree(markov)
    needed = degree + config.filter_terms - 1
    if markov.size < needed:
        raise ConfigError(
            'markov_parameters',
            tuple(markov.tolist()),
            f'at least {needed} values (relative degree {degree} + filter_terms - 1)',
            reason=f'{markov.size} values',
        )
    coeffs = np.zeros(needed)
    coeffs[degree - 1 :] = markov[degree - 1 : needed]
    if coeffs[degree - 1] == 0.0:
        field = 'markov_parameters' if given else 'relative_degree'
        value = config.markov_parameters if given else config.relative_degree
        raise ConfigError(
            field,
            value,
            'a nonzero leading Markov parameter H_d (or relative_degree 0: from the model)',
            reason=f'H_{degree} = 0',
        )
    return coeffs


def filter_denominator(config: RcacConfig, n_numerator: int, control_period_s: float):
    """d_1..d_m of (1 - p q^-1)^m, p = exp(-omega_f h_c), m = n_numerator; empty if omega_f = 0."""
    if config.filter_pole_rad_s == 0.0:
        return np.zeros(0)
    pole = math.exp(-config.filter_pole_rad_s * control_period_s)
    return np.poly(np.full(n_numerator, pole))[1:]


def relative_degree(markov: np.ndarray, rtol: float = 1e-9) -> int:
    """First index i (1-based) with |H_i| > rtol max|H|."""
    markov = np.abs(np.asarray(markov, dtype=np.float64))
    if markov.size == 0 or markov.max() == 0.0:
        raise ConfigError(
            'markov_parameters', tuple(markov.tolist()), 'a nonzero H_i', reason='all zero'
        )
    return int(np.argmax(markov > rtol * markov.max())) + 1
