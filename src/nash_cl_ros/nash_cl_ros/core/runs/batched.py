"""Many learning runs of one structure advanced together: the simulator's explicit Euler step
(``core.runs.simulator.Simulator.run`` with f known and no measurement noise) with a leading runs axis.

Runs of one batch share the game, the time step, the number of steps and each player's number
of extrapolation points; their gains, initial state, initial weights, probing and the points
themselves may differ. A step of R runs is one call of the compiled laws
(``core.learning.kernels.evaluate_runs``, the ones ``simulate`` calls) over the runs; what they
read at the extrapolation points is formed once, shared where the runs share their points (a
sweep of gains, seeds or initial states).

The bounds, their check every ``CHECK_EVERY`` steps, the settling window and the samples of c_x
and of the critic error (every ``run.record_every`` steps) are those of the simulator, so a run's
verdict here is the verdict ``simulate`` gives. A run that leaves its bounds is recorded (its
``Divergence``, the values that left them) and removed from the batch; the others go on.

``run_serial`` gives the same ``RunOutcome`` from ``Simulator.run`` for the runs that are not
batched here (identifier on, measurement noise, RK4).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..config.sections import GameConfig
from .divergence import Divergence, RunBounds
from ..errors import ConfigError
from ..games.game import Game
from ..learning import kernels
from ..learning.learner import kernel_gains
from .assemble import build_learner, initial_learner_state
from .simulator import CHECK_EVERY, Simulator
from ..learning.settling import SETTLE_WINDOW, settled_of
from .step_limit import check_learning_step, smaller_time_step

# c_x (an eigenvalue problem per player and run) is sampled every CX_SAMPLES_APART samples of
# the run (every run.record_every steps) and at the end; the critic error at every sample.
CX_SAMPLES_APART = 10
GAMMA_NOT_FINITE = "the least-squares gain Gamma became non-finite; reduce run.time_step or the gains"


@dataclass
class RunOutcome:
    """What one run ended with. Arrays per player; ``diverged`` / ``error`` None when it finished."""

    t_final: float
    steps: int
    final_state: np.ndarray  # (n,)
    critic: np.ndarray  # (N, p)
    actor: np.ndarray  # (N, p)
    gamma: np.ndarray  # (N, p, p)
    diverged: Divergence | None = None
    error: str | None = None  # a step that failed (the simulator raises FloatingPointError there)
    refused: str | None = None  # the run not started: the simulator refuses its config (core.runs.step_limit)
    warning: str | None = None  # what the simulator warns of before the run (core.runs.step_limit)
    settle_rate: np.ndarray | None = None  # (N,) largest weight rate over the last tenth
    settled: np.ndarray | None = None  # (N,) bool
    bellman_error: np.ndarray | None = None  # (N,) delta_i on the trajectory at the end
    extrapolation_rms: np.ndarray | None = None  # (N,) rms of delta_i over the points at the end
    cx: np.ndarray | None = None  # (N,) c_x at the end
    cx_min: float | None = None  # smallest c_x of any player over the samples
    critic_below_time: np.ndarray | None = None  # (N,) time from which |W_c - W*| / |W*| <= tolerance
    theta_hat: list | None = None  # per player theta_hat (None where it knows f)
    wall_time_s: float = 0.0

    @property
    def finished(self) -> bool:
        return self.diverged is None and self.error is None and self.refused is None


def batch_key(config: GameConfig):
    """Runs with equal keys can form one batch; None: this run is simulated on its own
    (identifier, measurement noise, RK4 or a sample period above the time step)."""
    run = config.run
    if run.integrator != "euler" or run.measurement_noise > 0 or run.substeps > 1 \
            or any(s.identifier.enabled for s in config.players):
        return None
    points = tuple(len(s.extrapolation.build(config.game.state_dim)) for s in config.players)
    return (run.time_step, run.num_steps, run.record_every, points)


def _relative_errors(critic, ideal, ideal_norm):
    """|W_ci - W_i*| / |W_i*|, (..., N); NaN where W_i* is unknown."""
    return np.linalg.norm(critic - ideal, axis=-1) / ideal_norm


def _below_since(since, errors, t, tolerance):
    """Update the time from which each error stayed <= tolerance (NaN while above)."""
    above = ~(errors <= tolerance)
    since[above] = np.nan
    start = ~above & np.isnan(since)
    since[start] = t


class _Ideal:
    """W* per player with NaN rows where unknown, and their norms."""

    def __init__(self, ideal, N, p):
        self.weights = np.full((N, p), np.nan)
        if ideal is not None:
            for i, w in enumerate(ideal):
                if w is not None:
                    self.weights[i] = w
        self.norm = np.maximum(np.linalg.norm(self.weights, axis=1), 1e-300)
        self.known = np.isfinite(self.weights).all(axis=1)


class BatchedRuns:
    """R runs (``configs``, equal ``batch_key``) of one game, advanced together by ``run``."""

    def __init__(self, configs, game: Game | None = None):
        keys = {batch_key(c) for c in configs}
        if None in keys or len(keys) != 1:
            raise ValueError("a batch needs runs of one structure on the Euler path (equal batch_key)")
        self.configs = list(configs)
        first = self.configs[0]
        self.game = game = first.game.build() if game is None else game
        R, N, n, p, m = len(configs), game.num_players, game.state_dim, game.basis_size, game.max_input_dim
        self.R, self.N, self.n, self.p, self.m = R, N, n, p, m
        self.h, self.steps, self.every = first.run.time_step, first.run.num_steps, first.run.record_every
        points = [[s.extrapolation.build(n) for s in c.players] for c in configs]
        self.shared_points = all(all(np.array_equal(a, b) for a, b in zip(points[0], run)) for run in points[1:])
        learners = [build_learner(c, game) for c in (configs[:1] if self.shared_points else configs)]
        for c in configs[1:] if self.shared_points else ():
            for i, s in enumerate(c.players):
                s.gains.validate(f"player_{i + 1}.learner")
        first_learner = self._laws = learners[0]
        K = first_learner.slot_weights.shape[1]
        self.K, self.num_points = K, first_learner.num_points.copy()
        # What the laws read at the points (slots 1..K-1; slot 0 is the trajectory's): one set
        # shared by the runs, or one a run.
        self._point_arrays = {
            name: np.ascontiguousarray(np.stack([getattr(l, "_point_" + name) for l in learners]))
            for name in ("jacobians", "drift", "state_cost")}
        self._point_arrays["products"] = tuple(np.ascontiguousarray(np.stack([l._point_products[a] for l in learners]))
                                               for a in range(3))
        self._f_known = kernels.f_known(N, K, n)
        gains = [[s.gains for s in c.players] for c in configs]

        def per_run(name):
            return np.array([[getattr(g, name) for g in run] for run in gains], dtype=float)  # (R, N)

        eta_c1, eta_c2 = per_run("eta_c1"), per_run("eta_c2")
        self.slot_weights = np.zeros((R, N, K))  # eta_c1 on the trajectory, eta_c2 / M_i on the points, 0 on padding
        self.slot_weights[:, :, 0] = eta_c1
        for i, M in enumerate(self.num_points):
            if M:
                self.slot_weights[:, i, 1 : 1 + M] = (eta_c2[:, i] / M)[:, None]
        self.gains = np.array([[kernel_gains(g) for g in run] for run in gains])  # (R, N, 6)
        self.gamma_max = per_run("gamma_max")
        self.point_mask = np.zeros((N, K - 1), dtype=bool)  # the points' slots 1..K-1
        for i, M in enumerate(self.num_points):
            self.point_mask[i, :M] = True
        probes = [[s.probing for s in c.players] for c in configs]
        self._probes = sorted({pr for run in probes for pr in run}, key=repr)
        self._probe_index = np.array([[self._probes.index(pr) for pr in run] for run in probes])  # (R, N)
        self._probed = any(pr.amplitude > 0 for pr in self._probes)
        self.bounds = [RunBounds.of(c) for c in configs]
        self.state_bound = np.array([b.state for b in self.bounds])
        self.weight_bound = np.array([b.weights for b in self.bounds])
        self.gamma_bound = np.array([b.gamma for b in self.bounds])  # (R, N)
        self.settle_tolerance = np.array([c.run.settle_tolerance for c in configs])
        # The state of every run: x (R, n) and the learners' [W_c | Gamma | W_a] (R, N (2p + p^2)).
        self.x = np.array([c.run.initial_state for c in configs], dtype=float)
        self.flat = np.stack([initial_learner_state(c).flat for c in configs])

    # ---- views of the learner state -------------------------------------------------------
    def _views(self, flat):
        R, N, p = flat.shape[0], self.N, self.p
        critic = flat[:, : N * p].reshape(R, N, p)
        gamma = flat[:, N * p : N * p + N * p * p].reshape(R, N, p, p)
        actor = flat[:, N * p + N * p * p :].reshape(R, N, p)
        return critic, gamma, actor

    def evaluate(self, t, x, flat, arrays):
        """Controls, x' and the learners' rates (eqs. CriticUpdate, ActorUpdate) of the active
        runs: one call of the compiled laws (``core.learning.kernels.evaluate_runs``)."""
        game, laws, N, K = self.game, self._laws, self.N, self.K
        R = x.shape[0]
        drift, g = game.model.drift(x), game._input_matrices(x)
        rates = np.empty_like(flat)
        omega, rho, delta = np.empty((R, N, K, self.p)), np.empty((R, N, K)), np.empty((R, N, K))
        controls, over = np.empty((R, N, self.m)), np.empty(R, dtype=np.bool_)
        points = arrays["points"]
        kernels.evaluate_runs(
            x, drift, g, laws._exponents, laws._basis_of, laws._own_basis, points["jacobians"], points["drift"],
            points["products"], points["state_cost"], laws.num_points, laws._state_costs, laws._input_costs, laws._half_inverse,
            arrays["slot_weights"], arrays["gains"], flat, rates, omega, rho, delta, controls, over, self._f_known,
            laws._work)
        failed = None
        if over.any() or arrays["frozen"].any():  # eq. CriticUpdate's 1{||Gamma_i||_2 <= Gamma_bar_i}
            _, gamma, _ = self._views(flat)
            failed = self._freeze_saturated(gamma, self._views(rates)[1], arrays)
        if self._probed:
            controls = controls + self._probe_signal(t, arrays["probe_index"])
        # x' = f(x) + sum_j g_j(x) u_j (eq. Dynamics)
        xdot = drift + np.einsum("rjnm,rjm->rn", g, controls)
        points = (omega[:, :, 1:], rho[:, :, 1:], delta[:, :, 1:]) if K > 1 else None
        return xdot, rates, points, delta[:, :, 0], failed

    def _probe_signal(self, t, index):
        values = np.array([pr.signal(t, 1)[0] for pr in self._probes])
        return values[index][:, :, None]

    def _freeze_saturated(self, gamma, d_gamma, arrays):
        """Zero the rate of every Gamma_i with ||Gamma_i||_2 > Gamma_bar_i (the simulator's
        1{||Gamma|| <= Gamma_bar}). The Frobenius and the infinity norm bound the spectral one,
        so eigvalsh runs only near the bound; a frozen Gamma does not change, so it stays frozen
        (``arrays["frozen"]``) without another look. Returns the rows whose Gamma there was
        non-finite (the simulator raises there)."""
        R = gamma.shape[0]
        frozen = arrays["frozen"]
        frob = (gamma.reshape(R, self.N, -1) ** 2).sum(axis=2)
        near = ~(frob <= arrays["gamma_max_squared"]) & ~frozen
        if near.any():  # ||Gamma||_2 <= ||Gamma||_inf too (symmetric): below where that is
            near &= ~(np.abs(gamma).sum(axis=-1).max(axis=-1) <= arrays["gamma_max"])
        failed = None
        if near.any():
            rows, players = np.nonzero(near)
            near_gamma = gamma[rows, players]
            finite = np.isfinite(near_gamma).all(axis=(1, 2))
            failed = np.unique(rows[~finite]) if not finite.all() else None
            above = np.zeros(len(rows), dtype=bool)
            if finite.any():
                above[finite] = np.linalg.eigvalsh(near_gamma[finite])[:, -1] > arrays["gamma_max"][rows[finite], players[finite]]
            frozen[rows[above], players[above]] = True
        if frozen.any():
            d_gamma[frozen] = 0.0
        return failed

    def _cx(self, points, R):
        """c_x = lambda_min(sum_k omega^k omega^k' / rho^k) / M_xi per player (eq. CLRank2), (R, N)."""
        if points is None:
            return np.zeros((R, self.N))
        omega, rho = points[0], points[1]
        weights = np.where(self.point_mask, 1.0 / np.maximum(rho, 1e-300), 0.0)
        gram = (omega * weights[..., None]).swapaxes(-1, -2) @ omega
        eigenvalues = np.linalg.eigvalsh(gram)
        return np.where(self.num_points > 0, eigenvalues[..., 0] / np.maximum(self.num_points, 1), 0.0)

    def run(self, ideal=None, error_tolerance: float = 0.02) -> list[RunOutcome]:
        """Advance every run to the end or to where it leaves its bounds. ``ideal``: W_i* per
        player (None where unknown), for the time from which the relative critic error stays
        below ``error_tolerance``."""
        R, N, h, steps, every = self.R, self.N, self.h, self.steps, self.every
        ideal = _Ideal(ideal, N, self.p)
        arrays = {
            "slot_weights": self.slot_weights, "gains": self.gains, "gamma_max": self.gamma_max,
            "gamma_max_squared": self.gamma_max ** 2,
            "probe_index": self._probe_index, "state_bound": self.state_bound, "weight_bound": self.weight_bound,
            "gamma_bound": self.gamma_bound, "settle_tolerance": self.settle_tolerance,
            "frozen": np.zeros((R, N), dtype=bool),
        }
        per_run = list(arrays)
        arrays["points"] = self._point_arrays  # shared (a leading axis of 1) or one set a run, kept below
        active = np.arange(R)  # batch positions of the runs still going
        x, flat = self.x.copy(), self.flat.copy()
        settle_start = (1.0 - SETTLE_WINDOW) * steps * h
        max_rate = np.zeros((R, N))
        seen = False
        cx_min = np.full(R, np.inf)
        below = np.full((R, N), np.nan)
        outcomes: list[RunOutcome | None] = [None] * R
        started = time.perf_counter()

        def finish(rows, t, k, points=None, delta0=None, diverged=None, error=None):
            critic, gamma, actor = self._views(flat)
            for row in rows:
                r = active[row]
                outcome = RunOutcome(t_final=t, steps=k, final_state=x[row].copy(), critic=critic[row].copy(),
                                     actor=actor[row].copy(), gamma=gamma[row].copy(),
                                     diverged=None if diverged is None else diverged[row], error=error,
                                     wall_time_s=time.perf_counter() - started)
                outcome.settle_rate = max_rate[row].copy()
                outcome.settled = settled_of(max_rate[row], critic[row], arrays["settle_tolerance"][row], seen) & outcome.finished
                if delta0 is not None and outcome.finished:
                    outcome.bellman_error = delta0[row].copy()
                    delta = np.zeros((self.N, 0)) if points is None else points[2][row]
                    squares = np.where(self.point_mask, delta ** 2, 0.0).sum(axis=1)
                    outcome.extrapolation_rms = np.sqrt(squares / np.maximum(self.num_points, 1))
                    outcome.cx = self._cx(None if points is None else (points[0][row : row + 1], points[1][row : row + 1]), 1)[0]
                    outcome.cx_min = float(min(cx_min[row], outcome.cx.min()))
                    outcome.critic_below_time = below[row].copy()
                outcomes[r] = outcome

        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for k in range(steps + 1):
                t = k * h
                if k % CHECK_EVERY == 0 or k == steps:
                    bad = self._out_of_bounds(x, flat, arrays)
                    if bad.any():
                        rows = np.flatnonzero(bad)
                        critic, gamma, actor = self._views(flat)
                        verdicts = {row: self.bounds[active[row]].check_state(t, x[row]) or self.bounds[active[row]].check_learning(
                            t, critic[row], gamma[row], actor[row]) for row in rows}
                        bad[[row for row in rows if verdicts[row] is None]] = False  # (never: the same comparisons)
                        finish(np.flatnonzero(bad), t, k, diverged=verdicts)
                        keep = ~bad
                        active, x, flat = active[keep], x[keep], flat[keep]
                        max_rate, cx_min, below = max_rate[keep], cx_min[keep], below[keep]
                        self._keep(arrays, per_run, keep)
                        if not len(active):
                            break
                xdot, rates, points, delta0, failed = self.evaluate(t, x, flat, arrays)
                if k % every == 0 or k == steps:
                    critic = self._views(flat)[0]
                    if ideal.known.any():
                        _below_since(below, _relative_errors(critic, ideal.weights, ideal.norm), t, error_tolerance)
                    if k < steps and k % (CX_SAMPLES_APART * every) == 0:
                        np.minimum(cx_min, self._cx(points, len(active)).min(axis=1), out=cx_min)
                if k == steps:
                    finish(np.arange(len(active)), t, k, points, delta0)
                    break
                if failed is not None:  # the simulator raises here: the run ends with that error
                    finish(failed, t, k, error=GAMMA_NOT_FINITE)
                    keep = np.ones(len(active), dtype=bool)
                    keep[failed] = False
                    active, x, flat, xdot, rates = active[keep], x[keep], flat[keep], xdot[keep], rates[keep]
                    max_rate, cx_min, below = max_rate[keep], cx_min[keep], below[keep]
                    self._keep(arrays, per_run, keep)
                    if not len(active):
                        break
                if t >= settle_start - 1e-12:  # core.learning.settling.SettleMeter.observe
                    seen = True
                    d_critic, _, d_actor = self._views(rates)
                    np.maximum(max_rate, np.maximum(np.abs(d_critic).max(axis=-1), np.abs(d_actor).max(axis=-1)), out=max_rate)
                x = x + h * xdot
                flat += h * rates
        return outcomes

    def _keep(self, arrays, per_run, keep):
        """The arrays of the runs that go on (``keep`` a mask over the active runs)."""
        for key in per_run:
            arrays[key] = arrays[key][keep]
        if not self.shared_points:
            arrays["points"] = {name: tuple(t[keep] for t in table) if name == "products" else table[keep]
                                for name, table in arrays["points"].items()}

    def _out_of_bounds(self, x, flat, arrays):
        """Runs outside any bound (core.runs.divergence.RunBounds; NaN counts as outside), (R,)."""
        critic, gamma, actor = self._views(flat)
        R = x.shape[0]
        largest = np.abs(x).max(axis=1)
        bad = ~((largest <= arrays["state_bound"]) & np.isfinite(largest))
        weights = np.maximum(np.abs(critic).max(axis=2), np.abs(actor).max(axis=2))
        bad |= ~(weights <= arrays["weight_bound"][:, None]).all(axis=1)
        bad |= ~(np.abs(gamma.reshape(R, self.N, -1)).max(axis=2) <= arrays["gamma_bound"]).all(axis=1)
        return bad


def run_batch(configs, ideal=None, error_tolerance: float = 0.02, game: Game | None = None) -> list[RunOutcome]:
    """Outcomes of ``configs`` in order: the batchable ones advanced together (grouped by
    ``batch_key``), the others one by one with ``run_serial``."""
    outcomes = [None] * len(configs)
    warnings = [None] * len(configs)
    groups: dict = {}
    for index, config in enumerate(configs):
        key = batch_key(config)
        if key is not None:  # what Simulator(config) checks before it runs (the serial runs check there)
            try:
                warnings[index] = check_learning_step(config, config.run.time_step, "run.time_step", smaller_time_step, game)
            except ConfigError as exc:
                outcomes[index] = _not_run(config, refused=str(exc))
                continue
        groups.setdefault(key, []).append(index)
    for key, indices in groups.items():
        if key is None:
            for index in indices:
                outcomes[index] = run_serial(configs[index], ideal, error_tolerance, game)
        else:
            batch = BatchedRuns([configs[i] for i in indices], game)
            for index, outcome in zip(indices, batch.run(ideal, error_tolerance)):
                outcome.warning = warnings[index]
                outcomes[index] = outcome
    return outcomes


def _not_run(config, **why) -> RunOutcome:
    N, p, n = config.game.num_players, config.game.basis_size, config.game.state_dim
    return RunOutcome(t_final=0.0, steps=0, final_state=np.full(n, np.nan), critic=np.full((N, p), np.nan),
                      actor=np.full((N, p), np.nan), gamma=np.full((N, p, p), np.nan), **why)


def run_serial(config: GameConfig, ideal=None, error_tolerance: float = 0.02, game: Game | None = None) -> RunOutcome:
    """One run with ``Simulator.run``, summarised as ``BatchedRuns.run`` summarises a run."""
    try:
        simulator = Simulator(config)
    except ConfigError as exc:  # refused before the run (core.runs.step_limit)
        return _not_run(config, refused=str(exc))
    try:
        trajectory = simulator.run()
    except FloatingPointError as exc:
        return _not_run(config, error=str(exc))
    outcome = outcome_of(trajectory, config, simulator, ideal, error_tolerance)
    outcome.warning = "; ".join(simulator.warnings) or None
    return outcome


def outcome_of(trajectory, config, simulator, ideal=None, error_tolerance: float = 0.02) -> RunOutcome:
    """The ``RunOutcome`` of a simulator ``Trajectory`` (the same quantities from its samples)."""
    final = trajectory.final_learner
    outcome = RunOutcome(t_final=trajectory.steps * config.run.time_step, steps=trajectory.steps,
                         final_state=trajectory.final_state.copy(), critic=final.critic.copy(), actor=final.actor.copy(),
                         gamma=final.gamma.copy(), diverged=trajectory.diverged, settle_rate=trajectory.settle_rate,
                         settled=trajectory.settled, wall_time_s=trajectory.wall_time_s)
    if trajectory.diverged is not None:
        outcome.t_final = trajectory.diverged.time
        return outcome
    N, p = final.critic.shape
    ideal = _Ideal(ideal, N, p)
    outcome.bellman_error = trajectory.bellman_error[-1].copy()
    outcome.cx = trajectory.cx[-1].copy()
    outcome.cx_min = float(min(trajectory.cx[::CX_SAMPLES_APART].min(), trajectory.cx[-1].min()))
    below = np.full(N, np.nan)
    if ideal.known.any():
        for t, critic in zip(trajectory.time, trajectory.critic):
            _below_since(below, _relative_errors(critic, ideal.weights, ideal.norm), t, error_tolerance)
    outcome.critic_below_time = below
    # the extrapolation rms at the end: one more evaluation of the laws at the final state
    theta = None
    if trajectory.final_identifiers is not None:
        theta = np.array([s.theta for s in trajectory.final_identifiers if s is not None], dtype=float)
    evaluation = simulator.learner.evaluate(trajectory.final_state, final, final.actor, None, theta)
    outcome.extrapolation_rms = simulator.learner.extrapolation_rms(evaluation)
    if trajectory.final_identifiers is not None:
        outcome.theta_hat = [None if s is None else np.asarray(s.theta, float).copy() for s in trajectory.final_identifiers]
    return outcome
