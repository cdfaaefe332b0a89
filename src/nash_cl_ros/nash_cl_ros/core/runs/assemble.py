"""Assembling a run's learners from a GameConfig: the players' learning state at t = 0, the
vectorised Learner over a set of players, each player's identifier and the plant's
measurement noise. Shared by the serial simulator, the batched core and the player nodes."""
from __future__ import annotations

import numpy as np

from ..config.sections import GameConfig
from ..errors import ConfigError
from ..games.game import Game
from ..learning.identifier import Identifier
from ..learning.learner import Learner, LearnerState


def initial_learner_state(config: GameConfig, players=None) -> LearnerState:
    players = range(config.game.num_players) if players is None else players
    p = config.game.basis_size
    settings = [config.players[i] for i in players]
    return LearnerState(
        critic=np.array([s.critic_initial for s in settings], dtype=float),
        gamma=np.stack([s.gamma_initial * np.eye(p) for s in settings]),
        actor=np.array([s.actor_initial for s in settings], dtype=float),
    )


def build_learner(config: GameConfig, game: Game, players=None) -> Learner:
    players = list(range(config.game.num_players)) if players is None else list(players)
    return Learner(
        game,
        players,
        [config.players[i].gains for i in players],
        [config.players[i].extrapolation.build(game.state_dim) for i in players],
        identified=[config.players[i].identifier.enabled for i in players],
    )


def build_identifier(config: GameConfig, game: Game, player: int, learner: Learner) -> Identifier | None:
    """Player ``player``'s identifier (None when it knows f). The region that bounds an explicit
    gain: its extrapolation points and x(0)."""
    settings = config.players[player].identifier
    if not settings.enabled:
        return None
    if config.run.integrator != "euler":
        raise ConfigError("run.integrator", "the identifier's integral pairs are exact for the graph's explicit Euler step; use euler")
    points = np.vstack([config.players[player].extrapolation.build(game.state_dim), np.asarray(config.run.initial_state, float)[None]])
    region = game.model.drift_regressor(points) if settings.gain > 0 else None
    return Identifier(settings, learner.num_drift_params, config.run.time_step, player, region)


class MeasurementNoise:
    """Seeded Gaussian noise on the published state, one draw of n values per step, in step order
    (the plant node draws the same sequence)."""

    def __init__(self, sigma: float, seed: int, state_dim: int):
        self.sigma = float(sigma)
        self._rng = np.random.default_rng(seed)
        self._n = state_dim

    def measure(self, state: np.ndarray) -> np.ndarray:
        if self.sigma == 0.0:
            return state
        return state + self._rng.normal(0.0, self.sigma, self._n)
