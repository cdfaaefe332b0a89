"""The learning laws of section III as compiled loops over players and points.

One call evaluates, for every local player i and each of its slots k (slot 0 the trajectory
point x(t), slots 1..M_i its extrapolation points x_ik), the Bellman error and the rates of
eqs. CriticUpdate and ActorUpdate. Nothing of size (points x p x N p) is stored: at a point the
laws need only sigma_j'(x_k) (p x n), f(x_k) (or Y(x_k) for an identified player), g_j(x_k) and
x_k' Q_i x_k, and every coupling of the paper factors through n-vectors,

    v_j   = sigma_j'^T W_aj                      (n)
    u_j   = h_j' v_j,  h_j = -1/2 g_j R_jj^-1    (m)  the policy of eq. Vu at x_k
    s_j   = g_j' v_j                             (m)
    omega = sigma_i' (f + sum_j h_j s_j)         (p)  = sigma_i' f - 1/2 sum_j sigma_i' G_j sigma_j'^T W_aj
    delta = omega' W_ci + x'Q_i x + sum_j u_j' R_ij u_j    (1/4 W_aj' sigma_j' G_ij sigma_j'^T W_aj = u_j' R_ij u_j)
    c_j   = sigma_j' h_j R_ij u_j                (p)  = 1/4 sigma_j' G_ij sigma_j'^T W_aj

so a point costs a few hundred multiply-adds and everything a step reads fits in cache.
numba compiles these (cached on disk, ``scripts/setup.sh`` builds the cache); without numba
the package cannot learn, and ``require_compiler`` says so in one line.
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError

try:
    import numba as _numba
except ImportError as _missing:  # pragma: no cover - exercised only on a machine without numba
    _numba = None
    _IMPORT_ERROR = str(_missing)
else:
    _IMPORT_ERROR = ""


def require_compiler() -> None:
    """Raise the one-line error of a machine without numba (the compiled laws need it)."""
    if _numba is None:
        raise ConfigError("numba", "is not installed, and the learning laws are compiled with it: install it "
                                   "(pip install numba, or apt install python3-numba with a stock ROS 2) or run "
                                   f"scripts/setup.sh ({_IMPORT_ERROR})")


def _compiled(function):
    if _numba is None:
        return function  # never called: require_compiler refuses first
    return _numba.njit(cache=True, nogil=True)(function)


@_compiled
def basis_jacobian(x, exponents, out):
    """sigma'(x) of a polynomial basis: out[a, l] = d/dx_l x^e_a = e_al x^(e_a - 1_l)."""
    p, n = exponents.shape
    for a in range(p):
        for l in range(n):
            power = exponents[a, l]
            if power == 0:
                out[a, l] = 0.0
                continue
            value = float(power)
            for c in range(n):
                e = exponents[a, c] - (1 if c == l else 0)
                for _ in range(e):
                    value *= x[c]
            out[a, l] = value


@_compiled
def policy_at(x, g, half_inverse, exponents, basis_of, actor, jacobian, out):
    """u_j = -1/2 R_jj^-1 g_j' sigma_j'^T W_aj = h_j' sigma_j'^T W_aj (eq. Vu) of every player j
    at x: g (N, n, m) padded, half_inverse (N, m, m) = -1/2 R_jj^-1 padded, exponents (B, p, n)
    of the bases (basis_of[j] the one of player j), actor (N, p); jacobian (B, p, n) scratch."""
    N, n, m = g.shape
    p = actor.shape[1]
    for b in range(exponents.shape[0]):
        basis_jacobian(x, exponents[b], jacobian[b])
    v = np.empty(n)
    for j in range(N):
        jac = jacobian[basis_of[j]]
        for l in range(n):
            total = 0.0
            for a in range(p):
                total += jac[a, l] * actor[j, a]
            v[l] = total
        for c in range(m):
            total = 0.0
            for l in range(n):
                h = 0.0
                for e in range(m):
                    h += g[j, l, e] * half_inverse[j, e, c]
                total += h * v[l]
            out[j, c] = total


