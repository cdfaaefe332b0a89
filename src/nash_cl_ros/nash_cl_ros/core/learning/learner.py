"""The concurrent-learning critic, least-squares gain and actor of section III, vectorised.

One ``Learner`` holds any subset of the players: all of them in the monolithic
simulator, one in a player node. Every quantity is evaluated for a stack of
"slots" per player: slot 0 is the trajectory point x(t), slots 1..M_i are the
player's extrapolation points x_ik. Everything that depends only on the fixed
points is computed once in ``__init__``; a step costs a fixed number of numpy
calls whatever the number of points.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..games.game import Game, PointTerms

# a . b over the last axis. np.vecdot (numpy >= 2) is a single pass; the einsum serves the
# numpy 1.26 of a ROS 2 Jazzy apt install. (A batched matmul of 1 x p by p x 1 products here
# cost more than a tenth of the learner's step.)
_vecdot = getattr(np, "vecdot", None) or (lambda a, b: np.einsum("...i,...i->...", a, b))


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


def drift_regressor_at(model, state: np.ndarray) -> np.ndarray:
    """Y(x) (n, q) at one state: the model's scalar fast path where it has one."""
    if hasattr(model, "regressor_at_point"):
        return model.regressor_at_point(state)
    return model.drift_regressor(state[None, :])[0]


