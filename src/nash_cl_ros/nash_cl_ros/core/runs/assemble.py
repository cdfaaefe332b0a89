"""Assembling a run's learners from a GameConfig: the players' learning state at t = 0, the
vectorised Learner over a set of players, each player's identifier and the plant's
measurement noise. Shared by the serial simulator, the batched core and the player nodes."""
from __future__ import annotations

import numpy as np

from ..config.sections import GameConfig
from ..errors import ConfigError
import dataclasses

from ..games.game import Game
from ..games.input_gains import EstimatedInputsModel, InputGainBasis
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


def input_basis_of(config: GameConfig, game: Game, players=None) -> InputGainBasis | None:
    """The parameterisation of the g_j (core.games.input_gains) when one of ``players``
    identifies f (to identify its g_j as well, or to check the given ones), else None."""
    players = range(config.game.num_players) if players is None else players
    if not any(config.players[i].identifier.enabled for i in players):
        return None
    return InputGainBasis.of(game.model)


def identifies_inputs(config: GameConfig, players) -> bool:
    """Whether the players ``players`` (all or none of them) identify their input gains."""
    flags = {config.players[i].identifier.enabled and config.players[i].identifier.identify_inputs for i in players}
    for i in players:
        settings = config.players[i].identifier
        if settings.identify_inputs and not settings.enabled:
            raise ConfigError(f"player_{i + 1}.learner.identifier.identify_inputs", "needs identifier.enabled: true "
                                                                                   "(the g_i are identified with f)")
    if len(flags) > 1:
        raise ConfigError("identifier.identify_inputs", "must be the same for every player learned in one process "
                                                        "(one learner, one estimate of the g_i); the graph runs each player alone")
    return flags.pop() if flags else False


def estimated_game(config: GameConfig, game: Game, basis: InputGainBasis | None, player: int) -> Game:
    """The game as player ``player`` sees it when it identifies its input gains: f and the costs
    as given, g_j = G_j(x) theta_g_hat from input_gains_initial (zeros by default)."""
    settings = config.players[player].identifier
    prefix = f"player_{player + 1}.learner.identifier"
    if basis is None:
        raise ConfigError(f"{prefix}.identify_inputs", "the model's g_i are neither constant nor given a basis "
                                                       "(input_basis(X) -> (M, n, m_i, r_i) list); give the model one")
    initial = np.zeros(basis.size) if not settings.input_gains_initial else np.asarray(settings.input_gains_initial, float)
    if initial.shape != (basis.size,):
        raise ConfigError(f"{prefix}.input_gains_initial", f"must have {basis.size} values (the input gains' parameters, "
                                                           f"player 1 first), got {initial.size}")
    return dataclasses.replace(game, model=EstimatedInputsModel(game.model, basis, initial))


def build_identifier(config: GameConfig, game: Game, player: int, learner: Learner,
                     input_basis: InputGainBasis | None = None) -> Identifier | None:
    """Player ``player``'s identifier (None when it knows f). The region that bounds an explicit
    gain: its extrapolation points and x(0)."""
    settings = config.players[player].identifier
    if not settings.enabled:
        return None
    if config.run.integrator != "euler":
        raise ConfigError("run.integrator", "the identifier's integral pairs are exact for the graph's explicit Euler step; use euler")
    points = np.vstack([config.players[player].extrapolation.build(game.state_dim), np.asarray(config.run.initial_state, float)[None]])
    region = game.model.drift_regressor(points) if settings.gain > 0 else None
    return Identifier(settings, learner.num_drift_params, config.run.time_step, player, region, input_basis,
                      config.run.substeps)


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