@_compiled
def _point_laws(jac, f, g, state_cost, half_inverse, input_cost, basis_of, own_basis, critic, gamma,
                all_actor, nu, weight, v, h, u, s, ru, z, omega_out, gamma_omega, critic_rate, actor_rate):
    """Slot k of local player i: omega, rho, delta (eq. deltaiHat) and its terms of eqs.
    CriticUpdate and ActorUpdate, added into critic_rate and actor_rate. Returns (rho, delta,
    omega' W_ci); gamma_omega holds Gamma_i omega / rho."""
    N, n, m = g.shape
    p = critic.shape[0]
    for j in range(N):
        jac_j = jac[basis_of[j]]
        for l in range(n):  # v_j = sigma_j'^T W_aj
            total = 0.0
            for a in range(p):
                total += jac_j[a, l] * all_actor[j, a]
            v[j, l] = total
        for l in range(n):  # h_j = -1/2 g_j R_jj^-1
            for c in range(m):
                total = 0.0
                for e in range(m):
                    total += g[j, l, e] * half_inverse[j, e, c]
                h[j, l, c] = total
        for c in range(m):  # u_j = h_j' v_j, s_j = g_j' v_j
            total_u = 0.0
            total_s = 0.0
            for l in range(n):
                total_u += h[j, l, c] * v[j, l]
                total_s += g[j, l, c] * v[j, l]
            u[j, c] = total_u
            s[j, c] = total_s
    for l in range(n):  # z = f + sum_j h_j s_j: x' under the policies
        total = f[l]
        for j in range(N):
            for c in range(m):
                total += h[j, l, c] * s[j, c]
        z[l] = total
    jac_i = jac[own_basis]
    critic_term = 0.0
    for a in range(p):  # omega_i = sigma_i' z  (eq. deltaiHat)
        total = 0.0
        for l in range(n):
            total += jac_i[a, l] * z[l]
        omega_out[a] = total
        critic_term += total * critic[a]
    cost = state_cost  # x'Q_i x + sum_j u_j' R_ij u_j
    for j in range(N):
        for c in range(m):
            total = 0.0
            for e in range(m):
                total += input_cost[j, c, e] * u[j, e]
            ru[j, c] = total  # R_ij u_j
            cost += u[j, c] * total
    delta = critic_term + cost
    quadratic = 0.0
    for b in range(p):  # Gamma_i omega (Gamma_i symmetric)
        total = 0.0
        for a in range(p):
            total += omega_out[a] * gamma[a, b]
        gamma_omega[b] = total
        quadratic += omega_out[b] * total
    rho = 1.0 + nu * quadratic  # rho_i = 1 + nu_i omega' Gamma_i omega
    normalised = weight / rho
    # eq. CriticUpdate: -eta_c1 Gamma omega delta / rho - eta_c2 / M sum_k Gamma omega^k delta^k / rho^k
    scale = normalised * delta
    for a in range(p):
        critic_rate[a] -= scale * gamma_omega[a]
    # eq. ActorUpdate's coupling: sum_k w_k (omega_k' W_ci / rho_k) 1/4 sum_j sigma_j' G_ij sigma_j'^T W_aj,
    # with 1/4 sigma_j' G_ij sigma_j'^T W_aj = sigma_j' h_j R_ij u_j
    coupling = normalised * critic_term
    for j in range(N):
        jac_j = jac[basis_of[j]]
        for l in range(n):
            total = 0.0
            for c in range(m):
                total += h[j, l, c] * ru[j, c]
            z[l] = coupling * total  # z is free again: sigma_j' (h_j R_ij u_j) needs it as scratch
        for a in range(p):
            total = 0.0
            for l in range(n):
                total += jac_j[a, l] * z[l]
            actor_rate[a] += total
    return rho, delta


