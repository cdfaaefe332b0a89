"""The compiled laws (core.learning.kernels, core.learning.identifier_kernels) against
independent references: the per-point loop of the paper's laws (core/learning/naive.py) on the
arm's game, f known and identified; the policy a player node sends against the one the laws
use and simulate applies, bit for bit; the identifier's auto gain against numpy's inverse; and
a machine without numba told so in one line."""
import os
import subprocess
import sys

import numpy as np
import pytest

from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.learning import identifier_kernels, naive
from nash_cl_ros.core.learning.identifier import AUTO_REGULARISATION
from nash_cl_ros.core.learning.learner import Learner, LearnerState

from support.paths import ARM, ROOT, TWO_PLAYER


def _random_state(rng, N, p):
    root = rng.normal(size=(N, p, p))
    gamma = root @ np.swapaxes(root, 1, 2) + 5.0 * np.eye(p)
    return LearnerState(rng.normal(size=(N, p)), gamma, rng.normal(size=(N, p)))


def _relative(got, want):
    return np.abs(got - want).max() / max(np.abs(want).max(), 1e-300)


@pytest.mark.parametrize("identified", [False, True])
def test_the_arms_laws_equal_the_per_point_loop_to_1e12(identified):
    config = load_params_file(ARM)
    game = config.game.build()
    points = [s.extrapolation.build(game.state_dim) for s in config.players]
    gains = [s.gains for s in config.players]
    learner = Learner(game, range(game.num_players), gains, points, identified=[identified] * game.num_players)
    rng = np.random.default_rng(11)
    q = game.model.drift_regressor(np.zeros((1, game.state_dim))).shape[-1]
    for _ in range(3):
        state = _random_state(rng, game.num_players, game.basis_size)
        x = rng.uniform(-0.5, 0.5, game.state_dim)
        theta = rng.normal(size=(game.num_players, q)) if identified else None
        rate = learner.evaluate(x, state, state.actor, theta=theta).rate
        expected = naive.rates(game, gains, points, x, state.critic, state.gamma, state.actor,
                               theta=None if theta is None else list(theta))
        for got, want in zip((rate.critic, rate.gamma, rate.actor), expected):
            assert _relative(got, want) < 1e-12


def test_a_players_control_is_the_bits_of_the_laws_policy_and_the_closed_form():
    config = load_params_file(ARM)
    game = config.game.build()
    learner = Learner(game, range(game.num_players), [s.gains for s in config.players],
                      [s.extrapolation.build(game.state_dim) for s in config.players])
    state = _random_state(np.random.default_rng(5), game.num_players, game.basis_size)
    x = np.array([0.1, -0.2, 0.3, 0.05])
    evaluation = learner.evaluate(x, state, state.actor)
    g = learner.trajectory_point(x)[1]
    for i in range(game.num_players):
        alone = learner.policy(x, g, state.actor[i : i + 1], np.array([i]))
        assert alone.tobytes() == evaluation.controls[i : i + 1].tobytes()  # what lockstep's equality rests on
    closed_form = game.policy(game.point_terms(x[None]), state.actor)  # u_i = -1/2 R_ii^-1 g_i' sigma_i'^T W_ai
    assert _relative(evaluation.controls, closed_form) < 1e-12


def test_the_auto_gains_step_equals_numpys_inverse():
    rng = np.random.default_rng(2)
    q, h, rate = 16, 1e-3, 50.0
    rows = rng.normal(size=(40, q))
    total = rows.T @ rows
    total_target = rng.normal(size=q)
    step_matrix, step_vector, vector = np.empty((q, q)), np.empty(q), np.ones(q)
    scratch = (np.empty((q, q)), np.empty((q, q + 1)))
    eigenvalues = np.linalg.eigvalsh(total)
    estimates = [identifier_kernels.auto_step(total, total_target, AUTO_REGULARISATION, rate, h, vector, step_matrix,
                                              step_vector, *scratch) for _ in range(40)]  # as over 40 samples
    # the power iteration's Rayleigh quotient: below lambda_max, and there once warm
    assert all(top <= eigenvalues[-1] * (1 + 1e-12) for top in estimates)
    assert abs(estimates[-1] - eigenvalues[-1]) <= 1e-9 * eigenvalues[-1]
    gamma = np.linalg.inv(total + AUTO_REGULARISATION * estimates[-1] * np.eye(q))
    assert _relative(step_matrix, np.eye(q) - h * rate * gamma @ total) < 1e-12
    assert _relative(step_vector, h * rate * gamma @ total_target) < 1e-12


def test_without_numba_simulate_says_so_in_one_line(tmp_path):
    # a numba that cannot be imported, as on a machine that never installed it
    (tmp_path / "numba.py").write_text("raise ImportError('No module named numba')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    result = subprocess.run([sys.executable, "-m", "nash_cl_ros", "simulate", "--config", str(TWO_PLAYER)],
                            capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "numba" in lines[0] and "is not installed" in lines[0], result.stderr
    assert "Traceback" not in result.stderr
