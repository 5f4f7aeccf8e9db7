"""What the ROS 2 nodes share: topics, QoS, stamps, parameters, the spin loop, main().

The nodes are wiring only (docs/ros_interface.md): they declare their parameters here, build
the scenario with :func:`~rcac_friction_ros.scenarios.scenario_from_parameters`, own one core
object and convert messages. Stamps are exact integer nanoseconds ``k * round(h * 1e9)``
(:mod:`rcac_friction_ros.core.loop`), so offline and recorded times agree.
"""

from __future__ import annotations

import difflib
import gc
import importlib
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import rclpy
import rclpy.logging
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock_type import ClockType
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    InvalidTopicNameException,
    ParameterUninitializedException,
)
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time as RosTime
from rclpy.time_source import TimeSource
from rclpy.validate_full_topic_name import validate_full_topic_name
from rclpy.validate_topic_name import validate_topic_name
from std_msgs.msg import String

from ..core import loop
from ..core.config import Scenario
from ..core.spec import ConfigError, field_specs
from ..interface import events as run_events
from ..interface import exit_codes
from ..interface import topics as run_topics
from ..interface.layouts import FRAME_ID_ALLOWED, WORLD_FRAME, frame_id_problem
from ..interface.protocol import Notice
from ..interface.topics import CLOCK_QOS_DEPTH, DATA_QOS_DEPTH
from ..scenarios import (
    ScenarioError,
    allowed_values_text,
    parameter_schema,
    scenario_from_parameters,
)
from ..scenarios.schema import section_variants, top_sections
from . import realtime, startup

# ---------------------------------------------------------------------------- topics, QoS

CLOCK_TOPIC = run_topics.CLOCK  # fixed: use_sim_time listens here
MEASUREMENT_TOPIC = run_topics.MEASUREMENT
GROUND_TRUTH_TOPIC = run_topics.GROUND_TRUTH
TIMING_TOPIC = run_topics.TIMING
REFERENCE_TOPIC = run_topics.REFERENCE
FORCE_TOPIC = run_topics.FORCE
ADAPTATION_TOPIC = run_topics.ADAPTATION
EVENTS_TOPIC = run_topics.EVENTS


def message_class(msgtype: str):
    """The Python class of ``pkg/msg/Type``."""
    package, _, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def run_topic_class(topic: str):
    """The message class of a default topic of the run (docs/ros_interface.md)."""
    return message_class(run_topics.parse_topic_entry(topic).msgtype)


LOCKSTEP = 'lockstep'
REALTIME = 'realtime'
MODES = (LOCKSTEP, REALTIME)

# Data topics: the recorder must lose nothing at 1 kHz.
DATA_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=DATA_QOS_DEPTH,
    durability=DurabilityPolicy.VOLATILE,
)
CLOCK_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=CLOCK_QOS_DEPTH,
    durability=DurabilityPolicy.VOLATILE,
)

EXIT_OK = exit_codes.OK
EXIT_FAILURE = exit_codes.FAILURE

# ---------------------------------------------------------------------------------- stamps


sample_period_ns = loop.sample_period_ns


def stamp_at(k: int, period_ns: int) -> Time:
    """builtin_interfaces/Time of sample k: exactly k * period_ns nanoseconds."""
    sec, nanosec = loop.split_ns(loop.stamp_ns(k, period_ns))
    return Time(sec=sec, nanosec=nanosec)


def sample_of(stamp: Time, period_ns: int) -> int:
    """The sample index k a stamp k * period_ns stands for (nearest sample)."""
    return loop.sample_of_ns(stamp.sec * loop.NS_PER_S + stamp.nanosec, period_ns)


def own_sim_clock(node: Node) -> Callable[[int, int], None] | None:
    """Under ``use_sim_time``, drop rclpy's /clock subscription; return the clock's setter.

    rclpy's TimeSource gives every node with ``use_sim_time`` a /clock subscription of its own.
    In lockstep that is one more delivery per sample per node, about 100 us of CPU each on a
    2-core VM (test: bench/bench_ros.py), more than the node's own work. A node that knows the
    sim time anyway (the plant publishes it, the command reads /clock itself, the controller
    receives it as the measurement stamp k h) detaches that subscription and calls the returned
    ``set_sim_time(sec, nanosec)`` instead, so ``get_clock()`` still follows sim time.

    Returns None, and changes nothing, when ``use_sim_time`` is off. Public rclpy API only
    (:func:`drop_time_source_clock`); when rclpy's subscription is not found (rclpy changed),
    a warning says so and the node keeps it (test/test_rclpy_internals.py fails then).
    """
    if not node.get_parameter('use_sim_time').value:
        return None
    if not drop_time_source_clock(node):
        node.get_logger().warning(
            "use_sim_time: rclpy's own /clock subscription not found (rclpy changed?): kept, "
            'one more /clock delivery per sample'
        )
    clock = node.get_clock()  # it stays on ROS (sim) time, now set by set_sim_time

    def set_sim_time(sec: int, nanosec: int) -> None:
        clock.set_ros_time_override(
            RosTime(seconds=sec, nanoseconds=nanosec, clock_type=ClockType.ROS_TIME)
        )

    return set_sim_time


