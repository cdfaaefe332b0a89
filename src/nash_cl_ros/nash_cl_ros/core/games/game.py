"""The game: plant model, costs r_i = x'Q_i x + sum_j u_j' R_ij u_j, and value-function bases."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .basis import PolynomialBasis
from ..errors import ConfigError


def _check_symmetric(name: str, matrix: np.ndarray, definite: bool) -> None:
    if not np.all(np.isfinite(matrix)):
        raise ConfigError(name, "has non-finite values")
    if not np.allclose(matrix, matrix.T, atol=1e-12 * max(1.0, np.abs(matrix).max())):
        raise ConfigError(name, f"must be symmetric, got {matrix.tolist()}")
    smallest = np.linalg.eigvalsh(matrix).min()
    if definite and smallest <= 0.0:
        raise ConfigError(name, f"must be positive definite, smallest eigenvalue is {smallest:.6g}")
    if not definite and smallest < -1e-12 * max(1.0, np.abs(matrix).max()):
        raise ConfigError(name, f"must be positive semidefinite, smallest eigenvalue is {smallest:.6g}")


@dataclass
class Game:
    """N-player nonzero-sum game on x' = f(x) + sum_i g_i(x) u_i (eq. Dynamics)."""

    model: object
    state_costs: list  # Q_i, (n, n)
    input_costs: list  # input_costs[i][j] = R_ij, (m_j, m_j)
    bases: list  # sigma_i, one PolynomialBasis per player
    name: str = "game"

    def __post_init__(self):
        n, dims = self.model.state_dim, tuple(self.model.input_dims)
        self.num_players = len(dims)
        if self.num_players < 1:
            raise ConfigError("game.num_players", "must be at least 1")
        self.state_dim, self.input_dims = n, dims
        if len(self.state_costs) != self.num_players or len(self.input_costs) != self.num_players:
            raise ConfigError("game", f"needs Q and R for each of the {self.num_players} players")
        for i in range(self.num_players):
            q = self.state_costs[i] = np.asarray(self.state_costs[i], dtype=float)
            if q.shape != (n, n):
                raise ConfigError(f"game.player_{i + 1}.Q", f"must be {n}x{n}, got shape {q.shape}")
            _check_symmetric(f"game.player_{i + 1}.Q", q, definite=False)
            if len(self.input_costs[i]) != self.num_players:
                raise ConfigError(f"game.player_{i + 1}.R", f"needs one block R_ij for each of the {self.num_players} players")
            for j in range(self.num_players):
                r = self.input_costs[i][j] = np.atleast_2d(np.asarray(self.input_costs[i][j], dtype=float))
                if r.shape != (dims[j], dims[j]):
                    raise ConfigError(f"game.player_{i + 1}.R", f"block R_{i + 1}{j + 1} must be {dims[j]}x{dims[j]}, got {r.shape}")
                _check_symmetric(f"game.player_{i + 1}.R (block R_{i + 1}{j + 1})", r, definite=(i == j))
        sizes = {basis.size for basis in self.bases}
        if len(self.bases) != self.num_players:
            raise ConfigError("game.basis_degrees", f"needs one basis per player ({self.num_players})")
        if len(sizes) != 1:
            # eq. ActorUpdate adds sigma_j' G_ij sigma_j'^T W_aj to W_ai: only defined for equal sizes.
            raise ConfigError(
                "game.basis_degrees", f"every player's basis must have the same size for the actor law, got {sorted(sizes)}"
            )
        self.basis_size = sizes.pop()
        # Inputs padded to m_max columns with zeros, so that all players stack into one array;
        # the padding contributes exactly nothing to G_j, G_ij or x'.
        self.max_input_dim = max(dims)
        m = self.max_input_dim
        N = self.num_players
        self._input_cost_inv = [np.linalg.inv(self.input_costs[j][j]) for j in range(N)]
        # -1/2 R_jj^-1, padded. With h_j = -1/2 g_j R_jj^-1 every coupling of the paper factors
        # through sigma_j' h_j: G_j = -2 h_j g_j', G_ij = 4 h_j R_ij h_j', u_j = (sigma_j' h_j)' W_aj.
        self.half_input_cost_inv = np.zeros((N, m, m))
        self.input_cost_padded = np.zeros((N, N, m, m))
        for j in range(N):
            self.half_input_cost_inv[j, : dims[j], : dims[j]] = -0.5 * self._input_cost_inv[j]
            for i in range(N):
                self.input_cost_padded[i, j, : dims[j], : dims[j]] = self.input_costs[i][j]
        self._scalar_model = hasattr(self.model, "at_point")
        self._same_basis = all(np.array_equal(b.exponents, self.bases[0].exponents) for b in self.bases)
        # [-1/2 R_jj^-1 | I]: g_j times it is [h_j | g_j], and sigma_j' times that is
        # [sigma_j' h_j | sigma_j' g_j], two products of every point in one call.
        self._half_gain_and_identity = np.concatenate([self.half_input_cost_inv, np.broadcast_to(np.eye(m), (N, m, m))], axis=2)

    def point_terms(self, points: np.ndarray) -> "PointTerms":
        """f, g_j, sigma_j' and their products at a batch of points (M, n), each evaluated once."""
        M = points.shape[0]
        if M == 1 and self._scalar_model:
            drift, g = self.model.at_point(points[0])  # scalar fast path: f (n,), g stacked (N, n, m)
            drift, g = drift[None], g[None]
        else:
            drift = self.model.drift(points)
            g = self._input_matrices(points)
        return self._with_inputs(points, drift, g, self.jacobians(points))

    def input_terms(self, points: np.ndarray, jacobians: np.ndarray) -> "PointTerms":
        """``point_terms`` for new g_j at points whose sigma_j' (``jacobians``) are known; f is not
        formed (drift None): the factors that change when a model's g_j are re-estimated."""
        if points.shape[0] == 1 and self._scalar_model:
            g = self.model.at_point(points[0])[1][None]
        else:
            g = self._input_matrices(points)
        return self._with_inputs(points, None, g, jacobians)

    def jacobians(self, points: np.ndarray) -> np.ndarray:
        """sigma_j' at each point: (M, N, p, n), or (M, 1, p, n) when all players share one basis."""
        if self._same_basis:
            return self.bases[0].jacobian(points)[:, None]  # broadcasts over players
        return np.stack([basis.jacobian(points) for basis in self.bases], axis=1)

    def _input_matrices(self, points: np.ndarray) -> np.ndarray:
        g = np.zeros((points.shape[0], self.num_players, self.state_dim, self.max_input_dim))
        for j, gj in enumerate(self.model.input_matrices(points)):
            g[:, j, :, : gj.shape[-1]] = gj
        return g

    def _with_inputs(self, points, drift, g, jacobians) -> "PointTerms":
        m = self.max_input_dim
        gains = g @ self._half_gain_and_identity  # [h_j | g_j], h_j = -1/2 g_j R_jj^-1
        projected = jacobians @ gains  # [sigma_j' h_j | sigma_j' g_j]
        return PointTerms(points, drift, g, jacobians, gains[..., :m], projected[..., :m], projected[..., m:])

    def cost_coupling(self, terms: "PointTerms", players) -> np.ndarray:
        """G_ij = g_j R_jj^-1 R_ij R_jj^-1 g_j' = 4 h_j R_ij h_j' for players i: (M, P, N, n, n) (eq. HJBCL*)."""
        h = terms.half_gain[:, None]  # (M, 1, N, n, m)
        return 4.0 * (h @ self.input_cost_padded[list(players)][None] @ np.swapaxes(h, -1, -2))

    def control_coupling(self, terms: "PointTerms") -> np.ndarray:
        """G_j = g_j R_jj^-1 g_j' = -2 h_j g_j': (M, N, n, n) (eq. HJBCL*)."""
        return -2.0 * terms.half_gain @ np.swapaxes(terms.g, -1, -2)

    def policy(self, terms: "PointTerms", actor_weights: np.ndarray) -> np.ndarray:
        """u_i = -1/2 R_ii^-1 g_i' sigma_i'^T W_ai = (sigma_i' h_i)' W_ai (eq. Vu), all players, first point: (N, m_max)."""
        return (actor_weights[:, None, :] @ terms.policy_gain[0])[:, 0]

    def controls(self, state: np.ndarray, actor_weights: np.ndarray) -> list[np.ndarray]:
        """The players' inputs at one state, each of its own length m_i."""
        padded = self.policy(self.point_terms(np.asarray(state, dtype=float)[None, :]), actor_weights)
        return [padded[i, :m] for i, m in enumerate(self.input_dims)]

    def state_derivative(self, terms: "PointTerms", padded_controls: np.ndarray) -> np.ndarray:
        """x' = f(x) + sum_i g_i(x) u_i (eq. Dynamics) at the first point."""
        return terms.drift[0] + self.input_effect(terms, padded_controls)

    def state_derivative_at(self, state: np.ndarray, padded_controls: np.ndarray) -> np.ndarray:
        """``state_derivative`` at one state, forming only f and g_j (a plant needs no basis
        terms): the same products, so the same bits."""
        if self._scalar_model:
            drift, g = self.model.at_point(state)
        else:
            points = state[None, :]
            drift, g = self.model.drift(points)[0], self._input_matrices(points)[0]
        return self.state_derivative_from(drift, g, padded_controls)

    def state_derivative_from(self, drift: np.ndarray, g: np.ndarray, padded_controls: np.ndarray) -> np.ndarray:
        """x' = f(x) + sum_i g_i(x) u_i from f(x) (n,) and g (N, n, m) padded (eq. Dynamics)."""
        return drift + self.input_effect_from(g, padded_controls)

    def input_effect(self, terms: "PointTerms", padded_controls: np.ndarray) -> np.ndarray:
        """sum_i g_i(x) u_i at the first point: what the identifier subtracts from x'.
        (One dot of [g_1 | ... | g_N] (n, N m) with the stacked inputs: a third of einsum's cost.)"""
        return self.input_effect_from(terms.g[0], padded_controls)

    def input_effect_from(self, g: np.ndarray, padded_controls: np.ndarray) -> np.ndarray:
        """``input_effect`` from g (N, n, m) padded at one state."""
        return g.transpose(1, 0, 2).reshape(self.state_dim, -1).dot(padded_controls.ravel())

    def pad_controls(self, controls) -> np.ndarray:
        padded = np.zeros((self.num_players, self.max_input_dim))
        for i, u in enumerate(controls):
            padded[i, : len(u)] = u
        return padded

    def values(self, points: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """V_i = W_i' sigma_i at each point for every player: (M, N)."""
        return np.stack([self.bases[i].values(points) @ weights[i] for i in range(self.num_players)], axis=1)


@dataclass
class PointTerms:
    points: np.ndarray  # (M, n)
    drift: np.ndarray  # f, (M, n)
    g: np.ndarray  # g_j padded, (M, N, n, m)
    jacobians: np.ndarray  # sigma_j', (M, N, p, n), or (M, 1, p, n) when all players share one basis
    half_gain: np.ndarray  # h_j = -1/2 g_j R_jj^-1, (M, N, n, m)
    policy_gain: np.ndarray  # sigma_j' h_j, (M, N or 1, p, m): u_j = policy_gain' W_aj
    sigma_g: np.ndarray  # sigma_j' g_j, (M, N or 1, p, m)
