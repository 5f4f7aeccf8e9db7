"""A node's own parameter, declared once: name, default and a core/spec.py Spec.

The scenario settings' machinery (core/spec.py) states each node parameter's type, range,
choices and doc; from one :class:`NodeParameter` come the check (:meth:`NodeParameter.check`),
the allowed values in words, ``--help`` and docs/node_parameters.md
(nodes/parameter_docs.py), and the ROS declaration with its ParameterDescriptor
(nodes/parameters.py). No rclpy here: ``--help`` reads the declarations without ROS.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..core.spec import ConfigError, Spec

STRING_ARRAY = 'string_array'  # a node's topic list; not a scenario setting type


class NodeParameterError(ValueError):
    """A node parameter outside its allowed values; ``key`` names it."""

    def __init__(self, message: str, key: str):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class NodeParameter:
    """A node's own (non-scenario) parameter.

    Attributes
    ----------
    name : the ROS parameter name.
    default : its default; its Python type is the parameter's type.
    spec : type, range (``low`` / ``high``, open or closed), choices and doc (the meaning).
    allowed : the allowed values in one phrase, type included ('a number > 0 (finite)').
    valid : a check beyond the spec's type and range (a topic name, a frame id), or None.
    default_text : how docs and ``--help`` show the default, when not the value itself.
    """

    name: str
    default: object
    spec: Spec
    allowed: str
    valid: Callable[[object], bool] | None = None
    default_text: str = ''

    @property
    def type_name(self) -> str:
        return self.spec.type

    @property
    def description(self) -> str:
        return self.spec.doc

    def shown_default(self) -> str:
        """The default as docs and ``--help`` show it: true/false, a quoted string, a number."""
        if self.default_text:
            return self.default_text
        if isinstance(self.default, bool):
            return 'true' if self.default else 'false'
        return repr(self.default) if isinstance(self.default, str) else str(self.default)

    def refuses(self, value) -> bool:
        """Whether ``value`` is outside the allowed values (type, range, choices, ``valid``)."""
        try:
            self.spec.check(self.name, value)
        except ConfigError:
            return True
        return self.valid is not None and not self.valid(value)

    def check(self, node_name: str, value):
        """``value`` unchanged when allowed.

        Raises
        ------
        NodeParameterError
            ``<node>: <name> = <value> is invalid: allowed <allowed>``.
        """
        if self.refuses(value):
            raise NodeParameterError(
                f'{node_name}: {self.name} = {value!r} is invalid: allowed {self.allowed}',
                self.name,
            )
        return value


def parameter_type_name(default) -> str:
    """The ROS 2 parameter type of a default value: bool, integer, double or string."""
    if isinstance(default, bool):
        return 'bool'
    if isinstance(default, int):
        return 'integer'
    if isinstance(default, float):
        return 'double'
    if isinstance(default, str):
        return 'string'
    raise TypeError(f'no parameter type for default {default!r}')


def allowed_phrase(spec: Spec) -> str:
    """The allowed values of a node parameter in one phrase, its type in front:
    'a number > 0 (finite)', 'a number in [0, 1] (finite)', 'a finite number', 'integer 1..900',
    'an integer >= 1024', 'one of stop, wait', 'true or false' (``spec.note`` in the
    parentheses)."""
    if spec.choices:
        return 'one of ' + ', '.join(spec.choices) + (f' ({spec.note})' if spec.note else '')
    if spec.type == 'bool':
        return 'true or false'
    bounds = spec.range_text()
    if spec.type == 'integer':
        if spec.low is not None and spec.high is not None:
            phrase = f'integer {bounds}'
        else:
            phrase = f'an integer {bounds}' if bounds else 'an integer'
        return phrase + (f' ({spec.note})' if spec.note else '')
    if spec.type == 'double':
        if not bounds:
            return 'a finite number' + (f' ({spec.note})' if spec.note else '')
        both = spec.low is not None and spec.high is not None
        phrase = f'a number in {bounds}' if both else f'a number {bounds}'
        return phrase + ' (finite' + (f'; {spec.note}' if spec.note else '') + ')'
    raise ValueError(f'{spec.type} parameter: state its allowed values (allowed=...)')


def parameter(
    name: str,
    default,
    doc: str,
    *,
    allowed: str = '',
    valid: Callable[[object], bool] | None = None,
    **spec,
) -> NodeParameter:
    """A :class:`NodeParameter` whose type is that of ``default``; ``spec`` takes the
    keywords of :class:`~rcac_friction_ros.core.spec.Spec` (``low``, ``high``, ``low_open``,
    ``choices``, ``note``, ``non_empty``, ``unit``); ``allowed`` defaults to
    :func:`allowed_phrase`."""
    declared = Spec(doc=doc, type=parameter_type_name(default), **spec)
    return NodeParameter(name, default, declared, allowed or allowed_phrase(declared), valid)


def topic_list_parameter(name: str, doc: str, allowed: str, default_text: str) -> NodeParameter:
    """A string-list parameter of topics (recorder, replay, live view): declared by type,
    read by nodes/parameters.py (``declare_topics``) or the node itself."""
    declared = Spec(doc=doc, type=STRING_ARRAY)
    return NodeParameter(name, (), declared, allowed, default_text=default_text)


def valid_topic_name(name: str) -> bool:
    """Whether ``name`` is a valid ROS 2 topic name (absolute, relative or ``~/private``).

    rclpy's own check, imported here when a node checks a value (not when ``--help`` reads
    the declarations)."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_topic_name import validate_topic_name

    try:
        validate_topic_name(name)
    except InvalidTopicNameException:
        return False
    return True
