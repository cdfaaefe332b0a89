"""What one node of the graph computes, without ROS: a single player's learner and the plant.

Both advance by explicit Euler at run.time_step, which is the discretisation ``Simulator``
uses with ``integrator="euler"``. A sample (an exchanged state) comes every run.sample_period,
a whole number of those steps: the plant holds the controls over them, the player's learning
laws take that many steps at the sample's state (core.runs.samples).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config.sections import GameConfig
from .divergence import DivergedError, RunBounds
from ..errors import ConfigError
from ..games.game import Game
from ..learning.identifier import ExcitationSignal, IdentifierStatus
from ..learning.learner import LearnerState, drift_regressor_at
from ..learning.settling import SettleMeter
from .assemble import (MeasurementNoise, build_identifier, build_learner, estimated_game, identifies_inputs,
                       initial_learner_state, input_basis_of)
from .samples import LearningPass, Sample, SampleBuffer


# A change of g_hat below this, relative to max(1, |theta_g_hat|), is not worth forming the
# points' terms anew (a player's 100 points cost about 0.5 ms): an estimate that keeps taking
# new pairs moves by 1e-7 a step long after it is as accurate as its data (1e-3 on the arm).
INPUT_GAIN_RESOLUTION = 1e-6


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
    identifier: IdentifierStatus | None = None  # None: the player knows f
    settle_rate: float = 0.0  # the largest weight rate over the last tenth of the run so far (core.learning.settling)
    settled: bool = False
    learning_lag: float = 0.0  # s of samples the learning pass that gave these started behind the newest (core.runs.samples)


class PlayerAgent:
    """Player ``player`` (0-based): its own critic W_ci, gain Gamma_i and actor W_ai."""

    def __init__(self, config: GameConfig, player: int, game: Game | None = None):
        if not 0 <= player < config.game.num_players:
            raise ConfigError("player_index", f"must be 1..{config.game.num_players}, got {player + 1}")
        check_sampling(config, [player])
        self.config = config
        self.player = player
        self.game = game if game is not None else config.game.build()
        # With identify_inputs the player's game has g_hat_j (core.games.input_gains), kept equal
        # to its identifier's estimate; the basis also lets the identifier check given g_j.
        self._input_basis = input_basis_of(config, self.game, [player])
        self._identify_inputs = identifies_inputs(config, [player])
        self._model_ready = False
        if self._identify_inputs:
            self.game = estimated_game(config, self.game, self._input_basis, player)
        self.learner = build_learner(config, self.game, [player])
        self.learning = initial_learner_state(config, [player])
        self._pass_evaluation = self.learner.new_evaluation()  # a compiled pass's last step
        self.probing = config.players[player].probing
        self.step = 0
        self._terms = (None, None)  # (state bytes, (f, g) there): control and update of a step share them
        self._me = np.array([player], dtype=np.int64)
        self.identifier = build_identifier(config, self.game, player, self.learner, self._input_basis)
        if self.identifier is not None:
            settings = config.players[player].identifier.excitation
            self._excitation = ExcitationSignal(settings, player, self.game.input_dims[player])
        self._regressor = (None, None)  # (state bytes, Y(x))
        self._last_sample = None  # (step, x_k, Y(x_k), point terms at x_k): data of the identifier
        ends = np.cumsum(self.game.input_dims)
        self._input_slices = list(zip(ends - self.game.input_dims, ends))  # each player's part of the applied inputs
        self.bounds = RunBounds.of(config, [player])
        self._flat_bounds = self.bounds.flat_bounds(self.game.basis_size)
        self.settle = SettleMeter(1, config.run.duration)
        self.time_step = config.run.time_step
        self.substeps = config.run.substeps  # learning steps per sample
        self.period = config.run.period
        self.samples = SampleBuffer()  # received, not yet learned over (learn)
        # The time of the first sample: the probing and the identifier's excitation last their
        # durations from it. A robot runs before the players join (realtime): counted from its
        # t = 0, part of the excitation would be spent before anyone learns. 0 in simulate and
        # lockstep (the first sample is at t = 0) and for a player resumed from a checkpoint.
        self.time_origin = None

    def observe(self, step: int, state, applied_controls, time: float | None = None,
                learning_step: int | None = None) -> None:
        """Sample ``step`` (x_k at ``time``, default step * run.sample_period) arrived with the
        inputs the plant applied over the period before it (all players', concatenated): kept
        for the next ``learn``, and one period of data for the identifier at once (its stack
        decides the excitation the next control carries). A gap in the steps (a lost state) or
        a missing input restarts the identifier's window. The period lasted run.sample_period
        unless the states' times say otherwise (a robot's states). ``learning_step`` (default
        ``step``): the sample's number for the learning, where the two counts differ (a realtime
        robot's samples numbered by their time over run.time_step)."""
        state = np.array(state, dtype=float)
        time_k = step * self.period if time is None else float(time)
        number = int(step if learning_step is None else learning_step)
        if self.time_origin is None:
            self.time_origin = time_k
        if self.identifier is None:
            self.samples.append(Sample(number, time_k, state))
            return
        self._identifier_data(step, state, applied_controls, time)
        self.samples.append(Sample(number, time_k, state, self.identifier.step_law()))

    def _identifier_data(self, step: int, state: np.ndarray, applied_controls, time) -> None:
        last = self._last_sample
        applied = np.asarray(applied_controls, dtype=float)
        if last is not None and last[0] == step - 1 and applied.size == sum(self.game.input_dims):
            padded = self.game.pad_controls([applied[a:b] for a, b in self._input_slices])
            nominal = None if self.substeps == 1 else self.period  # None: the identifier's own step h
            duration = nominal
            if time is not None and last[4] is not None:
                elapsed = time - last[4]
                period = self.period
                duration = nominal if abs(elapsed - period) <= 1e-9 * period else elapsed  # the plant's own period: exact
            if duration is None or duration > 0:
                inputs = next_inputs = None
                if self._input_basis is not None:  # U(x_k, u_k) and, for the trapezoid rule, U(x_k+1, u_k)
                    inputs = self._input_basis.regressor(last[1], padded)
                    next_inputs = inputs if self._input_basis.constant else self._input_basis.regressor(state, padded)
                effect = None if self._identify_inputs else self.game.input_effect_from(last[3][1], padded)
                self.identifier.observe(last[1], last[2], effect, state, duration, self._drift_regressor(state),
                                        inputs, next_inputs)
            else:
                self.identifier.reset_window()
        elif last is not None:
            self.identifier.reset_window()
        self._last_sample = (step, state, self._drift_regressor(state), self._point(state), time)

    def _drift_regressor(self, state: np.ndarray):
        key = state.tobytes()
        if self._regressor[0] != key:
            self._regressor = (key, drift_regressor_at(self.game.model, state))
        return self._regressor[1]

    @property
    def actor_weights(self) -> np.ndarray:
        return self.learning.actor[0]

    def restore(self, step: int, critic, gamma, actor, theta=None) -> None:
        """Resume from a published learning state (a restarted player rejoining)."""
        p = self.game.basis_size
        critic, actor = np.asarray(critic, float), np.asarray(actor, float)
        gamma = np.asarray(gamma, float).reshape(p, p)
        if critic.shape != (p,) or actor.shape != (p,):
            raise ConfigError("checkpoint", f"needs {p} critic and actor weights, got {critic.size} and {actor.size}")
        if self.identifier is not None and theta is not None and len(theta):
            self.identifier.restore(theta)
        self.learning = LearnerState(critic[None].copy(), gamma[None].copy(), actor[None].copy())
        self.step = int(step)
        self.time_origin = 0.0  # the run's clock: its excitation was spent before the restart

    def continue_from(self, step: int) -> None:
        """Count the updates on from ``step``, the learning state unchanged (a player that
        starts afresh in a running game continues the game's count for it)."""
        self.step = max(self.step, int(step))

    def _checked_bundle(self, all_actor) -> np.ndarray:
        all_actor = np.asarray(all_actor, dtype=float).reshape(self.game.num_players, self.game.basis_size).copy()
        all_actor[self.player] = self.actor_weights  # own row: always the exact local weights
        return all_actor

    def _learning_waits(self, time: float) -> bool:
        """With identify_inputs the critic and actor wait until the identifier has a model: from
        g_hat(0) = 0 the Bellman errors of the first steps describe a plant without inputs, and
        what the critic learned of it has misled the policy (the arm then left its bounds)."""
        if not self._identify_inputs or self._model_ready:
            return False
        self._model_ready = self.identifier.has_model(time)
        return not self._model_ready

    def _sync_input_gains(self) -> None:
        """g_hat_j of this player's game = its identifier's estimate (the policy, the Bellman
        errors and the points' terms use it); the points' terms are formed anew when it moved."""
        if not self._identify_inputs:
            return
        gains, model = self.identifier.input_gains, self.game.model
        if np.abs(gains - model.theta_g).max(initial=0.0) > INPUT_GAIN_RESOLUTION * max(1.0, np.abs(gains).max(initial=0.0)):
            model.set_input_gains(gains)
            self.learner.input_gains_changed()
            self._terms = (None, None)

    def _point(self, state: np.ndarray):
        """(f(x), g(x)) at ``state`` (``Learner.trajectory_point``): a step's control and update share it."""
        key = state.tobytes()
        if self._terms[0] != key:
            self._terms = (key, self.learner.trajectory_point(state))
        return self._terms[1]

    def control(self, state, time: float) -> np.ndarray:
        """u_i at x_k (eq. Vu), plus this player's probing signal if it has one.

        u_i needs only this player's own W_ai, not the others' (so a node can send it as
        soon as x_k arrives, before the bundle of step k).
        """
        self._sync_input_gains()
        state = np.asarray(state, dtype=float)
        i = self.player
        u = self.learner.policy(state, self._point(state)[1], self.learning.actor, self._me)[0, : self.game.input_dims[i]]
        since = time - (self.time_origin or 0.0)  # since the first sample
        u = u + self.probing.signal(since, u.size)
        if self.identifier is not None:
            u = u + self._excitation.value(since, self.identifier.probing(since))
        return u

    def learn(self, all_actor, diagnostics: bool = True, limit: int | None = None) -> LearningPass:
        """Integrate eqs. CriticUpdate and ActorUpdate over every sample observed since the last
        pass, oldest first, at run.time_step: ``substeps`` Euler steps per sample at its state,
        with the bundle ``all_actor`` of the others' actor weights held (this player's own row
        is always its current weights). Taken one by one after each sample (lockstep), it is
        ``update`` step for step; taken every few samples (a lower learning rate, or a pass late
        behind wall time), the same steps on the same data, only the others' weights are older.

        A sample whose period the learning has passed (its step below ``self.step``) adds no
        step; after a lost sample the next one is learned over the missing periods too, so the
        learning's clock stays the samples' (``self.step`` = the next sample's step).
        ``limit``: at most that many samples, oldest first (the rest stays for the next pass).
        Returns the LearningPass: the samples and steps taken, how far the pass started behind
        the newest sample, and (``diagnostics``) the PlayerDiagnostics of its last step.
        Raises DivergedError as ``update`` does.
        """
        newest = self.samples.newest_step()
        pending = self.samples.take(limit)
        h, S = self.time_step, self.substeps
        lag = max(newest - self.step, 0) if pending else 0
        evaluation = None
        taken = steps = 0
        for sample in pending:
            count = (sample.step + 1 - self.step) * S
            if count <= 0:
                continue
            first = self.step * S
            if self._identify_inputs:  # g_hat follows the estimate, and the laws wait for a model: step by step
                for j in range(count):
                    evaluation, _ = self._euler_step(sample.state, all_actor, h, (first + j) * h, False,
                                                     sample.identifier_law)
            else:
                evaluation = self._compiled_steps(sample, all_actor, count, first)
            time = (first + count - 1) * h
            self.step = sample.step + 1
            self._check_learning(time + h)
            taken, steps = taken + 1, steps + count
        learning_pass = LearningPass(taken, steps, lag, lag * self.period)
        if diagnostics and evaluation is not None:  # c_x, rank and RMS of the last step's evaluation
            cx, rank = self.learner.assumption1(evaluation)
            learning_pass.diagnostics = self._diagnostics(evaluation, cx, rank, self.learner.extrapolation_rms(evaluation))
            learning_pass.diagnostics.learning_lag = learning_pass.lag_s
        return learning_pass

    def _compiled_steps(self, sample, all_actor, count: int, first: int):
        """``_euler_step`` ``count`` times at the sample, as one compiled pass
        (``Learner.learning_pass``): the same steps, bit for bit, without Python between them; a
        step whose gain Gamma may be saturated is taken by ``_euler_step``. Returns the last
        step's evaluation."""
        h, state, law = self.time_step, sample.state, sample.identifier_law
        diverged = self.bounds.check_state(first * h, state)
        if diverged:
            raise DivergedError(diverged)
        point, bundle = self._point(state), self._checked_bundle(all_actor)
        regressor = None if self.identifier is None else self._drift_regressor(state)
        if self.identifier is not None and law is None:
            law = self.identifier.step_law()
        settle_from = self._settle_from(first, count)
        evaluation, done = self._pass_evaluation, 0
        while done < count:
            identifier = self.identifier
            done += self.learner.learning_pass(
                count - done, h, state, self.learning, bundle, point, evaluation,
                None if identifier is None else identifier.theta, regressor, law,
                None if identifier is None else identifier.estimate, max(settle_from - done, 0), self.settle.max_rate)
            if done < count:  # Gamma near its bound: the spectral norm's indicator in Python
                evaluation, _ = self._euler_step(state, bundle, h, (first + done) * h, False, law)
                bundle[self.player] = self.actor_weights
                done += 1
        self.settle.seen = self.settle.seen or settle_from < count
        return evaluation

    def _settle_from(self, first: int, count: int) -> int:
        """The first of ``count`` steps from step ``first`` inside the settling window
        (SettleMeter.observe's test), or ``count``."""
        h, start = self.time_step, self.settle.start_time - 1e-12
        if (first + count - 1) * h < start:
            return count
        for j in range(count):
            if (first + j) * h >= start:
                return j
        return count

    def update(self, state, all_actor, time_step: float, diagnostics: bool = True, time: float | None = None):
        """One Euler step of eqs. CriticUpdate and ActorUpdate from x_k (taken at ``time``,
        default step * time_step) and the bundle of step k; the samples observed so far count
        as learned over (``learn`` integrates over them instead).

        Returns the PlayerDiagnostics, or None with ``diagnostics=False`` (a node that
        publishes them only every few steps skips c_x, rank and ||Gamma|| in between).
        Raises DivergedError when x_k or the new weights, gain or theta_hat leave the run's
        bounds (core.runs.divergence); the learning state is then the one that left them.
        """
        state = np.asarray(state, dtype=float)
        time = self.step * time_step if time is None else time
        self.samples.clear()
        evaluation, extra = self._euler_step(state, all_actor, time_step, time, diagnostics)
        self.step += 1
        self._check_learning(time + time_step)
        if not diagnostics:
            return None
        return self._diagnostics(evaluation, *extra)

    def _euler_step(self, state: np.ndarray, all_actor, time_step: float, time: float, diagnostics: bool, law=None):
        """W(t + h) = W(t) + h W'(x, W(t)) (and theta_hat with its law, the current one or the
        ``law`` of a buffered sample); (the evaluation, (c_x, rank, RMS) or None)."""
        diverged = self.bounds.check_state(time, state)
        if diverged:
            raise DivergedError(diverged)
        evaluation = self._evaluate(state, all_actor)
        self.settle.observe(time, evaluation.rate.critic, evaluation.rate.actor)
        extra = None
        if diagnostics:
            cx, rank = self.learner.assumption1(evaluation)
            extra = (cx, rank, self.learner.extrapolation_rms(evaluation))
        if self._learning_waits(time - (self.time_origin or 0.0)):
            evaluation.rate.flat[:] = 0.0
        self.learning = self.learning.axpy(time_step, evaluation.rate)
        if self.identifier is not None:
            if law is None:
                self.identifier.advance(time_step)
            else:  # = advance(h) with the stack as it stood at the sample
                self.identifier.estimate = self.identifier.law_step(*law)
        return evaluation, extra

    def _check_learning(self, time: float) -> None:
        learning = self.learning
        # Every step: one comparison of the whole state with its bounds (a NaN fails it), the
        # search for what left them only then.
        theta = None if self.identifier is None else self.identifier.theta
        if (np.abs(learning.flat) <= self._flat_bounds).all() and (
                theta is None or not theta.size or np.abs(theta).max() <= self.bounds.theta):
            return
        diverged = self.bounds.check_learning(time, learning.critic, learning.gamma, learning.actor, theta)
        if diverged:
            raise DivergedError(diverged)

    def diagnostics(self, state, all_actor) -> PlayerDiagnostics:
        """The learning state as it is, without a step: the weights after ``self.step`` updates,
        the Bellman errors at ``state`` with them (a realtime player's final diagnostics)."""
        evaluation = self._evaluate(np.asarray(state, dtype=float), all_actor)
        cx, rank = self.learner.assumption1(evaluation)
        return self._diagnostics(evaluation, cx, rank, self.learner.extrapolation_rms(evaluation))

    def _evaluate(self, state: np.ndarray, all_actor):
        self._sync_input_gains()
        theta = regressor = None
        if self.identifier is not None:
            theta, regressor = self.identifier.theta, self._drift_regressor(state)
        return self.learner.evaluate(state, self.learning, self._checked_bundle(all_actor), self._point(state), theta, regressor)

    def _diagnostics(self, evaluation, cx, rank, rms) -> PlayerDiagnostics:
        identifier = self.identifier
        gamma = self.learning.gamma[0]
        settle_rate, settled = self.settle.result(self.learning.critic, self.config.run.settle_tolerance)
        return PlayerDiagnostics(
            critic_weights=self.learning.critic[0].copy(),
            actor_weights=self.learning.actor[0].copy(),
            gamma=gamma.copy(),
            bellman_error=float(evaluation.delta[0, 0]),
            bellman_error_extrapolation_rms=float(rms[0]),
            cx=float(cx[0]),
            rank=int(rank[0]),
            gamma_norm=float(np.linalg.eigvalsh(gamma)[-1]),
            identifier=None if identifier is None else identifier.status(),
            settle_rate=float(settle_rate[0]),
            settled=bool(settled[0]),
        )


