"""Settings from the model: RCAC settings derived from the nominal model and the command.

With ``controller.auto_settings: true`` the scenario loader fills every setting below that the
scenario does not give itself (README, "Settings from the model"). The inputs are the nominal
model (:mod:`.nominal`, friction bound F_f = ``nominal_model.friction_force_n`` included) and
the command; nothing is read from the true plant.

Feedforward force F_ff(t): what makes the nominal performance mass follow r exactly; each tone
A_i sin(omega_i t + phi_i) through 1 / G(j omega_i), the offset and a step through 1 / G(0), G
the nominal continuous u -> y (for one mass 1 / G(s) = M s^2 + C s + K).

- ``saturation_enabled`` true, ``force_limit_n`` = c (max |F_ff| + F_f), c =
  ``auto_force_factor``: the clipped force enters the regressor and u_f (the kernel keeps the
  applied u), so the clip bounds the start without winding up (1-DOF, measured);
- ``control_weight`` (paper form) R_u = max(0, 1 / (|H_d| K_g) - 1) for the loop gain K_g =
  (rms F_ff + F_f) / (epsilon A), epsilon = ``auto_accuracy``, A = command amplitude: the
  converged 1-DOF loop has |U / Z| about 1 / (|H_d| (1 + R_u)) (Examples 5.x: R_u = 400 gives
  the measured 5,000 N/m), so RMS z / A settles near epsilon;
- ``alpha`` = 1 (paper form): with the clip, the first learning is fast and bounded.

The standard form gets the same controller (:func:`~.rcac.paper_to_standard`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..commands import CommandConfig
from ..plant import PlantConfig, continuous_model
from ..spec import ConfigError
from .nominal import nominal_plant

RULE_ALPHA = 1.0
"""alpha (paper form) of the rule."""
SAMPLES_PER_FASTEST_PERIOD = 64
"""Resolution of max |F_ff| over the command's period."""
MAX_PEAK_SAMPLES = 200_000
DERIVED_KEYS = ('saturation_enabled', 'force_limit_n', 'control_weight', 'alpha')
"""The RcacConfig settings the rule sets."""


@dataclass(frozen=True)
class DerivedSettings:
    """The rule's settings and the numbers they came from."""

    values: dict  # RcacConfig field -> value, for DERIVED_KEYS
    feedforward_peak_n: float  # max |F_ff|
    feedforward_rms_n: float  # rms F_ff over the command's period
    friction_force_n: float  # F_f
    leading_markov: float  # |H_d| of the nominal G_f
    loop_gain_n_per_m: float  # K_g

    def lines(self) -> list[str]:
        """The derivation in words, one quantity a line."""
        return [
            f'max |F_ff| = {self.feedforward_peak_n:.6g} N, rms F_ff = '
            f'{self.feedforward_rms_n:.6g} N (nominal model, command)',
            f'F_f = {self.friction_force_n:.6g} N (nominal_model.friction_force_n)',
            f'|H_d| = {self.leading_markov:.6g} m/N, K_g = {self.loop_gain_n_per_m:.6g} N/m',
        ]


def _performance_response(plant: PlantConfig, omega_rad_s: float) -> complex:
    """G(j omega): the nominal continuous u -> y (force on the actuated mass, m/N)."""
    a_c, b_c = continuous_model(plant)
    b = b_c[:, plant.actuated_index]
    c = np.zeros(a_c.shape[0])
    c[2 * plant.performance_index] = 1.0
    resolvent = 1j * omega_rad_s * np.eye(a_c.shape[0]) - a_c
    return complex(c @ np.linalg.solve(resolvent, b))


def feedforward_force(plant: PlantConfig, command: CommandConfig) -> tuple[float, float]:
    """(max |F_ff|, rms F_ff) in N over the command's period (a step: its final value)."""
    static_gain = _performance_response(plant, 0.0)
    if static_gain == 0.0:
        raise ConfigError(
            'nominal_model', allowed='a model whose u -> y has a static gain (springs)'
        )
    if command.kind == 'step':
        level = abs((command.offset_m + command.step_height_m) / static_gain.real)
        return level, level
    tones = [
        (a / _performance_response(plant, w), w, phase)
        for a, w, phase in zip(
            command.amplitudes_m, command.frequencies_rad_s, command.phases_rad, strict=True
        )
    ]
    offset = command.offset_m / static_gain.real
    fastest = max(command.frequencies_rad_s)
    try:
        span_s = command.period_s()
    except ValueError:  # incommensurate tones: many periods of the slowest
        span_s = 200.0 * 2.0 * math.pi / min(command.frequencies_rad_s)
    count = int(
        min(MAX_PEAK_SAMPLES, span_s * fastest / (2.0 * math.pi) * SAMPLES_PER_FASTEST_PERIOD)
    )
    t = np.linspace(0.0, span_s, max(count, 2 * SAMPLES_PER_FASTEST_PERIOD))
    force = np.full(t.shape, offset)
    for gain, w, phase in tones:
        force += abs(gain) * np.sin(w * t + phase + np.angle(gain))
    rms = math.sqrt(offset**2 + sum(0.5 * abs(gain) ** 2 for gain, _, _ in tones))
    return float(np.max(np.abs(force))), rms


def derived_settings(plant: PlantConfig, command: CommandConfig, config) -> DerivedSettings:
    """The rule's settings (module docstring) for ``config`` (an RcacConfig) on ``plant``."""
    from .rcac import nominal_filter, paper_to_standard  # rcac imports this module's users

    model = nominal_plant(plant, config.nominal_model)
    peak_n, rms_n = feedforward_force(model, command)
    friction_n = config.nominal_model.friction_force_n
    numerator = nominal_filter(plant, config)
    leading = abs(float(numerator[np.flatnonzero(numerator)[0]]))
    gain = (rms_n + friction_n) / (config.auto_accuracy * command.amplitude_m)
    control_weight = max(1.0 / (leading * gain) - 1.0, 0.0)
    alpha = RULE_ALPHA
    if config.form == 'standard':
        alpha, control_weight = paper_to_standard(alpha, control_weight, leading)
    limit_n = config.auto_force_factor * (peak_n + friction_n)
    if not (math.isfinite(limit_n) and limit_n > 0.0 and math.isfinite(control_weight)):
        raise ConfigError(
            'auto_settings',
            True,
            'a nominal model and command whose feedforward force is finite and nonzero',
            reason=f'force_limit_n would be {limit_n:g} N',
        )
    values = {
        'saturation_enabled': True,
        'force_limit_n': limit_n,
        'control_weight': control_weight,
        'alpha': alpha,
    }
    return DerivedSettings(values, peak_n, rms_n, friction_n, leading, gain)


__all__ = ['DERIVED_KEYS', 'DerivedSettings', 'derived_settings', 'feedforward_force']
