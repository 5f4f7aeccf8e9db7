"""Mass-spring plants: the 1-DOF oscillator, Eqs. (1)-(5), and a chain of N masses.

The chain is wall-(K, C)-M1-(K, C)-M2-...-(K, C)-MN: the control force acts on the actuated
mass (default M1), friction Ff_i on every mass M_i, every position is measured (by the
sensor of :mod:`.sensor`: ideal by default, else with seeded noise and quantisation), and the
performance position y is that of the performance mass (default MN). N = 1 is the plant of
Section V, N = 2 the chain of Section VI (whose printed A matrix is garbled; see
docs/reproduction.md, "Deviations from the paper"). The state is [q1, v1, q2, v2, ...] (m, m/s).

Two discretisations of the linear part over one sub-step hs = h / substeps:
- ``euler``: the paper's forward Euler, Eqs. (12)-(17): A = I + hs Ac, B = hs Bc.
- ``zoh``: exact zero-order-hold sampling: A = exp(Ac hs), B = int_0^hs exp(Ac s) ds Bc.
In both the net force on each mass is held over the sub-step and the friction of each mass is
advanced by that mass's displacement over the sub-step (``friction.friction_update``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

from ._zoh_memo import matrix_exponential
from .friction import FrictionConfigBase, friction_config, friction_update, kind_of
from .kernel_call import on_first_call
from .sensor import SensorSettings, measure_positions, sensor_settings
from .spec import MAGNITUDE_LIMIT, ConfigError, setting, validate

DISCRETISATIONS = ('euler', 'zoh')
MAX_SEED = 2**32 - 1  # plant.measurement_noise_seed: 0 .. this

# Work estimates (ns on the reference machine of core.config.MAX_WORK_S), rounded up from
# measurements: one sub-step of plant_step costs 32 ns for one frictionless mass and 122 us for
# 100 (the 6 N^2 multiply-adds of x <- A x + B f, about 2 ns each once A no longer fits the
# cache); numpy's product of two m x m matrices in control_period_model about 1.5 us (Python
# overhead, m <= 20) or 0.17 ns per multiply-add (m = 200).
SUBSTEP_WORK_NS = 20.0
MULTIPLY_ADD_WORK_NS = 2.0
MATRIX_PRODUCT_WORK_NS = 1500.0
MATRIX_MULTIPLY_ADD_WORK_NS = 0.2


@dataclass(frozen=True)
class PlantConfig:
    """A chain of N >= 1 masses, each tied to its left neighbour (or the wall) by K and C.

    ``friction`` holds one friction model config per mass (see :mod:`.friction`).
    """

    masses_kg: tuple[float, ...] = setting(
        (1.0,),
        'M, Eq. (2), or M_1..M_N of the chain wall-(K, C)-M1-(K, C)-...-MN (Sec. VI: N = 2)',
        unit='kg',
        symbol='M_i',
        low=0.0,
        low_open=True,
        min_items=1,
        max_items=100,
        required='always',
    )
    spring_stiffness_n_per_m: float = setting(
        1.0, 'K of every link, Eq. (2)', unit='N/m', symbol='K', low=0.0
    )
    damping_n_s_per_m: float = setting(
        2.0, 'C of every link, Eq. (2)', unit='N s/m', symbol='C', low=0.0
    )
    sample_period_s: float = setting(
        0.001,
        'h, sample period of measurement and control, Eq. (12)',
        unit='s',
        symbol='h',
        low=0.0,
        low_open=True,
    )
    discretisation: str = setting(
        'zoh',
        'euler: forward Euler as printed, Eqs. (12)-(17); zoh: exact zero-order hold',
        choices=DISCRETISATIONS,
    )
    substeps: int = setting(
        1, 'Sub-steps per sample coupling friction and plant', low=1, high=100000
    )
    actuated_mass: int = setting(
        1, 'The mass the control force acts on (1-based)', low=1, high=1000
    )
    performance_mass: int = setting(
        0,
        'The mass whose position is the performance output y, z = r - y (1-based)',
        low=0,
        high=1000,
        note='0: the last mass',
    )
    measurement_noise_m: float = setting(
        0.0,
        'Standard deviation of the Gaussian noise on every measured position, a function of '
        'seed, sample k and mass (core/sensor.py); the controller sees it, the metrics do not',
        unit='m',
        symbol='sigma_y',
        low=0.0,
        high=MAGNITUDE_LIMIT,
        note='0: none',
    )
    measurement_noise_seed: int = setting(
        0,
        'Seed of the measurement noise: the same seed gives the same noise at every sample k',
        low=0,
        high=MAX_SEED,
    )
    quantization_m: float = setting(
        0.0,
        'Encoder resolution delta: measured position = delta rint(value / delta), round half '
        'to even, after the noise',
        unit='m',
        symbol='delta',
        low=0.0,
        high=MAGNITUDE_LIMIT,
        note='0: not quantised',
    )
    friction: tuple[FrictionConfigBase, ...] = (friction_config('none'),)

    def __post_init__(self):
        validate(self)
        object.__setattr__(self, 'friction', tuple(self.friction))
        n = len(self.masses_kg)
        for name in ('actuated_mass', 'performance_mass'):
            if getattr(self, name) > n:
                raise ConfigError(name, getattr(self, name), f'1..{n} (one of the masses)')
        if len(self.friction) != n:
            raise ConfigError(
                'friction', reason=f'{len(self.friction)} models', allowed=f'one per mass ({n})'
            )
        sub_step_s = self.sample_period_s / self.substeps
        a_d, b_d = discretise(*continuous_model(self), sub_step_s, self.discretisation)
        if not (np.all(np.isfinite(a_d)) and np.all(np.isfinite(b_d))):
            raise ConfigError(
                'sample_period_s',
                self.sample_period_s,
                'a sub-step h / substeps whose A and B are finite (a shorter h, more substeps, '
                'or larger masses)',
                reason=f'the {self.discretisation} model over {sub_step_s:g} s is not finite',
            )

    @property
    def n_masses(self) -> int:
        return len(self.masses_kg)

    @property
    def actuated_index(self) -> int:
        """0-based index of the actuated mass."""
        return self.actuated_mass - 1

    @property
    def performance_index(self) -> int:
        """0-based index of the performance mass."""
        return (self.performance_mass or self.n_masses) - 1

    @property
    def sensor(self) -> SensorSettings:
        """The position sensor (noise, seed, quantisation; :mod:`.sensor`)."""
        return sensor_settings(self)

    def substep_work_ns(self) -> float:
        """Estimated time of one sub-step of :func:`plant_step` (ns): the linear update and
        every mass's friction update (module constants, measured)."""
        n = self.n_masses
        linear = SUBSTEP_WORK_NS + MULTIPLY_ADD_WORK_NS * 6 * n * n
        return linear + sum(friction.update_work_ns() for friction in self.friction)


