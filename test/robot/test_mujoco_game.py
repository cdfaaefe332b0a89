"""The example game on the simulated robot, in one process with the real MuJoCo
(robot.mujoco_game.play_lockstep: the lockstep graph's computation step for step; test_run_robot
holds the graph to it bit for bit): what the players learn about a robot whose dynamics they
are not told, against MuJoCo's own linearisation.

One 10 s run of config/robot_two_link_arm.yaml (x(0) = (0.02, -0.02, 0, 0)); measured on it
(docs/robots.md): critic 1.7 % / 4.0 % off the coupled-Riccati W* of the linearised game, A
0.08 % off, J_i of the learned policies on MuJoCo 0.998-1.000 of the Riccati Nash policy's,
eps_i / J_i on the linearised game 2.5e-5 and 1.7e-5; with sensor noise sigma = 1e-3 critic
0.4 % / 0.9 %, A 0.21 %. The bounds leave room for the last bits of another machine, not for
another result."""
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.core.analysis.references import quadratic_weights, solve_coupled_riccati
from nash_cl_ros.robot.mujoco_game import play_lockstep
from nash_cl_ros.robot.mujoco_sim import RobotSettings, linearise, load_model, rollout_costs

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "robot_two_link_arm.yaml"
ARM = str(ROOT / "config" / "models" / "two_link_arm.xml")
JOINTS = ["shoulder", "elbow"]


@pytest.fixture(scope="module", params=[0.0, 1e-3], ids=["exact", "noise 1e-3"])
def learned(request):
    config = load_params_file(str(CONFIG))
    robot = RobotSettings.from_values({"model_file": ARM, "joints": JOINTS, "noise_std": request.param, "noise_seed": 1,
                                       "initial_positions": list(config.run.initial_state[:2])})
    run = play_lockstep(config, robot, config.run.num_steps, command_limit=5.0)
    lin = linearise(load_model(ARM), JOINTS)
    game = config.game.build()
    B = [lin.B[:, :1], lin.B[:, 1:]]
    nash = solve_coupled_riccati(lin.A, B, game.state_costs, game.input_costs)
    return config, game, run, lin, B, nash


def _gains(game, actor):
    """The learned policies are linear (quadratic basis): u_i = -K_i x, K_i by differences."""
    K = np.zeros((2, 4))
    for j, e in enumerate(np.eye(4)):
        K[:, j] = -np.concatenate([np.ravel(u) for u in game.controls(e, actor)])
    return K


@pytest.mark.slow
def test_critic_and_identified_drift_against_mujocos_linearisation(learned):
    config, game, run, lin, B, nash = learned
    assert config.players[0].identifier.enabled and not any(config.players[0].identifier.theta_initial)
    for i in range(2):
        ideal = quadratic_weights(nash.P[i], game.bases[i].exponents)
        assert np.abs(run.critic[i] - ideal).max() <= 0.05 * np.abs(ideal).max()  # measured <= 4.0 %
        A_hat = run.theta_hat[i].reshape(4, 4)
        assert np.abs(A_hat - lin.A).max() <= 0.003 * np.abs(lin.A).max()  # measured 0.08 %, 0.21 %


@pytest.mark.slow
def test_learned_policy_on_the_robot_and_its_nash_gap(learned):
    config, game, run, lin, B, nash = learned
    K = _gains(game, run.actor)
    Q, R = game.state_costs, game.input_costs
    K_nash = np.vstack([np.linalg.solve(R[i][i], B[i].T @ nash.P[i]) for i in range(2)])
    model = load_model(ARM)
    for x0 in ([0.02, -0.02, 0.0, 0.0], [0.0, 0.03, 0.1, 0.0]):
        J_learned, _ = rollout_costs(model, JOINTS, lambda x: -K @ x, x0, 8.0, Q, R, (1, 1))
        J_nash, _ = rollout_costs(model, JOINTS, lambda x: -K_nash @ x, x0, 8.0, Q, R, (1, 1))
        assert np.all(np.abs(J_learned / J_nash - 1) <= 0.01), (x0, J_learned / J_nash)  # measured <= 0.4 %
    # eps-Nash on the linearised game, by an independent route: player i's best response to the
    # others' learned feedback is the CARE of its own problem; J from Lyapunov equations.
    x0 = np.asarray(config.run.initial_state)
    A_cl = lin.A - B[0] @ K[:1] - B[1] @ K[1:]
    for i in range(2):
        j = 1 - i
        cost = Q[i] + sum(K[[k]].T @ R[i][k] @ K[[k]] for k in range(2))
        J = x0 @ solve_continuous_lyapunov(A_cl.T, -cost) @ x0
        A_i = lin.A - B[j] @ K[[j]]
        P_br = solve_continuous_are(A_i, B[i], Q[i] + K[[j]].T @ R[i][j] @ K[[j]], R[i][i])
        eps = J - x0 @ P_br @ x0
        assert -1e-12 <= eps <= 2e-4 * J  # measured <= 2.5e-5


