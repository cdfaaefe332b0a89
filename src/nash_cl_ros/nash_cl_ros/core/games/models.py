"""Plant models x' = f(x) + sum_i g_i(x) u_i (eq. Dynamics), vectorised over points.

A model exposes ``state_dim``, ``input_dims``, ``drift(X) -> (M, n)`` and
``input_matrices(X) -> list of (M, n, m_i)``; optionally ``at_point(x) -> (f (n,),
g (N, n, m_max) zero-padded)``, a faster path for the one trajectory point per step, and
``drift_jacobian(X) -> (M, n, n)``, ``input_jacobians(X) -> list of (M, n, m_i, n)``
(d/dx_l last), which the nash-gap shooting method uses (central differences without them), and
``with_jacobians(X)``, those four in one call where they share work. ``make_model`` builds one by name
from the ``game`` parameters; ``module.path:factory`` loads a user model.

A model whose drift is linear in unknown parameters, f(x) = Y(x) theta, also exposes
``drift_regressor(X) -> (M, n, q)`` and ``regressor_at_point(x) -> (n, q)`` (the players'
identifier uses them, section "Unknown drift" of the README) and, where it knows them,
``drift_parameters`` (q,): the true theta, which only the plant simulator uses.
"""
from __future__ import annotations

import importlib
import math

import numpy as np

from ..errors import ConfigError


