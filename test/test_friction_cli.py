"""Tests of the ``rcac-friction`` command, run in-process through ``main(argv)`` (one check in a
real process)."""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rcac_friction_ros.cli import friction_tool
from rcac_friction_ros.cli.friction_tool import MODEL_SETTINGS, main
from rcac_friction_ros.core.friction import CONFIG_CLASSES, friction_config
from rcac_friction_ros.core.spec import field_specs

pytestmark = pytest.mark.numerical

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
    for model, declared in MODEL_SETTINGS.items():
        baseline = friction_config(model=model).params()
        for name in declared:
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
    # a traceback before (csv's field limit)
    'huge_field': (
        't,q\n0,' + 'x' * 200_000 + '\n',
        'motion.csv:2: not valid CSV: field larger than field limit (131072)',
    ),
    'huge_number': (
        't,q\n0,0\n1,' + '9' * 100_000 + '\n',
        "motion.csv:3: column 'q' (field 2): '9999999999999999999999999999999999999999'... "
        '(100,000 characters) is not finite',
    ),
    'nul_bytes': ('t,q\n0,\x00\x01\n', "motion.csv:2: column 'q' (field 2): '\\x00\\x01' is not"),
    'unclosed_quote': ('t,q\n"0,0\n', 'motion.csv:2: not valid CSV: unexpected end of data'),
    'q_1e308': (
        't,q\n0,0\n1,1e308\n',
        "motion.csv:3: column 'q' (field 2): 1e+308 m is invalid: allowed |q| <= 1e+50 m",
    ),
    't_beyond': ('t,q\n0,0\n1e60,0\n', "column 't' (field 1): 1e+60 s is invalid: allowed |t|"),
    'velocity_beyond': (
        't,q\n0,0\n1e-60,1\n',
        'motion.csv:3: the velocity from line 2 is 1e+60 m/s: allowed |dq/dt| <= 1e+50 m/s',
    ),
    'long_header': (
        'x' * 1000 + '\n0\n1\n',
        "(header: 'xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx'...",
    ),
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


@pytest.mark.parametrize(
    ('content', 'fragment'),
    [
        (b't,q\n0,0\n1,\xff\n', 'motion.csv: not a UTF-8 text file (byte 10): allowed a CSV'),
        (b'\x89PNG\r\n\x1a\n\x00\x00', 'motion.csv: not a UTF-8 text file (byte 0)'),
    ],
    ids=['latin_1', 'binary'],
)
def test_a_motion_file_that_is_not_utf8_fails_cleanly(tmp_path, capsys, content, fragment):
    motion = tmp_path / 'motion.csv'
    motion.write_bytes(content)
    status, out, err = run_tool(
        capsys, 'gms', '--input', str(motion), '--output', str(tmp_path / 'force.csv')
    )
    assert_failed_cleanly(tmp_path, status, out, err, fragment, ['motion.csv'])


def test_a_byte_order_mark_is_read_as_utf8(tmp_path, capsys):
    motion = tmp_path / 'motion.csv'
    motion.write_bytes(b'\xef\xbb\xbft,q\n0,0\n1,0.5\n')  # as spreadsheet programs write it
    status, _, err = run_tool(
        capsys, 'dahl', '--input', str(motion), '--output', str(tmp_path / 'force.csv')
    )
    assert (status, err) == (0, '')
    np.testing.assert_array_equal(read_force_csv(tmp_path / 'force.csv')[1], [0.0, 0.5])


@pytest.mark.parametrize(
    ('name', 'fragment'), [('.', 'a directory: allowed a CSV'), ('device', 'not a regular')]
)
def test_a_motion_path_that_is_not_a_file_fails_cleanly(tmp_path, capsys, name, fragment, request):
    source = tmp_path if name == '.' else request.getfixturevalue('char_device')
    status, out, err = run_tool(
        capsys, 'dahl', '--input', str(source), '--output', str(tmp_path / 'force.csv')
    )
    assert_failed_cleanly(tmp_path, status, out, err, f'{source}: {fragment}', [])


