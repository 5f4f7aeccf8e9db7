#!/usr/bin/env bash
# Create or update the repository's .venv from requirements.txt, then install the package.
# Re-installs only when requirements.txt or setup.py changed since the last run; then warms
# numba's cache (rcac-warm-up).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$repo/.venv"
python="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating $venv" >&2
  "$python" -m venv "$venv"
fi
stamp="$venv/.rcac_friction_ros.stamp"
want="$(cat "$repo/requirements.txt" "$repo/setup.py" | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[setup] installing pinned dependencies into $venv" >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$repo/requirements.txt"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps \
    --no-build-isolation -e "$repo"
  echo "$want" > "$stamp"
fi
# numba's cache: compile every bundled scenario's kernels once (13-34 s here, by load),
# so that no node of a run compiles at start; a warm cache is recognised in a second or two.
# A failure only costs time: each node then compiles its own kernels at start.
if ! "$venv/bin/python" -m rcac_friction_ros.cli.warm_up; then
  echo "[setup] numba warm-up failed: the nodes compile their kernels at start" >&2
fi
