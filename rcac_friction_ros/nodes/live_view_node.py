"""``live_view``: serve the running loop to Foxglove over the Foxglove WebSocket protocol.

Optional (``foxglove-sdk``, imported here only and only in :func:`main`): the loop never needs
it, and nothing changes when it is not running. It advertises one channel per topic of
``topics`` (default: the recorded set of interface/topics.py) with the schema the recorder
writes (``ros2msg``, :func:`~rcac_friction_ros.interface.topics.message_definition`) and
forwards the messages' CDR bytes unchanged (message encoding ``cdr``); Foxglove decodes them.

Cost: a topic is subscribed to (raw, best effort, keep-last 1) only while a client subscribes
to its channel, and for ``LINGER_S`` after the last one left, so with no client watching there
is no ROS subscription at all and the loop's publishers deliver nothing more. While a channel
is watched, the newest message of its topic is taken every 1 / ``max_rate_hz`` s of wall time
(inboxes.RawInbox, no wake-up per message): a topic is decimated to at most ``max_rate_hz``
messages a second (the older ones are overwritten in the reader's history and never reach
Python); a slower one passes whole, but for two messages within one period (the newer).
``/rcac/events`` (rare fault events, each one matters) is subscribed reliable, keep-last 100,
and every event is forwarded.

Log time of a forwarded message (what Foxglove plots against): its header stamp k h for the
stamped types (and /clock), sim time from 0 at the run's start in both modes, as the recording
is analysed; a message without a stamp (adaptation, timing, events) takes the newest stamp
forwarded before it.

The node must not stand in for a subscriber the loop waits for at discovery (the plant,
controller and command count subscribers, ``expected_*_subscribers``, any subscriber): start
it once the run is under way, as ``run_experiment.sh --live-view`` does.

Exit status (interface/exit_codes.py): 0 on SIGINT / SIGTERM / SIGHUP (the server is stopped,
the clients see the connection close); 1 with one fatal line when foxglove-sdk is missing, a
parameter is invalid or the port cannot be bound (in use).
"""

from __future__ import annotations

import functools
import logging
import time
from dataclasses import dataclass, field

import rclpy.logging
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..interface import exit_codes
from ..interface.cdr import STAMP_FIRST_TYPES, leading_time_ns
from ..interface.topics import (
    CHANGES,
    DIAGNOSTICS,
    EVENTS,
    TopicSpec,
    message_definition,
)
from . import (
    declarations,
    inboxes,
    node_main,
    parameter_spec,
    parameters,
    ros_topics,
    sim_clock,
    spinning,
)

NODE = declarations.LIVE_VIEW
NODE_NAME = NODE.name
FOXGLOVE_MISSING = 'live_view needs foxglove-sdk: pip install foxglove-sdk'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
# fault events and changes (rare) and node health (one per node and second): every one
# forwarded
UNDECIMATED = frozenset((EVENTS, CHANGES, DIAGNOSTICS))
LINGER_S = 2.0  # keep a topic's subscription this long after its last client left (no churn)
IDLE_POLL_S = spinning.MAX_SPIN_WAIT_S  # no channel watched: look for a client this often
STAMPED_TYPES = STAMP_FIRST_TYPES | {'rosgraph_msgs/msg/Clock'}

# The newest message wins: the reader keeps one, a late take loses nothing the view needs.
DECIMATED_QOS = QoSProfile(
    reliability=ReliabilityPolicy.BEST_EFFORT,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    durability=DurabilityPolicy.VOLATILE,
)
EVENTS_QOS = ros_topics.EVENT_QOS  # reliable, keep-last 100: as the nodes publish them


def import_foxglove():
    """The ``foxglove`` module (foxglove-sdk), imported on demand: nothing else in the package
    imports it, so the package works without it. Raises ImportError when it is missing."""
    import foxglove  # lazy on purpose: an optional dependency

    return foxglove


