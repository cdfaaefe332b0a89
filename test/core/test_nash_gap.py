"""eps-Nash gap: costs against Lyapunov, numerical best responses against Riccati, the known
equilibrium of the two-player example, perturbed and learned policies."""
import numpy as np
import pytest
from scipy import linalg

from support.paths import THREE_PLAYER_LQ, TWO_PLAYER
from nash_cl_ros.core.games.basis import PolynomialBasis
from nash_cl_ros.core.analysis.best_response import ShootingSettings, _ShootingBatch, riccati_best_response
from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.core.games.game import Game
from nash_cl_ros.core.games.models import LinearModel
from nash_cl_ros.core.analysis.nash_gap import NashGapSettings, evaluation_states, nash_gap
from nash_cl_ros.core.analysis.policy_cost import ClosedLoop, policy_costs
from nash_cl_ros.core.analysis.references import ideal_weights, quadratic_weights, solve_coupled_riccati
from nash_cl_ros.core.runs.simulator import Simulator


@pytest.fixture(scope="module")
def two_player():
    config = load_params_file(TWO_PLAYER)
    game = config.game.build()
    return config, game, np.array(ideal_weights(config.game, game))


@pytest.fixture(scope="module")
def three_player():
    config = load_params_file(THREE_PLAYER_LQ)
    return config, config.game.build()


def quadratic_form(weights, exponents):
    """P with x'Px = W' sigma(x) for a degree-2 monomial basis (the inverse of quadratic_weights)."""
    n = exponents.shape[1]
    P = np.zeros((n, n))
    for w, e in zip(weights, exponents):
        a, b = (np.flatnonzero(e)[0],) * 2 if e.max() == 2 else np.flatnonzero(e)
        P[a, b] += w if a == b else 0.5 * w
        P[b, a] = P[a, b]
    return P


def random_four_player_game(seed=4):
    """n = 4, players with inputs (2, 1, 1, 1), Hurwitz A, nonzero cross weights R_ij."""
    rng = np.random.default_rng(seed)
    n, dims = 4, (2, 1, 1, 1)
    A = rng.normal(size=(n, n))
    A -= (np.linalg.eigvals(A).real.max() + 1.0) * np.eye(n)
    B = [rng.normal(size=(n, m)) for m in dims]
    Q = []
    for _ in dims:
        L = rng.normal(size=(n, n))
        Q.append(L @ L.T / n + 0.2 * np.eye(n))
    R = []
    for i in range(len(dims)):
        row = []
        for j, m in enumerate(dims):
            L = rng.normal(size=(m, m))
            row.append(L @ L.T + (1.0 if i == j else 0.3) * np.eye(m))
        R.append(row)
    return Game(LinearModel(A, B), Q, R, [PolynomialBasis(n, (2,)) for _ in dims], name="random_four_player")


def test_closed_loop_controls_are_the_games_policy(two_player, three_player):
    for game, weights in ((two_player[1], two_player[2] * 1.3), (three_player[1], np.arange(18.0).reshape(3, 6) / 10)):
        points = np.random.default_rng(1).uniform(-2, 2, size=(5, game.state_dim))
        closed_loop = ClosedLoop(game, weights)
        for x, u in zip(points, closed_loop.controls(points)):
            expected = game.controls(x, weights)  # eq. Vu by Game.policy
            for i, m in enumerate(game.input_dims):
                np.testing.assert_allclose(u[i, :m], expected[i], rtol=1e-13, atol=1e-14)


def central_difference(function, points, step=1e-6):
    """d function / d x_l, stacked last, by central differences at each point."""
    n = points.shape[1]
    return np.stack([(function(points + step * e) - function(points - step * e)) / (2 * step) for e in np.eye(n)], axis=-1)


class ModelWithoutJacobians:
    """The two-player model seen through the minimal model interface (a user model)."""

    def __init__(self, model):
        self.model, self.state_dim, self.input_dims = model, model.state_dim, model.input_dims

    def drift(self, points):
        return self.model.drift(points)

    def input_matrices(self, points):
        return self.model.input_matrices(points)


