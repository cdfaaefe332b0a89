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

Input gains. With ``identify_inputs`` the unknowns are [theta; theta_g], g_j(x) = G_j(x) theta_g,j
(core.games.input_gains): the caller passes U(x, u) = [G_jr(x) u_j] beside Y(x), the pair's
regressor is h sum_l [Y(x_l) | U(x_l, u_l)] and its target x_{k+W} - x_k, and nothing else
changes (the stack, the law, the excitation's decision over the larger vector). Without it, a
caller that passes U still has the given g_j checked: the sums of the joint pairs are kept
beside the stack, and their least-squares fit of [theta; theta_g] (both free: with theta held
at the estimate that absorbed a wrong g, the fit would lean to the given gains) is compared
with the given theta_g once the joint data are well conditioned.

Finite excitation. A player may add a seeded sum of sinusoids to its own input for a short
initial phase (mode on), or only while the stack is ill-conditioned (mode auto: the decision
is taken once the stack holds q pairs, so a trajectory rich enough by itself is never probed;
it stops for good once lambda_min/lambda_max reaches the threshold, or at the maximum duration).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from . import identifier_kernels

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
    # Input gains (core.games.input_gains), None where not identified nor checked: the estimate
    # theta_g_hat (identify_inputs) or the data's fit of the given gains (None until the joint
    # data are well conditioned); the given theta_g; per player, |fit - given| / |fit|.
    input_gains: np.ndarray | None = None
    input_gains_given: np.ndarray | None = None
    input_gain_mismatch: tuple | None = None
    input_gains_identified: bool = False  # True: input_gains is the estimate, else the check's fit
    input_gain_tolerance: float = 0.1
    input_gain_hint: str = ""  # a likely cause of a mismatch (a sign, swapped players)

    @property
    def condition_ratio(self) -> float:
        return self.lambda_min / self.lambda_max if self.lambda_max > 0 else 0.0


def samples_of(steps: int, sample_steps: int) -> int:
    """Learning steps as samples of ``sample_steps`` steps each: the nearest whole number (a
    half rounded up), at least one."""
    return max(1, int(steps / sample_steps + 0.5))


class Identifier:
    """One player's identifier of theta (q parameters) of f(x) = Y(x) theta."""

    def __init__(self, settings, num_params: int, time_step: float, player: int, region_points=None,
                 input_basis=None, sample_steps: int = 1):
        """``input_basis`` (core.games.input_gains.InputGainBasis): the parameterisation of the
        g_j, needed to identify them (``identify_inputs``) and to check given ones (else None).
        ``sample_steps``: learning steps of ``time_step`` a sample lasts (run.sample_period /
        run.time_step); ``window`` and ``window_stride`` count learning steps, so a pair spans
        the same time at any sample rate: the nearest whole number of samples, at least one."""
        prefix = f"player_{player + 1}.learner.identifier"
        self.settings = settings
        self.prefix = prefix
        q = self.drift_size = int(num_params)
        self.time_step = float(time_step)
        theta = np.zeros(q) if not settings.theta_initial else np.asarray(settings.theta_initial, dtype=float)
        if theta.shape != (q,):
            raise ConfigError(f"{prefix}.theta_initial", f"must have {q} values (the model's parameters), got {theta.size}")
        self.input_basis = input_basis
        self.identify_inputs = bool(settings.identify_inputs)
        if self.identify_inputs:
            if input_basis is None:
                raise ConfigError(f"{prefix}.identify_inputs", "the model's g_i are neither constant nor given a basis "
                                                               "(input_basis(X) -> (M, n, m_i, r_i) list); give the model one")
            r = input_basis.size
            gains = np.zeros(r) if not settings.input_gains_initial else np.asarray(settings.input_gains_initial, dtype=float)
            if gains.shape != (r,):
                raise ConfigError(f"{prefix}.input_gains_initial", f"must have {r} values (the input gains' parameters, "
                                                                   f"player 1 first), got {gains.size}")
            if not np.all(np.isfinite(gains)):
                raise ConfigError(f"{prefix}.input_gains_initial", "has non-finite values")
            theta = np.concatenate([theta, gains])
        elif settings.input_gains_initial:
            raise ConfigError(f"{prefix}.input_gains_initial", "is used only with identify_inputs: true")
        q = self.num_params = theta.size
        self._identity = np.eye(q)  # read only (the law's step matrix is formed from it at every pair)
        self.estimate = theta.copy()  # [theta_hat; theta_g_hat] with identify_inputs, else theta_hat
        # The check of given gains: the joint pairs' least-squares sums.
        self._checking = (not self.identify_inputs and input_basis is not None and input_basis.given is not None)
        if self._checking:
            joint = self.drift_size + input_basis.size
            self._check_information, self._check_target = np.zeros((joint, joint)), np.zeros(joint)
            self._check_cache = None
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
        self._stack_eigenvalues = np.zeros(q)  # of S_stack, formed when asked for (None: S changed since)
        self._top_vector = np.ones(q)  # lambda_max's eigenvector estimate: the auto gain's power iteration starts there
        self._factor, self._right = np.zeros((q, q)), np.zeros((q, q + 1))  # its Cholesky factor and solves
        self.pairs_refused = 0
        self._stack_size = M
        # Window accumulators: start state, sum Y and sum g u in units of h, steps so far.
        self._window_start = None
        self._sum_regressor = None
        self._sum_input = None
        self._window_steps = 0
        self.sample_steps = int(sample_steps)
        self.window_samples = samples_of(settings.window, self.sample_steps)
        stride = samples_of(settings.window_stride, self.sample_steps) if settings.window_stride else 0
        self._stride = stride if 0 < stride < self.window_samples else 0
        # sliding windows: x_l, Y_l, (g u)_l of the last W steps, oldest first, in arrays (W, ...)
        # that np.sum reduces in the same order as it would a list of them
        self._sliding = None  # the last window's steps: a ring of (states, regressors, inputs) rows
        self._sliding_sums = None  # [sum of the regressors, sum of the inputs] over the ring
        self._sliding_count = self._sliding_head = 0
        self._since_pair = 0
        if settings.pair_form == "derivative":
            from scipy.signal import savgol_coeffs

            L = settings.derivative_window
            # x' from samples sample_steps learning steps apart
            self._derivative_coefficients = savgol_coeffs(L, settings.derivative_order, deriv=1,
                                                          delta=self.time_step * self.sample_steps, use="dot")
            self._samples = []  # (x, Y, g u) of the last L steps, oldest first
        # Excitation state.
        excitation = settings.excitation
        self._excitation_decided = excitation.mode != "auto"
        self._probing = excitation.mode == "on"
        if settings.gain > 0.0:
            self._check_explicit_gain(region_points)

    # -- the law -----------------------------------------------------------------------------

    @property
    def theta(self) -> np.ndarray:
        """theta_hat of f(x) = Y(x) theta (q,)."""
        return self.estimate[: self.drift_size]

    @property
    def input_gains(self) -> np.ndarray | None:
        """theta_g_hat of the g_j (identify_inputs), else None."""
        return self.estimate[self.drift_size:] if self.identify_inputs else None

    def rate(self) -> np.ndarray:
        """theta_hat' = k Gamma (b - S theta_hat): one q x q product a step."""
        if self._law_matrix is None:  # the auto gain keeps its Euler step: k Gamma S = (I - step) / h
            self._law_matrix = (self._identity - self._step_matrix) / self.time_step
        return self._law_vector - self._law_matrix @ self.estimate

    def advance(self, time_step: float) -> None:
        """One explicit Euler step of theta_hat (with the learner's step): theta + h (b - A theta),
        as (I - h A) theta + h b with both factors formed when the stack changes."""
        if time_step == self.time_step:
            self.estimate = self.law_step(self._step_matrix, self._step_vector)
        else:
            self.estimate = self.estimate + time_step * self.rate()

    def law_step(self, step_matrix: np.ndarray, step_vector: np.ndarray) -> np.ndarray:
        """The estimate after one Euler step of the law (step_matrix, step_vector) (``step_law``'s
        pair, now or a buffered sample's): compiled, the same code wherever the step is taken."""
        out = np.empty_like(self.estimate)
        identifier_kernels.law_step(step_matrix, step_vector, self.estimate, out)
        return out

    def step_law(self) -> tuple:
        """(I - h A, h b): the Euler step ``advance`` takes with the stack as it is now, for a
        caller that takes it later (a player learning over samples it has buffered)."""
        return self._step_matrix, self._step_vector

    # -- data ----------------------------------------------------------------------------------

    def observe(self, state, regressor, input_term, next_state, duration: float | None = None,
                next_regressor=None, input_regressor=None, next_input_regressor=None) -> bool:
        """One step of data: x_k, Y(x_k) (n, q), sum_j g_j(x_k) u_jk (n,), and x_{k+1}, reached
        after ``duration`` seconds (default: the time step; a robot's states come when they come);
        Y(x_{k+1}) for the trapezoid rule. With an input basis: U(x_k, u_k) (n, r) and, for the
        trapezoid rule, U(x_{k+1}, u_k) (identify_inputs ignores ``input_term``, the given g's
        effect). Returns whether the stack changed."""
        if input_regressor is not None and (self.identify_inputs or self._checking):
            regressor = np.concatenate((regressor, input_regressor), axis=1)  # [Y | U]; np.hstack's checks cost more
            if next_regressor is not None:
                next_regressor = np.concatenate((next_regressor, input_regressor if next_input_regressor is None else next_input_regressor), axis=1)
        elif self.identify_inputs:
            raise ValueError("identify_inputs needs U(x, u), the input regressor, with every step of data")
        if self.identify_inputs:
            input_term = np.zeros(np.shape(regressor)[0])  # the g_j are among the unknowns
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
        if self._window_steps < self.window_samples:
            return False
        self._window_steps = 0
        h = self.time_step
        return self._pair(h * self._sum_regressor, np.asarray(next_state, dtype=float) - self._window_start, h * self._sum_input)

    def _observe_sliding(self, state, regressor, input_term, next_state) -> bool:
        # The last W steps in a ring, with the running sums of their regressors and inputs: a
        # step adds the new row and takes off the one leaving (not W rows summed afresh each
        # step), and each time the ring comes round the sums are formed afresh from its rows,
        # so rounding cannot build up over a long run.
        W = self.window_samples
        sample = (np.asarray(state, dtype=float), np.ascontiguousarray(regressor, dtype=float),
                  np.asarray(input_term, dtype=float))
        if self._sliding_count == 0 or any(b.shape[1:] != v.shape for b, v in zip(self._sliding, sample)):
            self._sliding = tuple(np.zeros((W,) + v.shape) for v in sample)
            self._sliding_sums = [np.zeros_like(sample[1]), np.zeros_like(sample[2])]
            self._sliding_pair = (np.empty_like(sample[1]), np.empty_like(sample[2]), np.empty_like(sample[2]))
            self._sliding_count = self._sliding_head = 0
        states, regressors, inputs = self._sliding
        sums, pair = self._sliding_sums, self._sliding_pair  # the pair's arrays: read at once, never kept
        self._sliding_head, self._sliding_count, self._since_pair, made = identifier_kernels.slide(
            states, regressors, inputs, sums[0], sums[1], self._sliding_head, self._sliding_count, self._since_pair,
            self._stride, *sample, np.asarray(next_state, dtype=float), self.time_step, *pair)
        return made and self._pair(*pair)

    def reset_window(self) -> None:
        """Forget a window in progress (a gap in the data: a lost or missing step)."""
        self._window_steps = 0
        self._sliding_count = 0
        self._since_pair = 0
        if self.settings.pair_form == "derivative":
            self._samples = []

    def _observe_derivative(self, state, regressor, input_term, next_state) -> bool:
        L = self.settings.derivative_window
        self._samples.append((np.array(state, dtype=float), regressor, input_term))
        if len(self._samples) > L:
            self._samples.pop(0)
        self._window_steps += 1
        if len(self._samples) < L or self._window_steps < self.window_samples:
            return False
        self._window_steps = 0
        states = np.stack([sample[0] for sample in self._samples])
        centre = self._samples[L // 2]
        derivative = self._derivative_coefficients @ states  # Savitzky-Golay x' at the centre
        return self._pair(centre[1], derivative, centre[2])

    def _pair(self, regressor: np.ndarray, change: np.ndarray, input_term: np.ndarray) -> bool:
        """A pair from the data: the regressor (n, q, or q + r with the input columns), the
        state's change over the window (or x') and the given g's share of it."""
        if self.settings.stack == "accumulate" and self.settings.gain <= 0.0:
            return self._accumulate(regressor, change, input_term)
        if self.identify_inputs:
            return self._offer(regressor, change)
        if regressor.shape[1] > self.drift_size:  # the joint pair of the given gains' check
            self._check_information += regressor.T @ regressor
            self._check_target += regressor.T @ change
            self._check_cache = None
            regressor = regressor[:, : self.drift_size]
        return self._offer(regressor, change - input_term)

    def _accumulate(self, regressor: np.ndarray, change: np.ndarray, input_term: np.ndarray) -> bool:
        """``_pair`` into accumulated sums with the auto gain (always stable): one compiled call
        for the check's joint sums and the stack's S and b."""
        checking = not self.identify_inputs and regressor.shape[1] > self.drift_size
        if checking:
            self._check_cache = None
        elif self.identify_inputs:
            input_term = np.zeros_like(change)  # the g_j are among the unknowns
        q = self.num_params
        latest = (np.empty((q, q)), np.empty(q))
        identifier_kernels.accumulate_pair(
            np.ascontiguousarray(regressor, dtype=float), np.asarray(change, dtype=float), np.asarray(input_term, dtype=float),
            q, checking, self._check_information if checking else latest[0], self._check_target if checking else latest[1],
            self._information, self._information_target, *latest)
        self._count += 1
        self._latest = latest
        self._refresh()
        return True

    def input_gain_check(self):
        """(the data's fit of theta_g, per player |given - fit| / |fit|, a hint) once the joint
        pairs are well conditioned (lambda_min / lambda_max >= the excitation threshold), else None."""
        if not self._checking:
            return None
        if self._check_cache is None:
            self._check_cache = (self._fit_inputs(),)
        return self._check_cache[0]

    def _fit_inputs(self):
        information = self._check_information
        eigenvalues = np.linalg.eigvalsh(information)
        if eigenvalues[-1] <= 0 or eigenvalues[0] / eigenvalues[-1] < self.settings.excitation.threshold:
            return None
        fit = np.linalg.solve(information, self._check_target)[self.drift_size:]
        basis = self.input_basis
        given, fitted = basis.split(basis.given), basis.split(fit)
        mismatch = tuple(float(np.linalg.norm(f - g) / max(np.linalg.norm(f), 1e-300)) for f, g in zip(fitted, given))
        return fit, mismatch, _mismatch_hint(fitted, given, self.settings.input_gain_tolerance)

    def _offer(self, regressor: np.ndarray, target: np.ndarray) -> bool:
        """Put a pair into the stack (append, or replace where it raises lambda_min most)."""
        q = regressor.shape[1]
        information, information_target = np.empty((q, q)), np.empty(q)
        identifier_kernels.pair_information(np.ascontiguousarray(regressor), np.ascontiguousarray(target),
                                            information, information_target)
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
            eigenvalues = np.linalg.eigvalsh(candidates)
            # the replacement that raises the stack's rank most, then its lambda_min: a stack
            # that is rank-deficient has lambda_min 0 whatever one pair does, and by lambda_min
            # alone it would never take the pairs that the excitation brings
            ranks = (eigenvalues > eigenvalues[:, -1:] * self.num_params * 1e-13).sum(axis=1)
            smallest = eigenvalues[:, 0]
            slot = int(np.lexsort((smallest, ranks))[-1])
            if (ranks[slot], smallest[slot]) <= (self.rank(), self._eigenvalues[0]):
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

    @property
    def _eigenvalues(self) -> np.ndarray:
        """lambda(S_stack), ascending: formed once for each S that something asks about."""
        if self._stack_eigenvalues is None:
            self._stack_eigenvalues = np.linalg.eigvalsh(self._information)
        return self._stack_eigenvalues

    def _refresh(self) -> None:
        """The law's matrices, eigenvalues and excitation state from the stack's S and b."""
        information, information_target = self._information, self._information_target
        self._stack_eigenvalues = None
        latest_information, latest_target = self._latest
        k_inst = self.settings.instantaneous_gain
        if k_inst == 0.0:  # the stack alone: its eigenvalues are those just formed
            total, total_target = information, information_target
        else:
            total = information + k_inst * latest_information
            total_target = information_target + k_inst * latest_target
        gain, gamma = self.settings.gain, self.gamma
        if gain <= 0.0:
            # auto: the stack's regularised least-squares gain Gamma = (S + mu lambda_max I)^-1 and
            # k = step_fraction / h, so every eigenvalue of h k Gamma S lies in [0, step_fraction):
            # stable at any step and as fast in the stack's weak directions as in its strong ones.
            # Compiled: the Euler step's (I - h k Gamma S, h k Gamma b) from one factorisation.
            rate = self.settings.step_fraction / self.time_step
            self._step_matrix, self._step_vector = np.empty_like(total), np.empty_like(total_target)
            identifier_kernels.auto_step(total, total_target, AUTO_REGULARISATION, rate, self.time_step, self._top_vector,
                                         self._step_matrix, self._step_vector, self._factor, self._right)
            self._law_matrix = None  # k Gamma S, formed from the step if rate() is asked for
            self._law_vector = self._step_vector / self.time_step
            self._update_excitation()
            return
        self._law_matrix = gain * (gamma @ total)
        self._law_vector = gain * (gamma @ total_target)
        self._set_step()
        self._update_excitation()

    def _set_step(self) -> None:
        self._step_matrix = self._identity - self.time_step * self._law_matrix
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
        span = self.window_samples * self.sample_steps * self.time_step
        per_pair = largest * (span if self.settings.pair_form == "integral" else 1.0)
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
            # as many steps of data as q disjoint windows span (consecutive windows overlap); or
            # a select stack full, which holds no more (with identify_inputs q can exceed
            # stack_size: 32 unknowns of a 4-state game against 30 pairs, and the decision,
            # waiting for a 32nd pair, was never taken: the inputs were never excited).
            spanned = self._count * self._stride / self.window_samples if self._stride else self._count
            full = self.settings.stack == "select" and self._count >= self._stack_size
            if spanned >= self.num_params or full:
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

    def identified(self) -> bool:
        """Full rank and lambda_min / lambda_max at least the excitation threshold."""
        return self._full_rank() and self.status_ratio() >= self.settings.excitation.threshold

    def has_model(self, time: float) -> bool:
        """Whether the estimate is as good as the data will make it: identified, or of full rank
        once the excitation is over (no richer data is coming)."""
        if self.identified():
            return True
        excitation = self.settings.excitation
        over = excitation.mode == "off" or time >= excitation.duration or (self._excitation_decided and not self._probing)
        return over and self._full_rank()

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
        gains = given = mismatch = None
        hint = ""
        if self.identify_inputs:
            gains = self.input_gains.copy()
            given = self.input_basis.given
            if given is not None:
                mismatch = tuple(float(np.linalg.norm(f - g) / max(np.linalg.norm(f), 1e-300))
                                 for f, g in zip(self.input_basis.split(gains), self.input_basis.split(given)))
        elif self._checking:
            given = self.input_basis.given
            check = self.input_gain_check()
            if check is not None:
                gains, mismatch, hint = check[0].copy(), check[1], check[2]
        return IdentifierStatus(
            input_gains=gains,
            input_gains_given=None if given is None else np.array(given, dtype=float),
            input_gain_mismatch=mismatch,
            input_gains_identified=self.identify_inputs,
            input_gain_tolerance=self.settings.input_gain_tolerance,
            input_gain_hint=hint,
            theta=self.theta.copy(),
            lambda_min=float(max(self._eigenvalues[0], 0.0)),
            lambda_max=float(self._eigenvalues[-1]),
            rank=self.rank(),
            stack_count=self._count,
            excitation_active=bool(self._probing),
            identified=self._full_rank() and self.status_ratio() >= self.settings.excitation.threshold,
            pairs_refused=self.pairs_refused,
        )

    def restore(self, theta, input_gains=None) -> None:
        """Resume from a checkpoint's theta_hat (and theta_g_hat; the stack starts empty again)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.drift_size,):
            raise ConfigError("checkpoint", f"needs {self.drift_size} identifier parameters, got {theta.size}")
        self.estimate[: self.drift_size] = theta
        if self.identify_inputs and input_gains is not None and len(input_gains):
            gains = np.asarray(input_gains, dtype=float)
            if gains.shape != (self.num_params - self.drift_size,):
                raise ConfigError("checkpoint", f"needs {self.num_params - self.drift_size} input gain parameters, got {gains.size}")
            self.estimate[self.drift_size:] = gains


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
        frequencies = np.asarray(settings.frequencies, dtype=float)[None, :] * scales
        phases = rng.uniform(0.0, 2.0 * np.pi, (size, K))
        # per input component, its (frequency, phase) pairs as floats: a few math.sin calls a
        # sample cost a tenth of the numpy expression's dispatch on arrays this small
        self._terms = [list(zip(frequencies[c].tolist(), phases[c].tolist())) for c in range(size)]
        self._scale = settings.amplitude / np.sqrt(K)
        self._zeros = np.zeros(size)

    def value(self, time: float, active: bool) -> np.ndarray:
        if not active:
            return self._zeros
        values = []
        for terms in self._terms:
            total = 0.0
            for frequency, phase in terms:
                total += math.sin(frequency * time + phase)
            values.append(self._scale * total)
        return np.array(values)


def _mismatch_hint(fitted, given, tolerance) -> str:
    """What a large mismatch most likely is: a reversed sign, or two players' gains swapped."""
    def close(a, b):
        return np.linalg.norm(a - b) <= tolerance * max(np.linalg.norm(b), 1e-300)

    bad = [j for j, (f, g) in enumerate(zip(fitted, given)) if not close(f, g)]
    if not bad:
        return ""
    if all(close(fitted[j], -given[j]) for j in bad):
        return "the sign of " + ", ".join(f"g_{j + 1}" for j in bad) + " looks reversed"
    for a in bad:
        for b in bad:
            if a < b and fitted[a].shape == given[b].shape and close(fitted[a], given[b]) and close(fitted[b], given[a]):
                return f"g_{a + 1} and g_{b + 1} look swapped (the joints' or commands' order)"
    return ""


def input_gain_warnings(statuses) -> list[str]:
    """One line per player whose given g_i the data contradict (mismatch above its tolerance)."""
    lines = []
    for i, status in enumerate(statuses or []):
        if status is None or status.input_gains_identified or status.input_gain_mismatch is None:
            continue
        worst = max(status.input_gain_mismatch)
        if worst <= status.input_gain_tolerance:
            continue
        each = ", ".join(f"g_{j + 1} {100 * m:.0f} %" for j, m in enumerate(status.input_gain_mismatch))
        hint = f"; {status.input_gain_hint}" if status.input_gain_hint else ""
        lines.append(f"player {i + 1}: the recorded response departs from the given input gains ({each} off, "
                     f"|given - fit| / |fit|, fit by least squares on the identifier's data){hint}: check g_i (a mass, "
                     f"a sign, the joints' order), or set identifier.identify_inputs: true")
    return lines


def identifier_warnings(statuses) -> list[str]:
    """One line per player whose stack does not identify theta (None entries: players that know f),
    and one per player whose given input gains the data contradict."""
    lines = []
    for i, status in enumerate(statuses or []):
        if status is None or status.identified:
            continue
        q = status.theta.size + (status.input_gains.size if status.input_gains_identified else 0)
        if status.rank < q:
            lines.append(f"player {i + 1}: the identifier's history stack is rank-deficient (rank {status.rank} of {q}, "
                         f"{status.stack_count} pairs): theta_hat is not identified by the data")
        else:
            lines.append(f"player {i + 1}: the identifier's history stack is ill-conditioned (lambda_min / lambda_max = "
                         f"{status.condition_ratio:.2e}): theta_hat rests on weakly informative data; excitation helps")
    return lines + input_gain_warnings(statuses)