class VamvoudakisLewis2011:
    """Two-player example of Vamvoudakis & Lewis (2011); V1* = 0.5x1^2 + x2^2, V2* = 0.25x1^2 + 0.5x2^2."""

    state_dim = 2
    input_dims = (1, 1)

    def drift(self, points: np.ndarray) -> np.ndarray:
        x1, x2 = points[:, 0], points[:, 1]
        g1 = np.cos(2.0 * x1) + 2.0
        g2 = np.sin(4.0 * x1 ** 2) + 2.0
        drift = np.empty((points.shape[0], 2))  # filled column by column: np.stack costs more than the arithmetic
        drift[:, 0] = x2 - 2.0 * x1
        drift[:, 1] = -0.5 * x1 - x2 + 0.25 * x2 * g1 ** 2 + 0.25 * x2 * g2 ** 2
        return drift

    def at_point(self, x: np.ndarray):
        """f and g_i at one state with scalar math: the per-step trajectory path."""
        x1, x2 = float(x[0]), float(x[1])
        g1 = math.cos(2.0 * x1) + 2.0
        g2 = math.sin(4.0 * x1 * x1) + 2.0
        drift = np.array([x2 - 2.0 * x1, -0.5 * x1 - x2 + 0.25 * x2 * g1 * g1 + 0.25 * x2 * g2 * g2])
        return drift, np.array((0.0, g1, 0.0, g2)).reshape(2, 2, 1)  # flat then shaped: a nested list converts slowly

    # f(x) = Y(x) theta with these true parameters (the rows of Y below).
    drift_parameters = np.array([1.0, -2.0, -0.5, -1.0, 0.25, 0.25])

    def drift_regressor(self, points: np.ndarray) -> np.ndarray:
        """Y(x), (M, 2, 6): rows [x2, x1, 0, 0, 0, 0] and [0, 0, x1, x2, x2 (cos 2x1 + 2)^2, x2 (sin 4x1^2 + 2)^2]."""
        x1, x2 = points[:, 0], points[:, 1]
        regressor = np.zeros((points.shape[0], 2, 6))
        regressor[:, 0, 0] = x2
        regressor[:, 0, 1] = x1
        regressor[:, 1, 2] = x1
        regressor[:, 1, 3] = x2
        regressor[:, 1, 4] = x2 * (np.cos(2.0 * x1) + 2.0) ** 2
        regressor[:, 1, 5] = x2 * (np.sin(4.0 * x1 ** 2) + 2.0) ** 2
        return regressor

    def regressor_at_point(self, x: np.ndarray) -> np.ndarray:
        x1, x2 = float(x[0]), float(x[1])
        g1 = math.cos(2.0 * x1) + 2.0
        g2 = math.sin(4.0 * x1 * x1) + 2.0
        return np.array((x2, x1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, x1, x2, x2 * g1 * g1, x2 * g2 * g2)).reshape(2, 6)

    # g_j(x) = [0; theta_j1 + theta_j2 cos(2 x1) + theta_j3 sin(4 x1^2)] (core.games.input_gains),
    # with these true parameters: what players that identify their input gains learn.
    input_parameters = (np.array([2.0, 1.0, 0.0]), np.array([2.0, 0.0, 1.0]))

    def input_basis(self, points: np.ndarray) -> list[np.ndarray]:
        """G_j(x) (M, 2, 1, 3), the same for both players: columns [0; 1], [0; cos 2x1], [0; sin 4x1^2]."""
        x1 = points[:, 0]
        basis = np.zeros((points.shape[0], 2, 1, 3))
        basis[:, 1, 0, 0] = 1.0
        basis[:, 1, 0, 1] = np.cos(2.0 * x1)
        basis[:, 1, 0, 2] = np.sin(4.0 * x1 ** 2)
        return [basis, basis]

    def input_matrices(self, points: np.ndarray) -> list[np.ndarray]:
        x1 = points[:, 0]
        g1, g2 = np.zeros((points.shape[0], 2, 1)), np.zeros((points.shape[0], 2, 1))
        g1[:, 1, 0] = np.cos(2.0 * x1) + 2.0
        g2[:, 1, 0] = np.sin(4.0 * x1 ** 2) + 2.0
        return [g1, g2]

    def drift_jacobian(self, points: np.ndarray) -> np.ndarray:
        x1, x2 = points[:, 0], points[:, 1]
        c1, c2 = np.cos(2.0 * x1) + 2.0, np.sin(4.0 * x1 ** 2) + 2.0
        jacobian = np.zeros((points.shape[0], 2, 2))
        jacobian[:, 0, 0], jacobian[:, 0, 1] = -2.0, 1.0
        # d/dx1 of 0.25 x2 c1^2 is -x2 c1 sin(2 x1); of 0.25 x2 c2^2 it is 4 x1 x2 c2 cos(4 x1^2).
        jacobian[:, 1, 0] = -0.5 - x2 * c1 * np.sin(2.0 * x1) + 4.0 * x1 * x2 * c2 * np.cos(4.0 * x1 ** 2)
        jacobian[:, 1, 1] = -1.0 + 0.25 * c1 ** 2 + 0.25 * c2 ** 2
        return jacobian

    def input_jacobians(self, points: np.ndarray) -> list[np.ndarray]:
        x1 = points[:, 0]
        dg1, dg2 = np.zeros((points.shape[0], 2, 1, 2)), np.zeros((points.shape[0], 2, 1, 2))
        dg1[:, 1, 0, 0] = -2.0 * np.sin(2.0 * x1)
        dg2[:, 1, 0, 0] = 8.0 * x1 * np.cos(4.0 * x1 ** 2)
        return [dg1, dg2]

    def with_jacobians(self, points: np.ndarray):
        """(drift, input_matrices, drift_jacobian, input_jacobians) at once, the same values with
        each sine and cosine formed once: what the nash-gap shooting calls at every stage."""
        M = points.shape[0]
        x1, x2 = points[:, 0], points[:, 1]
        square = 4.0 * x1 ** 2
        sin1, cos1, sin2, cos2 = np.sin(2.0 * x1), np.cos(2.0 * x1), np.sin(square), np.cos(square)
        c1, c2 = cos1 + 2.0, sin2 + 2.0
        drift = np.empty((M, 2))
        drift[:, 0] = x2 - 2.0 * x1
        drift[:, 1] = -0.5 * x1 - x2 + 0.25 * x2 * c1 ** 2 + 0.25 * x2 * c2 ** 2
        g1, g2 = np.zeros((M, 2, 1)), np.zeros((M, 2, 1))
        g1[:, 1, 0], g2[:, 1, 0] = c1, c2
        jacobian = np.zeros((M, 2, 2))
        jacobian[:, 0, 0], jacobian[:, 0, 1] = -2.0, 1.0
        jacobian[:, 1, 0] = -0.5 - x2 * c1 * sin1 + 4.0 * x1 * x2 * c2 * cos2
        jacobian[:, 1, 1] = -1.0 + 0.25 * c1 ** 2 + 0.25 * c2 ** 2
        dg1, dg2 = np.zeros((M, 2, 1, 2)), np.zeros((M, 2, 1, 2))
        dg1[:, 1, 0, 0] = -2.0 * sin1
        dg2[:, 1, 0, 0] = 8.0 * x1 * cos2
        return drift, [g1, g2], jacobian, [dg1, dg2]


