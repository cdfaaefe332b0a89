"""What one node of the graph computes, without ROS: a single player's learner and the plant.

Both advance by explicit Euler, one step per exchanged state, which is the
discretisation ``Simulator`` uses with ``integrator="euler"``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import GameConfig
from .errors import ConfigError
from .game import Game
from .learner import LearnerState
from .simulator import build_learner, initial_learner_state


@dataclass
class PlayerDiagnostics:
    critic_weights: np.ndarray
    actor_weights: np.ndarray
    gamma: np.ndarray
    bellman_error: float
    bellman_error_extrapolation_rms: float
    cx: float
    rank: int
    gamma_norm: float


class PlayerAgent:
    """Player ``player`` (0-based): its own critic W_ci, gain Gamma_i and actor W_ai."""

    def __init__(self, config: GameConfig, player: int, game: Game | None = None):
        if not 0 <= player < config.game.num_players:
            raise ConfigError("player_index", f"must be 1..{config.game.num_players}, got {player + 1}")
        self.config = config
        self.player = player
        self.game = game if game is not None else config.game.build()
        self.learner = build_learner(config, self.game, [player])
        self.learning = initial_learner_state(config, [player])
        self.probing = config.players[player].probing
        self.step = 0
        self._terms = (None, None)  # (state bytes, point terms): control and update of a step share them

    @property
    def actor_weights(self) -> np.ndarray:
        return self.learning.actor[0]

    def restore(self, step: int, critic, gamma, actor) -> None:
        """Resume from a published learning state (a restarted player rejoining)."""
        p = self.game.basis_size
        critic, actor = np.asarray(critic, float), np.asarray(actor, float)
        gamma = np.asarray(gamma, float).reshape(p, p)
        if critic.shape != (p,) or actor.shape != (p,):
            raise ConfigError("checkpoint", f"needs {p} critic and actor weights, got {critic.size} and {actor.size}")
        self.learning = LearnerState(critic[None].copy(), gamma[None].copy(), actor[None].copy())
        self.step = int(step)

    def _checked_bundle(self, all_actor) -> np.ndarray:
        all_actor = np.asarray(all_actor, dtype=float).reshape(self.game.num_players, self.game.basis_size).copy()
        all_actor[self.player] = self.actor_weights  # own row: always the exact local weights
        return all_actor

    def _point_terms(self, state: np.ndarray):
        key = state.tobytes()
        if self._terms[0] != key:
            self._terms = (key, self.game.point_terms(state[None, :]))
        return self._terms[1]

    def control(self, state, time: float) -> np.ndarray:
        """u_i at x_k (eq. Vu), plus this player's probing signal if it has one.

        u_i needs only this player's own W_ai, not the others' (so a node can send it as
        soon as x_k arrives, before the bundle of step k).
        """
        terms = self._point_terms(np.asarray(state, dtype=float))
        i = self.player
        u = (self.actor_weights @ terms.policy_gain[0, i])[: self.game.input_dims[i]]
        return u + self.probing.signal(time, u.size)

    def update(self, state, all_actor, time_step: float, diagnostics: bool = True):
        """One Euler step of eqs. CriticUpdate and ActorUpdate from x_k and the bundle of step k.

        Returns the PlayerDiagnostics, or None with ``diagnostics=False`` (a node that
        publishes them only every few steps skips c_x, rank and ||Gamma|| in between).
        """
        state = np.asarray(state, dtype=float)
        evaluation = self.learner.evaluate(state, self.learning, self._checked_bundle(all_actor), self._point_terms(state))
        if diagnostics:
            cx, rank = self.learner.assumption1(evaluation)
            rms = self.learner.extrapolation_rms(evaluation)
        self.learning = self.learning.axpy(time_step, evaluation.rate)
        self.step += 1
        if not (np.all(np.isfinite(self.learning.critic)) and np.all(np.isfinite(self.learning.actor))):
            raise FloatingPointError(f"player {self.player + 1}: weights became non-finite at step {self.step}")
        if not diagnostics:
            return None
        gamma = self.learning.gamma[0]
        return PlayerDiagnostics(
            critic_weights=self.learning.critic[0].copy(),
            actor_weights=self.learning.actor[0].copy(),
            gamma=gamma.copy(),
            bellman_error=float(evaluation.delta[0, 0]),
            bellman_error_extrapolation_rms=float(rms[0]),
            cx=float(cx[0]),
            rank=int(rank[0]),
            gamma_norm=float(np.linalg.eigvalsh(gamma)[-1]),
        )


class PlantAgent:
    """x_{k+1} = x_k + h (f(x_k) + sum_i g_i(x_k) u_i) (eq. Dynamics, explicit Euler)."""

    def __init__(self, game: Game, initial_state, time_step: float):
        self.game = game
        self.state = np.asarray(initial_state, dtype=float).copy()
        if self.state.shape != (game.state_dim,):
            raise ConfigError("run.initial_state", f"must have {game.state_dim} values, got {self.state.size}")
        self.time_step = float(time_step)
        self.step = 0

    @property
    def time(self) -> float:
        return self.step * self.time_step

    def advance(self, controls) -> np.ndarray:
        """Apply one control per player (each of its own length) for one step."""
        for i, (u, m) in enumerate(zip(controls, self.game.input_dims)):
            if np.asarray(u).shape != (m,):
                raise ConfigError("control", f"player {i + 1} must send {m} values, got {np.asarray(u).size}")
        terms = self.game.point_terms(self.state[None, :])
        self.state = self.state + self.time_step * self.game.state_derivative(terms, self.game.pad_controls(controls))
        self.step += 1
        if not np.all(np.isfinite(self.state)):
            raise FloatingPointError(f"plant state became non-finite at step {self.step}")
        return self.state
