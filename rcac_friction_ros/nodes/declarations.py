"""Every node's own parameters, declared once (name, type, default, range, doc), ROS-free.

Each node declares its table with nodes/parameters.py (``declare_node_parameters``); its
``--help`` and docs/node_parameters.md are rendered from the same table by
nodes/parameter_docs.py, which imports neither rclpy nor numba. The scenario keys are not
here: they are the scenario schema's (docs/scenario_schema.md).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..interface import topics
from ..interface.layouts import FRAME_ID_ALLOWED, WORLD_FRAME, frame_id_problem
from ..interface.protocol import ON_SILENCE
from .parameter_spec import NodeParameter, parameter, topic_list_parameter, valid_topic_name

LOCKSTEP = 'lockstep'
REALTIME = 'realtime'
MODES = (LOCKSTEP, REALTIME)

# A peer shows itself once its kernels are compiled (node_main.compile_kernels). With an empty
# numba cache on a 2-core machine at load 9 (four busy loops besides the run) the controller
# was ready 58 s after its start (docs/ros_interface.md); twice that covers a cold start.
DISCOVERY_TIMEOUT_S = 120.0
DIAGNOSTICS_MAX_PERIOD_S = 3600.0
RECORDER_FLUSH_PERIOD_S = 0.5
# recording/writer.py's COMPRESSION and DEFAULT_CHUNK_SIZE_BYTES (not imported: the writer
# loads the recording stack; test/test_node_help.py checks that they agree)
RECORDER_COMPRESSION = ('zstd', 'lz4', 'none')
RECORDER_CHUNK_SIZE_BYTES = 1024 * 1024
LIVE_VIEW_PORT = 8765
LIVE_VIEW_MAX_RATE_HZ = 50.0
LIVE_VIEW_RATE_LIMIT_HZ = 1000.0  # the loop's own rate: beyond it nothing is left to decimate
TOPICS_PARAMETER = 'topics'


@dataclass(frozen=True)
class NodeDeclaration:
    """One node executable: its name, module (nodes/<module>.py), role and own parameters.

    ``scenario_keys``: it also declares every scenario key; ``rt_priority``: it takes
    ``--rt-priority N`` (nodes/realtime.py).
    """

    name: str
    module: str
    role: str
    parameters: tuple[NodeParameter, ...]
    scenario_keys: bool = False
    rt_priority: bool = False

    def parameter(self, name: str) -> NodeParameter:
        """The declaration of parameter ``name``; KeyError when the node has none."""
        for declared in self.parameters:
            if declared.name == name:
                return declared
        raise KeyError(f'{self.name} has no parameter {name!r}')


# ---------------------------------------------------------------- shared declarations


def mode_parameter() -> NodeParameter:
    return parameter(
        'mode',
        LOCKSTEP,
        'lockstep: the plant is the clock (/clock, deterministic); realtime: wall clock at 1/h',
        choices=MODES,
    )


def duration_parameter() -> NodeParameter:
    return parameter(
        'duration_s',
        0.0,
        'Length of the run (s); 0: scenario.duration_s',
        low=0.0,
        note='0: scenario.duration_s',
    )


def count_parameter(name: str, default: int, doc: str) -> NodeParameter:
    """A number of subscribers (or peers) to wait for: integer 0..100."""
    return parameter(name, default, doc, low=0, high=100)


def positive_parameter(name: str, default: float, doc: str) -> NodeParameter:
    """A time, rate or limit: a finite number > 0."""
    return parameter(name, default, doc, low=0.0, low_open=True)


def topic_parameter(name: str, default: str, what: str) -> NodeParameter:
    """A topic-name parameter (absolute or relative ROS name)."""
    return parameter(
        name,
        default,
        f'Topic of {what}',
        allowed='a ROS 2 topic name (letters, digits, _ and /, not empty, no token starting '
        'with a digit)',
        valid=valid_topic_name,
    )


def changes_parameter() -> NodeParameter:
    """``changes_topic``: where a loop node tells the changes of the world it applied."""
    return topic_parameter(
        'changes_topic',
        topics.CHANGES,
        'the changes of the world applied or refused (output; interface/changes.py)',
    )


def frame_id_parameter(name: str, what: str, default: str = WORLD_FRAME) -> NodeParameter:
    """A ``header.frame_id`` parameter (interface/layouts.py: REP 105 name, checked)."""
    return parameter(
        name,
        default,
        f'header.frame_id of {what}',
        allowed=FRAME_ID_ALLOWED,
        valid=lambda value: frame_id_problem(value) is None,
    )


def diagnostics_parameters() -> tuple[NodeParameter, ...]:
    """``diagnostics_topic`` and ``diagnostics_period_s`` (nodes/diagnostics.py)."""
    return (
        topic_parameter(
            'diagnostics_topic',
            topics.DIAGNOSTICS,
            'node health (diagnostic_msgs/DiagnosticArray)',
        ),
        parameter(
            'diagnostics_period_s',
            1.0,
            'Wall time between two node health messages on diagnostics_topic (s, also in '
            'lockstep; the header stamp is the node clock: sim time there); 0: none',
            low=0.0,
            high=DIAGNOSTICS_MAX_PERIOD_S,
            note='0: no diagnostics',
        ),
    )


def served_topics_parameter(verb: str) -> NodeParameter:
    """The ``topics`` list of the recorder and the live view: NAME or NAME:pkg/msg/Type."""
    return topic_list_parameter(
        TOPICS_PARAMETER,
        f'Topics to {verb}: NAME (a topic of docs/ros_interface.md) or NAME:pkg/msg/Type',
        'a non-empty list of NAME or NAME:pkg/msg/Type',
        'the table of docs/ros_interface.md',
    )


def _sign_parameter(name: str, what: str) -> NodeParameter:
    return parameter(
        name,
        1.0,
        f'Multiplies {what} (hardware sign convention)',
        allowed='-1.0 or 1.0',
        valid=lambda value: value in (-1.0, 1.0),
    )


# ----------------------------------------------------------------------------- the nodes

PLANT = NodeDeclaration(
    'plant_simulator',
    'plant_node',
    'the plant simulator',
    (
        mode_parameter(),
        duration_parameter(),
        count_parameter(
            'expected_measurement_subscribers',
            2,
            'Subscribers of the measurement topic to wait for before the first sample '
            '(controller + recorder)',
        ),
        count_parameter(
            'expected_ground_truth_subscribers',
            1,
            'Subscribers of the ground-truth topic to wait for before the first sample (recorder)',
        ),
        count_parameter(
            'expected_clock_subscribers',
            2,
            'Lockstep: subscribers of /clock to wait for before the first sample '
            '(command + recorder)',
        ),
        count_parameter(
            'expected_timing_subscribers',
            1,
            'Realtime: subscribers of the timing topic to wait for before the first sample '
            '(recorder)',
        ),
        positive_parameter(
            'force_timeout_s',
            2.0,
            'Lockstep: wall time to wait for a valid force before the controller counts as '
            'silent (s); sample 0 waits up to discovery_timeout_s',
        ),
        positive_parameter(
            'realtime_force_timeout_s',
            0.05,
            'Realtime: no valid force for this long makes the controller silent (s); before '
            'the first force discovery_timeout_s',
        ),
        parameter(
            'on_silence',
            'stop',
            'A silent controller: stop (end the run, exit status 3) or wait (lockstep: the '
            'simulated time stands still; realtime: fault_force_n is applied) until it is back',
            choices=ON_SILENCE,
        ),
        parameter(
            'fault_force_n',
            0.0,
            'Realtime, on_silence wait: the force applied while the controller is silent (N)',
        ),
        positive_parameter(
            'max_force_n',
            1e5,
            'A valid force beyond this magnitude is not applied and ends the run (exit '
            'status 5) (N)',
        ),
        positive_parameter(
            'max_position_m',
            1e3,
            'A position beyond this magnitude ends the run (exit status 5) (m)',
        ),
        parameter(
            'overload_budget',
            0.05,
            'Realtime: more deadline misses, or more missing forces, than this fraction of the '
            'samples of one budget window ends the run (exit status 4); 1: never',
            low=0.0,
            high=1.0,
        ),
        positive_parameter(
            'budget_window_s', 1.0, 'Realtime: length of the overload budget window (s)'
        ),
        positive_parameter(
            'discovery_timeout_s',
            DISCOVERY_TIMEOUT_S,
            'Wall time from the plant being ready to wait for the expected subscribers, and '
            'for the first force (s); a line every 5 s names what is missing. The default '
            'covers a peer that compiles its numba kernels with an empty cache on a loaded '
            '2-core machine (the controller: ready 58 s after its start, measured) twice over',
        ),
        positive_parameter(
            'deadline_tolerance_s',
            0.0005,
            'Realtime: a sample published later than its deadline plus this is a deadline '
            'miss (s)',
        ),
        positive_parameter(
            'timing_period_s', 1.0, 'Realtime: period of the timing statistics (s)'
        ),
        parameter(
            'progress_period_s',
            5.0,
            'Wall time between progress log lines (samples done, steps/s; realtime: misses) '
            '(s); 0: none',
            low=0.0,
            note='0: no progress lines',
        ),
        parameter(
            'wake_spin_s',
            0.0,
            'Realtime: the last part of the wait for each deadline is spent spinning instead '
            'of sleeping (a sleep ends 50-300 us late on a VM); costs that much CPU per '
            'sample. 0: sleep only (0.1 ms cost 0.1 ms of CPU per sample and gave no lower '
            'jitter on the 2-core VM, bench_ros.py) (s)',
            low=0.0,
            high=0.001,
        ),
        parameter(
            'ground_truth_batch',
            10,
            'Publish the ground truth in bursts of this many samples (one message per sample '
            'still, fewer wake-ups of the recorder); the rest at the end of the run',
            low=1,
            high=100,
        ),
        topic_parameter('measurement_topic', topics.MEASUREMENT, 'measured positions'),
        topic_parameter('ground_truth_topic', topics.GROUND_TRUTH, 'the ground truth'),
        topic_parameter('force_topic', topics.FORCE, 'the control force (input)'),
        topic_parameter('timing_topic', topics.TIMING, 'realtime timing statistics'),
        topic_parameter('events_topic', topics.EVENTS, 'fault events (in and out)'),
        changes_parameter(),
        *diagnostics_parameters(),
        frame_id_parameter(
            'measurement_frame_id', 'the measurement (the positions are along its x axis)'
        ),
        frame_id_parameter(
            'ground_truth_frame_id', 'the ground truth (the positions are along its x axis)'
        ),
    ),
    scenario_keys=True,
    rt_priority=True,
)

CONTROLLER = NodeDeclaration(
    'rcac_controller',
    'controller_node',
    'the controller: RCAC or PID',
    (
        mode_parameter(),
        duration_parameter(),
        _sign_parameter('force_sign', 'the published force'),
        _sign_parameter('measurement_sign', 'the measured positions'),
        parameter(
            'adaptation_publish_period',
            10,
            'Publish the adaptation state every this many samples (and at the last sample)',
            low=1,
            high=1_000_000,
        ),
        count_parameter(
            'expected_force_subscribers',
            2,
            'Subscribers of the force topic to wait for before the first answer '
            '(plant + recorder)',
        ),
        count_parameter(
            'expected_adaptation_subscribers',
            1,
            'Subscribers of the adaptation topic to wait for before the first answer (recorder)',
        ),
        positive_parameter(
            'reference_timeout_s',
            1.0,
            'Lockstep: wall time to wait for r(k) before reporting the command silent (s)',
        ),
        positive_parameter(
            'realtime_reference_timeout_s',
            0.05,
            'Realtime: a command that is not ahead of the measurement (no r(j), j >= k) and '
            'whose newest reference is older than this is silent: no force is published '
            'until one arrives (s)',
        ),
        positive_parameter(
            'measurement_timeout_s',
            5.0,
            'Wall time without a measurement (after the first) before reporting the plant '
            'silent (s)',
        ),
        topic_parameter('measurement_topic', topics.MEASUREMENT, 'measured positions'),
        topic_parameter('reference_topic', topics.REFERENCE, 'the reference r(k)'),
        topic_parameter('force_topic', topics.FORCE, 'the control force (output)'),
        topic_parameter(
            'adaptation_topic', topics.ADAPTATION, 'the controller record (RCAC: theta, trace P)'
        ),
        topic_parameter('events_topic', topics.EVENTS, 'fault events (output)'),
        changes_parameter(),
        *diagnostics_parameters(),
        frame_id_parameter(
            'force_frame_id', 'the force (wrench.force.x along its x axis, on the actuated mass)'
        ),
    ),
    scenario_keys=True,
    rt_priority=True,
)

COMMAND = NodeDeclaration(
    'command_generator',
    'command_node',
    'the command generator',
    (
        mode_parameter(),
        duration_parameter(),
        parameter(
            'lead_samples',
            200,
            'Publish r(k) up to this many samples beyond the last /clock (lockstep) or the '
            'sample due on the wall clock (realtime); below the QoS depth of 1000, and more '
            'than the samples of one publish_period_s',
            low=1,
            high=900,
        ),
        parameter(
            'publish_period_s',
            0.01,
            'Wall time between two bursts of references (s)',
            low=0.0001,
            high=0.1,
        ),
        count_parameter(
            'expected_reference_subscribers',
            2,
            'Subscribers of the reference topic to wait for before the first sample '
            '(controller + recorder)',
        ),
        topic_parameter('reference_topic', topics.REFERENCE, 'the reference r(k)'),
        topic_parameter('events_topic', topics.EVENTS, 'fault events (output)'),
        changes_parameter(),
        frame_id_parameter('reference_frame_id', 'the reference (point.x along its x axis)'),
    ),
    scenario_keys=True,
    rt_priority=True,
)

RECORDER = NodeDeclaration(
    'mcap_recorder',
    'recorder_node',
    'the MCAP recorder',
    (
        parameter(
            'output',
            '',
            'Bag directory to create (DIR/metadata.yaml, DIR/DIR_0.mcap); '
            'empty: rcac_run_<UTC date_time> in the working directory',
            allowed='a path that does not exist yet, or empty',
        ),
        duration_parameter(),
        positive_parameter(
            'publisher_wait_timeout_s',
            10.0,
            'Wall time to wait for a publisher on every topic before logging the missing ones (s)',
        ),
        positive_parameter(
            'drain_timeout_s',
            1.0,
            'On SIGINT / SIGTERM: wall time at most to take the messages already received (s)',
        ),
        parameter('compression', 'zstd', 'MCAP chunk compression', choices=RECORDER_COMPRESSION),
        parameter(
            'chunk_size_bytes',
            RECORDER_CHUNK_SIZE_BYTES,
            'Uncompressed MCAP chunk size (bytes)',
            low=1024,
        ),
        parameter(
            'flush_period_s',
            RECORDER_FLUSH_PERIOD_S,
            'Close the MCAP chunk being filled and write it to the file at least this often '
            '(s): after a SIGKILL the file holds what was received until about this long '
            'before',
            low=0.01,
            high=3600.0,
        ),
        parameter(
            'take_period_s',
            0.01,
            'Wall time between two takes of the messages every topic received meanwhile (s): '
            'the recorder is not woken per message; each topic holds up to its QoS depth '
            '(1000) between takes',
            low=0.001,
            high=0.5,
        ),
        parameter(
            'fsync',
            False,
            'After every flush, wait until the file is on disk (survives a power loss; a disk '
            'write every flush_period_s)',
        ),
        served_topics_parameter('record'),
    ),
    scenario_keys=True,
)

REPLAY = NodeDeclaration(
    'mcap_replay',
    'replay_node',
    'the MCAP player',
    (
        parameter(
            'bag',
            '',
            'The recording: a bag directory, an .mcap file, or the run directory of '
            'run_experiment.sh (its recording/ bag)',
            allowed='an existing path',
            non_empty=True,
        ),
        positive_parameter('rate', 1.0, 'Replay speed: 2.0 is twice as fast as recorded'),
        parameter('as_fast_as_possible', False, 'Ignore the recorded timing'),
        parameter(
            'publish_clock',
            False,
            "Publish /clock from the log times, less the recording's log-time offset",
        ),
        count_parameter(
            'wait_for_subscribers',
            0,
            'Subscribers every replayed topic must have before the start',
        ),
        positive_parameter(
            'subscriber_wait_timeout_s', 30.0, 'Wall time to wait for the subscribers (s)'
        ),
        positive_parameter(
            'ack_timeout_s',
            15.0,
            'Wall time to wait at the end for subscribers to acknowledge (s)',
        ),
        topic_list_parameter(
            TOPICS_PARAMETER,
            'Topics to replay (empty: all recorded topics)',
            'recorded topic names',
            '(all recorded topics)',
        ),
    ),
)

LIVE_VIEW = NodeDeclaration(
    'live_view',
    'live_view_node',
    'the Foxglove live view, optional',
    (
        parameter(
            'host',
            '127.0.0.1',
            'Address the WebSocket server listens on (0.0.0.0: every interface; the server has '
            'no authentication)',
            allowed='a host name or IP address (not empty, no spaces)',
            valid=lambda value: not any(char.isspace() for char in value),
            non_empty=True,
        ),
        parameter(
            'port',
            LIVE_VIEW_PORT,
            'TCP port of the WebSocket server; 0: a free one, logged at start',
            low=0,
            high=65535,
        ),
        parameter(
            'max_rate_hz',
            LIVE_VIEW_MAX_RATE_HZ,
            'Per topic: at most this many messages a second (wall time) to the clients, the '
            'newest at each 1/max_rate_hz s; /rcac/events is never decimated (Hz)',
            low=0.0,
            low_open=True,
            high=LIVE_VIEW_RATE_LIMIT_HZ,
        ),
        served_topics_parameter('serve'),
    ),
)

LOOP_CONTAINER = NodeDeclaration(
    'loop_container',
    'loop_container',
    'plant, controller and command composed in one process',
    (),
    scenario_keys=True,
    rt_priority=True,
)

NODES = (PLANT, CONTROLLER, COMMAND, RECORDER, REPLAY, LIVE_VIEW)
"""The nodes with parameters of their own, in the order of docs/node_parameters.md."""
LOOP_NODES = (PLANT, CONTROLLER, COMMAND)
"""The nodes loop_container composes."""
EXECUTABLES = {declared.name: declared for declared in (*NODES, LOOP_CONTAINER)}
