"""Bad messages, fault events and bad files in recordings (issue 8, items 5 and 7).

rcac-analyze analyses a bag with bad messages by dropping them (counted per topic and reason,
one printed line, in its JSON), reports the fault events of /rcac/events, and refuses a file
that is not a readable recording with one line naming it, exit 2, no traceback; mcap_replay
refuses it the same way (a process test) and replays a recovered bag.
"""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import allocate_domain_id
from ros_harness import Graph, Launcher

from rcac_friction_ros.cli.analyze import main as analyze_main
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.interface import cdr, exit_codes
from rcac_friction_ros.interface import topics as run_topics
from rcac_friction_ros.interface.events import Event
from rcac_friction_ros.interface.topics import DEFAULT_TOPICS
from rcac_friction_ros.recording import RunWriter, load_run, recover, write_result_to_mcap
from rcac_friction_ros.recording.metadata import (
    INFO_RECORD,
    SCENARIO_RECORD,
    info_record,
    scenario_record,
)
from rcac_friction_ros.recording.offline import result_messages
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

SAMPLE_NS = 1_000_000
SPECS = {spec.name: spec for spec in DEFAULT_TOPICS}
REPLAY_TIMEOUT_S = 120.0  # a replay process starts (rclpy, numba imports) in 2-20 s
FASTDDS = Path(sys.executable).with_name('fastdds')


@pytest.fixture(scope='module')
def short_run():
    """0.2 s of example_5_1 offline (200 samples, 1 mass, RCAC)."""
    return simulate(load_scenario(resolve_scenario('example_5_1')), duration_s=0.2)


def _string_cdr(text: str) -> bytes:
    encoded = text.encode() + b'\0'
    return b'\x00\x01\x00\x00' + struct.pack('<I', len(encoded)) + encoded


def _bad_messages(result) -> dict[str, list[tuple[int, bytes]]]:
    """Per topic, (position in the topic's stream, message) to insert; and what replaces."""
    measurement = cdr.JointStateEncoder(['mass_1'], 1)
    truth3 = cdr.JointStateEncoder(['mass_1', 'mass_2', 'mass_3'], 3, 3, 3)
    truth = cdr.JointStateEncoder(['mass_1'], 1, 1, 1)
    force = cdr.WrenchStampedEncoder()
    labels = result.record_labels
    size = cdr.adaptation_template(labels).fields['data'].count
    wrong = cdr.adaptation_template(labels[:-1])

    def adaptation(row):
        return cdr.encode_columns(cdr.adaptation_template(labels), {'data': np.array([row])})[0]

    good_row = np.zeros(size)
    return {
        '/plant/measurement': [
            (20, measurement.encode(20 * SAMPLE_NS + 1, (0.5,))),  # off_grid
            (21, measurement.encode(2_000_000_000 * 10**9, (0.5,))),  # 2e9 s: out_of_window
            (31, measurement.encode(30 * SAMPLE_NS, (99.0,))),  # duplicate of k = 30
        ],
        '/plant/ground_truth': [
            (40, truth.encode(40 * SAMPLE_NS, (math.nan,), (0.0,), (0.0,))),
            (41, truth3.encode(41 * SAMPLE_NS, (1, 2, 3), (1, 2, 3), (1, 2, 3))),
        ],
        '/controller/force': [(50, force.encode(-(10**9), 3.0))],  # before the run
        '/controller/adaptation': [
            (3, cdr.encode_columns(wrong, {'data': np.zeros((1, size - 1))})[0]),
            (4, adaptation(np.where(np.arange(size) == 1, math.nan, good_row))),
            (5, adaptation(np.concatenate([[1e12], good_row[1:]]))),
            (6, adaptation(np.concatenate([[5.5], good_row[1:]]))),
        ],
    }


def _write_bad_bag(path: Path, result) -> Path:
    per_topic = result_messages(result)
    inserts = _bad_messages(result)
    with RunWriter(path) as writer:
        writer.add_metadata(
            INFO_RECORD, info_record(result.scenario, writer='test', clock='sim', start_time_ns=1)
        )
        writer.add_metadata(SCENARIO_RECORD, scenario_record(result.scenario))
        for spec in DEFAULT_TOPICS:
            writer.add_topic(spec)
        for topic, (samples, messages) in per_topic.items():
            extra = dict(inserts.get(topic, []))
            for index, (k, data) in enumerate(zip(samples, messages, strict=True)):
                if index in extra:
                    writer.write(topic, extra[index], int(k) * SAMPLE_NS)
                if topic == '/plant/measurement' and k == 10:
                    data = data[:-5]  # truncated: malformed
                writer.write(topic, data, int(k) * SAMPLE_NS)
        events = [
            Event('plant_simulator', 'peer_silent', 1200, 1, 'no force for 0.1 s').to_json(),
            Event('plant_simulator', 'peer_silent', 2400, 2, 'no force for 0.1 s').to_json(),
            Event('rcac_controller', 'malformed', 77, 5, 'truncated measurement').to_json(),
        ]
        for index, text in enumerate(events):
            writer.write('/rcac/events', _string_cdr(text), index)
        writer.write('/rcac/events', _string_cdr('not an event'), 3)
        writer.write('/rcac/events', b'\x00\x01\x00\x00\xff', 4)  # truncated
    return path


