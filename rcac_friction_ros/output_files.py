"""Writing an output file without replacing what the package does not own.

Every file a tool writes on request (``rcac-sim --json/--plot``, ``rcac-analyze --json/--plot``,
``rcac-friction --output/--plot``, ``rcac-sweep``'s tables and plots, ``rcac-recover
--in-place``, ``dump_scenario``) goes through this module. What happens depends on what the
path is *now*:

- **a new path or a regular file**: the content is written to a temporary file in the same
  directory and renamed over the path, so a reader sees the old file or the new one, never a
  part of either. A replaced file keeps its permission bits; a new one gets ``0666 & ~umask``.
- **a character device or a FIFO** (``/dev/null``, ``/dev/stdout``, a terminal, a named pipe):
  opened and written directly, as the shell's ``>`` does. The device stays a device; a FIFO
  blocks until a reader opens it.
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
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

REGULAR = 'regular file'
NEW = 'new file'
STREAM = 'stream'  # a character device or a FIFO: written in place
_COPY_CHUNK_BYTES = 1 << 20


class OutputPathError(ValueError):
    """An output path that cannot be written; the message names the path and the reason."""


@dataclass(frozen=True)
class OutputTarget:
    """Where an output goes: ``path`` as given, ``resolved`` with every symlink followed,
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
    resolved = Path(os.path.realpath(path))
    try:
        mode = os.stat(resolved).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as error:
        raise OutputPathError(f'{where}: cannot check: {error.strerror}') from None
    if mode is not None:
        kind = _kind_of(mode)
        if kind is None:
            reason = _REFUSED.get(stat.S_IFMT(mode), 'not a file: not written')
            raise OutputPathError(f'{where}: {reason}')
        if kind == STREAM:
            return OutputTarget(path, resolved, STREAM)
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
            with open(temporary, 'rb') as source, open(target.resolved, 'wb') as sink:
                shutil.copyfileobj(source, sink, _COPY_CHUNK_BYTES)
        else:
            try:
                mode = stat.S_IMODE(os.stat(target.resolved).st_mode)
            except FileNotFoundError:
                mode = _new_file_mode()
            os.chmod(temporary, mode)
            os.replace(temporary, target.resolved)
    finally:
        temporary.unlink(missing_ok=True)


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
