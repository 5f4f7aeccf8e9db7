"""Tests of the ``rcac-friction`` command, run in-process through ``main(argv)``."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from rcac_friction_ros.cli.friction_tool import MODEL_SETTINGS, main
from rcac_friction_ros.core.friction import CONFIG_CLASSES, friction_config
from rcac_friction_ros.core.spec import field_specs

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


def write_text(path, text: str):
    path.write_text(text, encoding='utf-8')
    return path


def read_force_csv(path):
    with path.open(newline='', encoding='utf-8') as stream:
        rows = list(csv.reader(stream))
    assert rows[0] == ['t', 'q', 'F']
    return np.array(rows[1:], dtype=float).T


def ramp_csv(path, start_m: float = 0.0, header: str = 't,q'):
    """q = q0 + 2 t (m): 200 steps of 10 ms (4 m), columns in the order of ``header``."""
    times_s = np.arange(201) * 0.01
    positions_m = start_m + 0.02 * np.arange(201)
    columns = {'t': times_s, 'q': positions_m, 'note': np.full(times_s.size, 7.0)}
    names = header.split(',')
    lines = [header] + [
        ','.join(repr(float(columns[name][k])) for name in names) for k in range(times_s.size)
    ]
    write_text(path, '\n'.join(lines) + '\n')
    return times_s, positions_m


def run_tool(capsys, *argv: str):
    status = main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


# --------------------------------------------------------------------------------------------
# Correct output
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize('header', ['t,q', 'q,note,t'])
def test_dahl_ramp_matches_closed_form(tmp_path, capsys, header):
    # Monotone motion from rest, eps = 1: F = fC (1 - exp(-sigma (q - q0) / fC)) (Eq. (6)).
    start_m = 0.5
    times_s, positions_m = ramp_csv(tmp_path / 'motion.csv', start_m, header)
    output = tmp_path / 'force.csv'
    status, out, err = run_tool(
        capsys, 'dahl', '--input', str(tmp_path / 'motion.csv'), '--output', str(output)
    )
    assert (status, err) == (0, '')
    t_col, q_col, force_col = read_force_csv(output)
    np.testing.assert_array_equal(t_col, times_s)  # round-trip float formatting
    np.testing.assert_array_equal(q_col, positions_m)
    expected_n = -np.expm1(-0.75 * (positions_m - start_m) / 1.0)  # paper: sigma 0.75, fC 1
    np.testing.assert_allclose(force_col, expected_n, rtol=0.0, atol=1e-12)

    # Trapezoid of the closed form; the exact integral differs by O(dq^2) only.
    dissipated_j = float(np.sum(0.5 * (expected_n[1:] + expected_n[:-1]) * np.diff(positions_m)))
    exact_j = 4.0 - (1.0 - math.exp(-0.75 * 4.0)) / 0.75  # fC (x - (1 - e^(-sigma x)) / sigma)
    assert dissipated_j == pytest.approx(exact_j, rel=1e-4)
    assert '201 samples' in out
    assert f'{dissipated_j:.6g} J' in out


def test_params_file_overrides_paper_values(tmp_path, capsys):
    ramp_csv(tmp_path / 'motion.csv')
    params = write_text(
        tmp_path / 'dahl.yaml', '{coulomb_force_n: 2.0, dahl_stiffness_n_per_m: 1.5}\n'
    )
    output = tmp_path / 'force.csv'
    status, _, err = run_tool(
        capsys,
        'dahl',
        '--params',
        str(params),
        '--input',
        str(tmp_path / 'motion.csv'),
        '--output',
        str(output),
    )
    assert (status, err) == (0, '')
    _, q_col, force_col = read_force_csv(output)
    np.testing.assert_allclose(force_col, 2.0 * -np.expm1(-1.5 * q_col / 2.0), atol=1e-12)


def test_maxwell_slip_element_lists_and_rate_dependent_sign(tmp_path, capsys):
    motion = tmp_path / 'motion.csv'
    write_text(motion, 't,q\n0,0\n1,0.25\n2,-1.0\n')
    params = write_text(
        tmp_path / 'ms.yaml', 'element_stiffness_n_per_m: [2.0]\nelement_deadband_m: [0.5]\n'
    )
    output = tmp_path / 'ms.csv'
    args = ['--input', str(motion), '--output', str(output)]
    assert run_tool(capsys, 'maxwell_slip', '--params', str(params), *args)[0] == 0
    np.testing.assert_allclose(read_force_csv(output)[2], [0.0, 0.5, -1.0])  # 2 * min(x, 0.5)

    # Static map on the interval ending at the sample: -1.25 m/s on the last one.
    assert run_tool(capsys, 'static', *args)[0] == 0
    expected_n = [0.0, 1.0 + 0.4 * 0.25, -(1.0 + 0.4 * 1.25)]  # |v| >> vs: fC + sigma_v |v|
    np.testing.assert_allclose(read_force_csv(output)[2], expected_n, rtol=1e-12)


def test_cli_keys_match_the_parameters_each_model_reads():
    # The tool's keys are the declared settings of each model, and each of them reaches the
    # kernel: changing it changes the model's parameter vector.
    assert set(MODEL_SETTINGS) == {m for m, c in CONFIG_CLASSES.items() if field_specs(c)}
    for model, settings in MODEL_SETTINGS.items():
        baseline = friction_config(model=model).params()
        for name in settings:
            value = getattr(friction_config(model=model), name)
            if isinstance(value, tuple):  # fractions must keep summing to 1: scale and renorm
                changed = tuple(v * (i + 2.0) for i, v in enumerate(value))
                if name == 'gms_element_fraction':
                    changed = tuple(v / sum(changed) for v in changed)
            else:
                changed = 2.0 * value
            params = friction_config(model=model, **{name: changed}).params()
            assert not np.array_equal(params, baseline), (model, name)


# --------------------------------------------------------------------------------------------
# Errors: exit 2, one line on stderr naming the problem, no output file
# --------------------------------------------------------------------------------------------

BAD_MOTIONS = {
    'empty': ('', 'empty file'),
    'missing_column': ('t,x\n0,0\n1,1\n', "missing column(s) 'q'"),
    'duplicate_column': ('t,q,t\n0,0,0\n1,1,1\n', "column 't' appears 2 times"),
    'non_numeric': ('t,q\n0,0\n1,abc\n', "motion.csv:3: column 'q' (field 2): 'abc' is not a"),
    'nan': ('t,q\n0,0\n1,nan\n2,1\n', "motion.csv:3: column 'q' (field 2): 'nan' is not fin"),
    'infinite_time': ('q,t\n0,0\n1,inf\n', "motion.csv:3: column 't' (field 2): 'inf' is not"),
    'short_row': ('t,q\n0,0\n1\n', "motion.csv:3: column 'q' (field 2): missing"),
    'repeated_time': ('t,q\n0,0\n1,1\n1,2\n', 'motion.csv:4: column '),
    'decreasing_time': ('t,q\n0,0\n2,1\n1,2\n', 'is not greater than t = 2.0 s on line 3'),
    'one_row': ('t,q\n0,0\n', '1 data row(s); need at least 2'),
    'header_only': ('t,q\n', '0 data row(s); need at least 2'),
}


def assert_failed_cleanly(tmp_path, status, out, err, fragment, inputs):
    assert status == 2
    assert out == ''
    assert err.startswith('rcac-friction: error: ')
    assert err.count('\n') == 1, err  # one line
    assert fragment in err, err
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(inputs)  # no leftovers


@pytest.mark.parametrize('case', BAD_MOTIONS)
def test_bad_motion_file_fails_cleanly(tmp_path, capsys, case):
    text, fragment = BAD_MOTIONS[case]
    motion = write_text(tmp_path / 'motion.csv', text)
    status, out, err = run_tool(
        capsys,
        'lugre',
        '--input',
        str(motion),
        '--output',
        str(tmp_path / 'force.csv'),
        '--plot',
        str(tmp_path / 'loop.png'),
    )
    assert_failed_cleanly(tmp_path, status, out, err, fragment, ['motion.csv'])
    assert str(motion) in err


def test_missing_motion_file_fails_cleanly(tmp_path, capsys):
    status, out, err = run_tool(
        capsys, 'dahl', '--input', str(tmp_path / 'nope.csv'), '--output', str(tmp_path / 'f.csv')
    )
    assert_failed_cleanly(tmp_path, status, out, err, 'nope.csv: no such file', [])


def test_existing_output_untouched_on_error(tmp_path, capsys):
    motion = write_text(tmp_path / 'motion.csv', 't,q\n0,0\n0,1\n')
    output = write_text(tmp_path / 'force.csv', 'previous result\n')
    status, *_ = run_tool(capsys, 'dahl', '--input', str(motion), '--output', str(output))
    assert status == 2
    assert output.read_text(encoding='utf-8') == 'previous result\n'


BAD_PARAMS = {
    'unknown_key': (
        'dahl',
        'coulomb_force: 2.0\n',
        "unknown parameter 'coulomb_force' (allowed for dahl: dahl_stiffness_n_per_m, "
        'coulomb_force_n, dahl_shape_exponent)',
    ),
    'other_model_key': (
        'dahl',
        'bristle_stiffness_n_per_m: 1.0e+5\n',
        "parameter 'bristle_stiffness_n_per_m' belongs to lugre, not to dahl",
    ),
    'key_of_several_models': (
        'maxwell_slip',
        'coulomb_force_n: 1.0\n',
        "'coulomb_force_n' belongs to dahl, lugre, static, gms, not to maxwell_slip",
    ),
    'model_key': ('dahl', 'model: lugre\n', "'model' cannot be set in the parameter file"),
    'string_value': (
        'dahl',
        'coulomb_force_n: strong\n',
        "parameter 'coulomb_force_n' must be a number, got str 'strong'",
    ),
    'yaml_1_1_exponent': (
        'lugre',
        'bristle_stiffness_n_per_m: 1e5\n',
        'must be a number, got str',
    ),
    'boolean_value': ('static', 'viscous_n_s_per_m: true\n', "'viscous_n_s_per_m' must be a"),
    'list_item': (
        'maxwell_slip',
        'element_deadband_m: [0.5, x]\n',
        "parameter 'element_deadband_m[1]' must be a number",
    ),
    'scalar_for_list': (
        'maxwell_slip',
        'element_deadband_m: 0.5\n',
        "parameter 'element_deadband_m' must be a list",
    ),
    'out_of_range': ('dahl', 'dahl_shape_exponent: 0.5\n', 'dahl_shape_exponent = 0.5 is inv'),
    'mismatched_lengths': (
        'maxwell_slip',
        'element_deadband_m: [0.5, 1.0]\n',
        'element_deadband_m = (0.5, 1.0) is invalid: allowed 4 values',
    ),
    'not_a_mapping': ('dahl', '- 1.0\n- 2.0\n', 'expected a mapping'),
    'invalid_yaml': ('dahl', 'coulomb_force_n: [1.0\n', 'params.yaml:2:1: invalid YAML'),
}


@pytest.mark.parametrize('case', BAD_PARAMS)
def test_bad_params_file_fails_cleanly(tmp_path, capsys, case):
    model, text, fragment = BAD_PARAMS[case]
    params = write_text(tmp_path / 'params.yaml', text)
    ramp_csv(tmp_path / 'motion.csv')
    status, out, err = run_tool(
        capsys,
        model,
        '--params',
        str(params),
        '--input',
        str(tmp_path / 'motion.csv'),
        '--output',
        str(tmp_path / 'force.csv'),
    )
    assert_failed_cleanly(tmp_path, status, out, err, fragment, ['motion.csv', 'params.yaml'])
    assert str(params) in err


def test_usage_errors_return_two(tmp_path, capsys):
    ramp_csv(tmp_path / 'motion.csv')
    status, _, err = run_tool(capsys, 'coulomb', '--input', 'motion.csv', '--output', 'f.csv')
    assert status == 2
    assert 'invalid choice' in err
    status, _, err = run_tool(
        capsys,
        'dahl',
        '--input',
        str(tmp_path / 'motion.csv'),
        '--output',
        str(tmp_path / 'f.csv'),
        '--plot',
        str(tmp_path / 'loop.xyz'),
    )
    assert_failed_cleanly(
        tmp_path, status, '', err, "unsupported plot format 'xyz'", ['motion.csv']
    )


def test_missing_output_directory_fails_cleanly(tmp_path, capsys):
    ramp_csv(tmp_path / 'motion.csv')
    status, out, err = run_tool(
        capsys,
        'dahl',
        '--input',
        str(tmp_path / 'motion.csv'),
        '--output',
        str(tmp_path / 'missing' / 'force.csv'),
    )
    assert_failed_cleanly(tmp_path, status, out, err, 'does not exist', ['motion.csv'])


# --------------------------------------------------------------------------------------------
# Plot
# --------------------------------------------------------------------------------------------


def test_plot_is_written(tmp_path, capsys):
    times_s = np.linspace(0.0, 2.0, 2001)
    positions_m = 1.5 * np.sin(2.0 * math.pi * times_s) * np.exp(-0.3 * times_s)
    rows = '\n'.join(
        f'{t!r},{q!r}' for t, q in zip(times_s.tolist(), positions_m.tolist(), strict=True)
    )
    motion = write_text(tmp_path / 'motion.csv', 't,q\n' + rows + '\n')
    plot = tmp_path / 'loop.png'
    status, out, err = run_tool(
        capsys,
        'maxwell_slip',
        '--input',
        str(motion),
        '--output',
        str(tmp_path / 'force.csv'),
        '--plot',
        str(plot),
    )
    assert (status, err) == (0, '')
    assert plot.read_bytes().startswith(PNG_SIGNATURE)
    assert plot.stat().st_size > 20_000  # three labelled panels, not an empty canvas
    assert str(plot) in out
    assert 'dissipated energy' in out
    assert sorted(path.name for path in tmp_path.iterdir()) == [
        'force.csv',
        'loop.png',
        'motion.csv',
    ]
