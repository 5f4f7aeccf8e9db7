"""The position sensor: seeded Gaussian noise, then encoder quantisation.

The measured position of mass i (channel j = i - 1, 0-based) at sample k is

    q_meas = Q(q + sigma n(seed, k, j)),    Q(v) = delta rint(v / delta),

sigma = ``plant.measurement_noise_m``, delta = ``plant.quantization_m`` (rint: round half to
even, IEEE 754 roundTiesToEven, as ``numpy.rint``); sigma = 0 adds nothing and delta = 0 does
not quantise (both are skipped, so the measured position is then the true one to the bit).

n(seed, k, j) ~ N(0, 1) is a pure function of its three integers, not a stream: a
counter-based generator (splitmix64's finaliser, Steele, Lea and Flood 2014, as a hash of
seed, channel and sample, then Box-Muller on two 53-bit uniforms of the key). The offline
engine, the plant node stepping sample by sample and a run restarted at sample k therefore draw
the same noise for sample k, and every consumer computes it with the same compiled function.

The controller sees q_meas (z = r - q_meas, and w when it is a position); the recorded
histories, the metrics and ``/plant/ground_truth`` keep the true q.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)  # 2^64 / golden ratio, splitmix64's increment
_MIX_1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX_2 = np.uint64(0x94D049BB133111EB)
_SHIFT_1, _SHIFT_2, _SHIFT_3 = np.uint64(30), np.uint64(27), np.uint64(31)
_MANTISSA_SHIFT = np.uint64(11)  # 64 - 53 bits
_ONE = np.uint64(1)
_TWO_TO_MINUS_53 = 2.0**-53
_TWO_PI = 2.0 * math.pi
_EXACT_INTEGERS = 2.0**52
"""Above this |v / delta| every double is an integer: v is already on the grid (and v / delta
may overflow for a tiny delta), so Q leaves it."""


class SensorSettings(NamedTuple):
    """What :func:`measured_position` needs: sigma (m), the seed and delta (m)."""

    noise_m: float
    seed: int
    quantization_m: float


def sensor_settings(plant) -> SensorSettings:
    """The sensor of a :class:`~.plant.PlantConfig`."""
    return SensorSettings(
        plant.measurement_noise_m, plant.measurement_noise_seed, plant.quantization_m
    )


def is_ideal(sensor: SensorSettings) -> bool:
    """Whether the sensor reports the true positions (no noise, no quantisation)."""
    return sensor.noise_m == 0.0 and sensor.quantization_m == 0.0


@njit(cache=True, inline='always')
def _mix64(x):
    """splitmix64's output function: a bijection of uint64 with full avalanche."""
    x = (x ^ (x >> _SHIFT_1)) * _MIX_1
    x = (x ^ (x >> _SHIFT_2)) * _MIX_2
    return x ^ (x >> _SHIFT_3)


@njit(cache=True, inline='always')
def standard_normal(seed, k, channel):
    """n(seed, k, channel) ~ N(0, 1), a pure function of three non-negative integers.

    key = mix(mix(mix(seed + g) ^ (channel + g)) ^ k) (g = 0x9E3779B97F4A7C15); two
    uniforms u1 in (0, 1], u2 in [0, 1) from the top 53 bits of mix(key + g), mix(key + 2 g);
    n = sqrt(-2 ln u1) cos(2 pi u2) (Box-Muller), |n| <= 8.58.
    """
    key = _mix64(np.uint64(seed) + _GOLDEN)
    key = _mix64(key ^ (np.uint64(channel) + _GOLDEN))
    key = _mix64(key ^ np.uint64(k))
    bits_1 = _mix64(key + _GOLDEN) >> _MANTISSA_SHIFT
    bits_2 = _mix64(key + _GOLDEN + _GOLDEN) >> _MANTISSA_SHIFT
    u_1 = float(bits_1 + _ONE) * _TWO_TO_MINUS_53
    u_2 = float(bits_2) * _TWO_TO_MINUS_53
    return math.sqrt(-2.0 * math.log(u_1)) * math.cos(_TWO_PI * u_2)


@njit(cache=True, inline='always')
def measured_position(sensor, position_m, k, channel):
    """q_meas = Q(q + sigma n(seed, k, channel)) of the module docstring; NaN and inf pass."""
    value = position_m
    if sensor.noise_m > 0.0:
        value += sensor.noise_m * standard_normal(sensor.seed, k, channel)
    if sensor.quantization_m > 0.0:
        ratio = value / sensor.quantization_m
        if abs(ratio) < _EXACT_INTEGERS:
            value = sensor.quantization_m * np.rint(ratio)
    return value


@njit(cache=True)
def _measure_rows(noise_m, seed, quantization_m, positions, first_sample, out):
    sensor = SensorSettings(noise_m, seed, quantization_m)
    for i in range(positions.shape[0]):
        for j in range(positions.shape[1]):
            out[i, j] = measured_position(sensor, positions[i, j], first_sample + i, j)


def measure_positions(
    sensor: SensorSettings, positions_m: np.ndarray, first_sample: int = 0
) -> np.ndarray:
    """The measured positions of true ones: (n, n_masses) -> (n, n_masses), row i sample
    ``first_sample + i``, column j mass j + 1; a 1-D array is one sample (its masses).

    The same compiled arithmetic as the engine's loop and the plant node; an ideal sensor
    returns a copy of ``positions_m``.
    """
    positions = np.asarray(positions_m, dtype=np.float64)
    if is_ideal(sensor):
        return positions.copy()
    rows = positions.reshape(1, -1) if positions.ndim == 1 else positions
    out = np.empty(rows.shape)
    _measure_rows(
        float(sensor.noise_m),
        int(sensor.seed),
        float(sensor.quantization_m),
        np.ascontiguousarray(rows),
        int(first_sample),
        out,
    )
    return out.reshape(positions.shape)


__all__ = [
    'SensorSettings',
    'is_ideal',
    'measure_positions',
    'measured_position',
    'sensor_settings',
    'standard_normal',
]
