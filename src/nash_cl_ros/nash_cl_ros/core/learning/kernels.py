"""The learning laws of section III as compiled loops over players and points.

One call evaluates, for every local player i and each of its slots k (slot 0 the trajectory
point x(t), slots 1..M_i its extrapolation points x_ik), the Bellman error and the rates of
eqs. CriticUpdate and ActorUpdate. Nothing of size (points x p x N p) is stored: what no weight
changes is formed once a point (``form_point_products``; slot 0 each step): sigma_j'(x_k),
h_j = -1/2 g_j R_jj^-1, sigma_j' h_j and sigma_j' g_j (p x m), f(x_k) or Y(x_k), x_k' Q_i x_k.
Every coupling of the paper then factors through m-vectors:

    u_j   = (sigma_j' h_j)' W_aj                 (m)  the policy of eq. Vu at x_k
    s_j   = (sigma_j' g_j)' W_aj                 (m)
    omega = sigma_i' (f + sum_j h_j s_j)         (p)  = sigma_i' f - 1/2 sum_j sigma_i' G_j sigma_j'^T W_aj
    delta = omega' W_ci + x'Q_i x + sum_j u_j' R_ij u_j    (1/4 W_aj' sigma_j' G_ij sigma_j'^T W_aj = u_j' R_ij u_j)
    c_j   = sigma_j' h_j R_ij u_j                (p)  = 1/4 sigma_j' G_ij sigma_j'^T W_aj

so a point costs a few hundred multiply-adds and everything a step reads fits in cache.
numba compiles these (cached on disk, ``scripts/setup.sh`` builds the cache); without numba
the package cannot learn, and ``require_compiler`` says so in one line.

The kernels allocate nothing and run without numba's reference counting (``_nrt=False``): the
callers hand them every array, scratch included (``work``, ``work_size``), so a helper called
per point costs its arithmetic and no bookkeeping of the arrays it is passed (with the counting
on, that bookkeeping was a quarter of a step).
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


# numpy's error model: a division by zero gives inf or nan (which the run's bounds report), not
# an exception raised from a kernel that holds no reference counts.
_OPTIONS = dict(cache=True, nogil=True, _nrt=False, error_model="numpy")


def _compiled(function):
    if _numba is None:
        return function  # never called: require_compiler refuses first
    return _numba.njit(**_OPTIONS)(function)


def _compiled_inline(function):
    """Compiled into its callers: a point's laws are called a hundred times a step."""
    if _numba is None:
        return function
    return _numba.njit(inline="always", **_OPTIONS)(function)


# The columns of the gains array (P, 6) the laws read, one row a local player.
GAIN_COLUMNS = ("nu", "beta", "sqrt_eta_c1", "eta_a1", "eta_a12", "gamma_max_squared")
NU, BETA, SQRT_ETA_C1, ETA_A1, ETA_A12, GAMMA_MAX_SQUARED = range(6)


def work_size(num_players: int, state_dim: int, input_dim: int, basis_size: int) -> int:
    """The scratch (float64) ``evaluate_laws`` and ``policy_at`` need: f, z (n), u_j, s_j, R_ij u_j
    (N m each), Gamma omega (p)."""
    N, n, m, p = num_players, state_dim, input_dim, basis_size
    return 2 * n + 3 * N * m + p


@_compiled_inline
def _scratch(work, N, n, m, p):
    """The views of ``work_size``'s scratch: f, u, s, ru, z, gamma_omega."""
    f = work[:n]
    u = work[n : n + N * m].reshape((N, m))
    s = work[n + N * m : n + 2 * N * m].reshape((N, m))
    ru = work[n + 2 * N * m : n + 3 * N * m].reshape((N, m))
    at = n + 3 * N * m
    return f, u, s, ru, work[at : at + n], work[at + n : at + n + p]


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


