"""live_view (nodes/live_view_node.py): the run's topics served to Foxglove over WebSocket.

The node runs as a subprocess on an isolated domain (the ``ros`` fixture of conftest.py); the
test publishes messages of the run's types on its topics and is the Foxglove client, with the
``websockets`` package: the Foxglove WebSocket protocol (subprotocol ``foxglove.sdk.v1``, the
one foxglove-sdk 0.30.3 accepts; it refuses ``foxglove.websocket.v1`` alone with HTTP 400),
serverInfo and advertise (JSON), subscribe, binary messageData frames (opcode 1, subscription
id u32, log time u64 ns, little-endian, then the message bytes) decoded back with
rclpy.serialization.
"""

from __future__ import annotations

import ast
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import deserialize_message
from ros_harness import RUN_TIMEOUT_S, START_TIMEOUT_S, Experiment, assert_nothing_left
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from rcac_friction_ros.interface import topics
from rcac_friction_ros.interface.events import Event
from rcac_friction_ros.nodes import (
    declarations,
    live_view_node,
    ros_topics,
    sim_clock,
    spinning,
)

REPO = Path(__file__).resolve().parents[1]
SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 1  # binary opcode of a server's messageData frame
FRAME_HEADER = struct.Struct('<BIQ')  # opcode, subscription id, log time (ns)
RATE_HZ = 20.0  # the node's max_rate_hz here: well below the 1 kHz published
CLIENT_TIMEOUT_S = 20.0  # a client's wait for one expected frame or op (2 busy cores)
MATCH_TIMEOUT_S = 20.0  # a subscription follows a client's subscribe within 0.25 s + discovery
STOP_TIMEOUT_S = 10.0  # SIGINT to exit: the spin loop sees a stop within 0.25 s
DELIVERY_SLACK_S = 0.25  # the last messages may reach the node this much later (busy cores)
URL_PREFIX = 'ws://127.0.0.1:'


# ------------------------------------------------------------------------------- helpers


def _params_file(tmp_path: Path, **parameters) -> Path:
    path = tmp_path / 'live_view.yaml'
    body = ''.join(f'    {key}: {value}\n' for key, value in parameters.items())
    path.write_text(f'{live_view_node.NODE_NAME}:\n  ros__parameters:\n{body}')
    return path


def _url_in(text: str) -> str | None:
    """The ws:// URL the node logs once its server listens (port:=0: the one it chose)."""
    for line in text.splitlines():
        if 'serving ' in line and URL_PREFIX in line:
            return line[line.index(URL_PREFIX) :].split()[0].rstrip(',')
    return None


def _wait_for_url(output, running, timeout_s: float = START_TIMEOUT_S) -> str:
    """Poll ``output()`` for the URL while ``running()``, at most ``timeout_s``."""
    deadline = spinning.Deadline(timeout_s)
    while (url := _url_in(output())) is None:
        assert running(), output()
        assert not deadline.expired(), f'no URL within {timeout_s} s:\n{output()}'
        time.sleep(0.05)  # polling a condition with a deadline
    return url


