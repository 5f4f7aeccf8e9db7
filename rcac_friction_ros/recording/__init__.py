"""Run recordings: rosbag2-compatible MCAP bags of the run's topics, and reading them back.

ROS-free (``mcap`` and ``rosbags`` only), so recordings can be analysed without ROS 2:

- :class:`RunWriter`: a bag directory (``DIR/metadata.yaml`` + ``DIR/DIR_0.mcap``) or a bare
  ``.mcap`` file, with an explicit lifecycle (``open``, ``add_topic``, ``write``, ``finish``).
- :func:`write_result_to_mcap`: an offline SimulationResult as the topics the nodes publish.
- :func:`read_run` / :func:`load_run`: the SimulationResult of a recording, rebuilt from the
  header stamps, with per-topic gaps and the bad messages dropped by reason; a recording cut
  short (a killed recorder) is read as far as it is intact.
- :func:`recover`: an unfinished or damaged recording rewritten as a complete bag
  (``rcac-recover``).

The names are loaded on first use (PEP 562 ``__getattr__``): the recorder and the replay node
import only the modules they use (not the offline writer, which loads the engine, nor the
reconstruction and recovery), before they are ready (bench/bench_startup.py).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy_names import lazy_names

if TYPE_CHECKING:  # what the lazy names are, for type checkers and editors
    from ..interface.topics import DEFAULT_TOPIC_NAMES, DEFAULT_TOPICS, TopicSpec
    from .integrity import SampleTracker, TopicIntegrity
    from .metadata import RecordingError
    from .offline import write_result_to_mcap
    from .reader import locate_recording, mcap_files, read_raw
    from .reconstruct import LoadedRun, load_run, read_run
    from .recover import RecoveryReport, recover
    from .writer import BagSummary, RunWriter

_MODULE_OF = {
    'DEFAULT_TOPICS': '..interface.topics',
    'DEFAULT_TOPIC_NAMES': '..interface.topics',
    'TopicSpec': '..interface.topics',
    'SampleTracker': '.integrity',
    'TopicIntegrity': '.integrity',
    'RecordingError': '.metadata',
    'write_result_to_mcap': '.offline',
    'locate_recording': '.reader',
    'mcap_files': '.reader',
    'read_raw': '.reader',
    'LoadedRun': '.reconstruct',
    'load_run': '.reconstruct',
    'read_run': '.reconstruct',
    'RecoveryReport': '.recover',
    'recover': '.recover',
    'BagSummary': '.writer',
    'RunWriter': '.writer',
}

__all__ = [
    'DEFAULT_TOPICS',
    'DEFAULT_TOPIC_NAMES',
    'BagSummary',
    'LoadedRun',
    'RecordingError',
    'RecoveryReport',
    'RunWriter',
    'SampleTracker',
    'TopicIntegrity',
    'TopicSpec',
    'load_run',
    'locate_recording',
    'mcap_files',
    'read_raw',
    'read_run',
    'recover',
    'write_result_to_mcap',
]


__getattr__, __dir__ = lazy_names(__name__, _MODULE_OF)
