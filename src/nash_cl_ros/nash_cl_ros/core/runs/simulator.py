"""Monolithic closed-loop simulator: plant and every player's learner in one process.

The node graph exchanges messages once per step and so integrates with explicit
Euler; ``integrator="euler"`` here is that same discretisation step for step.
RK4 integrates the joint ODE (plant and learners together) as a reference.

With run.sample_period S times run.time_step the players sample the plant every S steps: the
controls are held over the period (the plant still steps at run.time_step) and the learning
laws take S steps at the sample's state (core.runs.samples), each player with its own actor
weights current and the others' held at their values of the sample, as the graph's players hold
the bundle of sample k over its period: the graph's lockstep run is this one step for step.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..config.sections import GameConfig
from .divergence import Divergence, RunBounds
from ..errors import ConfigError
from ..games.game import Game
from ..learning.identifier import ExcitationSignal, Identifier
from ..learning.learner import Evaluation, Learner, LearnerState, drift_regressor_at
from ..learning.settling import SettleMeter
from .step_limit import check_learning_step, smaller_time_step
from .agents import INPUT_GAIN_RESOLUTION, check_sampling
from .assemble import (MeasurementNoise, build_identifier, build_learner, estimated_game, identifies_inputs,
                       initial_learner_state, input_basis_of)

CHECK_EVERY = 8  # steps between checks of the run's bounds (core.runs.divergence), and at the last


SAMPLED = ("time", "state", "controls", "critic", "actor", "gamma_norm", "delta", "cx", "rank")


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
    # With identifiers (else None): theta_hat per sample (S, N, q), NaN rows for players that
    # know f; the stack's lambda_min and whether the player was probing, (S, N).
    theta: np.ndarray | None = None
    identifier_lambda_min: np.ndarray | None = None
    excitation_active: np.ndarray | None = None
    final_identifiers: list | None = None  # IdentifierStatus per player (None where it knows f)
    # The run's outcome: None when it finished, else where it left its bounds (the arrays then
    # end at that time, final_* hold the values that left them).
    diverged: Divergence | None = None
    # Per player, the largest weight rate over the last tenth of the run and whether it was
    # below run.settle_tolerance (core.learning.settling).
    settle_rate: np.ndarray | None = None
    settled: np.ndarray | None = None


class Simulator:
    def __init__(self, config: GameConfig):
        self.config = config
        self.game = config.game.build()
        self.probing = [s.probing for s in config.players]

        self._probed = any(probe.amplitude > 0 for probe in self.probing)
        self.identified = [s.identifier.enabled for s in config.players]
        # The players' game: the plant's, or with identify_inputs g_hat_j (every player identifies
        # then, with one shared identifier: one learner holds one estimate of the g_j).
        self.input_basis = input_basis_of(config, self.game)
        self.identify_inputs = identifies_inputs(config, range(self.game.num_players))
        self.player_game = self.game
        if self.identify_inputs:
            if len(set(s.identifier for s in config.players)) > 1:
                raise ConfigError("identifier.identify_inputs", "simulate learns every player with one estimate of the "
                                                                "g_i: give every player the same identifier settings "
                                                                "(the graph runs players with their own)")
            self.player_game = estimated_game(config, self.game, self.input_basis, 0)
        self.learner = build_learner(config, self.player_game)
        if config.run.integrator != "euler" and (any(self.identified) or config.run.measurement_noise > 0):
            raise ConfigError("run.integrator", "the identifier and measurement noise run on the graph's explicit Euler step; use euler")
        if config.run.integrator != "euler" and config.run.substeps > 1:
            raise ConfigError("run.sample_period", "a sample period above run.time_step is the graph's explicit Euler "
                                                   "sampling; use the euler integrator")
        check_sampling(config)
        self._identifiers()  # validates every identifier's settings now, not at the first step
        # Caught before the run where it can be: an Euler step the learning laws cannot take.
        self.warnings = []
        if config.run.integrator == "euler":
            warning = check_learning_step(config, config.run.time_step, "run.time_step", smaller_time_step, self.game)
            if warning:
                self.warnings.append(warning)

    def derivatives(self, t: float, state: np.ndarray, learner_state: LearnerState, out: Evaluation | None = None):
        """x' (eq. Dynamics), the learners' rates (eqs. CriticUpdate, ActorUpdate) and the
        controls at one instant. ``out``: an evaluation to fill (``Learner.new_evaluation``)."""
        point = self.learner.trajectory_point(state)
        evaluation = self.learner.evaluate(state, learner_state, learner_state.actor, point, out=out)
        controls = evaluation.controls  # u_j (eq. Vu), padded (N, m_max)
        if self._probed:
            controls = controls + np.stack([probe.signal(t, controls.shape[1]) for probe in self.probing])
        return self.game.state_derivative_from(*point, controls), evaluation, controls

    def run(self, duration: float | None = None, record_every: int | None = None, progress=None) -> Trajectory:
        """``progress(t, delta, critic)``, if given, is called at every recorded sample."""
        if any(self.identified) or self.config.run.measurement_noise > 0:
            return self._run_measured(duration, record_every, progress)
        run = self.config.run
        h, S = run.time_step, run.substeps
        steps, every = self._steps(duration, record_every)
        state = np.array(run.initial_state, dtype=float)
        learner_state = initial_learner_state(self.config)
        # Explicit Euler a step at a time: one evaluation's arrays serve every step.
        buffer = self.learner.new_evaluation() if S == 1 and run.integrator == "euler" else None
        sampled = None  # S > 1: (x_k, the controls held over the period, the actors at x_k)
        samples = {key: [] for key in SAMPLED}
        bounds, settle = RunBounds.of(self.config), SettleMeter(self.game.num_players, steps * h)
        diverged = None
        started = time.perf_counter()
        # A diverging run may overflow before a check sees it; the check reports it (numpy's
        # overflow warnings before it would only be noise).
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(steps + 1):
                t = k * h
                if k % CHECK_EVERY == 0 or k == steps:
                    diverged = bounds.check_state(t, state) or bounds.check_learning(
                        t, learner_state.critic, learner_state.gamma, learner_state.actor)
                if S == 1:
                    xdot, evaluation, controls = self.derivatives(t, state, learner_state, buffer)
                elif k % S == 0:  # a sample: the controls at x_k, held over the period
                    xdot, evaluation, controls = self.derivatives(t, state, learner_state)
                    sampled = (state, controls, learner_state.actor.copy())
                else:  # the plant moves on under the held controls; the laws at the sample's state
                    xdot = self.game.state_derivative_at(state, controls)
                    evaluation = self._held_evaluation(sampled[0], learner_state, sampled[2])
                if k % (every * S) == 0 or k == steps or diverged:
                    self._sample(samples, t, state, controls, learner_state, evaluation)
                    if progress is not None:
                        progress(t, evaluation.delta[:, 0], learner_state.critic)
                if k == steps or diverged:
                    break
                settle.observe(t, evaluation.rate.critic, evaluation.rate.actor)
                if run.integrator == "euler":
                    state = state + h * xdot
                    learner_state.flat += h * evaluation.rate.flat  # in place: this loop owns the state
                else:
                    state, learner_state = self._rk4(t, h, state, learner_state, xdot, evaluation.rate)
        return _trajectory(samples, k, time.perf_counter() - started, state, learner_state, diverged,
                           settle, run.settle_tolerance)

    def _held_evaluation(self, state, learner_state: LearnerState, held: np.ndarray, point=None, theta=None,
                         regressor=None):
        """The laws of every player between two samples: player i's with its own W_ai as it is
        and the others' W_aj held at the sample (the bundle of sample k a graph's player holds
        over the period), row i of an evaluation with that bundle (eqs. CriticUpdate, ActorUpdate)."""
        evaluations = []
        for i in range(held.shape[0]):
            bundle = held.copy()
            bundle[i] = learner_state.actor[i]
            evaluations.append(self.learner.evaluate(state, learner_state, bundle, point, theta, regressor))
        first = evaluations[0]
        rate = LearnerState.from_flat(np.empty(learner_state.flat.size), *learner_state.critic.shape)
        omega, rho, delta = first.omega.copy(), first.rho.copy(), first.delta.copy()
        for i, evaluation in enumerate(evaluations):
            rate.critic[i], rate.gamma[i], rate.actor[i] = evaluation.rate.critic[i], evaluation.rate.gamma[i], evaluation.rate.actor[i]
            omega[i], rho[i], delta[i] = evaluation.omega[i], evaluation.rho[i], evaluation.delta[i]
        return Evaluation(rate, omega, rho, delta)

    def _steps(self, duration, record_every) -> tuple[int, int]:
        run = self.config.run
        h, S = run.time_step, run.substeps
        if S == 1:
            steps = run.num_steps if duration is None else int(round(duration / h))
        else:  # whole sample periods
            steps = S * (run.num_samples if duration is None else int(round(duration / run.period)))
        if steps < 1:
            raise ConfigError("run.duration", f"gives no steps at time_step {h}")
        return steps, self.config.run.record_every if record_every is None else record_every

    def _sample(self, samples, t, state, controls, learner_state, evaluation) -> None:
        cx, rank = self.learner.assumption1(evaluation)
        for key, value in (
            ("time", t), ("state", state.copy()), ("controls", np.concatenate([controls[i, :m] for i, m in enumerate(self.game.input_dims)])),
            ("critic", learner_state.critic.copy()), ("actor", learner_state.actor.copy()),
            ("gamma_norm", np.linalg.norm(learner_state.gamma, 2, axis=(1, 2))),
            ("delta", evaluation.delta[:, 0].copy()), ("cx", cx), ("rank", rank),
        ):
            samples[key].append(value)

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

    def _identifiers(self) -> list:
        """One identifier per player that identifies f. Players with equal identifier settings
        see the same data and so compute the same theta_hat: they share one instance."""
        by_settings, identifiers = {}, []
        for i, settings in enumerate(self.config.players):
            if not settings.identifier.enabled:
                identifiers.append(None)
                continue
            own = build_identifier(self.config, self.game, i, self.learner, self.input_basis)  # checks this player's gain
            identifiers.append(by_settings.setdefault(settings.identifier, own))
        return identifiers

    def _run_measured(self, duration, record_every, progress=None) -> Trajectory:
        """Explicit Euler, as the graph runs it, with what a player measures: the state with the
        plant's measurement noise, and (players that identify f) theta_hat from the data.

        Step k: every player sees x~_k = x_k + n_k; u_ik = policy(x~_k) + probing + excitation;
        the learners step with theta_hat_k; x_{k+1} = x_k + h x'(x_k, u_k) (the true f);
        theta_hat_{k+1} = theta_hat_k + h theta_hat'; then each identifier takes the data
        (x~_k, u_k, x~_{k+1}) of the step, as a player node does when State k+1 arrives."""
        run, game = self.config.run, self.game
        h, S = run.time_step, run.substeps
        period = None if S == 1 else run.period  # the identifier's pairs: a sample's duration (None: h)
        steps, every = self._steps(duration, record_every)
        identifiers = self._identifiers()
        excitations = [None if e is None else ExcitationSignal(self.config.players[i].identifier.excitation, i, game.input_dims[i])
                       for i, e in enumerate(identifiers)]
        distinct = list({id(e): e for e in identifiers if e is not None}.values())
        identified = [i for i, e in enumerate(identifiers) if e is not None]
        q = self.learner.num_drift_params
        theta = np.zeros((len(identified), q)) if identified else None  # theta_hat of the identified players, refilled each step
        shared = distinct[0] if len(distinct) == 1 else None
        noise = MeasurementNoise(run.measurement_noise, run.noise_seed, game.state_dim)
        state = np.array(run.initial_state, dtype=float)
        measured = noise.measure(state)
        learner_state = initial_learner_state(self.config)
        N, m = game.num_players, game.max_input_dim
        everyone = np.arange(N, dtype=np.int64)
        buffer = self.learner.new_evaluation()  # a sample's evaluation: read before the next sample's
        samples = {key: [] for key in SAMPLED + ("theta", "lambda_min", "excitation")}
        previous = None  # (x~_k, Y(x~_k), sum_j g_j(x~_k) u_jk, U(x~_k, u_k)) of the last step
        basis = self.input_basis
        player_game, waiting = self.player_game, self.identify_inputs
        bounds, settle = RunBounds.of(self.config), SettleMeter(N, steps * h)
        diverged = None
        started = time.perf_counter()
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(steps + 1):
                t = k * h
                if k % CHECK_EVERY == 0 or k == steps:
                    diverged = bounds.check_state(t, state) or bounds.check_learning(
                        t, learner_state.critic, learner_state.gamma, learner_state.actor,
                        [e.theta for e in distinct] if distinct else None)
                sample = k % S == 0
                if sample:  # x~_k: the identifier's data of the period before, the controls of this one
                    regressor = drift_regressor_at(game.model, measured) if identified else None
                    if previous is not None:
                        for identifier in distinct:
                            identifier.observe(previous[0], previous[1], previous[2], measured, period, regressor, previous[3])
                    if self.identify_inputs and np.abs(shared.input_gains - player_game.model.theta_g).max() > \
                            INPUT_GAIN_RESOLUTION * max(1.0, np.abs(shared.input_gains).max()):
                        player_game.model.set_input_gains(shared.input_gains)  # g_hat_j: the policy, the Bellman errors
                        self.learner.input_gains_changed()
                    point = self.learner.trajectory_point(measured)  # f, and the g_j (or g_hat_j) the players use
                    controls = self.learner.policy(measured, point[1], learner_state.actor, everyone)
                    if self._probed:
                        controls = controls + np.stack([probe.signal(t, m) for probe in self.probing])
                    if identified and any([e.probing(t) for e in distinct]):
                        controls = controls + np.stack([np.zeros(m) if e is None else _padded(excitations[i].value(t, e.probing(t)), m)
                                                        for i, e in enumerate(identifiers)])
                if shared is not None:  # one identifier for every identified player: its theta_hat
                    theta = shared.theta
                else:
                    for row, i in enumerate(identified):
                        theta[row] = identifiers[i].theta
                if sample:
                    held = learner_state.actor.copy()  # the actors of sample k: the bundle the players hold over it
                    evaluation = self.learner.evaluate(measured, learner_state, learner_state.actor, point, theta, regressor,
                                                       buffer)
                else:
                    evaluation = self._held_evaluation(measured, learner_state, held, point, theta, regressor)
                if (sample and k % (every * S) == 0) or k == steps or diverged:
                    self._sample(samples, t, state, controls, learner_state, evaluation)
                    status = [None if e is None else e.status() for e in identifiers]
                    samples["theta"].append(np.array([np.full(q, np.nan) if st is None else st.theta for st in status]))
                    samples["lambda_min"].append(np.array([np.nan if st is None else st.lambda_min for st in status]))
                    samples["excitation"].append(np.array([False if st is None else st.excitation_active for st in status]))
                    if progress is not None:
                        progress(t, evaluation.delta[:, 0], learner_state.critic)
                if k == steps or diverged:
                    break
                if waiting:  # the critic and actor wait for the identifier's first model (core.runs.agents)
                    waiting = not shared.has_model(t)
                    if waiting:
                        evaluation.rate.flat[:] = 0.0
                settle.observe(t, evaluation.rate.critic, evaluation.rate.actor)
                if sample:  # g at the measured state, as a player has it (the plant's g, not the players' estimate)
                    effect = game.input_effect_from(point[1], controls) if player_game is game else None
                if noise.sigma == 0.0 and sample and player_game is game:  # the players measure the true state: one g u serves both
                    state = state + h * (point[0] + effect)  # = state_derivative_at, term for term
                else:
                    state = state + h * game.state_derivative_at(state, controls)
                learner_state.flat += h * evaluation.rate.flat
                for identifier in distinct:
                    identifier.advance(h)
                if sample:
                    inputs = None if basis is None or not identified else basis.regressor(measured, controls)
                    previous = (measured, regressor, effect, inputs)
                if (k + 1) % S == 0:
                    measured = noise.measure(state)
        trajectory = _trajectory(samples, k, time.perf_counter() - started, state, learner_state, diverged,
                                 settle, run.settle_tolerance)
        if identified:
            trajectory.theta = np.array(samples["theta"])
            trajectory.identifier_lambda_min = np.array(samples["lambda_min"])
            trajectory.excitation_active = np.array(samples["excitation"])
            trajectory.final_identifiers = [None if e is None else e.status() for e in identifiers]
        return trajectory


def _trajectory(samples, steps, wall, state, learner_state, diverged, settle, tolerance) -> Trajectory:
    stacked = {key: np.array(samples[key]) for key in SAMPLED}
    settle_rate, settled = settle.result(learner_state.critic, tolerance)
    return Trajectory(
        time=stacked["time"], state=stacked["state"], controls=stacked["controls"],
        critic=stacked["critic"], actor=stacked["actor"], gamma_norm=stacked["gamma_norm"],
        bellman_error=stacked["delta"], cx=stacked["cx"], rank=stacked["rank"],
        steps=steps, wall_time_s=wall, final_state=state, final_learner=learner_state,
        diverged=diverged, settle_rate=settle_rate, settled=settled & (diverged is None),
    )


def _padded(values: np.ndarray, size: int) -> np.ndarray:
    if values.size == size:
        return values
    padded = np.zeros(size)
    padded[: values.size] = values
    return padded
