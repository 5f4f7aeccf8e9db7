"""A loop node's changes of the world in rclpy: ``/rcac/changes`` and live parameters.

:class:`ChangeReporter` logs and publishes every change a node applied or refused
(interface/changes.py) on ``/rcac/changes``, a refused one also as a ``change_refused`` fault
event. :class:`LiveChanges` makes the node's changeable keys settable while it runs: a new
value is checked against the node's world (:meth:`~rcac_friction_ros.interface.changes.
ChangeSchedule.propose`) in ``add_on_set_parameters_callback``; accepted, it waits for the
node's next sample; refused, the parameter keeps its value and the reason is the answer.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String

from ..core.events import ADAPTATION, CONTROLLER_SPECS, RESET
from ..core.spec import ConfigError
from ..interface import events as run_events
from ..interface.changes import LIVE, AppliedChange, ChangeSchedule, live_name
from .faults import FaultReporter
from .ros_topics import CHANGES_QOS


class ChangeReporter:
    """Publishes a node's :class:`AppliedChange` records on ``topic`` (``/rcac/changes``)."""

    def __init__(self, node: Node, topic: str, faults: FaultReporter):
        self._node = node
        self._faults = faults
        self._publisher = node.create_publisher(String, topic, CHANGES_QOS)

    def publish(self, change: AppliedChange) -> None:
        """Log and publish ``change``; a refused one is a fault event too."""
        if change.refused:
            self._faults.report(run_events.CHANGE_REFUSED, change.sample, change.describe())
        else:
            self._node.get_logger().info(f'change applied: {change.describe()}')
        message = String()
        message.data = change.to_json()
        self._publisher.publish(message)


def _plain(value):
    """A parameter value as the specs take it: arrays as lists."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    return list(value)


class LiveChanges:
    """The node's changeable keys (``settable``: declared settable already, e.g. by
    :func:`~.parameters.declare_scenario`) as live changes through ``schedule``.

    ``current_sample()`` is the node's sample for a refusal's record. A ``controller.reset``
    set to false is accepted and changes nothing (the node sets it back itself after a reset).
    The node hands each change it applied (or refused) to :meth:`applied`: published, and
    the parameters set to the world's values where a scheduled change or a reset moved them.
    """

    def __init__(
        self,
        node: Node,
        schedule: ChangeSchedule,
        changes_topic: str,
        faults: FaultReporter,
        settable: Iterable[str],
        current_sample: Callable[[], int],
    ):
        self._node = node
        self._schedule = schedule
        self._reporter = ChangeReporter(node, changes_topic, faults)
        self._settable = frozenset(settable)
        self._current_sample = current_sample
        self._mirroring = False
        node.add_on_set_parameters_callback(self._on_set)

    def applied(self, change: AppliedChange) -> None:
        """Publish ``change``; the parameters follow what it set (a live change set them
        already; a reset sets ``controller.reset`` back to false and adaptation on)."""
        self._reporter.publish(change)
        if change.refused:
            return
        values = dict(change.changes) if change.source != LIVE else {}
        if dict(change.changes).get(RESET):
            adapting = self._schedule.adapts and self._schedule.world.adaptation
            values.update({RESET: False, ADAPTATION: adapting})
        mirrored = [
            Parameter(key, value=_plain(value))
            for key, value in values.items()
            if key in self._settable and self._node.get_parameter(key).value != value
        ]
        if mirrored:
            self._mirroring = True
            try:
                self._node.set_parameters(mirrored)
            finally:
                self._mirroring = False

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        if self._mirroring:  # the node's own: what it applied already
            return SetParametersResult(successful=True)
        changes = []
        for parameter in parameters:
            if parameter.name not in self._settable:
                continue  # rclpy's own (use_sim_time): not a change of the world
            value = _plain(parameter.value)
            if parameter.name == RESET and value is False:
                continue
            changes.append((parameter.name, value))
        if not changes:
            return SetParametersResult(successful=True)
        try:
            typed = self._schedule.propose(changes)
        except ConfigError as error:
            sample = self._current_sample()
            reason = str(error)
            refused = AppliedChange(
                self._node.get_name(), sample, live_name(sample), LIVE, tuple(changes), reason
            )
            self._reporter.publish(refused)
            return SetParametersResult(successful=False, reason=reason)
        text = ', '.join(f'{key} = {value!r}' for key, value in typed)
        self._node.get_logger().info(f'live change accepted for the next sample: {text}')
        return SetParametersResult(successful=True)


def declare_controller_actions(node: Node, adapts: bool) -> tuple[str, ...]:
    """Declare ``controller.adaptation`` (whether RCAC adapts; a PID's is false and stays)
    and ``controller.reset`` (false; true: a reset at the next sample), settable; their
    names."""
    for key, default in ((ADAPTATION, adapts), (RESET, False)):
        spec = CONTROLLER_SPECS[key]
        descriptor = ParameterDescriptor(
            name=key,
            type=Parameter.Type.BOOL.value,
            description=spec.doc + ' (live: from the next sample on)',
            additional_constraints=f'allowed: {spec.allowed_text()}',
        )
        node.declare_parameter(key, default, descriptor)
    return (ADAPTATION, RESET)