def test_too_many_rows_or_bytes_fail_cleanly(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(friction_tool, 'MAX_MOTION_ROWS', 100)  # the bound, cheaply
    motion = tmp_path / 'motion.csv'
    ramp_csv(motion)  # 201 rows
    args = ['--input', str(motion), '--output', str(tmp_path / 'force.csv')]
    status, out, err = run_tool(capsys, 'static', *args)
    fragment = 'motion.csv:102: more than 100 data rows: allowed at most 100 samples'
    assert_failed_cleanly(tmp_path, status, out, err, fragment, ['motion.csv'])
    monkeypatch.setattr(friction_tool, 'MAX_MOTION_BYTES', 1000)
    status, out, err = run_tool(capsys, 'static', *args)
    size = motion.stat().st_size
    fragment = f'motion.csv: {size:,} bytes is too large: allowed a CSV text file of at most 1,000'
    assert_failed_cleanly(tmp_path, status, out, err, fragment, ['motion.csv'])


def test_a_force_that_is_not_finite_is_never_written(tmp_path, capsys, monkeypatch):
    # the settings' and motion's bounds rule this out (test_finite_results.py); the last guard
    def response(self, times_s, positions_m):
        return np.where(times_s > 1.0, math.nan, 0.0)

    monkeypatch.setattr(friction_tool.FrictionModel, 'response', response)
    ramp_csv(tmp_path / 'motion.csv')
    status, out, err = run_tool(
        capsys,
        'lugre',
        '--input',
        str(tmp_path / 'motion.csv'),
        '--output',
        str(tmp_path / 'force.csv'),
        '--plot',
        str(tmp_path / 'loop.png'),
    )
    fragment = 'data row 102 (t = 1.01 s, q = 2.02 m): the lugre force F = nan N is not finite'
    assert_failed_cleanly(tmp_path, status, out, err, fragment, ['motion.csv'])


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
    'beyond_the_magnitude_limit': (
        'lugre',
        'bristle_damping_n_s_per_m: 1.0e+308\n',
        'bristle_damping_n_s_per_m = 1e+308 is invalid: allowed [0, 1e+50] (finite)',
    ),
    'integer_beyond_a_double': (
        'dahl',
        'coulomb_force_n: ' + '9' * 400 + '\n',
        "parameter 'coulomb_force_n' must be a number, got int",
    ),
    'alias': (
        'dahl',
        'coulomb_force_n: &c 2.0\ndahl_stiffness_n_per_m: *c\n',
        'params.yaml:2:25: invalid YAML: alias *c is not allowed in a parameter file',
    ),
    'duplicate_key': (
        'dahl',
        'coulomb_force_n: 2.0\ncoulomb_force_n: 3.0\n',
        "params.yaml:2:1: invalid YAML: duplicate key 'coulomb_force_n'",
    ),
    'deep': ('dahl', '[' * 5000 + ']' * 5000 + '\n', 'params.yaml: nested too deeply'),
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


@pytest.mark.parametrize(
    ('output', 'fragment'),
    [
        ('missing/force.csv', 'does not exist'),
        ('taken', 'taken: a directory: allowed a file name'),
    ],
)
def test_an_output_that_cannot_be_written_fails_cleanly_before_any_work(
    tmp_path, capsys, output, fragment
):
    ramp_csv(tmp_path / 'motion.csv')
    (tmp_path / 'taken').mkdir()
    status, out, err = run_tool(
        capsys,
        'dahl',
        '--input',
        str(tmp_path / 'motion.csv'),
        '--output',
        str(tmp_path / output),
    )
    assert err.startswith(f'rcac-friction: error: --output {tmp_path / output}: '), err
    assert_failed_cleanly(tmp_path, status, out, err, fragment, ['motion.csv', 'taken'])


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


# --------------------------------------------------------------------------------------------
# Fuzzing: any CSV text or bytes gives finite output (exit 0) or one line (exit 2)
# --------------------------------------------------------------------------------------------

_FIELDS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(-1e3, 1e3).map(repr),
    st.integers(-10, 10**400).map(str),
    st.sampled_from(['', ' ', '1e308', '-1e60', '1e-320', 'nan', 'inf', '1_0', '"', '"1,2"', 'x']),
    st.text(max_size=20),
    st.text(alphabet='9', min_size=300, max_size=400),
    st.just('x' * 140_000),  # beyond csv's field limit
)
_HEADERS = st.sampled_from(['t,q', 'q,t', 't,q,note', 't', 'q,q,t', 'T,Q', '', 't;q'])
_NEWLINES = st.sampled_from(['\n', '\r\n', '\r'])


