"""Exact references the learner is checked against.

* ``solve_coupled_riccati``: the feedback-Nash solution of an N-player linear-quadratic
  game, A_cl' P_i + P_i A_cl + Q_i + sum_j P_j S_ij P_j = 0 with A_cl = A - sum_j S_j P_j
  (eq. HJBCL* for V_i = x' P_i x), by Lyapunov iterations polished with Newton steps.
* ``hj_residual``: the left side of the coupled HJ equations (eq. HJBCL*) for any
  candidate weights, at any points.
* ``ideal_weights``: W_i* of a configured game where they are known.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import linalg, optimize

from ..errors import ConfigError
from ..games.game import Game


@dataclass
class RiccatiSolution:
    P: list  # P_i, (n, n) each
    closed_loop: np.ndarray  # A - sum_j S_j P_j
    residual: float  # max |Riccati residual| over players and entries
    iterations: int


def _couplings(B, R):
    N = len(B)
    r_inv = [np.linalg.inv(np.atleast_2d(R[j][j])) for j in range(N)]
    S = [B[j] @ r_inv[j] @ B[j].T for j in range(N)]
    S_cost = [[B[j] @ r_inv[j] @ np.atleast_2d(R[i][j]) @ r_inv[j] @ B[j].T for j in range(N)] for i in range(N)]
    return S, S_cost


def riccati_residuals(A, B, Q, R, P) -> list[np.ndarray]:
    S, S_cost = _couplings(B, R)
    closed = A - sum(s @ p for s, p in zip(S, P))
    return [
        closed.T @ P[i] + P[i] @ closed + Q[i] + sum(P[j] @ S_cost[i][j] @ P[j] for j in range(len(B)))
        for i in range(len(B))
    ]


def _hurwitz(M) -> bool:
    return bool(np.linalg.eigvals(M).real.max() < 0)


def _stabilising_start(A, B, Q, R, S, S_cost):
    """P_i at a stabilising point, for an A that is not Hurwitz: each player's own CARE
    solution (A, B_i, Q_i, R_ii), if together they stabilise A; else the value of every
    player under the team's CARE policy (all inputs, sum of the Q_i, R_jj blocks), which
    stabilises any stabilisable (A, [B_1 .. B_N])."""
    N = len(B)
    own = [linalg.solve_continuous_are(A, B[i], Q[i], np.atleast_2d(R[i][i])) for i in range(N)]
    if _hurwitz(A - sum(s @ p for s, p in zip(S, own))):
        return own
    B_all = np.hstack(B)
    R_all = linalg.block_diag(*[np.atleast_2d(R[j][j]) for j in range(N)])
    team = linalg.solve_continuous_are(A, B_all, sum(Q) + 1e-9 * np.eye(A.shape[0]), R_all)
    K_all = np.linalg.solve(R_all, B_all.T @ team)
    K, offset = [], 0
    for b in B:
        K.append(K_all[offset:offset + b.shape[1]])
        offset += b.shape[1]
    closed = A - B_all @ K_all
    # The value of player i under those policies: a Lyapunov equation of the closed loop.
    return [linalg.solve_continuous_lyapunov(closed.T, -(Q[i] + sum(K[j].T @ np.atleast_2d(R[i][j]) @ K[j] for j in range(N))))
            for i in range(N)]


def solve_coupled_riccati(A, B, Q, R, tol=1e-13, max_iterations=1000) -> RiccatiSolution:
    """Feedback-Nash P_i of an N-player LQ game with a stabilising closed loop.

    A Hurwitz: the Lyapunov iteration starts at P = 0. Otherwise it starts from a
    stabilising point (see _stabilising_start), and stops early if an iterate's closed loop
    loses stability; Newton polishes either way. Raises ConfigError("game.A", ...) if no
    solution with a Hurwitz closed loop is found."""
    A = np.asarray(A, float)
    B = [np.atleast_2d(np.asarray(b, float)).reshape(A.shape[0], -1) for b in B]
    n, N = A.shape[0], len(B)
    S, S_cost = _couplings(B, R)
    if _hurwitz(A):
        P = [np.zeros((n, n)) for _ in range(N)]
    else:
        try:
            P = _stabilising_start(A, B, Q, R, S, S_cost)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ConfigError("game.A", f"is not Hurwitz and no stabilising policy was found ({exc})") from None
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        closed = A - sum(s @ p for s, p in zip(S, P))
        if not _hurwitz(closed):
            break  # the iteration has left the stabilising set: Newton from the last good P
        new = []
        for i in range(N):
            rhs = Q[i] + sum(P[j] @ S_cost[i][j] @ P[j] for j in range(N))
            new.append(linalg.solve_continuous_lyapunov(closed.T, -rhs))
        change = max(np.abs(a - b).max() for a, b in zip(new, P))
        if not _hurwitz(A - sum(s @ p for s, p in zip(S, new))):
            break
        P = [0.5 * (p + p.T) for p in new]
        if change < tol:
            break
    # Newton polish on the symmetric unknowns.
    upper = np.triu_indices(n)

    def unpack(z):
        out = []
        for block in z.reshape(N, -1):
            m = np.zeros((n, n))
            m[upper] = block
            out.append(m + np.triu(m, 1).T)
        return out

    def residual(z):
        return np.concatenate([r[upper] for r in riccati_residuals(A, B, Q, R, unpack(z))])

    polished = optimize.root(residual, np.concatenate([p[upper] for p in P]), method="hybr", tol=1e-15)
    if polished.success:
        P = unpack(polished.x)
    residual_max = max(np.abs(r).max() for r in riccati_residuals(A, B, Q, R, P))
    closed = A - sum(s @ p for s, p in zip(S, P))
    scale = max(1.0, max(np.abs(q).max() for q in Q))
    if not _hurwitz(closed) or residual_max > 1e-6 * scale:
        raise ConfigError("game.A", f"no feedback-Nash solution with a stabilising closed loop was found "
                          f"(residual {residual_max:.3g}, closed-loop eigenvalues up to {np.linalg.eigvals(closed).real.max():.3g})")
    return RiccatiSolution(P, closed, residual_max, iterations)


def quadratic_weights(P: np.ndarray, exponents: np.ndarray) -> np.ndarray:
    """Weights of x' P x in a basis of degree-2 monomials: P_aa for x_a^2, 2 P_ab for x_a x_b."""
    weights = []
    for exponent in exponents:
        if exponent.sum() != 2:
            weights.append(0.0)
            continue
        indices = np.flatnonzero(exponent)
        a, b = (indices[0], indices[0]) if len(indices) == 1 else indices
        weights.append(P[a, a] if a == b else 2.0 * P[a, b])
    return np.array(weights)


