"""The vectorised laws against the per-point loop written from the paper term by term."""
import numpy as np
import pytest

from nash_cl_ros.core.learning import naive
from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.core.learning.learner import LearnerGains, LearnerState
from nash_cl_ros.core.runs.assemble import build_learner

from support.paths import THREE_PLAYER_LQ, TWO_PLAYER


def _random_state(rng, N, p, scale=1.0):
    critic = rng.normal(size=(N, p)) * scale
    actor = rng.normal(size=(N, p)) * scale
    root = rng.normal(size=(N, p, p))
    gamma = root @ np.swapaxes(root, 1, 2) + 5.0 * np.eye(p)
    return LearnerState(critic, gamma, actor)


@pytest.mark.parametrize("path", [TWO_PLAYER, THREE_PLAYER_LQ])
def test_vectorised_rates_equal_the_per_point_loop(path):
    config = load_params_file(path)
    game = config.game.build()
    learner = build_learner(config, game)
    points = [s.extrapolation.build(game.state_dim) for s in config.players]
    gains = [s.gains for s in config.players]
    rng = np.random.default_rng(7)
    for _ in range(3):
        state = _random_state(rng, game.num_players, game.basis_size)
        x = rng.uniform(-1.5, 1.5, game.state_dim)
        rate = learner.evaluate(x, state, state.actor).rate
        expected = naive.rates(game, gains, points, x, state.critic, state.gamma, state.actor)
        for got, want in zip((rate.critic, rate.gamma, rate.actor), expected):
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())


def test_one_player_subset_equals_its_row_of_the_joint_learner():
    config = load_params_file(TWO_PLAYER)
    game = config.game.build()
    joint = build_learner(config, game)
    single = build_learner(config, game, [1])
    state = _random_state(np.random.default_rng(3), 2, game.basis_size)
    x = np.array([0.4, -0.7])
    joint_rate = joint.evaluate(x, state, state.actor).rate
    own = LearnerState(state.critic[1:], state.gamma[1:], state.actor[1:])
    single_rate = single.evaluate(x, own, state.actor).rate
    np.testing.assert_allclose(single_rate.critic, joint_rate.critic[1:], rtol=1e-12)
    np.testing.assert_allclose(single_rate.actor, joint_rate.actor[1:], rtol=1e-12)
    np.testing.assert_allclose(single_rate.gamma, joint_rate.gamma[1:], rtol=1e-12)


def test_gamma_freezes_above_the_saturation_bound():
    config = load_params_file(TWO_PLAYER)
    game = config.game.build()
    learner = build_learner(config, game)
    p = game.basis_size
    gamma_max = config.players[0].gains.gamma_max
    state = LearnerState(np.ones((2, p)), np.stack([1.01 * gamma_max * np.eye(p), 0.5 * gamma_max * np.eye(p)]), np.ones((2, p)))
    rate = learner.evaluate(np.array([0.5, 0.5]), state, state.actor).rate
    assert np.all(rate.gamma[0] == 0.0)
    assert np.any(rate.gamma[1] != 0.0)


def test_assumption1_matches_a_direct_eigenvalue_computation():
    config = load_params_file(TWO_PLAYER)
    game = config.game.build()
    learner = build_learner(config, game)
    state = _random_state(np.random.default_rng(11), 2, game.basis_size, scale=0.3)
    evaluation = learner.evaluate(np.array([1.0, 1.0]), state, state.actor)
    cx, rank = learner.assumption1(evaluation)
    points = config.players[0].extrapolation.build(2)
    for i in range(2):
        gram = np.zeros((3, 3))
        for point in points:
            omega, _, _ = naive._omega_delta(game, i, point, state.critic[i], state.actor)
            rho = 1.0 + config.players[i].gains.nu * omega @ state.gamma[i] @ omega
            gram += np.outer(omega, omega) / rho
        assert cx[i] == pytest.approx(np.linalg.eigvalsh(gram)[0] / len(points), rel=1e-9)
        assert rank[i] == 3