class LinearModel:
    """x' = A x + sum_i B_i u_i."""

    def __init__(self, A: np.ndarray, B: list[np.ndarray]):
        self.A = A
        self.B = B
        self.state_dim = A.shape[0]
        self.input_dims = tuple(b.shape[1] for b in B)
        self._identity = np.eye(self.state_dim)
        # g does not depend on x: stacked and zero-padded once for at_point.
        self._padded_inputs = np.zeros((len(B), self.state_dim, max(self.input_dims)))
        for j, b in enumerate(B):
            self._padded_inputs[j, :, : b.shape[1]] = b

    def drift(self, points: np.ndarray) -> np.ndarray:
        return points @ self.A.T

    @property
    def drift_parameters(self) -> np.ndarray:
        """theta = vec(A), row-major: f(x) = A x = (I_n kron x') theta."""
        return self.A.ravel().copy()

    def drift_regressor(self, points: np.ndarray) -> np.ndarray:
        """Y(x) = I_n kron x', (M, n, n^2)."""
        n = self.state_dim
        regressor = np.zeros((points.shape[0], n, n, n))
        regressor[:, np.arange(n), np.arange(n), :] = points[:, None, :]
        return regressor.reshape(points.shape[0], n, n * n)

    def regressor_at_point(self, x: np.ndarray) -> np.ndarray:
        # np.kron(I_n, x') by one broadcast product (the same products, a tenth of the time)
        n = self.state_dim
        return (self._identity[:, :, None] * np.asarray(x)).reshape(n, n * n)

    def at_point(self, x: np.ndarray):
        """f and g_i at one state (the per-step trajectory path)."""
        return self.A @ x, self._padded_inputs

    def input_matrices(self, points: np.ndarray) -> list[np.ndarray]:
        return [np.broadcast_to(b, (points.shape[0],) + b.shape) for b in self.B]

    def drift_jacobian(self, points: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.A, (points.shape[0],) + self.A.shape)

    def input_jacobians(self, points: np.ndarray) -> list[np.ndarray]:
        return [np.zeros((points.shape[0],) + b.shape + (self.state_dim,)) for b in self.B]


def matrix_param(params: dict, key: str, full_name: str, rows: int, cols: int) -> np.ndarray:
    """A row-major matrix parameter, checked for size and finiteness."""
    if key not in params:
        raise ConfigError(full_name, "is required")
    try:
        values = np.asarray(params[key], dtype=float).ravel()
    except (TypeError, ValueError):
        raise ConfigError(full_name, f"must be a list of numbers, got {params[key]!r}") from None
    if values.size != rows * cols:
        raise ConfigError(full_name, f"needs {rows}x{cols} = {rows * cols} values (row-major), got {values.size}")
    if not np.all(np.isfinite(values)):
        raise ConfigError(full_name, "has non-finite values")
    return values.reshape(rows, cols)


def make_model(name: str, game_params: dict, state_dim: int, input_dims: tuple[int, ...]):
    """Build the named model; ``game_params`` is the ``game`` parameter group."""
    if name == "vamvoudakis_lewis_2011":
        model = VamvoudakisLewis2011()
    elif name == "linear":
        A = matrix_param(game_params, "A", "game.A", state_dim, state_dim)
        B = [
            matrix_param(game_params.get(f"player_{i + 1}", {}), "B", f"game.player_{i + 1}.B", state_dim, m)
            for i, m in enumerate(input_dims)
        ]
        model = LinearModel(A, B)
    elif ":" in name:
        module_name, _, factory_name = name.partition(":")
        try:
            factory = getattr(importlib.import_module(module_name), factory_name)
        except (ImportError, AttributeError) as exc:
            raise ConfigError("game.model", f"cannot load user model {name!r}: {exc}") from None
        model = factory(game_params)
    else:
        raise ConfigError(
            "game.model", f"unknown model {name!r}; use vamvoudakis_lewis_2011, linear or module.path:factory"
        )
    if model.state_dim != state_dim:
        raise ConfigError("game.state_dim", f"model {name!r} has state dimension {model.state_dim}, config says {state_dim}")
    if tuple(model.input_dims) != tuple(input_dims):
        raise ConfigError("game.input_dims", f"model {name!r} has inputs {list(model.input_dims)}, config says {list(input_dims)}")
    return model