def drop_time_source_clock(node: Node) -> int:
    """Destroy the /clock subscriptions rclpy's TimeSource made for ``node``; how many.

    Found by their callback, a method of a :class:`rclpy.time_source.TimeSource`, among the
    node's public ``subscriptions`` (``Subscription.callback``), and destroyed with
    ``destroy_subscription``: public API only. The TimeSource itself stays attached to the
    node's clock; setting ``use_sim_time`` again at runtime would subscribe anew (the nodes'
    parameters are set at start). test/test_rclpy_internals.py fails when rclpy changes this.
    """
    ours = [
        subscription
        for subscription in node.subscriptions
        if isinstance(getattr(subscription.callback, '__self__', None), TimeSource)
    ]
    for subscription in ours:
        node.destroy_subscription(subscription)
    return len(ours)


# ------------------------------------------------------------------------------ parameters


class NodeParameterError(ValueError):
    """A node parameter outside its allowed values; ``key`` names it."""

    def __init__(self, message: str, key: str):
        super().__init__(message)
        self.key = key


_TYPE_OF = {
    'double': Parameter.Type.DOUBLE,
    'integer': Parameter.Type.INTEGER,
    'bool': Parameter.Type.BOOL,
    'string': Parameter.Type.STRING,
    'double_array': Parameter.Type.DOUBLE_ARRAY,
}


def _parameter_overrides(node: Node) -> Mapping[str, Parameter]:
    """The values given on the command line and in parameter files (``--ros-args``).

    They are needed to name the offending value when a declaration fails, and to find misspelt
    scenario keys. The one use of a private rclpy attribute in the package,
    ``Node._parameter_overrides``: rclpy has no public accessor. (The public route,
    ``automatically_declare_parameters_from_overrides`` then ``get_parameters_by_prefix``, fails
    in the constructor on an empty list such as ``topics:=[]``, and cannot tell a given
    ``use_sim_time`` from rclpy's own declaration.) No fallback: if rclpy renames it every node
    fails at start, and test/test_rclpy_internals.py fails first.
    """
    return node._parameter_overrides


def _descriptor(
    name: str,
    type_name: str,
    description: str,
    allowed: str,
    low: float | None = None,
    high: float | None = None,
) -> ParameterDescriptor:
    """Typed, read-only, the allowed values in words, and the range where ROS can hold it:
    IntegerRange for an integer with both bounds, FloatingPointRange for a bounded double
    (an open bound such as '> 0' is given closed: the core's check refuses the bound itself)."""
    descriptor = ParameterDescriptor(
        name=name,
        type=_TYPE_OF[type_name].value,
        description=description,
        additional_constraints=f'allowed: {allowed}',
        read_only=True,
    )
    if type_name == 'integer' and low is not None and high is not None:
        descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    elif type_name == 'double' and (low is not None or high is not None):
        low_value = -math.inf if low is None else float(low)
        high_value = math.inf if high is None else float(high)
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=low_value, to_value=high_value, step=0.0)
        ]
    return descriptor


def _declare(node: Node, name: str, default, descriptor: ParameterDescriptor, allowed: str):
    """declare_parameter, turning rclpy's type and range errors into one worded like ours."""
    try:
        return node.declare_parameter(name, default, descriptor)
    except (InvalidParameterTypeException, InvalidParameterValueException) as error:
        given = _parameter_overrides(node).get(name)
        value = given.value if given is not None else default
        if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
            value = list(value)
        hint = ''
        if descriptor.type == Parameter.Type.DOUBLE.value and isinstance(value, int):
            hint = f'; write {value}.0 (ROS 2 refuses an integer for a double parameter)'
        raise NodeParameterError(
            f'{node.get_name()}: {name} = {value!r} is invalid: allowed {allowed}{hint}', name
        ) from error


def _is_scenario_key(name: str) -> bool:
    """A dotted name in a scenario section, or in one spelt close to it (``controler.alpha``;
    ROS's own dotted parameters, ``qos_overrides.*``, are not close to any)."""
    if '.' not in name:
        return False
    sections = top_sections()
    section = name.partition('.')[0]
    return section in sections or bool(difflib.get_close_matches(section, sections, cutoff=0.8))


def _given(overrides: Mapping[str, Parameter], key: str, default=None):
    given = overrides.get(key)
    return default if given is None else given.value


def _integer_for_double(type_name: str, given: Parameter) -> bool:
    """Whether a given value is an integer (array) for a double (array) scenario key."""
    if type_name == 'double':
        return given.type_ == Parameter.Type.INTEGER
    return type_name == 'double_array' and given.type_ == Parameter.Type.INTEGER_ARRAY


def _selected_default(key: str, schema, overrides: Mapping[str, Parameter]):
    """The default ``key`` is declared with: the schema's, except in a section selected by
    ``model`` / ``type``, where it is that of the selected variant's setting (None when the
    variant does not have the key)."""
    for prefix, (selector, classes) in section_variants().items():
        if not key.startswith(prefix):
            continue
        # friction.mass_3 | model; controller | nominal_model.masses_kg
        section = prefix + key[len(prefix) :].partition('.')[0]
        leaf = key[len(section) + 1 :]
        if leaf == selector:
            continue
        selector_key = f'{section}.{selector}'
        chosen = _given(overrides, selector_key, schema[selector_key].default)
        declared = field_specs(classes[chosen]).get(leaf) if chosen in classes else None
        return None if declared is None else declared.default
    return schema[key].default


