"""eq. Vu against the closed form of the Vamvoudakis-Lewis example, independently of the code.

With sigma = [x1^2, x1 x2, x2^2], g_1 = [0, cos 2x1 + 2]', g_2 = [0, sin 4x1^2 + 2]', R_11 = 2,
R_22 = 1, u_i = -1/2 R_ii^-1 g_i' sigma'^T W_ai is, written out by hand,

    u_1 = -1/4 (cos 2x1 + 2) (W_a1[1] x1 + 2 W_a1[2] x2),
    u_2 = -1/2 (sin 4x1^2 + 2) (W_a2[1] x1 + 2 W_a2[2] x2),

and at W* (the config's ideal_weights) the exact Nash policies u_1* = -1/2 (cos 2x1 + 2) x2,
u_2* = -1/2 (sin 4x1^2 + 2) x2. A law with the wrong factor, sign, R or g fails here; the
convergence tests do not see the applied control, and test_agents compares two code paths
that share ``policy_gain``.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from nash_cl_ros.core.runs.agents import PlantAgent, PlayerAgent
from nash_cl_ros.core.config.sections import load_params_file

from support.paths import TWO_PLAYER

W_STAR = np.array([[0.5, 0.0, 1.0], [0.25, 0.0, 0.5]])
ROUND_OFF = 4e-15  # relative to max(1, |u|); measured: at most 2.2e-16 (1 ulp) at these points
POINTS = np.array([[1.0, 1.0], [0.0, 0.0], [-0.7, 0.3], [0.25, -1.9], [1.9, -0.4], [-1.3, -1.1], [0.6, 2.0]])


def _g(x):
    return np.cos(2.0 * x[0]) + 2.0, np.sin(4.0 * x[0] ** 2) + 2.0


def nash_policies(x):
    g1, g2 = _g(x)
    return np.array([-0.5 * g1 * x[1], -0.5 * g2 * x[1]])


def policies_by_hand(x, weights):
    g1, g2 = _g(x)
    return np.array([-0.25 * g1 * (weights[0, 1] * x[0] + 2.0 * weights[0, 2] * x[1]),
                     -0.5 * g2 * (weights[1, 1] * x[0] + 2.0 * weights[1, 2] * x[1])])


def closed_loop(_t, x):
    """x' = f(x) + g_1 u_1* + g_2 u_2*, f of Vamvoudakis & Lewis (2011) typed from the paper."""
    g1, g2 = _g(x)
    u1, u2 = nash_policies(x)
    f = np.array([x[1] - 2.0 * x[0], -0.5 * x[0] - x[1] + 0.25 * x[1] * g1 ** 2 + 0.25 * x[1] * g2 ** 2])
    return f + np.array([0.0, g1 * u1 + g2 * u2])


@pytest.fixture(scope="module")
def config():
    return load_params_file(TWO_PLAYER)


def _players_at(config, game, actor):
    players = [PlayerAgent(config, i, game) for i in range(2)]
    for i, player in enumerate(players):
        player.restore(0, actor[i], np.eye(3), actor[i])
    return players


def test_ideal_weights_of_the_config_are_w_star(config):
    assert np.array_equal(np.array(config.game.ideal_weights), W_STAR)


@pytest.mark.parametrize("weights", ["w_star", "random"])
def test_game_policy_and_player_control_are_eq_vu_in_closed_form(config, weights):
    game = config.game.build()
    actor = W_STAR if weights == "w_star" else np.random.default_rng(3).normal(size=(2, 3))
    players = _players_at(config, game, actor)
    for x in POINTS:
        expected = nash_policies(x) if weights == "w_star" else policies_by_hand(x, actor)
        if weights == "w_star":
            np.testing.assert_allclose(policies_by_hand(x, actor), expected, rtol=1e-15, atol=1e-15)
        scale = max(1.0, np.abs(expected).max())
        from_game = np.concatenate(game.controls(x, actor))
        from_agents = np.concatenate([p.control(x, 0.0) for p in players])
        np.testing.assert_allclose(from_game, expected, rtol=0, atol=ROUND_OFF * scale, err_msg=f"Game.policy at {x}")
        np.testing.assert_allclose(from_agents, expected, rtol=0, atol=ROUND_OFF * scale, err_msg=f"PlayerAgent.control at {x}")


def _euler_closed_loop(config, time_step, duration, reference):
    """The plant node's Euler step with the player nodes' controls at W*, learning off (no
    update: the actor weights stay W*); returns the largest state error along the way."""
    game = config.game.build()
    players = _players_at(config, game, W_STAR)
    plant = PlantAgent(game, config.run.initial_state, time_step)
    error = 0.0
    for k in range(int(round(duration / time_step))):
        x, t = plant.state.copy(), plant.time
        plant.advance([p.control(x, t) for p in players])
        error = max(error, float(np.abs(plant.state - reference((k + 1) * time_step)).max()))
    assert all(np.array_equal(p.actor_weights, W_STAR[i]) for i, p in enumerate(players))
    return error, plant.state


def test_euler_closed_loop_at_w_star_matches_solve_ivp_of_the_analytic_closed_loop(config):
    """Explicit Euler has global error O(h): measured max_t |x_euler - x_ref| = 0.449 h at
    h = 1, 0.5 ms over 2 s (it converges to the reference at first order). Asserted: below
    0.5 h at h = 1 ms, and halving h halves it (ratio 2 +- 5 %). The wrong law moves the
    state by ~1e-1, orders of magnitude beyond that."""
    duration = 2.0
    x0 = np.asarray(config.run.initial_state, dtype=float)
    reference = solve_ivp(closed_loop, (0.0, duration), x0, method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
    assert reference.success
    h = config.run.time_step
    assert h == 1e-3
    coarse, final = _euler_closed_loop(config, h, duration, reference.sol)
    fine, _ = _euler_closed_loop(config, h / 2, duration, reference.sol)
    assert coarse < 0.5 * h, f"Euler at h = {h}: max state error {coarse:.3g} (discretisation bound 0.5 h)"
    assert coarse / fine == pytest.approx(2.0, rel=0.05), f"not first order: {coarse:.3g} at h, {fine:.3g} at h/2"
    assert np.abs(final).max() < 0.05  # the Nash closed loop is stable: the state has decayed from [1, 1]
