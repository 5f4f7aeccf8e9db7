"""The final-theta RCAC controller's own frequency response at a command tone.

From the final theta = [M_1..M_nc, N_1..N_nc, Q_1..Q_nc] of Eq. (19)/(34):
U = (N(e^{jW}) Z + Q(e^{jW}) W_exo) / (1 - M(e^{jW})), with W = Omega h_c the tone in rad per
controller sample (h_c = decimation h), M(e^{jW}) = sum_i M_i e^{-j i W} and likewise N, Q.
An internal model of the tone is a controller pole at exp(+-j W), i.e. 1 - M(e^{jW}) = 0
(core/analysis.py: Eqs. (29)-(30) hold whenever y tracks r, whatever the controller).
"""

from __future__ import annotations

import numpy as np

from ...phasor import angle_deg, ratio_or_none, sum_of_products
from ..base import CONTROLLER_RESPONSE_KEYS

INTERNAL_MODEL_THRESHOLD = 1.0e-2
"""|1 - M(e^{jW})| below this counts as a controller pole at exp(+-j W) (dimensionless).

For a generic controller |1 - M| is of order 1 (0.6 .. 1.2 in the converged 1-DOF runs); an
exact resonator gives 0 to rounding. Caveat: at W ~ 3e-4 rad/sample (Examples 5.x) a pole at
z = 1 lies only W from exp(j W), so an integrator with |sum_i i M_i| < 30 also passes this test;
``controller_nearest_pole_distance`` tells the two apart (a resonator's pole is much closer
than W).
"""
TONE_RESPONSE_TITLE = (
    'Final-theta controller, U = (N Z + Q W) / (1 - M) (Eq. (19)/(34); '
    f'internal model: |1-M| < {INTERNAL_MODEL_THRESHOLD})'
)
"""What :func:`tone_response` describes, in one line (the heading of rcac-sim's table)."""


def controller_polynomials(
    theta: np.ndarray, omega_per_sample_rad: float
) -> tuple[complex, complex, complex]:
    """(M, N, Q)(e^{jW}) = sum_i (M_i, N_i, Q_i) e^{-j i W} of theta, Eq. (19)/(34).

    Parameters
    ----------
    theta : (3 n_c,) [M_1..M_nc, N_1..N_nc, Q_1..Q_nc] (M dimensionless, N in N/m, Q in the
        unit of u per unit of the exogenous signal).
    omega_per_sample_rad : W = Omega h_c (rad per controller sample).
    """
    theta = np.asarray(theta, dtype=np.float64)
    if theta.ndim != 1 or theta.size == 0 or theta.size % 3:
        raise ValueError(f'theta has shape {theta.shape}: allowed (3 n_c,)')
    blocks = theta.reshape(3, -1)
    delays = np.exp(-1j * omega_per_sample_rad * np.arange(1, blocks.shape[1] + 1))
    m_value, n_value, q_value = (complex(sum_of_products(block, delays)) for block in blocks)
    return m_value, n_value, q_value


def controller_denominator_abs(theta: np.ndarray, omega_per_sample_rad: float) -> float:
    """|1 - sum_i M_i e^{-j i W}|: zero iff the controller has a pole at exp(+-j W)."""
    m_value, _, _ = controller_polynomials(theta, omega_per_sample_rad)
    return abs(1.0 - m_value)


def controller_poles(theta: np.ndarray) -> np.ndarray:
    """Roots of z^nc - M_1 z^(nc-1) - ... - M_nc, the poles of the controller of Eq. (19)."""
    m_block = np.asarray(theta, dtype=np.float64).reshape(3, -1)[0]
    if not np.any(m_block):
        return np.zeros(m_block.size, dtype=complex)
    return np.roots(np.concatenate(([1.0], -m_block)))


def controller_response(theta: np.ndarray, omega_per_sample_rad: float) -> dict:
    """The final-theta controller at one tone: denominator, U/Z, U/W, nearest pole.

    Returns
    -------
    dict
        ``controller_denominator_abs`` |1 - M|; ``controller_gain_uz`` |N / (1 - M)| (N/m) and
        ``controller_phase_uz_deg``; ``controller_gain_uw`` |Q / (1 - M)| and
        ``controller_phase_uw_deg``; ``controller_nearest_pole_distance`` min |p - e^{jW}|
        over the poles p; ``internal_model`` (|1 - M| < INTERNAL_MODEL_THRESHOLD). Gains and
        phases are None when 1 - M is exactly 0; everything is None for a non-finite theta.
    """
    if not np.all(np.isfinite(theta)):
        return dict.fromkeys(CONTROLLER_RESPONSE_KEYS)
    m_value, n_value, q_value = controller_polynomials(theta, omega_per_sample_rad)
    denominator = 1.0 - m_value
    poles = controller_poles(theta)
    tone_point = np.exp(1j * omega_per_sample_rad)
    response = {
        'controller_denominator_abs': abs(denominator),
        'controller_nearest_pole_distance': float(np.min(np.abs(poles - tone_point))),
        'internal_model': bool(abs(denominator) < INTERNAL_MODEL_THRESHOLD),
    }
    for name, numerator in (('uz', n_value), ('uw', q_value)):
        ratio = ratio_or_none(numerator, denominator)
        response[f'controller_gain_{name}'] = None if ratio is None else abs(ratio)
        response[f'controller_phase_{name}_deg'] = None if ratio is None else angle_deg(ratio)
    return response


def controller_residual(
    theta: np.ndarray,
    omega_per_sample_rad: float,
    u_phasor: complex,
    z_phasor: complex,
    w_phasor: complex,
) -> float | None:
    """How well the final-theta LTI controller explains the measured tone, in [0, 1].

    |(1 - M) U - N Z - Q W| / (|(1 - M) U| + |N Z| + |Q W|) with phasors taken at the
    controller's samples; 0 means Eq. (19)/(34) with the final theta reproduces the measured
    steady state at the tone exactly. None when all three terms vanish.
    """
    m_value, n_value, q_value = controller_polynomials(theta, omega_per_sample_rad)
    terms = ((1.0 - m_value) * u_phasor, n_value * z_phasor, q_value * w_phasor)
    scale = sum(abs(term) for term in terms)
    return abs(terms[0] - terms[1] - terms[2]) / scale if scale > 0.0 else None


def tone_response(
    config, final_record: np.ndarray, control_period_s: float, omega_per_sample_rad: float, phasors
) -> dict:
    """RCAC's own response at the tone W = ``omega_per_sample_rad``, from its final record
    [trace P, theta]: ``controller_residual`` (:func:`controller_residual` of the phasors
    (U, Z, W) at the controller's samples, an iterable evaluated only here; None without
    them), then the keys of :func:`controller_response`. ``config`` and ``control_period_s``
    are not needed (theta holds the controller)."""
    theta = final_record[1:]
    residual = None
    if phasors is not None:
        residual = controller_residual(theta, omega_per_sample_rad, *phasors)
    return {'controller_residual': residual, **controller_response(theta, omega_per_sample_rad)}
