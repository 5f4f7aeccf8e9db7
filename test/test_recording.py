"""Recording: the MCAP recorder, reading runs back, rcac-analyze and the replay node.

ROS pieces run as subprocesses (recorder, replay) next to in-test rclpy nodes on their own
Context, each test on its own ROS_DOMAIN_ID with localhost discovery. Waits are on conditions
(log lines, subscription counts, acknowledgements, message counts) with deadlines; the only
sleeps pace the synthetic publisher at 1 kHz, as a plant would.
"""

from __future__ import annotations

import ast
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import rclpy.context
import yaml
from conftest import allocate_domain_id
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, WrenchStamped
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from rcac_friction_ros import __version__
from rcac_friction_ros.cli.analyze import main as analyze_main
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.config import Scenario
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.events import ScenarioEvent
from rcac_friction_ros.interface.cdr import (
    decode_columns,
    encode_columns,
    leading_time_ns,
    walk,
)
from rcac_friction_ros.interface.changes import LIVE, AppliedChange, live_name
from rcac_friction_ros.interface.events import Event
from rcac_friction_ros.interface.layouts import TIMING_FIELDS
from rcac_friction_ros.interface.topics import DEFAULT_TOPICS, message_definition
from rcac_friction_ros.nodes.ros_topics import CHANGES_QOS
from rcac_friction_ros.recording import (
    RecordingError,
    RunWriter,
    load_run,
    read_run,
    write_result_to_mcap,
)
from rcac_friction_ros.recording.metadata import scenario_from_record
from rcac_friction_ros.recording.offline import result_messages
from rcac_friction_ros.scenarios import load_scenario, resolve_scenario

pytestmark = pytest.mark.numerical

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'example_5_1.yaml'
RECORDING_PACKAGE = REPO / 'rcac_friction_ros' / 'recording'
SAMPLE_NS = 1_000_000  # h = 1 ms in every example


# --------------------------------------------------------------------------------- helpers


@pytest.fixture
def domain_id():
    """A ROS domain for this test alone, from this worker's block (conftest)."""
    return allocate_domain_id()


def _ros_env(domain: int, tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        ROS_LOG_DIR=str(tmp_path / 'ros_log'),
        RCUTILS_LOGGING_BUFFERED_STREAM='0',
        PYTHONUNBUFFERED='1',
    )
    return env


