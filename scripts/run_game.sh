#!/usr/bin/env bash
# Run a game as a ROS 2 graph, one process per node (plant, coordinator, player_1..N, recorder):
#   scripts/run_game.sh [CONFIG] [RUN OPTIONS] [--out DIR] [--nodes LIST] [--one-process] [--json FILE] [--timeout S] [--quiet]
#   --one-process: the nodes started here in one process, each its own node on one EventsExecutor (the recorder apart)
#   RUN OPTIONS, the same words as every node script: --duration S --mode lockstep|realtime
#   --control-rate HZ --learning-rate HZ --namespace NS --hosts local|subnet --no-record ...
# Sets the workspace up on first use. With no arguments: the default two-player game.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
set +u; . scripts/env.sh; set -u   # sets up on first use; ROS setup files are not nounset-clean
exec python -m nash_cl_ros.launch "$@"
