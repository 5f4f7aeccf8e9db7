"""Settings from the model: RCAC settings derived from the nominal model and the command.

With ``controller.auto_settings: true`` the scenario loader fills every setting below that the
scenario does not give itself (docs/control.md, "Settings from the model"). The inputs are
the nominal model (:mod:`.nominal`, friction bound F_f = ``nominal_model.friction_force_n``
included) and the command; nothing is read from the true plant.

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

The standard form gets the same controller (:func:`~.rcac.config.paper_to_standard`).

A chain (force and performance on different masses, Sec. VI) has its own rule, fitted on the
2-DOF Examples 6.1 / 6.2 over amplitude x{0.2, 1, 5} x frequency x{0.5, 1, 2} (docs/control.md); it
sets the structure too. With omega_top the highest natural frequency of the nominal chain:

- ``decimation`` = round(0.058 / (omega_top h)): the control period h_c with omega_top h_c =
  0.058 (36 ms for Examples 6.x);
- ``filter_pole_rad_s`` omega_f = 1.85 omega_top, ``filter_mode`` numerator (the sampled
  numerator over (q - p)^m), ``form`` standard, ``use_current_sample`` true, ``order`` 20,
  ``exogenous_signal`` command;
- ``alpha`` = 6.7e7 / (|G_f| 5 m)^2 and ``control_weight`` R_u = rho |G_f| / |Z| (A / 5 m)^0.5,
  rho = 3.4306e-4 (R_u = 3e-6 for Example 6.1), with |G_f| the RMS over the tones of
  |G_f(e^(j omega_i h_c))| and |Z| = sqrt(sum (A_i |Z(j omega_i)|)^2) / A, Z = u / v the
  nominal driving-point impedance at the actuated mass. Fitted, not derived: the constants
  were chosen by counting the grid points that meet the targets (in-sample).

Given keys win in both rules, and the derived ones follow them (a given decimation sets the
h_c that alpha and R_u are computed for).

A computation delay (``loop.actuation_delay_samples`` delta, core/loop.py: u(k) acts over
[k + delta, k + delta + 1]) enters both rules through G_f, which is then that of the delayed
path the controller sees (:func:`~.rcac.filter_design.nominal_filter`: at decimation 1
q^-delta times the plant's, Eq. (21) with d + delta). The one-mass rule's |H_d| is the
leading coefficient of that G_f (at decimation 1 the plant's H_d, so R_u and alpha do not
change; the filter's delay is what changes); the chain rule's |G_f| at the tones is that of
the delayed G_f.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..commands import CommandConfig
from ..plant import PlantConfig, continuous_model
from ..spec import ConfigError
from .nominal import nominal_plant
from .rcac.config import paper_to_standard
from .rcac.filter_design import filter_denominator, nominal_filter

RULE_ALPHA = 1e8
"""alpha (paper form) of the rule: a fast first learning (1 gave 17 of 40 random plants,
1e8 31 of 40, 1e10-1e12 no more; docs/control.md, "Control out of the box")."""
RULE_GROWTH = 2.0
"""force_limit_growth of the rule: the limit doubles after each stuck window."""
RULE_GROWTH_WINDOW_S = 0.5
"""force_limit_window_s of the rule."""
RULE_CEILING_FACTOR = 1000.0
"""force_limit_ceiling_n = this times force_limit_n: growth for friction up to 1000 times
the linear force (the envelope's worst is about 1e4 / 5); a dead sensor reads as a stuck
mass, so hardware gives its actuator's rating instead."""
SAMPLES_PER_FASTEST_PERIOD = 64
"""Resolution of max |F_ff| over the command's period."""
MAX_PEAK_SAMPLES = 200_000
BOUND_KEYS = (
    'saturation_enabled',
    'force_limit_n',
    'force_limit_growth',
    'force_limit_window_s',
    'force_limit_ceiling_n',
    'force_limit_restart',
)
"""The force bound's settings (both rules)."""
DERIVED_KEYS = (*BOUND_KEYS, 'control_weight', 'alpha')
"""The RcacConfig settings the one-mass rule sets."""
CHAIN_STRUCTURE = {
    'order': 20,
    'form': 'standard',
    'filter_mode': 'numerator',
    'use_current_sample': True,
    'exogenous_signal': 'command',
}
"""The chain rule's fixed settings (decimation and filter_pole_rad_s follow the model)."""
CHAIN_PHASE_PER_CONTROL_SAMPLE = 0.058  # omega_top h_c
CHAIN_FILTER_POLE_PER_MODE = 1.85  # omega_f / omega_top
CHAIN_ALPHA_SCALE = 6.7e7  # alpha |G_f|^2 (5 m)^2
CHAIN_CONTROL_WEIGHT_SCALE = 3.4305534127736383e-4  # rho: R_u = 3e-6 for Example 6.1
CHAIN_AMPLITUDE_EXPONENT = 0.5  # R_u grows as (A / 5 m)^0.5: friction weighs more at small A
CHAIN_CEILING_FACTOR = 2.0  # a chain's limit at most doubles (more: peaks up to 1e3 F_need)
REFERENCE_AMPLITUDE_M = 5.0  # the command amplitude of Examples 6.x


@dataclass(frozen=True)
class DerivedSettings:
    """The rule's settings and, in words, the numbers they came from."""

    values: dict  # RcacConfig field -> value
    derivation: tuple[str, ...]  # one quantity a line


def _response(plant: PlantConfig, omega_rad_s: float, state_index: int) -> complex:
    """The continuous response at j omega from the force on the actuated mass to one state
    (2 i: the position of mass i, 2 i + 1 its velocity; 0-based)."""
    a_c, b_c = continuous_model(plant)
    resolvent = 1j * omega_rad_s * np.eye(a_c.shape[0]) - a_c
    return complex(np.linalg.solve(resolvent, b_c[:, plant.actuated_index])[state_index])


def _performance_response(plant: PlantConfig, omega_rad_s: float) -> complex:
    """G(j omega): the nominal continuous u -> y (m/N)."""
    return _response(plant, omega_rad_s, 2 * plant.performance_index)


def _drive_impedance(plant: PlantConfig, omega_rad_s: float) -> float:
    """|Z(j omega)| = |u / v| at the actuated mass (N s/m): the driving-point impedance."""
    return 1.0 / abs(_response(plant, omega_rad_s, 2 * plant.actuated_index + 1))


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


def is_chain(plant: PlantConfig) -> bool:
    """Force and performance on different masses: the chain rule applies."""
    return plant.actuated_index != plant.performance_index


def rule_keys(plant: PlantConfig) -> tuple[str, ...]:
    """The RcacConfig settings the rule derives for ``plant``."""
    if is_chain(plant):
        return (
            'decimation',
            'filter_pole_rad_s',
            *CHAIN_STRUCTURE,
            *BOUND_KEYS,
            'alpha',
            'control_weight',
        )
    return DERIVED_KEYS


def derived_settings(
    plant: PlantConfig,
    command: CommandConfig,
    config,
    given=frozenset(),
    actuation_delay_samples: int = 0,
) -> DerivedSettings:
    """The rule's settings (module docstring) for ``config`` (an RcacConfig) on ``plant``;
    ``given`` names the RcacConfig fields the scenario gives itself (they are kept);
    ``actuation_delay_samples`` is the loop's computation delay (G_f of the delayed path)."""
    if is_chain(plant):
        return _chain_settings(plant, command, config, frozenset(given), actuation_delay_samples)
    return _one_mass_settings(plant, command, config, actuation_delay_samples)


def _one_mass_settings(
    plant: PlantConfig, command: CommandConfig, config, delay: int
) -> DerivedSettings:
    model = nominal_plant(plant, config.nominal_model)
    peak_n, rms_n = feedforward_force(model, command)
    friction_n = config.nominal_model.friction_force_n
    numerator = nominal_filter(plant, config, delay)
    leading = abs(float(numerator[np.flatnonzero(numerator)[0]]))
    gain = (rms_n + friction_n) / (config.auto_accuracy * command.amplitude_m)
    control_weight = max(1.0 / (leading * gain) - 1.0, 0.0)
    alpha = RULE_ALPHA
    if config.form == 'standard':
        alpha, control_weight = paper_to_standard(alpha, control_weight, leading)
    limit_n = rule_force_limit_n(config, peak_n)
    if not (math.isfinite(limit_n) and limit_n > 0.0 and math.isfinite(control_weight)):
        raise unusable_force_limit(limit_n)
    values = {
        **_bound_settings(limit_n),
        'control_weight': control_weight,
        'alpha': alpha,
    }
    derivation = (
        f'max |F_ff| = {peak_n:.6g} N, rms F_ff = {rms_n:.6g} N (nominal model, command)',
        f'F_f = {friction_n:.6g} N (nominal_model.friction_force_n)',
        f'|H_d| = {leading:.6g} m/N, K_g = {gain:.6g} N/m',
    )
    return DerivedSettings(values, derivation)


def rule_force_limit_n(config, peak_n: float) -> float:
    """The rules' starting force limit c (max |F_ff| + F_f) (N): c = auto_force_factor, F_f =
    nominal_model.friction_force_n, ``peak_n`` = max |F_ff| (:func:`feedforward_force`)."""
    return config.auto_force_factor * (peak_n + config.nominal_model.friction_force_n)


def unusable_force_limit(limit_n: float) -> ConfigError:
    """The error of a rule whose force limit is not finite and positive."""
    return ConfigError(
        'auto_settings',
        True,
        'a nominal model and command whose feedforward force is finite and nonzero',
        reason=f'force_limit_n would be {limit_n:g} N',
    )


def _bound_settings(limit_n: float, ceiling_factor: float = RULE_CEILING_FACTOR) -> dict:
    """The force bound of both rules: it starts at ``limit_n`` and grows while the output is
    stuck (docs/control.md, "A force bound that grows")."""
    return {
        'saturation_enabled': True,
        'force_limit_n': limit_n,
        'force_limit_growth': RULE_GROWTH,
        'force_limit_window_s': RULE_GROWTH_WINDOW_S,
        'force_limit_ceiling_n': ceiling_factor * limit_n,
        'force_limit_restart': True,
    }


def filter_gain(
    plant: PlantConfig, command: CommandConfig, config, actuation_delay_samples: int = 0
) -> float:
    """|G_f|: the RMS over the command's tones of |G_f(e^(j omega_i h_c))| (m/N), G_f of the
    path delayed by ``actuation_delay_samples`` (:func:`~.rcac.filter_design.nominal_filter`)."""
    numerator = nominal_filter(plant, config, actuation_delay_samples)
    control_period_s = config.decimation * plant.sample_period_s
    denominator = filter_denominator(config, numerator.size, control_period_s)
    gains = []
    for omega in command.frequencies_rad_s:
        delay = np.exp(-1j * omega * control_period_s)  # q^-1 on the unit circle
        powers = delay ** np.arange(1, max(numerator.size, denominator.size) + 1)
        value = numerator @ powers[: numerator.size]
        value /= 1.0 + denominator @ powers[: denominator.size]
        gains.append(abs(value))
    return float(np.sqrt(np.mean(np.square(gains))))


def _chain_settings(
    plant: PlantConfig, command: CommandConfig, config, given, delay: int
) -> DerivedSettings:
    if command.kind != 'harmonic':
        raise ConfigError(
            'auto_settings', True, 'a harmonic command for a chain (the rule uses its tones)'
        )
    model = nominal_plant(plant, config.nominal_model)
    top_mode_rad_s = float(np.max(np.abs(np.linalg.eigvals(continuous_model(model)[0]))))
    values = {
        'decimation': max(
            1,
            round(CHAIN_PHASE_PER_CONTROL_SAMPLE / (top_mode_rad_s * plant.sample_period_s)),
        ),
        'filter_pole_rad_s': CHAIN_FILTER_POLE_PER_MODE * top_mode_rad_s,
        **CHAIN_STRUCTURE,
    }
    values = {k: v for k, v in values.items() if k not in given}
    try:
        structured = dataclasses.replace(config, **values)
    except ConfigError as error:
        raise ConfigError(
            'auto_settings', True, 'a model whose derived settings are valid', str(error)
        ) from error
    gain = filter_gain(plant, command, structured, delay)
    amplitude_m = command.amplitude_m
    impedance = (
        math.sqrt(
            sum(
                (a * _drive_impedance(model, w)) ** 2
                for a, w in zip(command.amplitudes_m, command.frequencies_rad_s, strict=True)
            )
        )
        / amplitude_m
    )
    values['alpha'] = CHAIN_ALPHA_SCALE / (gain * REFERENCE_AMPLITUDE_M) ** 2
    values['control_weight'] = (
        CHAIN_CONTROL_WEIGHT_SCALE
        * gain
        / impedance
        * (amplitude_m / REFERENCE_AMPLITUDE_M) ** CHAIN_AMPLITUDE_EXPONENT
    )
    peak_n, _ = feedforward_force(model, command)
    values |= _bound_settings(rule_force_limit_n(config, peak_n), CHAIN_CEILING_FACTOR)
    if not all(
        math.isfinite(values[k]) and values[k] > 0.0
        for k in ('alpha', 'control_weight', 'force_limit_n')
    ):
        raise ConfigError(
            'auto_settings', True, 'a nominal model and command with a finite, nonzero |G_f|'
        )
    control_period_s = structured.decimation * plant.sample_period_s
    derivation = (
        f'omega_top = {top_mode_rad_s:.6g} rad/s (the nominal chain), h_c = '
        f'{control_period_s:.6g} s',
        f'|G_f| = {gain:.6g} m/N at the tones, |Z| = {impedance:.6g} N s/m (chain rule)',
    )
    return DerivedSettings(values, derivation)


__all__ = [
    'DERIVED_KEYS',
    'DerivedSettings',
    'derived_settings',
    'feedforward_force',
    'filter_gain',
    'is_chain',
    'rule_force_limit_n',
    'rule_keys',
    'unusable_force_limit',
]
