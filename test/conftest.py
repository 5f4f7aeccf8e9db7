"""Isolation for tests that start ROS 2 participants: own domains, localhost discovery only.

pytest-xdist workers (gw0, gw1, ...) get disjoint blocks of ROS domain IDs, and every test that
starts nodes takes the next ID of its worker's block, so no two tests running at the same time
share a domain (shared domains cross-talk: a publisher of one test reaching another's nodes).
The ``ros`` fixture gives a test node subprocesses and an in-test graph on such a domain.
"""

import itertools
import os

import pytest

DOMAINS_PER_WORKER = 24  # tests of one worker cycle through its block; 4 workers fit in 1..101


def _worker_index() -> int:
    worker = os.environ.get('PYTEST_XDIST_WORKER', 'gw0')
    return int(worker[2:]) if worker[2:].isdigit() else 0


_BLOCK_START = 1 + (_worker_index() % 4) * DOMAINS_PER_WORKER
_NEXT = itertools.cycle(range(_BLOCK_START + 1, _BLOCK_START + DOMAINS_PER_WORKER))


def allocate_domain_id() -> int:
    """The next free ROS domain ID of this worker (the block's first ID is the process's own)."""
    return next(_NEXT)


os.environ['ROS_DOMAIN_ID'] = str(_BLOCK_START)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault(
    'ROS_LOG_DIR', os.path.join('/tmp', f'rcac_friction_ros_test_logs_{os.getpid()}')
)


@pytest.fixture
def ros(tmp_path):
    """(launcher, graph) of test/ros_harness.py on a fresh domain; every child is stopped
    afterwards, its log printed (pytest shows it when the test fails)."""
    from ros_harness import Graph, Launcher  # it imports this module: not at the top

    domain_id = allocate_domain_id()
    launcher = Launcher(tmp_path, domain_id)
    graph = Graph(domain_id)
    try:
        yield launcher, graph
    finally:
        try:
            launcher.report()
            launcher.stop_all()
        finally:
            graph.close()
