#!/usr/bin/env bash
# Usage: scripts/run_experiment.sh [SCENARIO] [OPTIONS]
#
# Run one scenario as ROS 2 nodes (plant, controller, command, MCAP recorder),
# record it, then analyse the recording (rcac-analyze, also against the offline
# simulator: lockstep is bit-identical, realtime shows its late forces).
#
# Arguments:
#   SCENARIO              a bundled example name (default example_5_1) or a
#                         scenario file
#
# Options:
#   --mode lockstep|realtime
#                         timing mode (default lockstep: sim time, bit-identical
#                         to the offline simulator)
#   --duration S          simulated seconds (default: the scenario's duration_s)
#   --layout composed|processes
#                         composed: plant, controller and command as three
#                         nodes in one process (loop_container) beside the
#                         recorder; processes: one process per node. Default:
#                         composed in realtime (it meets the timing targets on
#                         two cores, docs/ros_interface.md "Layouts"),
#                         processes in lockstep
#   --rt-priority N       SCHED_FIFO priority N (1..99) for the loop's processes
#                         (not the recorder's), set before the middleware
#                         starts its threads, and their memory locked; without
#                         the permission (CAP_SYS_NICE or an rtprio limit) one
#                         warning each, and the run goes on
#   --out DIR             output directory (default
#                         runs/<scenario>_<mode>_<date>_<time>); DIR/recording
#                         must not exist yet
#   --node-param NODE KEY:=VALUE
#                         one node parameter (docs/node_parameters.md) for NODE
#                         (plant, controller, command or recorder), e.g.
#                         plant on_silence:=wait; repeat it for more
#   --live-view[=PORT]    also serve the run to Foxglove (live_view, needs
#                         foxglove-sdk) on PORT (default 8765; 0: a free one),
#                         from the plant's first progress line on; the run
#                         does not need it
#   -h, --help            print this text and exit
#
# Writes DIR/recording (a rosbag2 MCAP bag), DIR/<scenario>.json (metrics),
# DIR/<scenario>.png and the nodes' logs under DIR/logs. The run is isolated
# (its own ROS_DOMAIN_ID, localhost discovery). The plant waits for discovery
# before its first sample; at the end, on Ctrl-C / SIGTERM / SIGHUP, or when
# any node dies, every process is stopped with SIGTERM (SIGKILL after a grace
# period; the Fast DDS shared memory of dead processes is cleaned), so the MCAP
# is complete and no process is left behind. The nodes also watch this script
# (RCAC_SUPERVISOR_PID): if it is killed, even with SIGKILL, they shut down
# cleanly on their own within a second.
#
# Exit status (docs/ros_interface.md, fault table):
#   0              done
#   1              a node refused its parameters or discovery timed out
#   2              bad arguments (unknown option or scenario, an existing
#                  DIR/recording)
#   3              a silent peer
#   4              realtime overload
#   5              diverged
#   6              the recording lost messages or had to be recovered
#   7              a node died
#   129, 130, 143  SIGHUP, SIGINT, SIGTERM
set -euo pipefail
# a signal before the nodes start (the arguments, the set-up, the scenario check; bash runs a
# trap once the command at hand has finished): nothing to stop yet, the status as below
trap 'exit 129' HUP
trap 'exit 130' INT
trap 'exit 143' TERM
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

usage() {  # the comment block at the top of this file, without its '# '
  awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "${BASH_SOURCE[0]}"
}
bad_usage() {  # one line on stderr, exit 2
  echo "run_experiment: $1 (see scripts/run_experiment.sh --help)" >&2
  exit 2
}

scenario=example_5_1
mode=lockstep
duration=''
out=''
live_view_port=''  # --live-view[=PORT]: the optional Foxglove server (nodes/live_view_node.py)
layout=''
rt_priority=''
declare -A node_params=([plant]='' [controller]='' [command]='' [recorder]='')
while [ $# -gt 0 ]; do
  case "$1" in
    --node-param)
      [ $# -ge 3 ] || bad_usage '--node-param needs NODE KEY:=VALUE'
      node="$2"; setting="$3"
      case "$node" in plant|controller|command|recorder) ;;
        *) bad_usage "--node-param $node: allowed plant, controller, command, recorder" ;;
      esac
      [[ "$setting" == *:=* ]] || bad_usage "--node-param $node $setting: allowed KEY:=VALUE"
      node_params[$node]+="${setting}"$'\n'
      shift 3 ;;
    --mode) [ -n "${2:-}" ] || bad_usage '--mode needs lockstep or realtime'; mode="$2"; shift 2 ;;
    --layout)
      case "${2:-}" in composed|processes) layout="$2" ;;
        *) bad_usage "--layout ${2:-}: allowed composed, processes" ;;
      esac
      shift 2 ;;
    --rt-priority)
      [[ "${2:-}" =~ ^[0-9]{1,2}$ ]] && [ "$2" -ge 1 ] \
        || bad_usage "--rt-priority ${2:-}: allowed an integer 1..99"
      rt_priority="$2"; shift 2 ;;
    --duration) [ -n "${2:-}" ] || bad_usage '--duration needs seconds'; duration="$2"; shift 2 ;;
    --out) [[ -n "${2:-}" && "$2" != -* ]] || bad_usage '--out needs a directory'; out="$2"; shift 2 ;;
    --live-view) live_view_port=8765; shift ;;
    --live-view=*)
      live_view_port="${1#--live-view=}"
      [[ "$live_view_port" =~ ^[0-9]{1,5}$ ]] && [ "$live_view_port" -le 65535 ] \
        || bad_usage "$1: allowed a port 0..65535 (0: a free one)"
      shift ;;
    -h|--help) usage; exit 0 ;;
    -*) bad_usage "unknown option $1" ;;
    *) scenario="$1"; shift ;;
  esac