class FoxgloveClient:
    """A Foxglove WebSocket client: JSON ops by name, messageData frames by subscription."""

    def __init__(self, url: str):
        self._connection = connect(  # an unbounded queue: no backpressure on the server
            url, subprotocols=[SUBPROTOCOL], open_timeout=CLIENT_TIMEOUT_S, max_queue=None
        )
        self.ops: list[dict] = []
        self.frames: dict[int, list[tuple[int, bytes]]] = {}  # id -> [(log time ns, bytes)]
        self._next_id = 0

    def __enter__(self) -> FoxgloveClient:
        self.socket = self._connection.__enter__()
        assert self.socket.subprotocol == SUBPROTOCOL
        return self

    def __exit__(self, *exc_info) -> None:
        self._connection.__exit__(*exc_info)

    def _receive(self, timeout_s: float) -> bool:
        """One frame (JSON op or binary messageData) if one comes within ``timeout_s``."""
        try:
            frame = self.socket.recv(timeout=timeout_s)
        except TimeoutError:
            return False
        if isinstance(frame, str):
            self.ops.append(json.loads(frame))
        else:
            opcode, subscription, log_time_ns = FRAME_HEADER.unpack_from(frame)
            assert opcode == MESSAGE_DATA
            self.frames.setdefault(subscription, []).append(
                (log_time_ns, frame[FRAME_HEADER.size :])
            )
        return True

    def op(self, name: str) -> dict:
        """The first op ``name`` received (waiting up to CLIENT_TIMEOUT_S)."""
        deadline = spinning.Deadline(CLIENT_TIMEOUT_S)
        while not any(op['op'] == name for op in self.ops):
            assert not deadline.expired(), f'no {name} within {CLIENT_TIMEOUT_S} s: {self.ops}'
            self._receive(deadline.remaining_s())
        return next(op for op in self.ops if op['op'] == name)

    def subscribe(self, channel: dict) -> int:
        self._next_id += 1
        subscription = {'id': self._next_id, 'channelId': channel['id']}
        self.socket.send(json.dumps({'op': 'subscribe', 'subscriptions': [subscription]}))
        return self._next_id

    def drain(self, quiet_s: float) -> None:
        """Take frames until none comes for ``quiet_s``."""
        while self._receive(quiet_s):
            pass

    def channels_by_topic(self) -> dict[str, dict]:
        """The advertised channels, once every default topic is (waiting up to
        CLIENT_TIMEOUT_S)."""
        deadline = spinning.Deadline(CLIENT_TIMEOUT_S)
        while True:
            channels = {
                channel['topic']: channel
                for op in self.ops
                if op['op'] == 'advertise'
                for channel in op['channels']
            }
            if set(topics.DEFAULT_TOPIC_NAMES) <= set(channels):
                return channels
            assert not deadline.expired(), f'advertised only {sorted(channels)}'
            self._receive(deadline.remaining_s())


def _stamped(message, k: int):
    """``message`` with header stamp k ms."""
    message.header.stamp = sim_clock.stamp_at(k, 1_000_000)
    return message


def _messages() -> dict[str, object]:
    """One message of each type of the run, with values to find again."""
    measurement = _stamped(JointState(name=['mass_1'], position=[0.125]), 7)
    truth = _stamped(
        JointState(name=['mass_1'], position=[0.125], velocity=[-2.5], effort=[3.75]), 7
    )
    reference = _stamped(PointStamped(), 7)
    reference.point.x = 5.0
    force = _stamped(WrenchStamped(), 7)
    force.wrench.force.x = -42.5
    adaptation = Float64MultiArray(data=[7.0, 12.5, 0.25, -0.5, 1.0])
    return {
        topics.MEASUREMENT: measurement,
        topics.GROUND_TRUTH: truth,
        topics.REFERENCE: reference,
        topics.FORCE: force,
        topics.ADAPTATION: adaptation,
    }


def _publishers(graph, names) -> dict:
    qos = {topics.EVENTS: ros_topics.EVENT_QOS}
    return {
        name: graph.node.create_publisher(
            ros_topics.run_topic_class(name), name, qos.get(name, ros_topics.DATA_QOS)
        )
        for name in names
    }


def _fatal_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if '[FATAL]' in line]


# --------------------------------------------------------------------------------- tests