def hj_residual(game: Game, weights: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Left side of eq. HJBCL* for V_i = W_i' sigma_i at each point: (M, N); zero for the exact solution."""
    points = np.atleast_2d(np.asarray(points, float))
    terms = game.point_terms(points)
    jacobians = np.broadcast_to(terms.jacobians, (len(points), game.num_players) + terms.jacobians.shape[2:])
    grad = np.einsum("mjan,ja->mjn", jacobians, weights)  # (nabla V_j)', (M, N, n)
    control_coupling = game.control_coupling(terms)  # G_j, (M, N, n, n)
    residual = np.empty((len(points), game.num_players))
    total_push = np.einsum("mjnl,mjl->mn", control_coupling, grad)  # sum_j G_j nabla V_j'
    for i in range(game.num_players):
        cost_coupling = game.cost_coupling(terms, [i])[:, 0]  # G_ij, (M, N, n, n)
        residual[:, i] = (
            np.einsum("mn,nl,ml->m", points, game.state_costs[i], points)
            + 0.25 * np.einsum("mjn,mjnl,mjl->m", grad, cost_coupling, grad)
            + np.einsum("mn,mn->m", grad[:, i], terms.drift)
            - 0.5 * np.einsum("mn,mn->m", grad[:, i], total_push)
        )
    return residual


def ideal_weights(spec, game: Game):
    """W_i* per player: given in the config, or from the Riccati solution for a linear model
    with a quadratic basis; None where unknown."""
    known = list(spec.ideal_weights)
    if spec.model == "linear" and all(w is None for w in known) and tuple(spec.basis_degrees) == (2,):
        try:
            solution = solve_coupled_riccati(game.model.A, game.model.B, game.state_costs, game.input_costs)
        except ConfigError as exc:
            # A valid game whose reference is out of reach: it runs, reported without W*.
            warnings.warn(f"no ideal weights for {spec.name}: {exc}", RuntimeWarning, stacklevel=2)
            return [None] * len(known)
        return [quadratic_weights(P, basis.exponents) for P, basis in zip(solution.P, game.bases)]
    return [None if w is None else np.asarray(w, float) for w in known]