done
case "$mode" in lockstep|realtime) ;; *) echo "run_experiment: --mode $mode: allowed lockstep, realtime" >&2; exit 2 ;; esac
if [ -z "$layout" ]; then
  layout=processes
  [ "$mode" = realtime ] && layout=composed
fi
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
    print(f"run_experiment: {error}", file=sys.stderr); sys.exit(2)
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
export RCAC_SUPERVISOR_PID=$$  # the nodes exit when this script is gone (nodes/spinning.py)
echo "[run] $name, $mode, $layout, domain $ROS_DOMAIN_ID, output $out" >&2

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
declare -A status_of=()
declare -A node_name=([plant]=plant_simulator [controller]=rcac_controller
  [command]=command_generator [recorder]=mcap_recorder)
# -p KEY:=VALUE of --node-param for node $1; with a prefix $2 (composed: the node's name and a
# colon, so that only that node of the process takes it)
node_settings() {
  local setting
  while IFS= read -r setting; do
    [ -n "$setting" ] && printf '%s\n' -p "${2:-}$setting"
  done <<<"${node_params[$1]}"
}
start() {
  local label="$1"; shift
  local extra_node=()
  mapfile -t extra_node < <(node_settings "$label")
  run_node "$@" "${extra_node[@]}" >"$out/logs/$label.out" 2>&1 &
  pids+=("$!")
  names+=("$label")
}

# the Fast DDS shared memory of processes that died without cleaning up (only unused segments)
clean_shared_memory() { "$venv/bin/fastdds" shm clean >/dev/null 2>&1 || true; }

# SIGTERM, not SIGINT: without job control bash starts background commands with SIGINT ignored.
# Every node shuts down cleanly on either (the recorder finishes its file). Records each exit
# status in status_of[label].
stop_all() {
  local i pid
  for pid in "${pids[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
  local deadline=$((SECONDS + 10))
  for i in "${!pids[@]}"; do
    pid="${pids[$i]}"
    [ -n "${status_of[${names[$i]}]:-}" ] && continue
    while kill -0 "$pid" 2>/dev/null && [ "$SECONDS" -lt "$deadline" ]; do sleep 0.1; done
    kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null || true
    local code=0
    wait "$pid" 2>/dev/null || code=$?
    status_of[${names[$i]}]=$code
  done
  clean_shared_memory
}

on_signal() {
  echo "[run] $1: stopping every node" >&2
  local pid
  for pid in $(jobs -p); do  # a node started just before the signal, not in pids yet
    [[ " ${pids[*]} " == *" $pid "* ]] || { pids+=("$pid"); names+=("starting"); }
  done
  stop_all
  exit "$2"
}
trap 'on_signal SIGHUP 129' HUP
trap 'on_signal SIGINT 130' INT
trap 'on_signal SIGTERM 143' TERM

meaning() {  # an exit status in words (interface/exit_codes.py)
  case "$1" in
    0) echo 'done' ;; 1) echo 'failure (parameters or discovery)' ;; 3) echo 'a silent peer' ;;
    4) echo 'realtime overload' ;; 5) echo 'diverged' ;; 6) echo 'the recording lost messages' ;;
    *) if [ "$1" -gt 128 ]; then echo "killed by signal $(( $1 - 128 ))"; else echo "status $1"; fi ;;
  esac
}

rt=()
[ -n "$rt_priority" ] && rt=(--rt-priority "$rt_priority")
start recorder mcap_recorder "${common[@]}" "${extra[@]}" -p "output:=$out/recording"
if [ "$layout" = processes ]; then
  start controller rcac_controller "${rt[@]}" "${common[@]}" -p "mode:=$mode" "${extra[@]}"
  start command command_generator "${rt[@]}" "${common[@]}" -p "mode:=$mode" "${extra[@]}"
  start plant plant_simulator "${rt[@]}" "${common[@]}" -p "mode:=$mode" "${extra[@]}"
  plant_index=3
  plant_log="$out/logs/plant.out"
  peers=(0 1 2)  # the recorder, the controller, the command: watched below
  plant_label=plant