# The 1 kHz example's errors against W* (test_critic_and_identified_drift_against_mujocos_linearisation,
# exact states; docs/robots.md): the 50 Hz robot must come within 1.5 times them.
ONE_KHZ_CRITIC_ERROR = (0.0171, 0.0401)


def _errors_against_the_linearisation(config, run):
    """Each player's max |critic - W*| / max |W*| (W* of the coupled Riccati equations of MuJoCo's
    linearisation) and max |A_hat - A| / max |A|."""
    lin = linearise(load_model(ARM), JOINTS)
    game = config.game.build()
    nash = solve_coupled_riccati(lin.A, [lin.B[:, :1], lin.B[:, 1:]], game.state_costs, game.input_costs)
    critic, drift = [], []
    for i in range(2):
        ideal = quadratic_weights(nash.P[i], game.bases[i].exponents)
        critic.append(np.abs(run.critic[i] - ideal).max() / np.abs(ideal).max())
        drift.append(np.abs(run.theta_hat[i].reshape(4, 4) - lin.A).max() / np.abs(lin.A).max())
    return critic, drift


def _fifty_hz(tmp_path):
    """The shipped arm with its model's timestep 20 ms (a robot sampled at 50 Hz) and the example's
    settings verbatim: its gains, its 1 ms learning step, its identifiers' 50-step (50 ms) windows,
    which at 20 ms samples are 3 samples, trapezoid pairs on the samples the robot gives."""
    import yaml

    model = tmp_path / "two_link_arm_50hz.xml"
    model.write_text(Path(ARM).read_text().replace('timestep="0.001"', 'timestep="0.02"'))
    document = yaml.safe_load(CONFIG.read_text())
    document["/**"]["ros__parameters"]["run"]["sample_period"] = 0.02
    params = tmp_path / "robot_two_link_arm_50hz.yaml"
    params.write_text(yaml.safe_dump(document, sort_keys=False))
    config = load_params_file(str(params))
    robot = RobotSettings.from_values({"model_file": str(model), "joints": JOINTS,
                                       "initial_positions": list(config.run.initial_state[:2])})
    return config, robot


@pytest.mark.slow  # 10 s of the arm: 8 s on this 2-core machine when quiet, 24 s and more under load
def test_a_50hz_robot_learns_with_the_1ms_learning_step(tmp_path):
    """Samples every 20 ms, each 20 steps of the laws at 1 ms: critic 1.6 %, 3.8 % off W*
    (measured; the 1 kHz example 1.7 %, 4.0 %), A 0.41 % off. Rectangle sums over 50-sample
    windows (1 s at 50 Hz) learned only to 18 %, 26 % (A 2.1 %)."""
    config, robot = _fifty_hz(tmp_path)
    assert (config.run.time_step, config.run.substeps, config.run.num_samples) == (0.001, 20, 500)
    run = play_lockstep(config, robot, config.run.num_samples, command_limit=5.0)
    critic_errors, drift_errors = _errors_against_the_linearisation(config, run)
    for i in range(2):
        assert critic_errors[i] <= 1.5 * ONE_KHZ_CRITIC_ERROR[i], (i, critic_errors)
        assert drift_errors[i] <= 0.01, drift_errors  # measured 0.41 %
    assert len(run.states) == 501 and np.all(np.abs(run.states[-1]) < 1e-3)  # one state per 20 ms, settled


@pytest.mark.slow  # 10 s of the arm: about 4 s here
def test_a_robot_sampled_at_200hz_learns_what_the_1khz_example_learns(tmp_path):
    """The example verbatim but for run.sample_period 5 ms and the robot stepping 5 model
    timesteps a command: its 50-step windows are 10 samples, and it learns as the 1 kHz example
    does, no gain changed (measured: critic 1.7 %, 4.0 %, A 0.10 %; rectangle sums over
    50-sample windows gave 9.1 %, 14.5 %)."""
    import yaml

    document = yaml.safe_load(CONFIG.read_text())
    document["/**"]["ros__parameters"]["run"]["sample_period"] = 0.005
    params = tmp_path / "robot_two_link_arm_200hz.yaml"
    params.write_text(yaml.safe_dump(document, sort_keys=False))
    config = load_params_file(str(params))
    robot = RobotSettings.from_values({"model_file": ARM, "joints": JOINTS, "substeps": 5,
                                       "initial_positions": list(config.run.initial_state[:2])})
    assert (config.run.substeps, config.run.num_samples) == (5, 2000)
    run = play_lockstep(config, robot, config.run.num_samples, command_limit=5.0)
    critic_errors, drift_errors = _errors_against_the_linearisation(config, run)
    for i in range(2):
        assert critic_errors[i] <= 1.2 * ONE_KHZ_CRITIC_ERROR[i], (i, critic_errors)
        assert drift_errors[i] <= 0.003, drift_errors  # measured 0.10 %


def test_the_sample_period_must_be_the_robots(tmp_path):
    config, robot = _fifty_hz(tmp_path)
    with pytest.raises(ConfigError, match=r"run\.sample_period: must be the robot's sample period.*0\.02 s, got 0\.001 s"):
        play_lockstep(load_params_file(str(CONFIG)), robot, 1)
