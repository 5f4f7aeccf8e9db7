#!/usr/bin/env bash
# The main job: set up .venv if needed, then run the default paper example (5.1, 100 s) as four
# ROS 2 processes in lockstep (plant, controller, command, MCAP recorder), analyse the recording,
# print the result table and its difference from the offline simulator, and write the recording,
# metrics and figure to runs/example_5_1_lockstep_<date>_<time>/ (or the directory given as $1).
# About a minute.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exec "$repo/scripts/run_experiment.sh" example_5_1 --mode lockstep ${1:+--out "$1"}
