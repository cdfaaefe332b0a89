#!/usr/bin/env bash
# Start the plant node alone: scripts/plant.sh [CONFIG] [RUN OPTIONS] [ROS ARGS...]
# e.g. scripts/plant.sh config/two_player.yaml --namespace /my_game --mode realtime --hosts subnet
exec "$(dirname "${BASH_SOURCE[0]}")/_run_node.sh" plant "$@"
