# Three-player linear-quadratic game, n = 3, one input per player. Its
# feedback-Nash solution V_i = x' P_i x comes from the coupled algebraic Riccati
# equations (nash_cl_ros.core.analysis.references.solve_coupled_riccati), so the learned
# critic weights can be checked exactly.
/**:
  ros__parameters:
    game:
      name: three_player_lq
      model: linear
      num_players: 3
      state_dim: 3
      input_dims: [1, 1, 1]
      basis_degrees: [2]        # [x1^2, x1x2, x1x3, x2^2, x2x3, x3^2]
      A: [-1.0,  1.0,  0.0,
           0.0, -1.5,  0.5,
           0.5,  0.0, -2.0]
      player_1:
        B: [1.0, 0.0, 0.0]
        Q: [2.0, 0.0, 0.0,  0.0, 1.0, 0.0,  0.0, 0.0, 1.0]
        R: [1.0, 0.5, 0.5]      # R_11, R_12, R_13
      player_2:
        B: [0.0, 1.0, 0.0]
        Q: [1.0, 0.0, 0.0,  0.0, 2.0, 0.0,  0.0, 0.0, 1.0]
        R: [0.5, 1.0, 0.5]
      player_3:
        B: [0.0, 0.0, 1.0]
        Q: [1.0, 0.0, 0.0,  0.0, 1.0, 0.0,  0.0, 0.0, 2.0]
        R: [0.5, 0.5, 1.0]
    run:
      time_step: 0.001
      duration: 10.0
      integrator: euler
      mode: lockstep
      initial_state: [1.0, -1.0, 0.5]
      record_every: 10
/**/player_1:
  ros__parameters:
    learner:
      eta_c1: 1.0
      eta_c2: 2.0
      eta_a1: 10.0
      eta_a2: 0.01
      beta: 1.0
      nu: 0.005
      gamma_max: 10000.0
      gamma_initial: 100.0
      critic_initial: [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]
      actor_initial: [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]
      extrapolation:
        kind: random
        low: [-1.0, -1.0, -1.0]
        high: [1.0, 1.0, 1.0]
        num_points: 50
        seed: 1
/**/player_2:
  ros__parameters:
    learner:
      eta_c1: 1.0
      eta_c2: 2.0
      eta_a1: 10.0
      eta_a2: 0.01
      beta: 1.0
      nu: 0.005
      gamma_max: 10000.0
      gamma_initial: 100.0
      critic_initial: [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]
      actor_initial: [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]
      extrapolation:
        kind: random
        low: [-1.0, -1.0, -1.0]
        high: [1.0, 1.0, 1.0]
        num_points: 50
        seed: 2
/**/player_3:
  ros__parameters:
    learner:
      eta_c1: 1.0
      eta_c2: 2.0
      eta_a1: 10.0
      eta_a2: 0.01
      beta: 1.0
      nu: 0.005
      gamma_max: 10000.0
      gamma_initial: 100.0
      critic_initial: [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]
      actor_initial: [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]
      extrapolation:
        kind: random
        low: [-1.0, -1.0, -1.0]
        high: [1.0, 1.0, 1.0]
        num_points: 50
        seed: 3
