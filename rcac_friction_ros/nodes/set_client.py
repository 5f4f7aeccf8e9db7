"""``rcac-set``: change a running node's world, live (docs/ros_interface.md, "Live changes").

::

    rcac-set NODE KEY VALUE [KEY VALUE ...] [--timeout S] [--domain N]

Sets the parameters KEY of the node NODE (``plant_simulator``, ``command_generator``,
``rcac_controller``, also inside ``loop_container``) through its
``/NODE/set_parameters_atomically`` service: all the pairs together, so they are checked
together and apply at the same sample (``command.amplitudes_m`` and
``command.frequencies_rad_s`` must agree in length). Each VALUE is a YAML scalar or flow list
as a params file writes it (``3.0``, ``true``, ``[1.5]``; an integer where the node's
parameter is a double is sent as a double). E.g. ``rcac-set plant_simulator
friction.mass_1.coulomb_force_n 3.0``.

The node checks the values against its world: accepted, they apply at its next sample and
the node publishes the change on ``/rcac/changes``; refused, nothing changes, the node reports
a ``change_refused`` fault on ``/rcac/events`` and this prints the reason. A key that cannot
change mid-run is read-only: ROS refuses it.

The domain is ROS_DOMAIN_ID (``--domain``: that of the run, which ``run_experiment.sh`` prints
as ``domain N``), discovery ROS_AUTOMATIC_DISCOVERY_RANGE (LOCALHOST unless set). Prints one
line: ``accepted: ...`` (exit 0) or ``refused: REASON`` (exit 1); no such service within
``--timeout`` (default 10 s) is one line naming it and the domain (exit 1); a bad argument
exits 2. ``--help`` loads no ROS.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from ..interface import exit_codes
from ..interface.parameter_values import ParameterValueError, parse_pairs, typed_for
from ..interface.plain_text import plain_text

PROGRAM = 'rcac-set'
DEFAULT_TIMEOUT_S = 10.0
# rcl_interfaces/msg/ParameterType values: what typed_for needs to know
_TYPE_NAMES = {3: 'double', 8: 'double_array'}


def build_parser() -> argparse.ArgumentParser:
    summary, _, rest = plain_text(__doc__).partition('\n\n')
    parser = argparse.ArgumentParser(
        prog=PROGRAM,
        description=summary,
        epilog=rest.split('\n\n', 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('node', metavar='NODE', help='the node, e.g. plant_simulator')
    parser.add_argument('pairs', metavar='KEY VALUE', nargs='+', help='parameters and values')
    parser.add_argument(
        '--timeout',
        type=float,
        default=DEFAULT_TIMEOUT_S,
        metavar='S',
        help=f'wait this long for the service and its answer (default {DEFAULT_TIMEOUT_S:g})',
    )
    parser.add_argument('--domain', type=int, metavar='N', help='ROS_DOMAIN_ID to use')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        pairs = parse_pairs(args.pairs)
    except ParameterValueError as error:
        print(f'{PROGRAM}: error: {error}', file=sys.stderr)
        return exit_codes.USAGE
    if args.timeout <= 0.0:
        print(f'{PROGRAM}: error: --timeout {args.timeout:g}: allowed > 0 s', file=sys.stderr)
        return exit_codes.USAGE
    if args.domain is not None:
        os.environ['ROS_DOMAIN_ID'] = str(args.domain)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return set_parameters(args.node.strip('/'), pairs, args.timeout)


def set_parameters(node_name: str, pairs: list[tuple[str, object]], timeout_s: float) -> int:
    """Send ``pairs`` to ``node_name`` at once and print the answer; the exit status."""
    import rclpy  # here: --help and a bad argument load no ROS
    from rcl_interfaces.srv import GetParameterTypes, SetParametersAtomically
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from .spinning import Deadline

    context = rclpy.context.Context()
    rclpy.init(context=context, args=['--ros-args', '--disable-external-lib-logs'])
    node = rclpy.create_node(
        f'rcac_set_{os.getpid()}', context=context, start_parameter_services=False
    )
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = Deadline(timeout_s)

    def call(service_type, name: str, request):
        client = node.create_client(service_type, f'/{node_name}/{name}')
        if not client.wait_for_service(timeout_sec=max(0.0, deadline.remaining_s())):
            raise TimeoutError(
                f'no service /{node_name}/{name} within {timeout_s:g} s on ROS_DOMAIN_ID='
                f'{os.environ.get("ROS_DOMAIN_ID", "0")} (is {node_name} running there?)'
            )
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=max(0.0, deadline.remaining_s()))
        if not future.done():
            raise TimeoutError(f'/{node_name}/{name}: no answer within {timeout_s:g} s')
        return future.result()

    try:
        names = [key for key, _ in pairs]
        types = call(
            GetParameterTypes, 'get_parameter_types', GetParameterTypes.Request(names=names)
        )
        typed = [
            (key, typed_for(value, _TYPE_NAMES.get(kind)))
            for (key, value), kind in zip(pairs, types.types, strict=True)
        ]
        request = SetParametersAtomically.Request(
            parameters=[Parameter(key, value=value).to_parameter_msg() for key, value in typed]
        )
        result = call(SetParametersAtomically, 'set_parameters_atomically', request).result
    except TimeoutError as error:
        print(f'{PROGRAM}: {error}', file=sys.stderr)
        return exit_codes.FAILURE
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    text = ', '.join(f'{key} = {value!r}' for key, value in typed)
    if not result.successful:
        print(f'{node_name}: refused: {result.reason}')
        return exit_codes.FAILURE
    print(f'{node_name}: accepted: {text} (from its next sample; /rcac/changes says which)')
    return exit_codes.OK


if __name__ == '__main__':
    sys.exit(main())
