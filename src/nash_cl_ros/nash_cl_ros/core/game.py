"""The game: plant model, costs r_i = x'Q_i x + sum_j u_j' R_ij u_j, and value-function bases."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .basis import PolynomialBasis
from .errors import ConfigError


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
        self._input_cost_inv = [np.linalg.inv(self.input_costs[j][j]) for j in range(self.num_players)]

    # -- couplings G_j = g_j R_jj^-1 g_j' and G_ij = g_j R_jj^-1 R_ij R_jj^-1 g_j' (eq. HJBCL*) --
    def _gains(self, points: np.ndarray):
        g = self.model.input_matrices(points)
        return g, [g[j] @ self._input_cost_inv[j] for j in range(self.num_players)]

    def control_coupling(self, points: np.ndarray) -> np.ndarray:
        """G_j at each point: (M, N, n, n)."""
        g, gr = self._gains(points)
        return np.stack([gr[j] @ np.swapaxes(g[j], 1, 2) for j in range(self.num_players)], axis=1)

    def cost_coupling(self, points: np.ndarray, player: int) -> np.ndarray:
        """G_ij for player i at each point: (M, N, n, n)."""
        _, gr = self._gains(points)
        return np.stack(
            [gr[j] @ self.input_costs[player][j] @ np.swapaxes(gr[j], 1, 2) for j in range(self.num_players)], axis=1
        )

    def controls(self, state: np.ndarray, actor_weights: np.ndarray, players=None) -> list[np.ndarray]:
        """u_i = -1/2 R_ii^-1 g_i' sigma_i'' W_ai (eq. Vu) at one state; actor_weights is (N, p)."""
        point = np.asarray(state, dtype=float)[None, :]
        g = self.model.input_matrices(point)
        players = range(self.num_players) if players is None else players
        out = []
        for i in players:
            grad = self.bases[i].jacobian(point)[0].T @ actor_weights[i]  # sigma_i'^T W_ai, (n,)
            out.append(-0.5 * self._input_cost_inv[i] @ (g[i][0].T @ grad))
        return out

    def state_derivative(self, state: np.ndarray, controls: list[np.ndarray]) -> np.ndarray:
        """x' = f(x) + sum_i g_i(x) u_i (eq. Dynamics)."""
        point = np.asarray(state, dtype=float)[None, :]
        g = self.model.input_matrices(point)
        xdot = self.model.drift(point)[0].copy()
        for gi, ui in zip(g, controls):
            xdot += gi[0] @ ui
        return xdot

    def values(self, points: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """V_i = W_i' sigma_i at each point for every player: (M, N)."""
        return np.stack([self.bases[i].values(points) @ weights[i] for i in range(self.num_players)], axis=1)
