"""Settings from the model for the PID baseline (``controller.auto_settings`` with ``type: pid``).

The PID twin of :mod:`.auto_settings`: with ``controller.auto_settings: true`` (or a scenario
that gives none of :func:`rule_keys`) the scenario loader fills every setting below that the
scenario does not give itself. The inputs are the nominal model (:mod:`.nominal`, friction bound
F_f = ``nominal_model.friction_force_n`` included) and the command; nothing is read from the
true plant. The rule is that of the bundled ``config/example_5_*_pid.yaml`` baselines (their
header comments), with p chosen from the command instead of a sweep.

Pole placement, one mass M s^2 + C s + K (nominal; friction is the disturbance the integral
rejects). With u = K_p e + K_i int e + K_d de/dt, e = r - y, the closed loop r -> y has the
characteristic polynomial

    M s^3 + (C + K_d) s^2 + (K + K_p) s + K_i = M (s + p)^3,

a triple pole at s = -p, so

- ``derivative_gain_n_s_per_m`` K_d = max(3 M p - C, 0),
- ``proportional_gain_n_per_m`` K_p = max(3 M p^2 - K, 0),
- ``integral_gain_n_per_m_s`` K_i = M p^3,

with p = clip(PLACEMENT_FACTOR omega, P_MIN, P_MAX) rad/s and omega the command's fastest tone
(a step: the nominal natural frequency sqrt(K / M), at least 1 rad/s). A clipped K_d or K_p
(a heavily damped or very stiff model) leaves the pole off -p: the plant is already faster there.

A computation delay (``loop.actuation_delay_samples`` delta, core/loop.py) adds delta h to the
dead time the loop already has, h_c / 2 of the zero-order hold: the phase lag at the loop's
bandwidth (about p) grows from p h_c / 2 to p (h_c / 2 + delta h). The rule keeps the lag at
its clip what it is without a delay: P_MAX shrinks by the same factor,
p <= P_MAX h_c / (h_c + 2 delta h) (:func:`delay_pole_limit_rad_s`; 33 rad/s at h = h_c =
1 ms with delta = 1, where p = P_MAX gave 0.05 rad of lag). Below the clip (p = 16 omega: 5 rad/s
for Example 5.1) nothing changes: the lag there is small either way (0.008 rad).

- ``derivative_filter_time_s`` T_f = 1 / (10 p): the rate filter a decade above the poles;
- ``derivative_source`` measurement for a step command (no derivative kick), error for a
  harmonic one (:data:`HARMONIC_DERIVATIVE_SOURCE`);
- ``feedforward_gain_n_per_m`` K_ff = K, the static force K r (:data:`FEEDFORWARD_FACTOR`);
- ``saturation_enabled`` true, ``force_limit_n`` = c (max |F_ff| + F_f), c =
  ``auto_force_factor``, F_ff the nominal feedforward force of
  :func:`~.auto_settings.feedforward_force` (as the RCAC rule's bound, without growth: PID's
  limit is fixed);
- ``integral_min_n`` / ``integral_max_n`` = -/+ force_limit_n (a given force_limit_n sets them),
  ``antiwindup`` conditional_integration.

A chain (force and performance on different masses, Sec. VI) has no PID rule: the loop from u
to a distant mass has more poles than a PID places. ``auto_settings: true`` there raises a
ConfigError naming ``auto_settings``; without it a chain keeps its given (or zero) gains.
"""

from __future__ import annotations

import math

from ..commands import CommandConfig
from ..plant import PlantConfig
from ..spec import ConfigError
from .auto_settings import (
    DerivedSettings,
    feedforward_force,
    is_chain,
    rule_force_limit_n,
    unusable_force_limit,
)
from .nominal import nominal_plant

