"""The concurrent-learning critic, least-squares gain and actor of section III.

One ``Learner`` holds any subset of the players: all of them in the monolithic
simulator, one in a player node. Every quantity is evaluated for a stack of
"slots" per player: slot 0 is the trajectory point x(t), slots 1..M_i are the
player's extrapolation points x_ik. What depends only on the fixed points (sigma',
f, g_j, x'Q_i x there) is formed once in ``__init__``; a step is one call of the
compiled laws (``core.learning.kernels``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..games.game import Game, PointTerms
from . import kernels


@dataclass(frozen=True)
class LearnerGains:
    """Gains of one player's update laws (eqs. CriticUpdate, ActorUpdate)."""

    eta_c1: float
    eta_c2: float
    eta_a1: float
    eta_a2: float
    beta: float
    nu: float
    gamma_max: float

    def validate(self, prefix: str) -> None:
        for name in ("eta_c1", "eta_c2", "eta_a1", "eta_a2", "beta", "nu", "gamma_max"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise ConfigError(f"{prefix}.{name}", f"must be finite, got {value}")
            strict = name in ("eta_c1", "eta_a1", "nu", "gamma_max")
            if value < 0 or (strict and value == 0):
                raise ConfigError(f"{prefix}.{name}", f"must be {'positive' if strict else 'non-negative'}, got {value}")


class LearnerState:
    """Critic weights W_ci (P, p), least-squares gains Gamma_i (P, p, p), actor weights W_ai (P, p).

    The three are views into one flat array, so that an Euler step of all of them is one
    vector operation (``axpy``) and the update laws write their rates in place."""

    __slots__ = ("flat", "critic", "gamma", "actor")

    def __init__(self, critic, gamma, actor):
        critic, gamma, actor = (np.asarray(a, dtype=float) for a in (critic, gamma, actor))
        P, p = critic.shape
        if gamma.shape != (P, p, p) or actor.shape != (P, p):
            raise ValueError(f"learner state: critic {critic.shape}, gamma {gamma.shape}, actor {actor.shape} do not fit")
        self._bind(np.concatenate([critic.ravel(), gamma.ravel(), actor.ravel()]), P, p)

    @classmethod
    def from_flat(cls, flat: np.ndarray, players: int, basis_size: int) -> "LearnerState":
        state = cls.__new__(cls)
        state._bind(flat, players, basis_size)
        return state

    def _bind(self, flat, P, p):
        n = P * p
        self.flat = flat
        self.critic = flat[:n].reshape(P, p)
        self.gamma = flat[n : n + n * p].reshape(P, p, p)
        self.actor = flat[n + n * p :].reshape(P, p)

    def copy(self) -> "LearnerState":
        return LearnerState.from_flat(self.flat.copy(), *self.critic.shape)

    def axpy(self, step: float, rate: "LearnerState") -> "LearnerState":
        """self + step * rate, a new state."""
        return LearnerState.from_flat(self.flat + step * rate.flat, *self.critic.shape)


@dataclass
class Evaluation:
    """What one evaluation of the laws computed, kept for diagnostics."""

    rate: LearnerState
    omega: np.ndarray  # (P, K, p)
    rho: np.ndarray  # (P, K)
    delta: np.ndarray  # (P, K) approximate Bellman errors, slot 0 on the trajectory
    controls: np.ndarray | None = None  # (N, m_max) every player's u_j at x with the bundle (eq. Vu)


def kernel_gains(gains: LearnerGains) -> np.ndarray:
    """One player's row of the compiled laws' gains (``kernels.GAIN_COLUMNS``)."""
    return np.array([gains.nu, gains.beta, np.sqrt(gains.eta_c1), gains.eta_a1, gains.eta_a1 + gains.eta_a2,
                     gains.gamma_max ** 2])


def drift_regressor_at(model, state: np.ndarray) -> np.ndarray:
    """Y(x) (n, q) at one state: the model's scalar fast path where it has one."""
    if hasattr(model, "regressor_at_point"):
        return model.regressor_at_point(state)
    return model.drift_regressor(state[None, :])[0]


class Learner:
    """Update laws of the players ``players`` (0-based) of ``game``.

    ``identified[k]`` says that local player k does not know f: its omega uses the
    estimate f_hat = Y(x) theta_hat_k of its identifier (``evaluate(..., theta=...)``).
    The laws themselves are ``core.learning.kernels.evaluate_laws``; this class holds what they
    read at the fixed points and hands them the trajectory point."""

    def __init__(self, game: Game, players, gains, extrapolation_points, identified=None):
        kernels.require_compiler()
        self.game = game
        self.players = list(players)
        if len(gains) != len(self.players) or len(extrapolation_points) != len(self.players):
            raise ConfigError("learner", "needs gains and extrapolation points for each player it learns for")
        n, p, N, m = game.state_dim, game.basis_size, game.num_players, game.max_input_dim
        P = len(self.players)
        self._points = []
        for k, (gain, points) in enumerate(zip(gains, extrapolation_points)):
            gain.validate(f"player_{self.players[k] + 1}.learner")
            points = np.asarray(points, dtype=float).reshape(-1, n) if len(points) else np.zeros((0, n))
            if not np.all(np.isfinite(points)):
                raise ConfigError(f"player_{self.players[k] + 1}.learner.extrapolation", "has non-finite points")
            self._points.append(np.ascontiguousarray(points))
        self.num_points = np.array([len(points) for points in self._points], dtype=np.int64)
        K = 1 + int(self.num_points.max(initial=0))
        # The bases: one table of exponents when every player shares one, else one per player.
        shared = game._same_basis
        self._exponents = np.ascontiguousarray(np.stack([b.exponents for b in (game.bases[:1] if shared else game.bases)]),
                                               dtype=np.int64)
        self._basis_of = np.zeros(N, dtype=np.int64) if shared else np.arange(N, dtype=np.int64)
        self._own_basis = self._basis_of[self.players].copy()
        self._jacobian_scratch = np.empty((1, 1, len(self._exponents), p, n))
        self._local = np.array(self.players, dtype=np.int64)
        self._no_law, self._no_rates = (np.zeros((0, 0)), np.zeros(0)), np.zeros(P)
        self._work = np.empty(kernels.work_size(N, n, m, p))
        self._state_costs = np.ascontiguousarray(np.stack([game.state_costs[i] for i in self.players]))
        self._input_costs = np.ascontiguousarray(game.input_cost_padded[self.players])  # R_ij, (P, N, m, m)
        self._half_inverse = np.ascontiguousarray(game.half_input_cost_inv)  # -1/2 R_jj^-1, (N, m, m)
        # Slot weights: eta_c1 on the trajectory, eta_c2 / M_i on each point, 0 on padding.
        self.slot_weights = np.zeros((P, K))
        self.gains = np.zeros((P, len(kernels.GAIN_COLUMNS)))  # the laws' gains, a row a player
        self.gamma_max = np.zeros(P)
        for k, gain in enumerate(gains):
            self._write_gains(k, gain)
        # What the laws read at the points (slot 0 of each is the trajectory's, filled per call).
        self._point_jacobians = np.zeros((P, K, len(self._exponents), p, n))
        self._point_drift = np.zeros((P, K, n))
        self._point_g = np.zeros((P, K, N, n, m))
        # h_j, sigma_j' h_j and sigma_j' g_j at the points (kernels.form_point_products)
        self._point_products = (np.zeros((P, K, N, n, m)), np.zeros((P, K, N, p, m)), np.zeros((P, K, N, p, m)))
        self._policy_scratch = (np.empty((1, 1, N, n, m)), np.empty((1, 1, N, p, m)), np.empty((1, 1, N, p, m)))
        self._point_state_cost = np.zeros((P, K))
        for k, points in enumerate(self._points):
            for slot, point in enumerate(points, start=1):
                for b, exponents in enumerate(self._exponents):
                    kernels.basis_jacobian(point, exponents, self._point_jacobians[k, slot, b])
            if len(points):
                self._point_drift[k, 1 : 1 + len(points)] = game.model.drift(points)
                self._point_state_cost[k, 1 : 1 + len(points)] = np.einsum("mn,nl,ml->m", points, self._state_costs[k], points)
        self._write_input_gains()
        self.point_mask = np.zeros((P, K), dtype=bool)
        for k, M in enumerate(self.num_points):
            self.point_mask[k, 1 : 1 + M] = True
        self._saturation_cache = None
        self._init_identified([False] * P if identified is None else list(identified))

    def _write_gains(self, local: int, gains: LearnerGains) -> None:
        M = int(self.num_points[local])
        self.slot_weights[local, 0] = gains.eta_c1
        self.slot_weights[local, 1 : 1 + M] = gains.eta_c2 / M if M else 0.0
        self.gains[local] = kernel_gains(gains)
        self.gamma_max[local] = gains.gamma_max
        self._gamma_max_squared = self.gamma_max ** 2

    def _write_input_gains(self) -> None:
        """g_j at every point, padded (N, n, m): once, or again when the g_j the players use changed."""
        for k, points in enumerate(self._points):
            if len(points):
                self._point_g[k, 1 : 1 + len(points)] = self.game._input_matrices(points)
        kernels.form_point_products(self._point_jacobians, self._point_g, self._half_inverse, self._basis_of,
                                    self.num_points, *self._point_products)

    def input_gains_changed(self) -> None:
        """The game's model now has other g_j (the players' estimate g_hat_j): the points' g_j
        are formed anew, all points of a player in one call."""
        self._write_input_gains()

    def _init_identified(self, identified) -> None:
        """Y(x) (n, q) at every point of the identified players: f_hat = Y(x) theta_hat there."""
        P, K, n = self._point_drift.shape
        self._identified_mask = np.array(identified, dtype=np.bool_)
        self.identified = np.flatnonzero(identified)
        self.num_drift_params = 0
        self._point_regressors = np.zeros((P, K, n, 0))
        self._no_regressor = np.zeros((n, 0))
        self._theta = np.zeros((P, 0))
        if not len(self.identified):
            return
        model = self.game.model
        if not hasattr(model, "drift_regressor"):
            raise ConfigError(
                f"player_{self.players[self.identified[0]] + 1}.learner.identifier.enabled",
                "the model has no drift regressor Y(x) (f(x) = Y(x) theta) to identify; give the model "
                "drift_regressor(X) -> (M, n, q), or disable the identifier",
            )
        q = self.num_drift_params = model.drift_regressor(np.zeros((1, n))).shape[-1]
        self._point_regressors = np.zeros((P, K, n, q))
        self._theta = np.zeros((P, q))
        for k in self.identified:
            points = self._points[k]
            if len(points):
                self._point_regressors[k, 1 : 1 + len(points)] = model.drift_regressor(points)

    def set_gains(self, local: int, gains: LearnerGains) -> None:
        """Replace one local player's gains, all or nothing (validated first)."""
        gains.validate(f"player_{self.players[local] + 1}.learner")
        self._write_gains(local, gains)
        self._saturation_cache = None

    def trajectory_point(self, state: np.ndarray):
        """f(x) (n,) and g_j(x) (N, n, m) padded at one state: what ``evaluate`` and ``policy``
        need there (the model's scalar path where it has one; no basis terms)."""
        if self.game._scalar_model:
            return self.game.model.at_point(state)
        points = state[None, :]
        return self.game.model.drift(points)[0], self.game._input_matrices(points)[0]

    def new_evaluation(self) -> Evaluation:
        """Arrays for ``evaluate(..., out=...)``: a loop that keeps one allocates nothing a step."""
        P, K = self.slot_weights.shape
        p, N, m = self.game.basis_size, self.game.num_players, self.game.max_input_dim
        rate = LearnerState.from_flat(np.empty(P * (2 * p + p * p)), P, p)
        return Evaluation(rate, np.empty((P, K, p)), np.empty((P, K)), np.empty((P, K)), np.empty((N, m)))

    def evaluate(self, state: np.ndarray, learner_state: LearnerState, all_actor: np.ndarray, point=None,
                 theta: np.ndarray | None = None, regressor: np.ndarray | None = None,
                 out: Evaluation | None = None) -> Evaluation:
        """Right-hand sides of eqs. CriticUpdate and ActorUpdate at x = state, and every
        player's u_j there with the bundle (``Evaluation.controls``).

        ``all_actor`` (N, p) holds every player's actor weights W_aj (the coordinator's bundle);
        the rows of the local players must equal ``learner_state.actor``. ``point``: (f(x), g(x))
        of ``trajectory_point``, or the game's ``PointTerms`` at ``state``, when the caller has
        them already. With identified players, ``theta``: one row theta_hat per identified
        player, or one (q,) estimate that all of them share; and optionally the drift regressor
        Y(state) (n, q). ``out``: an evaluation of ``new_evaluation`` to fill (and return).
        """
        state = np.asarray(state, dtype=float)
        if point is None:
            drift, g = self.trajectory_point(state)
        elif isinstance(point, PointTerms):
            drift, g = point.drift[0], point.g[0]
        else:
            drift, g = point
        if len(self.identified):
            if theta is None:
                raise ValueError("identified players need theta_hat")
            if regressor is None:
                regressor = drift_regressor_at(self.game.model, state)
            self._theta[self.identified] = theta
        else:
            regressor = self._no_regressor
        evaluation = self.new_evaluation() if out is None else out
        rate = evaluation.rate
        over = kernels.evaluate_laws(
            state, drift, g, regressor, self._theta, self._identified_mask, self._exponents, self._basis_of,
            self._own_basis, self._point_jacobians, self._point_drift, self._point_regressors, self._point_products,
            self._point_state_cost, self.num_points, self._state_costs, self._input_costs, self._half_inverse,
            self.slot_weights, self.gains, learner_state.flat, np.ascontiguousarray(all_actor, dtype=float), rate.flat,
            evaluation.omega, evaluation.rho, evaluation.delta, evaluation.controls, self._work)
        if over:  # eq. CriticUpdate's 1{||Gamma_i||_2 <= Gamma_bar_i}: a saturated gain is frozen
            frozen = self._frozen_gains(learner_state.gamma)
            if frozen is not None:
                rate.gamma *= frozen
        return evaluation

    def learning_pass(self, count: int, time_step: float, state: np.ndarray, learner_state: LearnerState,
                      bundle: np.ndarray, point, out: Evaluation, theta=None, regressor=None, law=None, estimate=None,
                      settle_from: int = 0, max_rate=None) -> int:
        """``count`` Euler steps of the laws at one sample ``state`` with the bundle held
        (``kernels.learning_pass``): ``learner_state`` advanced in place, ``bundle`` (N, p),
        float, contiguous, its local rows kept equal to the weights. ``point``: (f(x), g(x)).
        With identified players: ``theta`` and ``regressor`` as ``evaluate`` takes them, and the
        identifier's Euler step ``law`` (step_matrix, step_vector) taken on ``estimate`` (its
        theta_hat, in place) each step. ``max_rate`` (P,): the settling meter's largest rates,
        raised from step ``settle_from`` on. ``out`` holds the last step's evaluation. Returns the
        steps taken: fewer where a step's gain Gamma_i may be saturated (``evaluate`` takes it)."""
        drift, g = point
        if len(self.identified):
            if regressor is None:
                regressor = drift_regressor_at(self.game.model, state)
            self._theta[self.identified] = theta
        else:
            regressor = self._no_regressor
        law_matrix, law_vector = (self._no_law if law is None else law)
        estimate = self._no_law[1] if estimate is None else estimate
        return kernels.learning_pass(
            count, time_step, state, drift, g, regressor, self._theta, self._identified_mask, self._exponents,
            self._basis_of, self._own_basis, self._point_jacobians, self._point_drift, self._point_regressors,
            self._point_products, self._point_state_cost, self.num_points, self._state_costs, self._input_costs,
            self._half_inverse, self.slot_weights, self.gains, learner_state.flat, bundle, self._local, out.rate.flat,
            out.omega, out.rho, out.delta, out.controls, self._work, law_matrix, law_vector, estimate,
            np.empty_like(estimate), settle_from, self._no_rates if max_rate is None else max_rate)

    def policy(self, state: np.ndarray, g: np.ndarray, actor: np.ndarray, players: np.ndarray) -> np.ndarray:
        """u_j at x = state of the players ``players`` (int64, 0-based) with their actor weights
        ``actor`` (one row each) and g_j(x) ``g`` (N, n, m) padded: (len(players), m_max) (eq. Vu).
        The laws' own code, so a player's control and the laws' u_j are the same bits."""
        out = np.empty((len(players), self.game.max_input_dim))
        kernels.policy_at(state, g, self._half_inverse, self._exponents, self._basis_of, actor, players,
                          self._jacobian_scratch, *self._policy_scratch, self._work, out)
        return out

    def _frozen_gains(self, gamma: np.ndarray):
        """None when every ||Gamma_i||_2 <= Gamma_bar_i, else the indicator 1{||Gamma_i||_2 <= Gamma_bar_i}
        shaped (P, 1, 1). A saturated Gamma is frozen (its rate is zero), so the answer for the
        same Gammas, byte for byte, is remembered rather than recomputed every step; and the
        Frobenius norm bounds the spectral one, so eigvalsh runs only near the bound."""
        key = gamma.tobytes()
        cached = self._saturation_cache
        if cached is not None and cached[0] == key:
            return cached[1]
        below = (gamma.reshape(gamma.shape[0], -1) ** 2).sum(axis=1) <= self._gamma_max_squared
        if below.all():
            return None
        near = ~below
        near_gamma = gamma[near]
        near_key = near.tobytes() + near_gamma.tobytes()  # the saturated ones alone, others learning
        if cached is not None and cached[2] == near_key:
            below[near] = cached[3]
        else:
            if not np.all(np.isfinite(near_gamma)):
                raise FloatingPointError("the least-squares gain Gamma became non-finite; reduce run.time_step or the gains")
            below[near] = np.linalg.eigvalsh(near_gamma)[:, -1] <= self.gamma_max[near]
        factor = None if below.all() else below.astype(float)[:, None, None]
        self._saturation_cache = (key, factor, near_key, below[near])
        return factor

    def assumption1(self, evaluation: Evaluation):
        """c_x = lambda_min(sum_k omega^k omega^k' / rho^k) / M_xi and its rank, per player (eq. CLRank2)."""
        p = self.game.basis_size
        weights = np.where(self.point_mask, 1.0 / np.maximum(evaluation.rho, 1e-300), 0.0)
        gram = np.einsum("pka,pk,pkb->pab", evaluation.omega, weights, evaluation.omega)
        eigenvalues = np.linalg.eigvalsh(gram)
        tolerance = p * np.finfo(float).eps * np.maximum(np.abs(eigenvalues).max(axis=1), 1e-300)
        rank = (eigenvalues > tolerance[:, None]).sum(axis=1)
        cx = np.where(self.num_points > 0, eigenvalues[:, 0] / np.maximum(self.num_points, 1), 0.0)
        return cx, rank

    def extrapolation_rms(self, evaluation: Evaluation) -> np.ndarray:
        squares = np.where(self.point_mask, evaluation.delta ** 2, 0.0).sum(axis=1)
        return np.sqrt(squares / np.maximum(self.num_points, 1))