def declare_scenario_parameters(node: Node) -> dict[str, object]:
    """Declare every scenario key (typed, read-only, described); return the ones that are set.

    The friction blocks follow the length of ``plant.masses_kg``. A key with a fixed default
    is declared with it, if its section's selected model (controller type) has it; required
    and conditional keys, keys of the other models and empty lists are declared by type only
    and are left out of the result when not given, so the core applies its own defaults.

    Raises
    ------
    NodeParameterError, ScenarioError
        On a wrong type, a value outside a declared range, or an unknown scenario key.
    """
    source = node.get_name()
    overrides = _parameter_overrides(node)
    masses = _given(overrides, 'plant.masses_kg', [])
    n_masses = len(masses) if not isinstance(masses, (str, int, float, bool)) else 1
    schema = parameter_schema(max(1, n_masses))
    if any(_is_scenario_key(name) and name not in schema for name in overrides):
        given = {name: p.value for name, p in overrides.items() if _is_scenario_key(name)}
        scenario_from_parameters(given, source)  # raises, naming the key (misspelt, no mass)
    declared = []
    for key, spec in schema.items():
        allowed = allowed_values_text(spec)
        description = spec.description + (f' ({spec.unit})' if spec.unit else '')
        if spec.models:
            description += f' (used by: {", ".join(spec.models)})'
        low, high = spec.bounds
        descriptor = _descriptor(key, spec.type, description, allowed, low, high)
        default = _selected_default(key, schema, overrides) if not spec.required else None
        if isinstance(default, tuple):
            default = list(default)
        given = overrides.get(key)
        if given is not None and _integer_for_double(spec.type, given):
            # an integer where a double belongs: accepted, as offline (the loader converts)
            descriptor.dynamic_typing = True
            descriptor.type = Parameter.Type.NOT_SET.value
            default = given.value
        typed_only = default in (None, [])
        _declare(node, key, _TYPE_OF[spec.type] if typed_only else default, descriptor, allowed)
        declared.append(key)
    values = {}
    for key in declared:
        try:
            values[key] = node.get_parameter(key).value
        except ParameterUninitializedException:
            continue
    return values


def declare_scenario(
    node: Node, duration_s: float = 0.0, required: bool = True
) -> Scenario | None:
    """The node's scenario from its parameters; ``duration_s`` > 0 overrides the file's.

    The keys given to the node (files, command line; not the declared defaults) are the
    scenario's own, which the settings rule leaves alone. Without ``required``, no
    ``scenario.name`` given means no scenario: None.
    """
    values = declare_scenario_parameters(node)
    if not required and 'scenario.name' not in values:
        return None
    given = set(_parameter_overrides(node))
    scenario = scenario_from_parameters(values, node.get_name(), given)
    if duration_s > 0.0:
        try:
            scenario = scenario.with_duration(duration_s)
        except ConfigError as error:
            message = f'{node.get_name()}: {error.body()}'
            raise NodeParameterError(message, 'duration_s') from error
    return scenario


@dataclass(frozen=True)
class NodeParameter:
    """A node's own (non-scenario) parameter: default, meaning, allowed values and check."""

    name: str
    default: object  # its type is the parameter's type
    description: str
    allowed: str  # the whole phrase, type included: 'a number > 0'
    valid: Callable[[object], bool] = lambda value: True
    low: float | None = None  # the range in the descriptor (integer: both needed)
    high: float | None = None


def parameter_type_name(default) -> str:
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'integer'
    if isinstance(default, float):
        return 'double'
    if isinstance(default, str):
        return 'string'
    raise TypeError(f'no parameter type for default {default!r}')


def declare_node_parameters(node: Node, parameters: Sequence[NodeParameter]) -> dict[str, object]:
    """Declare the node's own parameters (typed, read-only); return their checked values.

    Raises
    ------
    NodeParameterError
        On a wrong type or a value its check refuses; the message names the parameter and
        what is allowed.
    """
    values = {}
    for parameter in parameters:
        type_name = parameter_type_name(parameter.default)
        allowed = parameter.allowed
        descriptor = _descriptor(
            parameter.name,
            type_name,
            parameter.description,
            allowed,
            parameter.low,
            parameter.high,
        )
        value = _declare(node, parameter.name, parameter.default, descriptor, allowed).value
        if not parameter.valid(value):
            raise NodeParameterError(
                f'{node.get_name()}: {parameter.name} = {value!r} is invalid: allowed {allowed}',
                parameter.name,
            )
        values[parameter.name] = value
    return values


def valid_topic_name(name: str) -> bool:
    """Whether ``name`` is a valid ROS 2 topic name (absolute, relative or ``~/private``)."""
    try:
        validate_topic_name(name)
    except InvalidTopicNameException:
        return False
    return True