@dataclass
class _Tap:
    """One topic: its Foxglove channel, its subscription while watched, what was forwarded."""

    spec: TopicSpec
    channel: object  # foxglove.Channel
    qos: QoSProfile
    inbox: inboxes.RawInbox | None = None
    unwatched_since_s: float | None = None
    forwarded: int = 0
    stamped: bool = field(init=False)

    def __post_init__(self) -> None:
        self.stamped = self.spec.msgtype in STAMPED_TYPES


class _RosLogHandler(logging.Handler):
    """The SDK's log records (clients registered, gone, slow) into the node's ROS log; its
    errors as warnings: they concern one client (a browser tab closed without a goodbye is
    'Error receiving from client'), and the node serves on."""

    def __init__(self, logger):
        super().__init__(logging.INFO)
        self._logger = logger

    def emit(self, record: logging.LogRecord) -> None:
        text = f'foxglove: {record.getMessage()}'
        # rclpy refuses one call site logging at several severities: one call per level
        if record.levelno >= logging.WARNING:
            self._logger.warning(text)
        else:
            self._logger.info(text)


class LiveViewNode(inboxes.InboxOwner, Node):
    """The Foxglove WebSocket server of a run; :meth:`run` serves until a stop is requested.

    Parameters
    ----------
    foxglove : the ``foxglove`` module (:func:`import_foxglove`), or a stand-in with its
        ``Context``, ``Channel``, ``Schema`` and ``start_server``.
    """

    def __init__(self, foxglove, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        params = parameters.declare_node_parameters(self, NODE.parameters)
        self._host = params['host']
        self._period_s = 1.0 / params['max_rate_hz']
        specs = parameters.declare_topics(self, NODE.parameter(declarations.TOPICS_PARAMETER))
        # the node keeps no clock: no /clock subscription of rclpy's own (sim_clock.own_sim_clock)
        sim_clock.own_sim_clock(self)
        self._foxglove_context = foxglove.Context()
        self._taps = tuple(
            _Tap(
                spec,
                foxglove.Channel(
                    spec.name,
                    message_encoding=MESSAGE_ENCODING,
                    schema=foxglove.Schema(
                        name=spec.msgtype,
                        encoding=SCHEMA_ENCODING,
                        data=message_definition(spec.msgtype).encode(),
                    ),
                    context=self._foxglove_context,
                ),
                EVENTS_QOS if spec.name in UNDECIMATED else DECIMATED_QOS,
            )
            for spec in specs
        )
        self._latest_stamp_ns = 0
        self._next_poll_s = time.monotonic()
        self._watched: tuple[str, ...] = ()
        self._log_bridge = _RosLogHandler(self.get_logger())
        sdk_logger = logging.getLogger('foxglove')
        sdk_logger.addHandler(self._log_bridge)
        sdk_logger.setLevel(logging.INFO)
        sdk_logger.propagate = False
        self._server = None
        try:  # last: nothing after it can fail and leave the port bound
            self._server = foxglove.start_server(
                name=f'rcac_friction_ros {NODE_NAME}',
                host=self._host,
                port=params['port'],
                context=self._foxglove_context,
            )
        except RuntimeError as error:  # FoxgloveError: Failed to bind port: ...
            reason = str(error).removeprefix('FoxgloveError: ')
            raise parameter_spec.NodeParameterError(
                f'{NODE_NAME}: cannot serve on {self._host}:{params["port"]} ({reason}): '
                'allowed a free port (port:=0 picks one)',
                'port',
            ) from error
        url = f'ws://{self._host}:{self._server.port}'
        app_url = self._server.app_url()
        self.get_logger().info(
            f'serving {len(self._taps)} topics at {url}, at most {params["max_rate_hz"]:g} '
            f'messages/s per topic; in Foxglove: Open connection > Foxglove WebSocket > {url}'
            + (f' (or open {app_url})' if app_url else '')
        )

    # ---------------------------------------------------------------------------- serving

    def run(self) -> int:
        """Serve until SIGINT / SIGTERM / SIGHUP or a vanished supervisor; exit code 0."""
        spinning.spin_polled(self, self.step)
        return exit_codes.OK

    def step(self) -> float:
        """Subscribe to what the clients watch, forward the newest messages; the time (s)
        until the next poll."""
        now = time.monotonic()
        if now < self._next_poll_s:
            return self._next_poll_s - now
        watched = self._follow_clients(now)
        if not watched:
            self._next_poll_s = now + IDLE_POLL_S
            return IDLE_POLL_S
        for tap in self._taps:
            if tap.inbox is not None:
                self._forward(tap)
        # absolute deadlines, no drift; after a stall the next poll is one period away
        self._next_poll_s += self._period_s
        if self._next_poll_s <= now:
            self._next_poll_s = now + self._period_s
        return max(0.0, self._next_poll_s - time.monotonic())

    def _follow_clients(self, now_s: float) -> bool:
        """A subscription for each channel a client subscribes to; dropped LINGER_S after the
        last one left. Whether any topic is subscribed."""
        for tap in self._taps:
            if tap.channel.has_sinks():
                tap.unwatched_since_s = None
                if tap.inbox is None:
                    tap.inbox = self.inbox(
                        ros_topics.message_class(tap.spec.msgtype),
                        tap.spec.name,
                        tap.qos,
                    )
            elif tap.inbox is not None:
                if tap.unwatched_since_s is None:
                    tap.unwatched_since_s = now_s
                elif now_s - tap.unwatched_since_s >= LINGER_S:
                    tap.inbox.close()
                    tap.inbox = None
                    tap.unwatched_since_s = None
        watched = tuple(tap.spec.name for tap in self._taps if tap.inbox is not None)
        if watched != self._watched:
            self._watched = watched
            self.get_logger().info(
                f'subscribed to {len(watched)} of {len(self._taps)} topics (what the clients '
                'watch)' + (': ' + ', '.join(watched) if watched else '')
            )
        return bool(watched)

    def _forward(self, tap: _Tap) -> None:
        """The newest message of a decimated topic, or every queued one of /rcac/events."""
        take = tap.inbox.take
        if tap.spec.name in UNDECIMATED:
            messages = iter(take, None)
        else:  # keep-last 1: one message, two if one arrived during the take
            newest = None
            while (data := take()) is not None:
                newest = data
            messages = () if newest is None else (newest,)
        for data in messages:
            if tap.stamped:
                stamp_ns = leading_time_ns(data)
                if stamp_ns is not None:
                    self._latest_stamp_ns = stamp_ns
            tap.channel.log(data, log_time=self._latest_stamp_ns)
            tap.forwarded += 1

    # ----------------------------------------------------------------------------- finish

    def close(self) -> None:
        """Stop the server (the clients see the connection close), close the channels, drop
        the subscriptions; idempotent."""
        if self._server is None:
            return
        self._server.stop()
        self._server = None
        for tap in self._taps:
            tap.channel.close()
            tap.inbox = None  # the subscriptions go with the inbox node (destroy_node)
        counts = ', '.join(f'{tap.spec.name} {tap.forwarded}' for tap in self._taps)
        self.get_logger().info(f'server stopped; messages forwarded: {counts}')
        logging.getLogger('foxglove').removeHandler(self._log_bridge)

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args=None) -> int:
    """Console script ``live_view``: serve until SIGINT / SIGTERM / SIGHUP; the exit code
    (interface/exit_codes.py)."""
    try:
        foxglove = import_foxglove()
    except ImportError:
        rclpy.logging.get_logger(NODE_NAME).fatal(FOXGLOVE_MISSING)
        return exit_codes.FAILURE
    return node_main.run_node(NODE_NAME, functools.partial(LiveViewNode, foxglove), args)


if __name__ == '__main__':
    raise SystemExit(main())