class Child:
    """A ROS node in a subprocess, its output collected line by line."""

    def __init__(self, module: str, ros_args: list[str], env: dict[str, str]):
        self.lines: list[str] = []
        self._changed = threading.Condition()
        self.process = subprocess.Popen(
            [sys.executable, '-m', module, '--ros-args', *ros_args],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.process.stdout:
            with self._changed:
                self.lines.append(line.rstrip())
                self._changed.notify_all()

    def wait_for_line(self, text: str, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        with self._changed:
            while True:
                for line in self.lines:
                    if text in line:
                        return line
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self.process.poll() is not None:
                    raise AssertionError(f'no line with {text!r}:\n' + self.output())
                self._changed.wait(min(remaining, 0.1))

    def output(self) -> str:
        with self._changed:
            return '\n'.join(self.lines)

    def wait(self, timeout_s: float) -> int:
        code = self.process.wait(timeout=timeout_s)
        self._reader.join(timeout=5.0)
        return code

    def stop(self) -> None:
        """Terminate if still running (the tests' finally)."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10.0)


class RosTestNode:
    """An rclpy node on its own Context in this process."""

    def __init__(self, name: str, domain: int):
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                described = what() if callable(what) else what
                raise AssertionError(f'timed out after {timeout_s} s waiting for {described}')
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def _qos(depth: int) -> QoSProfile:
    return QoSProfile(
        depth=depth, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
    )


def _stamp(message, k: int) -> None:
    message.sec, message.nanosec = divmod(k * SAMPLE_NS, 1_000_000_000)


class FakeRun:
    """Publishes the topics of docs/ros_interface.md with known values, sample by sample."""

    N_THETA = 60  # example_5_1: n_c = 20
    EVENT_SAMPLES = (100, 1500)  # a fault event on /rcac/events at these samples
    CHANGE_SAMPLE = 1200  # a live change applied, and one refused, on /rcac/changes
    CHANGE = (('friction.mass_1.coulomb_force_n', 2.0),)

    def __init__(self, ros: RosTestNode):
        node = ros.node
        self.publishers = {
            '/clock': node.create_publisher(Clock, '/clock', _qos(1000)),  # as the plant's
            '/plant/measurement': node.create_publisher(
                JointState, '/plant/measurement', _qos(1000)
            ),
            '/plant/ground_truth': node.create_publisher(
                JointState, '/plant/ground_truth', _qos(1000)
            ),
            '/command/reference': node.create_publisher(
                PointStamped, '/command/reference', _qos(1000)
            ),
            '/controller/force': node.create_publisher(
                WrenchStamped, '/controller/force', _qos(1000)
            ),
            '/controller/adaptation': node.create_publisher(
                Float64MultiArray, '/controller/adaptation', _qos(1000)
            ),
            '/plant/timing': node.create_publisher(Float64MultiArray, '/plant/timing', _qos(1000)),
            '/rcac/events': node.create_publisher(String, '/rcac/events', _qos(100)),
            '/diagnostics': node.create_publisher(DiagnosticArray, '/diagnostics', _qos(10)),
            '/rcac/changes': node.create_publisher(String, '/rcac/changes', CHANGES_QOS),
        }
        self.sent = {topic: [] for topic in self.publishers}

    @staticmethod
    def values(k: int) -> dict[str, float]:
        return {
            'q': 0.001 * k + 0.5 * math.sin(0.01 * k),
            'v': math.cos(0.01 * k),
            'friction': -0.25 * math.tanh(0.1 * k),
            'r': 5.0 * math.sin(0.0003 * k),
            'u': 10.0 * math.cos(0.002 * k) + 1e-9 * k,
        }

    def publish(self, k: int, last: bool = False) -> None:
        values = self.values(k)
        clock = Clock()
        _stamp(clock.clock, k)
        measurement = JointState(name=['mass_1'], position=[values['q']])
        _stamp(measurement.header.stamp, k)
        truth = JointState(
            name=['mass_1'],
            position=[values['q']],
            velocity=[values['v']],
            effort=[values['friction']],
        )
        _stamp(truth.header.stamp, k)
        reference = PointStamped()
        _stamp(reference.header.stamp, k)
        reference.point.x = values['r']
        force = WrenchStamped()
        _stamp(force.header.stamp, k)
        force.wrench.force.x = values['u']
        for topic, message in (
            ('/clock', clock),
            ('/command/reference', reference),
            ('/plant/measurement', measurement),
            ('/plant/ground_truth', truth),
            ('/controller/force', force),
        ):
            self.publishers[topic].publish(message)
            self.sent[topic].append(message)
        if k % 10 == 0 or last:
            adaptation = Float64MultiArray()  # as the controller: one dimension, named fields
            size = 2 + self.N_THETA
            adaptation.layout.dim = [MultiArrayDimension(label='field', size=size, stride=size)]
            adaptation.data = [float(k), 0.5 + k] + [k * 1e-3 + i for i in range(self.N_THETA)]
            self.publishers['/controller/adaptation'].publish(adaptation)
            self.sent['/controller/adaptation'].append(adaptation)
        if k % 1000 == 999 or last:
            timing = Float64MultiArray(data=[1.0, 1.2, 3.0, 0.0, 0.0, 0.0, float(k + 1)])
            self.publishers['/plant/timing'].publish(timing)
            self.sent['/plant/timing'].append(timing)
            health = DiagnosticArray()  # as the plant's, once a second (not per sample)
            health.status = [
                DiagnosticStatus(
                    name='rcac_friction_ros: /fake_plant',
                    message='1000 samples/s',
                    values=[KeyValue(key='samples', value=str(k + 1))],
                )
            ]
            self.publishers['/diagnostics'].publish(health)
            self.sent['/diagnostics'].append(health)
        if k in self.EVENT_SAMPLES:
            count = self.EVENT_SAMPLES.index(k) + 1
            text = Event('fake_plant', 'off_grid', k, count, 'a test event').to_json()
            event = String(data=text)
            self.publishers['/rcac/events'].publish(event)
            self.sent['/rcac/events'].append(event)
        if k == self.CHANGE_SAMPLE:
            refused = (('plant.masses_kg', [-1.0]),)
            for change in (
                AppliedChange('fake_plant', k, live_name(k), LIVE, self.CHANGE),
                AppliedChange('fake_plant', k, live_name(k), LIVE, refused, 'negative'),
            ):
                message = String(data=change.to_json())
                self.publishers['/rcac/changes'].publish(message)
                self.sent['/rcac/changes'].append(message)

    def publish_paced(self, samples: range, rate_hz: float = 1000.0, on_sample=None) -> None:
        """One sample every 1 / rate_hz on absolute deadlines (pacing, as a plant runs)."""
        start = time.monotonic()
        for index, k in enumerate(samples):
            self.publish(k, last=k == samples[-1])
            if on_sample is not None:
                on_sample(k)
            delay = start + (index + 1) / rate_hz - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def wait_acknowledged(self, timeout_s: float) -> None:
        for topic, publisher in self.publishers.items():
            assert publisher.wait_for_all_acked(Duration(seconds=timeout_s)), topic

    def wait_matched(self, ros: RosTestNode, timeout_s: float) -> None:
        ros.spin_until(
            lambda: all(p.get_subscription_count() >= 1 for p in self.publishers.values()),
            timeout_s,
            'the recorder to subscribe',
        )


def _start_recorder(output: Path, env, *extra: str) -> Child:
    return Child(
        'rcac_friction_ros.nodes.recorder_node',
        ['--params-file', str(CONFIG), '-p', f'output:={output}', *extra],
        env,
    )


def _processes_mentioning(text: str) -> list[int]:
    found = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:
            continue
        if text in cmdline and int(entry.name) != os.getpid():
            found.append(int(entry.name))
    return found


@pytest.fixture(scope='module')
def offline_run():
    """example_5_3, 40 s (two command periods): an offline result and its recording."""
    scenario = load_scenario(resolve_scenario('example_5_3'))
    return simulate(scenario, duration_s=40.0)


# ------------------------------------------------------------------- recorder, synthetic


def test_recorder_writes_a_complete_rosbag2_mcap_of_a_synthetic_run(tmp_path, domain_id):
    n = 2000
    bag = tmp_path / 'synthetic'
    env = _ros_env(domain_id, tmp_path)
    recorder = _start_recorder(bag, env)
    ros = RosTestNode('fake_run', domain_id)
    try:
        run = FakeRun(ros)
        run.wait_matched(ros, 30.0)
        recorder.wait_for_line('run has a publisher', 30.0)

        def far_future_measurement(k):  # the recorder once died of MemoryError on this
            if k == 1000:
                stray = JointState(name=['mass_1'], position=[0.0])
                stray.header.stamp.sec = 2_000_000_000
                run.publishers['/plant/measurement'].publish(stray)

        run.publish_paced(range(n), on_sample=far_future_measurement)
        run.wait_acknowledged(10.0)
        recorder.process.send_signal(signal.SIGINT)
        assert recorder.wait(30.0) == 0, recorder.output()
    finally:
        recorder.stop()
        ros.close()
    log = recorder.output()
    assert '0 missing, 0 duplicate samples' in log, log
    assert '/plant/measurement: 2001 messages, 0 missing, 0 duplicates, 1 out_of_window' in log
    mcap_path = bag / 'synthetic_0.mcap'
    sent = run.sent
    counts = {topic: len(messages) for topic, messages in sent.items()}
    counts['/plant/measurement'] += 1  # the far-future one

    # mcap: header, summary, schemas, channels, metadata records
    with open(mcap_path, 'rb') as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        assert {index.compression for index in summary.chunk_indexes} == {'zstd'}
        assert summary.statistics.message_count == sum(counts.values())
        by_topic = {channel.topic: channel for channel in summary.channels.values()}
        assert set(by_topic) == {spec.name for spec in DEFAULT_TOPICS}
        for spec in DEFAULT_TOPICS:
            channel = by_topic[spec.name]
            schema = summary.schemas[channel.schema_id]
            assert channel.message_encoding == 'cdr'
            assert (schema.name, schema.encoding) == (spec.msgtype, 'ros2msg')
            assert schema.data.decode() == message_definition(spec.msgtype)
            qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
            assert qos[0]['reliability'] == 'reliable'
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
            assert summary.statistics.channel_message_counts[channel.id] == counts[spec.name]
        records = {record.name: record.metadata for record in reader.iter_metadata()}
    assert records['rcac_friction_ros']['package_version'] == __version__
    assert int(records['rcac_friction_ros']['start_time_ns']) > 0
    assert 'example_5_1' in records['rcac_friction_ros']['scenario_yaml']
    assert scenario_from_record(records['scenario'], 'test') == load_scenario(CONFIG)
    assert json.loads(records['recording_summary']['missing_total']) == 0
    # no use_sim_time: the receive times are wall-clock already, offset 0, and it says so
    assert records['log_time']['offset_ns'] == '0'
    assert records['log_time']['origin'].startswith('none')
    labels = load_scenario(CONFIG).controller.record_labels()
    fields = json.loads(records['array_fields']['/controller/adaptation'])
    assert fields == ['sample', *labels] and len(fields) == 2 + FakeRun.N_THETA
    assert json.loads(records['array_fields']['/plant/timing']) == list(TIMING_FIELDS)
    bag_info = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert bag_info['version'] == 9 and bag_info['message_count'] == sum(counts.values())

    # metadata.yaml beside the file, as rosbag2 writes it
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == [mcap_path.name]
    assert {
        t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']
    } == counts

    # mcap_ros2 decodes exactly what was sent, in order
    received = {topic: [] for topic in sent}
    for message in read_ros2_messages(str(mcap_path)):
        received[message.channel.topic].append(message.ros_msg)
    assert [m.wrench.force.x for m in received['/controller/force']] == [
        m.wrench.force.x for m in sent['/controller/force']
    ]
    for field in ('position', 'velocity', 'effort'):
        assert [list(getattr(m, field)) for m in received['/plant/ground_truth']] == [
            list(getattr(m, field)) for m in sent['/plant/ground_truth']
        ]
    assert [list(m.data) for m in received['/controller/adaptation']] == [
        list(m.data) for m in sent['/controller/adaptation']
    ]
    assert [(m.clock.sec, m.clock.nanosec) for m in received['/clock']] == [
        (m.clock.sec, m.clock.nanosec) for m in sent['/clock']
    ]

    # rosbags: the bag directory and the bare file, with the right types
    typestore = get_typestore(Stores.ROS2_JAZZY)
    for path in (bag, mcap_path):
        with AnyReader([path], default_typestore=typestore) as bag_reader:
            types = {c.topic: c.msgtype for c in bag_reader.connections}
            assert types == {spec.name: spec.msgtype for spec in DEFAULT_TOPICS}
            assert bag_reader.message_count == sum(counts.values())
            forces = [
                bag_reader.deserialize(raw, c.msgtype).wrench.force.x
                for c, _, raw in bag_reader.messages(
                    [c for c in bag_reader.connections if c.topic == '/controller/force']
                )
            ]
            assert forces == [m.wrench.force.x for m in sent['/controller/force']]

    # read_run: the histories from the stamps, nothing lost, the stray message dropped
    loaded = load_run(bag)
    assert not loaded.cut_short and not any(item.missing for item in loaded.integrity.values())
    assert {topic: reasons for topic, reasons in loaded.dropped.items() if reasons} == {
        '/plant/measurement': {'out_of_window': 1}
    }
    assert loaded.events.counts == {'off_grid': {'fake_plant': 2}}
    assert loaded.events.reported == {'off_grid': {'fake_plant': 2}}
    assert [json.loads(line)['sample'] for line in loaded.events.first] == [100, 1500]
    # the run's events are the changes applied (/rcac/changes), the refused one left out
    assert [change.refused for change in loaded.changes] == ['', 'negative']
    assert loaded.result.scenario.events == (
        ScenarioEvent(FakeRun.CHANGE_SAMPLE, FakeRun.CHANGE, f'live_{FakeRun.CHANGE_SAMPLE}'),
    )
    result = loaded.result
    assert result.times_s.size == n
    expected = [FakeRun.values(k) for k in range(n)]
    np.testing.assert_array_equal(result.positions_m[:, 0], [v['q'] for v in expected])
    np.testing.assert_array_equal(result.velocities_mps[:, 0], [v['v'] for v in expected])
    np.testing.assert_array_equal(result.friction_n[:, 0], [v['friction'] for v in expected])
    np.testing.assert_array_equal(result.command_m, [v['r'] for v in expected])
    np.testing.assert_array_equal(result.control_n, [v['u'] for v in expected])
    np.testing.assert_array_equal(result.final_theta, sent['/controller/adaptation'][-1].data[2:])
    assert result.theta.shape == (n // 10, FakeRun.N_THETA)  # on the 10-sample record grid


def test_sigterm_mid_run_leaves_a_readable_recording_and_no_process(tmp_path, domain_id):
    bag = tmp_path / 'terminated'
    started_ns = time.time_ns()
    env = _ros_env(domain_id, tmp_path)
    recorder = _start_recorder(bag, env, '-p', 'use_sim_time:=true')
    ros = RosTestNode('fake_run', domain_id)
    try:
        run = FakeRun(ros)
        run.wait_matched(ros, 30.0)
        recorder.wait_for_line('run has a publisher', 30.0)

        # the signal at sample 600: samples 0-499 (what is checked below) then had 100 ms to
        # arrive; at sample 500 a loaded CI run had 50 of them still in flight (2450 of 2500)
        def terminate_at_600(k):
            if k == 600:
                recorder.process.send_signal(signal.SIGTERM)

        run.publish_paced(range(1500), on_sample=terminate_at_600)  # still publishing after
        assert recorder.wait(30.0) == 0, recorder.output()
    finally:
        recorder.stop()
        ros.close()
    assert not _processes_mentioning(str(bag))
    with open(bag / 'terminated_0.mcap', 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        assert 500 <= summary.statistics.message_count < 7 * 1500
        log_times = [message.log_time for _, _, message in reader.iter_messages()]
        records = {record.name: record.metadata for record in reader.iter_metadata()}
        stamped = [
            (channel.topic, message.log_time, message.publish_time, message.data)
            for _, channel, message in reader.iter_messages()
            if channel.topic not in ('/controller/adaptation', '/plant/timing', '/rcac/events')
        ]
    assert (bag / 'metadata.yaml').is_file()
    # use_sim_time: log times are t0 + the stamps k h (within the run's 1.5 s), t0 the wall
    # clock at the recorder's first message, written down once; publish times t0 + the receive
    # times on the sim clock (the last /clock)
    offset_ns = int(records['log_time']['offset_ns'])
    assert started_ns < offset_ns < time.time_ns()
    assert 0 <= min(log_times) - offset_ns and max(log_times) - offset_ns < 1_500 * SAMPLE_NS
    assert len(stamped) >= 5 * 500
    for topic, log_ns, publish_ns, data in stamped:
        assert log_ns - offset_ns == leading_time_ns(data), topic
        assert 0 <= publish_ns - offset_ns < 1_500 * SAMPLE_NS, topic
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data']['rcac_friction_ros.log_time_offset_ns'] == str(offset_ns)
    assert info['starting_time']['nanoseconds_since_epoch'] == min(log_times)
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as bag_reader:
        assert bag_reader.message_count == summary.statistics.message_count
    loaded = load_run(bag)
    assert 500 <= loaded.result.times_s.size < 1500


# ---------------------------------------------------------------- offline round trip


def test_read_run_of_an_offline_recording_analyses_like_the_original(tmp_path, offline_run):
    bag = tmp_path / 'offline'
    summary = write_result_to_mcap(offline_run, bag)
    bare = write_result_to_mcap(offline_run, tmp_path / 'bare.mcap').mcap_path
    expected = analyse(offline_run)
    for path in (bag, summary.mcap_path, bare):
        loaded = load_run(path)
        assert loaded.complete, loaded.problems()
        result = loaded.result
        for field in dataclasses.fields(result):
            original, rebuilt = getattr(offline_run, field.name), getattr(result, field.name)
            if isinstance(original, np.ndarray):
                np.testing.assert_array_equal(rebuilt, original, err_msg=field.name)
            else:
                assert rebuilt == original, field.name
        assert analyse(result) == expected
    assert not (tmp_path / 'metadata.yaml').exists()  # a bare file is just the file
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as bag_reader:
        first = {}
        for connection, _, raw in bag_reader.messages():
            if connection.topic not in first:
                first[connection.topic] = bag_reader.deserialize(raw, connection.msgtype)
            if len(first) == 6:
                break
    assert first['/controller/force'].wrench.force.x == offline_run.control_n[0]
    assert first['/plant/measurement'].position.tolist() == offline_run.positions_m[0].tolist()
    assert len(first) == 6


def test_an_offline_recording_starts_at_its_date_with_stamps_k_h_and_named_fields(
    tmp_path, offline_run
):
    """Log times t0 + k h (t0 in the log_time record and metadata.yaml), header stamps k h,
    frame ids 'world', the adaptation's one dimension and its field names in array_fields."""
    short = simulate(offline_run.scenario, duration_s=0.2)
    before_ns = time.time_ns()
    bag = tmp_path / 'dated'
    write_result_to_mcap(short, bag)
    with open(bag / 'dated_0.mcap', 'rb') as stream:
        reader = make_reader(stream)
        records = {record.name: record.metadata for record in reader.iter_metadata()}
        offset_ns = int(records['log_time']['offset_ns'])
        assert before_ns <= offset_ns <= time.time_ns()
        assert records['rcac_friction_ros']['start_time_ns'] == str(offset_ns)
        for _, channel, message in reader.iter_messages():
            if channel.topic == '/clock':
                stamp = decode_columns('rosgraph_msgs/msg/Clock', [message.data])
                stamp_ns = int(stamp['clock_sec'][0]) * 10**9 + int(stamp['clock_nanosec'][0])
                assert message.log_time == message.publish_time == offset_ns + stamp_ns
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data']['rcac_friction_ros.log_time_offset_ns'] == str(offset_ns)
    assert info['starting_time']['nanoseconds_since_epoch'] == offset_ns
    fields = json.loads(records['array_fields']['/controller/adaptation'])
    assert (
        fields == ['sample', *short.record_labels]
        and '/plant/timing' not in records['array_fields']
    )
    messages = {}
    for message in read_ros2_messages(str(bag / 'dated_0.mcap')):
        messages.setdefault(message.channel.topic, []).append(message)
    for topic in ('/plant/measurement', '/plant/ground_truth', '/command/reference'):
        assert {m.ros_msg.header.frame_id for m in messages[topic]} == {'world'}, topic
        stamps = [
            m.ros_msg.header.stamp.sec * 10**9 + m.ros_msg.header.stamp.nanosec
            for m in messages[topic]
        ]
        assert stamps == [k * SAMPLE_NS for k in range(200)]
        assert [m.log_time_ns - offset_ns for m in messages[topic]] == stamps
    assert {m.ros_msg.header.frame_id for m in messages['/controller/force']} == {'world'}
    adaptation = messages['/controller/adaptation'][-1].ros_msg
    assert [(d.label, d.size, d.stride) for d in adaptation.layout.dim] == [
        ('field', len(fields), len(fields))
    ]
    assert adaptation.layout.data_offset == 0 and len(adaptation.data) == len(fields)
    assert adaptation.data[0] == 199.0  # the sample, then the record


def test_a_stamp_grid_logs_stamped_messages_at_their_stamps_and_bad_stamps_as_received(
    tmp_path,
):
    """The lockstep recorder's writer: a message stamped k h of the run is logged at t0 + k h
    (its receive time t0 + r becomes its publish time); a stamp off the grid, beyond the run or
    unreadable, and a message without a stamp, are logged at t0 + their receive time."""
    t0_ns = 1_800_000_000_000_000_000
    bag = tmp_path / 'grid.mcap'
    measurement = JointState(name=['mass_1'], position=[0.0])
    specs = {spec.name: spec for spec in DEFAULT_TOPICS}
    with RunWriter(bag, log_time_offset=t0_ns, stamp_grid=(SAMPLE_NS, 100)) as writer:
        for topic in ('/plant/measurement', '/controller/adaptation'):
            writer.add_topic(specs[topic])
        cases = []  # (topic, data, receive ns, expected log - t0)
        for stamp_ns, expected in (
            (7 * SAMPLE_NS, 7 * SAMPLE_NS),  # on the grid: its stamp
            (99 * SAMPLE_NS, 99 * SAMPLE_NS),
            (7 * SAMPLE_NS + 1, None),  # off the grid
            (100 * SAMPLE_NS, None),  # beyond the run's 100 samples
            (2_000_000_000 * 10**9, None),  # far beyond
        ):
            measurement.header.stamp.sec, measurement.header.stamp.nanosec = divmod(
                stamp_ns, 10**9
            )
            cases.append(('/plant/measurement', _serialize(measurement), 3 * SAMPLE_NS, expected))
        cases.append(('/plant/measurement', b'\x00\x01\x00\x00', 4 * SAMPLE_NS, None))
        cases.append(
            ('/controller/adaptation', _serialize(Float64MultiArray(data=[5.0])), 5, None)
        )
        for topic, data, received_ns, _ in cases:
            writer.write(topic, data, received_ns)
    with open(bag, 'rb') as stream:
        written = [
            (m.log_time, m.publish_time)
            for _, _, m in make_reader(stream).iter_messages(log_time_order=False)
        ]
    for (log_ns, publish_ns), (_, _, received_ns, expected) in zip(written, cases, strict=True):
        assert publish_ns == t0_ns + received_ns
        assert log_ns == t0_ns + (received_ns if expected is None else expected)


def _serialize(message) -> bytes:
    from rclpy.serialization import serialize_message

    return serialize_message(message)


def test_cdr_columns_match_rclpy_serialisation_both_ways():
    from rclpy.serialization import deserialize_message, serialize_message

    truth = JointState(name=['mass_1', 'mass_2'], position=[1.5, -2.0], velocity=[0.25, 3.0])
    truth.effort = [0.125, -0.5]
    truth.header.stamp.sec, truth.header.stamp.nanosec = 12, 345_000_000
    measurement = JointState(name=['mass_1'], position=[7.0])  # Fast CDR adds trailing bytes
    columns = decode_columns(
        'sensor_msgs/msg/JointState', [serialize_message(truth), serialize_message(truth)]
    )
    np.testing.assert_array_equal(columns['effort'], [[0.125, -0.5]] * 2)
    assert columns['stamp_sec'].tolist() == [12, 12]
    assert decode_columns('sensor_msgs/msg/JointState', [serialize_message(measurement)])[
        'position'
    ].tolist() == [[7.0]]
    template = walk('sensor_msgs/msg/JointState', serialize_message(truth))
    encoded = encode_columns(template, {'position': np.array([[9.0, 8.0]])})
    assert list(deserialize_message(encoded[0], JointState).position) == [9.0, 8.0]


def test_gaps_and_duplicates_are_reported_and_left_nan(tmp_path, offline_run):
    short = simulate(offline_run.scenario, duration_s=2.0)
    complete = write_result_to_mcap(short, tmp_path / 'complete.mcap').mcap_path
    specs = {spec.name: spec for spec in DEFAULT_TOPICS}
    path = tmp_path / 'gappy.mcap'
    with open(complete, 'rb') as stream, RunWriter(path) as writer:
        for record in make_reader(stream).iter_metadata():
            if record.name != 'rosbag2':
                writer.add_metadata(record.name, record.metadata)
        for topic, (samples, messages) in result_messages(short).items():
            writer.add_topic(specs[topic])
            for k, data in zip(samples, messages, strict=True):
                if topic == '/controller/force' and k == 100:
                    continue  # lost
                writer.write(topic, data, int(k) * SAMPLE_NS)
                if topic == '/plant/measurement' and k == 200:
                    writer.write(topic, data, int(k) * SAMPLE_NS)  # duplicated
    loaded = load_run(path)
    assert not loaded.complete
    force = loaded.integrity['/controller/force']
    assert (force.missing, force.missing_examples, force.duplicates) == (1, (100,), 0)
    assert loaded.integrity['/plant/measurement'].duplicates == 1
    assert math.isnan(loaded.result.control_n[100])
    np.testing.assert_array_equal(
        np.delete(loaded.result.control_n, 100), np.delete(short.control_n, 100)
    )
    np.testing.assert_array_equal(loaded.result.positions_m, short.positions_m)
    missing = '/controller/force: 1 of 2000 samples missing (k = 100)'
    assert missing in loaded.problems()


def test_recording_package_imports_no_ros():
    for module in sorted(RECORDING_PACKAGE.glob('*.py')):
        for node in ast.walk(ast.parse(module.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                root = name.split('.')[0]
                assert root != 'rclpy' and not root.endswith('_msgs'), f'{module.name}: {name}'


# --------------------------------------------------------------------------- rcac-analyze


def test_rcac_analyze_writes_the_metrics_and_figure_of_rcac_sim(tmp_path, offline_run, capsys):
    bag = tmp_path / 'run'
    write_result_to_mcap(offline_run, bag)
    json_path, plot_path = tmp_path / 'run.json', tmp_path / 'run.png'
    assert analyze_main([str(bag), '--json', str(json_path), '--plot', str(plot_path)]) == 0
    out = capsys.readouterr().out
    assert 'RMS z / amplitude' in out and 'example_5_3' in out
    metrics = json.loads(json_path.read_text())
    recording = metrics.pop('recording')  # beside the metrics of rcac-sim
    assert recording['complete'] and recording['samples'] == offline_run.times_s.size
    assert recording['dropped_total'] == 0 and recording['events']['messages'] == 0
    assert recording['files'][0]['state'] == 'complete'
    assert metrics == json.loads(json.dumps(analyse(offline_run)))
    assert {'rms_z_over_amplitude_last_period', 't_1pct_s', 'peak_abs_u_n', 'tones'} <= set(
        metrics
    )
    assert plot_path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_offline_difference_is_zero_for_the_offline_run_and_finds_a_changed_sample(
    offline_run,
):
    from rcac_friction_ros.cli.analyze import offline_difference

    short = simulate(offline_run.scenario, duration_s=2.0)
    assert offline_difference(short) == {
        'samples': 2000,
        'max_force_difference_n': 0.0,
        'max_position_difference_m': 0.0,
        'max_output_difference_m': 0.0,
        'first_difference_sample': -1,
    }
    changed = dataclasses.replace(short, control_n=short.control_n.copy())
    changed.control_n[700] += 1.5
    changed.control_n[900] = math.nan  # a gap in a recording: left out
    difference = offline_difference(changed)
    assert difference['samples'] == 1999 and difference['max_force_difference_n'] == 1.5
    assert difference['first_difference_sample'] == 700


def _bag_without(tmp_path: Path, result, *, scenario: bool, skip_topic: str = '') -> Path:
    path = tmp_path / f'partial_{scenario}_{skip_topic.replace("/", "_")}.mcap'
    per_topic = result_messages(result)
    specs = {spec.name: spec for spec in DEFAULT_TOPICS}
    with RunWriter(path) as writer:
        if scenario:
            from rcac_friction_ros.recording.metadata import scenario_record

            writer.add_metadata('scenario', scenario_record(result.scenario))
        for topic, (samples, messages) in per_topic.items():
            if topic == skip_topic:
                continue
            writer.add_topic(specs[topic])
            for k, data in zip(samples[:50], messages[:50], strict=False):
                writer.write(topic, data, int(k) * SAMPLE_NS)
    return path


def test_rcac_analyze_refuses_bad_input_with_one_line_and_exit_2(tmp_path, offline_run, capsys):
    short = simulate(offline_run.scenario, duration_s=0.2)
    text_file = tmp_path / 'notes.mcap'
    text_file.write_text('not a recording\n')
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(b'\x89MCAP0\r\n\x01')
    cases = [
        (tmp_path / 'missing', 'no such file or directory'),
        (text_file, 'not an MCAP file'),
        (cut, 'unreadable MCAP header'),
        (_bag_without(tmp_path, short, scenario=False), 'no scenario metadata record'),
        (
            _bag_without(tmp_path, short, scenario=True, skip_topic='/controller/force'),
            'topics missing or empty: /controller/force',
        ),
        (tmp_path, 'a directory without metadata.yaml or .mcap files'),
    ]
    (tmp_path / 'empty').mkdir()
    cases[-1] = (tmp_path / 'empty', cases[-1][1])
    for path, message in cases:
        assert analyze_main([str(path)]) == 2, path
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0], (path, err)


def test_read_run_errors_are_recording_errors(tmp_path):
    with pytest.raises(RecordingError, match='no such file'):
        read_run(tmp_path / 'nothing.mcap')


# --------------------------------------------------------------------------------- replay


def _replay(bag: Path, env, *params: str) -> Child:
    args = ['-p', f'bag:={bag}', '-p', 'wait_for_subscribers:=1']
    for param in params:
        args += ['-p', param]
    return Child('rcac_friction_ros.nodes.replay_node', args, env)


@pytest.fixture(scope='module')
def short_bag(tmp_path_factory, offline_run):
    """1.5 s of example_5_3 as a bag (1500 messages per per-sample topic)."""
    result = simulate(offline_run.scenario, duration_s=1.5)
    path = tmp_path_factory.mktemp('replay') / 'short'
    write_result_to_mcap(result, path)
    return result, path


def _subscribe(ros: RosTestNode, topic: str, msg_type, depth: int):
    received: list[tuple[float, object]] = []
    ros.node.create_subscription(
        msg_type, topic, lambda message: received.append((time.monotonic(), message)), _qos(depth)
    )
    return received


def _subscribe_sent(ros: RosTestNode, topic: str, msg_type, depth: int):
    """Like :func:`_subscribe`, but each message with the time its publisher wrote it (s, the
    middleware's source timestamp): the sender's schedule, whenever this node gets to it."""
    received: list[tuple[float, object]] = []
    ros.node.create_subscription(
        msg_type,
        topic,
        lambda message, info: received.append((info['source_timestamp'] * 1e-9, message)),
        _qos(depth),
    )
    return received


@pytest.fixture(scope='module')
def bag_within_depth(tmp_path_factory, offline_run):
    """0.9 s of example_5_3: 900 messages per topic, within the publishers' keep-last depth
    (1000). As fast as possible there is no flow control, so a longer topic can lose messages
    to a subscriber that a loaded machine schedules late (the writer overwrites them)."""
    result = simulate(offline_run.scenario, duration_s=0.9)
    path = tmp_path_factory.mktemp('replay_within_depth') / 'short'
    write_result_to_mcap(result, path)
    return result, path


def _missing_stamps(received, count: int) -> str:
    """Which of the samples 0..count-1 a list of (time, stamped message) lacks, in ranges."""
    have = {
        (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) // SAMPLE_NS for _, m in received
    }
    missing = [k for k in range(count) if k not in have]
    ranges, start = [], None
    for i, k in enumerate(missing):
        if start is None:
            start = k
        if i + 1 == len(missing) or missing[i + 1] != k + 1:
            ranges.append(f'{start}' if start == k else f'{start}-{k}')
            start = None
    return f'{len(received)} of {count} received; missing samples {", ".join(ranges) or "none"}'


def test_replay_as_fast_as_possible_with_a_topic_filter(tmp_path, domain_id, bag_within_depth):
    result, bag = bag_within_depth
    env = _ros_env(domain_id, tmp_path)
    ros = RosTestNode('replay_listener', domain_id)
    forces = _subscribe(ros, '/controller/force', WrenchStamped, 5000)
    measurements = _subscribe(ros, '/plant/measurement', JointState, 10)
    replay = _replay(bag, env, 'as_fast_as_possible:=true', 'topics:=[/controller/force]')
    try:
        ros.spin_until(
            lambda: len(forces) >= result.times_s.size or replay.process.poll() is not None,
            60.0,
            'the replayed forces',
        )
        ros.spin_until(lambda: replay.process.poll() is not None, 30.0, 'the replay to end')
        assert replay.wait(10.0) == 0, replay.output()
        # the replay exits once this reader has acknowledged everything: what is missing is
        # in its queue, not yet taken by the executor (one spin takes one message)
        ros.spin_until(
            lambda: len(forces) >= result.times_s.size,
            10.0,
            lambda: (
                f'the queued forces ({_missing_stamps(forces, result.times_s.size)}); '
                f'the replay said:\n{replay.output()}'
            ),
        )
    finally:
        replay.stop()
        ros.close()
    assert [message.wrench.force.x for _, message in forces] == result.control_n.tolist()
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in forces]
    assert stamps == [k * SAMPLE_NS for k in range(result.times_s.size)]
    assert measurements == []  # filtered out


def test_replay_at_rate_one_keeps_the_recorded_timing_and_publishes_clock(
    tmp_path, domain_id, short_bag
):
    result, bag = short_bag
    env = _ros_env(domain_id, tmp_path)
    ros = RosTestNode('replay_listener', domain_id)
    references = _subscribe_sent(ros, '/command/reference', PointStamped, 5000)
    clocks = _subscribe(ros, '/clock', Clock, 5000)
    replay = _replay(
        bag, env, 'rate:=1.0', 'publish_clock:=true', 'topics:=[/command/reference,/clock]'
    )
    try:
        ros.spin_until(
            lambda: replay.process.poll() is not None and len(references) >= result.times_s.size,
            60.0,
            'the replay to end',
        )
        assert replay.wait(10.0) == 0, replay.output()
    finally:
        replay.stop()
        ros.close()
    assert [m.point.x for _, m in references] == result.command_m.tolist()
    # the player's pace between the 10th and 90th percentile messages, by the times it wrote
    # them: this node's receive times came late and in bursts on a loaded machine (a span 22 %
    # short in one CI run, 21 % in another, while the player kept its schedule)
    first, last = (round(q * (result.times_s.size - 1)) for q in (0.1, 0.9))
    recorded_s = (last - first) * SAMPLE_NS / 1e9
    replayed_s = references[last][0] - references[first][0]
    assert abs(replayed_s - recorded_s) <= 0.2 * recorded_s, replayed_s
    clock_ns = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in clocks]
    assert clock_ns == sorted(clock_ns) and clock_ns[-1] == (result.times_s.size - 1) * SAMPLE_NS
    assert 'publish_clock: the recorded /clock is not replayed' in replay.output()


def test_the_recorder_records_the_settings_rule_as_the_loader_applies_it(tmp_path, domain_id):
    """A scenario with controller.auto_settings: the recorder's scenario record loads back to
    the scenario the file gives offline (the rule's keys derived, not the declared defaults)."""
    text = CONFIG.read_text(encoding='utf-8').replace(
        'control_weight: 400.0', 'auto_settings: true'
    )
    path = tmp_path / 'auto.yaml'
    path.write_text(text.replace('      alpha: 0.1\n', ''), encoding='utf-8')
    offline = load_scenario(path)
    assert offline.controller.derived  # the rule is in use
    bag = tmp_path / 'bag'
    recorder = Child(
        'rcac_friction_ros.nodes.recorder_node',
        ['--params-file', str(path), '-p', f'output:={bag}'],
        _ros_env(domain_id, tmp_path),
    )
    try:
        recorder.wait_for_line('ready after', 120.0)
        recorder.process.send_signal(signal.SIGINT)
        assert recorder.wait(30.0) == 0, recorder.output()
    finally:
        recorder.stop()
    (mcap_path,) = bag.glob('*.mcap')
    with open(mcap_path, 'rb') as stream:
        records = {r.name: r.metadata for r in make_reader(stream).iter_metadata()}
    assert scenario_from_record(records['scenario'], 'test') == offline


def test_scenario_round_trips_through_the_metadata_record():
    from rcac_friction_ros.recording.metadata import scenario_record

    for name in ('example_5_1', 'example_6_2', 'example_5_4_lugre'):
        scenario = load_scenario(resolve_scenario(name))
        assert scenario_from_record(scenario_record(scenario), name) == scenario
    assert isinstance(scenario, Scenario)
