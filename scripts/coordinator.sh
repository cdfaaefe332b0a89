#!/usr/bin/env bash
# Start the coordinator node alone: scripts/coordinator.sh [CONFIG] [ROS ARGS...]
# e.g. scripts/coordinator.sh config/two_player.yaml -r __ns:=/my_game
exec "$(dirname "${BASH_SOURCE[0]}")/_run_node.sh" coordinator "$@"
