"""Node parameters into ROS 2: declarations (nodes/declarations.py) and scenario keys.

Each parameter is declared typed and read-only, its ParameterDescriptor built from its spec
(the allowed values in words; IntegerRange / FloatingPointRange where ROS can hold the range).
A refused value stops the node with :class:`~.parameter_spec.NodeParameterError` naming the
parameter and what is allowed. The scenario keys follow the scenario schema
(:func:`~rcac_friction_ros.scenarios.parameter_schema`); the events of a scenario file
(``scenario.events.<name>.<key>``) are declared as given, read-only. The keys a node may
change mid-run (core/events.py, the node's owner) are settable instead
(nodes/live_changes.py checks a new value): no ROS range and any type in the descriptor, so
that every refusal is the node's, worded by the setting's spec.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    InvalidTopicNameException,
    ParameterUninitializedException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.validate_full_topic_name import validate_full_topic_name

from ..core import events
from ..core.config import Scenario
from ..core.spec import ConfigError, field_specs
from ..interface import topics as run_topics
from ..scenarios import (
    allowed_values_text,
    parameter_schema,
    scenario_from_parameters,
)
from ..scenarios.schema import EVENTS_PREFIX, section_variants, top_sections
from .parameter_spec import STRING_ARRAY, NodeParameter, NodeParameterError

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


def _settable(key: str, owner: str | None) -> bool:
    """Whether ``key`` is one ``owner`` (core/events.py; None: no one) changes mid-run."""
    if owner is None:
        return False
    try:
        return events.owner_of(key) == owner
    except ConfigError:
        return False


def _check_given(node: Node, key: str, given: Parameter, spec, allowed: str) -> None:
    """A given value of a settable key, checked by its spec at start (worded as
    :func:`_declare` words ROS's refusal)."""
    try:
        spec.spec.check(key, given.value)
    except ConfigError as error:
        value = given.value
        if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
            value = list(value)
        raise NodeParameterError(
            f'{node.get_name()}: {key} = {value!r} is invalid: allowed {allowed}', key
        ) from error


def _declare_events(node: Node, overrides: Mapping[str, Parameter]) -> list[str]:
    """Declare each ``scenario.events.*`` value given, read-only, of the type given (the
    loader checks it); the names declared."""
    declared = []
    for name, given in overrides.items():
        if not name.startswith(EVENTS_PREFIX):
            continue
        descriptor = ParameterDescriptor(
            name=name,
            type=given.type_.value,
            description='an event of the scenario (core/events.py)',
            read_only=True,
        )
        node.declare_parameter(name, given.value, descriptor)
        declared.append(name)
    return declared


def declare_scenario_parameters(node: Node, settable: str | None = None) -> dict[str, object]:
    """Declare every scenario key (typed, read-only, described); return the ones that are set.

    The friction blocks follow the length of ``plant.masses_kg``. A key with a fixed default
    is declared with it, if its section's selected model (controller type) has it; required
    and conditional keys, keys of the other models and empty lists are declared by type only
    and are left out of the result when not given, so the core applies its own defaults.
    The ``scenario.events.*`` given are declared as given. The keys ``settable`` (an owner of
    core/events.py: ``plant``, ``command``, ``controller``) changes mid-run are declared
    settable, without a ROS range, of any type (the node checks a new value).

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
    unknown = [
        name
        for name in overrides
        if _is_scenario_key(name) and name not in schema and not name.startswith(EVENTS_PREFIX)
    ]
    if unknown:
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
        typed_only = default in (None, []) and given is None
        if _settable(key, settable):
            ranged = descriptor.floating_point_range or descriptor.integer_range
            if given is not None and ranged:  # the start-up check ROS's range would make
                _check_given(node, key, given, spec, allowed)
            descriptor.read_only = False
            descriptor.floating_point_range = []
            descriptor.integer_range = []
            if not typed_only:  # any type: the node's check words a refusal (live_changes.py)
                descriptor.dynamic_typing = True
                descriptor.type = Parameter.Type.NOT_SET.value
                default = given.value if given is not None else default
        if given is not None and _integer_for_double(spec.type, given):
            # an integer where a double belongs: accepted, as offline (the loader converts)
            descriptor.dynamic_typing = True
            descriptor.type = Parameter.Type.NOT_SET.value
            default = given.value
        typed_only = default in (None, [])
        _declare(node, key, _TYPE_OF[spec.type] if typed_only else default, descriptor, allowed)
        declared.append(key)
    declared += _declare_events(node, overrides)
    values = {}
    for key in declared:
        try:
            values[key] = node.get_parameter(key).value
        except ParameterUninitializedException:
            continue
    return values


def declare_scenario(
    node: Node, duration_s: float = 0.0, required: bool = True, settable: str | None = None
) -> Scenario | None:
    """The node's scenario from its parameters; ``duration_s`` > 0 overrides the file's.

    The keys given to the node (files, command line; not the declared defaults) are the
    scenario's own, which the settings rule leaves alone. Without ``required``, no
    ``scenario.name`` given means no scenario: None. ``settable``: see
    :func:`declare_scenario_parameters`.
    """
    values = declare_scenario_parameters(node, settable)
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


def declare_node_parameters(node: Node, parameters: Sequence[NodeParameter]) -> dict[str, object]:
    """Declare the node's own parameters (typed, read-only); return their checked values.

    A topic list (type string_array) is left to :func:`declare_topics` or the node.

    Raises
    ------
    NodeParameterError
        On a wrong type or a value its declaration refuses; the message names the parameter
        and what is allowed.
    """
    values = {}
    for declared in parameters:
        if declared.type_name == STRING_ARRAY:
            continue
        descriptor = _descriptor(
            declared.name,
            declared.type_name,
            declared.description,
            declared.allowed,
            declared.spec.low,
            declared.spec.high,
        )
        value = _declare(node, declared.name, declared.default, descriptor, declared.allowed).value
        values[declared.name] = declared.check(node.get_name(), value)
    return values


def declare_topics(node: Node, declared: NodeParameter) -> tuple[run_topics.TopicSpec, ...]:
    """The ``declared`` topic list (nodes/declarations.py: ``served_topics_parameter``), each
    NAME (a topic of docs/ros_interface.md) or NAME:pkg/msg/Type; default the run's recorded
    set.

    Raises
    ------
    NodeParameterError
        On a wrong type, an empty list, an invalid name or an unknown type, naming it.
    """
    source = node.get_name()
    name = declared.name
    descriptor = ParameterDescriptor(
        name=name,
        description=declared.description,
        additional_constraints=f'allowed: {declared.allowed}',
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


def settable_keys(owner: str, n_masses: int) -> tuple[str, ...]:
    """The scenario keys :func:`declare_scenario` declares settable for ``owner``."""
    return tuple(key for key in parameter_schema(max(1, n_masses)) if _settable(key, owner))
