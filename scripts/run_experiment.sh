#!/usr/bin/env bash
# Run one scenario as four ROS 2 processes (plant, controller, command, recorder), record it to
# MCAP, then analyse the recording.
#
#   scripts/run_experiment.sh [SCENARIO] [--mode lockstep|realtime] [--duration S] [--out DIR]
#
# SCENARIO is a bundled example name (default example_5_1) or a scenario file. The run is
# isolated (its own ROS_DOMAIN_ID, localhost discovery, logs under OUT/logs). The plant waits for
# discovery before its first sample; at the end, or on Ctrl-C / SIGTERM, every process is
# stopped with SIGTERM (SIGKILL after a grace period, then the Fast DDS shared memory is cleaned),
# so the MCAP is complete and no process is left behind.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

usage() {
  sed -n '2,12p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2
  exit 2
}

scenario=example_5_1
mode=lockstep
duration=''
out=''
while [ $# -gt 0 ]; do
  case "$1" in
    --mode) mode="${2:?--mode needs lockstep or realtime}"; shift 2 ;;
    --duration) duration="${2:?--duration needs seconds}"; shift 2 ;;
    --out) out="${2:?--out needs a directory}"; shift 2 ;;
    -h|--help) usage ;;
    -*) echo "run_experiment: unknown option $1" >&2; usage ;;
    *) scenario="$1"; shift ;;
  esac
done
case "$mode" in lockstep|realtime) ;; *) echo "run_experiment: --mode $mode: allowed lockstep, realtime" >&2; exit 2 ;; esac
if [ -n "$duration" ] && ! [[ "$duration" =~ ^[0-9]+([.][0-9]+)?$ ]]; then
  echo "run_experiment: --duration $duration: allowed a positive number of seconds" >&2
  exit 2
fi

"$repo/scripts/ensure_venv.sh"
venv="$repo/.venv"
python="$venv/bin/python"
params="$("$python" -c 'import sys
from rcac_friction_ros.scenarios import ScenarioError, load_scenario, resolve_scenario
try:
    path = resolve_scenario(sys.argv[1]); load_scenario(path)
except ScenarioError as error:
    sys.exit(f"run_experiment: {error}")
print(path)' "$scenario")"
name="$(basename "$params" .yaml)"
out="${out:-$repo/runs/${name}_${mode}_$(date +%Y%m%d_%H%M%S)}"
if [ -e "$out/recording" ]; then
  echo "run_experiment: $out/recording exists: give another --out (nothing was changed)" >&2
  exit 2
fi
mkdir -p "$out/logs"
out="$(cd "$out" && pwd)"

export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( (RANDOM % 100) + 1 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_LOG_DIR="$out/logs"
echo "[run] $name, $mode, domain $ROS_DOMAIN_ID, output $out" >&2

# ros2 run where a ROS 2 install provides it, else the console scripts of the venv. exec: the
# background subshell becomes the node, so $! is the node's pid and a signal reaches the node.
run_node() {
  local executable="$1"; shift
  if command -v ros2 >/dev/null 2>&1 && ros2 pkg prefix rcac_friction_ros >/dev/null 2>&1; then
    exec ros2 run rcac_friction_ros "$executable" "$@"
  else
    exec "$venv/bin/$executable" "$@"
  fi
}

sim_time=true
[ "$mode" = realtime ] && sim_time=false
common=(--ros-args --params-file "$params" -p "use_sim_time:=$sim_time")
extra=()
# a double parameter: ROS 2 refuses an integer literal
[ -n "$duration" ] && { [[ "$duration" == *.* ]] || duration="$duration.0"; extra=(-p "duration_s:=$duration"); }

pids=()
names=()
start() {
  local label="$1"; shift
  run_node "$@" >"$out/logs/$label.out" 2>&1 &
  pids+=("$!")
  names+=("$label")
}

# SIGTERM, not SIGINT: without job control bash starts background commands with SIGINT ignored.
# Every node shuts down cleanly on either (the recorder finishes its file).
stop_all() {
  local pid
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  local deadline=$((SECONDS + 10)) killed=0
  for pid in "${pids[@]}"; do
    while kill -0 "$pid" 2>/dev/null && [ "$SECONDS" -lt "$deadline" ]; do sleep 0.1; done
    if kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; killed=1; fi
    wait "$pid" 2>/dev/null || true
  done
  if [ "$killed" = 1 ]; then "$venv/bin/fastdds" shm clean >/dev/null 2>&1 || true; fi
}

on_signal() {
  echo "[run] $1: stopping every node" >&2
  stop_all
  exit "$2"
}
trap 'on_signal SIGINT 130' INT
trap 'on_signal SIGTERM 143' TERM

start recorder mcap_recorder "${common[@]}" "${extra[@]}" -p "output:=$out/recording"
start controller rcac_controller "${common[@]}" -p "mode:=$mode" "${extra[@]}"
start command command_generator "${common[@]}" -p "mode:=$mode" "${extra[@]}"
start plant plant_simulator "${common[@]}" -p "mode:=$mode" "${extra[@]}"
plant_pid="${pids[3]}"

# until the plant exits, show its latest progress line (one every progress_period_s)
shown=''
while kill -0 "$plant_pid" 2>/dev/null; do
  line="$(grep -a 'progress: ' "$out/logs/plant.out" 2>/dev/null | tail -n 1 || true)"
  if [ -n "$line" ] && [ "$line" != "$shown" ]; then
    echo "[run] ${line##*progress: }" >&2
    shown="$line"
  fi
  sleep 1
done
status=0
wait "$plant_pid" || status=$?
# the plant has published its last sample and seen it acknowledged: stop the others
pids=("${pids[@]:0:3}")
stop_all
trap - INT TERM
if [ "$status" -ne 0 ]; then
  echo "[run] the plant exited with status $status; logs in $out/logs" >&2
  tail -n 5 "$out/logs/plant.out" >&2 || true
  exit "$status"
fi

compare=()
[ "$mode" = lockstep ] && compare=(--compare-offline)  # lockstep reproduces it to the last bit
"$venv/bin/rcac-analyze" "$out/recording" --json "$out/$name.json" --plot "$out/$name.png" \
  "${compare[@]}"
echo "[run] recording $out/recording, metrics $out/$name.json, figure $out/$name.png" >&2