PLACEMENT_FACTOR = 16.0
"""p / omega: the triple pole this many times above the command's fastest tone. On the
envelope's 40 random one-tone plants (draw_plants('one_tone', 40, 7), K_ff = K) 16 works on 28,
8 on 19, 4 (K_ff = 0) on 8."""
P_MIN_RAD_S = 5.0
"""Lower clip of p: a slow command still gets a loop that rejects friction within a second."""
P_MAX_RAD_S = 100.0
"""Upper clip of p: at most 0.1 rad per sample at the bundled h = 1 ms, and peak forces that
stay within a few times F_need."""
STEP_MIN_OMEGA_RAD_S = 1.0
"""A step command's omega is sqrt(K / M), at least this."""
FILTER_DECADE = 10.0
"""T_f = 1 / (FILTER_DECADE p)."""
FEEDFORWARD_FACTOR = 1.0
"""K_ff = this times K, the static force K r: r -> e then has s^2 (M s + C) over the
closed loop instead of s (M s^2 + C s + K). On the 40 plants of PLACEMENT_FACTOR (p = 16 omega)
it works on 28 against 27 without, RMS z / A <= 1e-3 on 15 against 11."""
HARMONIC_DERIVATIVE_SOURCE = 'error'
"""derivative_source for a harmonic command. On -y the error r -> e keeps K_d s, about
3 (omega / p)^2 = 1.2 % of A at p = 16 omega; on e it has M s^3 + C s^2 + K s only, and a smooth
command has no kick (the first sample's rate is 0)."""
GAIN_KEYS = (
    'proportional_gain_n_per_m',
    'integral_gain_n_per_m_s',
    'derivative_gain_n_s_per_m',
    'derivative_filter_time_s',
    'derivative_source',
    'feedforward_gain_n_per_m',
)
BOUND_KEYS = (
    'saturation_enabled',
    'force_limit_n',
    'integral_min_n',
    'integral_max_n',
    'antiwindup',
)
DERIVED_KEYS = (*GAIN_KEYS, *BOUND_KEYS)
"""The PidConfig settings the rule sets."""


def rule_keys(plant: PlantConfig) -> tuple[str, ...]:
    """The PidConfig settings the rule derives (the same for every plant it accepts)."""
    return DERIVED_KEYS


def applies_by_default(plant: PlantConfig) -> bool:
    """Whether a scenario that gives none of :func:`rule_keys` gets the rule: not a chain (there
    is no chain rule, and a chain without gains loads as before)."""
    return not is_chain(plant)


def tone_rad_s(model: PlantConfig, command: CommandConfig) -> float:
    """omega: the command's fastest tone; a step: max(sqrt(K / M), 1 rad/s) (rad/s)."""
    if command.kind == 'step':
        natural = math.sqrt(model.spring_stiffness_n_per_m / model.masses_kg[0])
        return max(natural, STEP_MIN_OMEGA_RAD_S)
    return max(command.frequencies_rad_s)


def placement_pole_rad_s(omega_rad_s: float, p_max_rad_s: float = P_MAX_RAD_S) -> float:
    """p = clip(PLACEMENT_FACTOR omega, P_MIN_RAD_S, p_max) (rad/s); p_max below P_MIN_RAD_S
    wins."""
    return min(max(PLACEMENT_FACTOR * omega_rad_s, P_MIN_RAD_S), p_max_rad_s)


def delay_pole_limit_rad_s(
    sample_period_s: float, decimation: int, actuation_delay_samples: int
) -> float:
    """The clip of p with a computation delay (module docstring): P_MAX_RAD_S times the dead
    time without it over the dead time with it, h_c / 2 over h_c / 2 + delta h (rad/s)."""
    hold_s = 0.5 * decimation * sample_period_s  # the zero-order hold's h_c / 2
    return P_MAX_RAD_S * hold_s / (hold_s + actuation_delay_samples * sample_period_s)