else
  loop_settings=()
  for label in plant controller command; do
    mapfile -t -O "${#loop_settings[@]}" loop_settings < <(node_settings "$label" "${node_name[$label]}:")
  done
  run_node loop_container "${rt[@]}" "${common[@]}" -p "mode:=$mode" "${extra[@]}" \
    "${loop_settings[@]}" >"$out/logs/loop.out" 2>&1 &
  pids+=("$!")
  names+=(loop)
  plant_index=1
  plant_log="$out/logs/loop.out"
  peers=(0)  # the recorder
  plant_label='loop (plant, controller, command)'
fi
plant_pid="${pids[$plant_index]}"

# --live-view: the Foxglove server, a fifth process the run does not need (not polled below:
# its exit ends nothing; stopped with the others). It starts once the plant reports progress
# beyond sample 1 (force(0) arrived: every node's discovery is over), so it never stands in for
# a subscriber the nodes wait for (expected_*_subscribers count any subscriber). Its log lines
# (the URL to open, a port in use) go to the terminal too.
if [ -n "$live_view_port" ]; then
  echo "[run] live view on port $live_view_port once the plant reports progress ($out/logs/live_view.out)" >&2
  (
    until grep -a -q -E 'progress: sample ([2-9]|[0-9]{2,}) of' "$plant_log" 2>/dev/null; do
      kill -0 "$plant_pid" 2>/dev/null || exit 0
      sleep 0.2
    done
    run_node live_view --ros-args -p "port:=$live_view_port" \
      > >(tee -a "$out/logs/live_view.out" >&2) 2>&1
  ) &
  pids+=("$!")
  names+=(live_view)
fi

# until the plant exits or another node dies, show the plant's latest progress line
shown=''
died=''
while kill -0 "$plant_pid" 2>/dev/null; do
  for i in "${peers[@]}"; do
    if ! kill -0 "${pids[$i]}" 2>/dev/null; then
      code=0
      wait "${pids[$i]}" 2>/dev/null || code=$?
      status_of[${names[$i]}]=$code
      died="${names[$i]}"
      break 2
    fi
  done
  line="$(grep -a 'progress: ' "$plant_log" 2>/dev/null | tail -n 1 || true)"
  if [ -n "$line" ] && [ "$line" != "$shown" ]; then
    echo "[run] ${line##*progress: }" >&2
    shown="$line"
  fi
  sleep 0.5
done

status=0
if [ -n "$died" ]; then
  # a node died before the plant finished: stop the run, the recording finished
  echo "[run] the $died node died during the run ($(meaning "${status_of[$died]}")); logs in $out/logs" >&2
  tail -n 5 "$out/logs/$died.out" >&2 || true
  stop_all
  status=7
else
  wait "$plant_pid" || status=$?
  status_of[${names[$plant_index]}]=$status
  # the plant has published its last sample and seen it acknowledged, or stopped on a fault
  stop_all
  if [ "$status" -ne 0 ]; then
    echo "[run] the $plant_label exited with status $status ($(meaning "$status")); logs in $out/logs" >&2
    grep -a -E '\[(ERROR|FATAL)\]' "$plant_log" | tail -n 3 >&2 || true
  fi
fi
trap - HUP INT TERM

recorder_status="${status_of[recorder]:-0}"
if [ "$recorder_status" -ne 0 ] && [ "$recorder_status" -ne 6 ]; then
  # killed or crashed: its file is unfinished; rewrite what reached the disk as a bag
  echo "[run] the recorder exited with status $recorder_status ($(meaning "$recorder_status")): recovering" >&2
  if "$venv/bin/rcac-recover" "$out/recording" --in-place; then
    [ "$status" -eq 0 ] && status=6
  else
    echo "[run] the recording could not be recovered: $out/recording" >&2
    [ "$status" -eq 0 ] && status=6
  fi
elif [ "$recorder_status" -eq 6 ]; then
  echo "[run] the recorder lost messages (see $out/logs/recorder.out)" >&2
  [ "$status" -eq 0 ] && status=6
fi
if [ "$status" -eq 3 ] || [ "$status" -eq 4 ] || [ "$status" -eq 5 ] || [ "$status" -eq 7 ]; then
  # a fault ended the run early: analyse what was recorded, keep the fault's status
  "$venv/bin/rcac-analyze" "$out/recording" --json "$out/$name.json" --plot "$out/$name.png" \
    || echo "[run] the partial recording could not be analysed" >&2
  exit "$status"
fi
[ "$status" -eq 0 ] || [ "$status" -eq 6 ] || exit "$status"

compare=()
# lockstep: equal to the last bit; realtime: what its timing cost (late or missing forces, the
# divergence from the offline run with the same loop.actuation_delay_samples)
[ "$status" -eq 0 ] && compare=(--compare-offline)
"$venv/bin/rcac-analyze" "$out/recording" --json "$out/$name.json" --plot "$out/$name.png" \
  "${compare[@]}"
echo "[run] recording $out/recording, metrics $out/$name.json, figure $out/$name.png" >&2
exit "$status"
