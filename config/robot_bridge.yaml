# Robot bridge for the two-player game (config/two_player.yaml: n = 2, m = [1, 1]) on a
# holonomic planar robot: x = (position.x, position.y) of its pose, player 1 drives linear.x
# and player 2 linear.y. Use with the game file, which gives game.num_players/input_dims:
#   scripts/robot_bridge.sh config/two_player.yaml --params-file config/robot_bridge.yaml
# Every key is explained in docs/robots.md.
/**/robot_bridge:
  ros__parameters:
    state_topic: robot/odom_pose
    state_type: geometry_msgs/msg/PoseStamped
    state_fields: [position.x, position.y]   # relative to .pose (= pose.position.x, ...)
    state_reliability: best_effort           # matches reliable and best-effort publishers
    command_topic: robot/cmd_vel
    command_type: geometry_msgs/msg/Twist
    command_fields: [linear.x, linear.y]     # u_1, then u_2
    command_rate: 20.0                       # Hz; 0.0 = once per complete set of controls
    control_timeout: 0.5                     # s; a silent player's components are zeroed
    command_limit: 1.0                       # |component| <= 1; 0.0 = no limit
