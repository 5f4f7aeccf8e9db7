#!/usr/bin/env bash
# The whole test suite: lint and format check (ruff), the docs build (Sphinx, warnings as
# errors: scripts/build_docs.sh), then pytest on two workers (tests of one
# xdist_group on one worker, so they share a module fixture), then the dispatch pass: the
# numerical tests (marker `numerical`) again as on another CPU, with a fresh numba cache:
#   NUMBA_CPU_NAME=generic            numba's kernels for a generic x86-64, not this CPU
#   NPY_DISABLE_CPU_FEATURES=...      numpy without its AVX2 (X86_V3) and AVX-512 loops
#   OPENBLAS_CORETYPE=Prescott        OpenBLAS's SSE kernels instead of this CPU's
#   GLIBC_TUNABLES=...hwcaps=-AVX2,-FMA  glibc's libm (exp, sin, ...) without its FMA variants
# Arguments go to both pytest runs (the dispatch pass adds -m numerical; a selection with no
# numerical test skips it). RCAC_DISPATCH_PASS=0 leaves the pass out.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$repo/scripts/ensure_venv.sh"
cd "$repo"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
bash scripts/build_docs.sh
.venv/bin/python -m pytest -n 2 --dist loadgroup "$@"
[ "${RCAC_DISPATCH_PASS:-1}" = 0 ] && exit 0

cache="$(mktemp -d -t rcac_dispatch_pass.XXXXXX)"
trap 'rm -rf "$cache"' EXIT
export NUMBA_CPU_NAME=generic
export NPY_DISABLE_CPU_FEATURES='X86_V3 X86_V4 AVX512_ICL AVX512_SPR'
export OPENBLAS_CORETYPE=Prescott
export GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA
export NUMBA_CACHE_DIR="$cache" RCAC_DISPATCH_PASS=1
echo "[dispatch pass] the numerical tests as on another CPU (fresh numba cache $cache)" >&2
.venv/bin/python -m rcac_friction_ros.cli.warm_up
status=0
.venv/bin/python -m pytest -n 2 --dist loadgroup -m numerical "$@" || status=$?
[ "$status" = 5 ] && status=0  # pytest's "no tests collected": the selection had none
exit "$status"
