#!/usr/bin/env bash
# Start player INDEX alone: scripts/player.sh INDEX [CONFIG] [ROS ARGS...]
# CONFIG defaults to config/two_player.yaml; the node is player_INDEX in namespace /nash_cl
# (extra ROS arguments come last, e.g. -r __ns:=/my_game). Uses `ros2 run` where the ROS 2
# command line exists, the same installed executable otherwise.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
[ $# -ge 1 ] && [[ "$1" =~ ^[0-9]+$ ]] || { echo "usage: scripts/player.sh INDEX [CONFIG] [ROS ARGS...]" >&2; exit 2; }
INDEX="$1"; shift
set +u; . scripts/env.sh; set -u
CONFIG=config/two_player.yaml
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then CONFIG="$1"; shift; fi
if command -v ros2 >/dev/null; then EXE=(ros2 run nash_cl_ros player); else EXE=("$ROOT/install/nash_cl_ros/lib/nash_cl_ros/player"); fi
exec "${EXE[@]}" --ros-args -r __ns:=/nash_cl --params-file "$(realpath "$CONFIG")" \
  -r __node:=player_"$INDEX" -p player_index:="$INDEX" "$@"
