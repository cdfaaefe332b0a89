"""Player i's best response to the others' fixed feedback policies, two independent ways.

With the others' policies fixed, player i faces one optimal control problem: dynamics
f + sum_{j!=i} g_j u_j(x) + g_i u_i, running cost x'Q_i x + sum_{j!=i} u_j' R_ij u_j +
u_i' R_ii u_i.

* ``riccati_best_response``: LQ games (linear model, linear policies of the others) exactly,
  by one algebraic Riccati equation: A_i = A - sum_{j!=i} B_j K_j,
  Q~ = Q_i + sum_{j!=i} K_j' R_ij K_j, R = R_ii; J_br(x0) = x0' P x0.
* ``numerical_best_response``: any control-affine game, by direct single shooting: player i
  plays u_i = u_i^policy(x) + v(t) with v piecewise linear on a time grid (a parametrisation
  through the stabilising closed loop, far better conditioned than an open-loop u_i(t) on an
  unstable plant), the state and cost integrated by fixed-step RK4, the cost's gradient by
  the exact discrete adjoint of that RK4 recursion (analytic stage Jacobians; central
  differences only for a user model without ``drift_jacobian``), minimised by L-BFGS-B, the
  grid doubled until the improvement changes by less than a relative tolerance. Every player
  and every initial state is one independent problem; all of them are solved in one
  vectorised batch (the objective is their sum, which is separable).

What the numerical number is: the improvement of one feasible deviation (v(t) on the
horizon, then player i's own policy again), so it is a LOWER bound on eps_i (player i can
gain at least this much), up to the reported discretisation tolerance.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from scipy import linalg, optimize

from ..games.models import LinearModel
from .policy_cost import ClosedLoop

RK4_WEIGHTS = np.array([1.0, 2.0, 2.0, 1.0]) / 6.0


def linear_gains(closed_loop: ClosedLoop) -> Optional[np.ndarray]:
    """K_j (N, m, n) with u_j = -K_j x if the model is linear and every policy is linear, else None."""
    game = closed_loop.game
    if not isinstance(game.model, LinearModel):
        return None
    n = game.state_dim
    gains = -np.moveaxis(closed_loop.controls(np.eye(n)), 0, -1)  # exact for a linear policy
    probe = np.random.default_rng(0).normal(size=(4, n))
    predicted = -np.einsum("jkn,mn->mjk", gains, probe)
    actual = closed_loop.controls(probe)
    if not np.allclose(actual, predicted, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(actual).max())):
        return None  # e.g. a basis with higher-degree monomials: the policies are not linear
    return gains


def riccati_best_response(closed_loop: ClosedLoop, player: int, states) -> Optional[np.ndarray]:
    """J_br of ``player`` (0-based) from each state (M,), or None where the CARE does not apply."""
    gains = linear_gains(closed_loop)
    if gains is None:
        return None
    game = closed_loop.game
    A, B, m = game.model.A, game.model.B, game.input_dims
    others = [j for j in range(game.num_players) if j != player]
    a_i = A - sum(B[j] @ gains[j, : m[j]] for j in others)
    q_i = game.state_costs[player] + sum(gains[j, : m[j]].T @ game.input_costs[player][j] @ gains[j, : m[j]] for j in others)
    try:
        p = linalg.solve_continuous_are(a_i, B[player], q_i, game.input_costs[player][player])
    except (linalg.LinAlgError, ValueError):
        return None  # not stabilisable / detectable: no finite LQ best response from this CARE
    states = np.atleast_2d(np.asarray(states, dtype=float))
    return np.einsum("mn,nl,ml->m", states, p, states)


@dataclass(frozen=True)
class ShootingSettings:
    initial_step: float = 0.1  # s, first grid at most; halved per refinement
    step_times_rate: float = 0.5  # and h * |fastest eigenvalue of the linearised closed loop| at most (RK4 accuracy)
    relative_tolerance: float = 1e-5  # stop when each player's mean improvement changes by less than this times J_i
    max_refinements: int = 4
    max_iterations: int = 2000  # L-BFGS-B, per grid


@dataclass
class NumericalBestResponse:
    improvement: np.ndarray  # J_h(no deviation) - J_h(best deviation) per player and state, (N, M)
    tolerance: np.ndarray  # |change of the mean improvement| at the last grid doubling, per player (N,)
    grid_steps: int  # intervals of the final grid
    step: float  # its time step
    iterations: list  # L-BFGS-B iterations per grid
    converged: bool  # the tolerance was reached within max_refinements


class _ShootingBatch:
    """P = N*M problems (player i, initial state x0), discretised on a grid of K intervals.

    Each stage of RK4 evaluates, at the stage states of all problems at once, the player's
    dynamics and running cost and their derivatives in x (the model's Jacobians, the basis
    Hessian) and in the deviation v (control-affine, quadratic in u): the reverse sweep over
    them is the exact gradient of the discrete cost.
    """

    def __init__(self, closed_loop: ClosedLoop, states: np.ndarray, terminal_values: np.ndarray):
        game = closed_loop.game
        self.closed_loop = closed_loop
        self.N, self.M, self.n, self.m = game.num_players, states.shape[0], game.state_dim, game.max_input_dim
        self.player = np.repeat(np.arange(self.N), self.M)  # problem -> player
        self.x0 = np.tile(states, (self.N, 1))  # (P, n)
        self.others = np.ones((self.x0.shape[0], self.N))
        self.others[np.arange(self.x0.shape[0]), self.player] = 0.0
        self.state_cost = closed_loop.state_costs[self.player]  # Q_i, (P, n, n)
        self.cost_rows = game.input_cost_padded[self.player]  # R_ij, (P, N, m, m)
        self.own_cost = self.cost_rows[np.arange(self.x0.shape[0]), self.player]  # R_ii, (P, m, m)
        self.terminal = terminal_values[self.player]  # P_i of the closed loop: the cost after T
        self.active = np.zeros((self.x0.shape[0], self.m), dtype=bool)  # real (not padded) inputs
        for i, dim in enumerate(game.input_dims):
            self.active[self.player == i, :dim] = True
        self._own = (np.arange(self.x0.shape[0]), self.player)
        self._linear = self._linear_quadratic_terms(linear_gains(closed_loop))

    def _linear_quadratic_terms(self, gains):
        """For an LQ game with linear policies (u_j = -K_j x) the stage's terms in matrices fixed
        once: F = A_cl x + B_i v with A_cl = A - sum_j B_j K_j, r = x'Q~_i x + u_i'R_ii u_i with
        Q~_i = Q_i + sum_{j!=i} K_j'R_ij K_j, u_i = -K_i x + v; None for any other game."""
        if gains is None:
            return None
        game = self.closed_loop.game
        P = self.x0.shape[0]
        inputs = np.zeros((self.N, self.n, self.m))  # B_j zero-padded, like the gains
        for j, b in enumerate(game.model.B):
            inputs[j, :, : b.shape[1]] = b
        closed = game.model.A - np.einsum("jnk,jkl->nl", inputs, gains)
        cross = np.einsum("jkn,pjkl,jlq->pjnq", gains, self.cost_rows, gains)  # K_j'R_ij K_j, (P, N, n, n)
        weighted = self.state_cost + np.einsum("pj,pjnq->pnq", self.others, cross)
        own_gain = gains[self.player]  # K_i, (P, m, n)
        return {
            "closed": np.ascontiguousarray(np.broadcast_to(closed, (P, self.n, self.n))),
            "closed_t": np.ascontiguousarray(np.broadcast_to(closed.T, (P, self.n, self.n))),
            "inputs": inputs[self.player],  # B_i, (P, n, m)
            "weighted": weighted,
            "own_gain": own_gain,
            "own_gain_t": np.ascontiguousarray(np.swapaxes(own_gain, 1, 2)),
        }

    def _linear_stage(self, x: np.ndarray, v: np.ndarray):
        """``stage`` of an LQ game: the same quantities from the fixed matrices."""
        lq = self._linear
        u = v - (lq["own_gain"] @ x[..., None])[..., 0]
        Ru = (self.own_cost @ u[..., None])[..., 0]
        Qx = (lq["weighted"] @ x[..., None])[..., 0]
        F = x @ lq["closed_t"][0] + (lq["inputs"] @ v[..., None])[..., 0]
        r = np.einsum("pn,pn->p", x, Qx) + np.einsum("pk,pk->p", u, Ru)
        r_x = 2.0 * Qx - 2.0 * (lq["own_gain_t"] @ Ru[..., None])[..., 0]
        return F, r, lq["closed"], r_x, lq["inputs"], Ru

    def stage(self, x: np.ndarray, v: np.ndarray):
        """F, r, dF/dx (P, n, n) with [p, n, l] = dF_n/dx_l, dr/dx (P, n), dF/dv = g_i (P, n, m) and
        dr/dv / 2 = R_ii u_i (P, m) at stage states x (P, n) with the deviation v (P, m):
        u_i = u_i^policy(x) + v, the others' u_j(x) fixed (eq. Vu), all derivatives analytic."""
        if self._linear is not None:
            return self._linear_stage(x, v)
        return self._general_stage(x, v)

    def _general_stage(self, x: np.ndarray, v: np.ndarray):
        f, g, controls, f_x, g_x, u_x = self.closed_loop.with_jacobians(x)
        # Every player's input as player i sees it: u_j(x) for j != i, u_i(x) + v for itself.
        # Then F = f + sum_j g_j u_j and r = x'Q_i x + sum_j u_j'R_ij u_j, with their x-derivatives
        # summed over all j alike (u_i's own derivative is u_i^policy's: v does not depend on x).
        inputs = controls.copy()
        inputs[self._own] += v
        weighted = (self.cost_rows @ inputs[..., None])[..., 0]  # R_ij u_j, (P, N, m)
        Qx = (self.state_cost @ x[..., None])[..., 0]
        F = f + np.einsum("pjnk,pjk->pn", g, inputs)
        F_x = f_x + np.einsum("pjnkl,pjk->pnl", g_x, inputs) + np.einsum("pjnk,pjkl->pnl", g, u_x)
        r = np.einsum("pn,pn->p", x, Qx) + np.einsum("pjk,pjk->p", inputs, weighted)
        r_x = 2.0 * Qx + 2.0 * np.einsum("pjk,pjkl->pl", weighted, u_x)
        return F, r, F_x, r_x, g[self._own], weighted[self._own]

    def cost_and_gradient(self, U: np.ndarray, h: float, gradient: bool = True):
        """Each problem's discrete cost (P,) and its exact gradient w.r.t. the deviation U (P, K+1, m),
        v(t_k) = U[:, k] (linear in between); the cost alone (gradient None) if ``gradient`` is False."""
        P, K = U.shape[0], U.shape[1] - 1
        x = self.x0.copy()
        total = np.zeros(P)
        saved = []
        for k in range(K):
            u_mid = 0.5 * (U[:, k] + U[:, k + 1])  # piecewise-linear v(t) at t_k + h/2
            stage_inputs = (U[:, k], u_mid, u_mid, U[:, k + 1])
            records = []
            F, r, F_x, r_x, g, Ru = self.stage(x, stage_inputs[0])
            records.append((F_x, r_x, g, Ru))
            slopes, costs = [F], [r]
            for s, fraction in ((1, 0.5), (2, 0.5), (3, 1.0)):
                xs = x + fraction * h * slopes[-1]
                F, r, F_x, r_x, g, Ru = self.stage(xs, stage_inputs[s])
                records.append((F_x, r_x, g, Ru))
                slopes.append(F)
                costs.append(r)
            x = x + (h / 6.0) * (slopes[0] + 2.0 * (slopes[1] + slopes[2]) + slopes[3])
            total += (h / 6.0) * (costs[0] + 2.0 * (costs[1] + costs[2]) + costs[3])
            if gradient:
                saved.append(records)
        total += np.einsum("pn,pnl,pl->p", x, self.terminal, x)
        if not gradient:
            return total, None
        # Reverse sweep: the adjoint of every assignment above, in reverse order.
        grad = np.zeros_like(U)
        lam = 2.0 * np.einsum("pnl,pl->pn", self.terminal, x)
        for k in range(K - 1, -1, -1):
            bar_x = lam.copy()
            bar_slope = [h * w * lam for w in RK4_WEIGHTS]
            bar_u = [None] * 4
            for s in (3, 2, 1, 0):
                F_x, r_x, g, Ru = saved[k][s]
                w = h * RK4_WEIGHTS[s]
                bar_stage = np.einsum("pnl,pn->pl", F_x, bar_slope[s]) + w * r_x
                bar_u[s] = np.einsum("pnk,pn->pk", g, bar_slope[s]) + 2.0 * w * Ru
                bar_x += bar_stage
                if s > 0:  # x_s = x_k + fraction * h * slope_{s-1}
                    bar_slope[s - 1] = bar_slope[s - 1] + (h if s == 3 else 0.5 * h) * bar_stage
            grad[:, k] += bar_u[0] + 0.5 * (bar_u[1] + bar_u[2])
            grad[:, k + 1] += bar_u[3] + 0.5 * (bar_u[1] + bar_u[2])
            lam = bar_x
        grad[~np.broadcast_to(self.active[:, None, :], grad.shape)] = 0.0
        return total, grad


