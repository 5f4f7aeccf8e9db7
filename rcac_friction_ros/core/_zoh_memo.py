"""The zero-order-hold model over one sub-step, kept on disk beside numba's cache.

``scipy.linalg.expm`` is the only scipy routine a run needs, and importing ``scipy.linalg``
costs 0.1-0.2 s of every process's start-up (a node, ``rcac-sim``, a sweep point). Its result
for a given augmented matrix is kept as a ``.npy`` file named by a hash of the exact input
bytes, the step and scipy's version, so a later process loads the same bits instead of
importing scipy. A missing, unreadable or malformed file is computed again; nothing is
written where the directory is not writable (numba's cache directory, chosen by
:mod:`._jit_cache`).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np


def _memo_dir() -> Path | None:
    from numba.core import config  # numba is imported by then (core/_jit_cache.py)

    directory = config.CACHE_DIR
    return Path(directory) / 'zoh' if directory else None


def _key(augmented: np.ndarray) -> str:
    import scipy  # numba has imported it (its version check): no cost

    digest = hashlib.sha256()
    digest.update(scipy.__version__.encode())
    digest.update(str(augmented.shape).encode())
    digest.update(np.ascontiguousarray(augmented, dtype=np.float64).tobytes())
    return digest.hexdigest()[:32]


def _load(path: Path, shape: tuple[int, ...]) -> np.ndarray | None:
    try:
        value = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError):
        return None
    if value.shape != shape or value.dtype != np.float64 or not np.all(np.isfinite(value)):
        return None
    return value


def _store(path: Path, value: np.ndarray) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=path.parent, suffix='.npy')
        with os.fdopen(handle, 'wb') as file:
            np.save(file, value, allow_pickle=False)
        os.replace(temporary, path)  # whole or not at all, whatever runs beside
    except OSError:
        pass


def matrix_exponential(augmented: np.ndarray) -> np.ndarray:
    """``scipy.linalg.expm(augmented)``, from the disk memo when it holds it (same bits)."""
    directory = _memo_dir()
    path = directory / f'{_key(augmented)}.npy' if directory else None
    if path is not None:
        value = _load(path, augmented.shape)
        if value is not None:
            return value
    import scipy.linalg  # 0.1-0.2 s: only on a miss

    value = scipy.linalg.expm(augmented)
    if path is not None and np.all(np.isfinite(value)):
        _store(path, value)
    return value