@_compiled_inline
def _slot_products(i, k, jacobians, g, half_inverse, basis_of, half_gain, policy_gain, sigma_g):
    """What the laws read at slot k of player i that no weight changes, from g_j there (g
    (N, n, m) padded): h_j = -1/2 g_j R_jj^-1, sigma_j' h_j and sigma_j' g_j (p x m each)."""
    N, n, m = g.shape
    p = jacobians.shape[3]
    for j in range(N):
        b = basis_of[j]
        for l in range(n):
            for c in range(m):
                total = 0.0
                for e in range(m):
                    total += g[j, l, e] * half_inverse[j, e, c]
                half_gain[i, k, j, l, c] = total
        for a in range(p):
            for c in range(m):
                total_h = 0.0
                total_g = 0.0
                for l in range(n):
                    total_h += jacobians[i, k, b, a, l] * half_gain[i, k, j, l, c]
                    total_g += jacobians[i, k, b, a, l] * g[j, l, c]
                policy_gain[i, k, j, a, c] = total_h
                sigma_g[i, k, j, a, c] = total_g


@_compiled
def form_point_products(point_jacobians, point_g, half_inverse, basis_of, num_points, half_gain, policy_gain, sigma_g):
    """``_slot_products`` at every extrapolation point (slots 1..num_points[i]): once, and again
    when the g_j the players use change (identify_inputs)."""
    for i in range(point_jacobians.shape[0]):
        for k in range(1, num_points[i] + 1):
            _slot_products(i, k, point_jacobians, point_g[i, k], half_inverse, basis_of, half_gain, policy_gain, sigma_g)


@_compiled_inline
def _policy(i, k, j, policy_gain, sigma_g, actor_row, u, s):
    """Player j's policy at slot k of player i (eq. Vu): u_j = (sigma_j' h_j)' W_aj, and
    s_j = (sigma_j' g_j)' W_aj = g_j' sigma_j'^T W_aj. One code for the laws and for a player's
    control, so the two give the same bits."""
    p, m = policy_gain.shape[3], policy_gain.shape[4]
    for c in range(m):
        total_u = 0.0
        total_s = 0.0
        for a in range(p):
            total_u += policy_gain[i, k, j, a, c] * actor_row[a]
            total_s += sigma_g[i, k, j, a, c] * actor_row[a]
        u[j, c] = total_u
        s[j, c] = total_s


@_compiled
def policy_at(x, g, half_inverse, exponents, basis_of, actor, players, jacobians, half_gain, policy_gain, sigma_g,
              work, out):
    """u_j = (sigma_j' h_j)' W_aj (eq. Vu) at x of the players ``players`` (int64): g (N, n, m)
    padded, half_inverse (N, m, m) = -1/2 R_jj^-1 padded, exponents (B, p, n) of the bases
    (basis_of[j] the one of player j), actor (len(players), p) their weights; jacobians
    (1, 1, B, p, n), half_gain (1, 1, N, n, m), policy_gain and sigma_g (1, 1, N, p, m) and work
    (``work_size``) scratch; out (len(players), m)."""
    N, n, m = g.shape
    p = actor.shape[1]
    for b in range(exponents.shape[0]):
        basis_jacobian(x, exponents[b], jacobians[0, 0, b])
    _slot_products(0, 0, jacobians, g, half_inverse, basis_of, half_gain, policy_gain, sigma_g)
    _, u, s, _, _, _ = _scratch(work, N, n, m, p)
    for row in range(players.shape[0]):
        j = players[row]
        _policy(0, 0, j, policy_gain, sigma_g, actor[row], u, s)
        for c in range(m):
            out[row, c] = u[j, c]


