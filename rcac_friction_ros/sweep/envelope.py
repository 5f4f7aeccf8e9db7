"""Random plants over a documented envelope: the out-of-sample benchmark of the controllers.

A family draws plants, friction and commands from seeded generators (numpy's PCG64; plant i of
a family is the same on every machine). Each :class:`EnvelopePlant` holds its flat scenario
parameters (no controller keys: a variant adds them) and F_need, the force its motion takes.
A run *works* when RMS z / A over the last period is at most ``WORKS_RMS_Z`` and peak |u| over
the run is at most ``WORKS_PEAK_FACTOR`` F_need.

Families (log-uniform draws unless said):

- ``one_tone``: one mass 0.2-20 kg, spring 0.5-500 N/m, damping 0.05-20 N s/m; one of Dahl,
  LuGre, Maxwell-slip, GMS or static friction (uniform choice) at a break-away level F_b of
  0.05-5 N with presliding x_p of 1e-5 to 1e-4 m; one tone of 1 mm to 1 m at 0.1-3 times the
  natural frequency, drawn again until it lies in 0.2-30 rad/s; 20 periods, clipped to 30-120 s.
- ``two_tone``: the same plants; a second tone at 2 or 3 times the first's frequency (uniform
  choice; clipped to 30 rad/s by redrawing), amplitude 0.2-1 times the first's, random phase.
- ``step``: the same plants; a step of 1 mm to 1 m at t = 0.5 s, 30 s.
- ``chain``: wall-(K, C)-M1-(K, C)-M2, force on M1, performance q2 (Sec. VI); masses 0.5-5 kg,
  springs 0.5-10 N/m, damping 0.05-2 N s/m; the friction above on both masses at 0.05-2 N;
  one tone of 0.5-10 m between 0.3 times the first mode and 1.2 times the second; 20 periods,
  clipped to 30-120 s.

F_need = sum_i A_i / |G(j omega_i)| + the break-away forces, G the true plant's continuous
u -> y (one mass: 1 / G = K - M omega^2 + j C omega); a step: K A + F_b.

How each friction model is set from (F_b, x_p), so that it holds F_b at break-away and
reaches it over a displacement of about x_p:

- dahl: f_C = F_b, sigma = F_b / x_p (the slope at F = 0), epsilon = 1;
- lugre: f_s = F_b, f_C = 0.7 F_b, sigma_1 = F_b / x_p, sigma_2 = sqrt(sigma_1 M) (bristles
  about half-critically damped), sigma_3 = 0.4 F_b / (1 m/s), v_s 1e-3 to 1e-2 m/s;
- maxwell_slip: four elements carrying 0.1, 0.2, 0.3, 0.4 of F_b, with deadbands
  0.25, 0.5, 1, 2 x_p;
- gms: f_s = F_b, f_C = 0.7 F_b, four elements of fractions 0.1-0.4 sticking over
  0.25-2 x_p, attraction C = 700 F_b / s (a slide settles in about 1.4 ms), sigma_2 = 0.4 F_b;
- static: f_s = F_b, f_C = 0.7 F_b, v_s 1e-3 to 1e-2 m/s, sigma_v = 0.4 F_b (no presliding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.friction import CONFIG_CLASSES as FRICTION_CLASSES
from ..core.spec import field_specs

FAMILIES = ('one_tone', 'two_tone', 'step', 'chain')
FRICTION_MODELS = ('dahl', 'lugre', 'maxwell_slip', 'gms', 'static')
WORKS_RMS_Z = 1e-2
"""A run works when RMS z / A over the last period is at most this..."""
WORKS_PEAK_FACTOR = 10.0
"""...and peak |u| over the run at most this times F_need."""
FINE_RMS_Z = 1e-3
"""The tighter accuracy the benchmark also counts."""
SETTLE_WITHIN_S = 30.0
"""The chain family also counts runs that reach the 1 % band within this time."""

ONE_MASS_RANGES = {
    'mass_kg': (0.2, 20.0),
    'spring_n_per_m': (0.5, 500.0),
    'damping_n_s_per_m': (0.05, 20.0),
    'breakaway_n': (0.05, 5.0),
    'amplitude_m': (1e-3, 1.0),
}
CHAIN_RANGES = {
    'mass_kg': (0.5, 5.0),
    'spring_n_per_m': (0.5, 10.0),
    'damping_n_s_per_m': (0.05, 2.0),
    'breakaway_n': (0.05, 2.0),
    'amplitude_m': (0.5, 10.0),
}
PRESLIDING_M = (1e-5, 1e-4)
STRIBECK_VELOCITY_MPS = (1e-3, 1e-2)
FREQUENCY_RATIO = (0.1, 3.0)  # omega / omega_n, one mass
FREQUENCY_RAD_S = (0.2, 30.0)
CHAIN_FREQUENCY_SPAN = (0.3, 1.2)  # from 0.3 omega_1 to 1.2 omega_2
PERIODS = 20
DURATION_S = (30.0, 120.0)
STEP_DURATION_S = 30.0
STEP_TIME_S = 0.5
COULOMB_PER_BREAKAWAY = 0.7
VISCOUS_PER_BREAKAWAY_S_PER_M = 0.4
ELEMENT_FRACTIONS = (0.1, 0.2, 0.3, 0.4)
ELEMENT_TRAVEL_PER_PRESLIDING = (0.25, 0.5, 1.0, 2.0)
GMS_ATTRACTION_PER_BREAKAWAY = 700.0  # 1/s


@dataclass(frozen=True)
class EnvelopePlant:
    """One drawn plant: its family, index, flat scenario parameters (no controller keys), the
    force its motion takes, F_need (N), and its break-away force (N; a chain: both masses')."""

    family: str
    index: int
    parameters: dict
    need_force_n: float
    breakaway_n: float

    @property
    def name(self) -> str:
        return f'{self.family}_{self.index:03d}'


def _log_uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    low, high = bounds
    return float(math.exp(rng.uniform(math.log(low), math.log(high))))


def friction_parameters(
    rng: np.random.Generator, model: str, mass_kg: float, breakaway_n: float, prefix: str
) -> dict:
    """The flat ``friction.mass_<i>`` keys of ``model`` at break-away ``breakaway_n`` (module
    docstring), ``prefix`` e.g. 'friction.mass_1'."""
    presliding_m = _log_uniform(rng, PRESLIDING_M)
    stribeck_mps = _log_uniform(rng, STRIBECK_VELOCITY_MPS)
    stiffness = breakaway_n / presliding_m
    travels = [t * presliding_m for t in ELEMENT_TRAVEL_PER_PRESLIDING]
    element_stiffness = [
        f * breakaway_n / t for f, t in zip(ELEMENT_FRACTIONS, travels, strict=True)
    ]
    sliding = {  # the Stribeck curve of lugre, gms and static
        'stiction_force_n': breakaway_n,
        'coulomb_force_n': COULOMB_PER_BREAKAWAY * breakaway_n,
        'stribeck_velocity_mps': stribeck_mps,
        'viscous_n_s_per_m': VISCOUS_PER_BREAKAWAY_S_PER_M * breakaway_n,
    }
    if model == 'dahl':
        values = {'coulomb_force_n': breakaway_n, 'dahl_stiffness_n_per_m': stiffness}
    elif model == 'lugre':
        values = sliding | {
            'bristle_stiffness_n_per_m': stiffness,
            'bristle_damping_n_s_per_m': math.sqrt(stiffness * mass_kg),
        }
    elif model == 'maxwell_slip':
        values = {'element_stiffness_n_per_m': element_stiffness, 'element_deadband_m': travels}
    elif model == 'gms':
        values = sliding | {
            'gms_element_stiffness_n_per_m': element_stiffness,
            'gms_element_fraction': list(ELEMENT_FRACTIONS),
            'gms_attraction_n_per_s': GMS_ATTRACTION_PER_BREAKAWAY * breakaway_n,
        }
    elif model == 'static':
        values = sliding
    else:
        raise ValueError(f'friction model {model!r} is not one of {", ".join(FRICTION_MODELS)}')
    return {f'{prefix}.model': model} | {f'{prefix}.{k}': v for k, v in values.items()}


def _duration_s(omega_rad_s: float) -> float:
    period_s = 2.0 * math.pi / omega_rad_s
    return float(min(max(PERIODS * period_s, DURATION_S[0]), DURATION_S[1]))


def _one_mass_response(mass_kg: float, spring: float, damping: float, omega: float) -> complex:
    """1 / G(j omega) = K - M omega^2 + j C omega (N/m)."""
    return complex(spring - mass_kg * omega**2, damping * omega)


def _one_mass_plant(rng: np.random.Generator, family: str, index: int) -> EnvelopePlant:
    ranges = ONE_MASS_RANGES
    mass = _log_uniform(rng, ranges['mass_kg'])
    spring = _log_uniform(rng, ranges['spring_n_per_m'])
    damping = _log_uniform(rng, ranges['damping_n_s_per_m'])
    model = FRICTION_MODELS[int(rng.integers(len(FRICTION_MODELS)))]
    breakaway = _log_uniform(rng, ranges['breakaway_n'])
    friction = friction_parameters(rng, model, mass, breakaway, 'friction.mass_1')
    amplitude = _log_uniform(rng, ranges['amplitude_m'])
    natural = math.sqrt(spring / mass)
    parameters = {
        'scenario.name': f'{family}_{index:03d}',
        'scenario.description': f'envelope family {family}, plant {index}',
        'plant.masses_kg': [mass],
        'plant.spring_stiffness_n_per_m': spring,
        'plant.damping_n_s_per_m': damping,
        **friction,
    }
    if family == 'step':
        parameters |= {
            'scenario.duration_s': STEP_DURATION_S,
            'command.kind': 'step',
            'command.step_height_m': amplitude,
            'command.step_time_s': STEP_TIME_S,
        }
        return EnvelopePlant(family, index, parameters, spring * amplitude + breakaway, breakaway)
    while True:  # the tone at 0.1-3 omega_n, inside 0.2-30 rad/s
        omega = natural * _log_uniform(rng, FREQUENCY_RATIO)
        if FREQUENCY_RAD_S[0] <= omega <= FREQUENCY_RAD_S[1]:
            break
    amplitudes, omegas, phases = [amplitude], [omega], [0.0]
    if family == 'two_tone':
        while True:
            multiple = int(rng.choice((2, 3)))
            if omega * multiple <= FREQUENCY_RAD_S[1]:
                break
            omega = natural * _log_uniform(rng, FREQUENCY_RATIO)
            if not FREQUENCY_RAD_S[0] <= omega <= FREQUENCY_RAD_S[1]:
                continue
        omegas = [omega, multiple * omega]
        amplitudes.append(amplitude * float(rng.uniform(0.2, 1.0)))
        phases.append(float(rng.uniform(0.0, 2.0 * math.pi)))
    need = breakaway + sum(
        a * abs(_one_mass_response(mass, spring, damping, w))
        for a, w in zip(amplitudes, omegas, strict=True)
    )
    parameters |= {
        'scenario.duration_s': _duration_s(omega),
        'command.kind': 'harmonic',
        'command.amplitudes_m': amplitudes,
        'command.frequencies_rad_s': omegas,
        'command.phases_rad': phases,
    }
    return EnvelopePlant(family, index, parameters, need, breakaway)


def chain_response(masses_kg, spring: float, damping: float, omega: float) -> complex:
    """G(j omega) = q2 / F of the chain wall-(K, C)-M1-(K, C)-M2 with the force on M1 (m/N)."""
    m1, m2 = masses_kg
    s = 1j * omega
    link = damping * s + spring
    a11 = m1 * s**2 + 2.0 * link  # M1 sees the wall's link and the coupling
    a22 = m2 * s**2 + link
    return complex(link / (a11 * a22 - link**2))


def chain_modes_rad_s(masses_kg, spring: float) -> tuple[float, float]:
    """The undamped natural frequencies of the chain (rad/s), ascending."""
    m1, m2 = masses_kg
    stiffness = np.array([[2.0 * spring, -spring], [-spring, spring]])
    inverse_mass = np.diag([1.0 / m1, 1.0 / m2])
    eigenvalues = np.sort(np.linalg.eigvals(inverse_mass @ stiffness).real)
    return float(math.sqrt(eigenvalues[0])), float(math.sqrt(eigenvalues[1]))


def _chain_plant(rng: np.random.Generator, index: int) -> EnvelopePlant:
    ranges = CHAIN_RANGES
    masses = [_log_uniform(rng, ranges['mass_kg']) for _ in range(2)]
    spring = _log_uniform(rng, ranges['spring_n_per_m'])
    damping = _log_uniform(rng, ranges['damping_n_s_per_m'])
    friction, breakaways = {}, []
    for mass_index, mass in enumerate(masses, start=1):
        model = FRICTION_MODELS[int(rng.integers(len(FRICTION_MODELS)))]
        breakaway = _log_uniform(rng, ranges['breakaway_n'])
        breakaways.append(breakaway)
        friction |= friction_parameters(rng, model, mass, breakaway, f'friction.mass_{mass_index}')
    amplitude = _log_uniform(rng, ranges['amplitude_m'])
    first, second = chain_modes_rad_s(masses, spring)
    omega = _log_uniform(rng, (CHAIN_FREQUENCY_SPAN[0] * first, CHAIN_FREQUENCY_SPAN[1] * second))
    need = amplitude / abs(chain_response(masses, spring, damping, omega)) + sum(breakaways)
    parameters = {
        'scenario.name': f'chain_{index:03d}',
        'scenario.description': f'envelope family chain, plant {index}',
        'scenario.duration_s': _duration_s(omega),
        'plant.masses_kg': masses,
        'plant.spring_stiffness_n_per_m': spring,
        'plant.damping_n_s_per_m': damping,
        'plant.actuated_mass': 1,
        'plant.performance_mass': 2,
        **friction,
        'command.kind': 'harmonic',
        'command.amplitudes_m': [amplitude],
        'command.frequencies_rad_s': [omega],
        'command.phases_rad': [0.0],
    }
    return EnvelopePlant('chain', index, parameters, need, sum(breakaways))


def draw_plants(family: str, count: int, seed: int, duration_s: float | None = None):
    """Plants 0..count-1 of ``family`` from ``seed`` (plant i has its own stream, so a longer
    draw starts with the shorter one); ``duration_s`` overrides every run's duration."""
    if family not in FAMILIES:
        raise ValueError(f'family {family!r} is not one of {", ".join(FAMILIES)}')
    plants = []
    for index in range(count):
        rng = np.random.default_rng([seed, FAMILIES.index(family), index])
        plant = (
            _chain_plant(rng, index) if family == 'chain' else _one_mass_plant(rng, family, index)
        )
        if duration_s is not None:
            plant.parameters['scenario.duration_s'] = float(duration_s)
        plants.append(plant)
    return plants


def works(metrics: dict, need_force_n: float) -> bool:
    """The run tracked (RMS z / A <= WORKS_RMS_Z) within WORKS_PEAK_FACTOR F_need."""
    rms = metrics.get('rms_z_over_amplitude_last_period')
    peak = metrics.get('peak_abs_u_n')
    if rms is None or peak is None or metrics.get('stopped_early'):
        return False
    return rms <= WORKS_RMS_Z and peak <= WORKS_PEAK_FACTOR * need_force_n


MODEL_ERROR = (0.7, 1.3)
"""The nominal mass and stiffness of the model-error variants: each times U(0.7, 1.3)."""
SENSOR = {'plant.quantization_m': 1e-6, 'plant.measurement_noise_m': 5e-7}
"""The sensor of the noise variants: a 1 um encoder and 0.5 um of Gaussian noise."""
VARIANTS = {
    'rule': {},  # no controller keys: the rule by default
    'rule_known_friction': {'controller.nominal_model.friction_force_n': 'breakaway'},
    'rule_model_error': {'model_error': True},
    'rule_sensor': {'sensor': True},
    'pid_rule': {'controller.type': 'pid'},
    'pid_rule_model_error': {'controller.type': 'pid', 'model_error': True},
    'pid_rule_sensor': {'controller.type': 'pid', 'sensor': True},
    'rule_delay': {'loop.actuation_delay_samples': 1},  # a one-sample computation delay
    'pid_rule_delay': {'controller.type': 'pid', 'loop.actuation_delay_samples': 1},
    'rule_friction_x3': {'friction_step': True},  # friction x3 at mid-run
    'pid_rule_friction_x3': {'controller.type': 'pid', 'friction_step': True},
    'unbounded': {'controller.auto_settings': False},  # the RCAC defaults, no rule
}
"""Controller variants: keys added to every plant's parameters ('breakaway': the plant's
break-away force; 'model_error': the nominal mass and stiffness off by MODEL_ERROR; 'sensor':
the SENSOR keys; the delay variants: u(k) over [k + 1, k + 2], which the rules model;
'friction_step': the FRICTION_STEP event at mid-run, which no rule knows of)."""
FRICTION_STEP = 3.0
"""The friction-step variants: at half the run (``scenario.events.friction_x3``) every friction
setting in force units (N, N/m, N s/m, N/s) of every mass times this, the rest kept: each model
then gives this many times its force for the same motion (Dahl f_C and sigma, LuGre sigma_0..2
and the Stribeck levels, the Maxwell-slip and GMS element stiffnesses). Their force need grows
by (FRICTION_STEP - 1) times the break-away force (:func:`need_force_n`)."""


def friction_step_event(parameters: dict) -> dict:
    """The ``scenario.events.friction_x3`` keys of FRICTION_STEP for a plant's parameters."""
    prefix = 'scenario.events.friction_x3.'
    event = {prefix + 'at_s': 0.5 * parameters['scenario.duration_s']}
    for key, value in parameters.items():
        section, _, name = key.rpartition('.')
        if not section.startswith('friction.mass_') or name == 'model':
            continue
        model = FRICTION_CLASSES[parameters[f'{section}.model']]
        if field_specs(model)[name].spec.unit.startswith('N'):
            scaled = [FRICTION_STEP * v for v in value] if isinstance(value, list) else None
            event[prefix + key] = scaled if scaled is not None else FRICTION_STEP * value
    return event


def need_force_n(plant: EnvelopePlant, variant: str) -> float:
    """F_need of ``plant`` under ``variant``: with a friction step, the need after it."""
    if VARIANTS[variant].get('friction_step'):
        return plant.need_force_n + (FRICTION_STEP - 1.0) * plant.breakaway_n
    return plant.need_force_n


def variant_parameters(plant: EnvelopePlant, variant: str, seed: int) -> dict:
    """The flat scenario parameters of ``plant`` under ``variant`` (VARIANTS); the model error
    is drawn from ``seed`` and the plant's index, the same for every controller."""
    overlay = dict(VARIANTS[variant])
    parameters = dict(plant.parameters)
    if overlay.pop('model_error', False):
        rng = np.random.default_rng(
            [seed, len(FAMILIES), FAMILIES.index(plant.family), plant.index]
        )
        parameters['controller.nominal_model.mass_scale'] = float(rng.uniform(*MODEL_ERROR))
        parameters['controller.nominal_model.stiffness_scale'] = float(rng.uniform(*MODEL_ERROR))
    if overlay.pop('sensor', False):
        parameters |= SENSOR
    if overlay.pop('friction_step', False):
        parameters |= friction_step_event(parameters)
    for key, value in overlay.items():
        parameters[key] = plant.breakaway_n if value == 'breakaway' else value
    return parameters  # the PID's rule reads the same nominal model as RCAC's


@dataclass(frozen=True)
class Outcome:
    """One run of the benchmark: the plant, the variant and what the metrics say."""

    plant: str
    variant: str
    need_force_n: float
    status: str
    rms_z_over_amplitude: float | None
    peak_over_need: float | None
    t_1pct_s: float | None
    rms_u_n: float | None
    works: bool
    error: str = ''


def outcome(plant: EnvelopePlant, variant: str, row: dict) -> Outcome:
    """The Outcome of one sweep-worker row (:func:`~.worker.run_point`)."""
    peak = row.get('peak_abs_u_n')
    need_n = need_force_n(plant, variant)
    return Outcome(
        plant=plant.name,
        variant=variant,
        need_force_n=need_n,
        status=row.get('status', 'error'),
        rms_z_over_amplitude=row.get('rms_z_over_amplitude_last_period'),
        peak_over_need=None if peak is None else peak / need_n,
        t_1pct_s=row.get('t_1pct_s'),
        rms_u_n=row.get('rms_u_last_period_n'),
        works=row.get('status') == 'ok' and works(row, need_n),
        error=row.get('error') or '',
    )


def summary(outcomes: list[Outcome]) -> dict:
    """Counts and medians of a group of outcomes: works, RMS z / A <= FINE_RMS_Z, peak within
    WORKS_PEAK_FACTOR F_need, RMS z / A <= WORKS_RMS_Z, 1 % band within SETTLE_WITHIN_S."""
    rms = [
        o.rms_z_over_amplitude if o.rms_z_over_amplitude is not None else math.inf
        for o in outcomes
    ]
    peak = [o.peak_over_need if o.peak_over_need is not None else math.inf for o in outcomes]
    return {
        'runs': len(outcomes),
        'works': sum(o.works for o in outcomes),
        'fine': sum(r <= FINE_RMS_Z for r in rms),
        'tracks': sum(r <= WORKS_RMS_Z for r in rms),
        'within_peak': sum(p <= WORKS_PEAK_FACTOR for p in peak),
        'settled': sum(o.t_1pct_s is not None and o.t_1pct_s <= SETTLE_WITHIN_S for o in outcomes),
        'median_rms_z_over_amplitude': float(np.median(rms)) if rms else None,
        'median_peak_over_need': float(np.median(peak)) if peak else None,
    }


__all__ = [
    'FAMILIES',
    'VARIANTS',
    'EnvelopePlant',
    'Outcome',
    'chain_modes_rad_s',
    'chain_response',
    'draw_plants',
    'friction_parameters',
    'friction_step_event',
    'need_force_n',
    'outcome',
    'summary',
    'variant_parameters',
    'works',
]