def declare_topics(node: Node, name: str, verb: str) -> tuple[run_topics.TopicSpec, ...]:
    """The ``name`` parameter (a string list): topics to ``verb``, each NAME (a topic of
    docs/ros_interface.md) or NAME:pkg/msg/Type; default the run's recorded set.

    Raises
    ------
    NodeParameterError
        On a wrong type, an empty list, an invalid name or an unknown type, naming it.
    """
    source = node.get_name()
    descriptor = ParameterDescriptor(
        name=name,
        description=f'Topics to {verb}: NAME (a topic of docs/ros_interface.md) or '
        'NAME:pkg/msg/Type',
        additional_constraints='allowed: a non-empty list of NAME or NAME:pkg/msg/Type',
        read_only=True,
    )
    try:
        entries = node.declare_parameter(
            name, list(run_topics.DEFAULT_TOPIC_NAMES), descriptor
        ).value
    except InvalidParameterTypeException as error:
        raise NodeParameterError(
            f'{source}: {name} is invalid: allowed a list of strings', name
        ) from error
    if not entries:  # topics:=[] arrives as None (an array of no type)
        raise NodeParameterError(f'{source}: {name} is empty: allowed at least one topic', name)
    try:
        specs = run_topics.parse_topic_entries(entries)
        for spec in specs:
            validate_full_topic_name(spec.name)
    except InvalidTopicNameException as error:
        reason = str(error).splitlines()[0].removeprefix('Invalid topic name: ')
        raise NodeParameterError(
            f'{source}: {name}: {spec.name!r} is invalid ({reason}): allowed /name or '
            '/name:pkg/msg/Type',
            name,
        ) from error
    except ValueError as error:
        raise NodeParameterError(f'{source}: {name}: {error}', name) from error
    return specs


def topic_parameter(name: str, default: str, what: str) -> NodeParameter:
    """A topic-name parameter (absolute or relative ROS name)."""
    return NodeParameter(
        name,
        default,
        f'Topic of {what}',
        'a ROS 2 topic name (letters, digits, _ and /, not empty, no token starting with a digit)',
        valid_topic_name,
    )


def frame_id_parameter(name: str, what: str, default: str = WORLD_FRAME) -> NodeParameter:
    """A ``header.frame_id`` parameter (interface/layouts.py: REP 105 name, checked)."""
    return NodeParameter(
        name,
        default,
        f'header.frame_id of {what}',
        FRAME_ID_ALLOWED,
        lambda value: frame_id_problem(value) is None,
    )


def mode_parameter() -> NodeParameter:
    return NodeParameter(
        'mode',
        LOCKSTEP,
        'lockstep: the plant is the clock (/clock, deterministic); realtime: wall clock at 1/h',
        'one of ' + ', '.join(MODES),
        lambda value: value in MODES,
    )


def duration_parameter() -> NodeParameter:
    return NodeParameter(
        'duration_s',
        0.0,
        'Length of the run (s); 0: scenario.duration_s',
        'a number >= 0 (finite; 0: scenario.duration_s)',
        lambda value: math.isfinite(value) and value >= 0.0,
    )


def count_parameter(name: str, default: int, description: str) -> NodeParameter:
    return NodeParameter(
        name, default, description, 'integer 0..100', lambda v: 0 <= v <= 100, low=0, high=100
    )


def positive_parameter(name: str, default: float, description: str) -> NodeParameter:
    return NodeParameter(
        name, default, description, 'a number > 0 (finite)', lambda v: math.isfinite(v) and v > 0.0
    )


# ---------------------------------------------------------------------------- fault events

EVENT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    durability=DurabilityPolicy.VOLATILE,
)
EVENT_INTERVAL_S = 1.0  # a dropped-message event of one reason at most this often


class FaultReporter:
    """Logs and publishes a node's fault events (interface/events.py) on ``/rcac/events``.

    Dropped inputs are rate-limited to one log line and one event per reason per
    EVENT_INTERVAL_S (each carries the exact count so far); state changes (a peer silent or
    back, a fault that ends the run) always go out.
    """

    def __init__(self, node: Node, topic: str = EVENTS_TOPIC):
        self._node = node
        self._publisher = node.create_publisher(String, topic, EVENT_QOS)
        self.counts: dict[str, int] = {}
        self._next_s: dict[str, float] = {}

    def report(self, fault: str, sample: int, detail: str, level: str = 'warning') -> None:
        """Always log and publish (a state change)."""
        self._emit(fault, sample, detail, level, self._count(fault))

    def dropped(self, reason: str, what: str, sample: int, detail: str = '') -> None:
        """A dropped input: counted; logged and published at most once per interval."""
        count = self._count(reason)
        now = time.monotonic()
        if now < self._next_s.get(reason, -math.inf):
            return
        self._next_s[reason] = now + EVENT_INTERVAL_S
        text = f'dropped {what} ({reason})' + (f': {detail}' if detail else '')
        self._emit(reason, sample, text, 'warning', count)

    def notices(self, notices: list[Notice], level: str = 'warning') -> None:
        """Report and clear the notices a protocol left (interface/protocol.py)."""
        while notices:
            notice = notices.pop(0)
            self.report(notice.fault, notice.sample, notice.detail, level)

    def _count(self, fault: str) -> int:
        count = self.counts[fault] = self.counts.get(fault, 0) + 1
        return count

    def _emit(self, fault: str, sample: int, detail: str, level: str, count: int) -> None:
        suffix = f' ({count} so far)' if count > 1 else ''
        text = f'{fault} at sample {sample}: {detail}{suffix}'
        logger = self._node.get_logger()
        # rclpy refuses one call site logging at several severities: one call per level
        if level == 'error':
            logger.error(text)
        elif level == 'info':
            logger.info(text)
        else:
            logger.warning(text)
        event = run_events.Event(self._node.get_name(), fault, int(sample), count, detail)
        message = String()
        message.data = event.to_json()
        try:
            self._publisher.publish(message)
        except Exception:  # the context is shutting down: the log line is there
            if self._node.context.ok():
                raise


