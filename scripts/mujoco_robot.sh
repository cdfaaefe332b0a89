#!/usr/bin/env bash
# Start the simulated MuJoCo robot alone: scripts/mujoco_robot.sh [CONFIG] [RUN OPTIONS] [ROS ARGS...]
# e.g. scripts/mujoco_robot.sh config/robot_two_link_arm.yaml --mode realtime
# Like a ros2_control robot it runs in the root namespace (joint_states, <controller>/commands)
# unless --namespace or -r __ns:=... says otherwise.
exec "$(dirname "${BASH_SOURCE[0]}")/_run_node.sh" mujoco_robot "$@" -r __ns:=/
