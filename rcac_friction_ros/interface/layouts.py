"""What the messages of a run hold, beyond their types (docs/ros_interface.md).

- JointState names: ``mass_1`` .. ``mass_N``.
- ``header.frame_id`` of every stamped message: a node parameter, default ``world``
  (:data:`WORLD_FRAME`, REP 105's fixed frame; the masses move along its x axis, REP 103),
  checked by :func:`frame_id_problem`.
- ``/controller/adaptation`` (std_msgs/Float64MultiArray): data = [k, record...], the
  controller's record (RCAC: trace P, theta_1 .. theta_3nc; PID: its terms), in the order of
  :func:`adaptation_fields`. ``layout``: one dimension (label :data:`FIELD_DIMENSION`, size and
  stride len(data)), ``data_offset`` 0: a plain vector of named fields, ``data[i]`` the i-th
  field (the names are in docs/ros_interface.md and in the recording's ``array_fields``
  metadata record, not in each message).
- ``/plant/timing`` (std_msgs/Float64MultiArray, realtime): the values of ``TIMING_FIELDS``
  (recordings before ``first_missing_sample`` / ``first_late_sample`` have the first
  :data:`TIMING_FIELDS_BEFORE_FIRST_SAMPLES` of them).
"""

from __future__ import annotations

import re

SAMPLE_LABEL = 'sample'
FIELD_DIMENSION = 'field'
"""Label of the one ``layout.dim`` of /controller/adaptation: it indexes the fields."""
WORLD_FRAME = 'world'
"""Default ``header.frame_id`` of every stamped message (REP 105's fixed world frame)."""
MAX_FRAME_ID_LENGTH = 256
"""Longest frame id accepted (characters); tf2 and CDR set no bound, this one keeps a typo or a
pasted file out of every message header."""
TIMING_FIELDS = (  # /plant/timing (realtime): one value each, in this order
    'period_p50_ms',
    'period_p99_ms',
    'period_max_ms',
    'deadline_misses',
    'late_forces',
    'missing_forces',
    'samples',
    'first_missing_sample',  # the sample of the first missing force (its stamp / h); -1: none
    'first_late_sample',  # the sample of the first late force; -1: none
)
TIMING_FIELDS_BEFORE_FIRST_SAMPLES = 7
"""The fields of a /plant/timing message recorded before the first_* samples were added."""
_NUMBERED = re.compile(r'^(.*)_(\d+)$')


def mass_names(n_masses: int) -> list[str]:
    """JointState names of the masses: ``mass_1`` .. ``mass_N``."""
    return [f'mass_{j + 1}' for j in range(n_masses)]


def frame_id_problem(frame_id: str) -> str | None:
    """What is wrong with ``frame_id`` as a ROS frame id, or None when it is valid.

    A frame id here is 1 .. :data:`MAX_FRAME_ID_LENGTH` printable ASCII characters without
    white space, not starting with '/' (tf2 refuses a leading slash; an empty frame id names no
    frame).
    """
    if not isinstance(frame_id, str):
        return f'not a string ({type(frame_id).__name__})'
    if not frame_id:
        return 'empty'
    if len(frame_id) > MAX_FRAME_ID_LENGTH:
        return f'{len(frame_id)} characters long'
    bad = sorted({char for char in frame_id if not ('!' <= char <= '~')})
    if bad:
        return 'holds ' + ', '.join(repr(char) for char in bad)
    if frame_id.startswith('/'):
        return "starts with '/'"
    return None


FRAME_ID_ALLOWED = (
    f'a ROS frame id: 1..{MAX_FRAME_ID_LENGTH} printable ASCII characters, no white space, '
    "not starting with '/' (REP 105, e.g. world)"
)
"""The allowed values of a frame id, in words (parameter descriptors and errors)."""


def adaptation_fields(record_labels: tuple[str, ...]) -> tuple[str, ...]:
    """The names of the adaptation data, in order: ``sample`` (k), then the record labels;
    ``data[i]`` of /controller/adaptation is field i."""
    return (SAMPLE_LABEL, *record_labels)


def adaptation_dimensions(record_labels: tuple[str, ...]) -> list[tuple[str, int, int]]:
    """The ``layout.dim`` of /controller/adaptation as (label, size, stride): one dimension,
    :data:`FIELD_DIMENSION`, over all ``adaptation_size`` values (``data_offset`` 0)."""
    size = adaptation_size(record_labels)
    return [(FIELD_DIMENSION, size, size)]


def adaptation_size(record_labels: tuple[str, ...]) -> int:
    """Length of the adaptation data: k and the record."""
    return 1 + len(record_labels)


def describe_fields(fields: tuple[str, ...]) -> str:
    """``fields`` in a few words, numbered runs shortened: ``sample, covariance_trace,
    theta_1..theta_60``."""
    parts: list[str] = []
    run: list[str] = []

    def close_run() -> None:
        if len(run) > 2:
            parts.append(f'{run[0]}..{run[-1]}')
        else:
            parts.extend(run)
        run.clear()

    previous = None
    for name in fields:
        match = _NUMBERED.match(name)
        here = (match.group(1), int(match.group(2))) if match else None
        continues = here is not None and previous is not None and here[0] == previous[0]
        if not (continues and here[1] == previous[1] + 1):
            close_run()
        if here is None:
            parts.append(name)
        else:
            run.append(name)
        previous = here
    close_run()
    return ', '.join(parts)
