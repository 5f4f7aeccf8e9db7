"""The session's null-device check (null_device_check.py) fails a run that breaks the device."""

import os
import stat
import subprocess
import sys
import textwrap
from pathlib import Path

HERE = Path(__file__).parent


def _session(tmp_path, device, body: str) -> subprocess.CompletedProcess:
    """A pytest run of two modules (the second given by ``body``) with the plugin watching
    ``device`` instead of /dev/null."""
    suite = tmp_path / 'suite'
    suite.mkdir()
    (suite / 'test_first.py').write_text('def test_nothing():\n    pass\n')
    (suite / 'test_second.py').write_text(textwrap.dedent(body))
    (suite / 'pytest.ini').write_text('[pytest]\n')
    environ = {**os.environ, 'RCAC_TEST_NULL_DEVICE': str(device), 'PYTHONPATH': str(HERE)}
    return subprocess.run(
        [
            sys.executable,
            '-m',
            'pytest',
            '-p',
            'null_device_check',
            '-p',
            'no:cacheprovider',
            '-q',
            str(suite),
            '-c',
            str(suite / 'pytest.ini'),
        ],
        env=environ,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def test_a_session_that_replaces_the_device_fails_naming_the_module(tmp_path, char_device):
    done = _session(
        tmp_path,
        char_device,
        f"""
        import os

        def test_replaces_the_device():
            with open({str(char_device)!r} + '.tmp', 'w') as stream:
                stream.write('{{}}')
            os.replace({str(char_device)!r} + '.tmp', {str(char_device)!r})
        """,
    )
    assert done.returncode == 1, done.stdout + done.stderr
    assert '2 passed' in done.stdout
    assert f'{char_device} is no longer a character device: first seen after ' in done.stdout
    assert 'test_second.py' in done.stdout.split('first seen after ', 1)[1].split('\n')[0]
    assert 'made it again (mknod c 1 3, mode 0666)' in done.stdout
    assert stat.S_ISCHR(os.lstat(char_device).st_mode)


def test_a_session_that_leaves_the_device_alone_passes(tmp_path, char_device):
    done = _session(tmp_path, char_device, 'def test_quiet():\n    pass\n')
    assert done.returncode == 0, done.stdout + done.stderr
    assert 'no longer a character device' not in done.stdout
