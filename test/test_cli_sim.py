"""rcac-sim: table, JSON keys, figure, progress, and clear errors on bad input."""

import json

import pytest

from rcac_friction_ros.cli.sim import main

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
        (['example_5_1', '--json', '/no/such/dir/x.json'], 'does not exist'),
        (['example_5_1', '--plot', 'figure.gif'], 'allowed suffixes'),
        (
            ['example_5_1', '--duration', '1e6'],
            '--duration: duration_s = 1000000.0 is invalid, 1e+09 samples: allowed at most '
            '20,000,000 samples',
        ),
        ([], 'a scenario name or file is required'),
    ],
)
def test_bad_input_exits_2_with_a_message_and_writes_nothing(
    argv, message, capsys, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert message in capsys.readouterr().err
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