def test_live_view_serves_the_run_topics_to_a_foxglove_client(ros, tmp_path):
    launcher, graph = ros
    process = launcher.start('live_view_node', _params_file(tmp_path, port=0, max_rate_hz=RATE_HZ))
    url = _wait_for_url(lambda: launcher.output(process), lambda: process.poll() is None)
    with FoxgloveClient(url) as client:
        info = client.op('serverInfo')
        assert info['name'] == 'rcac_friction_ros live_view'

        # every topic of the recorded set advertised, with the recorder's ros2msg schema
        channels = client.channels_by_topic()
        for spec in topics.DEFAULT_TOPICS:
            channel = channels[spec.name]
            assert channel['encoding'] == 'cdr'
            assert channel['schemaEncoding'] == 'ros2msg'
            assert channel['schemaName'] == spec.msgtype
            assert channel['schema'] == topics.message_definition(spec.msgtype)

        # no client subscribed yet: the node has no subscription (once the graph shows its node)
        graph.spin_until(
            lambda: live_view_node.NODE_NAME in graph.node.get_node_names(),
            MATCH_TIMEOUT_S,
            'the live_view node in the graph',
        )
        assert all(graph.node.count_subscribers(name) == 0 for name in topics.DEFAULT_TOPIC_NAMES)

        # subscribed: the node subscribes to those topics, and forwards the bytes unchanged
        messages = _messages()
        watched = [*messages, topics.EVENTS]
        publishers = _publishers(graph, watched)
        subscription_of = {name: client.subscribe(channels[name]) for name in watched}
        graph.spin_until(
            lambda: all(
                publisher.get_subscription_count() >= 1 for publisher in publishers.values()
            ),
            MATCH_TIMEOUT_S,
            lambda: (
                'the live_view subscriptions: '
                + ', '.join(f'{n} {p.get_subscription_count()}' for n, p in publishers.items())
            ),
        )
        for name, message in messages.items():  # best effort: publish again until it is there
            deadline = spinning.Deadline(CLIENT_TIMEOUT_S)
            while not client.frames.get(subscription_of[name]):
                assert not deadline.expired(), f'{name}: nothing forwarded in {CLIENT_TIMEOUT_S} s'
                publishers[name].publish(message)
                client.drain(0.1)
            log_time_ns, payload = client.frames[subscription_of[name]][-1]
            assert deserialize_message(payload, type(message)) == message
            # stamped: the header stamp; the adaptation: the newest stamp forwarded before it
            assert log_time_ns == 7_000_000

        # decimated: about 1.5 s of 1 kHz measurements reach the client at most RATE_HZ a second
        measurement_id = subscription_of[topics.MEASUREMENT]
        client.frames[measurement_id] = []
        publisher = publishers[topics.MEASUREMENT]
        started_s = time.monotonic()
        for k in range(1000, 2500):  # in bursts of 10 every 10 ms
            publisher.publish(_stamped(JointState(name=['mass_1'], position=[k * 1e-3]), k))
            if k % 10 == 9:
                graph.executor.spin_once(timeout_sec=0.01)
        publish_s = time.monotonic() - started_s
        client.drain(0.5)
        # (a repeat of the first measurement may come late: only the 1 kHz stream counts)
        forwarded = [frame for frame in client.frames[measurement_id] if frame[0] >= 10**9]
        stamps_ms = [log_time_ns // 1_000_000 for log_time_ns, _ in forwarded]
        print(
            f'{len(forwarded)} of 1500 measurements forwarded in {publish_s:.2f} s at {RATE_HZ} Hz'
        )
        # polls on a 1/RATE_HZ grid, each at most one period late: at most RATE_HZ * T + 2 find
        # something new in a window T, here the publishing and DELIVERY_SLACK_S after it
        bound = RATE_HZ * (publish_s + DELIVERY_SLACK_S) + 2
        assert 1 <= len(forwarded) <= bound, stamps_ms
        assert stamps_ms == sorted(set(stamps_ms)) and 1000 <= stamps_ms[0]
        for log_time_ns, payload in forwarded:  # each one a message published, unchanged
            k = log_time_ns // 1_000_000
            assert deserialize_message(payload, JointState).position[0] == k * 1e-3

        # fault events are never decimated: a burst of five arrives whole, in order
        events_id = subscription_of[topics.EVENTS]
        sent = [
            Event('plant_simulator', 'malformed', k, k + 1, 'burst').to_json() for k in range(5)
        ]
        for text in sent:
            publishers[topics.EVENTS].publish(String(data=text))
        deadline = spinning.Deadline(CLIENT_TIMEOUT_S)
        while len(client.frames.get(events_id, [])) < len(sent):
            assert not deadline.expired(), f'events: {client.frames.get(events_id)}'
            client.drain(0.1)
        assert [deserialize_message(p, String).data for _, p in client.frames[events_id]] == sent

    # the client has left: the node stays, and drops its subscriptions (LINGER_S later)
    bound_s = live_view_node.LINGER_S + MATCH_TIMEOUT_S
    graph.spin_until(
        lambda: all(publisher.get_subscription_count() == 0 for publisher in publishers.values()),
        bound_s,
        'the live_view subscriptions to go',
    )
    assert process.poll() is None, launcher.output(process)

    # a second client is served as the first
    with FoxgloveClient(url) as second:
        force_id = second.subscribe(second.channels_by_topic()[topics.FORCE])
        deadline = spinning.Deadline(MATCH_TIMEOUT_S + CLIENT_TIMEOUT_S)
        while not second.frames.get(force_id):
            assert not deadline.expired(), 'the second client got no force'
            publishers[topics.FORCE].publish(messages[topics.FORCE])
            second.drain(0.1)
        decoded = deserialize_message(second.frames[force_id][-1][1], WrenchStamped)
        assert decoded == messages[topics.FORCE]

        # SIGINT: exit 0, no traceback; the client sees the connection close
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=STOP_TIMEOUT_S) == 0, launcher.output(process)
        output = launcher.output(process)
        assert 'Traceback' not in output, output
        assert 'server stopped; messages forwarded:' in output
        with pytest.raises(ConnectionClosed):
            deadline = spinning.Deadline(CLIENT_TIMEOUT_S)
            while not deadline.expired():
                second.socket.recv(timeout=deadline.remaining_s())