class PlantAgent:
    """x_{k+1} = x_k + h (f(x_k) + sum_i g_i(x_k) u_i) (eq. Dynamics, explicit Euler)."""

    def __init__(self, game: Game, initial_state, time_step: float, measurement_noise: float = 0.0, noise_seed: int = 0,
                 bounds: RunBounds | None = None, substeps: int = 1):
        self.game = game
        self.bounds = bounds  # core.runs.divergence; None: only a non-finite state ends the run
        self.state = np.asarray(initial_state, dtype=float).copy()
        if self.state.shape != (game.state_dim,):
            raise ConfigError("run.initial_state", f"must have {game.state_dim} values, got {self.state.size}")
        self.time_step = float(time_step)
        self.substeps = int(substeps)  # Euler steps per sample, the controls held over them
        if self.substeps < 1:
            raise ConfigError("run.sample_period", f"must hold at least one run.time_step, got {substeps} steps")
        self.step = 0  # samples
        self._noise = MeasurementNoise(measurement_noise, noise_seed, game.state_dim)
        self.measured = self._noise.measure(self.state)  # what the plant publishes for this step
        self.applied = np.zeros(0)  # the inputs applied over the last step, concatenated

    @property
    def time(self) -> float:
        return self.step * self.time_step if self.substeps == 1 else self.step * self.substeps * self.time_step

    def advance(self, controls) -> np.ndarray:
        """Apply one control per player (each of its own length) for one sample period: ``substeps``
        Euler steps with the controls held (a zero-order hold, as a robot holds its command)."""
        for i, (u, m) in enumerate(zip(controls, self.game.input_dims)):
            if np.asarray(u).shape != (m,):
                raise ConfigError("control", f"player {i + 1} must send {m} values, got {np.asarray(u).size}")
        padded = self.game.pad_controls(controls)
        for _ in range(self.substeps):
            self.state = self.state + self.time_step * self.game.state_derivative_at(self.state, padded)
        self.applied = np.concatenate([np.asarray(u, dtype=float) for u in controls])
        self.step += 1
        self.measured = self._noise.measure(self.state)
        if self.bounds is not None:  # raised once the step is complete: its state can still be published
            diverged = self.bounds.check_state(self.time, self.state)
            if diverged:
                raise DivergedError(diverged)
        elif not np.all(np.isfinite(self.state)):
            raise FloatingPointError(f"plant state became non-finite at step {self.step}")
        return self.state


def check_sampling(config: GameConfig, players=None) -> None:
    """Refuse what a sample period above run.time_step cannot serve: the derivative form of an
    identifier's pairs (its Savitzky-Golay filter assumes a sample every run.time_step)."""
    if config.run.substeps == 1:
        return
    for i in range(config.game.num_players) if players is None else players:
        settings = config.players[i]
        if settings is not None and settings.identifier.enabled and settings.identifier.pair_form == "derivative":
            raise ConfigError(f"player_{i + 1}.learner.identifier.pair_form",
                              "derivative needs a sample every run.time_step; with run.sample_period "
                              f"{config.run.period:g} s use integral pairs")