@_compiled
def evaluate_laws(x, drift, g, regressor, theta, identified, exponents, basis_of, own_basis,
                  point_jacobians, point_drift, point_regressors, point_g, point_state_cost, num_points,
                  state_costs, input_costs, half_inverse, slot_weights, nu, beta, sqrt_eta_c1, eta_a1, eta_a12,
                  gamma_max_squared, critic, gamma, actor, all_actor, critic_rate, gamma_rate, actor_rate,
                  omega, rho, delta):
    """The right-hand sides of eqs. CriticUpdate and ActorUpdate of the P local players at x.

    At x: drift f(x) (n,), g (N, n, m) padded, regressor Y(x) (n, q) and theta (P, q), used for
    the players with identified[i] (f_hat = Y theta_hat_i). At the points of player i (slots
    1..num_points[i]): point_jacobians (P, K, B, p, n), point_drift (P, K, n), point_regressors
    (P, K, n, q), point_g (P, K, N, n, m), point_state_cost (P, K). Costs: state_costs Q_i (P, n, n),
    input_costs R_ij (P, N, m, m), half_inverse -1/2 R_jj^-1 (N, m, m). Gains per player; weights
    w_ik (P, K): eta_c1 on the trajectory, eta_c2 / M_i on the points.

    Writes the rates, omega (P, K, p), rho and delta (P, K). Returns whether some
    ||Gamma_i||_F exceeds Gamma_bar_i (then the caller decides the spectral norm's indicator)."""
    P, p = critic.shape
    N, n, m = g.shape
    B = exponents.shape[0]
    jac = np.empty((B, p, n))
    for b in range(B):
        basis_jacobian(x, exponents[b], jac[b])
    f = np.empty(n)
    v = np.empty((N, n))
    h = np.empty((N, n, m))
    u = np.empty((N, m))
    s = np.empty((N, m))
    ru = np.empty((N, m))
    z = np.empty(n)
    gamma_omega = np.empty(p)
    over = False
    for i in range(P):
        for a in range(p):
            critic_rate[i, a] = 0.0
            actor_rate[i, a] = 0.0
        # slot 0: x(t), with f or f_hat = Y(x) theta_hat_i
        for l in range(n):
            if identified[i]:
                total = 0.0
                for r in range(regressor.shape[1]):
                    total += regressor[l, r] * theta[i, r]
                f[l] = total
            else:
                f[l] = drift[l]
        state_cost = 0.0
        for l in range(n):
            total = 0.0
            for c in range(n):
                total += state_costs[i, l, c] * x[c]
            state_cost += x[l] * total
        rho0, delta0 = _point_laws(jac, f, g, state_cost, half_inverse, input_costs[i], basis_of, own_basis[i],
                                   critic[i], gamma[i], all_actor, nu[i], slot_weights[i, 0], v, h, u, s, ru, z,
                                   omega[i, 0], gamma_omega, critic_rate[i], actor_rate[i])
        rho[i, 0] = rho0
        delta[i, 0] = delta0
        # eq. CriticUpdate: Gamma' = beta Gamma - eta_c1 Gamma omega omega' Gamma / rho^2 (trajectory only)
        factor = sqrt_eta_c1[i] / rho0
        for a in range(p):
            gamma_omega[a] *= factor
        frobenius = 0.0
        for a in range(p):
            for b in range(p):
                gamma_rate[i, a, b] = beta[i] * gamma[i, a, b] - gamma_omega[a] * gamma_omega[b]
                frobenius += gamma[i, a, b] * gamma[i, a, b]
        if frobenius > gamma_max_squared[i]:
            over = True
        # slots 1..M_i: the extrapolation points
        for k in range(1, num_points[i] + 1):
            if identified[i]:
                for l in range(n):
                    total = 0.0
                    for r in range(point_regressors.shape[3]):
                        total += point_regressors[i, k, l, r] * theta[i, r]
                    f[l] = total
                point_f = f
            else:
                point_f = point_drift[i, k]
            rho_k, delta_k = _point_laws(point_jacobians[i, k], point_f, point_g[i, k], point_state_cost[i, k],
                                         half_inverse, input_costs[i], basis_of, own_basis[i], critic[i], gamma[i],
                                         all_actor, nu[i], slot_weights[i, k], v, h, u, s, ru, z, omega[i, k],
                                         gamma_omega, critic_rate[i], actor_rate[i])
            rho[i, k] = rho_k
            delta[i, k] = delta_k
        for k in range(num_points[i] + 1, omega.shape[1]):  # padding slots of a player with fewer points
            for a in range(p):
                omega[i, k, a] = 0.0
            rho[i, k] = 1.0
            delta[i, k] = 0.0
        # eq. ActorUpdate: -eta_a1 (W_ai - W_ci) - eta_a2 W_ai + the coupling summed above
        for a in range(p):
            actor_rate[i, a] += eta_a1[i] * critic[i, a] - eta_a12[i] * actor[i, a]
    return over


