"""Basis functions sigma(x) and their Jacobians sigma'(x), vectorised over points."""
from __future__ import annotations

import itertools

import numpy as np

from ..errors import ConfigError


def monomial_exponents(state_dim: int, degrees) -> np.ndarray:
    """Exponents of all monomials of the given total degrees, highest power of x1 first.

    For n = 2, degree 2 this is [x1^2, x1 x2, x2^2], the basis of the paper's example.
    """
    rows = []
    for degree in degrees:
        for combo in itertools.combinations_with_replacement(range(state_dim), degree):
            exponent = np.zeros(state_dim, dtype=int)
            for index in combo:
                exponent[index] += 1
            rows.append(exponent)
    return np.array(rows, dtype=int)


class PolynomialBasis:
    """sigma(x) = all monomials of x of the given total degrees."""

    def __init__(self, state_dim: int, degrees=(2,)):
        degrees = tuple(int(d) for d in np.atleast_1d(degrees))
        if state_dim < 1:
            raise ConfigError("game.state_dim", f"must be at least 1, got {state_dim}")
        if not degrees or min(degrees) < 1 or len(set(degrees)) != len(degrees):
            raise ConfigError("basis.degrees", f"must be distinct positive integers, got {list(degrees)}")
        self.state_dim = state_dim
        self.degrees = degrees
        self.exponents = monomial_exponents(state_dim, degrees)  # (p, n)
        # d/dx_l of x^e = e_l x^(e - 1_l): every Jacobian entry is a coefficient times a monomial
        # of one degree lower, so sigma' = T @ (those lower monomials), with T fixed here.
        lower = {}
        rows = []
        for exponent in self.exponents:
            for l in range(state_dim):
                if exponent[l] == 0:
                    rows.append((None, 0.0))
                    continue
                key = tuple(exponent - np.eye(state_dim, dtype=int)[l])
                rows.append((lower.setdefault(key, len(lower)), float(exponent[l])))
        self._lower_exponents = np.array(list(lower), dtype=int).reshape(len(lower), state_dim)
        self._jacobian_map = np.zeros((self.size * state_dim, len(lower)))
        for row, (column, coefficient) in enumerate(rows):
            if column is not None:
                self._jacobian_map[row, column] = coefficient
        self._jacobian_map_t = np.ascontiguousarray(self._jacobian_map.T)
        # For a quadratic basis the lower monomials are x itself: no powers at all.
        self._lower_is_identity = np.array_equal(self._lower_exponents, np.eye(state_dim, dtype=int))
        # d^2/dx_l dx_k x^e = e_l (e_k - [l = k]) x^(e - 1_l - 1_k): coefficients and exponents (p, n, n, .).
        unit = np.eye(state_dim, dtype=int)
        second = self.exponents[:, None, None, :] - unit[None, :, None, :] - unit[None, None, :, :]
        self._hessian_coefficients = (self.exponents[:, :, None] * (self.exponents[:, None, :] - unit[None])).astype(float)
        self._hessian_exponents = np.maximum(second, 0)

    @property
    def size(self) -> int:
        return self.exponents.shape[0]

    def names(self) -> list[str]:
        names = []
        for exponent in self.exponents:
            factors = [f"x{l + 1}" + (f"^{e}" if e > 1 else "") for l, e in enumerate(exponent) if e]
            names.append("*".join(factors))
        return names

    def values(self, points: np.ndarray) -> np.ndarray:
        """sigma at each point: (M, n) -> (M, p)."""
        return np.prod(points[:, None, :] ** self.exponents[None], axis=-1)

    def hessian(self, points: np.ndarray) -> np.ndarray:
        """sigma'' at each point: (M, n) -> (M, p, n, n), entry [k, a, l, q] = d^2 sigma_a / d x_l d x_q."""
        monomials = np.prod(points[:, None, None, None, :] ** self._hessian_exponents[None], axis=-1)
        return self._hessian_coefficients[None] * monomials

    def jacobian(self, points: np.ndarray) -> np.ndarray:
        """sigma' at each point: (M, n) -> (M, p, n), entry [k, a, l] = d sigma_a / d x_l."""
        if self._lower_is_identity:
            lower = points
        else:
            lower = np.prod(points[:, None, :] ** self._lower_exponents[None], axis=-1)
        return (lower @ self._jacobian_map_t).reshape(points.shape[0], self.size, self.state_dim)