def placement_gains(
    mass_kg: float, damping_n_s_per_m: float, stiffness_n_per_m: float, pole_rad_s: float
) -> tuple[float, float, float]:
    """(K_p, K_i, K_d) placing the closed loop of M s^2 + C s + K at a triple pole -p.

    M s^3 + (C + K_d) s^2 + (K + K_p) s + K_i = M (s + p)^3 = M s^3 + 3 M p s^2 + 3 M p^2 s
    + M p^3; a negative K_p or K_d (the plant alone is faster) is clipped to 0.
    """
    m, c, k, p = mass_kg, damping_n_s_per_m, stiffness_n_per_m, pole_rad_s
    proportional = max(3.0 * m * p**2 - k, 0.0)  # K + K_p = 3 M p^2
    integral = m * p**3  # K_i = M p^3
    derivative = max(3.0 * m * p - c, 0.0)  # C + K_d = 3 M p
    return proportional, integral, derivative


def derived_settings(
    plant: PlantConfig,
    command: CommandConfig,
    config,
    given=frozenset(),
    actuation_delay_samples: int = 0,
) -> DerivedSettings:
    """The rule's settings (module docstring) for ``config`` (a PidConfig) on ``plant``;
    ``given`` names the PidConfig fields the scenario gives itself (a given force_limit_n sets
    the integral clamp); ``actuation_delay_samples`` the loop's computation delay (it lowers
    the clip of p).

    Raises
    ------
    ConfigError
        Naming ``auto_settings`` for a chain (no PID rule) or a model and command whose force
        bound is not finite and positive; naming ``nominal_model`` for a model without springs
        (:func:`~.auto_settings.feedforward_force`).
    """
    if is_chain(plant) or plant.n_masses != 1:
        raise ConfigError(
            'auto_settings',
            True,
            'a one-mass plant (the PID rule has no chain form)',
            'force and performance on different masses: give the PID gains',
        )
    model = nominal_plant(plant, config.nominal_model)
    mass_kg = model.masses_kg[0]
    damping = model.damping_n_s_per_m
    stiffness = model.spring_stiffness_n_per_m
    omega = tone_rad_s(model, command)
    p_max = P_MAX_RAD_S
    if actuation_delay_samples:
        p_max = delay_pole_limit_rad_s(
            plant.sample_period_s, config.decimation, actuation_delay_samples
        )
    pole = placement_pole_rad_s(omega, p_max)
    proportional, integral, derivative = placement_gains(mass_kg, damping, stiffness, pole)
    peak_n, _ = feedforward_force(model, command)
    given_limit = 'force_limit_n' in given
    limit_n = config.force_limit_n if given_limit else rule_force_limit_n(config, peak_n)
    if not (math.isfinite(limit_n) and limit_n > 0.0):
        raise unusable_force_limit(limit_n)
    values = {
        'proportional_gain_n_per_m': proportional,
        'integral_gain_n_per_m_s': integral,
        'derivative_gain_n_s_per_m': derivative,
        'derivative_filter_time_s': 1.0 / (FILTER_DECADE * pole),
        'derivative_source': 'measurement'
        if command.kind == 'step'
        else HARMONIC_DERIVATIVE_SOURCE,
        'feedforward_gain_n_per_m': FEEDFORWARD_FACTOR * stiffness,
        'saturation_enabled': True,
        'force_limit_n': limit_n,
        'integral_min_n': -limit_n,
        'integral_max_n': limit_n,
        'antiwindup': 'conditional_integration',
    }
    derivation = (
        f'M = {mass_kg:.6g} kg, C = {damping:.6g} N s/m, K = {stiffness:.6g} N/m (nominal model)',
        f'omega = {omega:.6g} rad/s, p = {pole:.6g} rad/s (triple pole at -p)'
        + (f', at most {p_max:.6g} rad/s (the delay)' if actuation_delay_samples else ''),
        f'max |F_ff| = {peak_n:.6g} N, F_f = {config.nominal_model.friction_force_n:.6g} N '
        '(nominal_model.friction_force_n)',
    )
    return DerivedSettings(values, derivation)


__all__ = [
    'DERIVED_KEYS',
    'applies_by_default',
    'delay_pole_limit_rad_s',
    'derived_settings',
    'placement_gains',
    'placement_pole_rad_s',
    'rule_keys',
    'tone_rad_s',
]
