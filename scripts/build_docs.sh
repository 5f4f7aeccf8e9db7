#!/usr/bin/env bash
# Build the docs site (docs/: MyST Markdown pages, API pages from the docstrings) with Sphinx,
# warnings as errors, so that a broken link, reference or docstring fails. Needs the venv
# (scripts/ensure_venv.sh; scripts/test.sh runs both).
set -euo pipefail
usage='usage: scripts/build_docs.sh [OUT_DIR]

Builds docs/ into OUT_DIR (default docs/_build/html, ignored by git) with Sphinx, warnings as
errors (-W --keep-going: every warning is listed, then the build fails). Open
OUT_DIR/index.html. Exit status: 0, 1 when Sphinx warned or failed, 2 for a bad argument.'
case "${1:-}" in
  -h|--help) echo "$usage"; exit 0 ;;
  -*) echo "build_docs.sh: unknown option $1" >&2; echo "$usage" >&2; exit 2 ;;
esac
[ "$#" -le 1 ] || { echo "build_docs.sh: at most one argument, OUT_DIR" >&2; exit 2; }
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:-$repo/docs/_build/html}"
# autosummary writes a stub per module into docs/_api and never removes one: start empty, so
# that a module deleted or renamed leaves no stale page behind
rm -rf "$repo/docs/_api"
# -E: a fresh environment every time, so that every page's warnings are reported, not only
# those of the pages that changed
exec "$repo/.venv/bin/python" -m sphinx -E -W --keep-going -q -b html \
  -d "$repo/docs/_build/doctrees" "$repo/docs" "$out"
