"""Isolation for tests that start ROS 2 participants: own domains, localhost discovery only.

Every test that starts nodes takes a ROS domain ID of its own (:func:`allocate_domain_id`:
locked per ID, so neither two pytest-xdist workers nor two pytest runs on one machine share a
domain: shared domains cross-talk, a publisher of one test reaching another's nodes).
The ``ros`` fixture gives a test node subprocesses and an in-test graph on such a domain.
"""

import collections
import fcntl
import os
import stat
import threading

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


@pytest.fixture
def char_device(tmp_path_factory):
    """A private null device (``mknod c 1 3``) in a directory of its own: no test writes to
    or through the machine's /dev/null (test/null_device_check.py watches it)."""
    path = tmp_path_factory.mktemp('devices') / 'null'
    try:
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except PermissionError:
        pytest.skip('mknod needs CAP_MKNOD (root): no private device')
    return path


class FifoReader:
    """A named pipe with a reader thread: what was written into it, once the writer closed."""

    def __init__(self, path):
        self.path = path
        os.mkfifo(path)
        self._chunks: list[bytes] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        with open(self.path, 'rb') as stream:  # blocks until a writer opens the pipe
            self._chunks.append(stream.read())

    def received(self, timeout_s: float = 60.0) -> bytes:
        self._thread.join(timeout_s)
        assert not self._thread.is_alive(), f'nothing closed {self.path}'
        return b''.join(self._chunks)

    def release(self):
        """Unblock a reader nobody wrote to (a writer refused the path)."""
        if self._thread.is_alive():
            with open(self.path, 'wb'):
                pass
            self._thread.join(5.0)


@pytest.fixture
def fifo(tmp_path_factory):
    """A named pipe in a directory of its own, read by a thread (:class:`FifoReader`)."""
    reader = FifoReader(tmp_path_factory.mktemp('fifos') / 'pipe')
    yield reader
    reader.release()
