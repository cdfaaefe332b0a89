"""The example game on the simulated robot, in one process with the real MuJoCo
(robot.mujoco_game.play_lockstep: the lockstep graph's computation step for step; test_run_robot
holds the graph to it bit for bit): what the players learn about a robot whose dynamics they
are not told, against MuJoCo's own linearisation.

One 10 s run of config/robot_two_link_arm.yaml (x(0) = (0.02, -0.02, 0, 0)); measured on it
(docs/robots.md): critic 2.6 % / 5.0 % off the coupled-Riccati W* of the linearised game, A
0.29 % off, J_i of the learned policies on MuJoCo 0.996-1.000 of the Riccati Nash policy's,
eps_i / J_i on the linearised game 6.6e-5 and 1.5e-5; with sensor noise sigma = 1e-3 critic
1.7 % / 2.6 %, A 0.32 %. The bounds leave room for the last bits of another machine, not for
another result."""
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from nash_cl_ros.core.config.sections import load_params_file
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
        assert np.abs(run.critic[i] - ideal).max() <= 0.07 * np.abs(ideal).max()  # measured <= 5.0 %
        A_hat = run.theta_hat[i].reshape(4, 4)
        assert np.abs(A_hat - lin.A).max() <= 0.005 * np.abs(lin.A).max()  # measured 0.29 %, 0.32 %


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
        assert -1e-12 <= eps <= 5e-4 * J  # measured <= 6.6e-5