@_compiled_inline
def _point_laws(i, k, jacobians, half_gain, policy_gain, sigma_g, f, state_cost, input_costs, own_basis, state,
                all_actor, nu, weight, u, s, ru, z, omega, gamma_omega, rates):
    """Slot k of local player i: omega, rho, delta (eq. deltaiHat) and its terms of eqs.
    CriticUpdate and ActorUpdate, added into the rates. jacobians[i, k, b] = sigma_b'(x_k),
    half_gain, policy_gain, sigma_g: ``_slot_products`` there, f = f(x_k) (or f_hat); state and
    rates are flat [W_c | Gamma | W_a] (``LearnerState.flat``). Returns (rho, delta);
    gamma_omega holds Gamma_i omega."""
    P, K, N, n, m = half_gain.shape
    p = omega.shape[2]
    critic0, gamma0, actor0 = i * p, P * p + i * p * p, P * p + P * p * p + i * p
    for j in range(N):  # u_j and s_j: the m-vectors the couplings factor through
        _policy(i, k, j, policy_gain, sigma_g, all_actor[j], u, s)
    for l in range(n):  # z = f + sum_j h_j s_j: x' under the policies
        total = f[l]
        for j in range(N):
            for c in range(m):
                total += half_gain[i, k, j, l, c] * s[j, c]
        z[l] = total
    own = own_basis[i]
    critic_term = 0.0
    for a in range(p):  # omega_i = sigma_i' z  (eq. deltaiHat)
        total = 0.0
        for l in range(n):
            total += jacobians[i, k, own, a, l] * z[l]
        omega[i, k, a] = total
        critic_term += total * state[critic0 + a]
    cost = state_cost[i, k]  # x'Q_i x + sum_j u_j' R_ij u_j
    for j in range(N):
        for c in range(m):
            total = 0.0
            for e in range(m):
                total += input_costs[i, j, c, e] * u[j, e]
            ru[j, c] = total  # R_ij u_j
            cost += u[j, c] * total
    delta = critic_term + cost
    quadratic = 0.0
    for b in range(p):  # Gamma_i omega (Gamma_i symmetric)
        total = 0.0
        for a in range(p):
            total += omega[i, k, a] * state[gamma0 + a * p + b]
        gamma_omega[b] = total
        quadratic += omega[i, k, b] * total
    rho = 1.0 + nu * quadratic  # rho_i = 1 + nu_i omega' Gamma_i omega
    normalised = weight / rho
    # eq. CriticUpdate: -eta_c1 Gamma omega delta / rho - eta_c2 / M sum_k Gamma omega^k delta^k / rho^k
    scale = normalised * delta
    for a in range(p):
        rates[critic0 + a] -= scale * gamma_omega[a]
    # eq. ActorUpdate's coupling: sum_k w_k (omega_k' W_ci / rho_k) 1/4 sum_j sigma_j' G_ij sigma_j'^T W_aj,
    # with 1/4 sigma_j' G_ij sigma_j'^T W_aj = sigma_j' h_j R_ij u_j
    coupling = normalised * critic_term
    for a in range(p):
        total = 0.0
        for j in range(N):
            for c in range(m):
                total += policy_gain[i, k, j, a, c] * ru[j, c]
        rates[actor0 + a] += coupling * total
    return rho, delta


@_compiled_inline
def _trajectory_slot(x, g, exponents, half_inverse, basis_of, state_costs, point_jacobians, half_gain, policy_gain,
                     sigma_g, point_state_cost):
    """Slot 0 of every local player: x(t)'s sigma_b', ``_slot_products`` and x'Q_i x."""
    P, _, B, _, n = point_jacobians.shape
    for i in range(P):
        for b in range(B):
            basis_jacobian(x, exponents[b], point_jacobians[i, 0, b])
        _slot_products(i, 0, point_jacobians, g, half_inverse, basis_of, half_gain, policy_gain, sigma_g)
        total = 0.0
        for l in range(n):
            for c in range(n):
                total += x[l] * state_costs[i, l, c] * x[c]
        point_state_cost[i, 0] = total


@_compiled_inline
def _slot_drift(i, k, identified, drift, regressor, point_drift, point_regressors, theta, f):
    """f at slot k of player i: f(x_k), or f_hat = Y(x_k) theta_hat_i for an identified player."""
    for l in range(f.shape[0]):
        if identified[i]:
            total = 0.0
            for c in range(theta.shape[1]):
                total += (regressor[l, c] if k == 0 else point_regressors[i, k, l, c]) * theta[i, c]
            f[l] = total
        else:
            f[l] = drift[l] if k == 0 else point_drift[i, k, l]


@_compiled_inline
def _gamma_rate(i, rho, gain, state, gamma_omega, rates):
    """eq. CriticUpdate: Gamma_i' = beta Gamma_i - eta_c1 Gamma_i omega omega' Gamma_i / rho^2 (the
    trajectory's omega; gamma_omega = Gamma_i omega, scaled here). Returns ||Gamma_i||_F^2."""
    p = gamma_omega.shape[0]
    P = rates.shape[0] // (2 * p + p * p)
    factor = gain[SQRT_ETA_C1] / rho
    for a in range(p):
        gamma_omega[a] *= factor
    frobenius = 0.0
    offset = P * p + i * p * p
    for a in range(p):
        for b in range(p):
            value = state[offset + a * p + b]
            rates[offset + a * p + b] = gain[BETA] * value - gamma_omega[a] * gamma_omega[b]
            frobenius += value * value
    return frobenius