class NewSubscriberWatch:
    """Whether a subscriber joined the topics of ``publishers`` since the last look: the resume
    handshake of the plant and the command. Two signs, either is enough: a new endpoint GID in
    the graph (a restarted node that replaces a dead one between two looks is seen too), and a
    publisher's matched-subscription count that grew. The graph can show a subscriber before
    its publisher is matched with it, and a volatile subscriber gets only what is published
    after the match: the count's rise comes at the match. Only called while the loop stands
    still."""

    def __init__(self, node: Node, publishers: Sequence):
        self._node = node
        self._publishers = tuple(publishers)
        self._known = self._gids()
        self._counts = self._matched()

    def _gids(self) -> set[tuple]:
        return {
            tuple(info.endpoint_gid)
            for publisher in self._publishers
            for info in self._node.get_subscriptions_info_by_topic(publisher.topic_name)
        }

    def _matched(self) -> tuple[int, ...]:
        return tuple(publisher.get_subscription_count() for publisher in self._publishers)

    def joined(self) -> bool:
        gids, counts = self._gids(), self._matched()
        grew = any(now > before for now, before in zip(counts, self._counts, strict=True))
        new = grew or bool(gids - self._known)
        self._known, self._counts = gids, counts
        return new


# ------------------------------------------------------------------ stopping, supervisor

STOP_SIGNALS = startup.STOP_SIGNALS
_stop_requested = startup.STOP  # one stop request per process, from the console script's start


def install_stop_handlers() -> None:
    """SIGINT, SIGTERM and SIGHUP (a closed terminal, a supervisor's hang-up) ask the spin loop
    to stop: the node then finishes its work (the plant's summary, the recorder's file) while
    rclpy is still up, instead of rclpy shutting the context down under it. Needs rclpy.init
    with ``SignalHandlerOptions.NO``. The console scripts install them before their first
    heavy import (nodes/startup.py); installing them again changes nothing."""
    startup.install_stop_handlers()


def stop_requested() -> bool:
    return _stop_requested.is_set()


SUPERVISOR_ENV = 'RCAC_SUPERVISOR_PID'
SUPERVISOR_CHECK_S = 0.25


