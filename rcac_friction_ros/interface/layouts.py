"""What the messages of a run hold, beyond their types (docs/ros_interface.md).

- JointState names: ``mass_1`` .. ``mass_N``.
- ``/controller/adaptation`` (std_msgs/Float64MultiArray): data = [k, record...], the
  controller's record (RCAC: trace P, theta_1 .. theta_3nc; PID: its terms), described by
  ``layout.dim``: one dimension per record part, labelled as the record labels say, with
  numbered labels (``theta_1`` .. ``theta_60``) grouped into one dimension (``theta``).
- ``/plant/timing`` (std_msgs/Float64MultiArray, realtime): the values of ``TIMING_FIELDS``.
"""

from __future__ import annotations

import re

SAMPLE_LABEL = 'sample'
TIMING_FIELDS = (  # /plant/timing (realtime): one value each, in this order
    'period_p50_ms',
    'period_p99_ms',
    'period_max_ms',
    'deadline_misses',
    'late_forces',
    'missing_forces',
    'samples',
)
_NUMBERED = re.compile(r'^(.*)_(\d+)$')


def mass_names(n_masses: int) -> list[str]:
    """JointState names of the masses: ``mass_1`` .. ``mass_N``."""
    return [f'mass_{j + 1}' for j in range(n_masses)]


def adaptation_dimensions(record_labels: tuple[str, ...]) -> list[tuple[str, int]]:
    """(label, size) of each consecutive segment of the adaptation data, the sample first."""
    dims: list[tuple[str, int]] = [(SAMPLE_LABEL, 1)]
    previous_group = None
    for label in record_labels:
        match = _NUMBERED.match(label)
        group = match.group(1) if match else None
        if group is not None and group == previous_group:
            name, size = dims[-1]
            dims[-1] = (name, size + 1)
        else:
            dims.append((group if group is not None else label, 1))
        previous_group = group
    return dims


def adaptation_size(record_labels: tuple[str, ...]) -> int:
    """Length of the adaptation data: k and the record."""
    return 1 + len(record_labels)
