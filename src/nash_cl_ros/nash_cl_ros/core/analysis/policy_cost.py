"""The cost J_i of fixed feedback policies from initial states.

The closed loop x' = f(x) + sum_j g_j(x) u_j(x) with u_j = -1/2 R_jj^-1 g_j' sigma_j'^T W_aj
(eq. Vu) and every player's running cost r_i = x'Q_i x + sum_j u_j' R_ij u_j are integrated
together with an adaptive high-order method (scipy ``solve_ivp``, DOP853), all initial states
in one call. The horizon grows until the value left at its end, estimated from the closed
loop's linearisation at the origin, is negligible; that estimate is reported.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import integrate, linalg

from ..errors import ConfigError
from ..games.game import Game


class ClosedLoop:
    """The game under fixed feedback policies of every player, vectorised over points."""

    def __init__(self, game: Game, actor_weights):
        weights = np.asarray(actor_weights, dtype=float)
        if weights.shape != (game.num_players, game.basis_size):
            raise ConfigError("weights", f"must be {game.num_players} x {game.basis_size} actor weights, got shape {weights.shape}")
        if not np.all(np.isfinite(weights)):
            raise ConfigError("weights", "has non-finite values")
        self.game = game
        self.weights = weights
        self.state_costs = np.stack(game.state_costs)  # Q_i, (N, n, n)
        self._shared_basis = all(np.array_equal(b.exponents, game.bases[0].exponents) for b in game.bases)
        self._has_jacobians = hasattr(game.model, "drift_jacobian") and hasattr(game.model, "input_jacobians")
        # sigma''^T W_aj does not depend on x for a basis of degree 2 at most: formed once.
        self._curvature = None
        if all(max(getattr(b, "degrees", (3,))) <= 2 for b in game.bases):
            origin = np.zeros((1, game.state_dim))
            self._curvature = np.stack([np.einsum("pnl,p->nl", b.hessian(origin)[0], w) for b, w in zip(game.bases, weights)])

    def evaluate(self, points: np.ndarray):
        """f (M, n), g_j zero-padded (M, N, n, m) and the controls u_j (M, N, m) at points (M, n).

        solve_ivp calls this at every stage, so it forms only what u_j needs (``Game.point_terms``
        also forms the learner's products); ``Game.controls`` is the reference it is tested against."""
        game, M = self.game, points.shape[0]
        drift = game.model.drift(points)
        g = np.zeros((M, game.num_players, game.state_dim, game.max_input_dim))
        for j, gj in enumerate(game.model.input_matrices(points)):
            g[:, j, :, : gj.shape[-1]] = gj
        if self._shared_basis:
            grad = np.einsum("mpn,jp->mjn", game.bases[0].jacobian(points), self.weights)  # sigma'^T W_aj
        else:
            grad = np.stack([basis.jacobian(points).transpose(0, 2, 1) @ w for basis, w in zip(game.bases, self.weights)], axis=1)
        # eq. Vu: u_j = -1/2 R_jj^-1 g_j' sigma_j'^T W_aj
        u = np.einsum("jkl,mjl->mjk", game.half_input_cost_inv, np.einsum("mjnl,mjn->mjl", g, grad))
        return drift, g, u

    def with_jacobians(self, points: np.ndarray):
        """``evaluate`` and d/dx of each: f_x (M, n, n), g_x (M, N, n, m, n), u_x (M, N, m, n), d/dx_l last.

        du_j/dx = -1/2 R_jj^-1 (dg_j/dx' sigma_j'^T W_aj + g_j' sigma_j''^T W_aj) (eq. Vu
        differentiated); the model's own Jacobians where it has them, else central differences."""
        game, model, M = self.game, self.game.model, points.shape[0]
        N, n, m = game.num_players, game.state_dim, game.max_input_dim
        if hasattr(model, "with_jacobians"):  # the four in one call
            drift, inputs, f_x, input_jacobians = model.with_jacobians(points)
        else:
            drift, inputs = model.drift(points), model.input_matrices(points)
            if self._has_jacobians:
                f_x, input_jacobians = model.drift_jacobian(points), model.input_jacobians(points)
        g = np.zeros((M, N, n, m))
        for j, gj in enumerate(inputs):
            g[:, j, :, : gj.shape[-1]] = gj
        if self._has_jacobians:
            g_x = np.zeros((M, N, n, m, n))
            for j, dg in enumerate(input_jacobians):
                g_x[:, j, :, : dg.shape[2]] = dg
        else:
            f_x, g_x = self._model_jacobians_by_differences(points)
        if self._shared_basis:
            basis = game.bases[0]
            grad = np.einsum("mpn,jp->mjn", basis.jacobian(points), self.weights)  # sigma'^T W_aj
        else:
            grad = np.stack([np.einsum("mpn,p->mn", b.jacobian(points), w) for b, w in zip(game.bases, self.weights)], axis=1)
        if self._curvature is not None:
            curvature = self._curvature  # sigma''^T W_aj, (N, n, n) for every point
        elif self._shared_basis:
            curvature = np.einsum("mpnl,jp->mjnl", game.bases[0].hessian(points), self.weights)
        else:
            curvature = np.stack([np.einsum("mpnl,p->mnl", b.hessian(points), w) for b, w in zip(game.bases, self.weights)], axis=1)
        g_t = np.swapaxes(g, -1, -2)  # g_j', (M, N, m, n)
        h = game.half_input_cost_inv  # -1/2 R_jj^-1, (N, m, m)
        u = (h @ (g_t @ grad[..., None]))[..., 0]
        # d/dx_l (g_j' grad_j) = dg_j/dx_l' grad_j + g_j' d grad_j / dx_l
        d_projected = np.einsum("mjnql,mjn->mjql", g_x, grad) + g_t @ curvature
        u_x = h @ d_projected
        return drift, g, u, f_x, g_x, u_x

    def _model_jacobians_by_differences(self, points: np.ndarray, step: float = 1e-6):
        """f_x, g_x of a model without Jacobians: central differences in the n state coordinates."""
        game = self.game
        M, N, n, m = points.shape[0], game.num_players, game.state_dim, game.max_input_dim
        shifted = (points[:, None, :] + step * np.concatenate([np.eye(n), -np.eye(n)])[None]).reshape(-1, n)
        f = game.model.drift(shifted).reshape(M, 2, n, n)  # [point, sign, l, component]
        g = np.zeros((M * 2 * n, N, n, m))
        for j, gj in enumerate(game.model.input_matrices(shifted)):
            g[:, j, :, : gj.shape[-1]] = gj
        g = g.reshape(M, 2, n, N, n, m)
        f_x = np.moveaxis((f[:, 0] - f[:, 1]) / (2 * step), 1, 2)
        g_x = np.moveaxis((g[:, 0] - g[:, 1]) / (2 * step), 1, -1)
        return f_x, g_x

    def controls(self, points: np.ndarray) -> np.ndarray:
        return self.evaluate(points)[2]

    def derivative_and_costs(self, points: np.ndarray):
        """x' (M, n) and every player's running cost r_i (M, N) at each point."""
        drift, g, u = self.evaluate(points)
        xdot = drift + np.einsum("mjnk,mjk->mn", g, u)
        r = np.einsum("mn,inl,ml->mi", points, self.state_costs, points) + np.einsum(
            "mjk,ijkl,mjl->mi", u, self.game.input_cost_padded, u
        )
        return xdot, r

    def linearisation(self):
        """A_cl = d x'/dx and K_j = -d u_j/dx (N, m, n) at the origin (the equilibrium, f(0) = 0)."""
        _, g, u, f_x, g_x, u_x = self.with_jacobians(np.zeros((1, self.game.state_dim)))
        closed = f_x[0] + np.einsum("jnkl,jk->nl", g_x[0], u[0]) + np.einsum("jnk,jkl->nl", g[0], u_x[0])
        return closed, -u_x[0]

    def local_values(self):
        """P_i with x'P_i x the cost-to-go of the linearised closed loop: A_cl'P + P A_cl + Q_i +
        sum_j K_j'R_ij K_j = 0. Raises ConfigError if the origin is not asymptotically stable."""
        closed, gains = self.linearisation()
        rate = np.linalg.eigvals(closed).real.max()
        if rate >= 0:
            raise ConfigError(
                "weights", f"the closed loop of these policies is not asymptotically stable at the origin "
                f"(linearisation eigenvalue with real part {rate:.4g}), so the costs are infinite"
            )
        values = []
        for i in range(self.game.num_players):
            q = self.state_costs[i] + np.einsum("jkn,jkl,jlp->np", gains, self.game.input_cost_padded[i], gains)
            p = linalg.solve_continuous_lyapunov(closed.T, -q)
            values.append(0.5 * (p + p.T))
        return np.stack(values), -rate


@dataclass
class PolicyCosts:
    costs: np.ndarray  # J_i from each state, (M, N)
    horizon: float  # seconds integrated
    tail: np.ndarray  # estimated cost left after the horizon, x(T)'P_i x(T), (M, N)
    final_state_norm: np.ndarray  # |x(T)|, (M,)
    local_values: np.ndarray  # P_i of the linearised closed loop, (N, n, n)
    decay_rate: float  # -max Re eig(A_cl)


def policy_costs(
    closed_loop: ClosedLoop, states, rtol: float = 1e-10, atol: float = 1e-12,
    tail_tolerance: float = 1e-10, max_horizon: float = 1000.0,
) -> PolicyCosts:
    """J_i of the closed loop's policies from each initial state (M, n), integrated with DOP853.

    The horizon starts at 12 / decay rate (the running cost then decays by ~e^-24) and is extended
    until the estimated remaining cost is below ``tail_tolerance`` relative to J_i (or
    absolute, for J_i below 1).
    """
    states = np.atleast_2d(np.asarray(states, dtype=float))
    M, n = states.shape
    N = closed_loop.game.num_players
    values, rate = closed_loop.local_values()
    segment = float(np.clip(12.0 / rate, 1.0, max_horizon))

    def rhs(_t, y):
        xdot, r = closed_loop.derivative_and_costs(y[: M * n].reshape(M, n))
        return np.concatenate([xdot.ravel(), r.ravel()])

    y = np.concatenate([states.ravel(), np.zeros(M * N)])
    horizon = 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        while True:
            solution = integrate.solve_ivp(rhs, (horizon, horizon + segment), y, method="DOP853", rtol=rtol, atol=atol)
            if solution.status != 0 or not np.all(np.isfinite(solution.y[:, -1])):
                raise ConfigError("weights", f"the closed loop of these policies diverges (integration failed at t = {solution.t[-1]:.4g} s)")
            y, horizon = solution.y[:, -1], horizon + segment
            x_end = y[: M * n].reshape(M, n)
            costs = y[M * n :].reshape(M, N)
            tail = np.einsum("mn,inl,ml->mi", x_end, values, x_end)
            if np.all(tail <= tail_tolerance * np.maximum(costs, 1.0)):
                break
            if horizon >= max_horizon:
                raise ConfigError("weights", f"the closed loop has not settled after {horizon:.4g} s (remaining cost {tail.max():.3g})")
    return PolicyCosts(costs, horizon, tail, np.linalg.norm(x_end, axis=1), values, rate)
