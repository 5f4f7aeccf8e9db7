"""rcac-sim: table, JSON keys, figure, progress, and clear errors on bad input."""

import json
import os
import stat
import subprocess
import sys

import pytest

from rcac_friction_ros.cli.sim import main
from rcac_friction_ros.scenarios import (
    dump_scenario,
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)

pytestmark = pytest.mark.numerical

DOCUMENTED_KEYS = {
    'rms_z_over_amplitude_last_period',
    't_5pct_s',
    't_1pct_s',
    'peak_abs_u_n',
    'peak_abs_u_after_1s_n',
    'rms_u_last_period_n',
    'tones',
}
TONE_KEYS = {
    'omega_rad_s',
    'phase_ur_deg',
    'phase_uy_deg',
    'phase_sum_deg',
    'gain_product',
    'controller_denominator_abs',
}


def test_run_writes_table_json_and_figure(tmp_path, capsys):
    json_path, plot_path = tmp_path / 'run.json', tmp_path / 'run.png'
    code = main(
        ['example_5_3', '--duration', '40', '--json', str(json_path), '--plot', str(plot_path)]
    )
    out, err = capsys.readouterr()
    assert code == 0
    assert 'RMS z / amplitude' in out and 'example_5_3' in out
    assert '100.0 %' in err  # progress reaches completion
    metrics = json.loads(json_path.read_text())
    assert DOCUMENTED_KEYS <= metrics.keys()
    assert TONE_KEYS <= metrics['tones'][0].keys()
    assert metrics['duration_s'] == 40.0
    assert plot_path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_list_names_every_bundled_example(capsys):
    assert main(['--list']) == 0
    names = capsys.readouterr().out.split()
    assert {'example_5_1', 'example_6_2', 'example_5_4_lugre'} <= set(names)


@pytest.mark.parametrize(
    'argv, message',
    [
        (['no_such_example'], 'no bundled example'),
        (['example_5_1', '--duration', '-2'], '--duration -2.0 is invalid'),
        (['example_5_1', '--duration', 'nan'], 'allowed > 0'),
        (['example_5_1', '--duration', 'inf'], '--duration inf is invalid: allowed > 0 (finite)'),
        (['example_5_1', '--duration', 'abc'], "argument --duration: invalid float value: 'abc'"),
        (['example_5_1', '--duration'], 'argument --duration: expected one argument'),
        (
            ['example_5_1', '--duration', '1e-9'],
            '--duration: duration_s = 1e-09 is invalid, 1e-06 samples: allowed >= 0.001 s',
        ),
        (['example_5_1', '--json', '/no/such/dir/x.json'], 'does not exist'),
        (['example_5_1', '--json', '.'], '--json .: a directory: allowed a file name'),
        (['example_5_1', '--plot', 'figure.gif'], 'allowed suffixes'),
        (
            ['example_5_1', '--duration', '1e6'],
            '--duration: duration_s = 1000000.0 is invalid, 1e+09 samples: allowed at most '
            '20,000,000 samples',
        ),
        (
            ['example_5_1', '--duration', '1e308'],
            '--duration: duration_s = 1e+308 is invalid, inf samples: allowed at most',
        ),
        (['.'], '.: a directory: allowed a scenario file or an example name'),
        (['DEVICE'], 'DEVICE: not a regular file: allowed a scenario file'),
        (['example_5_1', '--bogus'], 'unrecognized arguments: --bogus'),
        ([], 'a scenario name or file is required'),
    ],
)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
    argv, message, capsys, tmp_path, monkeypatch, request
):
    if 'DEVICE' in argv:  # a private null device, never the machine's
        device = str(request.getfixturevalue('char_device'))
        argv, message = [device], message.replace('DEVICE', device)
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert err.startswith('rcac-sim: error: ') and err.count('\n') == 1, err
    assert message in err
    assert out == ''
    assert list(tmp_path.iterdir()) == []


