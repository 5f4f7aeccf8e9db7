"""Point numba's on-disk cache at a directory keyed by the core's source.

numba invalidates a cached kernel only when the kernel's own file changes, not when a kernel
it calls from another module does; the engine loop calls kernels from four modules. Keying
the cache directory by a hash of every core source file makes any edit start a fresh cache.
An explicit NUMBA_CACHE_DIR is respected.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def configure() -> None:
    if os.environ.get('NUMBA_CACHE_DIR'):
        return
    import numba.core.config

    digest = hashlib.sha256()
    for source in sorted(Path(__file__).parent.rglob('*.py')):
        digest.update(str(source.relative_to(Path(__file__).parent)).encode())
        digest.update(source.read_bytes())
    base = Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache'))
    numba.core.config.CACHE_DIR = str(base / 'rcac_friction_ros' / digest.hexdigest()[:16])


configure()