def test_run_experiment_live_view_joins_the_run_and_changes_nothing_in_it(tmp_path):
    """``--live-view=0``: the server starts once the plant reports progress, serves the run,
    and the lockstep run still equals the offline one to the last bit (the script compares)."""
    run = Experiment(tmp_path, '--duration', '40', '--live-view=0')
    log = run.out / 'logs' / 'live_view.out'
    url = _wait_for_url(
        lambda: log.read_text(errors='replace') if log.exists() else '',
        lambda: run.process.poll() is None,
        RUN_TIMEOUT_S,
    )
    with FoxgloveClient(url) as client:
        measurement_id = client.subscribe(client.channels_by_topic()[topics.MEASUREMENT])
        deadline = spinning.Deadline(MATCH_TIMEOUT_S + CLIENT_TIMEOUT_S)
        while not client.frames.get(measurement_id):
            assert run.process.poll() is None, f'the run ended first:\n{run.output()}'
            assert not deadline.expired(), f'no measurement forwarded:\n{run.output()}'
            client.drain(0.1)
    log_time_ns, payload = client.frames[measurement_id][0]
    measurement = deserialize_message(payload, JointState)
    stamp_ns = measurement.header.stamp.sec * 10**9 + measurement.header.stamp.nanosec
    assert log_time_ns == stamp_ns and stamp_ns % 1_000_000 == 0  # on the h = 1 ms grid
    assert run.wait() == 0, run.output()
    assert url in run.log.read_text(errors='replace')  # its lines reach the terminal too
    assert 'server stopped' in log.read_text(errors='replace')
    assert_nothing_left(run)


def test_a_busy_port_gives_one_fatal_line_and_exit_1(ros, tmp_path):
    launcher, _ = ros
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        process = launcher.start('live_view_node', _params_file(tmp_path, port=port))
        assert process.wait(timeout=START_TIMEOUT_S) == 1
    output = launcher.output(process)
    fatal = _fatal_lines(output)
    assert len(fatal) == 1, output
    assert f'127.0.0.1:{port}' in fatal[0] and 'Address already in use' in fatal[0]
    assert 'port:=0' in fatal[0]
    assert 'Traceback' not in output, output


def test_without_foxglove_sdk_the_node_says_so_in_one_line_and_exits_1(ros, tmp_path):
    launcher, _ = ros
    hidden = tmp_path / 'hidden'
    (hidden / 'foxglove').mkdir(parents=True)  # found before site-packages: the import fails
    (hidden / 'foxglove' / '__init__.py').write_text(
        "raise ModuleNotFoundError(\"No module named 'foxglove'\", name='foxglove')\n"
    )
    path = os.pathsep.join(p for p in (str(hidden), os.environ.get('PYTHONPATH', '')) if p)
    process = launcher.start('live_view_node', _params_file(tmp_path), env={'PYTHONPATH': path})
    assert process.wait(timeout=START_TIMEOUT_S) == 1
    output = launcher.output(process)
    lines = [line for line in output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].endswith(live_view_node.FOXGLOVE_MISSING), output


def test_nothing_else_imports_foxglove_and_the_node_only_in_a_function():
    """foxglove-sdk is optional: only nodes/live_view_node.py imports it, inside a function,
    so importing the node module loads nothing of it."""
    importers = {}
    for path in sorted((REPO / 'rcac_friction_ros').rglob('*.py')):
        tree = ast.parse(path.read_text(encoding='utf-8'))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or '']
            if any(name.partition('.')[0] == 'foxglove' for name in names):
                lazy = node not in tree.body  # not a statement of the module itself
                importers.setdefault(path.relative_to(REPO).as_posix(), []).append(lazy)
    assert importers == {'rcac_friction_ros/nodes/live_view_node.py': [True]}
    loaded = subprocess.run(
        [
            sys.executable,
            '-c',
            "import sys, rcac_friction_ros.nodes.live_view_node; print('foxglove' in sys.modules)",
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert loaded.stdout.strip().splitlines()[-1] == 'False', loaded.stderr
    assert live_view_node.NODE_NAME in [node.name for node in declarations.NODES]