@pytest.mark.parametrize("count", [1, 2, 3])
def test_too_few_extrapolation_points_are_rank_deficient(count):
    """M < p points span at most M directions of omega: rank M, c_x zero to round-off; M = p
    generic points: full rank, c_x the smallest eigenvalue, as computed directly. (With no
    points at all c_x = 0 and rank 0 hold by construction and are not worth a test.)"""
    from dataclasses import replace

    from nash_cl_ros.core.config.sections import ExtrapolationSpec

    config = load_params_file(TWO_PLAYER)
    points = np.array([[0.9, -0.4], [-1.2, 0.7], [0.3, 1.6]])[:count]
    spec = ExtrapolationSpec(kind="list", points=tuple(points.ravel()))
    config = replace(config, players=tuple(replace(p, extrapolation=spec) for p in config.players))
    game = config.game.build()
    learner = build_learner(config, game)
    state = _random_state(np.random.default_rng(5), 2, game.basis_size, scale=0.3)
    cx, rank = learner.assumption1(learner.evaluate(np.array([1.0, 1.0]), state, state.actor))
    for i in range(2):
        gram = np.zeros((3, 3))
        for point in points:
            omega, _, _ = naive._omega_delta(game, i, point, state.critic[i], state.actor)
            gram += np.outer(omega, omega) / (1.0 + config.players[i].gains.nu * omega @ state.gamma[i] @ omega)
        eigenvalues = np.linalg.eigvalsh(gram)
        assert rank[i] == count
        if count < 3:
            assert abs(cx[i]) <= 1e-12 * eigenvalues[-1]
        else:
            assert cx[i] == pytest.approx(eigenvalues[0] / count, rel=1e-9) and cx[i] > 1e-6 * eigenvalues[-1]


def test_set_gains_is_validated_and_applied_whole():
    config = load_params_file(TWO_PLAYER)
    game = config.game.build()
    learner = build_learner(config, game)
    before = learner.slot_weights.copy()
    bad = LearnerGains(eta_c1=-1.0, eta_c2=1.0, eta_a1=1.0, eta_a2=0.1, beta=1.0, nu=0.01, gamma_max=100.0)
    with pytest.raises(ConfigError, match="eta_c1"):
        learner.set_gains(0, bad)
    np.testing.assert_array_equal(learner.slot_weights, before)
    good = LearnerGains(eta_c1=2.0, eta_c2=5.0, eta_a1=1.0, eta_a2=0.1, beta=1.0, nu=0.01, gamma_max=100.0)
    learner.set_gains(0, good)
    assert learner.slot_weights[0, 0] == 2.0
    assert learner.slot_weights[0, 1] == pytest.approx(5.0 / 25)
    assert learner.gamma_max[0] == 100.0


def test_saturation_follows_gamma_when_it_changes_and_uses_the_spectral_norm():
    # The indicator is remembered for an unchanged Gamma: it must still follow every change.
    config = load_params_file(TWO_PLAYER)
    game = config.game.build()
    learner = build_learner(config, game)
    p = game.basis_size
    bound = config.players[0].gains.gamma_max
    x, ones = np.array([0.5, 0.5]), np.ones((2, p))
    saturated = 1.01 * bound * np.eye(p)
    # Frobenius norm above the bound, spectral norm (what the law uses) below it.
    wide = 0.9 * bound * np.eye(p)
    assert np.linalg.norm(wide) > bound > np.linalg.eigvalsh(wide)[-1]
    sequence = [
        ((saturated, saturated), (True, True)),
        ((saturated, saturated), (True, True)),
        ((wide, saturated), (False, True)),
        ((saturated, saturated), (True, True)),
        ((saturated, wide), (True, False)),
        ((0.5 * bound * np.eye(p), 0.5 * bound * np.eye(p)), (False, False)),
    ]
    for gammas, frozen in sequence:
        rate = learner.evaluate(x, LearnerState(ones, np.stack(gammas), ones), ones).rate
        assert [bool(np.all(r == 0.0)) for r in rate.gamma] == list(frozen)


@pytest.mark.parametrize("path", [TWO_PLAYER, THREE_PLAYER_LQ])
def test_single_point_fast_path_equals_the_batch_path(path):
    game = load_params_file(path).game.build()
    x = np.random.default_rng(5).uniform(-1.5, 1.5, game.state_dim)
    single = game.point_terms(x[None])
    batch = game.point_terms(np.stack([x, -x]))  # M = 2 goes through drift() and input_matrices()
    for name in ("drift", "g", "jacobians", "half_gain", "policy_gain", "sigma_g"):
        np.testing.assert_allclose(getattr(single, name)[0], getattr(batch, name)[0], rtol=1e-14, atol=1e-15, err_msg=name)
