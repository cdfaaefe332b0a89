"""The floor ``bench core`` holds a learning step against: the same step with nothing around
its arithmetic.

A step of the floor is what no Python driver of the laws can do without: f and g_j at x from
the model (and Y(x) where f is identified), then one compiled call that evaluates every
player's laws (``core.learning.kernels.evaluate_laws``) and takes the Euler step of the weights,
the gains and the plant. No bounds, no settling meter, no samples, no identifier bookkeeping.
The identifier's floor is its kernels alone over recorded samples, in one compiled loop.
"""
from __future__ import annotations

import time

import numba
import numpy as np

from ..core.learning import identifier_kernels, kernels
from ..core.learning.learner import drift_regressor_at
from ..core.runs.assemble import initial_learner_state
from ..core.runs.simulator import Simulator


@numba.njit(nogil=True)
def _euler_step(x, drift, g, regressor, theta, identified, exponents, basis_of, own_basis, point_jacobians,
                point_drift, point_regressors, point_products, point_state_cost, num_points, state_costs, input_costs,
                half_inverse, slot_weights, gains, flat, actor, rates, omega, rho, delta, controls, work, time_step):
    kernels.evaluate_laws(x, drift, g, regressor, theta, identified, exponents, basis_of, own_basis, point_jacobians,
                          point_drift, point_regressors, point_products, point_state_cost, num_points, state_costs,
                          input_costs, half_inverse, slot_weights, gains, flat, actor, rates, omega, rho, delta,
                          controls, work)
    N, n, m = g.shape
    for l in range(n):  # x' = f + sum_j g_j u_j (eq. Dynamics)
        total = drift[l]
        for j in range(N):
            for c in range(m):
                total += g[j, l, c] * controls[j, c]
        x[l] += time_step * total
    for a in range(flat.shape[0]):
        flat[a] += time_step * rates[a]


def laws_floor(config, steps: int) -> float:
    """Seconds a step of the floor loop of ``config``'s game (every player learning, f or
    f_hat = Y(x) theta_hat with theta_hat held at its initial value)."""
    simulator = Simulator(config)
    learner, model = simulator.learner, simulator.game.model
    state = initial_learner_state(config)
    flat = state.flat.copy()
    P, p = state.actor.shape
    actor = flat[P * p + P * p * p:].reshape(P, p)  # a view: the laws read the weights the step writes
    K = learner.slot_weights.shape[1]
    rates, omega, rho, delta = np.empty_like(flat), np.empty((P, K, p)), np.empty((P, K)), np.empty((P, K))
    controls = np.empty((simulator.game.num_players, simulator.game.max_input_dim))
    theta = learner._theta.copy()
    identified = len(learner.identified) > 0
    x = np.array(config.run.initial_state, dtype=float)
    h = config.run.time_step
    fixed = (learner._identified_mask, learner._exponents, learner._basis_of, learner._own_basis,
             learner._point_jacobians, learner._point_drift, learner._point_regressors, learner._point_products,
             learner._point_state_cost, learner.num_points, learner._state_costs, learner._input_costs,
             learner._half_inverse, learner.slot_weights, learner.gains, flat, actor, rates, omega, rho, delta,
             controls, learner._work, h)
    no_regressor = learner._no_regressor
    started = time.perf_counter()
    for _ in range(steps):
        drift, g = model.at_point(x)
        regressor = drift_regressor_at(model, x) if identified else no_regressor
        _euler_step(x, drift, g, regressor, theta, *fixed)
    return (time.perf_counter() - started) / steps


@numba.njit(nogil=True)
def _identifier_samples(states, regressors, inputs, next_states, ring_states, ring_regressors, ring_inputs, sums,
                        input_sums, pair_regressor, pair_change, pair_input, information, information_target,
                        pair_info, pair_target, target, vector, step_matrix, step_vector, factor, right, estimate,
                        scratch, time_step, rate, regularisation):
    head = count = since = 0
    for k in range(states.shape[0]):
        head, count, since, made = identifier_kernels.slide(
            ring_states, ring_regressors, ring_inputs, sums, input_sums, head, count, since, 1, states[k], regressors[k],
            inputs[k], next_states[k], time_step, pair_regressor, pair_change, pair_input)
        if made:
            for l in range(target.shape[0]):
                target[l] = pair_change[l] - pair_input[l]
            identifier_kernels.pair_information(pair_regressor, target, pair_info, pair_target)
            information += pair_info
            information_target += pair_target
            identifier_kernels.auto_step(information, information_target, regularisation, rate, time_step, vector,
                                         step_matrix, step_vector, factor, right)
        identifier_kernels.law_step(step_matrix, step_vector, estimate, scratch)  # theta_hat's Euler step
        estimate[:] = scratch


def identifier_floor(samples, window: int, time_step: float, step_fraction: float, regularisation: float) -> float:
    """Seconds a sample of the identifier's kernels alone (sliding windows of ``window`` steps
    a pair every sample, accumulated sums, the auto gain) over ``samples``: (x_k, Y (n, q), sum
    g u, x_k+1) rows."""
    states, regressors, inputs, next_states = (np.ascontiguousarray(np.stack(column)) for column in zip(*samples))
    S, n, q = regressors.shape
    arrays = (np.zeros((window, n)), np.zeros((window, n, q)), np.zeros((window, n)), np.zeros((n, q)), np.zeros(n),
              np.zeros((n, q)), np.zeros(n), np.zeros(n), np.zeros((q, q)), np.zeros(q), np.zeros((q, q)),
              np.zeros(q), np.zeros(n), np.ones(q), np.eye(q), np.zeros(q), np.zeros((q, q)), np.zeros((q, q + 1)),
              np.zeros(q), np.zeros(q))
    _identifier_samples(states[:2], regressors[:2], inputs[:2], next_states[:2], *arrays, time_step,
                        step_fraction / time_step, regularisation)  # compiled before the clock starts
    arrays = tuple(np.zeros_like(a) for a in arrays)
    arrays[13][:] = 1.0
    started = time.perf_counter()
    _identifier_samples(states, regressors, inputs, next_states, *arrays, time_step, step_fraction / time_step,
                        regularisation)
    return (time.perf_counter() - started) / S
