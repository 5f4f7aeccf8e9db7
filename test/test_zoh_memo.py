"""The zero-order-hold memo (core/_zoh_memo.py): the bits of scipy.linalg.expm, from disk."""

import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg

from rcac_friction_ros.core import _zoh_memo
from rcac_friction_ros.core.friction import friction_config
from rcac_friction_ros.core.plant import PlantConfig, continuous_model, discretise

pytestmark = pytest.mark.numerical


@pytest.fixture
def memo_dir(tmp_path, monkeypatch):
    monkeypatch.setattr(_zoh_memo, '_memo_dir', lambda: tmp_path / 'zoh')
    return tmp_path / 'zoh'


def _augmented(seed: int, size: int = 5) -> np.ndarray:
    return np.random.default_rng(seed).standard_normal((size, size)) * 1e-3


def test_a_miss_computes_expm_and_a_hit_returns_the_same_bits(memo_dir):
    augmented = _augmented(1)
    first = _zoh_memo.matrix_exponential(augmented)
    assert len(list(memo_dir.glob('*.npy'))) == 1
    second = _zoh_memo.matrix_exponential(augmented)
    expected = scipy.linalg.expm(augmented)
    assert first.tobytes() == expected.tobytes() and second.tobytes() == expected.tobytes()


def test_another_matrix_is_another_entry(memo_dir):
    _zoh_memo.matrix_exponential(_augmented(1))
    _zoh_memo.matrix_exponential(_augmented(2))
    assert len(list(memo_dir.glob('*.npy'))) == 2


@pytest.mark.parametrize('content', [b'', b'not a numpy file', None])
def test_a_broken_or_wrong_entry_is_computed_again(memo_dir, content):
    augmented = _augmented(3)
    _zoh_memo.matrix_exponential(augmented)
    (path,) = memo_dir.glob('*.npy')
    if content is None:  # a valid file of the wrong shape
        np.save(path, np.zeros((2, 2)))
    else:
        path.write_bytes(content)
    value = _zoh_memo.matrix_exponential(augmented)
    assert value.tobytes() == scipy.linalg.expm(augmented).tobytes()


def test_an_unwritable_directory_still_gives_the_exponential(tmp_path, monkeypatch):
    blocker = tmp_path / 'file'
    blocker.write_text('a file where the directory would be')
    monkeypatch.setattr(_zoh_memo, '_memo_dir', lambda: blocker / 'zoh')
    augmented = _augmented(4)
    assert (
        _zoh_memo.matrix_exponential(augmented).tobytes() == scipy.linalg.expm(augmented).tobytes()
    )


def test_the_plant_model_equals_scipy_to_the_bit(memo_dir):
    config = PlantConfig(masses_kg=(1.0, 2.0, 0.5), friction=(friction_config('none'),) * 3)
    a_c, b_c = continuous_model(config)
    for _ in range(2):  # a miss, then a hit
        a_d, b_d = discretise(a_c, b_c, 1e-3, 'zoh')
    n, m = b_c.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = a_c, b_c
    expected = scipy.linalg.expm(augmented * 1e-3)
    assert a_d.tobytes() == expected[:n, :n].tobytes()
    assert b_d.tobytes() == expected[:n, n:].tobytes()


def test_a_process_whose_model_is_in_the_memo_does_not_import_scipy_linalg(tmp_path):
    # building a Plant compiles nothing (core/kernel_call.py); its first step would: numba's
    # first kernel load imports scipy.linalg itself (docs/performance.md, "Start-up")
    script = (
        'import sys\n'
        'from rcac_friction_ros.core.plant import Plant, PlantConfig\n'
        'from rcac_friction_ros.core.friction import friction_config\n'
        "Plant(PlantConfig(masses_kg=(1.0, 3.0), friction=(friction_config('none'),) * 2))\n"
        "print('scipy.linalg' in sys.modules)\n"
    )
    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path)}
    runs = [
        subprocess.run([sys.executable, '-c', script], env=env, capture_output=True, text=True)
        for _ in range(2)
    ]
    assert [run.returncode for run in runs] == [0, 0], [run.stderr for run in runs]
    assert [run.stdout.strip() for run in runs] == ['True', 'False']
