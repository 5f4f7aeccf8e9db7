#!/usr/bin/env bash
# Usage: scripts/run_main.sh [OUT_DIR]
#
# The main job: set up .venv if needed, then run the default paper example
# (5.1, 100 s) as four ROS 2 processes in lockstep (plant, controller, command,
# MCAP recorder), analyse the recording, print the result table and its
# difference from the offline simulator, and write the recording, metrics and
# figure to OUT_DIR (default runs/example_5_1_lockstep_<date>_<time>/). About a
# minute. It runs
#   scripts/run_experiment.sh example_5_1 --mode lockstep [--out OUT_DIR]
# (other scenarios, modes and node parameters: scripts/run_experiment.sh --help).
#
# Arguments:
#   OUT_DIR      output directory; OUT_DIR/recording must not exist yet
#
# Options:
#   -h, --help   print this text and exit
#
# Exit status: that of scripts/run_experiment.sh, whose --help lists them (0
# done, 1 parameters or discovery, 2 bad arguments, 3-7 a fault of the run,
# 129/130/143 a signal).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in
  -h|--help)  # the comment block at the top of this file, without its '# '
    awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "${BASH_SOURCE[0]}"
    exit 0 ;;
  -*) echo "run_main: unknown option $1 (see scripts/run_main.sh --help)" >&2; exit 2 ;;
esac
if [ $# -gt 1 ]; then
  echo "run_main: one OUT_DIR at most, got $# arguments (see scripts/run_main.sh --help)" >&2
  exit 2
fi
exec "$repo/scripts/run_experiment.sh" example_5_1 --mode lockstep ${1:+--out "$1"}
