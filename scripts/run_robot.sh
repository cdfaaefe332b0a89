#!/usr/bin/env bash
# Run a game on the simulated MuJoCo robot: the robot (mujoco_robot), the bridge, the players,
# the coordinator and the recorder, one process each; the result table at the end.
#   scripts/run_robot.sh [CONFIG] [RUN OPTIONS] [--out DIR] [--one-process] [--json FILE] [--quiet]
# CONFIG defaults to config/robot_two_link_arm.yaml (its mujoco_robot and robot_bridge sections
# configure the robot and the bridge); the options are run_game.sh's. docs/robots.md.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
CONFIG=config/robot_two_link_arm.yaml
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then CONFIG="$1"; shift; fi
if [ ! -f "$CONFIG" ] && [ -f "$ROOT/$CONFIG" ]; then CONFIG="$ROOT/$CONFIG"; fi
CONFIG="$(cd "$(dirname "$CONFIG")" && pwd)/$(basename "$CONFIG")"
exec "$ROOT/scripts/run_game.sh" "$CONFIG" --robot "$@"