def _process_start_ticks(pid: int) -> str | None:
    """The start time of process ``pid`` (Linux /proc), to tell it from a reused pid."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii', errors='replace') as stat:
            return stat.read().rpartition(')')[2].split()[19]
    except (OSError, IndexError):
        return None


class SupervisorWatch:
    """Whether the process that started this node (``RCAC_SUPERVISOR_PID``, set by
    scripts/run_experiment.sh) is still alive: a node outlives no supervisor, whatever killed
    it (SIGKILL included). Without the variable nothing is watched."""

    def __init__(self, environ: Mapping[str, str] = os.environ):
        text = environ.get(SUPERVISOR_ENV, '')
        self.pid = int(text) if text.isdigit() and int(text) > 1 else None
        self._start = None if self.pid is None else _process_start_ticks(self.pid)
        self._next_check_s = -math.inf

    def gone(self) -> bool:
        if self.pid is None:
            return False
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            pass  # alive, someone else's
        start = _process_start_ticks(self.pid)
        return self._start is not None and start != self._start

    def stop_if_gone(self, logger) -> bool:
        """Called as often as convenient, looks every SUPERVISOR_CHECK_S: when the supervisor
        is gone, request the stop a signal requests (:func:`stop_requested`)."""
        now = time.monotonic()
        if self.pid is None or now < self._next_check_s:
            return False
        self._next_check_s = now + SUPERVISOR_CHECK_S
        if not self.gone():
            return False
        logger.warning(f'supervisor (pid {self.pid}) is gone: shutting down as on SIGTERM')
        self.pid = None
        _stop_requested.set()
        return True


# ------------------------------------------------------------------------------- spinning

MAX_SPIN_WAIT_S = 0.25  # signals (handled in Python) and the supervisor: seen this late at most


def spin_nodes_until(
    nodes: Sequence[Node],
    until: Callable[[], bool] | None = None,
    ticks: Sequence[Callable[[], float]] = (),
    timeout_sec: float = 0.1,
) -> None:
    """Spin ``nodes`` (one context) on ONE EventsExecutor until ``until()`` or shutdown.

    ``EventsExecutor.spin()`` never returns and ignores signals, so this is a loop of
    ``spin_once``. The nodes' own deadlines (discovery, force timeout, realtime samples) live in
    their ticks: every tick runs before the first ``spin_once`` and returns how long (s) its
    node can go without it; it runs again once that time has passed, and no spin waits beyond
    it (``timeout_sec`` without ticks). Callbacks never make a tick due earlier, so a tick's
    timeout must hold whatever arrives meanwhile; ticks do not run after every message, which
    keeps several nodes composed in one process (:meth:`tick` of each) cheap. ``until()`` is
    checked after every ``spin_once``, and so is :func:`stop_requested` (SIGINT, SIGTERM,
    SIGHUP under :func:`run_node`, or the supervisor gone): the loop then ends and the node
    finishes with rclpy still up. A context shut down by others ends it too (``spin_once``
    may raise ExternalShutdownException, which :func:`run_node` treats as a clean exit). No
    spin waits beyond MAX_SPIN_WAIT_S, so a signal is seen within it.

    Raises
    ------
    ValueError
        When ``nodes`` is empty or the nodes are on different contexts.
    """
    if not nodes:
        raise ValueError('spin_nodes_until: no nodes')
    context = nodes[0].context
    if any(node.context is not context for node in nodes):
        raise ValueError('spin_nodes_until: the nodes must share one context')
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    ticks = tuple(ticks)
    due_s = [-math.inf] * len(ticks)  # monotonic time at which each tick runs next
    next_due_s = -math.inf if ticks else math.inf
    shut_down = shutdown_flag(context)
    monotonic = time.monotonic
    watch = SupervisorWatch()
    logger = nodes[0].get_logger()
    try:
        while not (shut_down[0] or _stop_requested.is_set() or (until is not None and until())):
            now = monotonic()
            if now >= next_due_s:
                ran = False
                for index, tick in enumerate(ticks):
                    if now >= due_s[index]:
                        if ran:  # what the tick before published reaches this process first
                            executor.spin_once(timeout_sec=0.0)
                        wait_s = max(0.0, tick())
                        due_s[index] = monotonic() + wait_s
                        ran = True
                next_due_s = min(due_s, default=math.inf)
            watch.stop_if_gone(logger)
            # from the time now, not the pass's start: the ticks may have taken a while
            wait_s = timeout_sec if not ticks else next_due_s - monotonic()
            executor.spin_once(timeout_sec=min(MAX_SPIN_WAIT_S, max(0.0, wait_s)))
    finally:
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown()


def spin_until_shutdown(
    node: Node,
    until: Callable[[], bool] | None = None,
    tick: Callable[[], float] | None = None,
    timeout_sec: float = 0.1,
) -> None:
    """Spin one ``node`` until ``until()`` holds or the context shuts down.

    ``tick()``, when given, runs first and then whenever the timeout it returned (s) has passed;
    see :func:`spin_nodes_until`.
    """
    spin_nodes_until([node], until, () if tick is None else (tick,), timeout_sec)


_rt_priority = [0]  # this process's --rt-priority (run_node), 0: none
_memory_locked = [False]


def rt_priority() -> int:
    """The ``--rt-priority`` this process was started with (0: none)."""
    return _rt_priority[0]


def request_rt_priority(name: str, argv: Sequence[str]) -> str | None:
    """``--rt-priority N`` in ``argv``: SCHED_FIFO N for this process, before rclpy.init
    (nodes/realtime.py); the warning to log when it was refused, else None.

    Raises
    ------
    realtime.PriorityOptionError
        On a malformed option (the caller logs it as a fatal line).
    """
    priority = realtime.priority_from_argv(argv)
    if not priority:
        return None
    refused = realtime.request_fifo(priority)
    if refused:
        return f'{realtime.OPTION} {priority}: {refused}; running on the normal scheduler'
    _rt_priority[0] = priority
    return None


def lock_for_the_run(node: Node, arrays: Sequence = ()) -> None:
    """At the start of a run under ``--rt-priority``: every thread of the process under
    SCHED_FIFO (again), its memory locked and the loop's ``arrays`` written once
    (nodes/realtime.py), once per process; one warning when refused. Without
    ``--rt-priority`` nothing is done."""
    if not _rt_priority[0] or _memory_locked[0]:
        return
    _memory_locked[0] = True
    # again for every thread: one created meanwhile by a thread under the normal scheduler
    # (the compile, realtime.normal_scheduling) has that one's policy
    realtime.request_fifo(_rt_priority[0])
    refused = realtime.lock_memory()
    if refused:
        node.get_logger().warning(f'{realtime.OPTION}: {refused}; running on without')
        return
    touched = realtime.prefault(arrays)
    node.get_logger().info(
        f'{realtime.OPTION} {_rt_priority[0]}: SCHED_FIFO, memory locked '
        f'({touched / 1e6:.1f} MB of loop arrays pre-faulted)'
    )


def shutdown_flag(context) -> list[bool]:
    """``[True]`` once ``context`` shuts down (a one-element list set by its shutdown
    callback): a loop reads it per iteration instead of ``Context.ok()``, which takes a lock
    and calls into C."""
    flag = [not context.ok()]
    context.on_shutdown(lambda: flag.__setitem__(0, True))
    return flag


class Deadline:
    """A wall-clock (monotonic) deadline for waits that must not follow sim time."""

    def __init__(self, duration_s: float):
        self.start_s = time.monotonic()
        self.duration_s = duration_s

    def restart(self, duration_s: float) -> None:
        """From now, ``duration_s`` long (a new wait without a new object)."""
        self.start_s = time.monotonic()
        self.duration_s = duration_s

    def elapsed_s(self) -> float:
        return time.monotonic() - self.start_s

    def remaining_s(self) -> float:
        return self.duration_s - self.elapsed_s()

    def expired(self) -> bool:
        return self.remaining_s() <= 0.0


# ---------------------------------------------------------------------- inboxes (polled takes)

INBOX_SUFFIX = '_inbox'


def take_raw(subscription) -> tuple[bytes, dict] | None:
    """The next message of a raw ``subscription`` and its info (``received_timestamp``: ns on
    the system clock; ``publication_sequence_number``), or None when there is none.

    The one use of ``Subscription.handle.take_message``: rclpy has no public take outside an
    executor. test/test_rclpy_internals.py fails when rclpy changes it.
    """
    with subscription.handle:
        return subscription.handle.take_message(subscription.msg_type, True)


def inbox_node(node: Node) -> Node:
    """A companion node that no executor spins, for :class:`RawInbox` subscriptions (an
    executor would take their messages itself, one wake-up each). Same namespace and remaps;
    no parameter services, no /rosout, and ``use_sim_time`` off whatever the command line says
    (rclpy would give it a /clock subscription of its own: one more /clock subscriber, which
    the plant's discovery would count)."""
    return Node(
        node.get_name() + INBOX_SUFFIX,
        context=node.context,
        namespace=node.get_namespace(),
        start_parameter_services=False,
        enable_rosout=False,
        parameter_overrides=[Parameter('use_sim_time', value=False)],
    )


class RawInbox:
    """A raw subscription whose messages the node takes when it is ready for them, several at
    a time, instead of being woken for each (about 80 us of CPU per message woken for on a
    2-core VM, 15-40 us taken in batches: bench/bench_ros.py). The messages wait in the reader
    history (reliable, keep-last ``qos.depth``) meanwhile."""

    def __init__(self, owner: Node, msg_type, topic: str, qos: QoSProfile):
        self._owner = owner
        self.subscription = owner.create_subscription(
            msg_type, topic, _taken_by_the_inbox, qos, raw=True
        )

    def close(self) -> None:
        """Drop the subscription (what it still holds is lost)."""
        self._owner.destroy_subscription(self.subscription)

    @property
    def topic_name(self) -> str:
        return self.subscription.topic_name

    def get_publisher_count(self) -> int:
        return self.subscription.get_publisher_count()

    def take(self) -> bytes | None:
        """The next message's bytes, or None."""
        taken = take_raw(self.subscription)
        return None if taken is None else taken[0]

    def take_with_info(self) -> tuple[bytes, dict] | None:
        return take_raw(self.subscription)


class InboxOwner:
    """Mixin, before ``Node``, for a node that takes inputs through :class:`RawInbox` es:
    :meth:`inbox` makes one on the node's companion (:func:`inbox_node`, made at the first),
    which :meth:`destroy_node` destroys with the node."""

    _inbox_companion: Node | None = None

    def inbox(self, msg_type, topic: str, qos: QoSProfile) -> RawInbox:
        if self._inbox_companion is None:
            self._inbox_companion = inbox_node(self)
        return RawInbox(self._inbox_companion, msg_type, topic, qos)

    def destroy_node(self) -> None:
        if self._inbox_companion is not None:
            self._inbox_companion.destroy_node()
            self._inbox_companion = None
        super().destroy_node()


def _taken_by_the_inbox(_data: bytes) -> None:  # pragma: no cover - no executor spins it
    raise AssertionError('an inbox subscription is taken by its node, not by an executor')


def sleep_until(deadline_s: float, spin_s: float = 0.0) -> None:
    """Wait until the monotonic time ``deadline_s``: sleep, then the last ``spin_s`` busy
    (a timed sleep ends 50-300 us late on a VM; the spin costs that much CPU instead)."""
    remaining_s = deadline_s - time.monotonic() - spin_s
    if remaining_s > 0.0:
        time.sleep(remaining_s)
    monotonic = time.monotonic
    while monotonic() < deadline_s:
        pass


SERVICE_PERIOD_S = 0.1  # a polled loop spins its executor (services, events) this often
SERVICE_SPINS = 2  # ... for at most this many callbacks each time (about 0.1 ms each)


def spin_polled(
    node: Node,
    step: Callable[[], float],
    until: Callable[[], bool] | None = None,
    spin_s: float = 0.0,
) -> None:
    """Run ``node`` from a loop of ``step()`` calls instead of waiting in the executor.

    For a node that takes its inputs from :class:`RawInbox` es at times of its own choosing
    (the realtime plant at each deadline, the command every few ms). ``step()`` returns the
    time (s) until it is to run again; the thread sleeps meanwhile (:func:`sleep_until`, the
    last ``spin_s`` busy), never longer than MAX_SPIN_WAIT_S. Every SERVICE_PERIOD_S the
    executor runs the node's callbacks without waiting (services, rare subscriptions), at
    most SERVICE_SPINS of them. Stops on ``until()``, :func:`stop_requested` (signals, the
    supervisor gone) or a context shut down, as :func:`spin_nodes_until` does.
    """
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    shut_down = shutdown_flag(node.context)
    monotonic = time.monotonic
    watch = SupervisorWatch()
    logger = node.get_logger()
    service_due_s = -math.inf
    try:
        while not (shut_down[0] or _stop_requested.is_set() or (until is not None and until())):
            wait_s = step()
            now = monotonic()
            if now >= service_due_s:
                service_due_s = now + SERVICE_PERIOD_S
                for _ in range(SERVICE_SPINS):
                    executor.spin_once(timeout_sec=0.0)
                watch.stop_if_gone(logger)
                if until is not None and until():
                    break
            if wait_s > 0.0:
                sleep_until(now + min(wait_s, MAX_SPIN_WAIT_S), spin_s)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def init_or_report(name: str, args: Sequence[str] | None, **options) -> bool:
    """rclpy.init; False (one fatal line logged) when rcl refuses the arguments, e.g. a params
    file that does not exist or does not parse. An init that fails after a stop signal is a
    stop (one info line; :func:`run_node` exits 0)."""
    try:
        rclpy.init(args=args, **options)
    except Exception as error:  # RCLError: rcl's own message names the file
        text = ' '.join(str(error).split())
        logger = rclpy.logging.get_logger(name)
        if stop_requested():
            logger.info(f'stopped during rclpy.init ({text})')
        else:
            logger.fatal(f'{name}: cannot start: {text}')
        return False
    return True


def compile_kernels(node: Node, compile_all: Callable[[], object]) -> float:
    """Run ``compile_all()``, which compiles (or loads from numba's cache) the node's kernels by
    calling each once; the seconds it took.

    Called in the constructor before the node creates its publishers and subscriptions, so its
    peers see it only once it is ready, and no sample waits for a compile. A stop signal
    meanwhile abandons the compile at once (nodes/startup.py: :class:`StopBeforeStart`, a cold
    compile takes up to a minute): the node is destroyed and :func:`run_node` exits 0.
    """
    started_s = time.monotonic()
    try:
        with startup.interruptible(), realtime.normal_scheduling():
            compile_all()
    except startup.StopBeforeStart:
        Node.destroy_node(node)  # rclpy's part: a subclass's override expects a whole node
        raise
    return time.monotonic() - started_s


def report_ready(node: Node, kernels_s: float = 0.0) -> None:
    """The last line of a constructor: ``ready after X s (kernels Y s)``, X since the process
    started. The node's own timeouts (discovery, waiting notices) count from here."""
    node.get_logger().info(
        f'ready after {startup.process_age_s():.1f} s (kernels {kernels_s:.1f} s)'
    )


def _caused_by_stop(error: Exception) -> bool:
    """Whether ``error`` came from a shutdown in progress: raised once the context is shut down
    (e.g. RCLError 'publisher's context is invalid'), or rclpy's own raised once a stop was
    requested (an rcl call interrupted by the signal)."""
    from_rclpy = type(error).__module__.split('.')[0] == 'rclpy'
    return not rclpy.ok() or (from_rclpy and stop_requested())


def freeze_heap() -> None:
    """Before a node's run: collect once, then move every object allocated so far (imports,
    numba's compiled kernels, the node) to the garbage collector's permanent generation.
    Without it, a full collection scans them all in the middle of the run: 64-85 ms on the
    2-core VM, beyond the realtime force timeout (measured with gc.callbacks)."""
    gc.collect()
    gc.freeze()


def run_node(
    name: str,
    create: Callable[[], Node],
    args: Sequence[str] | None = None,
    fatal: tuple[type[Exception], ...] = (),
) -> int:
    """The standard main(): init, build the node, ``node.run()``, clean up; the exit code.

    A bad parameter (NodeParameterError, ScenarioError, or one of ``fatal``) or params file is
    logged as one fatal line naming it and what is allowed, and returns 1. ``-h`` / ``--help``
    before any ``--ros-args`` prints the node's help and returns 0 (``python -m``; the console
    scripts print it before their imports, nodes/startup.py). SIGINT / SIGTERM /
    SIGHUP return 0 at any moment: the stop handlers are in place before rclpy.init (the
    console scripts install them before their imports, nodes/startup.py); a stop requested
    before or while the node is built ends it without starting its run (a kernel compile is
    abandoned); an rclpy error raised once the stop is requested or the context is shutting
    down is a clean stop too. ``node.run()`` returns its own status (interface/exit_codes.py).
    """
    install_stop_handlers()
    if startup.wants_help(sys.argv[1:] if args is None else args):  # as the console scripts
        from .parameter_docs import node_help  # it imports every node module: not at the top

        sys.stdout.write(node_help(name))
        return EXIT_OK
    logger = rclpy.logging.get_logger(name)
    try:  # before rclpy.init: the middleware's threads inherit the policy
        refused = request_rt_priority(name, sys.argv[1:] if args is None else args)
    except realtime.PriorityOptionError as error:
        logger.fatal(f'{name}: {error}')
        return EXIT_FAILURE
    if not init_or_report(name, args, signal_handler_options=SignalHandlerOptions.NO):
        return EXIT_OK if stop_requested() else EXIT_FAILURE
    if refused:
        logger.warning(refused)
    node = None
    try:
        if not stop_requested():
            node = create()
        if stop_requested():
            logger.info('stopped before the run (a stop signal during start-up)')
            return EXIT_OK
        freeze_heap()
        return node.run()
    except startup.StopBeforeStart as stop:
        logger.info(f'stopped during start-up ({stop})')
        return EXIT_OK
    except (NodeParameterError, ScenarioError, *fatal) as error:
        logger.fatal(str(error))
        return EXIT_FAILURE
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_OK
    except Exception as error:
        if _caused_by_stop(error):
            logger.info(f'stopped ({type(error).__name__} after the stop request: {error})')
            return EXIT_OK
        raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
