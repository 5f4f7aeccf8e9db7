"""What a run's MCAP file says about itself: metadata record names, scenario (de)serialisation.

Records (MCAP metadata records, string -> string maps):

- ``rcac_friction_ros``: ``package``, ``package_version``, ``start_time_ns`` (wall clock, ns
  since the epoch), ``start_time`` (ISO 8601, UTC), ``clock`` (``ros``, ``sim`` or ``offline``),
  ``writer``, ``scenario_name``, ``sample_period_s``, ``scenario_yaml`` (the scenario as a ROS 2
  parameter file, :func:`~rcac_friction_ros.scenarios.scenario_yaml`). Written first.
- ``scenario``: every flat scenario parameter (``plant.masses_kg`` ...) -> its value as JSON.
  :func:`scenario_from_record` rebuilds the Scenario from it.
- ``log_time`` (before the first message): ``offset_ns``, the constant added to every log
  and publish time (a lockstep recorder: the wall clock, ns since the epoch, at its first
  message, so a bag of sim times k h starts at the run's date on a timeline; 0 when the log
  times are wall-clock receive times already), ``offset_time`` (ISO 8601, UTC), ``origin``
  (what the offset is), ``log_time`` (what a log time is: in lockstep offset + the message's
  stamp k h, the receive time being its publish time). Header stamps are never offset. A
  recording without it (older ones) has offset 0.
- ``array_fields``: per std_msgs/Float64MultiArray topic, the JSON list of its field names,
  ``data[i]`` being field i (``/controller/adaptation``: ``sample``, then the controller's
  record labels; ``/plant/timing``: interface/layouts.py ``TIMING_FIELDS``).
- ``recording_summary`` (at the end): per-topic message counts and sample gaps as JSON,
  ``finished`` = ``true``.
- ``run_result`` (optional): ``held_samples``, ``stopped_early`` of an offline run.
- ``recovery`` (a bag ``rcac-recover`` wrote): ``recovered`` = ``true``, ``source`` (the file
  read), ``source_state`` (``unfinished``, ``summary_damaged``, ``damaged``), ``problem``,
  ``messages`` (recovered), ``source_bytes``, ``read_bytes`` (up to where it was intact),
  ``skipped_chunks``, ``orphan_messages``, ``recovered_time_ns``, ``tool``.
- ``rosbag2``: ``serialized_metadata``, the bag's metadata in rosbag2's YAML (version 9), which
  ``ros2 bag info FILE.mcap`` reads.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from datetime import UTC, datetime

import yaml

from .. import __version__
from ..core.config import Scenario
from ..interface.layouts import TIMING_FIELDS, adaptation_fields
from ..interface.topics import ADAPTATION, TIMING
from ..scenarios import (
    ScenarioError,
    scenario_from_parameters,
    scenario_to_parameters,
    scenario_yaml,
)

PACKAGE = 'rcac_friction_ros'
INFO_RECORD = PACKAGE
SCENARIO_RECORD = 'scenario'
SUMMARY_RECORD = 'recording_summary'
LOG_TIME_RECORD = 'log_time'
ARRAY_FIELDS_RECORD = 'array_fields'
LOG_TIME_OFFSET_KEY = f'{PACKAGE}.log_time_offset_ns'
"""metadata.yaml ``custom_data`` key of the log-time offset (as in the ``log_time`` record)."""
RESULT_RECORD = 'run_result'
RECOVERY_RECORD = 'recovery'
ROSBAG2_RECORD = 'rosbag2'

PROFILE = 'ros2'
MESSAGE_ENCODING = 'cdr'
SCHEMA_ENCODING = 'ros2msg'
ROSBAG2_VERSION = 9  # rosbag2 metadata version of ROS 2 Jazzy
ROS_DISTRO = 'jazzy'


class RecordingError(ValueError):
    """A file or directory that is not a readable run recording; the message says why."""


OFFERED_QOS_KEY = 'offered_qos_profiles'  # a channel's metadata: its publishers' QoS, YAML


def offered_qos_profiles(channel_metadata: Mapping[str, str]) -> tuple[dict, ...]:
    """The QoS profiles a channel's metadata offers; none when the YAML is unreadable."""
    try:
        profiles = yaml.safe_load(channel_metadata.get(OFFERED_QOS_KEY, '') or '[]')
    except (yaml.YAMLError, RecursionError, ValueError):
        return ()
    if not isinstance(profiles, list):
        return ()
    return tuple(profile for profile in profiles if isinstance(profile, dict))


