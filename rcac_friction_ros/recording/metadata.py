"""What a run's MCAP file says about itself: metadata record names, scenario (de)serialisation.

Records (MCAP metadata records, string -> string maps):

- ``rcac_friction_ros``: ``package``, ``package_version``, ``start_time_ns`` (wall clock, ns
  since the epoch), ``start_time`` (ISO 8601, UTC), ``clock`` (``ros``, ``sim`` or ``offline``),
  ``writer``, ``scenario_name``, ``sample_period_s``, ``scenario_yaml`` (the scenario as a ROS 2
  parameter file, :func:`~rcac_friction_ros.scenarios.scenario_yaml`). Written first.
- ``scenario``: every flat scenario parameter (``plant.masses_kg`` ...) -> its value as JSON.
  :func:`scenario_from_record` rebuilds the Scenario from it.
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
from datetime import UTC, datetime

from .. import __version__
from ..core.config import Scenario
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


__all__ = [
    'INFO_RECORD',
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
    'info_record',
    'scenario_from_record',
    'scenario_record',
]