@_compiled
def evaluate_laws(x, drift, g, regressor, theta, identified, exponents, basis_of, own_basis, point_jacobians,
                  point_drift, point_regressors, point_products, point_state_cost, num_points, state_costs, input_costs,
                  half_inverse, slot_weights, gains, state, all_actor, rates, omega, rho, delta, controls, work):
    """The right-hand sides of eqs. CriticUpdate and ActorUpdate of the P local players at x.

    At x: drift f(x) (n,), g (N, n, m) padded, regressor Y(x) (n, q) and theta (P, q), used for
    the players with identified[i] (f_hat = Y theta_hat_i). At the points of player i (slots
    1..num_points[i]; slot 0 of these arrays is written here with x's): point_jacobians
    (P, K, B, p, n), point_drift (P, K, n), point_regressors (P, K, n, q), point_products
    (``form_point_products``' half_gain (P, K, N, n, m), policy_gain and sigma_g (P, K, N, p, m)),
    point_state_cost (P, K). Costs: state_costs Q_i (P, n, n), input_costs R_ij (P, N, m, m),
    half_inverse -1/2 R_jj^-1 (N, m, m). gains (P, 6) by GAIN_COLUMNS; weights w_ik (P, K):
    eta_c1 on the trajectory, eta_c2 / M_i on the points. state, rates: flat [W_c | Gamma | W_a];
    work: scratch of ``work_size``.

    Writes the rates, omega (P, K, p), rho and delta (P, K), and controls (N, m): every player's
    u_j at x with the weights all_actor (eq. Vu; ``policy_at``'s bits). Returns whether some
    ||Gamma_i||_F exceeds Gamma_bar_i (then the caller decides the spectral norm's indicator)."""
    P, K, B, p, n = point_jacobians.shape
    N, m = g.shape[0], g.shape[2]
    f, u, s, ru, z, gamma_omega = _scratch(work, N, n, m, p)
    half_gain, policy_gain, sigma_g = point_products
    over = False
    for r in range(rates.shape[0]):
        rates[r] = 0.0
    _trajectory_slot(x, g, exponents, half_inverse, basis_of, state_costs, point_jacobians, half_gain, policy_gain,
                     sigma_g, point_state_cost)
    for i in range(P):
        gain = gains[i]
        for k in range(num_points[i] + 1):  # slot 0 the trajectory, then the points
            _slot_drift(i, k, identified, drift, regressor, point_drift, point_regressors, theta, f)
            rho[i, k], delta[i, k] = _point_laws(
                i, k, point_jacobians, half_gain, policy_gain, sigma_g, f, point_state_cost, input_costs, own_basis,
                state, all_actor, gain[NU], slot_weights[i, k], u, s, ru, z, omega, gamma_omega, rates)
            if k == 0 and i == 0:  # the policies at x(t): what the plant is driven with
                for j in range(N):
                    for c in range(m):
                        controls[j, c] = u[j, c]
            if k == 0 and _gamma_rate(i, rho[i, 0], gain, state, gamma_omega, rates) > gain[GAMMA_MAX_SQUARED]:
                over = True
        for k in range(num_points[i] + 1, K):  # padding slots of a player with fewer points
            for a in range(p):
                omega[i, k, a] = 0.0
            rho[i, k] = 1.0
            delta[i, k] = 0.0
        # eq. ActorUpdate: -eta_a1 (W_ai - W_ci) - eta_a2 W_ai + the coupling summed above
        actor0 = P * p + P * p * p + i * p
        for a in range(p):
            rates[actor0 + a] += gain[ETA_A1] * state[i * p + a] - gain[ETA_A12] * state[actor0 + a]
    return over


