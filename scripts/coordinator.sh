#!/usr/bin/env bash
# Start the coordinator node alone: scripts/coordinator.sh [CONFIG] [RUN OPTIONS] [ROS ARGS...]
# e.g. scripts/coordinator.sh config/two_player.yaml --namespace /my_game --hosts subnet
exec "$(dirname "${BASH_SOURCE[0]}")/_run_node.sh" coordinator "$@"
