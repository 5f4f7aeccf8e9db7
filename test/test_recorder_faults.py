"""The recorder process under faults (issue 8): SIGKILL, lost messages, SIGHUP, bad topics.

A real ``mcap_recorder`` subprocess records a 1 kHz stream of the per-sample topics (raw CDR
from the codec's encoders, published on absolute deadlines as a realtime plant would).
Killed with SIGKILL at a given sample, its file is rewritten by ``rcac-recover`` as a complete
bag: of the messages published more than 1 s before the kill, at least 99.9 % must be in it,
each byte for byte as published, and nothing else. Counted exactly: every message is
identified by its topic and the sample k of its stamp (adaptation: data[0]). Waits are on
conditions (subscription counts, acknowledgements, the process's exit) with deadlines; the
only sleeps pace the publisher.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import allocate_domain_id
from rclpy.duration import Duration
from ros_harness import Graph, Launcher

from rcac_friction_ros.cli.recover import main as recover_main
from rcac_friction_ros.interface import cdr, exit_codes
from rcac_friction_ros.interface import topics as run_topics
from rcac_friction_ros.nodes import ros_topics
from rcac_friction_ros.recording import load_run, mcap_file
from rcac_friction_ros.recording.metadata import RECOVERY_RECORD, SCENARIO_RECORD
from rcac_friction_ros.scenarios import load_scenario

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'example_5_1.yaml'
FASTDDS = Path(sys.executable).with_name('fastdds')
SAMPLE_NS = 1_000_000  # h = 1 ms (example_5_1)
RATE_HZ = 1000.0
HORIZON_S = 1.0  # the bound: what was published this long before the kill is on disk
REQUIRED_FRACTION = 0.999
# The recorder imports rclpy and numba (no compilation): 2-4 s idle here, up to about 20 s
# with the suite on both cores, 34 s beside three cold-compiling nodes at load 9
# (ros_harness.COLD_START_S); 120 s leaves room for a loaded machine.
RECORDER_START_TIMEOUT_S = 120.0
EXIT_TIMEOUT_S = 10.0  # SIGKILL ends a process at once; reaping it takes milliseconds
STOP_TIMEOUT_S = 30.0  # a signalled recorder drains (at most 1 s) and finishes its file
ACK_TIMEOUT_S = 10.0  # a reliable subscriber acknowledges within a heartbeat (about 3 s)
TOPICS = (
    run_topics.CLOCK,
    run_topics.MEASUREMENT,
    run_topics.GROUND_TRUTH,
    run_topics.REFERENCE,
    run_topics.FORCE,
    run_topics.ADAPTATION,  # every ADAPTATION_EVERY samples: data = [k, record]
)
ADAPTATION_EVERY = 10
LABELS = load_scenario(CONFIG).controller.record_labels()
RESULTS: dict[int, dict] = {}


class StreamPublisher:
    """The per-sample topics at 1 kHz from the codec's encoders, the adaptation every
    ADAPTATION_EVERY samples; remembers every message it sent, by (topic, k), and when
    (monotonic s, after the sample's last publish)."""

    def __init__(self, graph: Graph):
        qos = ros_topics.DATA_QOS
        self.publishers = {
            topic: graph.node.create_publisher(ros_topics.run_topic_class(topic), topic, qos)
            for topic in TOPICS
        }
        self._clock = cdr.ClockEncoder()
        self._measurement = cdr.JointStateEncoder(['mass_1'], 1)
        self._truth = cdr.JointStateEncoder(['mass_1'], 1, 1, 1)
        self._reference = cdr.PointStampedEncoder()
        self._force = cdr.WrenchStampedEncoder()
        self._adaptation = cdr.adaptation_template(LABELS)
        self._adaptation_values = range(self._adaptation.fields['data'].count - 1)
        self.sent: dict[tuple[str, int], bytes] = {}
        self.published_s: list[float] = []

    def matched(self) -> bool:
        return all(p.get_subscription_count() >= 1 for p in self.publishers.values())

    def messages(self, k: int) -> dict[str, bytes]:
        stamp_ns = k * SAMPLE_NS
        q = 1e-3 * k
        messages = {
            run_topics.CLOCK: self._clock.encode(stamp_ns),
            run_topics.MEASUREMENT: self._measurement.encode(stamp_ns, (q,)),
            run_topics.GROUND_TRUTH: self._truth.encode(stamp_ns, (q,), (1.0,), (-0.5,)),
            run_topics.REFERENCE: self._reference.encode(stamp_ns, 0.25 * k),
            run_topics.FORCE: self._force.encode(stamp_ns, 2.0 - k),
        }
        if k % ADAPTATION_EVERY == 0:
            row = np.arange(1 + len(self._adaptation_values), dtype=float) + k
            row[0] = k
            messages[run_topics.ADAPTATION] = cdr.encode_columns(
                self._adaptation, {'data': row[np.newaxis, :]}
            )[0]
        return messages

    def publish_until(self, stop_at_k: int, on_reached=None, skip=frozenset()) -> None:
        """Samples 0, 1, ... on absolute 1 ms deadlines, leaving out the (topic, k) in
        ``skip``; at ``stop_at_k``, before publishing it, call ``on_reached()`` and stop."""
        start_s = time.monotonic()
        for k in range(stop_at_k + 1):
            if k == stop_at_k:
                if on_reached is not None:
                    on_reached()
                return
            for topic, data in self.messages(k).items():
                if (topic, k) in skip:
                    continue
                self.publishers[topic].publish(data)
                self.sent[(topic, k)] = data
            self.published_s.append(time.monotonic())
            delay = start_s + (k + 1) / RATE_HZ - time.monotonic()
            if delay > 0:
                time.sleep(delay)  # pacing the stream, not synchronisation


def _start_recorder(launcher: Launcher, graph: Graph, stream: StreamPublisher, *overrides):
    """A recorder subprocess, once it has subscribed to every topic of ``stream``."""
    recorder = launcher.start('recorder_node', CONFIG, *overrides)
    graph.spin_until(
        lambda: stream.matched() or recorder.poll() is not None,
        RECORDER_START_TIMEOUT_S,
        'the recorder to subscribe',
    )
    assert recorder.poll() is None, launcher.output(recorder)
    return recorder


def _sample_of(topic: str, data: bytes) -> int:
    if topic == run_topics.ADAPTATION:
        return int(cdr.decode_columns(cdr.FLOAT64_MULTI_ARRAY_MSGTYPE, [data])['data'][0, 0])
    return cdr.leading_time_ns(data) // SAMPLE_NS


def _recovered_messages(bag: Path) -> list[tuple[str, int, bytes]]:
    """(topic, k, bytes) of every message of the (complete) bag."""
    found = []

    def keep(channel, _log, _publish, _sequence, data) -> None:
        found.append((channel.topic, _sample_of(channel.topic, data), data))

    scan = mcap_file.scan(next(bag.glob('*.mcap')), keep)
    assert scan.state == mcap_file.COMPLETE, scan.problem
    return found


@pytest.mark.parametrize('kill_at_k', [0, 150, 1_200, 4_000])  # 4 s: mid-run
def test_a_sigkilled_recorder_keeps_all_but_the_last_second(tmp_path, kill_at_k):
    domain = allocate_domain_id()
    launcher = Launcher(tmp_path, domain)
    graph = Graph(domain)
    bag = tmp_path / 'killed'
    killed_s = [0.0]
    try:
        stream = StreamPublisher(graph)
        recorder = _start_recorder(launcher, graph, stream, f'output:={bag}')

        def kill() -> None:
            killed_s[0] = time.monotonic()
            recorder.kill()  # SIGKILL

        stream.publish_until(kill_at_k, kill)
        assert recorder.wait(timeout=EXIT_TIMEOUT_S) == -9
    finally:
        launcher.stop_all()
        graph.close()
        subprocess.run([str(FASTDDS), 'shm', 'clean'], capture_output=True, check=False)

    # before: what the recorder left (no summary, no metadata.yaml)
    assert not (bag / 'metadata.yaml').exists()
    assert mcap_file.scan(bag / 'killed_0.mcap').state == mcap_file.UNFINISHED
    assert recover_main([str(bag)]) == 0
    recovered = bag.with_name('killed_recovered')
    assert (recovered / 'metadata.yaml').is_file()
    messages = _recovered_messages(recovered)

    keys = [(topic, k) for topic, k, _ in messages]
    assert len(set(keys)) == len(keys), 'a message recovered twice'
    for topic, k, data in messages:
        assert stream.sent[(topic, k)] == data, (topic, k)  # published, byte for byte
    deadline_s = killed_s[0] - HORIZON_S
    due = {key for key in stream.sent if stream.published_s[key[1]] < deadline_s}
    kept = due & set(keys)
    fraction = len(kept) / len(due) if due else 1.0
    newest = max((k for _, k in keys), default=-1)
    lag_s = killed_s[0] - stream.published_s[newest] if newest >= 0 else float('nan')
    RESULTS[kill_at_k] = {
        'published': len(stream.sent),
        'due': len(due),
        'recovered_of_due': len(kept),
        'recovered': len(keys),
        'newest_recovered_age_s': lag_s,
    }
    print(f'\nSIGKILL at k = {kill_at_k}: {RESULTS[kill_at_k]}')
    assert fraction >= REQUIRED_FRACTION, RESULTS[kill_at_k]

    # the recovered bag is a run recording: scenario, recovery record, rcac-analyze reads it
    scan = mcap_file.scan(recovered / 'killed_recovered_0.mcap')
    records = dict(scan.metadata)
    assert SCENARIO_RECORD in records
    assert records[RECOVERY_RECORD]['source_state'] == 'unfinished'
    assert int(records[RECOVERY_RECORD]['messages']) == len(keys)
    if kill_at_k >= 1_200:  # messages of every topic on disk: the run can be rebuilt
        loaded = load_run(recovered)
        assert loaded.recovery is not None and not loaded.cut_short


def test_a_recorder_that_lost_a_message_says_so_and_exits_6_also_on_sighup(tmp_path):
    """1000 samples of a 1 s run, the force of k = 500 never published: the recorder, stopped
    with SIGHUP, finishes its file, says in one line what it lost, exits 6."""
    domain = allocate_domain_id()
    launcher = Launcher(tmp_path, domain)
    graph = Graph(domain)
    bag = tmp_path / 'gap'
    try:
        stream = StreamPublisher(graph)
        recorder = _start_recorder(
            launcher, graph, stream, f'output:={bag}', 'duration_s:=1.0', 'use_sim_time:=true'
        )
        stream.publish_until(1000, skip={(run_topics.FORCE, 500)})
        for publisher in stream.publishers.values():
            assert publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        recorder.send_signal(signal.SIGHUP)
        assert recorder.wait(timeout=STOP_TIMEOUT_S) == exit_codes.RECORDING_INCOMPLETE
    finally:
        launcher.stop_all()
        graph.close()
    log = launcher.output(recorder)
    lost = [line for line in log.splitlines() if 'recording incomplete' in line]
    assert len(lost) == 1 and '[WARN]' in lost[0], log
    assert (
        'recording incomplete: 1 samples missing (/controller/force 1; lost, or never '
        'published): exit status 6'
    ) in lost[0]
    assert (bag / 'metadata.yaml').is_file()
    assert mcap_file.scan(bag / 'gap_0.mcap').state == mcap_file.COMPLETE
    loaded = load_run(bag)
    assert loaded.recorder_summary['lost_total'] == 1
    assert loaded.integrity[run_topics.FORCE].missing_examples == (500,)


BAD_TOPICS = (
    '[]',
    '5',
    '[/a b]',
    '[/unknown]',
    "['/1abc:std_msgs/msg/String']",
    "['/plant//x:std_msgs/msg/String']",
    '[/plant/measurement,/plant/measurement]',
)


def test_bad_topics_give_one_fatal_line_and_exit_1(tmp_path):
    """Each value in a recorder of its own, all started at once."""
    launcher = Launcher(tmp_path, allocate_domain_id())
    never = tmp_path / 'never'
    try:
        recorders = [
            launcher.start(
                'recorder_node', CONFIG, f'output:={tmp_path / "never"}', f'topics:={v}'
            )
            for v in BAD_TOPICS
        ]
        codes = [recorder.wait(timeout=RECORDER_START_TIMEOUT_S) for recorder in recorders]
    finally:
        launcher.stop_all()
    for value, recorder, code in zip(BAD_TOPICS, recorders, codes, strict=True):
        lines = launcher.output(recorder).strip().splitlines()
        assert code == exit_codes.FAILURE, (value, lines)
        fatal = [line for line in lines if '[FATAL]' in line]
        assert len(fatal) == 1 and 'mcap_recorder: topics' in fatal[0], (value, lines)
        assert not any('Traceback' in line for line in lines), (value, lines)
    assert not never.exists()
