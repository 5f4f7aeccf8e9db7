"""Writing an output file without replacing what the package does not own.

Every file a tool writes on request (``rcac-sim --json/--plot``, ``rcac-analyze --json/--plot``,
``rcac-friction --output/--plot``, ``rcac-sweep``'s tables and plots, ``rcac-recover
--in-place``, ``dump_scenario``) goes through this module. What happens depends on what the
path is *now*:

- **a new path or a regular file**: the content is written to a temporary file in the same
  directory and renamed over the path, so a reader sees the old file or the new one, never a
  part of either. A replaced file keeps its permission bits; a new one gets ``0666 & ~umask``.
- **a character device or a FIFO** (``/dev/null``, a terminal, a named pipe), and anything
  named under ``/dev/`` or ``/proc/``: written in place, never renamed over or truncated.
  ``/dev/stdout``, ``/dev/stderr`` and ``/dev/fd/N`` are this process's own descriptors and
  are written through them (``--json /dev/stdout > run.txt`` puts the JSON after the table);
  anything else is opened for appending. The device stays a device; a FIFO blocks until a
  reader opens it.
- **a symlink**: written through, never replaced: the link stays, and what it points to is
  treated by these rules (a link to a regular file replaces that file atomically, a dangling
  link creates its target, a link to ``/dev/null`` writes into the device).
- **anything else** (a directory, a block device, a socket): refused with
  :class:`OutputPathError`, before any work when the caller checks first
  (:func:`check_output_path`).

Standard library only: the CLIs check their outputs before they import numpy.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

REGULAR = 'regular file'
NEW = 'new file'
STREAM = 'stream'  # a character device, a FIFO, or a path under /dev or /proc: in place
_OPEN_FILE_ROOTS = ('/dev/', '/proc/')  # /dev/stdout, /proc/self/fd/1: whatever is open there
_STANDARD_STREAMS = {'/dev/stdout': 1, '/dev/stderr': 2}
_COPY_CHUNK_BYTES = 1 << 20


class OutputPathError(ValueError):
    """An output path that cannot be written; the message names the path and the reason."""


@dataclass(frozen=True)
class OutputTarget:
    """Where an output goes: ``path`` as given, ``resolved`` the file to rename over (every
    symlink followed; a ``STREAM`` is opened by ``path`` itself, so there it is ``path``),
    ``kind`` one of ``NEW``, ``REGULAR``, ``STREAM``."""

    path: Path
    resolved: Path
    kind: str


def _kind_of(mode: int) -> str | None:
    if stat.S_ISREG(mode):
        return REGULAR
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return STREAM
    return None


_REFUSED = {
    stat.S_IFDIR: 'a directory: allowed a file name',
    stat.S_IFBLK: 'a block device: not written (allowed a file, a character device or a FIFO)',
    stat.S_IFSOCK: 'a socket: not written (allowed a file, a character device or a FIFO)',
}


def check_output_path(path: str | os.PathLike, option: str = '') -> OutputTarget:
    """What writing ``path`` would do, checked before any work.

    ``option`` (e.g. ``'--json'``) starts the error message, so it names what the user typed.

    Raises
    ------
    OutputPathError
        If the path is a directory, a block device or a socket, or a new file's directory is
        missing or not writable.
    """
    path = Path(path)
    where = f'{option} {path}' if option else str(path)
    try:
        mode = os.stat(path).st_mode  # through symlinks, /proc's links to open files too
    except FileNotFoundError:
        mode = None
    except OSError as error:
        raise OutputPathError(f'{where}: cannot check: {error.strerror}') from None
    if mode is not None:
        kind = _kind_of(mode)
        if kind is None:
            reason = _REFUSED.get(stat.S_IFMT(mode), 'not a file: not written')
            raise OutputPathError(f'{where}: {reason}')
        if kind == STREAM or os.path.abspath(path).startswith(_OPEN_FILE_ROOTS):
            return OutputTarget(path, path, STREAM)  # opened by the name given
    resolved = Path(os.path.realpath(path))
    directory = resolved.parent
    if not directory.is_dir():
        raise OutputPathError(f'{where}: directory {directory} does not exist')
    if not os.access(directory, os.W_OK | os.X_OK):
        raise OutputPathError(f'{where}: directory {directory} is not writable')
    return OutputTarget(path, resolved, REGULAR if mode is not None else NEW)


def _new_file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextmanager
def staged_output(path: str | os.PathLike, option: str = '') -> Iterator[Path]:
    """A temporary file to write the output of ``path`` into, published on a clean exit.

    For a regular file or a new path the temporary lies beside the target and is renamed over
    it; for a character device or a FIFO it lies in the temporary directory and its bytes are
    then written into the device. The temporary keeps the target's suffix (matplotlib picks
    the format from it). On an exception nothing is published and the temporary is removed.
    Several outputs published together: nest the contexts (``contextlib.ExitStack``): a
    failure in any write publishes none of them.
    """
    target = check_output_path(path, option)
    stream = target.kind == STREAM
    suffix = target.path.suffix
    try:
        descriptor, name = tempfile.mkstemp(
            prefix=f'.{target.resolved.name}.',
            suffix=f'.tmp{suffix}',
            dir=None if stream else target.resolved.parent,
        )
    except OSError as error:
        raise OutputPathError(f'{target.path}: cannot write: {error.strerror}') from None
    os.close(descriptor)
    temporary = Path(name)
    try:
        yield temporary
        if stream:
            with open(temporary, 'rb') as source:
                _write_stream(target.path, source)
        else:
            try:
                mode = stat.S_IMODE(os.stat(target.resolved).st_mode)
            except FileNotFoundError:
                mode = _new_file_mode()
            os.chmod(temporary, mode)
            os.replace(temporary, target.resolved)
    finally:
        temporary.unlink(missing_ok=True)


def _descriptor_named(path: Path) -> int | None:
    """The file descriptor of this process that ``/dev/stdout``, ``/dev/stderr``,
    ``/dev/fd/N`` or ``/proc/self/fd/N`` names; None for any other path."""
    absolute = os.path.abspath(path)
    if absolute in _STANDARD_STREAMS:
        return _STANDARD_STREAMS[absolute]
    match = re.fullmatch(r'/(?:dev/fd|proc/self/fd)/(\d+)', absolute)
    return int(match[1]) if match else None


def _write_stream(path: Path, source) -> None:
    """Copy ``source`` into a stream target: this process's own descriptor when the path names
    one (after flushing Python's buffers, so the output keeps its order and a redirected file
    is neither truncated nor overwritten), else the path opened for appending (a device or FIFO
    takes it as written; nothing is ever truncated)."""
    descriptor = _descriptor_named(path)
    if descriptor is None:
        with open(path, 'ab') as sink:
            shutil.copyfileobj(source, sink, _COPY_CHUNK_BYTES)
        return
    sys.stdout.flush()
    sys.stderr.flush()
    while chunk := source.read(_COPY_CHUNK_BYTES):
        view = memoryview(chunk)
        while view:
            view = view[os.write(descriptor, view) :]


def write_output(path: str | os.PathLike, data: str | bytes, option: str = '') -> None:
    """Write ``data`` (text as UTF-8) to ``path`` by the rules of this module."""
    content = data.encode('utf-8') if isinstance(data, str) else bytes(data)
    with staged_output(path, option) as temporary:
        temporary.write_bytes(content)


__all__ = [
    'NEW',
    'OutputPathError',
    'OutputTarget',
    'REGULAR',
    'STREAM',
    'check_output_path',
    'staged_output',
    'write_output',
]
