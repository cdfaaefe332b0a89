"""Generated N-player linear-quadratic games, for benchmarks and scaling tests."""
from __future__ import annotations

import numpy as np

from .sections import GameConfig


def lq_game_sections(num_players: int, state_dim: int = 2, num_points: int = 25, duration: float = 1.0, seed: int = 0):
    """(shared, nodes) parameter trees of a stable N-player LQ game with one input per player."""
    rng = np.random.default_rng(seed)
    A = -np.eye(state_dim) + 0.3 * rng.normal(size=(state_dim, state_dim)) / np.sqrt(state_dim)
    game = {
        "name": f"lq_{num_players}_players",
        "model": "linear",
        "num_players": num_players,
        "state_dim": state_dim,
        "input_dims": [1] * num_players,
        "basis_degrees": [2],
        "A": A.ravel().tolist(),
    }
    for i in range(num_players):
        B = np.zeros(state_dim)
        B[i % state_dim] = 1.0
        R = [1.0 if j == i else 0.1 for j in range(num_players)]
        game[f"player_{i + 1}"] = {"B": B.tolist(), "Q": np.eye(state_dim).ravel().tolist(), "R": R}
    shared = {
        "game": game,
        "run": {"time_step": 0.001, "duration": duration, "integrator": "euler", "mode": "lockstep",
                "initial_state": [1.0] * state_dim, "record_every": 100},
    }
    p = state_dim * (state_dim + 1) // 2
    learner = {
        "eta_c1": 1.0, "eta_c2": 1.0, "eta_a1": 10.0, "eta_a2": 0.01, "beta": 1.0, "nu": 0.005,
        "gamma_max": 1e4, "gamma_initial": 100.0, "critic_initial": [1.0] * p, "actor_initial": [1.0] * p,
        "extrapolation": {"kind": "random", "low": [-1.0] * state_dim, "high": [1.0] * state_dim, "num_points": num_points, "seed": 1},
    }
    if num_points == 0:
        learner["extrapolation"] = {"kind": "none"}
    nodes = {f"player_{i + 1}": {"learner": dict(learner)} for i in range(num_players)}
    return shared, nodes


def lq_game_config(num_players: int, state_dim: int = 2, num_points: int = 25, duration: float = 1.0, seed: int = 0) -> GameConfig:
    shared, nodes = lq_game_sections(num_players, state_dim, num_points, duration, seed)
    return GameConfig.from_sections(shared, nodes, source=f"generated:lq_{num_players}")


def write_params_file(path, shared: dict, nodes: dict) -> None:
    """Write the trees as a ROS 2 params file (node sections match in any namespace)."""
    import yaml

    document = {"/**": {"ros__parameters": shared}}
    document.update({f"/**/{name}": {"ros__parameters": tree} for name, tree in nodes.items()})
    with open(path, "w") as handle:
        yaml.safe_dump(document, handle, sort_keys=False)
