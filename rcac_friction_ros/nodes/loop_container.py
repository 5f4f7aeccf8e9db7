"""``loop_container``: plant, controller and command composed in one process on one executor.

The ROS 2 composition pattern in rclpy: the three nodes of the loop (``plant_simulator``,
``rcac_controller``, ``command_generator``) are built in one process, on one context, and spun by
ONE EventsExecutor from one thread (:func:`~rcac_friction_ros.nodes.spinning.spin_nodes_until`
with each node's ``tick``). They keep their names, topics, parameters, services and fault
events; their messages still go through the middleware (Fast DDS delivers between the nodes of
one process without a transport or a receive thread), so the recorder, the live view or a
hardware plant elsewhere see the same graph. The recorder stays its own process.

Why: on a 2-core machine the four-process layout spends most of its CPU on waking processes
and middleware threads per message (docs/ros_interface.md, "Layouts"); composed, a sample
costs one thread a few function calls.

Parameters: those of the three nodes (docs/node_parameters.md; the same params file). A
parameter meant for one node only is given with its node name, ``-p plant_simulator:
on_silence:=wait``. The process runs until the plant's run is over and exits with the
plant's status (interface/exit_codes.py); SIGINT / SIGTERM / SIGHUP end it cleanly (0) with
the plant's summary; a bad parameter of any node ends it with 1 before the run.
``--rt-priority N`` (before ``--ros-args``): SCHED_FIFO N for the whole process, memory locked
(nodes/realtime.py).
"""

from __future__ import annotations

import time

from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from . import declarations, node_main, spinning
from .command_node import CommandNode
from .controller_node import ControllerNode
from .plant_node import PlantNode

NODE_NAME = declarations.LOOP_CONTAINER.name  # the process; its nodes keep their own names
LAST_ANSWER_GRACE_S = 1.0  # after the plant's end: how long its last sample may wait for a force
LAST_ANSWER_POLL_S = 0.01  # meanwhile the ticks run this often (the answer itself wakes the loop)


class LoopContainer:
    """The three loop nodes of one process; :meth:`run` spins them until the plant is done.

    Built in dependency order (command, controller, plant): the plant, which waits for its
    subscribers before the first sample, is the last to show itself.
    """

    def __init__(self):
        self.nodes: list[Node] = []
        self._next_step_s = 0.0  # when the plant's step tick is due next (monotonic s)
        self._plant_done_s: float | None = None  # when the plant's run ended (monotonic s)
        try:
            self.command = self._add(CommandNode())
            self.controller = self._add(ControllerNode())
            self.plant = self._add(PlantNode())
        except BaseException:
            self.destroy_node()
            raise

    def _add(self, node: Node) -> Node:
        self.nodes.append(node)
        return node

    def get_name(self) -> str:
        return NODE_NAME

    def run(self) -> int:
        """Spin the nodes until the plant's last sample, a fault or a stop signal; the
        plant's exit status (its summary logged).

        One pass of the loop runs the ticks in this order, delivering what one published
        before the next runs (``spinning.spin_nodes_until``): the plant's step (realtime: every
        sample due), the controller's and the command's ticks, then the housekeeping of plant
        and controller (timing statistics, progress line, /diagnostics: up to 0.9 ms each on
        the 2-core VM). In realtime the housekeeping is due with each step, so it runs after
        the controller has answered the sample just published, never just before a deadline.
        """
        plant = self.plant
        ticks = (
            self._step_tick,
            self.controller.answer_tick,
            self.command.tick,
            self._housekeeping_tick,
        )
        try:
            spinning.spin_nodes_until(self.nodes, until=self._done, ticks=ticks)
        except ExternalShutdownException:
            pass  # a signal: the summary of what was run
        return plant.finish()

    def _done(self) -> bool:
        """The plant is done, and the controller has answered the last sample it published
        or LAST_ANSWER_GRACE_S have passed since: in the processes layout the controller
        lives on until the script stops it, so a realtime plant's last measurement, published
        within a sample of the end, is answered and recorded in both layouts."""
        if not self.plant.done():
            return False
        if self._plant_done_s is None:
            self._plant_done_s = time.monotonic()
        answered = self.controller.last_answered_sample >= self.plant.last_published_sample
        return answered or time.monotonic() - self._plant_done_s > LAST_ANSWER_GRACE_S

    def _step_tick(self) -> float:
        # the plant's run is over: nothing to step, only the last answer may still come
        wait_s = LAST_ANSWER_POLL_S if self.plant.done() else self.plant.step_tick()
        self._next_step_s = time.monotonic() + wait_s
        return wait_s

    def _housekeeping_tick(self) -> float:
        wait_s = min(self.plant.housekeeping_tick(), self.controller.housekeeping_tick())
        if self.plant.realtime:  # due with the next step, after it in the pass
            return max(0.0, self._next_step_s - time.monotonic())
        return wait_s

    def destroy_node(self) -> None:
        """Destroy every node built (in reverse order)."""
        while self.nodes:
            self.nodes.pop().destroy_node()


def main(args=None) -> int:
    """Console script ``loop_container``: run the composed loop; the exit code."""
    return node_main.run_node(NODE_NAME, LoopContainer, args)


if __name__ == '__main__':
    raise SystemExit(main())
