# Open-loop unstable two-player linear-quadratic game (A has eigenvalues -1.68 and +0.63);
# the initial weights W(0) = [-3.2, 5.5, 6.0] do not stabilise it. Its learning converges with
# eta_a1 = 1 and diverges with eta_a1 = 10 (the game of test/diverging_game.py); W* comes from
# the coupled Riccati equations (core/analysis/references.py). Used by docs/sweeps.md.
/**:
  ros__parameters:
    game:
      name: unstable_lq
      model: linear
      num_players: 2
      state_dim: 2
      input_dims: [1, 1]
      basis_degrees: [2]
      A: [-1.6, 1.1,
          0.17, 0.55]
      player_1:
        B: [1.0, 0.0]
        Q: [2.0, 0.0, 0.0, 1.0]
        R: [1.0, 0.5]
      player_2:
        B: [0.5, 1.0]
        Q: [1.0, 0.0, 0.0, 2.0]
        R: [0.5, 1.0]
    run:
      time_step: 0.001
      duration: 10.0
      integrator: euler
      mode: lockstep
      initial_state: [1.0, -1.0]
      record_every: 10
/**/player_1:
  ros__parameters:
    learner: &learner
      eta_c1: 1.0
      eta_c2: 1.0
      eta_a1: 1.0
      eta_a2: 0.01
      beta: 1.0
      nu: 0.005
      gamma_max: 10000.0
      gamma_initial: 100.0
      critic_initial: [-3.2, 5.5, 6.0]
      actor_initial: [-3.2, 5.5, 6.0]
      extrapolation:
        kind: grid
        low: [-1.0, -1.0]
        high: [1.0, 1.0]
        counts: [5, 5]
/**/player_2:
  ros__parameters:
    learner: *learner
