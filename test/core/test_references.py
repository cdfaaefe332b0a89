"""The exact references themselves, checked against independent solutions."""
import numpy as np
import pytest
from scipy import linalg

from nash_cl_ros.core.games.basis import PolynomialBasis
from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.games.game import Game
from nash_cl_ros.core.games.models import LinearModel
from nash_cl_ros.core.analysis.references import (
    hj_residual,
    ideal_weights,
    quadratic_weights,
    riccati_residuals,
    solve_coupled_riccati,
)

from support.paths import THREE_PLAYER_LQ, TWO_PLAYER


def test_one_player_riccati_equals_scipys_care():
    A = np.array([[-1.0, 2.0], [0.0, -3.0]])
    B = [np.array([[0.0], [1.0]])]
    Q = [np.diag([3.0, 1.0])]
    R = [[np.array([[0.5]])]]
    solution = solve_coupled_riccati(A, B, Q, R)
    np.testing.assert_allclose(solution.P[0], linalg.solve_continuous_are(A, B[0], Q[0], R[0][0]), rtol=1e-10)


def test_three_player_solution_has_tiny_residual_and_a_hurwitz_closed_loop():
    config = load_params_file(THREE_PLAYER_LQ)
    game = config.game.build()
    solution = solve_coupled_riccati(game.model.A, game.model.B, game.state_costs, game.input_costs)
    assert solution.residual < 1e-12
    assert np.linalg.eigvals(solution.closed_loop).real.max() < 0
    for P in solution.P:
        assert np.linalg.eigvalsh(P).min() > 0
    # A perturbed solution is visibly not one.
    perturbed = [P * 1.01 for P in solution.P]
    assert max(np.abs(r).max() for r in riccati_residuals(game.model.A, game.model.B, game.state_costs, game.input_costs, perturbed)) > 1e-3


def test_riccati_weights_solve_the_hj_equations_of_the_lq_game():
    config = load_params_file(THREE_PLAYER_LQ)
    game = config.game.build()
    weights = np.array(ideal_weights(config.game, game))
    points = np.random.default_rng(0).uniform(-2, 2, (200, 3))
    assert np.abs(hj_residual(game, weights, points)).max() < 1e-10
    assert np.abs(hj_residual(game, 1.05 * weights, points)).max() > 1e-2


def test_vamvoudakis_lewis_value_functions_solve_the_hj_equations():
    config = load_params_file(TWO_PLAYER)
    game = config.game.build()
    weights = np.array(ideal_weights(config.game, game))
    np.testing.assert_allclose(weights, [[0.5, 0.0, 1.0], [0.25, 0.0, 0.5]])
    points = np.random.default_rng(1).uniform(-3, 3, (500, 2))
    assert np.abs(hj_residual(game, weights, points)).max() < 1e-12
    assert np.abs(hj_residual(game, weights + [[0.0, 0.05, 0.0], [0.0, 0.0, 0.0]], points)).max() > 1e-2


def test_quadratic_weights_reproduce_the_quadratic_form():
    basis = PolynomialBasis(3, (2,))
    root = np.random.default_rng(2).normal(size=(3, 3))
    P = root @ root.T
    x = np.random.default_rng(3).normal(size=(10, 3))
    np.testing.assert_allclose(basis.values(x) @ quadratic_weights(P, basis.exponents), np.einsum("mi,ij,mj->m", x, P, x), rtol=1e-12)


def test_hj_residual_of_a_linear_game_matches_the_riccati_residual_form():
    A = np.array([[-1.0, 0.3], [0.2, -2.0]])
    B = [np.array([[1.0], [0.0]]), np.array([[0.0], [1.0]])]
    Q = [np.eye(2), 2 * np.eye(2)]
    R = [[np.eye(1), 0.5 * np.eye(1)], [0.3 * np.eye(1), np.eye(1)]]
    game = Game(LinearModel(A, B), Q, R, [PolynomialBasis(2, (2,)) for _ in range(2)])
    P = [np.array([[1.0, 0.2], [0.2, 0.5]]), np.array([[0.7, -0.1], [-0.1, 0.9]])]
    weights = np.array([quadratic_weights(p, game.bases[0].exponents) for p in P])
    x = np.random.default_rng(4).normal(size=(7, 2))
    residual = riccati_residuals(A, B, Q, R, P)
    expected = np.stack([np.einsum("mi,ij,mj->m", x, r, x) for r in residual], axis=1)
    np.testing.assert_allclose(hj_residual(game, weights, x), expected, rtol=1e-10, atol=1e-12)


def _unstable_three_player(tmp_path, shift=1.3):
    """config/three_player_lq.yaml with A + shift I: largest real eigenvalue +0.56, while the
    initial actor weights (u_i = -x_i) still stabilise it."""
    import yaml

    document = yaml.safe_load(THREE_PLAYER_LQ.read_text())
    game = document["/**"]["ros__parameters"]["game"]
    A = np.array(game["A"]).reshape(3, 3) + shift * np.eye(3)
    game["A"] = A.ravel().tolist()
    path = tmp_path / "three_player_lq_unstable.yaml"
    path.write_text(yaml.safe_dump(document))
    return path, A


def test_an_open_loop_unstable_game_has_a_stabilising_nash_solution(tmp_path):
    _, A = _unstable_three_player(tmp_path)
    assert np.linalg.eigvals(A).real.max() >= 0.3
    config = load_params_file(THREE_PLAYER_LQ)
    game = config.game.build()
    solution = solve_coupled_riccati(A, game.model.B, game.state_costs, game.input_costs)
    assert solution.residual < 1e-10
    assert np.linalg.eigvals(solution.closed_loop).real.max() < 0
    assert all(np.linalg.eigvalsh(P).min() > 0 for P in solution.P)


def test_one_unstable_player_riccati_equals_scipys_care():
    A = np.array([[0.5, 1.0], [0.0, 0.3]])
    B, Q, R = np.array([[0.0], [1.0]]), np.eye(2), np.array([[1.0]])
    solution = solve_coupled_riccati(A, [B], [Q], [[R]])
    assert np.allclose(solution.P[0], linalg.solve_continuous_are(A, B, Q, R), atol=1e-10)


def test_a_game_with_no_stabilising_solution_runs_without_ideal_weights(tmp_path):
    import yaml

    document = yaml.safe_load(THREE_PLAYER_LQ.read_text())
    game = document["/**"]["ros__parameters"]["game"]
    game["A"] = [1.0, 0, 0, 0, -1.0, 0, 0, 0, -1.0]  # x1 unstable ...
    game["player_1"]["B"] = [0.0, 1.0, 0.0]  # ... and no input reaches it
    game["player_3"]["B"] = [0.0, 0.0, 1.0]
    path = tmp_path / "uncontrollable.yaml"
    path.write_text(yaml.safe_dump(document))
    config = load_params_file(path)
    with pytest.warns(RuntimeWarning, match="no ideal weights"):
        assert ideal_weights(config.game, config.game.build()) == [None, None, None]
