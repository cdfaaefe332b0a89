"""An open-loop unstable two-player linear-quadratic game whose learning diverges with
eta_a1 = 10 and converges with eta_a1 = 1 (test/core/test_divergence.py checks both, and
that an independent transcription of the laws diverges too).

A = [[-1.6, 1.1], [0.17, 0.55]] (eigenvalues -1.68 and +0.63), player 1 pushes x1, player 2
both states, and the initial weights W(0) = [-3.2, 5.5, 6.0] of both players do not stabilise it.
"""
import yaml

A = [-1.6, 1.1, 0.17, 0.55]
INITIAL_WEIGHTS = [-3.2, 5.5, 6.0]
DIVERGING_ETA_A1 = 10.0  # leaves |x| <= 100 at about t = 2.5 s (time_step 1 ms)
LEARNING_ETA_A1 = 1.0  # learns W* to 6e-3 relative in 10 s


def write_diverging_game(path, eta_a1=DIVERGING_ETA_A1, **run):
    """The game's params file at ``path``; ``run`` overrides run.* (duration, mode, ...)."""
    settings = {"time_step": 0.001, "duration": 10.0, "integrator": "euler", "mode": "lockstep",
                "initial_state": [1.0, -1.0], "record_every": 10, **run}
    document = {"/**": {"ros__parameters": {
        "game": {"name": "unstable_lq", "model": "linear", "num_players": 2, "state_dim": 2, "input_dims": [1, 1],
                 "basis_degrees": [2], "A": list(A),
                 "player_1": {"B": [1.0, 0.0], "Q": [2.0, 0.0, 0.0, 1.0], "R": [1.0, 0.5]},
                 "player_2": {"B": [0.5, 1.0], "Q": [1.0, 0.0, 0.0, 2.0], "R": [0.5, 1.0]}},
        "run": settings}}}
    for i in (1, 2):
        document[f"/**/player_{i}"] = {"ros__parameters": {"learner": {
            "eta_c1": 1.0, "eta_c2": 1.0, "eta_a1": float(eta_a1), "eta_a2": 0.01, "beta": 1.0, "nu": 0.005,
            "gamma_max": 10000.0, "gamma_initial": 100.0,
            "critic_initial": list(INITIAL_WEIGHTS), "actor_initial": list(INITIAL_WEIGHTS),
            "extrapolation": {"kind": "grid", "low": [-1.0, -1.0], "high": [1.0, 1.0], "counts": [5, 5]}}}}
    path.write_text(yaml.safe_dump(document))
    return path