EXPECTED_DROPS = {
    '/plant/measurement': {'malformed': 1, 'off_grid': 1, 'out_of_window': 1, 'duplicate': 1},
    '/plant/ground_truth': {'wrong_length': 1, 'non_finite': 1},
    '/command/reference': {},
    '/controller/force': {'out_of_window': 1},
    '/clock': {},
    '/controller/adaptation': {
        'wrong_length': 1,
        'non_finite': 1,
        'out_of_window': 1,
        'off_grid': 1,
    },
}


def test_bad_messages_are_dropped_counted_and_the_rest_analysed(tmp_path, short_run, capsys):
    bag = _write_bad_bag(tmp_path / 'bad', short_run)
    loaded = load_run(bag)
    assert {topic: dict(reasons) for topic, reasons in loaded.dropped.items()} == {
        topic: reasons for topic, reasons in EXPECTED_DROPS.items()
    }
    result = loaded.result
    assert result.times_s.size == 200  # the far-future stamp sized nothing
    assert math.isnan(result.positions_m[10, 0])  # its only message was truncated
    assert result.positions_m[30, 0] == short_run.positions_m[30, 0]  # the first one kept
    valid = np.ones(200, dtype=bool)
    valid[10] = False
    np.testing.assert_array_equal(result.positions_m[valid], short_run.positions_m[valid])
    np.testing.assert_array_equal(result.control_n, short_run.control_n)
    np.testing.assert_array_equal(result.friction_n[:, 0], short_run.friction_n[:, 0])
    assert loaded.integrity['/plant/measurement'].missing_examples == (10,)

    json_path = tmp_path / 'bad.json'
    assert analyze_main([str(bag), '--json', str(json_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    dropped = [line for line in err if line.startswith('rcac-analyze: warning: dropped')]
    assert dropped == [
        'rcac-analyze: warning: dropped 11 bad message(s): /plant/measurement (malformed 1, '
        'off_grid 1, out_of_window 1, duplicate 1); /plant/ground_truth (wrong_length 1, '
        'non_finite 1); /controller/force (out_of_window 1); /controller/adaptation '
        '(wrong_length 1, non_finite 1, off_grid 1, out_of_window 1)'
    ]
    assert (
        'rcac-analyze: 3 fault event(s): malformed 1 (rcac_controller 1); peer_silent 2 '
        '(plant_simulator 2); 2 unreadable' in err
    )
    assert sum('rcac-analyze: event: {' in line for line in err) == 3
    recording = json.loads(json_path.read_text())['recording']
    assert recording['dropped'] == EXPECTED_DROPS and recording['dropped_total'] == 11
    events = recording['events']
    assert events['counts'] == {
        'peer_silent': {'plant_simulator': 2},
        'malformed': {'rcac_controller': 1},
    }
    assert events['reported'] == {
        'peer_silent': {'plant_simulator': 2},
        'malformed': {'rcac_controller': 5},
    }
    assert (events['messages'], events['unreadable'], len(events['first'])) == (5, 2, 3)


def test_a_recording_without_the_events_topic_still_reads(tmp_path, short_run):
    bag = tmp_path / 'old'
    write_result_to_mcap(short_run, bag)  # no /rcac/events channel at all
    loaded = load_run(bag)
    assert loaded.complete and loaded.events.messages == 0
    assert loaded.events.describe() == 'no fault events'


# ------------------------------------------------------------------------------ bad files


def _flip(data: bytes, offset: int) -> bytes:
    flipped = bytearray(data)
    flipped[offset] ^= 0x10
    return bytes(flipped)


def _bad_files(tmp_path: Path, good: Path) -> list[tuple[Path, str]]:
    """(path, what the one line must say) of recordings that cannot be read."""
    data = good.read_bytes()
    cases = []

    def bag(name: str, mcap: bytes, metadata: bytes | None = None) -> Path:
        directory = tmp_path / name
        directory.mkdir()
        (directory / f'{name}_0.mcap').write_bytes(mcap)
        if metadata is not None:
            (directory / 'metadata.yaml').write_bytes(metadata)
        return directory

    middle = len(data) // 2
    cases.append((bag('flipped', _flip(data, middle)), 'damaged MCAP file'))
    cases.append((bag('header_only', data[:20]), 'unreadable MCAP header'))
    noise = np.random.default_rng(8).bytes(5000)
    cases.append((bag('noise', noise), 'not an MCAP file'))
    cases.append((bag('magic_noise', data[:8] + noise), 'unreadable MCAP header'))
    metadata = yaml.safe_load((good.parent / 'metadata.yaml').read_text())
    odd = {
        'binary': b'\xff\xfe\x00rosbag2\x81\x82',
        'nested': b'[' * 100_000,
        'pathless': yaml.safe_dump({'rosbag2_bagfile_information': {'version': 9}}).encode(),
        'paths_not_a_list': yaml.safe_dump(
            {'rosbag2_bagfile_information': {'relative_file_paths': 'run_0.mcap'}}
        ).encode(),
        'paths_of_numbers': yaml.safe_dump(
            {'rosbag2_bagfile_information': {'relative_file_paths': [5, None]}}
        ).encode(),
        'scalar': b'42\n',
        'yaml_error': b'rosbag2_bagfile_information: {relative_file_paths: [a, b\n',
    }
    for name, text in odd.items():
        cases.append((bag(f'meta_{name}', data, text), 'metadata.yaml: not rosbag2 metadata'))
    elsewhere = dict(metadata['rosbag2_bagfile_information'])
    elsewhere['relative_file_paths'] = ['../../etc/passwd']
    text = yaml.safe_dump({'rosbag2_bagfile_information': elsewhere}).encode()
    cases.append((bag('meta_escape', data, text), 'files listed in metadata.yaml are missing'))
    return cases


def test_rcac_analyze_refuses_bad_files_with_one_line_naming_them(tmp_path, short_run, capsys):
    good = write_result_to_mcap(short_run, tmp_path / 'good').mcap_path
    for path, message in _bad_files(tmp_path, good):
        assert analyze_main([str(path)]) == exit_codes.USAGE, path
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (path, err)
        assert str(path) in err[0], (path, err)


def test_mcap_replay_refuses_a_bad_bag_with_exit_2_and_replays_a_recovered_one(
    tmp_path, short_run
):
    good = write_result_to_mcap(short_run, tmp_path / 'good').mcap_path
    bad = dict((path.name, (path, message)) for path, message in _bad_files(tmp_path, good))
    cut = tmp_path / 'cut'
    cut.mkdir()
    (cut / 'cut_0.mcap').write_bytes(good.read_bytes()[: good.stat().st_size * 2 // 3])
    recovered = recover(cut)
    expected = load_run(recovered.output).result.control_n
    expected = expected[np.isfinite(expected)]  # the cut may leave the last sample's force
    domain = allocate_domain_id()
    launcher = Launcher(tmp_path, domain)
    graph = Graph(domain)
    config = resolve_scenario('example_5_1')
    try:
        forces = graph.collect(run_topics.FORCE)
        refused = [
            launcher.start('replay_node', config, f'bag:={bad[name][0]}')
            for name in ('flipped', 'meta_binary', 'noise')
        ]
        replay = launcher.start(
            'replay_node',
            config,
            f'bag:={recovered.output}',
            'topics:=[/controller/force]',
            'as_fast_as_possible:=true',
            'wait_for_subscribers:=1',
        )
        graph.spin_until(
            lambda: replay.poll() is not None and len(forces) >= expected.size,
            REPLAY_TIMEOUT_S,
            'the replay of the recovered bag',
        )
        codes = [process.wait(timeout=REPLAY_TIMEOUT_S) for process in refused]
    finally:
        launcher.stop_all()
        graph.close()
    assert replay.returncode == 0, launcher.output(replay)
    replayed = cdr.decode_columns(cdr.WRENCH_STAMPED_MSGTYPE, forces)['force'][:, 0]
    np.testing.assert_array_equal(replayed, expected)
    for name, process, code in zip(
        ('flipped', 'meta_binary', 'noise'), refused, codes, strict=True
    ):
        lines = launcher.output(process).strip().splitlines()
        assert code == exit_codes.USAGE, (name, lines)
        fatal = [line for line in lines if '[FATAL]' in line]
        assert len(fatal) == 1 and bad[name][1] in fatal[0], (name, lines)
        assert not any('Traceback' in line for line in lines), (name, lines)
    subprocess.run([str(FASTDDS), 'shm', 'clean'], capture_output=True, check=False)
