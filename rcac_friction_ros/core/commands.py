"""Position commands: r(t) = offset + sum_i A_i sin(omega_i t + phi_i), or a step."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from .spec import ConfigError, setting, validate

COMMAND_KINDS = ('harmonic', 'step')


class CommandArrays(NamedTuple):
    """What :func:`command_sample` reads."""

    is_step: bool
    offset_m: float
    step_height_m: float
    step_time_s: float
    amplitudes_m: np.ndarray  # A_i (m)
    frequencies_rad_s: np.ndarray  # omega_i (rad/s)
    phases_rad: np.ndarray  # phi_i (rad)


@dataclass(frozen=True)
class CommandConfig:
    """A harmonic (multi-tone) or step command; each field's spec says what it may be."""

    kind: str = setting(
        'harmonic',
        'harmonic: r(t) = offset + sum_i A_i sin(omega_i t + phi_i); step: offset + height',
        choices=COMMAND_KINDS,
    )
    amplitudes_m: tuple[float, ...] = setting(
        (5.0,),
        'A_i of each tone',
        unit='m',
        symbol='A_i',
        max_items=1000,
        required="when command.kind is 'harmonic'",
        default_note='no tones (step)',
    )
    frequencies_rad_s: tuple[float, ...] = setting(
        (math.pi / 10.0,),
        'omega_i of each tone',
        unit='rad/s',
        symbol='omega_i',
        low=0.0,
        low_open=True,
        max_items=1000,
        note='one per amplitude',
        required="when command.kind is 'harmonic'",
        default_note='no tones (step)',
    )
    phases_rad: tuple[float, ...] = setting(
        (0.0,),
        'phi_i of each tone',
        unit='rad',
        symbol='phi_i',
        max_items=1000,
        note='one per amplitude',
        default_note='0.0 for every tone',
    )
    offset_m: float = setting(0.0, 'Constant added to the command', unit='m')
    step_height_m: float = setting(1.0, 'Height of the step command', unit='m')
    step_time_s: float = setting(0.0, 'Time of the step', unit='s', low=0.0)

    def __post_init__(self):
        validate(self)
        n_tones = len(self.amplitudes_m)
        if self.kind == 'harmonic' and n_tones == 0:
            raise ConfigError('amplitudes_m', (), 'at least one tone')
        for key in ('frequencies_rad_s', 'phases_rad'):
            values = getattr(self, key)
            if len(values) != n_tones:
                raise ConfigError(
                    key, reason=f'{len(values)} values', allowed=f'{n_tones} (one per amplitude)'
                )

    @property
    def amplitude_m(self) -> float:
        """Scale for relative metrics: sum of |A_i| (harmonic) or |step height| (step)."""
        if self.kind == 'step':
            return abs(self.step_height_m)
        return float(sum(abs(a) for a in self.amplitudes_m))

    def period_s(self) -> float:
        """Common period of all tones (s); the tones' frequencies must be commensurate."""
        if self.kind == 'step':
            raise ValueError('a step command has no period')
        return common_period_s(self.frequencies_rad_s)

    def evaluate(self, times_s: np.ndarray | float) -> np.ndarray:
        """r(t) (m) at ``times_s``."""
        t = np.asarray(times_s, dtype=np.float64)
        if self.kind == 'step':
            return self.offset_m + np.where(t >= self.step_time_s, self.step_height_m, 0.0)
        r = np.full(t.shape, self.offset_m)
        for amplitude, omega, phase in zip(
            self.amplitudes_m, self.frequencies_rad_s, self.phases_rad, strict=True
        ):
            r = r + amplitude * np.sin(omega * t + phase)
        return r

    def coefficients(self) -> CommandArrays:
        """The named arrays :func:`command_sample` reads."""
        return CommandArrays(
            is_step=self.kind == 'step',
            offset_m=self.offset_m,
            step_height_m=self.step_height_m,
            step_time_s=self.step_time_s,
            amplitudes_m=np.array(self.amplitudes_m, dtype=np.float64),
            frequencies_rad_s=np.array(self.frequencies_rad_s, dtype=np.float64),
            phases_rad=np.array(self.phases_rad, dtype=np.float64),
        )

    def at_sample(self, k: int, sample_period_s: float) -> float:
        """r(k) = r(k h) (m), with the same compiled arithmetic as the offline engine."""
        return command_sample(self.coefficients(), k, sample_period_s)


@njit(cache=True, inline='always')
def command_sample(command, k, sample_period_s):
    """r(k h) from :meth:`CommandConfig.coefficients` (scalar libm sin: bit-reproducible)."""
    t = k * sample_period_s
    value = command.offset_m
    if command.is_step:
        if t >= command.step_time_s:
            value += command.step_height_m
        return value
    amplitudes, frequencies, phases = (
        command.amplitudes_m,
        command.frequencies_rad_s,
        command.phases_rad,
    )
    for i in range(amplitudes.shape[0]):
        value += amplitudes[i] * math.sin(frequencies[i] * t + phases[i])
    return value


def common_period_s(frequencies_rad_s, max_ratio_denominator: int = 1000) -> float:
    """Smallest T with omega_i T a multiple of 2 pi for every tone (tones must be commensurate)."""
    from fractions import Fraction

    base = frequencies_rad_s[0]
    ratios = [
        Fraction(w / base).limit_denominator(max_ratio_denominator) for w in frequencies_rad_s
    ]
    for w, ratio in zip(frequencies_rad_s, ratios, strict=True):
        if abs(float(ratio) * base - w) > 1e-9 * w:
            raise ValueError(
                f'frequencies_rad_s = {tuple(frequencies_rad_s)!r} are not '
                'commensurate: no common period'
            )
    denominator = math.lcm(*(r.denominator for r in ratios))
    numerators = [int(r * denominator) for r in ratios]
    fundamental = base / denominator * math.gcd(*numerators)
    return 2.0 * math.pi / fundamental
