#!/usr/bin/env bash
# Run a game as a ROS 2 graph, one process per node (plant, coordinator, player_1..N, recorder):
#   scripts/run_game.sh [CONFIG] [--duration S] [--mode lockstep|realtime] [--out DIR] [--json FILE]
#                       [--no-record] [--namespace NS] [--control-rate HZ]
# Sets the workspace up on first use. With no arguments: the default two-player game.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
set +u; . scripts/env.sh; set -u   # sets up on first use; ROS setup files are not nounset-clean
exec python -m nash_cl_ros.launch_game "$@"
