"""The default game's claims, the baseline without extrapolation, the LQ game, and a second integrator."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.learning.learner import LearnerState
from nash_cl_ros.core.analysis.references import ideal_weights
from nash_cl_ros.core.runs.simulator import Simulator, initial_learner_state

from support.paths import THREE_PLAYER_LQ, TWO_PLAYER

W_STAR = np.array([[0.5, 0.0, 1.0], [0.25, 0.0, 0.5]])  # Vamvoudakis & Lewis (2011)


@pytest.fixture(scope="module")
def default_run():
    return Simulator(load_params_file(TWO_PLAYER)).run(record_every=10)


def _error_at(trajectory, weights, t):
    index = int(np.argmin(np.abs(trajectory.time - t)))
    assert trajectory.time[index] == pytest.approx(t)
    return np.abs(weights[index] - W_STAR).max()


def test_default_game_learns_the_nash_weights_without_exploration(default_run):
    assert default_run.steps == 10_000
    assert np.abs(default_run.final_learner.critic - W_STAR).max() < 1e-3
    assert np.abs(default_run.final_learner.actor - W_STAR).max() < 3e-2
    assert _error_at(default_run, default_run.critic, 1.5) < 1e-2
    # Assumption 1 holds along the run: full rank, c_x bounded away from zero.
    assert np.all(default_run.rank == 3)
    assert default_run.cx.min() > 1e-4
    assert np.abs(default_run.final_state).max() < 1e-6


def test_without_extrapolation_the_same_run_does_not_get_there(default_run):
    baseline = Simulator(load_params_file(TWO_PLAYER).without_extrapolation()).run(record_every=10)
    assert np.abs(baseline.final_learner.critic - W_STAR).max() > 1e-2
    assert _error_at(baseline, baseline.critic, 1.5) > 1e-2


def test_three_player_lq_critics_match_the_riccati_solution():
    config = load_params_file(THREE_PLAYER_LQ)
    simulator = Simulator(config)
    trajectory = simulator.run(record_every=1000)
    ideal = ideal_weights(config.game, simulator.game)
    for i in range(3):
        error = np.linalg.norm(trajectory.final_learner.critic[i] - ideal[i]) / np.linalg.norm(ideal[i])
        # measured 8.9e-5, 3.1e-5, 6.9e-5 for players 1-3 (deterministic); 3e-4 leaves a 3.4x margin
        # and fails a regression of 100x (the README claims about 1e-4)
        assert error <= 3e-4, f"player {i + 1}: relative critic error {error:.3g}"


def test_rk4_agrees_with_an_adaptive_scipy_integrator_of_the_joint_ode():
    """Before Gamma saturates the joint ODE is smooth: RK4 at 1 ms must match solve_ivp tightly."""
    config = load_params_file(TWO_PLAYER, {"integrator": "rk4"})
    simulator = Simulator(config)
    duration = 0.2
    trajectory = simulator.run(duration=duration, record_every=1)
    assert trajectory.gamma_norm.max() < config.players[0].gains.gamma_max  # no switching in this window
    N, p, n = 2, 3, 2
    initial = initial_learner_state(config)

    def pack(x, s):
        return np.concatenate([x, s.critic.ravel(), s.gamma.ravel(), s.actor.ravel()])

    def unpack(z):
        x, rest = z[:n], z[n:]
        critic, rest = rest[: N * p].reshape(N, p), rest[N * p :]
        gamma, actor = rest[: N * p * p].reshape(N, p, p), rest[N * p * p :].reshape(N, p)
        return x, LearnerState(critic, gamma, actor)

    def rhs(t, z):
        x, s = unpack(z)
        xdot, evaluation, _ = simulator.derivatives(t, x, s)
        return pack(xdot, evaluation.rate)

    reference = solve_ivp(rhs, (0.0, duration), pack(np.array(config.run.initial_state), initial), method="DOP853", rtol=1e-12, atol=1e-12)
    x_ref, s_ref = unpack(reference.y[:, -1])
    np.testing.assert_allclose(trajectory.final_state, x_ref, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(trajectory.final_learner.critic, s_ref.critic, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(trajectory.final_learner.actor, s_ref.actor, rtol=1e-6, atol=1e-9)
    # Euler at the same step is first order: visibly further away, but converging to the same solution.
    euler = Simulator(load_params_file(TWO_PLAYER)).run(duration=duration)
    euler_error = np.abs(euler.final_learner.critic - s_ref.critic).max()
    rk4_error = np.abs(trajectory.final_learner.critic - s_ref.critic).max()
    assert rk4_error < 1e-3 * euler_error


def test_simulation_is_deterministic_across_processes(tmp_path):
    """simulate --json in a second process (another hash seed) gives this process's result bit
    for bit (JSON floats round-trip exactly)."""
    import json
    import os
    import subprocess
    import sys

    from support.paths import ROOT

    config = load_params_file(TWO_PLAYER, {"duration": 0.3})
    here = Simulator(config).run()
    out = tmp_path / "other.json"
    env = {**os.environ, "PYTHONHASHSEED": "12345",
           "PYTHONPATH": os.pathsep.join([str(ROOT / "src" / "nash_cl_ros"), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-m", "nash_cl_ros", "simulate", "--config", str(TWO_PLAYER), "--duration", "0.3",
                           "--json", str(out)], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    other = json.loads(out.read_text())
    assert other["steps"] == here.steps == 300
    assert np.array_equal(np.array(other["x_final"]), here.final_state)
    assert np.array_equal(np.array([p["critic_weights"] for p in other["players"]]), here.final_learner.critic)
    assert np.array_equal(np.array([p["actor_weights"] for p in other["players"]]), here.final_learner.actor)


def test_an_open_loop_unstable_three_player_lq_game_is_learned(tmp_path):
    from test_references import _unstable_three_player

    path, A = _unstable_three_player(tmp_path)
    assert np.linalg.eigvals(A).real.max() >= 0.3
    config = load_params_file(path)
    simulator = Simulator(config)
    trajectory = simulator.run(record_every=1000)
    ideal = ideal_weights(config.game, simulator.game)
    for i in range(3):
        error = np.linalg.norm(trajectory.final_learner.critic[i] - ideal[i]) / np.linalg.norm(ideal[i])
        assert error <= 1e-2, f"player {i + 1}: relative critic error {error:.3g}"
