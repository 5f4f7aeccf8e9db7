#!/usr/bin/env bash
# The whole test suite: lint and format check (ruff), then pytest on two workers (tests of one
# xdist_group on one worker, so they share a module fixture).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$repo/scripts/ensure_venv.sh"
cd "$repo"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
exec .venv/bin/python -m pytest -n 2 --dist loadgroup "$@"
