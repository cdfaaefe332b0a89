"""Monolithic closed-loop simulator: plant and every player's learner in one process.

The node graph exchanges messages once per step and so integrates with explicit
Euler; ``integrator="euler"`` here is that same discretisation step for step.
RK4 integrates the joint ODE (plant and learners together) as a reference.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .config import GameConfig
from .errors import ConfigError
from .game import Game
from .learner import Learner, LearnerState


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
    )


@dataclass
class Trajectory:
    """Samples every ``record_every`` steps; arrays indexed [sample, player, ...]."""

    time: np.ndarray
    state: np.ndarray
    controls: np.ndarray  # (S, sum m_i), players' inputs concatenated
    critic: np.ndarray
    actor: np.ndarray
    gamma_norm: np.ndarray
    bellman_error: np.ndarray
    cx: np.ndarray
    rank: np.ndarray
    steps: int
    wall_time_s: float
    final_state: np.ndarray
    final_learner: LearnerState


class Simulator:
    def __init__(self, config: GameConfig):
        self.config = config
        self.game = config.game.build()
        self.learner = build_learner(config, self.game)
        self.probing = [s.probing for s in config.players]

        self._probed = any(probe.amplitude > 0 for probe in self.probing)

    def derivatives(self, t: float, state: np.ndarray, learner_state: LearnerState):
        """x' (eq. Dynamics) and the learners' rates (eqs. CriticUpdate, ActorUpdate) at one instant."""
        terms = self.game.point_terms(state[None, :])
        controls = self.game.policy(terms, learner_state.actor)  # padded (N, m_max)
        if self._probed:
            controls = controls + np.stack([probe.signal(t, controls.shape[1]) for probe in self.probing])
        evaluation = self.learner.evaluate(state, learner_state, learner_state.actor, terms)
        return self.game.state_derivative(terms, controls), evaluation, controls

    def run(self, duration: float | None = None, record_every: int | None = None) -> Trajectory:
        run = self.config.run
        h = run.time_step
        steps = run.num_steps if duration is None else int(round(duration / h))
        every = run.record_every if record_every is None else record_every
        if steps < 1:
            raise ConfigError("run.duration", f"gives no steps at time_step {h}")
        state = np.array(run.initial_state, dtype=float)
        learner_state = initial_learner_state(self.config)
        samples = {key: [] for key in ("time", "state", "controls", "critic", "actor", "gamma_norm", "delta", "cx", "rank")}
        started = time.perf_counter()
        # A diverging run overflows on the way; the check below reports it as an error (numpy's
        # overflow warnings before it would only be noise).
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(steps + 1):
                t = k * h
                xdot, evaluation, controls = self.derivatives(t, state, learner_state)
                if k % every == 0 or k == steps:
                    cx, rank = self.learner.assumption1(evaluation)
                    for key, value in (
                        ("time", t), ("state", state.copy()), ("controls", np.concatenate([controls[i, :m] for i, m in enumerate(self.game.input_dims)])),
                        ("critic", learner_state.critic.copy()), ("actor", learner_state.actor.copy()),
                        ("gamma_norm", np.linalg.norm(learner_state.gamma, 2, axis=(1, 2))),
                        ("delta", evaluation.delta[:, 0].copy()), ("cx", cx), ("rank", rank),
                    ):
                        samples[key].append(value)
                if k == steps:
                    break
                if run.integrator == "euler":
                    state = state + h * xdot
                    learner_state.flat += h * evaluation.rate.flat  # in place: this loop owns the state
                else:
                    state, learner_state = self._rk4(t, h, state, learner_state, xdot, evaluation.rate)
                # One sum propagates any inf or NaN, and a non-finite value never turns finite again,
                # so a check every 64 steps and at the end catches every divergence (within 64 steps).
                if (k % 64 == 63 or k == steps - 1) and not math.isfinite(
                    state.sum() + learner_state.critic.sum() + learner_state.actor.sum() + learner_state.gamma.sum()
                ):
                    raise FloatingPointError(f"the closed loop diverged at t = {t + h:.6g} s (non-finite state or weights); reduce run.time_step or the gains")
        wall = time.perf_counter() - started
        stacked = {key: np.array(value) for key, value in samples.items()}
        return Trajectory(
            time=stacked["time"], state=stacked["state"], controls=stacked["controls"],
            critic=stacked["critic"], actor=stacked["actor"], gamma_norm=stacked["gamma_norm"],
            bellman_error=stacked["delta"], cx=stacked["cx"], rank=stacked["rank"],
            steps=steps, wall_time_s=wall, final_state=state, final_learner=learner_state,
        )

    def _rk4(self, t, h, state, learner_state, xdot1, rate1):
        x2, s2 = state + 0.5 * h * xdot1, learner_state.axpy(0.5 * h, rate1)
        xdot2, ev2, _ = self.derivatives(t + 0.5 * h, x2, s2)
        x3, s3 = state + 0.5 * h * xdot2, learner_state.axpy(0.5 * h, ev2.rate)
        xdot3, ev3, _ = self.derivatives(t + 0.5 * h, x3, s3)
        x4, s4 = state + h * xdot3, learner_state.axpy(h, ev3.rate)
        xdot4, ev4, _ = self.derivatives(t + h, x4, s4)
        new_state = state + h / 6.0 * (xdot1 + 2 * xdot2 + 2 * xdot3 + xdot4)
        combined = LearnerState.from_flat(
            learner_state.flat + h / 6.0 * (rate1.flat + 2 * ev2.rate.flat + 2 * ev3.rate.flat + ev4.rate.flat),
            *learner_state.critic.shape,
        )
        return new_state, combined
