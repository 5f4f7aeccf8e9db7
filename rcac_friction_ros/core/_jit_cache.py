"""Point numba's on-disk cache at a directory keyed by the core's source.

numba invalidates a cached kernel only when the kernel's own file changes, not when a kernel
it calls from another module does; the engine loop calls kernels from four modules. Keying
the cache directory by a hash of every core source file makes any edit start a fresh cache.
An explicit NUMBA_CACHE_DIR is respected.

The directory is ``$XDG_CACHE_HOME/rcac_friction_ros/<hash>`` (``~/.cache`` without it). Where
that is not writable (a read-only home, a service account), a private per-user directory
under the system's temporary directory is used instead (mode 0700, refused if another user
owns it or others may write it: numba's cache files are pickles), else a fresh temporary
directory of this process (every start compiles). numba itself, given a directory it cannot
write, falls back to the sources' ``__pycache__`` (unkeyed, and not writable in a colcon
install tree) and fails at import when nothing is writable; this module never leaves it there
while anything is writable.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from pathlib import Path

_CORE = Path(__file__).parent


def source_digest() -> str:
    """SHA-256 (hex) of every core source file, path and content."""
    digest = hashlib.sha256()
    for source in sorted(_CORE.rglob('*.py')):
        digest.update(str(source.relative_to(_CORE)).encode())
        digest.update(source.read_bytes())
    return digest.hexdigest()


def _writable(directory: Path, private: bool = False) -> bool:
    """Whether ``directory`` exists (created if need be) and takes a file; ``private``: its
    parent is this user's own (created 0700) and writable by nobody else."""
    try:
        if private:
            directory.parent.mkdir(exist_ok=True, mode=0o700)
            status = directory.parent.stat()
            if status.st_uid != os.getuid() or status.st_mode & 0o077:
                return False
        directory.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=directory).close()
    except OSError:
        return False
    return True


def candidate_dirs(environ=os.environ) -> list[Path]:
    """Where the cache may go, in order of preference (see the module docstring)."""
    key = source_digest()[:16]
    base = Path(environ.get('XDG_CACHE_HOME') or Path.home() / '.cache')
    private = Path(tempfile.gettempdir()) / f'rcac_friction_ros-{os.getuid()}'
    return [base / 'rcac_friction_ros' / key, private / key]


def _chosen_dir() -> str | None:
    """The cache directory this process uses (see the module docstring), None if none."""
    first, fallback = candidate_dirs()
    if _writable(first):
        return str(first)
    if _writable(fallback, private=True):
        return str(fallback)
    try:  # never numba's unkeyed in-tree cache: a fresh one, for this process only
        return tempfile.mkdtemp(prefix='rcac_friction_ros-')
    except OSError:
        return None  # nothing writable at all: numba's own locators decide (and fail at import)


def configure() -> None:
    """Point numba at :func:`_chosen_dir` without importing numba: through NUMBA_CACHE_DIR,
    which numba reads at its import, or its config when numba is imported already. So a
    process that imports the core's specs only (a node's ``--help``) loads no numba."""
    if os.environ.get('NUMBA_CACHE_DIR'):
        return
    directory = _chosen_dir()
    if directory is None:
        return
    config = sys.modules.get('numba.core.config')
    if config is not None:
        config.CACHE_DIR = directory
    else:
        os.environ['NUMBA_CACHE_DIR'] = directory


configure()