def test_the_derivatives_of_the_shooting_method(two_player, three_player):
    rng = np.random.default_rng(2)
    basis = PolynomialBasis(3, (2, 4))
    points = rng.uniform(-1.5, 1.5, size=(4, 3))
    np.testing.assert_allclose(basis.hessian(points), central_difference(basis.jacobian, points), atol=1e-7)
    _, game, ideal = two_player
    points = rng.uniform(-2, 2, size=(5, 2))
    model = game.model
    np.testing.assert_allclose(model.drift_jacobian(points), central_difference(model.drift, points), atol=1e-7)
    for j in range(2):
        np.testing.assert_allclose(
            model.input_jacobians(points)[j], central_difference(lambda x: model.input_matrices(x)[j], points), atol=1e-7
        )
    together = model.with_jacobians(points)  # the four in one call, value for value
    separate = (model.drift(points), model.input_matrices(points), model.drift_jacobian(points), model.input_jacobians(points))
    for one, other in zip(together, separate):
        for a, b in zip(one if isinstance(one, list) else [one], other if isinstance(other, list) else [other]):
            np.testing.assert_array_equal(a, b)
    closed_loop = ClosedLoop(game, ideal * [[1.3], [0.7]])
    _, _, u, f_x, g_x, u_x = closed_loop.with_jacobians(points)
    np.testing.assert_allclose(u, closed_loop.controls(points), rtol=1e-14)
    np.testing.assert_allclose(u_x, central_difference(closed_loop.controls, points), atol=1e-7)
    # A model with no Jacobians of its own: central differences of drift and input matrices.
    user = Game(ModelWithoutJacobians(model), game.state_costs, game.input_costs, game.bases)
    _, _, _, f_x_user, g_x_user, u_x_user = ClosedLoop(user, ideal * [[1.3], [0.7]]).with_jacobians(points)
    for analytic, differenced in ((f_x, f_x_user), (g_x, g_x_user), (u_x, u_x_user)):
        np.testing.assert_allclose(differenced, analytic, atol=1e-7)
    config, lq = three_player
    points = rng.uniform(-1, 1, size=(3, 3))
    np.testing.assert_array_equal(lq.model.drift_jacobian(points), np.broadcast_to(lq.model.A, (3, 3, 3)))


def test_cost_of_linear_policies_is_the_lyapunov_value(three_player):
    config, game = three_player
    weights = np.array([p.actor_initial for p in config.players]) * [[1.0], [0.8], [1.3]]
    states = np.array([config.run.initial_state, [0.5, 0.5, -1.0]])
    # Reference: u_j = -R_jj^-1 B_j' P_j x with x'P_j x = W_aj' sigma (eq. Vu), cost by a Lyapunov equation.
    A, B = game.model.A, game.model.B
    K = [np.linalg.solve(game.input_costs[j][j], B[j].T @ quadratic_form(weights[j], game.bases[j].exponents)) for j in range(3)]
    closed = A - sum(b @ k for b, k in zip(B, K))
    costs = policy_costs(ClosedLoop(game, weights), states)
    for i in range(3):
        q = game.state_costs[i] + sum(K[j].T @ game.input_costs[i][j] @ K[j] for j in range(3))
        P = linalg.solve_continuous_lyapunov(closed.T, -q)
        np.testing.assert_allclose(costs.costs[:, i], np.einsum("mn,nl,ml->m", states, P, states), rtol=1e-9)
    assert np.all(costs.tail <= 1e-10 * costs.costs) and costs.final_state_norm.max() < 1e-4


def test_shooting_gradient_is_the_derivative_of_the_discrete_cost(two_player):
    _, game, ideal = two_player
    closed_loop = ClosedLoop(game, ideal * [[1.3], [0.9]])
    states = np.array([[1.0, 1.0], [-0.5, 1.5]])
    costs = policy_costs(closed_loop, states)
    batch = _ShootingBatch(closed_loop, states, costs.local_values)
    h, rng = costs.horizon / 30, np.random.default_rng(3)
    deviation = 0.3 * rng.normal(size=(4, 31, 1))
    _, gradient = batch.cost_and_gradient(deviation, h)
    for _ in range(3):
        direction = rng.normal(size=deviation.shape)
        step = 1e-5
        plus = batch.cost_and_gradient(deviation + step * direction, h)[0].sum()
        minus = batch.cost_and_gradient(deviation - step * direction, h)[0].sum()
        assert abs((plus - minus) / (2 * step) - (gradient * direction).sum()) < 1e-8 * abs((gradient * direction).sum())


def test_the_lq_shooting_stage_is_the_general_one(three_player):
    """An LQ game's shooting stage from fixed matrices (A_cl, Q~_i, K_i) against the general one
    from the closed loop's Jacobians, for every player at once."""
    config, game = three_player
    weights = np.array([p.actor_initial for p in config.players]) * [[1.0], [0.8], [1.3]]
    closed_loop = ClosedLoop(game, weights)
    states = np.array([config.run.initial_state, [0.5, 0.5, -1.0]])
    batch = _ShootingBatch(closed_loop, states, closed_loop.local_values()[0])
    assert batch._linear is not None
    rng = np.random.default_rng(6)
    x, v = rng.normal(size=(6, 3)), rng.normal(size=(6, batch.m))
    for fixed, general in zip(batch._linear_stage(x, v), batch._general_stage(x, v)):
        np.testing.assert_allclose(fixed, general, rtol=1e-12, atol=1e-12 * np.abs(general).max())


def check_numerical_against_riccati(game, weights, states):
    gap = nash_gap(game, weights, states)
    assert gap.converged
    for p in gap.players:
        assert p.method == "riccati"
        assert p.epsilon > 1e-4 * p.cost  # the policies are not Nash: a gap worth measuring
        assert abs(p.epsilon_numerical - p.epsilon) <= 1e-3 * p.epsilon, p
        assert p.tolerance <= 1e-5 * p.cost
    return gap


def test_three_player_lq_numerical_best_response_is_the_riccati_one(three_player):
    config, game = three_player
    weights = np.array([p.actor_initial for p in config.players])
    check_numerical_against_riccati(game, weights, [config.run.initial_state])


