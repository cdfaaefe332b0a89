#!/usr/bin/env bash
# Start the robot bridge: scripts/robot_bridge.sh [CONFIG] [extra ros args]
#   CONFIG: ROS 2 params file (default config/two_player.yaml). Its /** section gives
#           game.num_players / game.input_dims; its robot_bridge section (if any) the bridge's
#           parameters, else the defaults apply (docs/robot_bridge.md).
#   extra ros args: e.g. --params-file config/robot_bridge.yaml -p command_rate:=50.0 -r __ns:=/game
# Uses `ros2 run nash_cl_ros robot_bridge` when ros2 is on PATH, else the installed executable.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CONFIG="config/two_player.yaml"
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then CONFIG="$1"; shift; fi
# A relative CONFIG is looked up in the current directory, then in the repository.
if [ ! -f "$CONFIG" ] && [ -f "$ROOT/$CONFIG" ]; then CONFIG="$ROOT/$CONFIG"; fi
[ -f "$CONFIG" ] || { echo "robot_bridge.sh: no params file $CONFIG" >&2; exit 2; }
CONFIG="$(cd "$(dirname "$CONFIG")" && pwd)/$(basename "$CONFIG")"
set +u; . "$ROOT/scripts/env.sh"; set -u   # ROS/colcon setup files are not nounset-clean
if [ "${1:-}" = --ros-args ]; then shift; fi   # the --ros-args section is opened below
if command -v ros2 >/dev/null 2>&1; then
  exec ros2 run nash_cl_ros robot_bridge --ros-args --params-file "$CONFIG" "$@"
fi
exec "$ROOT/install/nash_cl_ros/lib/nash_cl_ros/robot_bridge" --ros-args --params-file "$CONFIG" "$@"
