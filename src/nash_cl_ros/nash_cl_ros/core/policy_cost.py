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

from .errors import ConfigError
from .game import Game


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

    def evaluate(self, points: np.ndarray):
        """(point terms, padded controls u_j (M, N, m)) at a batch of points (M, n)."""
        terms = self.game.point_terms(points)
        policy_gain = np.broadcast_to(terms.policy_gain, terms.g.shape[:2] + terms.policy_gain.shape[2:])
        return terms, np.einsum("mjpk,jp->mjk", policy_gain, self.weights)  # eq. Vu

    def controls(self, points: np.ndarray) -> np.ndarray:
        return self.evaluate(points)[1]

    def derivative_and_costs(self, points: np.ndarray):
        """x' (M, n) and every player's running cost r_i (M, N) at each point."""
        terms, u = self.evaluate(points)
        xdot = terms.drift + np.einsum("mjnk,mjk->mn", terms.g, u)
        r = np.einsum("mn,inl,ml->mi", points, self.state_costs, points) + np.einsum(
            "mjk,ijkl,mjl->mi", u, self.game.input_cost_padded, u
        )
        return xdot, r

    def linearisation(self, step: float = 1e-6):
        """A_cl = d x'/dx and K_j = -d u_j/dx (N, m, n) at the origin, by central differences
        (exact up to rounding for linear policies on a linear model)."""
        n = self.game.state_dim
        offsets = np.concatenate([np.eye(n), -np.eye(n)]) * step
        xdot, _ = self.derivative_and_costs(offsets)
        u = self.controls(offsets)
        closed = ((xdot[:n] - xdot[n:]) / (2 * step)).T
        gains = -np.moveaxis((u[:n] - u[n:]) / (2 * step), 0, -1)  # (N, m, n)
        return closed, gains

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

    The horizon starts at 20 / decay rate (the cost then decays by ~e^-40) and is extended
    until the estimated remaining cost is below ``tail_tolerance`` relative to J_i (or
    absolute, for J_i below 1).
    """
    states = np.atleast_2d(np.asarray(states, dtype=float))
    M, n = states.shape
    N = closed_loop.game.num_players
    values, rate = closed_loop.local_values()
    segment = float(np.clip(20.0 / rate, 1.0, max_horizon))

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