def test_bad_scenario_file_names_the_key(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text(
        '/**:\n  ros__parameters:\n    scenario: {name: x}\n'
        '    plant: {masses_kg: [-1.0]}\n'
        '    friction: {mass_1: {model: none}}\n'
        '    command: {amplitudes_m: [1.0], frequencies_rad_s: [1.0]}\n'
    )
    assert main([str(bad)]) == 2
    assert 'plant.masses_kg' in capsys.readouterr().err


def test_too_many_substeps_are_refused_at_load_naming_the_key(tmp_path, capsys):
    # a traceback-free refusal in one line instead of 86 s of work (issue 8)
    text = resolve_scenario('example_6_1').read_text(encoding='utf-8')
    assert 'substeps' not in text
    text = text.replace('      discretisation:', '      substeps: 100000\n      discretisation:')
    path = tmp_path / 'slow.yaml'
    path.write_text(text, encoding='utf-8')
    assert main([str(path), '--duration', '0.5']) == 2
    out, err = capsys.readouterr()
    assert err.startswith('rcac-sim: error: slow.yaml: plant.substeps = 100000 is invalid, ')
    assert err.count('\n') == 1 and out == ''
    assert 'allowed at most' in err and '(at most 120 s of computation)' in err
    # the same limit for --duration (PID: no model to build at load)
    text = resolve_scenario('example_5_1_pid').read_text(encoding='utf-8')
    text = text.replace('      discretisation:', '      substeps: 100\n      discretisation:')
    path.write_text(text, encoding='utf-8')
    assert main([str(path), '--duration', '20000']) == 2
    err = capsys.readouterr().err
    assert err.startswith('rcac-sim: error: --duration: plant.substeps = 100 is invalid, ')
    assert '(20,000,000 samples x 100 sub-steps, 1 mass, pid)' in err and err.count('\n') == 1


def test_a_diverging_plant_stops_the_run_with_a_clear_message(tmp_path, capsys):
    # forward Euler of K = 1e12 N/m at h = 1 ms: the state overflows within 0.1 s
    params = scenario_to_parameters(load_scenario(resolve_scenario('example_5_1_pid')))
    params.update({'plant.discretisation': 'euler', 'plant.spring_stiffness_n_per_m': 1.0e12})
    path = tmp_path / 'diverging.yaml'
    dump_scenario(scenario_from_parameters(params), path)
    json_path = tmp_path / 'run.json'
    assert main([str(path), '--duration', '1', '--json', str(json_path)]) == 1
    err = capsys.readouterr().err
    assert (
        'rcac-sim: the run stopped early: non-finite plant state or friction force (the plant '
        'diverged) at t = '
    ) in err
    metrics = json.loads(json_path.read_text())  # allow_nan=False: every value finite
    assert metrics['stopped_early'].startswith('non-finite plant state')


def test_json_and_plot_to_a_device_fifo_or_symlink_write_through_and_replace_nothing(
    tmp_path, char_device, fifo, capsys
):
    """--json DEVICE drops the output and leaves the device; --json FIFO sends the JSON into
    the pipe; a symlinked --plot writes the figure to the link's target, the link stays."""
    figure = tmp_path / 'figure.png'
    link = tmp_path / 'link.png'
    link.symlink_to(figure)
    argv = ['example_5_3_pid', '--duration', '1', '--plot', str(link)]
    assert main([*argv, '--json', str(char_device)]) == 0
    assert stat.S_ISCHR(os.lstat(char_device).st_mode)
    assert link.is_symlink() and figure.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert main(['example_5_3_pid', '--duration', '1', '--json', str(fifo.path)]) == 0
    assert json.loads(fifo.received())['duration_s'] == 1.0
    assert stat.S_ISFIFO(os.lstat(fifo.path).st_mode)
    assert f'wrote {fifo.path}' in capsys.readouterr().out


def test_json_to_dev_stdout_lands_after_the_table_in_a_redirected_file(tmp_path):
    """/dev/stdout is the process's own descriptor: written through it, in order, so a file
    the shell redirected to is neither replaced nor truncated."""
    out = tmp_path / 'run.txt'
    argv = ['example_5_3_pid', '--duration', '0.5', '--json', '/dev/stdout']
    with open(out, 'w') as stream:
        done = subprocess.run(
            [sys.executable, '-m', 'rcac_friction_ros.cli.sim', *argv],
            stdout=stream,
            stderr=subprocess.PIPE,
            text=True,
            timeout=300,
            check=False,
        )
    assert done.returncode == 0, done.stderr
    table, _, rest = out.read_text().partition('\n{')
    assert table.startswith('scenario') and 'RMS z / amplitude' in table
    document, _, tail = ('{' + rest).rpartition('}')
    assert json.loads(document + '}')['duration_s'] == 0.5
    assert tail.strip() == 'wrote /dev/stdout'