@_compiled
def learning_pass(count, time_step, x, drift, g, regressor, theta, identified, exponents, basis_of, own_basis,
                  point_jacobians, point_drift, point_regressors, point_products, point_state_cost, num_points, state_costs,
                  input_costs, half_inverse, slot_weights, gains, state, all_actor, local_players, rates, omega, rho,
                  delta, controls, work, law_matrix, law_vector, estimate, next_estimate, settle_from, max_rate):
    """``count`` explicit Euler steps of the local players' laws at one sample x (a player's
    learning over a buffered sample, core.runs.agents): each step ``evaluate_laws`` with the
    bundle all_actor (the local players' rows, ``local_players``, kept equal to their weights in
    ``state``), then W(t + h) = W(t) + h W' in place, and, with an identifier (law_matrix (q, q)
    and law_vector (q,); q = 0 without), its estimate's step (``identifier_kernels.law_step``'s
    arithmetic) whose first theta.shape[1] entries are the identified players' theta_hat.
    From step ``settle_from`` on, max_rate (P,) takes each player's max(|W_c'|_inf, |W_a'|_inf)
    (core.learning.settling). The arrays of the last step's evaluation stay filled.

    Returns the steps taken: fewer than ``count`` where a step's ||Gamma_i||_F exceeded
    Gamma_bar_i (that step is not taken: its caller decides the spectral norm's indicator)."""
    P, p = omega.shape[0], omega.shape[2]
    critics, actors = P * p, P * p + P * p * p
    q_drift, q = theta.shape[1], law_vector.shape[0]
    for step in range(count):
        if evaluate_laws(x, drift, g, regressor, theta, identified, exponents, basis_of, own_basis, point_jacobians,
                         point_drift, point_regressors, point_products, point_state_cost, num_points, state_costs, input_costs,
                         half_inverse, slot_weights, gains, state, all_actor, rates, omega, rho, delta, controls, work):
            return step
        if step >= settle_from:
            for i in range(P):
                largest = max_rate[i]
                for a in range(p):
                    largest = max(largest, abs(rates[i * p + a]), abs(rates[actors + i * p + a]))
                max_rate[i] = largest
        for a in range(state.shape[0]):
            state[a] += time_step * rates[a]
        for i in range(P):
            for a in range(p):
                all_actor[local_players[i], a] = state[actors + i * p + a]
        if q > 0:
            for a in range(q):  # theta_hat(t + h) = step_matrix theta_hat + step_vector
                total = law_vector[a]
                for b in range(q):
                    total += law_matrix[a, b] * estimate[b]
                next_estimate[a] = total
            for a in range(q):
                estimate[a] = next_estimate[a]
            for i in range(P):
                if identified[i]:
                    for c in range(q_drift):
                        theta[i, c] = estimate[c]
    return count


@_compiled
def evaluate_runs(x, drift, g, exponents, basis_of, own_basis, point_jacobians, point_drift, point_products, point_state_cost,
                  num_points, state_costs, input_costs, half_inverse, slot_weights, gains, flat, rates, omega, rho,
                  delta, controls, over, f_known, work):
    """``evaluate_laws`` of R runs of one game, every player learning in each (f known): x (R, n),
    drift (R, n), g (R, N, n, m); the points' arrays (point_products a tuple of three) with a
    leading axis of R, or of 1 when the
    runs share their points (slot 0 is rewritten for each run); gains (R, N, 6), slot_weights
    (R, N, K); the learning state of run r is flat[r] = [W_c | Gamma | W_a], its rates go to
    rates[r]; the outputs have a leading runs axis. controls (R, N, m): every player's policy
    (eq. Vu) at x_r; over (R,): some ||Gamma_i||_F of run r exceeds Gamma_bar_i.
    f_known: (identified (P,) all False, Y (n, 0), theta_hat (P, 0), the points' Y (P, K, n, 0));
    work: scratch (``work_size``)."""
    R = x.shape[0]
    P, p = omega.shape[1], omega.shape[3]
    actors = P * p + P * p * p
    not_identified, no_regressor, no_theta, no_point_regressors = f_known
    for r in range(R):
        shared = 0 if point_jacobians.shape[0] == 1 else r
        actor = flat[r, actors:].reshape((P, p))
        over[r] = evaluate_laws(
            x[r], drift[r], g[r], no_regressor, no_theta, not_identified, exponents, basis_of, own_basis,
            point_jacobians[shared], point_drift[shared], no_point_regressors,
            (point_products[0][shared], point_products[1][shared], point_products[2][shared]), point_state_cost[shared],
            num_points, state_costs, input_costs, half_inverse, slot_weights[r], gains[r], flat[r], actor, rates[r],
            omega[r], rho[r], delta[r], controls[r], work)