class Learner:
    """Update laws of the players ``players`` (0-based) of ``game``.

    ``identified[k]`` says that local player k does not know f: its omega uses the
    estimate f_hat = Y(x) theta_hat_k of its identifier (``evaluate(..., theta=...)``)."""

    def __init__(self, game: Game, players, gains, extrapolation_points, identified=None):
        self.game = game
        self.players = list(players)
        if len(gains) != len(self.players) or len(extrapolation_points) != len(self.players):
            raise ConfigError("learner", "needs gains and extrapolation points for each player it learns for")
        n, p, N = game.state_dim, game.basis_size, game.num_players
        self.num_points = np.array([len(points) for points in extrapolation_points], dtype=int)
        slots = 1 + int(self.num_points.max(initial=0))
        P = len(self.players)
        for k, (gain, points) in enumerate(zip(gains, extrapolation_points)):
            gain.validate(f"player_{self.players[k] + 1}.learner")
            points = np.asarray(points, dtype=float).reshape(-1, n) if len(points) else np.zeros((0, n))
            if not np.all(np.isfinite(points)):
                raise ConfigError(f"player_{self.players[k] + 1}.learner.extrapolation", "has non-finite points")
        self.eta_c1 = np.array([g.eta_c1 for g in gains])
        self.eta_a1 = np.array([g.eta_a1 for g in gains])[:, None]
        self.eta_a12 = np.array([g.eta_a1 + g.eta_a2 for g in gains])[:, None]  # eta_a1 + eta_a2
        self.sqrt_eta_c1 = np.sqrt(self.eta_c1)[:, None]
        self.beta = np.array([g.beta for g in gains])[:, None, None]
        self.nu = np.array([g.nu for g in gains])[:, None]
        self.gamma_max = np.array([g.gamma_max for g in gains])
        self._gamma_max_squared = self.gamma_max ** 2
        # Slot weights: eta_c1 on the trajectory, eta_c2 / M_xi on each point, 0 on padding.
        self.slot_weights = np.zeros((P, slots))
        self.slot_weights[:, 0] = self.eta_c1
        # omega_i = regressor @ [1, vec W_a] and delta_i - omega_i' W_ci = cost_terms @ [1, vec(W_aj W_aj')]
        # (eq. deltaiHat), so each is one matrix-vector product over all players and slots:
        #   regressor[i, k, a]  = [sigma_i' f | -1/2 [sigma_i' G_j sigma_j'^T]_(j, b)]          (p, 1 + N p)
        #   cost_terms[i, k]    = [x' Q_i x  | 1/4 [sigma_j' G_ij sigma_j'^T]_(a, j, b)]      (1 + p N p)
        self.regressor = np.zeros((P, slots, p, 1 + N * p))
        self.cost_terms = np.zeros((P, slots, 1 + p * N * p))
        self._input_costs = game.input_cost_padded[self.players]  # R_ij of the local players, (P, N, m, m)
        self._state_costs = np.stack([game.state_costs[i] for i in self.players])
        self._points = [np.asarray(points, dtype=float).reshape(-1, n) if len(points) else np.zeros((0, n))
                        for points in extrapolation_points]
        for k, points in enumerate(self._points):
            if len(points):
                self.slot_weights[k, 1 : 1 + len(points)] = gains[k].eta_c2 / len(points)
        self._write_points()
        self._saturation_cache = None
        self._omega_shape = (P, slots, p)
        self._regressor_2d = self.regressor.reshape(-1, 1 + N * p)
        self._cost_2d = self.cost_terms.reshape(-1, 1 + p * N * p)
        # [1, vec W_a] and [1, vec(W_aj W_aj')], refilled every evaluation.
        self._actor_augmented = np.ones(1 + N * p)
        self._outer_augmented = np.ones(1 + p * N * p)
        self._actor_rows = self._actor_augmented[1:].reshape(N, p)
        self._actor_outer = self._outer_augmented[1:].reshape(p, N, p)  # [a, j, b] = W_aj[a] W_aj[b]
        # Slot 0 as views shaped for direct writes ([i, a, j, b] for the couplings).
        self._slot_drift = self.regressor[:, 0, :, 0]
        self._slot_coupling = self.regressor[:, 0, :, 1:].reshape(P, p, N, p)
        self._slot_state_cost = self.cost_terms[:, 0, 0]
        self._slot_cost = self.cost_terms[:, 0, 1:].reshape(P, p, N, p)
        for view, base in ((self._slot_coupling, self.regressor), (self._slot_cost, self.cost_terms),
                           (self._actor_rows, self._actor_augmented), (self._actor_outer, self._outer_augmented)):
            assert np.shares_memory(view, base), "a slot view became a copy"
        self.point_mask = np.zeros((P, slots), dtype=bool)
        for k, m in enumerate(self.num_points):
            self.point_mask[k, 1 : 1 + m] = True
        self._init_identified([False] * P if identified is None else list(identified), extrapolation_points)

    def _write_points(self) -> None:
        """The extrapolation points' factors of omega_i and delta_i (eq. deltaiHat), from the
        game's f and g_j there: once, or again when the g_j the players use have changed."""
        self._point_jacobians = []
        for k, points in enumerate(self._points):
            m = len(points)
            terms = self.game.point_terms(points) if m else None
            self._point_jacobians.append(None if terms is None else terms.jacobians)
            if m == 0:
                continue
            drift_term, coupling, cost_coupling, state_cost = self.regressor_terms(terms, [k])
            self.regressor[k, 1 : 1 + m, :, 0] = drift_term[:, 0]  # each is (M, 1, ...) for the one player k
            self.regressor[k, 1 : 1 + m, :, 1:] = coupling[:, 0]
            self.cost_terms[k, 1 : 1 + m, 0] = state_cost[:, 0]
            self.cost_terms[k, 1 : 1 + m, 1:] = cost_coupling[:, 0]

    def input_gains_changed(self) -> None:
        """The game's model now has other g_j (the players' estimate g_hat_j): the points'
        factors that depend on them (G_j, G_ij of eq. deltaiHat) are formed anew, all points of
        a player in one call; sigma_i' f (or an identified player's sigma_i' f_hat) and x'Q_i x
        there do not depend on g_j and stay."""
        for k, points in enumerate(self._points):
            m = len(points)
            if m == 0:
                continue
            coupling, cost_coupling = self._input_factors(self.game.input_terms(points, self._point_jacobians[k]), [k])
            self.regressor[k, 1 : 1 + m, :, 1:] = coupling[:, 0]
            self.cost_terms[k, 1 : 1 + m, 1:] = cost_coupling[:, 0]

    def _init_identified(self, identified, extrapolation_points) -> None:
        """sigma_i'(x) Y(x) (p, q) at every slot of the identified players: fixed at the points,
        so that the drift term sigma_i' f_hat = (sigma_i' Y) theta_hat stays one product a step."""
        self.identified = np.flatnonzero(identified)
        self.num_drift_params = 0
        self._all_identified = len(self.identified) == len(self.players)
        if not len(self.identified):
            return
        model, n, p = self.game.model, self.game.state_dim, self.game.basis_size
        if not hasattr(model, "drift_regressor"):
            raise ConfigError(
                f"player_{self.players[self.identified[0]] + 1}.learner.identifier.enabled",
                "the model has no drift regressor Y(x) (f(x) = Y(x) theta) to identify; give the model "
                "drift_regressor(X) -> (M, n, q), or disable the identifier",
            )
        q = self.num_drift_params = model.drift_regressor(np.zeros((1, n))).shape[-1]
        slots = self.regressor.shape[1]
        self._sigma_regressor = np.zeros((len(self.identified), slots, p, q))
        for row, k in enumerate(self.identified):
            points = np.asarray(extrapolation_points[k], dtype=float).reshape(-1, n) if len(extrapolation_points[k]) else np.zeros((0, n))
            if len(points):
                jacobians = self.game.point_terms(points).jacobians
                jacobian = jacobians[:, 0] if jacobians.shape[1] == 1 else jacobians[:, self.players[k]]
                self._sigma_regressor[row, 1 : 1 + len(points)] = jacobian @ model.drift_regressor(points)
        self._sigma_regressor_2d = self._sigma_regressor.reshape(len(self.identified), slots * p, q)
        self._theta_key = None  # theta_hat whose drift terms the points' slots hold

    def _write_identified_drift(self, terms: PointTerms, theta: np.ndarray, regressor: np.ndarray) -> None:
        """sigma_i' f_hat = (sigma_i' Y) theta_hat_i at every slot of the identified players (eq.
        deltaiHat with f_hat). The points' part changes only with theta_hat, which settles to a
        fixed value once identified, so it is rewritten only when theta_hat changed."""
        key = theta.tobytes()
        if key != self._theta_key:
            self._theta_key = key
            # theta (q,): one estimate for every identified player; (P_id, q): one row each
            drift = (self._sigma_regressor_2d @ (theta if theta.ndim == 1 else theta[:, :, None])).reshape(self._sigma_regressor.shape[:3])
            if self._all_identified:
                self.regressor[:, :, :, 0] = drift
            else:
                self.regressor[self.identified, :, :, 0] = drift
        # slot 0, the trajectory point: sigma_i'(x) (Y(x) theta_hat_i)
        jacobians = terms.jacobians[0]
        if theta.ndim == 1 and jacobians.shape[0] == 1:  # one estimate, one basis: one (p,) row for all
            slot = jacobians[0] @ (regressor @ theta)
        else:
            f_hat = np.atleast_2d(theta) @ regressor.T  # (P_id or 1, n)
            jac = jacobians[:1] if jacobians.shape[0] == 1 else jacobians[np.asarray(self.players)[self.identified]]
            slot = (jac @ f_hat[:, :, None])[..., 0]
        if self._all_identified:
            self.regressor[:, 0, :, 0] = slot
        else:
            self.regressor[self.identified, 0, :, 0] = slot

    def set_gains(self, local: int, gains: LearnerGains) -> None:
        """Replace one local player's gains, all or nothing (validated first)."""
        gains.validate(f"player_{self.players[local] + 1}.learner")
        m = int(self.num_points[local])
        self.eta_c1[local] = gains.eta_c1
        self.slot_weights[local, 0] = gains.eta_c1
        if m:
            self.slot_weights[local, 1 : 1 + m] = gains.eta_c2 / m
        self.sqrt_eta_c1[local, 0] = np.sqrt(gains.eta_c1)
        self.eta_a1[local, 0] = gains.eta_a1
        self.eta_a12[local, 0] = gains.eta_a1 + gains.eta_a2
        self.beta[local, 0, 0] = gains.beta
        self.nu[local, 0] = gains.nu
        self.gamma_max[local] = gains.gamma_max
        self._gamma_max_squared = self.gamma_max ** 2
        self._saturation_cache = None

    def regressor_terms(self, terms: PointTerms, local=None):
        """The point-only factors of omega_i and delta_i (eq. deltaiHat) at ``terms.points``
        for the local players ``local`` (positions in ``self.players``; all by default).

        Returns, each (M, P or 1, ...): sigma_i' f (p), -1/2 [sigma_i' G_j sigma_j'^T]_j (p, N p),
        1/4 sigma_j' G_ij sigma_j'^T flattened (N p p) and x' Q_i x. With h_j = -1/2 g_j R_jj^-1,
        -1/2 sigma_i' G_j sigma_j'^T = (sigma_i' h_j)(sigma_j' g_j)' and
        1/4 sigma_j' G_ij sigma_j'^T = (sigma_j' h_j) R_ij (sigma_j' h_j)', so no n x n product is formed.
        """
        local = slice(None) if local is None else list(local)
        jacobians = terms.jacobians
        jac_local = jacobians if jacobians.shape[1] == 1 else jacobians[:, np.asarray(self.players)[local]]
        drift_term = (jac_local @ terms.drift[:, None, :, None])[..., 0]
        coupling, cost_coupling = self._input_factors(terms, local)
        state_cost = np.einsum("mn,inl,ml->mi", terms.points, self._state_costs[local], terms.points)
        return drift_term, coupling, cost_coupling, state_cost

    def _input_factors(self, terms: PointTerms, local):
        """The two factors of ``regressor_terms`` that depend on the g_j."""
        local = slice(None) if local is None else list(local)
        jacobians = terms.jacobians
        jac_local = jacobians if jacobians.shape[1] == 1 else jacobians[:, np.asarray(self.players)[local]]
        coupling = (jac_local[:, :, None] @ terms.half_gain[:, None]) @ np.swapaxes(terms.sigma_g, -1, -2)[:, None]
        M, P, N, p = coupling.shape[:4]  # [m, i, j, a, b] -> [m, i, a, (j, b)]
        coupling = np.swapaxes(coupling, 2, 3).reshape(M, P, p, N * p)
        gain = terms.policy_gain[:, None]
        cost_coupling = gain @ self._input_costs[local] @ np.swapaxes(gain, -1, -2)  # [m, i, j, a, b]
        cost_coupling = np.swapaxes(cost_coupling, 2, 3).reshape(M, -1, p * N * p)
        return coupling, cost_coupling

    def _write_trajectory_slot(self, terms: PointTerms) -> None:
        """Slot 0 is the trajectory point, the only one whose factors change with x(t): the same
        products as ``regressor_terms`` for one point, written straight into the slot."""
        if terms.jacobians.shape[1] == 1:  # one basis for all: sigma_i' h_j is the policy gain
            jac = terms.jacobians[0]
            left = terms.policy_gain[0]  # [j, a, m]
        else:
            jac = terms.jacobians[0, self.players]
            left = jac[:, None] @ terms.half_gain[0]  # [i, j, a, m]
        if not self._all_identified:  # an identified player's drift term is sigma' Y theta_hat instead
            self._slot_drift[...] = jac @ terms.drift[0]
        # [i, j, a, b] -> [i, a, j, b]
        self._slot_coupling[...] = (left @ terms.sigma_g[0].swapaxes(-1, -2)).swapaxes(-3, -2)
        gain = terms.policy_gain[0]
        self._slot_cost[...] = (gain @ self._input_costs @ gain.swapaxes(-1, -2)).swapaxes(1, 2)
        x = terms.points[0]
        self._slot_state_cost[...] = (self._state_costs @ x) @ x

    def evaluate(self, state: np.ndarray, learner_state: LearnerState, all_actor: np.ndarray, terms: PointTerms | None = None,
                 theta: np.ndarray | None = None, regressor: np.ndarray | None = None) -> Evaluation:
        """Right-hand sides of eqs. CriticUpdate and ActorUpdate at x = state.

        ``all_actor`` (N, p) holds every player's actor weights W_aj (the coordinator's bundle);
        the rows of the local players must equal ``learner_state.actor``. ``terms`` are the
        game's point terms at ``state`` when the caller has them already. With identified
        players, ``theta``: one row theta_hat per identified player, or one (q,) estimate that
        all of them share; and optionally the drift regressor Y(state) (n, q).
        """
        if terms is None:
            terms = self.game.point_terms(np.asarray(state, dtype=float)[None, :])
        self._write_trajectory_slot(terms)
        if len(self.identified):
            if theta is None:
                raise ValueError("identified players need theta_hat")
            if regressor is None:
                regressor = drift_regressor_at(self.game.model, np.asarray(state, dtype=float))
            self._write_identified_drift(terms, theta, regressor)

        critic, gamma, actor = learner_state.critic, learner_state.gamma, learner_state.actor
        P, p = actor.shape
        self._actor_rows[...] = all_actor
        np.multiply(all_actor.T[:, :, None], all_actor, out=self._actor_outer)
        # omega_i = sigma_i' f - 1/2 sum_j sigma_i' G_j sigma_j'^T W_aj  (eq. deltaiHat), (P, K, p)
        omega = self._regressor_2d.dot(self._actor_augmented).reshape(self._omega_shape)
        critic_term = (omega @ critic[:, :, None])[..., 0]  # omega' W_ci, (P, K)
        # delta_i = omega_i' W_ci + x'Q_i x + 1/4 sum_j W_aj' sigma_j' G_ij sigma_j'^T W_aj  (eq. deltaiHat)
        delta = critic_term + self._cost_2d.dot(self._outer_augmented).reshape(critic_term.shape)
        gamma_omega = omega @ gamma  # (Gamma_i omega)', Gamma_i symmetric
        # rho_i = 1 + nu_i omega' Gamma_i omega
        rho = 1.0 + self.nu * _vecdot(omega, gamma_omega)
        normalised = self.slot_weights / rho
        rate = LearnerState.from_flat(np.empty(learner_state.flat.size), P, p)
        # eq. CriticUpdate: -eta_c1 Gamma omega delta / rho - eta_c2 / M sum_k Gamma omega^k delta^k / rho^k
        np.negative(((normalised * delta)[:, None, :] @ gamma_omega)[:, 0], out=rate.critic)
        # eq. CriticUpdate: Gamma' = (beta Gamma - eta_c1 Gamma omega omega' Gamma / rho^2) 1{||Gamma|| <= Gamma_bar}
        trajectory = gamma_omega[:, 0] * (self.sqrt_eta_c1 / rho[:, :1])  # sqrt(eta_c1) Gamma omega / rho
        np.subtract(self.beta * gamma, trajectory[:, :, None] * trajectory[:, None, :], out=rate.gamma)
        frozen = self._frozen_gains(gamma)
        if frozen is not None:
            rate.gamma *= frozen
        # eq. ActorUpdate: -eta_a1 (W_ai - W_ci) - eta_a2 W_ai
        #   + 1/4 sum_j [sum_k w_k (omega_k' W_ci / rho_k) sigma_j' G_ij sigma_j'^T] W_aj
        weighted_coupling = ((normalised * critic_term)[:, None, :] @ self.cost_terms)[:, 0, 1:].reshape(P, p, -1)  # [i, a, (j, b)]
        np.add(self.eta_a1 * critic - self.eta_a12 * actor, weighted_coupling @ self._actor_augmented[1:], out=rate.actor)
        return Evaluation(rate, omega, rho, delta)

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
