"""A pytest plugin: under ``RCAC_DISPATCH_PASS=1`` (``scripts/test.sh``'s second pass), the run
stops at once unless the other CPU's dispatch it asks for is in effect, and its header says
what is.

Checked: numba compiles for ``NUMBA_CPU_NAME`` (``generic``), numpy's dispatch groups named in
``NPY_DISABLE_CPU_FEATURES`` are off, both OpenBLAS builds (numpy's and scipy's) report a core
other than the one they pick on this machine without ``OPENBLAS_CORETYPE``, and glibc's
active CPU features (``ld.so --list-diagnostics``, which libm's variants are chosen by) differ
from those without ``GLIBC_TUNABLES``. A pass that silently ran this CPU's code would prove
nothing; on a CPU that has none of the features masked, it stops and says which.
"""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys

import pytest

_CORE_NAMES = """
import ctypes, glob, json, os, numpy, scipy
found = {}
for package, pattern, symbol in (
    (numpy, 'numpy.libs/libscipy_openblas64_*.so', 'scipy_openblas_get_corename64_'),
    (scipy, 'scipy.libs/libscipy_openblas-*.so', 'scipy_openblas_get_corename'),
):
    root = os.path.dirname(os.path.dirname(package.__file__))
    for path in glob.glob(os.path.join(root, pattern)):
        function = getattr(ctypes.CDLL(path), symbol, None)
        if function is not None:
            function.restype = ctypes.c_char_p
            found[os.path.basename(path)] = function().decode()
print(json.dumps(found))
"""


def openblas_cores(environ: dict[str, str]) -> dict[str, str]:
    """{library file: the OpenBLAS core it runs} in a child with ``environ``."""
    done = subprocess.run(
        [sys.executable, '-c', _CORE_NAMES], env=environ, capture_output=True, text=True
    )
    if done.returncode != 0:
        raise RuntimeError(f'cannot read the OpenBLAS core names: {done.stderr.strip()}')
    return json.loads(done.stdout)


def glibc_active_features(environ: dict[str, str]) -> list[str] | None:
    """The ``active`` CPU feature words glibc's loader reports in ``environ``; None where
    there is no glibc loader to ask."""
    loaders = sorted(glob.glob('/lib64/ld-linux-*.so*') + glob.glob('/lib/*/ld-linux-*.so*'))
    if not loaders:
        return None
    done = subprocess.run(
        [loaders[0], '--list-diagnostics'], env=environ, capture_output=True, text=True
    )
    return [line for line in done.stdout.splitlines() if '.active[' in line] or None


def dispatch_in_effect() -> tuple[list[str], list[str]]:
    """(what is in effect, what was asked for and is not), in words."""
    import numba.core.config
    from numpy._core._multiarray_umath import __cpu_features__

    effect, missing = [], []
    wanted_cpu = os.environ.get('NUMBA_CPU_NAME', '')
    if wanted_cpu and numba.core.config.CPU_NAME == wanted_cpu:
        effect.append(f'numba CPU {wanted_cpu}')
    else:
        missing.append(f'numba CPU {wanted_cpu!r} (numba has {numba.core.config.CPU_NAME!r})')
    disabled = os.environ.get('NPY_DISABLE_CPU_FEATURES', '').split()
    still_on = [name for name in disabled if __cpu_features__.get(name)]
    if disabled and not still_on:
        effect.append('numpy without ' + ' '.join(disabled))
    else:
        missing.append(f'numpy groups off: {disabled} (still on: {still_on})')
    native_environ = {k: v for k, v in os.environ.items() if k != 'OPENBLAS_CORETYPE'}
    asked, native = openblas_cores(dict(os.environ)), openblas_cores(native_environ)
    same = [name for name in asked if asked[name] == native.get(name)]
    if asked and not same and os.environ.get('OPENBLAS_CORETYPE'):
        effect.append(
            'OpenBLAS '
            + ', '.join(f'{asked[name]} (here {native[name]})' for name in sorted(asked))
        )
    else:
        missing.append(f"an OpenBLAS core other than this machine's: {asked} against {native}")
    tunables = os.environ.get('GLIBC_TUNABLES', '')
    plain_environ = {k: v for k, v in os.environ.items() if k != 'GLIBC_TUNABLES'}
    masked, plain = glibc_active_features(dict(os.environ)), glibc_active_features(plain_environ)
    if tunables and masked is not None and masked != plain:
        effect.append(f'glibc with {tunables}')
    else:
        missing.append(f'glibc features masked by GLIBC_TUNABLES={tunables!r} (no change seen)')
    return effect, missing


def _active() -> bool:
    return os.environ.get('RCAC_DISPATCH_PASS') == '1'


def pytest_report_header(config):
    if _active():
        return 'dispatch pass: ' + '; '.join(config._rcac_dispatch_effect)
    return None


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config):
    if not _active() or hasattr(config, 'workerinput'):  # checked once, by the controller
        config._rcac_dispatch_effect = []
        return
    effect, missing = dispatch_in_effect()
    if missing:
        raise pytest.UsageError('dispatch pass not in effect: ' + '; '.join(missing))
    config._rcac_dispatch_effect = effect


__all__ = ['dispatch_in_effect', 'openblas_cores']
