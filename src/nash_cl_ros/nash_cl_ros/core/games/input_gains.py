"""Input gains linear in unknown parameters, g_j(x) = sum_r G_jr(x) theta_g,jr, and the model the
players learn with when they identify them (``identifier.identify_inputs``).

The parameterisation comes from the model: one that exposes ``input_basis(X) -> list of
(M, n, m_j, r_j)`` (and, where it knows them, ``input_parameters``: the given theta_g, player 1
first) has g_j in the span of its basis; a model whose g_j do not depend on x (``LinearModel``,
or any model with ``constant_inputs = True``) has constant gains, theta_g,j = vec(g_j) row-major
(r_j = n m_j) and the given values are its own g_j. Any other model cannot have its g_j
identified or checked.

Why the data determine theta_g: sum_j g_j(x) u_j = U(x, u) theta_g with the columns
U_jr = G_jr(x) u_j, so the identifier's integral pairs stay linear in [theta, theta_g]:
x_{k+W} - x_k = h sum_l [Y(x_l) | U(x_l, u_l)] [theta; theta_g].
"""
from __future__ import annotations

import numpy as np

from ..errors import ConfigError


class InputGainBasis:
    """The parameterisation of every player's g_j, parameters stacked player 1 first."""

    def __init__(self, model):
        self.model = model
        n, dims = model.state_dim, tuple(model.input_dims)
        self.state_dim, self.input_dims = n, dims
        self.constant = not hasattr(model, "input_basis")
        if self.constant:
            self.sizes = tuple(n * m for m in dims)
            given = model.input_matrices(np.zeros((1, n)))
            self.given = np.concatenate([np.asarray(g[0], dtype=float).ravel() for g in given])
        else:
            self.sizes = tuple(int(G.shape[-1]) for G in model.input_basis(np.zeros((1, n))))
            given = getattr(model, "input_parameters", None)
            self.given = None if given is None else np.concatenate([np.ravel(np.asarray(g, dtype=float)) for g in given])
            if self.given is not None and self.given.size != sum(self.sizes):
                raise ConfigError("game.model", f"input_parameters has {self.given.size} values, its input_basis {sum(self.sizes)}")
        self.size = sum(self.sizes)
        self.offsets = np.concatenate([[0], np.cumsum(self.sizes)]).astype(int)
        self._rows = np.arange(n)
        if self.constant:  # where U(x, u) holds u_j[k]: row r, column offset_j + r m_j + k
            rows, columns, players, entries = [], [], [], []
            for j, m in enumerate(dims):
                for r in range(n):
                    for k in range(m):
                        rows.append(r), columns.append(self.offsets[j] + r * m + k), players.append(j), entries.append(k)
            self._input_cells = (np.array(rows), np.array(columns))
            self._input_sources = (np.array(players), np.array(entries))

    @classmethod
    def of(cls, model):
        """The model's basis, or None when its g_j are neither constant nor given a basis."""
        if hasattr(model, "input_basis") or isinstance(model, _constant_types()) or getattr(model, "constant_inputs", False):
            return cls(model)
        return None

    def split(self, theta_g: np.ndarray) -> list[np.ndarray]:
        return [theta_g[a:b] for a, b in zip(self.offsets[:-1], self.offsets[1:])]

    def gains(self, points: np.ndarray, theta_g: np.ndarray) -> list[np.ndarray]:
        """g_j(X) (M, n, m_j) for the parameters theta_g."""
        M, n = points.shape[0], self.state_dim
        parts = self.split(theta_g)
        if self.constant:
            return [np.broadcast_to(part.reshape(n, m), (M, n, m)) for part, m in zip(parts, self.input_dims)]
        return [G @ part for G, part in zip(self.model.input_basis(points), parts)]

    def regressor(self, state: np.ndarray, padded_controls: np.ndarray) -> np.ndarray:
        """U(x, u) (n, r): sum_j g_j(x) u_j = U(x, u) theta_g (one block of columns per player)."""
        n = self.state_dim
        if self.constant:  # g_j u_j = (I_n kron u_j') vec(g_j): u_j' on the block diagonal (np.kron is slow)
            regressor = np.zeros((n, self.size))
            regressor[self._input_cells] = np.asarray(padded_controls)[self._input_sources]
            return regressor
        G = self.model.input_basis(np.asarray(state, dtype=float)[None, :])
        return np.hstack([np.einsum("nmr,m->nr", Gj[0], padded_controls[j, : self.input_dims[j]]) for j, Gj in enumerate(G)])


def _constant_types():
    from .models import LinearModel

    return (LinearModel,)


class EstimatedInputsModel:
    """``model`` with its g_j replaced by the estimate g_hat_j = G_j(x) theta_g_hat (the players'
    view when they identify their input gains); f, Y(x) and the Jacobian of f are the model's."""

    def __init__(self, model, basis: InputGainBasis, theta_g):
        self.model = model
        self.basis = basis
        self.state_dim, self.input_dims = model.state_dim, tuple(model.input_dims)
        self._padded = np.zeros((len(self.input_dims), self.state_dim, max(self.input_dims)))
        self.set_input_gains(theta_g)
        for name in ("drift_regressor", "regressor_at_point", "drift_jacobian"):
            if hasattr(model, name):
                setattr(self, name, getattr(model, name))
        if basis.constant:  # else the nash-gap's shooting method takes central differences
            self.input_jacobians = self._constant_input_jacobians

    def set_input_gains(self, theta_g) -> None:
        theta_g = np.asarray(theta_g, dtype=float)
        if theta_g.shape != (self.basis.size,):
            raise ConfigError("identifier.input_gains_initial", f"needs {self.basis.size} values, got {theta_g.size}")
        self.theta_g = theta_g.copy()
        if self.basis.constant:
            for j, g in enumerate(self.basis.gains(np.zeros((1, self.state_dim)), self.theta_g)):
                self._padded[j, :, : g.shape[-1]] = g[0]

    def drift(self, points: np.ndarray) -> np.ndarray:
        return self.model.drift(points)

    def input_matrices(self, points: np.ndarray) -> list[np.ndarray]:
        return self.basis.gains(points, self.theta_g)

    def at_point(self, x: np.ndarray):
        drift = self.model.at_point(x)[0] if hasattr(self.model, "at_point") else self.model.drift(x[None])[0]
        if self.basis.constant:
            return drift, self._padded
        padded = np.zeros_like(self._padded)
        for j, g in enumerate(self.basis.gains(x[None], self.theta_g)):
            padded[j, :, : g.shape[-1]] = g[0]
        return drift, padded

    def _constant_input_jacobians(self, points: np.ndarray) -> list[np.ndarray]:
        return [np.zeros((points.shape[0], self.state_dim, m, self.state_dim)) for m in self.input_dims]
