"""The update laws written the straightforward way: a Python loop per player and per point.

An independent second implementation of eqs. deltaiHat, CriticUpdate and ActorUpdate,
term by term as printed in the paper, with G_j and G_ij formed explicitly. The tests
check ``Learner`` against it and ``bench core`` measures what vectorisation buys.
"""
from __future__ import annotations

import numpy as np


def _point(game, x, theta=None):
    x = np.asarray(x, float)[None, :]
    # f, or the identifier's estimate f_hat = Y(x) theta_hat where theta is given
    f = game.model.drift(x)[0] if theta is None else game.model.drift_regressor(x)[0] @ theta
    g = [gi[0] for gi in game.model.input_matrices(x)]
    jac = [basis.jacobian(x)[0] for basis in game.bases]  # sigma_j', (p, n)
    return f, g, jac


def _input_cost_inverses(game):
    return [np.linalg.inv(game.input_costs[j][j]) for j in range(game.num_players)]


def _couplings(game, g, i, r_inv):
    N = game.num_players
    G = [g[j] @ r_inv[j] @ g[j].T for j in range(N)]
    G_cost = [g[j] @ r_inv[j] @ game.input_costs[i][j] @ r_inv[j] @ g[j].T for j in range(N)]
    return G, G_cost


def _point_factors(game, i, x, theta=None, r_inv=None):
    """What of omega_i and delta_i depends on the point alone: sigma_i' f, 1/2 sigma_i' G_j sigma_j'^T,
    x'Q_i x and sigma_j' G_ij sigma_j'^T (each product in the order the laws below write it)."""
    f, g, jac = _point(game, x, theta)
    G, G_cost = _couplings(game, g, i, _input_cost_inverses(game) if r_inv is None else r_inv)
    N = game.num_players
    return (jac[i] @ f, [0.5 * jac[i] @ G[j] @ jac[j].T for j in range(N)], x @ game.state_costs[i] @ x,
            [jac[j] @ G_cost[j] @ jac[j].T for j in range(N)])


def _omega_delta_of(factors, critic_i, actor):
    drift, halves, state_cost, couplings = factors
    omega = drift
    for j, half in enumerate(halves):
        omega = omega - half @ actor[j]
    delta = omega @ critic_i + state_cost
    actor_terms = []
    for j, coupling in enumerate(couplings):
        delta += 0.25 * actor[j] @ coupling @ actor[j]
        actor_terms.append(coupling @ actor[j])
    return omega, delta, actor_terms


def _omega_delta(game, i, x, critic_i, actor, theta=None, r_inv=None):
    return _omega_delta_of(_point_factors(game, i, np.asarray(x, float), theta, r_inv), critic_i, actor)


def rates(game, gains, points, x, critic, gamma, actor, theta=None, point_cache=None):
    """(dW_c, dGamma, dW_a) of every player, looping over players j and points k; ``theta[i]``
    (where given and not None) is player i's drift estimate, f_hat = Y(x) theta[i].
    ``point_cache``: a dict the caller keeps over calls with the same game and points, in which
    the extrapolation points' factors (``_point_factors``, which no weight changes) are kept."""
    N = game.num_players
    d_critic, d_gamma, d_actor = np.zeros_like(critic), np.zeros_like(gamma), np.zeros_like(actor)
    x = np.asarray(x, float)
    r_inv = _input_cost_inverses(game)  # R_jj^-1, the same at every point
    for i in range(N):
        gi = gains[i]
        theta_i = None if theta is None else theta[i]
        omega, delta, actor_terms = _omega_delta(game, i, x, critic[i], actor, theta_i, r_inv)
        rho = 1.0 + gi.nu * omega @ gamma[i] @ omega
        d_critic[i] = -gi.eta_c1 * gamma[i] @ omega / rho * delta
        saturated = np.linalg.norm(gamma[i], 2) > gi.gamma_max
        if not saturated:
            d_gamma[i] = gi.beta * gamma[i] - gi.eta_c1 * gamma[i] @ np.outer(omega, omega) @ gamma[i] / rho ** 2
        d_actor[i] = -gi.eta_a1 * (actor[i] - critic[i]) - gi.eta_a2 * actor[i]
        for term in actor_terms:
            d_actor[i] += 0.25 * gi.eta_c1 * term * (omega @ critic[i]) / rho
        M = len(points[i])
        for point in points[i]:
            if point_cache is None:
                factors = _point_factors(game, i, np.asarray(point, float), theta_i, r_inv)
            else:
                key = (i, np.asarray(point, float).tobytes(), None if theta_i is None else np.asarray(theta_i, float).tobytes())
                factors = point_cache.get(key)
                if factors is None:
                    factors = point_cache[key] = _point_factors(game, i, np.asarray(point, float), theta_i, r_inv)
            omega_k, delta_k, actor_terms_k = _omega_delta_of(factors, critic[i], actor)
            rho_k = 1.0 + gi.nu * omega_k @ gamma[i] @ omega_k
            d_critic[i] -= gi.eta_c2 / M * gamma[i] @ omega_k / rho_k * delta_k
            for term in actor_terms_k:
                d_actor[i] += 0.25 * gi.eta_c2 / M * term * (omega_k @ critic[i]) / rho_k
    return d_critic, d_gamma, d_actor
