# The default two-player game (Vamvoudakis & Lewis 2011) with f and every g_i unknown to the
# players: each identifies f(x) = Y(x) theta and g_i(x) = [0; a_i + b_i cos 2x1 + c_i sin 4x1^2]
# (the model's input basis, core/games/models.py) from theta_hat(0) = 0 and g_hat(0) = 0
# (identifier.identify_inputs, docs/unknown-drift.md). The critic and actor wait for the
# identifier's model; the excitation (auto) probes while the stack is ill-conditioned.
/**:
  ros__parameters:
    game:
      name: vamvoudakis_lewis_2011_unknown_inputs
      model: vamvoudakis_lewis_2011
      num_players: 2
      state_dim: 2
      input_dims: [1, 1]
      basis_degrees: [2]          # sigma = [x1^2, x1 x2, x2^2]
      player_1:
        Q: [2.0, 0.0, 0.0, 2.0]   # row-major n x n
        R: [2.0, 2.0]             # R_11, R_12, each m_j x m_j row-major
        ideal_weights: [0.5, 0.0, 1.0]
      player_2:
        Q: [1.0, 0.0, 0.0, 1.0]
        R: [1.0, 1.0]             # R_21, R_22
        ideal_weights: [0.25, 0.0, 0.5]
    run:
      time_step: 0.001
      duration: 10.0
      integrator: euler
      mode: lockstep
      initial_state: [1.0, 1.0]
      record_every: 10
/**/player_1:
  ros__parameters:
    learner:
      eta_c1: 1.0
      eta_c2: 1.5
      eta_a1: 10.0
      eta_a2: 0.1
      beta: 3.0
      nu: 0.005
      gamma_max: 10000.0
      gamma_initial: 100.0
      critic_initial: [3.0, 3.0, 3.0]
      actor_initial: [3.0, 3.0, 3.0]
      extrapolation:
        kind: grid
        low: [-2.0, -2.0]
        high: [2.0, 2.0]
        counts: [5, 5]
      identifier:
        enabled: true
        theta_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        gain: 0.0                 # 0 = auto (the stack's least-squares gain, stable at any step)
        stack_size: 30
        window: 50                # steps per integral pair
        pair_form: integral
        identify_inputs: true     # g_i too: the unknowns are [theta; theta_g], 12 values
        excitation:
          mode: auto              # probes while the larger stack is ill-conditioned
/**/player_2:
  ros__parameters:
    learner:
      eta_c1: 1.0
      eta_c2: 1.0
      eta_a1: 10.0
      eta_a2: 0.1
      beta: 3.0
      nu: 0.005
      gamma_max: 10000.0
      gamma_initial: 100.0
      critic_initial: [3.0, 3.0, 3.0]
      actor_initial: [3.0, 3.0, 3.0]
      extrapolation:
        kind: grid
        low: [-2.0, -2.0]
        high: [2.0, 2.0]
        counts: [5, 5]
      identifier:
        enabled: true
        theta_initial: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        gain: 0.0                 # 0 = auto (the stack's least-squares gain, stable at any step)
        stack_size: 30
        window: 50                # steps per integral pair
        pair_form: integral
        identify_inputs: true     # g_i too: the unknowns are [theta; theta_g], 12 values
        excitation:
          mode: auto              # probes while the larger stack is ill-conditioned
