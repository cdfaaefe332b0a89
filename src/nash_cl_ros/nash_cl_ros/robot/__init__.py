"""The bridge between the game graph and a robot's topics, and a simulated robot.

``bridge`` maps field paths of robot messages (geometry_msgs pose, twist, …; sensor_msgs
JointState by joint name; Float64MultiArray commands) onto the game's state vector and the
players' controls onto a command message (pure, no node); ``robot_bridge_node`` is the ROS node
that runs that mapping in place of the ``plant``. ``mujoco_sim`` (pure: MuJoCo, no ROS) and
``mujoco_robot_node`` are a MuJoCo model behind ros2_control's topics; ``mujoco_game`` plays the
lockstep game on it in one process (the measurements of docs/robots.md).

May import: ``core`` and ``graph`` (the topic contract, the teardown). Never ``recording``,
``cli``, ``bench`` or the launcher.
"""
