"""A pytest plugin: the run fails if the null device stops being a character device.

Tests run as root here, and a writer that renames a file over its target turns the machine's
``/dev/null`` into a regular file (every later ``> /dev/null`` on the machine then writes into
it). After each test the plugin checks the device (one ``stat``); the first test after which
it is no longer a character device is remembered, and at the end of the session the run
fails with a line naming that test's module and the module that ran last. The device is then
made again (``mknod c 1 3``, mode 0666) where that is permitted, so the machine is usable.

Loaded by ``conftest.py``; ``RCAC_TEST_NULL_DEVICE`` names another device to watch (the
plugin's own test uses a private one).
"""

from __future__ import annotations

import os
import stat

import pytest

NULL_MAJOR, NULL_MINOR = 1, 3


def watched_path() -> str:
    return os.environ.get('RCAC_TEST_NULL_DEVICE', '/dev/null')


def is_character_device(path: str) -> bool:
    try:
        return stat.S_ISCHR(os.lstat(path).st_mode)
    except OSError:
        return False


class NullDeviceWatch:
    def __init__(self):
        self.path = watched_path()
        self.healthy_at_start = is_character_device(self.path)
        self.first_broken_by = ''
        self.last_module = ''

    @pytest.hookimpl(trylast=True)
    def pytest_runtest_logreport(self, report):
        """In the controller (and in each xdist worker): every test's teardown report."""
        if report.when != 'teardown':
            return
        self.last_module = report.nodeid.split('::')[0]
        if not self.first_broken_by and self.healthy_at_start:
            if not is_character_device(self.path):
                self.first_broken_by = report.nodeid

    @pytest.hookimpl(tryfirst=True)
    def pytest_sessionfinish(self, session):
        if not self.healthy_at_start or is_character_device(self.path):
            return
        culprit = self.first_broken_by.split('::')[0] or self.last_module
        message = (
            f'{self.path} is no longer a character device: first seen after {culprit} '
            f'(the last module to run was {self.last_module or "none"}); ' + _restore(self.path)
        )
        terminal = session.config.pluginmanager.get_plugin('terminalreporter')
        if terminal is not None:
            terminal.write_line(f'ERROR: {message}', red=True, bold=True)
        else:
            print(f'ERROR: {message}')
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def _restore(path: str) -> str:
    try:
        os.unlink(path)
        os.mknod(path, 0o666 | stat.S_IFCHR, os.makedev(NULL_MAJOR, NULL_MINOR))
        os.chmod(path, 0o666)
    except OSError as error:
        return f'could not make it again ({error.strerror}): mknod -m 666 {path} c 1 3'
    return 'made it again (mknod c 1 3, mode 0666)'


def pytest_configure(config):
    if not hasattr(config, 'workerinput'):  # the controller sees every worker's reports
        config.pluginmanager.register(NullDeviceWatch(), 'rcac_null_device_watch')
