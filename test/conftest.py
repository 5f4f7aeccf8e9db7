"""Isolation for tests that start ROS 2 participants: own domains, localhost discovery only.

Every test that starts nodes takes a ROS domain ID of its own (:func:`allocate_domain_id`:
locked per ID, so neither two pytest-xdist workers nor two pytest runs on one machine share a
domain: shared domains cross-talk, a publisher of one test reaching another's nodes).
The ``ros`` fixture gives a test node subprocesses and an in-test graph on such a domain.
"""

import collections
import fcntl
import os

import pytest

pytest_plugins = ['null_device_check', 'dispatch_pass']

DOMAINS = range(1, 102)  # ROS_DOMAIN_ID values whose ports are safe on Linux
HELD_PER_WORKER = 4  # a test uses up to this many domains at once; older locks are released
LOCK_DIR = '/tmp'


def _worker_index() -> int:
    worker = os.environ.get('PYTEST_XDIST_WORKER', 'gw0')
    return int(worker[2:]) if worker[2:].isdigit() else 0


_held: collections.deque = collections.deque()  # (domain, open lock file) of this worker
_next_candidate = 1 + (_worker_index() % 4) * 25


def allocate_domain_id() -> int:
    """A ROS domain ID no other test uses now, in this session or in another one on the
    machine (several pytest runs at once): each ID is held by an exclusive lock file under
    /tmp while a test may still use it (the worker's last HELD_PER_WORKER IDs)."""
    global _next_candidate
    for _ in DOMAINS:
        domain = _next_candidate
        _next_candidate = domain % len(DOMAINS) + 1
        lock = open(os.path.join(LOCK_DIR, f'rcac_friction_ros_domain_{domain}.lock'), 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        _held.append((domain, lock))
        while len(_held) > HELD_PER_WORKER:
            _held.popleft()[1].close()  # closing releases the lock
        return domain
    raise RuntimeError('no free ROS domain ID: every one of 1..101 is locked by a test run')


allocate_domain_id()
_OWN_DOMAIN = _held.popleft()  # this process's own domain: its lock is kept for the session
os.environ['ROS_DOMAIN_ID'] = str(_OWN_DOMAIN[0])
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
