"""The identifier's per-sample arithmetic as compiled loops (``core.learning.identifier``).

A sample of a sliding-window, accumulating identifier is a ring update of the window's sums
(n x q), one pair's Y'Y and Y'y (n q^2 multiply-adds) and, with the auto gain, the law's step
matrices from the sums: Gamma = (S + mu lambda_max I)^-1 by one Cholesky factorisation and q + 1
triangular solves, lambda_max by a few steps of power iteration a sample, each sample's starting
from the last one's eigenvector: S changes by one pair a sample, so the iteration goes on
converging over the samples (its Rayleigh quotient, a lower bound of lambda_max, was within
4e-12 of it over an arm run, whose top eigenvalues repeat). The regularisation needs only its
scale: any mu lambda > 0 keeps every eigenvalue of h k Gamma S below step_fraction. No
eigendecomposition a sample: the stack's eigenvalues (its rank, lambda_min / lambda_max) are
formed when something asks for them.
"""
from __future__ import annotations

import numpy as np

from .kernels import _compiled

POWER_ITERATIONS = 8  # a sample, at most
POWER_TOLERANCE = 1e-10  # relative change of the Rayleigh quotient at which a sample's iteration stops


@_compiled
def slide(states, regressors, inputs, sums, input_sums, head, count, since, stride, state, regressor, input_term,
          next_state, time_step, pair_regressor, pair_change, pair_input):
    """One step into the ring of the last W steps (states (W, n), regressors (W, n, q), inputs
    (W, n)): the oldest leaves the running sums, the new one enters; each time the ring comes
    round the sums are formed afresh from its rows, so rounding cannot build up over a long run.
    Once the ring is full, every ``stride`` steps the window's pair: h sum Y (pair_regressor),
    x_{k+1} - x_first (pair_change) and h sum g u (pair_input).
    Returns (head, count, since, whether a pair was written)."""
    W, n, q = regressors.shape
    if count == W:  # the oldest step, in this slot, leaves
        for l in range(n):
            for c in range(q):
                sums[l, c] -= regressors[head, l, c]
            input_sums[l] -= inputs[head, l]
    else:
        count += 1
    for l in range(n):
        states[head, l] = state[l]
        inputs[head, l] = input_term[l]
        for c in range(q):
            regressors[head, l, c] = regressor[l, c]
    head = (head + 1) % W
    if head == 0:
        for l in range(n):
            total_input = 0.0
            for s in range(W):
                total_input += inputs[s, l]
            input_sums[l] = total_input
            for c in range(q):
                total = 0.0
                for s in range(W):
                    total += regressors[s, l, c]
                sums[l, c] = total
    else:
        for l in range(n):
            input_sums[l] += input_term[l]
            for c in range(q):
                sums[l, c] += regressor[l, c]
    since += 1
    if count < W or since < stride:
        return head, count, since, False
    for l in range(n):  # the window's first state is in the slot written next
        pair_change[l] = next_state[l] - states[head, l]
        pair_input[l] = time_step * input_sums[l]
        for c in range(q):
            pair_regressor[l, c] = time_step * sums[l, c]
    return head, count, 0, True


@_compiled
def pair_information(regressor, target, information, information_target):
    """Y'Y (q, q) and Y'y (q,) of one pair (Y (n, q), y (n,)), written to the two outputs."""
    n, q = regressor.shape
    for a in range(q):
        total = 0.0
        for l in range(n):
            total += regressor[l, a] * target[l]
        information_target[a] = total
        for b in range(a, q):
            total = 0.0
            for l in range(n):
                total += regressor[l, a] * regressor[l, b]
            information[a, b] = total
            information[b, a] = total


@_compiled
def accumulate_pair(regressor, change, input_term, drift_size, checking, check_information, check_target,
                    information, information_target, latest_information, latest_target):
    """A pair into accumulated sums. ``checking``: first the joint pair's sums for the check of
    given input gains, [Y | U]' [Y | U] and [Y | U]' (x_k+W - x_k). Then the pair of the stack:
    Y = regressor[:, :drift_size], y = change - input_term; latest = (Y'Y, Y'y), added to S and b."""
    n, columns = regressor.shape
    if checking:
        for a in range(columns):
            total = 0.0
            for l in range(n):
                total += regressor[l, a] * change[l]
            check_target[a] += total
            for b in range(columns):
                total = 0.0
                for l in range(n):
                    total += regressor[l, a] * regressor[l, b]
                check_information[a, b] += total
    q = drift_size
    for a in range(q):
        total = 0.0
        for l in range(n):
            total += regressor[l, a] * (change[l] - input_term[l])
        latest_target[a] = total
        information_target[a] += total
        for b in range(q):
            total = 0.0
            for l in range(n):
                total += regressor[l, a] * regressor[l, b]
            latest_information[a, b] = total
            information[a, b] += total