def continuous_model(config: PlantConfig) -> tuple[np.ndarray, np.ndarray]:
    """(Ac, Bc) of Eq. (4) for the chain; Bc maps the force on each mass (N) to the state rate."""
    n = config.n_masses
    stiffness, damping = config.spring_stiffness_n_per_m, config.damping_n_s_per_m
    a_c = np.zeros((2 * n, 2 * n))
    b_c = np.zeros((2 * n, n))
    for i, mass in enumerate(config.masses_kg):
        a_c[2 * i, 2 * i + 1] = 1.0
        b_c[2 * i + 1, i] = 1.0 / mass
        # link to the left (wall for the first mass) and, if any, to the right neighbour
        for j in (i - 1, i + 1):
            if j == i + 1 and j >= n:
                continue
            a_c[2 * i + 1, 2 * i] -= stiffness / mass
            a_c[2 * i + 1, 2 * i + 1] -= damping / mass
            if 0 <= j < n:
                a_c[2 * i + 1, 2 * j] += stiffness / mass
                a_c[2 * i + 1, 2 * j + 1] += damping / mass
    return a_c, b_c


def discretise(
    a_c: np.ndarray, b_c: np.ndarray, step_s: float, method: str
) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) over one step: forward Euler, Eq. (15), or exact zero-order hold."""
    if method == 'euler':
        return np.eye(a_c.shape[0]) + step_s * a_c, step_s * b_c
    if method != 'zoh':
        raise ValueError(f'method = {method!r} is invalid: allowed ' + ', '.join(DISCRETISATIONS))
    n, m = b_c.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a_c
    augmented[:n, n:] = b_c
    phi = matrix_exponential(augmented * step_s)
    return phi[:n, :n].copy(), phi[:n, n:].copy()


def control_period_model(config: PlantConfig, decimation: int = 1):
    """(A, B, C) of force on the actuated mass -> performance position, at decimation * h.

    The sub-stepped discretisation of the plant is composed over decimation * substeps
    sub-steps with the force held (no friction: the nominal linear model).
    """
    a_c, b_c = continuous_model(config)
    a_sub, b_sub = discretise(
        a_c, b_c, config.sample_period_s / config.substeps, config.discretisation
    )
    n_fine = config.substeps * decimation
    a_step = np.linalg.matrix_power(a_sub, n_fine)
    b_step = (
        sum(np.linalg.matrix_power(a_sub, i) for i in range(n_fine))
        @ b_sub[:, config.actuated_index : config.actuated_index + 1]
    )
    c_out = np.zeros((1, a_c.shape[0]))
    c_out[0, 2 * config.performance_index] = 1.0
    return a_step, b_step, c_out


def control_period_model_work_ns(n_masses: int, n_fine: int) -> float:
    """Estimated time (ns) of :func:`control_period_model` for ``n_masses`` and n_fine =
    decimation * substeps fine steps: it sums A^i over them, each power by repeated squaring
    (about 2 log2(n_fine) + 2 products of 2N x 2N matrices per step)."""
    size = 2 * n_masses
    product_ns = MATRIX_PRODUCT_WORK_NS + MATRIX_MULTIPLY_ADD_WORK_NS * size**3
    return n_fine * (2.0 * math.log2(n_fine) + 2.0) * product_ns


def delayed_control_period_model(config: PlantConfig, decimation: int, delay_samples: int):
    """(A, B_now, B_before, C) of the control period with a computation delay of
    ``delay_samples`` plant samples (0 <= delay_samples <= decimation; loop.py).

    Over the control period [m, m + 1] (decimation h) the first delay_samples h of it are
    driven by u(m - 1), the rest by u(m) (the modified z-transform of the delayed path): with
    n = decimation substeps fine steps of (A_s, b_s), D = delay_samples substeps of them,

        x(m + 1) = A^n x(m) + B_now u(m) + B_before u(m - 1),
        B_now = sum_{j < n - D} A_s^j b_s,  B_before = A_s^(n - D) sum_{j < D} A_s^j b_s.

    Without a delay B_before is 0 and (A, B_now, C) is :func:`control_period_model`'s, to the
    bit; with delay_samples = decimation B_now is 0 and B_before its B: the plant times q^-1.
    """
    if not 0 <= delay_samples <= decimation:
        raise ValueError(f'delay_samples = {delay_samples} is invalid: allowed 0..{decimation}')
    if delay_samples == 0:
        a_step, b_step, c_out = control_period_model(config, decimation)
        return a_step, b_step, np.zeros_like(b_step), c_out
    a_c, b_c = continuous_model(config)
    a_sub, b_sub = discretise(
        a_c, b_c, config.sample_period_s / config.substeps, config.discretisation
    )
    b_force = b_sub[:, config.actuated_index : config.actuated_index + 1]
    n_fine = config.substeps * decimation
    n_before = config.substeps * delay_samples
    a_step = np.linalg.matrix_power(a_sub, n_fine)
    b_now = (
        sum(
            (np.linalg.matrix_power(a_sub, i) for i in range(n_fine - n_before)),
            np.zeros_like(a_sub),
        )
        @ b_force
    )
    b_before = np.linalg.matrix_power(a_sub, n_fine - n_before) @ (
        sum(np.linalg.matrix_power(a_sub, i) for i in range(n_before)) @ b_force
    )
    c_out = np.zeros((1, a_c.shape[0]))
    c_out[0, 2 * config.performance_index] = 1.0
    return a_step, b_now, b_before, c_out


def markov_parameters(
    config: PlantConfig, count: int, decimation: int = 1, delay_samples: int = 0
) -> np.ndarray:
    """Markov parameters H_i = C A^(i-1) B, i = 1..count, of force -> performance position.

    From :func:`control_period_model`. Sign: force to position (y); the path u -> z = r - y
    has the opposite sign. With a computation delay (:func:`delayed_control_period_model`)
    those of the delayed path: H_1 = C B_now, H_i = C A^(i-2) (A B_now + B_before), i >= 2;
    with delay_samples = decimation that is 0, H_1, H_2, ... of the plant (q^-1 times it).
    """
    values = np.empty(count)
    if delay_samples == 0:
        a_step, b_step, c_out = control_period_model(config, decimation)
        impulse, first = b_step[:, 0], 0
    else:
        a_step, b_now, b_before, c_out = delayed_control_period_model(
            config, decimation, delay_samples
        )
        if count:
            values[0] = (c_out @ b_now[:, 0])[0]
        impulse, first = a_step @ b_now[:, 0] + b_before[:, 0], 1
    for i in range(first, count):
        values[i] = (c_out @ impulse)[0]
        impulse = a_step @ impulse
    return values


class PlantArrays(NamedTuple):
    """Everything :func:`plant_step` reads and writes (arrays shared with :class:`Plant`)."""

    a_d: np.ndarray  # (2N, 2N) A over one sub-step
    b_d: np.ndarray  # (2N, N) B over one sub-step: force on each mass -> state
    state: np.ndarray  # (2N,) [q1, v1, ...], overwritten in place
    friction_kinds: np.ndarray  # (N,) int64 model code per mass
    friction_params: np.ndarray  # (N, width) parameter vector per mass (zero padded)
    friction_states: np.ndarray  # (N, width) model state per mass
    friction_forces_n: np.ndarray  # (N,) Ff of each mass, at the start then the end of a sample
    net_force_n: np.ndarray  # (N,) scratch: net force on each mass over a sub-step
    previous_state: np.ndarray  # (2N,) scratch: the state at the start of a sub-step
    actuated_index: int  # 0-based mass the control force acts on
    substeps: int
    sub_step_s: float


@njit(cache=True)
def plant_step(arrays, control_force_n):
    """Advance the plant over one sample h with the control force held (Eqs. (14)/(16)).

    The friction forces hold Ff of each mass at the start of the sample and are overwritten
    with the values at its end; the state is overwritten in place. No allocation.
    """
    a_d, b_d, state = arrays.a_d, arrays.b_d, arrays.state
    kinds, params, states = arrays.friction_kinds, arrays.friction_params, arrays.friction_states
    friction_forces = arrays.friction_forces_n
    net_force, previous = arrays.net_force_n, arrays.previous_state
    actuated, sub_step_s = arrays.actuated_index, arrays.sub_step_s
    n_state = state.shape[0]
    n_masses = friction_forces.shape[0]
    for _ in range(arrays.substeps):
        for j in range(n_masses):
            net_force[j] = -friction_forces[j]
        net_force[actuated] += control_force_n
        for i in range(n_state):
            previous[i] = state[i]
        for i in range(n_state):
            total = 0.0
            for j in range(n_state):
                total += a_d[i, j] * previous[j]
            for j in range(n_masses):
                total += b_d[i, j] * net_force[j]
            state[i] = total
        for j in range(n_masses):
            dq = state[2 * j] - previous[2 * j]
            friction_forces[j] = friction_update(kinds[j], params[j], states[j], dq, sub_step_s)


def _pack_rows(rows: list[np.ndarray]) -> np.ndarray:
    width = max(1, max(row.size for row in rows))
    packed = np.zeros((len(rows), width))
    for i, row in enumerate(rows):
        packed[i, : row.size] = row
    return packed


@dataclass
class Plant:
    """The sampled plant with friction: ``step(control_force_n) -> positions_m``.

    Holds the arrays the kernel works on (:attr:`kernel_arrays`); the offline engine passes
    the same arrays to its compiled loop, so a node stepping this object and the engine compute
    identical numbers.
    """

    config: PlantConfig
    kernel_arrays: PlantArrays = field(init=False, repr=False)

    def __post_init__(self):
        self.reset()

    @property
    def sub_step_s(self) -> float:
        return self.config.sample_period_s / self.config.substeps

    def reset(self) -> None:
        """At rest at the origin, every friction model relaxed."""
        config = self.config
        a_c, b_c = continuous_model(config)
        a_d, b_d = discretise(a_c, b_c, self.sub_step_s, config.discretisation)
        n = config.n_masses
        self.kernel_arrays = PlantArrays(
            a_d=a_d,
            b_d=b_d,
            state=np.zeros(2 * n),
            friction_kinds=np.array([kind_of(f) for f in config.friction], dtype=np.int64),
            friction_params=_pack_rows([f.params() for f in config.friction]),
            friction_states=_pack_rows([f.relaxed_state(0.0) for f in config.friction]),
            friction_forces_n=np.zeros(n),
            net_force_n=np.zeros(n),
            previous_state=np.zeros(2 * n),
            actuated_index=config.actuated_index,
            substeps=config.substeps,
            sub_step_s=self.sub_step_s,
        )
        on_first_call(self, '_step', plant_step, self.kernel_arrays, 0.0)

    def reconfigure(self, config: PlantConfig) -> None:
        """Carry on with ``config`` from the next step (core/events.py): A and B over a
        sub-step and every friction model's parameters are rewritten in place; the state, the
        friction states and forces are kept. ``config`` has the same masses, sub-steps,
        discretisation and friction models (the keys an event may change)."""
        old = self.config
        same = (
            config.n_masses == old.n_masses
            and config.substeps == old.substeps
            and config.sample_period_s == old.sample_period_s
            and config.discretisation == old.discretisation
            and config.actuated_mass == old.actuated_mass
            and [kind_of(f) for f in config.friction] == [kind_of(f) for f in old.friction]
        )
        if not same:
            raise ValueError('reconfigure: only the settings an event may change can differ')
        arrays = self.kernel_arrays
        a_c, b_c = continuous_model(config)
        arrays.a_d[:], arrays.b_d[:] = discretise(a_c, b_c, self.sub_step_s, config.discretisation)
        params = _pack_rows([f.params() for f in config.friction])
        if params.shape != arrays.friction_params.shape:
            raise ValueError('reconfigure: the friction parameters changed size')
        arrays.friction_params[:] = params
        self.config = config

    @property
    def state(self) -> np.ndarray:
        """[q1, v1, q2, v2, ...] (the kernel's own array)."""
        return self.kernel_arrays.state

    @property
    def friction_forces_n(self) -> np.ndarray:
        """Ff of each mass (N), the kernel's own array."""
        return self.kernel_arrays.friction_forces_n

    @property
    def friction_states(self) -> np.ndarray:
        return self.kernel_arrays.friction_states

    @property
    def a_d(self) -> np.ndarray:
        """A over one sub-step."""
        return self.kernel_arrays.a_d

    @property
    def b_d(self) -> np.ndarray:
        """B over one sub-step (force on each mass)."""
        return self.kernel_arrays.b_d

    @property
    def positions_m(self) -> np.ndarray:
        return self.state[0::2].copy()

    @property
    def velocities_mps(self) -> np.ndarray:
        return self.state[1::2].copy()

    def measured_positions_m(self, k: int) -> np.ndarray:
        """The positions as the sensor reports them at sample k (:mod:`.sensor`): what the
        controller sees; the true :attr:`positions_m` for an ideal sensor."""
        return measure_positions(self.config.sensor, self.state[0::2], k)

    def step(self, control_force_n: float) -> np.ndarray:
        """Apply ``control_force_n`` (N) on the actuated mass for one sample; return positions."""
        self._step(self.kernel_arrays, float(control_force_n))
        return self.positions_m
