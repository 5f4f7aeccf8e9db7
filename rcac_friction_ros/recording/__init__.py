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
"""

from ..interface.topics import DEFAULT_TOPIC_NAMES, DEFAULT_TOPICS, TopicSpec
from .integrity import SampleTracker, TopicIntegrity
from .metadata import RecordingError
from .offline import write_result_to_mcap
from .reader import mcap_files, read_raw
from .reconstruct import LoadedRun, load_run, read_run
from .recover import RecoveryReport, recover
from .writer import BagSummary, RunWriter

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
    'mcap_files',
    'read_raw',
    'read_run',
    'recover',
    'write_result_to_mcap',
]