def f_known(players: int, slots: int, state_dim: int):
    """``evaluate_runs``' f_known: what the laws read of an identifier, for none."""
    return (np.zeros(players, dtype=np.bool_), np.zeros((state_dim, 0)), np.zeros((players, 0)),
            np.zeros((players, slots, state_dim, 0)))


def warm_up() -> None:
    """Compile (or load from the cache) every kernel with the types the package calls them with."""
    require_compiler()
    from . import identifier_kernels  # (it builds on this module)

    identifier_kernels.warm_up()
    P, N, n, m, p, K, q, B, R = 1, 1, 1, 1, 1, 2, 1, 1, 1
    f8 = np.zeros
    exponents = np.full((B, p, n), 2, dtype=np.int64)
    basis_of = np.zeros(N, dtype=np.int64)
    players = np.zeros(P, dtype=np.int64)
    num_points = np.ones(P, dtype=np.int64)
    size = P * (2 * p + p * p)
    work = f8(work_size(N, n, m, p))
    products = (f8((P, K, N, n, m)), f8((P, K, N, p, m)), f8((P, K, N, p, m)))
    policy_at(f8(n), f8((N, n, m)), f8((N, m, m)), exponents, basis_of, f8((P, p)), players, f8((1, 1, B, p, n)),
              f8((1, 1, N, n, m)), f8((1, 1, N, p, m)), f8((1, 1, N, p, m)), work, f8((P, m)))
    form_point_products(f8((P, K, B, p, n)), f8((P, K, N, n, m)), f8((N, m, m)), basis_of, num_points, *products)
    evaluate_laws(f8(n), f8(n), f8((N, n, m)), f8((n, q)), f8((P, q)), np.zeros(P, dtype=np.bool_), exponents,
                  basis_of, players, f8((P, K, B, p, n)), f8((P, K, n)), f8((P, K, n, q)), products,
                  f8((P, K)), num_points, f8((P, n, n)), f8((P, N, m, m)), f8((N, m, m)), f8((P, K)),
                  f8((P, len(GAIN_COLUMNS))), f8(size), f8((N, p)), f8(size), f8((P, K, p)), f8((P, K)), f8((P, K)),
                  f8((N, m)), work)
    for identified, q_law in ((False, 0), (True, q)):
        learning_pass(1, 1.0, f8(n), f8(n), f8((N, n, m)), f8((n, q)), f8((P, q)), np.full(P, identified), exponents,
                      basis_of, players, f8((P, K, B, p, n)), f8((P, K, n)), f8((P, K, n, q)), products,
                      f8((P, K)), num_points, f8((P, n, n)), f8((P, N, m, m)), f8((N, m, m)), f8((P, K)),
                      f8((P, len(GAIN_COLUMNS))), f8(size), f8((N, p)), players, f8(size), f8((P, K, p)), f8((P, K)),
                      f8((P, K)), f8((N, m)), work, f8((q_law, q_law)), f8(q_law), f8(q_law), f8(q_law), 0, f8(P))
    runs_products = tuple(a[None] for a in products)
    evaluate_runs(f8((R, n)), f8((R, n)), f8((R, N, n, m)), exponents, basis_of, players, f8((R, P, K, B, p, n)),
                  f8((R, P, K, n)), runs_products, f8((R, P, K)), num_points, f8((P, n, n)),
                  f8((P, N, m, m)), f8((N, m, m)), f8((R, P, K)), f8((R, P, len(GAIN_COLUMNS))), f8((R, size)),
                  f8((R, size)), f8((R, P, K, p)), f8((R, P, K)), f8((R, P, K)), f8((R, N, m)),
                  np.zeros(R, dtype=np.bool_), f_known(P, K, n), work)
