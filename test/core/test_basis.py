import numpy as np
import pytest

from nash_cl_ros.core.games.basis import PolynomialBasis
from nash_cl_ros.core.errors import ConfigError


def test_the_papers_quadratic_basis():
    basis = PolynomialBasis(2, (2,))
    assert basis.names() == ["x1^2", "x1*x2", "x2^2"]
    np.testing.assert_allclose(basis.values(np.array([[2.0, 3.0]])), [[4.0, 6.0, 9.0]])


@pytest.mark.parametrize("state_dim, degrees", [(2, (2,)), (3, (2,)), (2, (2, 4)), (4, (1, 2, 3))])
def test_jacobian_matches_central_differences(state_dim, degrees):
    basis = PolynomialBasis(state_dim, degrees)
    points = np.random.default_rng(0).uniform(-1.5, 1.5, (20, state_dim))
    h = 1e-6
    numeric = np.stack(
        [(basis.values(points + h * e) - basis.values(points - h * e)) / (2 * h) for e in np.eye(state_dim)], axis=-1
    )
    np.testing.assert_allclose(basis.jacobian(points), numeric, rtol=1e-7, atol=1e-8)


def test_all_monomials_of_each_degree_once():
    from math import comb

    basis = PolynomialBasis(3, (2, 4))
    assert basis.size == comb(3 + 1, 2) + comb(3 + 3, 4)
    assert len({tuple(e) for e in basis.exponents}) == basis.size


def test_bad_degrees():
    with pytest.raises(ConfigError, match="basis.degrees"):
        PolynomialBasis(2, (0,))