@pytest.mark.slow
def test_random_four_player_lq_numerical_best_response_is_the_riccati_one():
    game = random_four_player_game()
    nash = solve_coupled_riccati(game.model.A, game.model.B, game.state_costs, game.input_costs)
    rng = np.random.default_rng(5)
    weights = []
    for P, basis in zip(nash.P, game.bases):
        S = rng.normal(size=P.shape)
        weights.append(quadratic_weights(P + 0.3 * np.abs(P).max() * (S + S.T) / 2, basis.exponents))
    weights = np.array(weights)
    states = np.array([[1.0, -0.5, 0.5, 1.0]])
    check_numerical_against_riccati(game, weights, states)
    # At the coupled-Riccati (feedback-Nash) weights nobody gains by one CARE either.
    exact = np.array([quadratic_weights(P, b.exponents) for P, b in zip(nash.P, game.bases)])
    closed_loop = ClosedLoop(game, exact)
    costs = policy_costs(closed_loop, states).costs[0]
    for i in range(4):
        assert abs(costs[i] - riccati_best_response(closed_loop, i, states)[0]) <= 1e-8 * costs[i]


def test_the_two_player_equilibrium_has_no_gap(two_player):
    config, game, ideal = two_player
    states = np.array([config.run.initial_state, [-1.0, 0.5]])
    gap = nash_gap(game, ideal, states)
    # J_i* = V_i*(x0) = W_i*' sigma(x0) (eq. Vi), averaged over the states.
    values = game.values(states, ideal).mean(axis=0)
    for p, value in zip(gap.players, values):
        assert p.method == "numerical"
        assert abs(p.cost - value) <= 1e-8 * value
        assert abs(p.relative_epsilon) <= 1e-4, p
        assert p.tolerance <= 1e-5 * p.cost


@pytest.mark.slow
def test_the_gap_of_player_1_grows_with_its_actor_error(two_player):
    config, game, ideal = two_player
    gaps = []
    # eps_1 is 1e-3 .. 3e-2 of J_1 here: a grid tolerance of 1e-4 J_i resolves it (asserted below).
    settings = NashGapSettings(shooting=ShootingSettings(relative_tolerance=1e-4))
    for scale in (1.1, 1.2, 1.5):
        weights = ideal.copy()
        weights[0] *= scale  # player 2 keeps W_2*
        gaps.append(nash_gap(game, weights, [config.run.initial_state], settings).players)
    eps_1 = [p[0].epsilon for p in gaps]
    assert 0 < eps_1[0] < eps_1[1] < eps_1[2], eps_1
    for first, second in gaps:
        assert first.tolerance < 0.05 * first.epsilon and first.epsilon_numerical == first.epsilon
        # Player 2's W_2* is no longer its best response once the closed loop changed: its eps_2
        # is reported, and smaller than player 1's.
        assert np.isfinite(second.epsilon) and -second.tolerance <= second.epsilon < first.epsilon


@pytest.mark.slow
def test_learned_weights_are_close_to_nash_and_the_initial_ones_are_not(two_player):
    config, game, _ = two_player
    learned = Simulator(config).run().final_learner.actor
    initial = np.array([p.actor_initial for p in config.players])
    states = [config.run.initial_state]
    learned_gap = nash_gap(game, learned, states).players
    # The initial policies' gap is large: a coarser grid (and tolerance) is enough to see it.
    coarse = NashGapSettings(shooting=ShootingSettings(relative_tolerance=1e-3, step_times_rate=1.0))
    initial_gap = nash_gap(game, initial, states, coarse).players
    for after, before in zip(learned_gap, initial_gap):
        assert 0 <= after.relative_epsilon < 1e-3, after
        assert before.epsilon > 100 * after.epsilon and before.tolerance < 0.01 * before.epsilon, (before, after)


def test_evaluation_states(two_player):
    config = two_player[0]
    box = config.players[0].extrapolation
    grid = evaluation_states("grid", config.run.initial_state, box.low, box.high)
    assert grid.shape == (8, 2) and np.all(np.linalg.norm(grid, axis=1) > 0)
    samples = evaluation_states("random:5", config.run.initial_state, box.low, box.high)
    assert samples.shape == (5, 2) and np.all((samples >= -2) & (samples <= 2))
    np.testing.assert_array_equal(samples, evaluation_states("random:5", config.run.initial_state, box.low, box.high))
    np.testing.assert_array_equal(evaluation_states("run", config.run.initial_state), [[1.0, 1.0]])
    for bad, message in (("random:0", "positive integer"), ("line", "must be one of"), ("grid", "extrapolation box")):
        with pytest.raises(ConfigError, match=message):
            evaluation_states(bad, config.run.initial_state, *((None, None) if bad == "grid" else (box.low, box.high)))


def test_unstable_policies_are_refused(two_player):
    _, game, ideal = two_player
    with pytest.raises(ConfigError, match="not asymptotically stable"):
        nash_gap(game, -ideal, [[1.0, 1.0]])
