"""output_files: what writing a path does to what is there (docstring of the module)."""

import os
import shutil
import socket
import stat
import tempfile
from pathlib import Path

import pytest

from rcac_friction_ros.output_files import (
    NEW,
    REGULAR,
    STREAM,
    OutputPathError,
    check_output_path,
    staged_output,
    write_output,
)
from rcac_friction_ros.recording import RecordingError, RunWriter


def _is_char_device(path) -> bool:
    return stat.S_ISCHR(os.lstat(path).st_mode)


def test_a_new_file_is_created_with_the_umask_mode(tmp_path):
    target = tmp_path / 'new.json'
    assert check_output_path(target).kind == NEW
    umask = os.umask(0o027)
    try:
        write_output(target, 'text\n')
    finally:
        os.umask(umask)
    assert target.read_text() == 'text\n'
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ['new.json']  # no temporary left


def test_a_regular_file_is_replaced_whole_and_keeps_its_mode(tmp_path):
    target = tmp_path / 'old.json'
    target.write_text('old')
    target.chmod(0o600)
    inode = target.stat().st_ino
    assert check_output_path(target).kind == REGULAR
    write_output(target, b'new')
    assert target.read_bytes() == b'new'
    assert stat.S_IMODE(target.stat().st_mode) == 0o600
    assert target.stat().st_ino != inode  # renamed over, not written in place


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / 'keep.txt'
    target.write_text('kept')
    with pytest.raises(RuntimeError), staged_output(target) as staged:
        staged.write_text('half')
        raise RuntimeError('the writer failed')
    assert target.read_text() == 'kept'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['keep.txt']


def test_a_character_device_is_written_in_place_and_stays_a_device(char_device):
    assert check_output_path(char_device).kind == STREAM
    write_output(char_device, 'dropped\n' * 1000)
    assert _is_char_device(char_device)
    assert sorted(p.name for p in char_device.parent.iterdir()) == ['null']


def test_a_fifo_receives_the_content_and_stays_a_fifo(fifo):
    with staged_output(fifo.path) as staged:
        staged.write_bytes(b'through the pipe')
    assert fifo.received() == b'through the pipe'
    assert stat.S_ISFIFO(os.lstat(fifo.path).st_mode)


def test_a_symlink_to_a_file_is_written_through_and_stays_a_link(tmp_path):
    real = tmp_path / 'real.json'
    real.write_text('old')
    link = tmp_path / 'link.json'
    link.symlink_to(real)
    write_output(link, 'new')
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert real.read_text() == 'new'


def test_a_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / 'link.json'
    link.symlink_to(tmp_path / 'made.json')
    write_output(link, 'made')
    assert link.is_symlink() and (tmp_path / 'made.json').read_text() == 'made'


def test_a_symlink_to_a_device_writes_into_the_device(char_device, tmp_path):
    link = tmp_path / 'out.json'
    link.symlink_to(char_device)
    write_output(link, 'dropped')
    assert link.is_symlink() and _is_char_device(char_device)


@pytest.mark.parametrize('kind', ['directory', 'block device', 'socket'])
def test_what_is_not_a_file_is_refused_before_any_work(kind, tmp_path, request):
    target = tmp_path / 'target'
    if kind == 'directory':
        target.mkdir()
    elif kind == 'block device':
        try:
            os.mknod(target, 0o600 | stat.S_IFBLK, os.makedev(7, 0))
        except PermissionError:
            pytest.skip('mknod needs CAP_MKNOD (root)')
    else:  # a short path: AF_UNIX names are limited to 107 bytes
        target = Path(tempfile.mkdtemp(prefix='rcac_sock_')) / 's'
        listener = socket.socket(socket.AF_UNIX)
        listener.bind(str(target))
        request.addfinalizer(lambda: (listener.close(), shutil.rmtree(target.parent)))
    with pytest.raises(OutputPathError, match=f'--json {target}: a {kind}'):
        check_output_path(target, '--json')
    with pytest.raises(OutputPathError):
        write_output(target, 'x')
    assert os.path.lexists(target) and not target.is_file()


def test_a_missing_directory_is_named(tmp_path):
    with pytest.raises(OutputPathError, match='directory .*missing does not exist'):
        check_output_path(tmp_path / 'missing' / 'x.json')


def test_the_recorders_writer_never_replaces_a_device_fifo_or_link(tmp_path, char_device, fifo):
    """A bag directory must be new or empty and an MCAP file is created exclusively: a
    device, a FIFO or a dangling link at the path is refused and left as it is."""
    dangling = tmp_path / 'bag'
    dangling.symlink_to(tmp_path / 'nowhere')
    for path, message in (
        (char_device, 'exists already: allowed a new directory'),
        (fifo.path, 'exists already: allowed a new directory'),
        (dangling, 'exists already: allowed a new directory'),
    ):
        with pytest.raises(RecordingError, match=message):
            RunWriter(path).open()
    bare = tmp_path / 'run.mcap'
    bare.symlink_to(char_device)
    with pytest.raises(RecordingError, match='cannot create: File exists'):
        RunWriter(bare).open()
    assert _is_char_device(char_device) and stat.S_ISFIFO(os.lstat(fifo.path).st_mode)
    assert dangling.is_symlink() and bare.is_symlink() and not (tmp_path / 'nowhere').exists()


def test_a_descriptor_path_is_written_through_the_descriptor_without_truncating(tmp_path):
    """/dev/fd/N (like /dev/stdout) is this process's own open file: written at its offset,
    never truncated or renamed over."""
    log = tmp_path / 'log.txt'
    with open(log, 'w') as stream:
        stream.write('before\n')
        stream.flush()
        inode = os.fstat(stream.fileno()).st_ino
        target = f'/dev/fd/{stream.fileno()}'
        assert check_output_path(target).kind == STREAM
        write_output(target, 'json\n')
        stream.write('after\n')
    assert log.read_text() == 'before\njson\nafter\n' and log.stat().st_ino == inode
