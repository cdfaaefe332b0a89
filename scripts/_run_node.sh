#!/usr/bin/env bash
# Start one nash_cl_ros node (shared by plant.sh, player.sh, coordinator.sh, recorder.sh,
# robot_bridge.sh):   scripts/_run_node.sh EXE [CONFIG] [RUN OPTIONS] [ROS ARGS...]
# CONFIG: a ROS 2 params file (default config/two_player.yaml; a relative path is looked up in
# the current directory, then in the repository). RUN OPTIONS are run_game.sh's
# (--duration, --mode, --control-rate, --namespace, --hosts local|subnet, --record, ...:
# graph/run_options.py, `--help` lists them); anything else is a ROS argument. Namespace
# /nash_cl unless --namespace or `-r __ns:=...` says otherwise. Uses `ros2 run` where the
# ROS 2 command line exists, the same installed executable otherwise.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
EXE_NAME="$1"; shift
CONFIG=config/two_player.yaml
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then CONFIG="$1"; shift; fi
if [ ! -f "$CONFIG" ] && [ -f "$ROOT/$CONFIG" ]; then CONFIG="$ROOT/$CONFIG"; fi
[ -f "$CONFIG" ] || { echo "$EXE_NAME: no params file $CONFIG" >&2; exit 2; }
CONFIG="$(cd "$(dirname "$CONFIG")" && pwd)/$(basename "$CONFIG")"
set +u; . "$ROOT/scripts/env.sh"; set -u   # ROS/colcon setup files are not nounset-clean
if command -v ros2 >/dev/null 2>&1; then
  EXE=(ros2 run nash_cl_ros "$EXE_NAME")
else
  EXE=("$ROOT/install/nash_cl_ros/lib/nash_cl_ros/$EXE_NAME")
fi
# The graph's namespace unless the arguments name one (rcl applies the first matching remap,
# so a default put first would win over the user's).
NAMESPACE=(-r __ns:=/nash_cl)
for arg in "$@"; do case "$arg" in __ns:=*|--namespace|--namespace=*) NAMESPACE=() ;; esac; done
# The params file first: a later -p (the user's, or a run option's) wins over it.
exec "${EXE[@]}" --ros-args "${NAMESPACE[@]}" --params-file "$CONFIG" -- "$@"