def numerical_best_response(
    closed_loop: ClosedLoop, states, horizon: float, terminal_values: np.ndarray, reference_costs: np.ndarray,
    settings: ShootingSettings = ShootingSettings(), progress: Optional[Callable[[str], None]] = None,
) -> NumericalBestResponse:
    """Every player's best improvement from every state (M, n) by single shooting on [0, horizon].

    The deviation is u_i = u_i^policy(x) + v(t), v piecewise linear (v = 0: no deviation, the
    start), with terminal cost x(T)'P_i x(T), the unchanged closed loop's local value (after T
    the player returns to its own policy). The improvement J_h(v = 0) - J_h(v*) is measured
    with one RK4 recursion on the grid for both costs, so the discretisation error of the cost
    itself cancels; the grid is doubled until the mean improvement per player changes by less
    than ``relative_tolerance`` times ``reference_costs`` (the players' mean J_i, (N,)).
    """
    states = np.atleast_2d(np.asarray(states, dtype=float))
    batch = _ShootingBatch(closed_loop, states, terminal_values)
    N, M = batch.N, batch.M
    fastest = np.abs(np.linalg.eigvals(closed_loop.linearisation()[0])).max()
    K = max(4, int(np.ceil(horizon / min(settings.initial_step, settings.step_times_rate / max(fastest, 1e-300)))))
    h = horizon / K
    V = np.zeros((batch.x0.shape[0], K + 1, batch.m))
    previous, change, iterations, converged = None, None, [], False
    target = settings.relative_tolerance * np.maximum(np.abs(reference_costs), 1e-300)
    for level in range(settings.max_refinements + 1):
        scale = np.sqrt(h)  # variables z = sqrt(h) v: the Hessian is then O(R_ii), whatever h

        def objective(z, shape=V.shape, scale=scale, h=h):
            value, gradient = batch.cost_and_gradient(z.reshape(shape) / scale, h)
            return value.sum() / M, gradient.ravel() / (scale * M)

        undeviated = batch.cost_and_gradient(np.zeros_like(V), h, gradient=False)[0]
        result = optimize.minimize(
            objective, (V * scale).ravel(), jac=True, method="L-BFGS-B",
            options={"maxiter": settings.max_iterations, "ftol": 1e-12, "gtol": 1e-9, "maxcor": 30},
        )
        V = result.x.reshape(V.shape) / scale
        deviated = batch.cost_and_gradient(V, h, gradient=False)[0]
        improvement = (undeviated - deviated).reshape(N, M)
        iterations.append(int(result.nit))
        mean = improvement.mean(axis=1)
        change = None if previous is None else np.abs(mean - previous)
        if progress:
            detail = "" if change is None else ", change " + ", ".join(f"{c:.2e}" for c in change)
            progress(f"  shooting grid {K} steps (h = {h:.4g} s): L-BFGS-B {result.nit} iterations ({result.nfev} evaluations), "
                     f"mean improvement = [{', '.join(f'{c:.6e}' for c in mean)}]{detail}")
        if change is not None and np.all(change <= target):
            converged = True
            break
        if level == settings.max_refinements:
            break
        previous = mean
        # Double the grid; the piecewise-linear v is kept exactly (midpoints interpolated).
        refined = np.empty((V.shape[0], 2 * K + 1, V.shape[2]))
        refined[:, ::2] = V
        refined[:, 1::2] = 0.5 * (V[:, :-1] + V[:, 1:])
        V, K, h = refined, 2 * K, h / 2
    return NumericalBestResponse(improvement, change if change is not None else np.full(N, np.inf), K, h, iterations, converged)
