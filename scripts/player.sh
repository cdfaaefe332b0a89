#!/usr/bin/env bash
# Start player INDEX alone: scripts/player.sh INDEX [CONFIG] [RUN OPTIONS] [ROS ARGS...]
# The node is player_INDEX (its params-file section is /**/player_INDEX), e.g.
#   scripts/player.sh 2 config/two_player.yaml --duration 2 --hosts subnet
set -euo pipefail
[ $# -ge 1 ] && [[ "$1" =~ ^[0-9]+$ ]] || { echo "usage: scripts/player.sh INDEX [CONFIG] [RUN OPTIONS] [ROS ARGS...]" >&2; exit 2; }
INDEX="$1"; shift
CONFIG=()
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then CONFIG=("$1"); shift; fi
exec "$(dirname "${BASH_SOURCE[0]}")/_run_node.sh" player "${CONFIG[@]}" "$@" --ros-args -r __node:=player_"$INDEX" -p player_index:="$INDEX" --
