# The two-link arm of robot_two_link_arm.yaml with its input gains unknown too: each player
# identifies A and every B_i (model: linear; theta = vec A, theta_g = vec B_1, vec B_2) from
# theta_hat(0) = 0 and g_hat_i(0) = 0 (identifier.identify_inputs, docs/unknown-drift.md). The B
# below are then only the reference of the result table (and of report's g_hat panel): the
# players do not use them. The critic and actor wait for the identifier's first model; the
# probing lasts 2 s so that they learn while it still excites the arm; the trapezoid rule
# integrates MuJoCo's continuous-time motion to second order.
/**:
  ros__parameters:
    game:
      name: two_link_arm
      model: linear
      num_players: 2
      state_dim: 4
      input_dims: [1, 1]
      basis_degrees: [2]        # the 10 quadratic monomials of x
      A: [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, -24.0429498, 21.392616, -3.0877041, 7.4490937, 30.2903772, -79.3230366, 7.4490937, -23.6209666]
      player_1:
        B: [0.0, 0.0, 6.1754082, -14.8981874]    # g_1: shoulder motor, M(q*)^-1 column 1
        Q: [4.0, 0.0, 0.0, 0.0,  0.0, 1.0, 0.0, 0.0,  0.0, 0.0, 0.4, 0.0,  0.0, 0.0, 0.0, 0.1]
        R: [1.0, 0.5]           # R_11, R_12
      player_2:
        B: [0.0, 0.0, -14.8981874, 47.2419332]   # g_2: elbow motor, M(q*)^-1 column 2
        Q: [1.0, 0.0, 0.0, 0.0,  0.0, 4.0, 0.0, 0.0,  0.0, 0.0, 0.1, 0.0,  0.0, 0.0, 0.0, 0.4]
        R: [0.5, 1.0]           # R_21, R_22
    run:
      time_step: 0.001          # = the model's timestep: one MuJoCo step per command in lockstep
      duration: 10.0
      integrator: euler
      mode: lockstep
      initial_state: [0.02, -0.02, 0.0, 0.0]   # also the robot's q(0), dq(0)
      record_every: 10
/**/player_1:
  ros__parameters:
    learner:
      eta_c1: 1.0
      eta_c2: 10.0
      eta_a1: 200.0
      eta_a2: 0.1
      beta: 3.0
      nu: 0.005
      gamma_max: 1000000.0
      gamma_initial: 100.0
      critic_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      actor_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      extrapolation:
        kind: random
        low: [-1.0, -1.0, -5.0, -5.0]
        high: [1.0, 1.0, 5.0, 5.0]
        num_points: 100
        seed: 1
      identifier:
        enabled: true
        theta_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        window: 50                # learning steps (50 ms) per integral pair, at any sample rate ...
        window_stride: 1          # ... one ending at every sample (sliding windows) ...
        stack: accumulate         # ... all of them in the least-squares sums: sensor noise averages out
        quadrature: trapezoid
        identify_inputs: true     # A and B_1, B_2 from the data, g_hat(0) = 0
        excitation:
          mode: "on"              # both motors probe for the first two seconds (0.2 N m sinusoids)
          amplitude: 0.2
          duration: 2.0
/**/player_2:
  ros__parameters:
    learner:
      eta_c1: 1.0
      eta_c2: 10.0
      eta_a1: 200.0
      eta_a2: 0.1
      beta: 3.0
      nu: 0.005
      gamma_max: 1000000.0
      gamma_initial: 100.0
      critic_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      actor_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      extrapolation:
        kind: random
        low: [-1.0, -1.0, -5.0, -5.0]
        high: [1.0, 1.0, 5.0, 5.0]
        num_points: 100
        seed: 2
      identifier:
        enabled: true
        theta_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        window: 50                # learning steps (50 ms) per integral pair, at any sample rate ...
        window_stride: 1          # ... one ending at every sample (sliding windows) ...
        stack: accumulate         # ... all of them in the least-squares sums: sensor noise averages out
        quadrature: trapezoid
        identify_inputs: true     # A and B_1, B_2 from the data, g_hat(0) = 0
        excitation:
          mode: "on"              # both motors probe for the first two seconds (0.2 N m sinusoids)
          amplitude: 0.2
          duration: 2.0
# The simulated robot (scripts/mujoco_robot.sh; root namespace, like a ros2_control robot).
/**/mujoco_robot:
  ros__parameters:
    model_file: models/two_link_arm.xml      # relative: the current directory, else beside this file
    joints: [shoulder, elbow]                # the controller's joints: command order
    controller: effort_controller            # commands on /effort_controller/commands
    # publish_rate: unset = run.control_rate (--control-rate), else 1 / run.time_step: 1000 Hz
    command_timeout: 0.5                     # s, realtime: the held command is zeroed when older
    noise_std: 0.0
    noise_seed: 0
# The bridge: the robot's topics <-> the graph's state/control (docs/robots.md).
/**/robot_bridge:
  ros__parameters:
    state_topic: /joint_states
    state_type: sensor_msgs/msg/JointState
    state_fields: ["position[shoulder]", "position[elbow]", "velocity[shoulder]", "velocity[elbow]"]
    state_reliability: reliable
    stepped_robot: true                      # lockstep: the simulated robot steps once per command
    state_time: header                       # the robot's stamps (simulated time in lockstep)
    command_topic: /effort_controller/commands
    command_type: std_msgs/msg/Float64MultiArray
    command_fields: ["data[0]", "data[1]"]   # u_1 -> shoulder, u_2 -> elbow (the controller's joints order)
    command_rate: 0.0                        # once per complete set of controls (every player on one state)
    control_timeout: 0.5
    command_limit: 5.0                       # = the motors' ctrlrange: applied_controls are what the robot applies
    applied_fields: ["effort[shoulder]", "effort[elbow]"]   # applied_controls: the efforts the robot applied