@_compiled
def evaluate_runs(x, drift, g, exponents, basis_of, own_basis, point_jacobians, point_drift, point_g, point_state_cost,
                  num_points, state_costs, input_costs, half_inverse, slot_weights, nu, beta, sqrt_eta_c1, eta_a1,
                  eta_a12, gamma_max_squared, flat, rates, omega, rho, delta, controls, over):
    """``evaluate_laws`` of R runs of one game, every player learning in each (f known): x (R, n),
    drift (R, n), g (R, N, n, m); the points' arrays with a leading axis of R, or of 1 when the
    runs share their points; gains (R, N), slot_weights (R, N, K); the learning state of run r
    is flat[r] = [W_c | Gamma | W_a] (``LearnerState.flat``), its rates go to rates[r]; the
    outputs have a leading runs axis. controls (R, N, m): every player's policy (eq. Vu) at x_r;
    over (R,): some ||Gamma_i||_F of run r exceeds Gamma_bar_i."""
    R, n = x.shape
    P, K, p = omega.shape[1], omega.shape[2], omega.shape[3]
    Pp, Ppp = P * p, P * p * p
    no_regressor = np.zeros((n, 0))
    no_theta = np.zeros((P, 0))
    not_identified = np.zeros(P, dtype=np.bool_)
    no_point_regressors = np.zeros((P, K, n, 0))
    jacobian = np.empty((exponents.shape[0], exponents.shape[1], n))
    for r in range(R):
        shared = 0 if point_jacobians.shape[0] == 1 else r
        critic, actor = flat[r, :Pp].reshape((P, p)), flat[r, Pp + Ppp :].reshape((P, p))
        gamma = flat[r, Pp : Pp + Ppp].reshape((P, p, p))
        critic_rate, actor_rate = rates[r, :Pp].reshape((P, p)), rates[r, Pp + Ppp :].reshape((P, p))
        gamma_rate = rates[r, Pp : Pp + Ppp].reshape((P, p, p))
        over[r] = evaluate_laws(
            x[r], drift[r], g[r], no_regressor, no_theta, not_identified, exponents, basis_of, own_basis,
            point_jacobians[shared], point_drift[shared], no_point_regressors, point_g[shared], point_state_cost[shared],
            num_points, state_costs, input_costs, half_inverse, slot_weights[r], nu[r], beta[r], sqrt_eta_c1[r],
            eta_a1[r], eta_a12[r], gamma_max_squared[r], critic, gamma, actor, actor, critic_rate, gamma_rate,
            actor_rate, omega[r], rho[r], delta[r])
        policy_at(x[r], g[r], half_inverse, exponents, basis_of, actor, jacobian, controls[r])


def warm_up() -> None:
    """Compile (or load from the cache) every kernel with the types the package calls them with."""
    require_compiler()
    P, N, n, m, p, K, q, B = 1, 1, 1, 1, 1, 2, 1, 1
    f8 = np.zeros
    exponents = np.full((B, p, n), 2, dtype=np.int64)
    basis_of = np.zeros(N, dtype=np.int64)
    jacobian = f8((B, p, n))
    policy_at(f8(n), f8((N, n, m)), f8((N, m, m)), exponents, basis_of, f8((N, p)), jacobian, f8((N, m)))
    evaluate_laws(f8(n), f8(n), f8((N, n, m)), f8((n, q)), f8((P, q)), np.zeros(P, dtype=np.bool_), exponents,
                  basis_of, np.zeros(P, dtype=np.int64), f8((P, K, B, p, n)), f8((P, K, n)), f8((P, K, n, q)),
                  f8((P, K, N, n, m)), f8((P, K)), np.ones(P, dtype=np.int64), f8((P, n, n)), f8((P, N, m, m)),
                  f8((N, m, m)), f8((P, K)), f8(P), f8(P), f8(P), f8(P), f8(P), f8(P), f8((P, p)), f8((P, p, p)),
                  f8((P, p)), f8((N, p)), f8((P, p)), f8((P, p, p)), f8((P, p)), f8((P, K, p)), f8((P, K)), f8((P, K)))
    R, size = 1, P * (2 * p + p * p)
    evaluate_runs(f8((R, n)), f8((R, n)), f8((R, N, n, m)), exponents, basis_of, np.zeros(P, dtype=np.int64),
                  f8((R, P, K, B, p, n)), f8((R, P, K, n)), f8((R, P, K, N, n, m)), f8((R, P, K)),
                  np.ones(P, dtype=np.int64), f8((P, n, n)), f8((P, N, m, m)), f8((N, m, m)), f8((R, P, K)), f8((R, P)),
                  f8((R, P)), f8((R, P)), f8((R, P)), f8((R, P)), f8((R, P)), f8((R, size)), f8((R, size)),
                  f8((R, P, K, p)), f8((R, P, K)), f8((R, P, K)), f8((R, N, m)), np.zeros(R, dtype=np.bool_))
