"""nash_cl_ros.robot.mujoco_sim with the real MuJoCo: settings, joints and actuators, clipping,
the command timeout, seeded noise, the linearisation (against an independent one: the discrete
step map of the model), and the policy rollout."""
from pathlib import Path

import numpy as np
import pytest

from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.robot.mujoco_sim import (
    JointMap, RobotSettings, SimulatedRobot, linearise, load_model, rollout_costs)

ROOT = Path(__file__).resolve().parents[2]
ARM = str(ROOT / "config" / "models" / "two_link_arm.xml")
JOINTS = ["shoulder", "elbow"]


def _settings(**values):
    return RobotSettings.from_values({"model_file": ARM, "joints": JOINTS, **values})


@pytest.mark.parametrize("values, parameter, detail", [
    ({"model_file": ""}, "model_file", "must name"),
    ({"joints": []}, "joints", "non-empty"),
    ({"joints": ["shoulder", "shoulder"]}, "joints", "once"),
    ({"mode": "fast"}, "mode", "lockstep or realtime"),
    ({"publish_rate": 0.0}, "publish_rate", "> 0"),
    ({"command_timeout": float("nan")}, "command_timeout", "finite"),
    ({"noise_std": -1.0}, "noise_std", ">= 0"),
    ({"substeps": 0}, "substeps", "integer"),
    ({"initial_positions": [0.1]}, "initial_positions", "one value per joint"),
])
def test_bad_settings_name_the_parameter(values, parameter, detail):
    with pytest.raises(ConfigError) as caught:
        RobotSettings.from_values({"model_file": ARM, "joints": JOINTS, **values})
    assert str(caught.value).startswith(f"{parameter}:") and detail in str(caught.value)


def test_bad_model_and_joint_names(tmp_path):
    with pytest.raises(ConfigError, match=r"^model_file: no model file"):
        load_model(str(tmp_path / "missing.xml"))
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body><joint name='a' type='hinge'/></body></wrld></mujoco>")
    with pytest.raises(ConfigError, match=r"^model_file: invalid model") as caught:
        load_model(str(broken))
    assert "\n" not in str(caught.value)
    model = load_model(ARM)
    with pytest.raises(ConfigError, match=r"^joints: unknown joint 'wrist'; the model's joints: shoulder, elbow"):
        JointMap(model, ["shoulder", "wrist"])
    no_motor = tmp_path / "no_motor.xml"
    no_motor.write_text(Path(ARM).read_text().replace('<motor name="elbow_motor" joint="elbow"/>', ""))
    with pytest.raises(ConfigError, match=r"^joints: joint 'elbow' has 0 actuators"):
        JointMap(load_model(str(no_motor)), JOINTS)


def test_command_clip_hold_timeout_and_order():
    robot = SimulatedRobot(_settings(command_timeout=0.5, initial_positions=[0.1, -0.1]))
    assert robot.joint_state()[0].tolist() == pytest.approx([0.1, -0.1])
    assert robot.command([1.0], 0.0) and robot.rejected == 1  # one joint short
    assert robot.command([np.nan, 0.0], 0.0) and robot.rejected == 2
    assert robot.command([7.0, -2.0], 0.0) is None
    assert robot.held.tolist() == [5.0, -2.0] and robot.clipped == 1  # ctrlrange -5..5
    robot.step(1, now=0.1)
    effort = robot.joint_state()[2]
    assert effort.tolist() == [5.0, -2.0]  # the effort actually applied, in the joints' order
    robot.step(1, now=0.6)  # older than the timeout: zero, counted once
    robot.step(1, now=0.7)
    assert robot.joint_state()[2].tolist() == [0.0, 0.0] and robot.timeouts == 1
    # The order of `joints` is the command order: reversed joints take reversed commands.
    reverse = SimulatedRobot(_settings(joints=["elbow", "shoulder"]))
    reverse.command([-2.0, 5.0], 0.0)
    reverse.step(1, now=0.0)
    assert reverse.data.ctrl.tolist() == [5.0, -2.0]


def test_noise_is_seeded_and_only_on_readings():
    a, b, c = (SimulatedRobot(_settings(noise_std=1e-3, noise_seed=s)) for s in (4, 4, 5))
    for robot in (a, b, c):
        robot.step(10)
    sa, sb, sc = a.joint_state(), b.joint_state(), c.joint_state()
    assert np.array_equal(sa[0], sb[0]) and np.array_equal(sa[1], sb[1])
    assert not np.array_equal(sa[0], sc[0])
    clean = SimulatedRobot(_settings())
    clean.step(10)
    assert 0 < np.abs(sa[0] - clean.joint_state()[0]).max() < 5e-3
    assert np.array_equal(a.data.qpos, clean.data.qpos)  # the dynamics never see the noise


def test_linearisation_against_an_independent_one():
    """A and B against a second linearisation: a copy of the model without joint damping,
    differenced with a larger step (1e-4, forward differences), and the damping added back
    analytically (-M^-1 D on the velocities): 1e-3 relative. B = M^-1 exactly."""
    import mujoco

    model = load_model(ARM)
    lin = linearise(model, JOINTS)
    minv = np.linalg.inv(lin.mass_matrix)
    assert np.allclose(lin.B[2:], minv, rtol=1e-9) and np.all(lin.B[:2] == 0)  # g_i = [0; M^-1 column i]
    undamped = load_model(ARM)
    undamped.dof_damping[:] = 0.0
    data = mujoco.MjData(undamped)

    def derivative(x):
        data.qpos[:], data.qvel[:], data.ctrl[:] = x[:2], x[2:], 0.0
        mujoco.mj_forward(undamped, data)
        return np.r_[x[2:], data.qacc]

    eps = 1e-4
    A = np.column_stack([(derivative(eps * e) - derivative(np.zeros(4))) / eps for e in np.eye(4)])
    A[2:, 2:] -= minv @ np.diag(model.dof_damping)
    assert np.abs(A - lin.A).max() <= 1e-3 * np.abs(lin.A).max()
    assert np.all(np.linalg.eigvals(lin.A).real < 0)  # hanging down: stable


def test_rollout_costs_zero_policy_and_linear_consistency():
    model = load_model(ARM)
    Q = [np.eye(4), 2 * np.eye(4)]
    R = [[np.eye(1), np.eye(1)], [np.eye(1), np.eye(1)]]
    costs, final = rollout_costs(model, JOINTS, lambda x: np.zeros(2), [0.01, -0.01, 0, 0], 3.0, Q, R, (1, 1))
    assert costs[1] == pytest.approx(2 * costs[0]) and costs[0] > 0
    # Against the linearisation's Lyapunov cost (small amplitude, open loop): within 2 %.
    from scipy.linalg import solve_continuous_lyapunov

    lin = linearise(model, JOINTS)
    P = solve_continuous_lyapunov(lin.A.T, -Q[0])
    x0 = np.array([0.01, -0.01, 0, 0])
    long, _ = rollout_costs(model, JOINTS, lambda x: np.zeros(2), x0, 20.0, Q, R, (1, 1))
    assert long[0] == pytest.approx(x0 @ P @ x0, rel=2e-2)