def scenario_record(scenario: Scenario) -> dict[str, str]:
    """The ``scenario`` record: dotted parameter name -> JSON of its value."""
    return {key: json.dumps(value) for key, value in scenario_to_parameters(scenario).items()}


def scenario_from_record(record: dict[str, str], source: str) -> Scenario:
    """Inverse of :func:`scenario_record`.

    Raises
    ------
    RecordingError
        If a value is not JSON or the parameters do not make a valid scenario.
    """
    try:
        params = {key: json.loads(value) for key, value in record.items()}
    except (ValueError, RecursionError) as error:  # JSONDecodeError is a ValueError
        raise RecordingError(f'{source}: scenario record is not JSON: {error}') from error
    try:
        return scenario_from_parameters(params, f'{source} (scenario record)')
    except ScenarioError as error:
        raise RecordingError(str(error)) from error


def info_record(
    scenario: Scenario | None, *, writer: str, clock: str, start_time_ns: int
) -> dict[str, str]:
    """The ``rcac_friction_ros`` record (see the module docstring)."""
    start = datetime.fromtimestamp(start_time_ns / 1e9, tz=UTC)
    record = {
        'package': PACKAGE,
        'package_version': __version__,
        'start_time_ns': str(int(start_time_ns)),
        'start_time': start.isoformat(timespec='microseconds'),
        'clock': clock,
        'writer': writer,
    }
    if scenario is not None:
        record.update(
            scenario_name=scenario.name,
            sample_period_s=repr(scenario.plant.sample_period_s),
            scenario_yaml=scenario_yaml(scenario),
        )
    return record


def log_time_record(offset_ns: int, origin: str, *, stamped: bool = False) -> dict[str, str]:
    """The ``log_time`` record (see the module docstring) of a log-time offset; ``stamped``:
    stamped messages of the run are logged at their stamps (recording/writer.py)."""
    when = datetime.fromtimestamp(offset_ns / 1e9, tz=UTC).isoformat(timespec='microseconds')
    if stamped:
        meaning = (
            'offset_ns + the header stamp (k h) of a stamped message of the run (/clock: its '
            'time), else offset_ns + the receive time on the writer clock; publish time: '
            'offset_ns + the receive time'
        )
    else:
        meaning = 'offset_ns + the receive time on the writer clock; publish time alike'
    return {
        'offset_ns': str(int(offset_ns)),
        'offset_time': when,
        'origin': origin,
        'log_time': meaning + ' (ns); header stamps are the sample times k h, never offset',
    }


def log_time_offset_ns(metadata: dict[str, dict[str, str]]) -> int:
    """The log-time offset of a recording's metadata records (name -> record); 0 without a
    ``log_time`` record or with an unreadable one (a recording written before it existed).

    Subtract it from a log time to get the receive time on the writer's clock (in lockstep the
    sim time of the last /clock, k h)."""
    text = metadata.get(LOG_TIME_RECORD, {}).get('offset_ns', '0')
    try:
        return int(text)
    except ValueError:
        return 0


def array_fields_record(record_labels: tuple[str, ...], topics) -> dict[str, str]:
    """The ``array_fields`` record of the Float64MultiArray topics among ``topics`` (names):
    topic -> the JSON list of its data's field names (``record_labels``: the controller's)."""
    fields = {ADAPTATION: adaptation_fields(record_labels), TIMING: TIMING_FIELDS}
    return {topic: json.dumps(list(fields[topic])) for topic in fields if topic in set(topics)}


__all__ = [
    'ARRAY_FIELDS_RECORD',
    'INFO_RECORD',
    'LOG_TIME_OFFSET_KEY',
    'LOG_TIME_RECORD',
    'MESSAGE_ENCODING',
    'PROFILE',
    'RECOVERY_RECORD',
    'RESULT_RECORD',
    'ROSBAG2_RECORD',
    'ROSBAG2_VERSION',
    'SCENARIO_RECORD',
    'SCHEMA_ENCODING',
    'SUMMARY_RECORD',
    'RecordingError',
    'array_fields_record',
    'info_record',
    'log_time_offset_ns',
    'log_time_record',
    'scenario_from_record',
    'scenario_record',
]