@st.composite
def _csv_texts(draw) -> bytes:
    """A header and rows of mostly numeric fields: sorted times, odd numbers, odd text."""
    newline = draw(_NEWLINES)
    rows = [draw(_HEADERS)]
    for k in range(draw(st.integers(0, 8))):
        if draw(st.booleans()):  # a plausible row: increasing time, small position
            rows.append(f'{k * 0.01!r},{draw(st.floats(-1.0, 1.0))!r}')
        else:
            rows.append(','.join(draw(st.lists(_FIELDS, min_size=0, max_size=4))))
    return newline.join(rows).encode('utf-8') + draw(st.sampled_from([b'', b'\n', b'\x00']))


@st.composite
def _mutated_valid_file(draw) -> bytes:
    """A valid motion file with a few bytes replaced, inserted or removed."""
    data = bytearray(b't,q\n0.0,0.0\n0.01,0.02\n0.02,0.05\n0.03,0.01\n')
    for _ in range(draw(st.integers(1, 4))):
        position = draw(st.integers(0, len(data) - 1))
        action = draw(st.sampled_from(['replace', 'insert', 'delete']))
        byte = draw(st.integers(0, 255))
        if action == 'replace':
            data[position] = byte
        elif action == 'insert':
            data.insert(position, byte)
        elif len(data) > 1:
            del data[position]
    return bytes(data)


def _run_in_process(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


@settings(max_examples=300, deadline=None, derandomize=True)
@given(
    content=st.one_of(_csv_texts(), _mutated_valid_file(), st.binary(max_size=200)),
    model=st.sampled_from(sorted(MODEL_SETTINGS)),
)
def test_any_motion_file_gives_finite_forces_or_one_line(content, model):
    """Exit 0 with finite forces written, or exit 2 with one line naming the file and nothing
    written; never a traceback (hypothesis, derandomized)."""
    with tempfile.TemporaryDirectory() as directory:
        motion, output = Path(directory) / 'motion.csv', Path(directory) / 'force.csv'
        motion.write_bytes(content)
        status, out, err = _run_in_process(
            [model, '--input', str(motion), '--output', str(output)]
        )
        if status == 0:
            assert err == ''
            assert np.all(np.isfinite(read_force_csv(output)))
        else:
            assert status == 2, (status, err)
            assert err.startswith(f'rcac-friction: error: {motion}') and err.count('\n') == 1
            assert out == '' and sorted(os.listdir(directory)) == ['motion.csv']


def test_a_huge_field_in_a_real_process_is_one_line_without_a_traceback(tmp_path):
    motion = write_text(tmp_path / 'motion.csv', 't,q\n0,' + 'x' * 200_000 + '\n')
    completed = subprocess.run(
        [
            sys.executable,
            '-m',
            'rcac_friction_ros.cli.friction_tool',
            'lugre',
            '--input',
            str(motion),
            '--output',
            str(tmp_path / 'force.csv'),
        ],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert completed.returncode == 2
    assert completed.stdout == ''
    assert completed.stderr == (
        f'rcac-friction: error: {motion}:2: not valid CSV: field larger than field limit '
        '(131072)\n'
    )
    assert sorted(path.name for path in tmp_path.iterdir()) == ['motion.csv']


def test_outputs_to_a_device_fifo_or_symlink_replace_nothing(tmp_path, capsys, char_device, fifo):
    """--output DEVICE drops the CSV and leaves the device; --output FIFO sends it into the
    pipe; a symlinked --plot writes the figure through the link."""
    ramp_csv(tmp_path / 'motion.csv')
    figure, link = tmp_path / 'loop.png', tmp_path / 'link.png'
    link.symlink_to(figure)
    motion = ['dahl', '--input', str(tmp_path / 'motion.csv')]
    status, _, err = run_tool(capsys, *motion, '--output', str(char_device), '--plot', str(link))
    assert (status, err) == (0, '')
    assert stat.S_ISCHR(os.lstat(char_device).st_mode)
    assert link.is_symlink() and figure.read_bytes()[:8] == PNG_SIGNATURE
    status, _, err = run_tool(capsys, *motion, '--output', str(fifo.path))
    assert (status, err) == (0, '')
    assert fifo.received().decode().splitlines()[0] == 't,q,F'
    assert stat.S_ISFIFO(os.lstat(fifo.path).st_mode)
