"""Exit statuses of the nodes, the CLIs and scripts/run_experiment.sh (docs/ros_interface.md,
fault table). One table, so a shell script or a supervisor can tell the faults apart.
"""

from __future__ import annotations

OK = 0
FAILURE = 1  # bad node parameters, discovery timeout, an unexpected error
USAGE = 2  # CLI: a bad argument or file (one line on stderr, nothing written)
PEER_LOST = 3  # a peer the node needs went silent (lockstep: no force; the command silent)
OVERLOAD = 4  # realtime: deadline misses or late forces beyond the budget
DIVERGED = 5  # |u| or |q| beyond the configured bounds
RECORDING_INCOMPLETE = 6  # the recorder lost messages, or its file had to be recovered
NODE_DIED = 7  # run_experiment.sh: a node exited before the plant finished

SIGNAL_BASE = 128  # shells report death by signal N as 128 + N (SIGHUP 129, SIGINT 130, ...)

MEANING = {
    OK: 'ok',
    FAILURE: 'failure (parameters, discovery timeout, unexpected error)',
    USAGE: 'bad argument or file',
    PEER_LOST: 'a peer went silent',
    OVERLOAD: 'realtime overload',
    DIVERGED: 'diverged',
    RECORDING_INCOMPLETE: 'recording incomplete',
    NODE_DIED: 'a node died',
}