@_compiled
def largest_eigenvalue(matrix, vector, product):
    """lambda_max of a symmetric positive semi-definite matrix by power iteration from
    ``vector`` (overwritten with the eigenvector's estimate, the next call's start); product:
    scratch (q,)."""
    q = matrix.shape[0]
    norm = 0.0
    for a in range(q):
        norm += vector[a] * vector[a]
    if not norm > 0.0:
        for a in range(q):
            vector[a] = 1.0
        norm = float(q)
    scale = 1.0 / np.sqrt(norm)
    for a in range(q):
        vector[a] *= scale
    estimate = 0.0
    for _ in range(POWER_ITERATIONS):
        quotient = 0.0
        for a in range(q):
            total = 0.0
            for b in range(q):
                total += matrix[a, b] * vector[b]
            product[a] = total
            quotient += vector[a] * total
        norm = 0.0
        for a in range(q):
            norm += product[a] * product[a]
        if not norm > 0.0:
            return 0.0 if norm == 0.0 else np.nan  # S = 0, or non-finite
        scale = 1.0 / np.sqrt(norm)
        for a in range(q):
            vector[a] = product[a] * scale
        if abs(quotient - estimate) <= POWER_TOLERANCE * abs(quotient):
            return quotient
        estimate = quotient
    return estimate


@_compiled
def auto_step(total, total_target, regularisation, rate, time_step, vector, step_matrix, step_vector, factor, right):
    """The Euler step of theta_hat' = k Gamma (b - S theta_hat) with the auto gain Gamma =
    (S + mu lambda_max I)^-1, k = ``rate``: step_matrix = I - h k Gamma S, step_vector = h k Gamma b.
    ``vector``: lambda_max's eigenvector estimate (``largest_eigenvalue``); factor (q, q) and
    right (q, q + 1): scratch. Returns lambda_max; with S = 0 the step is the identity (no data,
    no change); a non-finite S gives a non-finite step (the run's bounds report theta_hat)."""
    q = total.shape[0]
    top = largest_eigenvalue(total, vector, step_vector)  # step_vector: scratch until written last
    if top == 0.0:
        for a in range(q):
            step_vector[a] = 0.0
            for b in range(q):
                step_matrix[a, b] = 1.0 if a == b else 0.0
        return 0.0
    shift = regularisation * top
    for a in range(q):  # Cholesky: S + mu lambda_max I = L L'
        for b in range(a + 1):
            value = total[a, b] + (shift if a == b else 0.0)
            for c in range(b):
                value -= factor[a, c] * factor[b, c]
            if a == b:
                factor[a, a] = np.sqrt(value) if value > 0.0 else np.nan
            else:
                factor[a, b] = value / factor[b, b]
    for a in range(q):  # Gamma [S | b] by the two triangular solves of L L' X = [S | b]
        for b in range(q):
            right[a, b] = total[a, b]
        right[a, q] = total_target[a]
    for column in range(q + 1):
        for a in range(q):  # L y = r
            value = right[a, column]
            for b in range(a):
                value -= factor[a, b] * right[b, column]
            right[a, column] = value / factor[a, a]
        for a in range(q - 1, -1, -1):  # L' x = y
            value = right[a, column]
            for b in range(a + 1, q):
                value -= factor[b, a] * right[b, column]
            right[a, column] = value / factor[a, a]
    scale = time_step * rate
    for a in range(q):
        step_vector[a] = scale * right[a, q]
        for b in range(q):
            step_matrix[a, b] = (1.0 if a == b else 0.0) - scale * right[a, b]
    return top


@_compiled
def law_step(step_matrix, step_vector, estimate, out):
    """theta_hat(t + h) = (I - h k Gamma S) theta_hat + h k Gamma b: out = step_matrix estimate +
    step_vector (``out`` may not be ``estimate``). The one code of this step, wherever it is taken."""
    q = estimate.shape[0]
    for a in range(q):
        total = step_vector[a]
        for b in range(q):
            total += step_matrix[a, b] * estimate[b]
        out[a] = total


def warm_up() -> None:
    """Compile (or load from the cache) the identifier's kernels."""
    W, n, q = 2, 1, 1
    slide(np.zeros((W, n)), np.zeros((W, n, q)), np.zeros((W, n)), np.zeros((n, q)), np.zeros(n), 0, 0, 0, 1,
          np.zeros(n), np.zeros((n, q)), np.zeros(n), np.zeros(n), 1.0, np.zeros((n, q)), np.zeros(n), np.zeros(n))
    pair_information(np.zeros((n, q)), np.zeros(n), np.zeros((q, q)), np.zeros(q))
    accumulate_pair(np.zeros((n, q)), np.zeros(n), np.zeros(n), q, True, np.zeros((q, q)), np.zeros(q),
                    np.zeros((q, q)), np.zeros(q), np.zeros((q, q)), np.zeros(q))
    auto_step(np.eye(q), np.zeros(q), 1e-6, 1.0, 1.0, np.ones(q), np.zeros((q, q)), np.zeros(q), np.zeros((q, q)),
              np.zeros((q, q + 1)))
    law_step(np.eye(q), np.zeros(q), np.zeros(q), np.zeros(q))
