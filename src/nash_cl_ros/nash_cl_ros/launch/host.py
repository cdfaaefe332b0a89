"""A machine's nodes in one process, the robot's and the bridge's too (``run_game.sh
--one-process``): graph.process's host with every kind of game node.

    python -m nash_cl_ros.launch.host NODE [NODE ...] [RUN OPTIONS] [--ros-args ... --params-file F]

NODE is ``plant``, ``coordinator``, ``player:I``, ``robot_bridge`` or ``mujoco_robot``, each at
most once. Every node is its own rclpy Node (its own name, namespace, parameters), all on one
EventsExecutor, the way a component container hosts nodes; the robot is in the root namespace
like a ros2_control robot, the others in the graph's. The process ends once every game node
(plant, coordinator, players) is done, the bridge sending its zero command last, or on a
node's failure, after one line naming it.
"""
from __future__ import annotations

import sys


def main(args=None) -> int:
    from ..graph.coordinator_node import CoordinatorNode
    from ..graph.plant_node import PlantNode
    from ..graph.player_node import PlayerNode
    from ..graph.process import main as host_main
    from ..robot.mujoco_robot_node import MujocoRobot, params_file_dirs
    from ..robot.robot_bridge_node import RobotBridge

    dirs = params_file_dirs(list(sys.argv if args is None else args))
    classes = {"plant": PlantNode, "coordinator": CoordinatorNode, "player": PlayerNode, "robot_bridge": RobotBridge,
               "mujoco_robot": lambda **kwargs: MujocoRobot(dirs, **kwargs)}
    return host_main(args, classes, root_namespace=("mujoco_robot",), prog="host")


if __name__ == "__main__":
    main()
