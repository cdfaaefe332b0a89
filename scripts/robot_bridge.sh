#!/usr/bin/env bash
# Start the robot bridge: scripts/robot_bridge.sh [CONFIG] [RUN OPTIONS] [ROS ARGS...]
#   CONFIG: ROS 2 params file (default config/two_player.yaml). Its /** section gives
#           game.num_players / game.input_dims; its robot_bridge section (if any) the bridge's
#           parameters, else the defaults apply (docs/robots.md).
#   ROS ARGS: e.g. --params-file config/robot_bridge.yaml -p command_rate:=50.0 -r __ns:=/game
# Namespace /nash_cl (the graph's) unless -r __ns:=... is given.
exec "$(dirname "${BASH_SOURCE[0]}")/_run_node.sh" robot_bridge "$@"
