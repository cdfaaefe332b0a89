"""Concurrent-learning identifier of the drift f(x) = Y(x) theta (the "identifier" of the
actor-critic-identifier): a history stack of recorded regressor/target pairs instead of
persistent excitation (Chowdhary's concurrent learning; the integral form of Parikh,
Kamalapurkar and Dixon, 2019).

Pairs. With the graph's explicit Euler step x_{k+1} = x_k + h (Y(x_k) theta + sum_j g_j(x_k) u_jk),
a window of W steps gives, exactly up to round-off (integral form):

    x_{k+W} - x_k - h sum_l sum_j g_j(x_l) u_jl  =  (h sum_l Y(x_l)) theta.

For a plant that evolves in continuous time (a robot, a simulator with its own integrator) the
rectangle sum is a first-order quadrature of the integral of Y(x(t)) theta over the window, biased
by about h/2 (Y(x_{k+W}) - Y(x_k)) theta; ``quadrature: trapezoid`` uses
h sum_l (Y(x_l) + Y(x_{l+1})) / 2 instead (second order; the inputs are held over each step, so
their sum stays exact).

The derivative form uses a Savitzky-Golay estimate of x' at the centre of a window instead:
x'_c - sum_j g_j(x_c) u_jc = Y(x_c) theta.

Sliding windows (``window_stride`` s < W): a pair every s steps from the last W steps, so every
sample ends a window and the noise of single samples averages over many pairs.

Stack. ``stack: accumulate`` keeps the sums S = sum Y'Y, b = sum Y'y over every pair instead (the
least-squares estimate of all the data: measurement noise averages out, nothing is forgotten).
``select`` (the default): up to M pairs (Y_s, y_s); while full, a new pair replaces the stored one whose
replacement raises lambda_min(sum_s Y_s' Y_s) most, and only if it raises it, so the stack
keeps the most informative data once the state has settled.

Law. theta_hat' = k Gamma [ sum_s Y_s' (y_s - Y_s theta_hat) + k_inst Y_l' (y_l - Y_l theta_hat) ]
(Y_l, y_l the latest pair), integrated by explicit Euler with the learner. Explicit Euler is
stable while h k lambda_max(Gamma S) < 2, S = sum_s Y_s' Y_s + k_inst Y_l' Y_l. Gain 0 ("auto",
the default) uses the stack's own regularised least-squares gain, Gamma = (S + mu lambda_max I)^-1
with k = step_fraction / h, recomputed whenever the stack changes: stable at any step, and the
convergence rate does not depend on the stack's conditioning.

Finite excitation. A player may add a seeded sum of sinusoids to its own input for a short
initial phase (mode on), or only while the stack is ill-conditioned (mode auto: the decision
is taken once the stack holds q pairs, so a trajectory rich enough by itself is never probed;
it stops for good once lambda_min/lambda_max reaches the threshold, or at the maximum duration).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

STABILITY_LIMIT = 2.0  # explicit Euler on theta' = -k Gamma S theta is stable for h k lambda_max(Gamma S) < 2
AUTO_REGULARISATION = 1e-6  # mu of the auto gain (S + mu lambda_max I)^-1: directions of S weaker than mu lambda_max are left alone


@dataclass
class IdentifierStatus:
    """What the identifier reports (published in the diagnostics, recorded)."""

    theta: np.ndarray
    lambda_min: float  # of sum_s Y_s' Y_s (the identifier's counterpart of c_x in Assumption 1)
    lambda_max: float
    rank: int
    stack_count: int
    excitation_active: bool
    identified: bool  # full rank and lambda_min / lambda_max >= the threshold
    pairs_refused: int  # pairs an explicit gain could not take stably

    @property
    def condition_ratio(self) -> float:
        return self.lambda_min / self.lambda_max if self.lambda_max > 0 else 0.0


class Identifier:
    """One player's identifier of theta (q parameters) of f(x) = Y(x) theta."""

    def __init__(self, settings, num_params: int, time_step: float, player: int, region_points=None):
        prefix = f"player_{player + 1}.learner.identifier"
        self.settings = settings
        self.prefix = prefix
        q = self.num_params = int(num_params)
        self.time_step = float(time_step)
        theta = np.zeros(q) if not settings.theta_initial else np.asarray(settings.theta_initial, dtype=float)
        if theta.shape != (q,):
            raise ConfigError(f"{prefix}.theta_initial", f"must have {q} values (the model's parameters), got {theta.size}")
        self.theta = theta.copy()
        self.gamma = _gain_matrix(settings.gamma, q, f"{prefix}.gamma")
        self._gamma_root = np.linalg.cholesky(self.gamma)
        M = settings.stack_size
        self._stack_regressors = None  # (M, n, q), allocated at the first pair (n from the data)
        self._stack_targets = None
        self._count = 0
        self._information = np.zeros((q, q))  # S_stack = sum_s Y_s' Y_s
        self._information_target = np.zeros(q)  # sum_s Y_s' y_s
        self._latest = (np.zeros((q, q)), np.zeros(q))  # Y_l' Y_l, Y_l' y_l (instantaneous term)
        self._law_matrix = np.zeros((q, q))  # k Gamma S, the law is theta' = b - A theta
        self._law_vector = np.zeros(q)  # k Gamma b
        self._set_step()
        self._eigenvalues = np.zeros(q)
        self.pairs_refused = 0
        self._stack_size = M
        # Window accumulators: start state, sum Y and sum g u in units of h, steps so far.
        self._window_start = None
        self._sum_regressor = None
        self._sum_input = None
        self._window_steps = 0
        self._stride = settings.window_stride if 0 < settings.window_stride < settings.window else 0
        self._sliding = []  # sliding windows: (x_l, Y_l, (g u)_l) of the last W steps, oldest first
        self._since_pair = 0
        if settings.pair_form == "derivative":
            from scipy.signal import savgol_coeffs

            L = settings.derivative_window
            self._derivative_coefficients = savgol_coeffs(L, settings.derivative_order, deriv=1, delta=self.time_step, use="dot")
            self._samples = []  # (x, Y, g u) of the last L steps, oldest first
        # Excitation state.
        excitation = settings.excitation
        self._excitation_decided = excitation.mode != "auto"
        self._probing = excitation.mode == "on"
        if settings.gain > 0.0:
            self._check_explicit_gain(region_points)

    # -- the law -----------------------------------------------------------------------------

    def rate(self) -> np.ndarray:
        """theta_hat' = k Gamma (b - S theta_hat): one q x q product a step."""
        return self._law_vector - self._law_matrix @ self.theta

    def advance(self, time_step: float) -> None:
        """One explicit Euler step of theta_hat (with the learner's step): theta + h (b - A theta),
        as (I - h A) theta + h b with both factors formed when the stack changes."""
        if time_step == self.time_step:
            self.theta = self._step_matrix @ self.theta + self._step_vector
        else:
            self.theta = self.theta + time_step * self.rate()

    def step_law(self) -> tuple:
        """(I - h A, h b): the Euler step ``advance`` takes with the stack as it is now, for a
        caller that takes it later (a player learning over samples it has buffered)."""
        return self._step_matrix, self._step_vector

    # -- data ----------------------------------------------------------------------------------

    def observe(self, state, regressor, input_term, next_state, duration: float | None = None,
                next_regressor=None) -> bool:
        """One step of data: x_k, Y(x_k) (n, q), sum_j g_j(x_k) u_jk (n,), and x_{k+1}, reached
        after ``duration`` seconds (default: the time step; a robot's states come when they come);
        Y(x_{k+1}) for the trapezoid rule. Returns whether the stack changed."""
        if self.settings.pair_form == "derivative":
            return self._observe_derivative(state, regressor, input_term, next_state)
        if self.settings.quadrature == "trapezoid":
            if next_regressor is None:
                raise ConfigError(f"{self.prefix}.quadrature", "trapezoid needs Y(x_k+1) from its caller (the graph's "
                                                               "players give it; simulate's Euler plant wants rectangle)")
            regressor = 0.5 * (np.asarray(regressor, dtype=float) + np.asarray(next_regressor, dtype=float))
        # Sums of Y and g u over the window in units of h, times h once at its end.
        if duration is not None and duration != self.time_step:
            weight = duration / self.time_step
            regressor, input_term = weight * regressor, weight * input_term
        if self._stride:
            return self._observe_sliding(state, regressor, input_term, next_state)
        if self._window_steps == 0:
            self._window_start = np.array(state, dtype=float)
            self._sum_regressor = np.array(regressor, dtype=float)
            self._sum_input = np.array(input_term, dtype=float)
        else:
            self._sum_regressor += regressor
            self._sum_input += input_term
        self._window_steps += 1
        if self._window_steps < self.settings.window:
            return False
        self._window_steps = 0
        h = self.time_step
        target = np.asarray(next_state, dtype=float) - self._window_start - h * self._sum_input
        return self._offer(h * self._sum_regressor, target)

    def _observe_sliding(self, state, regressor, input_term, next_state) -> bool:
        W = self.settings.window
        self._sliding.append((np.array(state, dtype=float), np.array(regressor, dtype=float), np.array(input_term, dtype=float)))
        if len(self._sliding) > W:
            self._sliding.pop(0)
        self._since_pair += 1
        if len(self._sliding) < W or self._since_pair < self._stride:
            return False
        self._since_pair = 0
        h = self.time_step
        start = self._sliding[0][0]
        sum_regressor = np.sum([sample[1] for sample in self._sliding], axis=0)
        sum_input = np.sum([sample[2] for sample in self._sliding], axis=0)
        return self._offer(h * sum_regressor, np.asarray(next_state, dtype=float) - start - h * sum_input)

    def reset_window(self) -> None:
        """Forget a window in progress (a gap in the data: a lost or missing step)."""
        self._window_steps = 0
        self._sliding = []
        self._since_pair = 0
        if self.settings.pair_form == "derivative":
            self._samples = []

    def _observe_derivative(self, state, regressor, input_term, next_state) -> bool:
        L = self.settings.derivative_window
        self._samples.append((np.array(state, dtype=float), regressor, input_term))
        if len(self._samples) > L:
            self._samples.pop(0)
        self._window_steps += 1
        if len(self._samples) < L or self._window_steps < self.settings.window:
            return False
        self._window_steps = 0
        states = np.stack([sample[0] for sample in self._samples])
        centre = self._samples[L // 2]
        derivative = self._derivative_coefficients @ states  # Savitzky-Golay x' at the centre
        return self._offer(centre[1], derivative - centre[2])

    def _offer(self, regressor: np.ndarray, target: np.ndarray) -> bool:
        """Put a pair into the stack (append, or replace where it raises lambda_min most)."""
        information = regressor.T @ regressor
        information_target = regressor.T @ target
        if self.settings.stack == "accumulate":
            candidate = self._information + information
            if not self._stable_with(candidate, information):
                self.pairs_refused += 1
                return False
            self._information = candidate
            self._information_target = self._information_target + information_target
            self._count += 1
            self._latest = (information, information_target)
            self._refresh()
            return True
        M = self._stack_size
        if self._stack_regressors is None:
            n = regressor.shape[0]
            self._stack_regressors = np.zeros((M, n, self.num_params))
            self._stack_targets = np.zeros((M, n))
        if self._count < M:
            slot = self._count
            candidate = self._information + information
        else:
            stored = np.einsum("snq,snr->sqr", self._stack_regressors, self._stack_regressors)
            candidates = self._information[None] - stored + information[None]
            smallest = np.linalg.eigvalsh(candidates)[:, 0]
            slot = int(np.argmax(smallest))
            if smallest[slot] <= self._eigenvalues[0]:
                if self.settings.instantaneous_gain > 0.0:  # the latest pair still enters the law
                    self._latest = (information, information_target)
                    self._refresh()
                return False
            candidate = candidates[slot]
        if not self._stable_with(candidate, information):
            self.pairs_refused += 1
            return False
        self._stack_regressors[slot] = regressor
        self._stack_targets[slot] = target
        self._count = max(self._count, slot + 1)
        self._latest = (information, information_target)
        # S and b summed afresh from the stored pairs (no drift from hundreds of replacements).
        stored_regressors, stored_targets = self._stack_regressors[: self._count], self._stack_targets[: self._count]
        self._information = np.einsum("snq,snr->qr", stored_regressors, stored_regressors)
        self._information_target = np.einsum("snq,sn->q", stored_regressors, stored_targets)
        self._refresh()
        return True

    def _refresh(self) -> None:
        """The law's matrices, eigenvalues and excitation state from the stack's S and b."""
        information, information_target = self._information, self._information_target
        self._eigenvalues = np.linalg.eigvalsh(information)
        latest_information, latest_target = self._latest
        k_inst = self.settings.instantaneous_gain
        total = information + k_inst * latest_information
        total_target = information_target + k_inst * latest_target
        gain, gamma = self.settings.gain, self.gamma
        if gain <= 0.0:
            # auto: the stack's regularised least-squares gain Gamma = (S + mu lambda_max I)^-1 and
            # k = step_fraction / h, so every eigenvalue of h k Gamma S lies in [0, step_fraction):
            # stable at any step and as fast in the stack's weak directions as in its strong ones.
            top = float(np.linalg.eigvalsh(total)[-1])
            if top <= 0.0:
                self._law_matrix, self._law_vector = np.zeros_like(total), np.zeros_like(total_target)
                self._set_step()
                self._update_excitation()
                return
            gamma = np.linalg.inv(total + AUTO_REGULARISATION * top * np.eye(self.num_params))
            gain = self.settings.step_fraction / self.time_step
        self._law_matrix = gain * (gamma @ total)
        self._law_vector = gain * (gamma @ total_target)
        self._set_step()
        self._update_excitation()

    def _set_step(self) -> None:
        self._step_matrix = np.eye(self.num_params) - self.time_step * self._law_matrix
        self._step_vector = self.time_step * self._law_vector

    def _weighted_lambda_max(self, information) -> float:
        """lambda_max(Gamma S) = lambda_max(L' S L) with Gamma = L L' (real: S is PSD)."""
        root = self._gamma_root
        return float(np.linalg.eigvalsh(root.T @ information @ root)[-1])

    def _stable_with(self, information, latest_information) -> bool:
        if self.settings.gain <= 0.0:
            return True
        total = information + self.settings.instantaneous_gain * latest_information
        return self.time_step * self.settings.gain * self._weighted_lambda_max(total) < STABILITY_LIMIT

    def _check_explicit_gain(self, region_points) -> None:
        """Refuse at start a gain that the stack can make unstable for states in the region."""
        if region_points is None or len(region_points) == 0:
            return
        largest = max(np.linalg.norm(Y, 2) for Y in region_points)
        per_pair = largest * (self.settings.window * self.time_step if self.settings.pair_form == "integral" else 1.0)
        bound_information = (self._stack_size + self.settings.instantaneous_gain) * per_pair ** 2
        worst = self.time_step * self.settings.gain * float(np.linalg.eigvalsh(self.gamma)[-1]) * bound_information
        if worst >= STABILITY_LIMIT:
            limit = STABILITY_LIMIT / (self.time_step * float(np.linalg.eigvalsh(self.gamma)[-1]) * bound_information)
            raise ConfigError(
                f"{self.prefix}.gain",
                f"{self.settings.gain:g} can make the identifier's Euler step unstable: h k lambda_max(Gamma) "
                f"lambda_max(sum Y'Y) reaches {worst:.3g} >= 2 for states in the extrapolation region; "
                f"use a gain below {limit:.3g}, or 0 (auto, normalised by the stack)",
            )

    # -- excitation ------------------------------------------------------------------------------

    def _update_excitation(self) -> None:
        excitation = self.settings.excitation
        if excitation.mode != "auto" or (self._excitation_decided and not self._probing):
            return
        well_conditioned = self._full_rank() and self.status_ratio() >= excitation.threshold
        if not self._excitation_decided:
            # The first moment the stack could identify theta: q pairs, or with sliding windows
            # as many steps of data as q disjoint windows span (consecutive windows overlap).
            spanned = self._count * self._stride / self.settings.window if self._stride else self._count
            if spanned >= self.num_params:
                self._excitation_decided = True
                self._probing = not well_conditioned
        elif well_conditioned:
            self._probing = False  # for good

    def probing(self, time: float) -> bool:
        """Whether the players of this identifier add their excitation at time t."""
        if self._probing and time >= self.settings.excitation.duration:
            self._probing = False  # the maximum duration is over: for good
            self._excitation_decided = True
        return self._probing

    # -- reporting --------------------------------------------------------------------------------

    def _full_rank(self) -> bool:
        return self.rank() == self.num_params

    def rank(self) -> int:
        top = self._eigenvalues[-1]
        if top <= 0:
            return 0
        return int((self._eigenvalues > top * self.num_params * 1e-13).sum())

    def status_ratio(self) -> float:
        top = self._eigenvalues[-1]
        return float(self._eigenvalues[0] / top) if top > 0 else 0.0

    def status(self) -> IdentifierStatus:
        return IdentifierStatus(
            theta=self.theta.copy(),
            lambda_min=float(max(self._eigenvalues[0], 0.0)),
            lambda_max=float(self._eigenvalues[-1]),
            rank=self.rank(),
            stack_count=self._count,
            excitation_active=bool(self._probing),
            identified=self._full_rank() and self.status_ratio() >= self.settings.excitation.threshold,
            pairs_refused=self.pairs_refused,
        )

    def restore(self, theta) -> None:
        """Resume from a checkpoint's theta_hat (the stack starts empty again)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.num_params,):
            raise ConfigError("checkpoint", f"needs {self.num_params} identifier parameters, got {theta.size}")
        self.theta = theta.copy()


def _gain_matrix(values, q: int, name: str) -> np.ndarray:
    """Gamma_theta from its diagonal (q values), a full q x q matrix, or identity (empty)."""
    if not values:
        return np.eye(q)
    values = np.asarray(values, dtype=float)
    if values.size == q:
        matrix = np.diag(values)
    elif values.size == q * q:
        matrix = values.reshape(q, q)
    else:
        raise ConfigError(name, f"must have {q} values (the diagonal) or {q * q} (row-major), got {values.size}")
    if not np.allclose(matrix, matrix.T) or np.linalg.eigvalsh(0.5 * (matrix + matrix.T))[0] <= 0:
        raise ConfigError(name, "must be symmetric positive definite")
    return matrix


class ExcitationSignal:
    """Player ``player``'s finite excitation: amplitude / sqrt(K) * sum_k sin(w_k s_ck t + phi_ck)
    on each input component c, the scales s and phases phi drawn once from (seed, player), so
    that no two inputs carry the same signal and a run is deterministic."""

    def __init__(self, settings, player: int, size: int):
        rng = np.random.default_rng([settings.seed, player])
        K = len(settings.frequencies)
        scales = rng.uniform(0.7, 1.4, (size, K))
        self._frequencies = np.asarray(settings.frequencies, dtype=float)[None, :] * scales
        self._phases = rng.uniform(0.0, 2.0 * np.pi, (size, K))
        self._scale = settings.amplitude / np.sqrt(K)
        self._zeros = np.zeros(size)

    def value(self, time: float, active: bool) -> np.ndarray:
        if not active:
            return self._zeros
        return self._scale * np.sin(self._frequencies * time + self._phases).sum(axis=1)


def identifier_warnings(statuses) -> list[str]:
    """One line per player whose stack does not identify theta (None entries: players that know f)."""
    lines = []
    for i, status in enumerate(statuses or []):
        if status is None or status.identified:
            continue
        q = status.theta.size
        if status.rank < q:
            lines.append(f"player {i + 1}: the identifier's history stack is rank-deficient (rank {status.rank} of {q}, "
                         f"{status.stack_count} pairs): theta_hat is not identified by the data")
        else:
            lines.append(f"player {i + 1}: the identifier's history stack is ill-conditioned (lambda_min / lambda_max = "
                         f"{status.condition_ratio:.2e}): theta_hat rests on weakly informative data; excitation helps")
    return lines
