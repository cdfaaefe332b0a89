#!/usr/bin/env bash
# Start the plant node alone: scripts/plant.sh [CONFIG] [ROS ARGS...]
# e.g. scripts/plant.sh config/two_player.yaml -r __ns:=/my_game -p run.mode:=realtime
exec "$(dirname "${BASH_SOURCE[0]}")/_run_node.sh" plant "$@"
