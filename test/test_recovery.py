"""Recordings that survive their writer: time-bounded chunks, unfinished files, rcac-recover.

ROS-free: the writer with an injected clock, files cut at every chunk boundary, the CLI. The
SIGKILL of a real recorder process is in test_recorder_kill.py.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from rcac_friction_ros.cli.analyze import main as analyze_main
from rcac_friction_ros.cli.recover import main as recover_main
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.interface.topics import DEFAULT_TOPICS
from rcac_friction_ros.recording import RunWriter, load_run, mcap_file, recover
from rcac_friction_ros.recording.metadata import (
    INFO_RECORD,
    LOG_TIME_RECORD,
    RECOVERY_RECORD,
    SCENARIO_RECORD,
    info_record,
    scenario_record,
)
from rcac_friction_ros.recording.offline import result_messages
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

SAMPLE_NS = 1_000_000
SPECS = {spec.name: spec for spec in DEFAULT_TOPICS}


class FakeClock:
    """Monotonic seconds that move only when told."""

    def __init__(self):
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


def _messages_on_disk(path: Path) -> tuple[mcap_file.McapScan, list[bytes]]:
    found = []
    scan = mcap_file.scan(path, lambda _c, _l, _p, _s, data: found.append(data))
    return scan, found


@pytest.fixture(scope='module')
def short_run():
    """0.5 s of example_5_1 offline."""
    return simulate(load_scenario(resolve_scenario('example_5_1')), duration_s=0.5)


def _write_recording(path: Path, result, chunk_size_bytes: int = 16384) -> Path:
    """``result`` as the recorder writes it (metadata first, messages sample by sample), in
    small chunks; returns the MCAP file."""
    per_topic = result_messages(result)
    with RunWriter(path, chunk_size_bytes=chunk_size_bytes) as writer:
        writer.add_metadata(
            INFO_RECORD,
            info_record(result.scenario, writer='test', clock='sim', start_time_ns=1),
        )
        writer.add_metadata(SCENARIO_RECORD, scenario_record(result.scenario))
        for topic in per_topic:
            writer.add_topic(SPECS[topic])
        for k in range(result.times_s.size):
            for topic, (samples, messages) in per_topic.items():
                for index in np.flatnonzero(samples == k):
                    writer.write(topic, messages[index], k * SAMPLE_NS)
    return writer.mcap_path


# ------------------------------------------------------------------------------- writer


def test_the_writer_flushes_the_chunk_in_progress_every_period(tmp_path, short_run):
    clock = FakeClock()
    path = tmp_path / 'flushing.mcap'
    writer = RunWriter(path, flush_period_s=0.5, clock=clock).open()
    writer.add_metadata(SCENARIO_RECORD, scenario_record(short_run.scenario))
    writer.add_topic(SPECS['/controller/force'])
    force = result_messages(short_run)['/controller/force'][1]

    # header and metadata are on disk at once: a recorder killed now leaves a readable file
    scan, on_disk = _messages_on_disk(path)
    assert scan.state == mcap_file.UNFINISHED and on_disk == []
    assert dict(scan.metadata)[SCENARIO_RECORD] == scenario_record(short_run.scenario)

    for k in range(100):  # within the period: still in the chunk being filled
        clock.now_s = 0.004 * k
        writer.write('/controller/force', force[k], k * SAMPLE_NS)
    assert _messages_on_disk(path)[1] == []
    clock.now_s = 0.5
    writer.write('/controller/force', force[100], 100 * SAMPLE_NS)  # due: flushed with it
    assert _messages_on_disk(path)[1] == force[:101]
    assert writer.flushes == 1

    writer.write('/controller/force', force[101], 101 * SAMPLE_NS)
    clock.now_s = 0.99
    assert not writer.flush_if_due()  # the idle check of the recorder's loop
    clock.now_s = 1.0
    assert writer.flush_if_due()
    assert _messages_on_disk(path)[1] == force[:102]
    writer.finish()
    scan, on_disk = _messages_on_disk(path)
    assert scan.state == mcap_file.COMPLETE and on_disk == force[:102]


def test_a_full_chunk_reaches_the_file_without_a_flush(tmp_path, short_run):
    clock = FakeClock()
    path = tmp_path / 'by_size.mcap'
    writer = RunWriter(path, chunk_size_bytes=1024, flush_period_s=3600.0, clock=clock).open()
    writer.add_topic(SPECS['/plant/ground_truth'])
    truth = result_messages(short_run)['/plant/ground_truth'][1]
    for k in range(200):
        writer.write('/plant/ground_truth', truth[k], k * SAMPLE_NS)
    scan, on_disk = _messages_on_disk(path)
    assert writer.flushes == 0 and len(scan.chunks) >= 10
    assert on_disk == truth[: len(on_disk)] and 150 < len(on_disk) < 200
    writer.finish()


def test_fsync_puts_every_flush_and_the_new_file_name_on_disk(tmp_path, short_run, monkeypatch):
    synced = []
    real_fsync = os.fsync
    monkeypatch.setattr(
        'rcac_friction_ros.recording.writer.os.fsync',
        lambda fd: synced.append(fd) or real_fsync(fd),
    )
    clock = FakeClock()
    writer = RunWriter(tmp_path / 'durable', flush_period_s=0.5, fsync=True, clock=clock).open()
    assert len(synced) == 1  # the directory entry of the new file
    writer.add_topic(SPECS['/controller/force'])
    force = result_messages(short_run)['/controller/force'][1]
    for k in range(3):
        clock.now_s = 0.5 * (k + 1)
        writer.write('/controller/force', force[k], k * SAMPLE_NS)
    assert writer.flushes == 3 and len(synced) == 4
    writer.finish()
    assert len(synced) == 5  # and the finished file


# ------------------------------------------------------------------- unfinished, recovered


def test_every_cut_of_a_recording_recovers_exactly_its_complete_chunks(tmp_path, short_run):
    original = _write_recording(tmp_path / 'whole.mcap', short_run)
    data = original.read_bytes()
    full, all_messages = _messages_on_disk(original)
    assert full.state == mcap_file.COMPLETE
    ends = [span.offset + span.length for span in full.chunks]
    header_end = 8 + 9 + int.from_bytes(data[9:17], 'little')  # magic, prefix, Header body
    cuts = {end + delta for end in ends for delta in (-1, 0, 1)}
    cuts = sorted(cuts | {9, header_end - 1, header_end, 100, len(data) - 1})
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for index, cut in enumerate(cuts):
        source = tmp_path / f'cut_{index}'
        source.mkdir()
        (source / f'cut_{index}_0.mcap').write_bytes(data[:cut])
        expected = sum(span.messages for span in full.chunks if span.offset + span.length <= cut)
        if cut < header_end:  # inside the Header record: not a recording
            assert recover_main([str(source)]) == 2
            continue
        report = recover(source)
        assert report.messages == expected, cut
        assert report.state in (mcap_file.UNFINISHED, mcap_file.SUMMARY_DAMAGED), report.problem
        recovered = report.output
        assert recovered == tmp_path / f'cut_{index}_recovered'
        scan, messages = _messages_on_disk(next(recovered.glob('*.mcap')))
        assert scan.state == mcap_file.COMPLETE and messages == all_messages[:expected]
        assert (source / f'cut_{index}_0.mcap').read_bytes() == data[:cut]  # input untouched
        record = dict(scan.metadata)[RECOVERY_RECORD]
        assert record['messages'] == str(expected) and record['recovered'] == 'true'
        if index % 7 == 0:  # other readers take it (slow: a few)
            with AnyReader([recovered], default_typestore=typestore) as bag:
                assert bag.message_count == expected


def test_a_recovered_run_reads_back_as_the_run_up_to_the_cut(tmp_path, short_run):
    original = _write_recording(tmp_path / 'whole.mcap', short_run)
    data = original.read_bytes()
    bag = tmp_path / 'killed'
    bag.mkdir()
    (bag / 'killed_0.mcap').write_bytes(data[: len(data) * 3 // 4])
    loaded_direct = load_run(bag)  # rcac-analyze reads an unfinished bag directly
    assert loaded_direct.cut_short == [bag / 'killed_0.mcap']
    assert recover_main([str(bag)]) == 0
    loaded = load_run(tmp_path / 'killed_recovered')
    assert loaded.recovery['source_state'] == 'unfinished' and not loaded.cut_short
    n = loaded.result.times_s.size
    assert 200 < n < 500
    assert n == loaded_direct.result.times_s.size
    control = loaded.result.control_n  # the cut may fall between measurement and force of k
    assert np.isfinite(control[: n - 1]).all()
    np.testing.assert_array_equal(control[: n - 1], short_run.control_n[: n - 1])
    np.testing.assert_array_equal(loaded.result.positions_m, short_run.positions_m[:n])
    info = yaml.safe_load((tmp_path / 'killed_recovered' / 'metadata.yaml').read_text())
    bag_info = info['rosbag2_bagfile_information']
    assert bag_info['custom_data']['rcac_friction_ros.recovered'] == 'true'
    assert bag_info['relative_file_paths'] == ['killed_recovered_0.mcap']


def test_a_log_time_offset_is_read_once_written_down_and_kept_by_recovery(tmp_path, short_run):
    """The recorder's lockstep offset: a clock read once, at the first message, added to log and
    publish times (the CDR bytes untouched); rcac-recover copies the times as they are (not
    offset twice) and the offset into metadata.yaml."""
    t0_ns = 1_767_225_600_123_456_789  # 2026-01-01T00:00:00.123456789Z
    reads = []

    def wall_clock() -> int:
        reads.append(t0_ns)
        return t0_ns

    path = tmp_path / 'dated' / 'dated_0.mcap'
    force = result_messages(short_run)['/controller/force'][1]
    writer = RunWriter(
        path.parent, log_time_offset=wall_clock, log_time_origin='test wall clock'
    ).open()
    writer.add_topic(SPECS['/controller/force'])
    assert writer.log_time_offset_ns == 0 and reads == []  # nothing read before a message
    for k in range(300):
        writer.write('/controller/force', force[k], k * SAMPLE_NS, publish_time_ns=k * SAMPLE_NS)
    writer.flush()
    assert reads == [t0_ns] and writer.log_time_offset_ns == t0_ns
    times = []
    scan = mcap_file.scan(
        path, lambda _c, log, publish, _s, data: times.append((log, publish, data))
    )
    assert [(log, publish) for log, publish, _ in times] == [
        (t0_ns + k * SAMPLE_NS,) * 2 for k in range(300)
    ]
    assert [data for *_, data in times] == force[:300]
    record = dict(scan.metadata)[LOG_TIME_RECORD]
    assert record['offset_ns'] == str(t0_ns) and record['origin'] == 'test wall clock'
    assert record['offset_time'] == '2026-01-01T00:00:00.123457+00:00'
    # killed here (no finish): recovered as it is on disk
    assert recover_main([str(path.parent)]) == 0
    recovered = tmp_path / 'dated_recovered'
    again = []
    scan = mcap_file.scan(
        next(recovered.glob('*.mcap')), lambda _c, log, publish, _s, _d: again.append(log)
    )
    assert again == [t0_ns + k * SAMPLE_NS for k in range(300)]
    assert dict(scan.metadata)[LOG_TIME_RECORD] == record
    info = yaml.safe_load((recovered / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data']['rcac_friction_ros.log_time_offset_ns'] == str(t0_ns)
    assert info['starting_time']['nanoseconds_since_epoch'] == t0_ns
    writer.finish()


def test_rcac_analyze_on_an_unfinished_bag_says_so_and_names_rcac_recover(
    tmp_path, short_run, capsys
):
    data = _write_recording(tmp_path / 'whole.mcap', short_run).read_bytes()
    bag = tmp_path / 'run'
    bag.mkdir()
    (bag / 'run_0.mcap').write_bytes(data[: len(data) // 2])
    json_path = tmp_path / 'run.json'
    assert analyze_main([str(bag), '--json', str(json_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    warnings = [line for line in err if 'warning' in line and 'unfinished' in line]
    assert len(warnings) == 1, err
    assert 'unfinished recording (torn record at byte' in warnings[0]
    assert f'`rcac-recover {bag}` writes a complete bag' in warnings[0]
    files = json.loads(json_path.read_text())['recording']['files']
    assert files[0]['state'] == 'unfinished' and files[0]['read_bytes'] < len(data) // 2


def test_rcac_recover_in_place_replaces_the_file_and_writes_metadata_yaml(
    tmp_path, short_run, capsys
):
    data = _write_recording(tmp_path / 'whole.mcap', short_run).read_bytes()
    bag = tmp_path / 'run'
    bag.mkdir()
    (bag / 'run_0.mcap').write_bytes(data[: len(data) // 2])
    assert recover_main([str(bag), '--in-place']) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith(f'rcac-recover: {bag}/run_0.mcap: unfinished')
    assert sorted(path.name for path in bag.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    assert mcap_file.scan(bag / 'run_0.mcap').state == mcap_file.COMPLETE
    assert recover_main([str(bag)]) == 0  # complete now: left alone
    assert capsys.readouterr().out.strip().endswith('complete, nothing to recover')
    assert not (tmp_path / 'run_recovered').exists()
    bare = tmp_path / 'bare.mcap'
    bare.write_bytes(data[: len(data) // 3])
    assert recover_main([str(bare), '--in-place']) == 0
    assert mcap_file.scan(bare).state == mcap_file.COMPLETE
    assert sorted(path.name for path in tmp_path.iterdir() if path.name.startswith('.')) == []


def test_rcac_recover_refuses_what_is_not_a_recording_with_one_line_and_exit_2(
    tmp_path, short_run, capsys
):
    data = _write_recording(tmp_path / 'whole.mcap', short_run).read_bytes()
    (tmp_path / 'notes.txt').write_text('not a recording\n')
    (tmp_path / 'empty').mkdir()
    (tmp_path / 'zero.mcap').write_bytes(b'')
    cut = tmp_path / 'cut'
    cut.mkdir()
    (cut / 'cut_0.mcap').write_bytes(data[:5000])
    (tmp_path / 'cut_recovered').mkdir()
    cases = [
        ([str(tmp_path / 'missing')], 'no such file or directory'),
        ([str(tmp_path / 'notes.txt')], 'not an MCAP file'),
        ([str(tmp_path / 'empty')], 'a directory without metadata.yaml or .mcap files'),
        ([str(tmp_path / 'zero.mcap')], 'not an MCAP file'),
        ([str(cut)], 'cut_recovered exists already: give another --out'),
        ([str(cut), '--out', str(tmp_path / 'empty')], 'empty exists already'),
    ]
    for argv, message in cases:
        assert recover_main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (argv, err)
    assert (cut / 'cut_0.mcap').read_bytes() == data[:5000]
    assert recover_main([str(cut), '--out', str(tmp_path / 'elsewhere')]) == 0
    assert (tmp_path / 'elsewhere' / 'metadata.yaml').is_file()


def _run_directory(tmp_path: Path, data: bytes) -> Path:
    """What scripts/run_experiment.sh leaves: RUN/recording/ (here an unfinished bag), logs."""
    run = tmp_path / 'example_5_1_lockstep_20261222_000000'
    (run / 'logs').mkdir(parents=True)
    (run / 'recording').mkdir()
    (run / 'recording' / 'recording_0.mcap').write_bytes(data)
    return run


def test_the_tools_take_a_run_directory_for_its_recording_and_say_so(
    tmp_path, short_run, capsys, fifo
):
    data = _write_recording(tmp_path / 'whole.mcap', short_run).read_bytes()
    run = _run_directory(tmp_path, data[: len(data) // 2])
    note = f'{run}: a run directory: reading its bag {run / "recording"}'
    assert analyze_main([str(run), '--json', str(fifo.path)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == f'rcac-analyze: {note}'
    assert json.loads(fifo.received())['recording']['files'][0]['state'] == 'unfinished'
    assert recover_main([str(run), '--in-place']) == 0
    captured = capsys.readouterr()
    assert captured.err == f'rcac-recover: {note}\n'
    assert captured.out.startswith(f'rcac-recover: {run}/recording/recording_0.mcap: unfinished')
    assert mcap_file.scan(run / 'recording' / 'recording_0.mcap').state == mcap_file.COMPLETE
    assert sorted(path.name for path in run.iterdir()) == ['logs', 'recording']


def test_rcac_recover_in_place_writes_through_a_symlinked_file_and_keeps_the_link(
    tmp_path, short_run, capsys
):
    data = _write_recording(tmp_path / 'whole.mcap', short_run).read_bytes()
    store = tmp_path / 'store'
    store.mkdir()
    real = store / 'real.mcap'
    real.write_bytes(data[: len(data) // 2])
    bag = tmp_path / 'run'
    bag.mkdir()
    (bag / 'run_0.mcap').symlink_to(real)
    bare = tmp_path / 'bare.mcap'
    bare.symlink_to(real)
    assert recover_main([str(bag), '--in-place']) == 0, capsys.readouterr().err
    assert (bag / 'run_0.mcap').is_symlink() and (bag / 'metadata.yaml').is_file()
    assert mcap_file.scan(real).state == mcap_file.COMPLETE
    real.write_bytes(data[: len(data) // 3])
    assert recover_main([str(bare), '--in-place']) == 0, capsys.readouterr().err
    assert bare.is_symlink() and mcap_file.scan(real).state == mcap_file.COMPLETE
    assert sorted(path.name for path in store.iterdir()) == ['real.mcap']  # no temporary


def test_rcac_recover_never_replaces_a_dangling_symlink_given_as_out(tmp_path, short_run, capsys):
    data = _write_recording(tmp_path / 'whole.mcap', short_run).read_bytes()
    (tmp_path / 'cut.mcap').write_bytes(data[: len(data) // 2])
    out = tmp_path / 'out'
    out.symlink_to(tmp_path / 'nowhere')
    assert recover_main([str(tmp_path / 'cut.mcap'), '--out', str(out)]) == 2
    assert capsys.readouterr().err == (
        f'rcac-recover: error: {out} exists already: give another --out\n'
    )
    assert out.is_symlink() and not (tmp_path / 'nowhere').exists()
