"""docs/foxglove_layout.json: a Foxglove layout; every path it plots is a number in a recording.

Its one non-plot panel is a "Diagnostics - Summary" of /diagnostics (node health).

The layout's structure is checked as Foxglove reads it (a panel tree over ``configById``, Plot
panels with ``paths``), every message path against the ROS 2 Jazzy definition of its topic's type
(recording/message_paths.py) and the sizes of every bundled RCAC scenario, and evaluated on
every message of a recording of the nodes' messages (the offline writer, which writes the
nodes' bytes; test_experiment.py evaluates it on a real lockstep run too), where it must give
the run's own numbers. ROS-free.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.interface.layouts import adaptation_size
from rcac_friction_ros.interface.topics import DEFAULT_TOPICS
from rcac_friction_ros.recording import write_result_to_mcap
from rcac_friction_ros.recording.message_paths import (
    MessagePathError,
    check_path,
    layout_plots,
    load_layout,
    panel_ids,
    parse_message_path,
    path_series,
)
from rcac_friction_ros.recording.reader import read_raw
from rcac_friction_ros.scenarios import list_examples, load_scenario, resolve_scenario

REPO = Path(__file__).resolve().parents[1]
LAYOUT = REPO / 'docs' / 'foxglove_layout.json'
TYPES = {spec.name: spec.msgtype for spec in DEFAULT_TOPICS}
SAMPLE_NS = 1_000_000


@pytest.fixture(scope='module')
def layout():
    return load_layout(LAYOUT)


def _paths(layout) -> list[str]:
    return [path for panel in layout_plots(layout) for path, _ in panel.series]


DIAGNOSTICS_PANEL = {  # Foxglove's "Diagnostics - Summary" panel: its config keys
    'minLevel',
    'pinnedIds',
    'hardwareIdFilter',
    'topicToRender',
    'sortByLevel',
    'foxglovePanelTitle',
}


def test_the_layout_is_a_tree_of_plot_panels_foxglove_can_import(layout):
    assert set(layout) == {
        'configById',
        'globalVariables',
        'userNodes',
        'playbackConfig',
        'layout',
    }
    leaves = panel_ids(layout['layout'])
    assert sorted(leaves) == sorted(layout['configById'])  # each panel once, none dangling
    diagnostics = [panel_id for panel_id in leaves if panel_id.startswith('DiagnosticSummary!')]
    assert len(diagnostics) == 1  # node health: one summary of /diagnostics
    config = layout['configById'][diagnostics[0]]
    assert set(config) == DIAGNOSTICS_PANEL and config['minLevel'] == 0, config
    assert TYPES[config['topicToRender']] == 'diagnostic_msgs/msg/DiagnosticArray', config
    for panel_id, config in layout['configById'].items():
        if panel_id in diagnostics:
            continue
        assert panel_id.startswith('Plot!'), panel_id
        assert config['xAxisVal'] == 'timestamp' and config['paths'], panel_id
        for item in config['paths']:
            assert set(item) >= {'value', 'enabled', 'timestampMethod'}, item
            # header stamps are k h (1970), the timeline is the log time t0 + k h: receive time
            assert item['timestampMethod'] == 'receiveTime', item
    titles = [panel.title for panel in layout_plots(layout)]
    assert len(titles) == 5 and len(set(titles)) == 5


def test_the_layout_plots_what_the_readme_promises(layout):
    paths = set(_paths(layout))
    assert {
        '/command/reference.point.x',
        '/plant/measurement.position[0]',
        '/controller/force.wrench.force.x',
        '/plant/ground_truth.effort[0]',
        '/controller/adaptation.data[1].@log10',
    } <= paths
    theta = [path for path in paths if path.startswith('/controller/adaptation.data[')]
    assert len(theta) >= 2  # trace P and at least one theta_i


def test_every_plotted_path_names_a_number_of_its_topics_type(layout):
    for text in _paths(layout):
        path = parse_message_path(text)
        assert path.topic in TYPES, text
        assert check_path(path, TYPES[path.topic]) == 'float64', text


RCAC_20 = [  # the layout's theta panel is for n_c = 20 (N_1 = data[22], Q_1 = data[42])
    name
    for name in list_examples()
    if (scenario := load_scenario(resolve_scenario(name))).controller.controller_type == 'rcac'
    and scenario.controller.order == 20
]


@pytest.mark.parametrize('name', RCAC_20)
def test_every_index_the_layout_plots_exists_in_the_bundled_rcac_scenarios_of_n_c_20(layout, name):
    scenario = load_scenario(resolve_scenario(name))
    sizes = {
        '/plant/measurement': scenario.plant.n_masses,
        '/plant/ground_truth': scenario.plant.n_masses,
        '/controller/adaptation': adaptation_size(scenario.controller.record_labels()),
    }
    labels = ('sample', *scenario.controller.record_labels())
    for text in _paths(layout):
        path = parse_message_path(text)
        indices = [part for part in path.parts if isinstance(part, int)]
        assert all(index < sizes[path.topic] for index in indices), (name, text)
    assert labels[22] == 'theta_21' and labels[42] == 'theta_41'  # the N and Q blocks' first
    assert {'example_5_1', 'example_5_2'} <= set(RCAC_20)


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """0.3 s of example_5_1 as the nodes publish it, and the run."""
    result = simulate(load_scenario(resolve_scenario('example_5_1')), duration_s=0.3)
    bag = tmp_path_factory.mktemp('foxglove') / 'run'
    write_result_to_mcap(result, bag)
    return bag, result


def test_every_plotted_path_gives_the_runs_own_numbers_in_a_recording(layout, recorded):
    bag, result = recorded
    series = path_series(bag, _paths(layout))
    raw = read_raw(bag, topics=set(TYPES))
    offset_ns = int(raw.metadata['log_time']['offset_ns'])
    n = result.times_s.size
    record_k = [int(k) for k in np.rint(result.record_times_s / 0.001)]
    expected = {
        '/command/reference.point.x': result.command_m,
        '/plant/measurement.position[0]': result.positions_m[:, 0],
        '/controller/force.wrench.force.x': result.control_n,
        '/plant/ground_truth.effort[0]': result.friction_n[:, 0],
    }
    for text, values in expected.items():
        log_times, plotted = series[text]
        assert np.array_equal(plotted, values), text
        assert (log_times - offset_ns).tolist() == [k * SAMPLE_NS for k in range(n)], text
    log_times, theta_21 = series['/controller/adaptation.data[22]']
    rows = np.vstack([result.record, result.final_record])  # the last sample's record too
    assert np.array_equal(theta_21, rows[:, 21])  # record = [trace P, theta_1 ..]
    assert np.array_equal(series['/controller/adaptation.data[42]'][1], rows[:, 41])
    assert (log_times - offset_ns).tolist() == [k * SAMPLE_NS for k in [*record_k, n - 1]]
    _, log_trace = series['/controller/adaptation.data[1].@log10']
    assert np.array_equal(log_trace, [math.log10(value) for value in rows[:, 0]])
    assert all(np.isfinite(values).all() for _, values in series.values())


def test_paths_outside_the_subset_or_the_types_are_refused():
    for text, problem in (
        ('/plant/measurement.position[:]', 'is not taken'),
        ('/plant/measurement{name=="a"}.position[0]', 'is not taken'),
        ('/plant/measurement.position[-1]', 'is not taken'),
        ('/controller/force.wrench.force.x.@derivative', '@derivative is not taken'),
        ('plant/measurement.position[0]', 'no topic name'),
        ('/plant/measurement', 'no field'),
    ):
        with pytest.raises(MessagePathError, match=problem):
            parse_message_path(text)
    for text, problem in (
        ('/plant/measurement.positions[0]', "has no field 'positions'"),
        ('/plant/measurement.position', 'not a number'),
        ('/plant/measurement.header.frame_id', 'ends at string'),
        ('/command/reference.point[0]', 'not an array'),
        ('/controller/force.wrench.force.x.y', 'not a message'),
    ):
        path = parse_message_path(text)
        with pytest.raises(MessagePathError, match=problem):
            check_path(path, TYPES[path.topic])


def test_a_path_beyond_the_messages_of_a_recording_is_refused(recorded):
    bag, _ = recorded
    with pytest.raises(MessagePathError, match=r'\[1\] beyond a sequence of 1'):
        path_series(bag, ['/plant/measurement.position[1]'])
    with pytest.raises(MessagePathError, match='topic /plant/timing not in'):
        path_series(bag, ['/plant/timing.data[0]'])


def test_the_layout_file_is_formatted_json():
    text = LAYOUT.read_text(encoding='utf-8')
    assert text == json.dumps(json.loads(text), indent=2) + '\n'


def test_the_preview_script_draws_every_panel_of_the_layout(recorded, tmp_path):
    """scripts/render_layout_preview.py (the figure of docs/running.md): one line per panel, a
    PNG; bad input is one line and exit 2."""
    bag, result = recorded
    script = REPO / 'scripts' / 'render_layout_preview.py'
    out = tmp_path / 'preview.png'
    done = subprocess.run(
        [sys.executable, str(script), str(bag), '--out', str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert len(lines) == 6 and lines[-1] == f'wrote {out}'
    assert f'{result.times_s.size} messages' in lines[1]  # u, one per sample
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    for arguments in ([str(tmp_path / 'missing')], ['--help']):
        done = subprocess.run(
            [sys.executable, str(script), *arguments],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        if arguments == ['--help']:
            assert done.returncode == 0 and 'docs/foxglove_layout.json' in done.stdout
        else:
            assert done.returncode == 2 and done.stderr.count('\n') == 1, done.stderr
