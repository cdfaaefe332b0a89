"""The largest explicit-Euler step the learning laws can take, estimated before a run.

The critic and actor laws (eqs. CriticUpdate, ActorUpdate) are a nonlinear ODE in
(W_c, W_a); explicit Euler with step h is stable on a linear y' = J y only if
|1 + h lambda| < 1 for every eigenvalue lambda of J, i.e. h < -2 Re(lambda) / |lambda|^2.
The normalised critic gain makes the critic's own block stiff: each point contributes
Gamma omega omega' / rho with rho = 1 + nu omega' Gamma omega, up to 1/nu, so eta_c / nu sets
its fastest rate; the actor's own block decays at eta_a1 + eta_a2. Both blocks are taken by
central differences at x(0) and the initial weights, with Gamma at Gamma(0) and at its
saturation Gamma_bar I (the least-squares gain grows towards it), and the smallest limit is
kept. The coupling between the two is the learning itself: at a start where omega vanishes
(theta_hat(0) = 0 and W_a(0) = 0, say) its linearisation is a saddle that says nothing of the
step, and there the critic's block is zero and sets no limit. It is an estimate at the start
of the run (the weights and the state move on): a step above it is warned about, one above
``REFUSE_FACTOR`` times it refused.
"""
from __future__ import annotations

import math

import numpy as np

from .assemble import build_learner, initial_learner_state
from ..errors import ConfigError
from ..learning.learner import LearnerState

REFUSE_FACTOR = 1.5  # a step this far above the estimate diverged on every game tried (the default at 10 ms)


def learning_step_limit(config, game=None, players=None) -> float:
    """The estimated largest stable Euler step (s) of the laws of ``players`` (0-based; default
    all). The actor weights of players outside ``players`` are taken equal to the first local
    player's initial ones (a player node knows only its own)."""
    game = game if game is not None else config.game.build()
    players = list(range(config.game.num_players)) if players is None else list(players)
    learner = build_learner(config, game, players)
    start = initial_learner_state(config, players)
    x0 = np.asarray(config.run.initial_state, dtype=float)
    P, p = start.critic.shape
    all_actor = np.tile(start.actor[0], (game.num_players, 1))
    all_actor[players] = start.actor
    theta = None
    if len(learner.identified):
        theta = np.zeros((len(learner.identified), learner.num_drift_params))
        for row, k in enumerate(learner.identified):
            initial = config.players[players[k]].identifier.theta_initial
            if len(initial):
                theta[row] = initial
    y0 = np.concatenate([start.critic.ravel(), start.actor.ravel()])
    n = P * p
    limits = []
    for gamma in (start.gamma, np.stack([config.players[i].gains.gamma_max * np.eye(p) for i in players])):
        def rate(y):
            critic, actor = y[:n].reshape(P, p), y[n:].reshape(P, p)
            everyone = all_actor.copy()
            everyone[players] = actor
            evaluation = learner.evaluate(x0, LearnerState(critic, gamma, actor), everyone, theta=theta)
            return np.concatenate([evaluation.rate.critic.ravel(), evaluation.rate.actor.ravel()])

        jacobian = np.empty((y0.size, y0.size))
        for k in range(y0.size):
            delta = 1e-6 * max(1.0, abs(y0[k]))
            step = np.zeros_like(y0)
            step[k] = delta
            jacobian[:, k] = (rate(y0 + step) - rate(y0 - step)) / (2.0 * delta)
        for block in (jacobian[:n, :n], jacobian[n:, n:]):  # the critic's own, the actor's own
            eigenvalues = np.linalg.eigvals(block)
            decaying = eigenvalues[eigenvalues.real < 0]  # growing modes are the ODE's own, not the step's
            if decaying.size:
                limits.append(float(np.min(-2.0 * decaying.real / np.abs(decaying) ** 2)))
    return min(limits, default=np.inf)


def check_learning_step(config, step: float, parameter: str, advice, game=None, players=None) -> str | None:
    """Refuse (ConfigError naming ``parameter``) a learning step above REFUSE_FACTOR times the
    estimated limit, or return a warning for one above it; None when it is within.
    ``advice(limit)`` says what would work (e.g. the learning rate to use). run.step_check
    (refuse, warn, off) chooses."""
    mode = config.run.step_check
    if mode == "off":
        return None
    limit = learning_step_limit(config, game, players)
    if step <= limit:
        return None
    text = (f"the learning laws' Euler step {1e3 * step:.4g} ms is above the largest stable step estimated at the "
            f"start, {1e3 * limit:.3g} ms; {advice(limit)}")
    if mode == "refuse" and step > REFUSE_FACTOR * limit:
        raise ConfigError(parameter, text + " (run.step_check: warn runs it anyway)")
    return text


def smaller_time_step(limit: float) -> str:
    return f"a run.time_step of {_round_down(limit):g} s or less should be stable"


def check_graph_learning_step(config, game=None, players=None, buffered: bool = False) -> str | None:
    """check_learning_step for the graph's run. The laws step run.time_step at any sample period
    (``PlayerAgent.learn`` sub-steps between samples, run.sample_period / run.time_step a sample,
    in lockstep and realtime alike). A player that still takes one coarse step
    per learning tick (``PlayerAgent.update`` with run.time_step x learning_every, ``buffered``
    False) is checked at that step, and the advice is the learning rate that works."""
    run = config.run
    if buffered or run.mode != "realtime" or run.learning_every == 1:
        return check_learning_step(config, run.time_step, "run.time_step", smaller_time_step, game, players)

    def higher_learning_rate(limit: float) -> str:
        ticks = math.floor(limit / run.time_step + 1e-9)
        if ticks < 1:
            return smaller_time_step(limit)
        return (f"a learning rate of {run.rate / ticks:g} Hz or more should be stable (--learning-rate {run.rate / ticks:g}, "
                f"a divisor of the control rate {run.rate:g} Hz)")

    return check_learning_step(config, run.time_step * run.learning_every, "run.learning_rate", higher_learning_rate,
                               game, players)


def _round_down(value: float) -> float:
    """``value`` rounded down to one significant digit (a step to suggest)."""
    exponent = math.floor(math.log10(value))
    return math.floor(value / 10 ** exponent) * 10 ** exponent
