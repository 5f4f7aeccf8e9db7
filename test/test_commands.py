"""Commands: r(t) = offset + sum_i A_i sin(omega_i t + phi_i), steps, common periods."""

import math

import numpy as np
import pytest

from rcac_friction_ros.core.commands import CommandConfig, common_period_s

pytestmark = pytest.mark.numerical


def test_harmonic_command_is_the_sum_of_its_tones():
    command = CommandConfig(
        amplitudes_m=(3.0, 2.0), frequencies_rad_s=(1.0, 2.5), phases_rad=(0.3, -1.0), offset_m=0.5
    )
    t = np.linspace(0.0, 7.0, 701)
    expected = 0.5 + 3.0 * np.sin(t + 0.3) + 2.0 * np.sin(2.5 * t - 1.0)
    np.testing.assert_allclose(command.evaluate(t), expected, rtol=0, atol=1e-14)
    assert command.amplitude_m == 5.0


def test_compiled_sample_equals_numpy_evaluation():
    # Both evaluate the same formula in double precision; libm and numpy's sin differ by at
    # most an ulp or two, i.e. ~1e-15 on values of order 5.
    command = CommandConfig(
        amplitudes_m=(3.0, 2.0),
        frequencies_rad_s=(0.4 * math.pi, 0.6 * math.pi),
        phases_rad=(0.0, 0.0),
    )
    samples = np.array([command.at_sample(k, 1e-3) for k in range(0, 20000, 7)])
    np.testing.assert_allclose(
        samples, command.evaluate(np.arange(0, 20000, 7) * 1e-3), rtol=0, atol=1e-13
    )


def test_step_command():
    command = CommandConfig(kind='step', step_height_m=0.2, step_time_s=1.0, offset_m=-0.1)
    np.testing.assert_array_equal(
        command.evaluate(np.array([0.0, 0.999, 1.0, 5.0])), [-0.1, -0.1, 0.1, 0.1]
    )
    assert command.at_sample(1000, 1e-3) == pytest.approx(0.1)
    assert command.amplitude_m == 0.2
    with pytest.raises(ValueError, match='no period'):
        command.period_s()


@pytest.mark.parametrize(
    'frequencies, period',
    [
        ((math.pi / 10,), 20.0),  # Examples 5.x
        ((0.4 * math.pi, 0.6 * math.pi), 10.0),  # Examples 6.x
        ((1.0, 1.5, 2.0), 4.0 * math.pi),
    ],
)
def test_common_period(frequencies, period):
    assert common_period_s(frequencies) == pytest.approx(period, rel=1e-12)


def test_incommensurate_tones_have_no_common_period():
    with pytest.raises(ValueError, match='not commensurate'):
        common_period_s((1.0, math.sqrt(2.0)))


@pytest.mark.parametrize(
    'fields, key',
    [
        (dict(kind='ramp'), 'kind'),
        (dict(amplitudes_m=(), frequencies_rad_s=(), phases_rad=()), 'amplitudes_m'),
        (dict(amplitudes_m=(1.0, 2.0)), 'frequencies_rad_s'),
        (dict(frequencies_rad_s=(-1.0,)), 'frequencies_rad_s'),
        (dict(amplitudes_m=(math.nan,)), 'amplitudes_m'),
        (dict(kind='step', step_time_s=-1.0), 'step_time_s'),
    ],
)
def test_invalid_commands_name_the_key(fields, key):
    with pytest.raises(ValueError, match=key):
        CommandConfig(**fields)
