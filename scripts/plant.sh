#!/usr/bin/env bash
# Start the plant node alone: scripts/plant.sh [CONFIG] [ROS ARGS...]
# CONFIG defaults to config/two_player.yaml; extra arguments are ROS arguments, e.g.
#   scripts/plant.sh config/two_player.yaml -r __ns:=/my_game -p run.mode:=realtime
# Uses `ros2 run` where the ROS 2 command line exists, the same installed executable otherwise.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
set +u; . scripts/env.sh; set -u
CONFIG=config/two_player.yaml
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then CONFIG="$1"; shift; fi
if command -v ros2 >/dev/null; then EXE=(ros2 run nash_cl_ros plant); else EXE=("$ROOT/install/nash_cl_ros/lib/nash_cl_ros/plant"); fi
exec "${EXE[@]}" --ros-args -r __ns:=/nash_cl --params-file "$(realpath "$CONFIG")" "$@"
