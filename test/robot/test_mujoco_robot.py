"""mujoco_robot and robot_bridge as their own processes (the installed executables) with the real
MuJoCo over real DDS: the bridge reads sensor_msgs/JointState by joint name and writes
Float64MultiArray efforts; in lockstep the robot steps once per complete set of controls and the
states equal an in-process MuJoCo run with the same clipped efforts, bit for bit. The test plays
the two players. Every wait is on messages or process exits, with generous deadlines."""
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "robot_two_link_arm.yaml"
DEADLINE = 60.0


def _exe(name):
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix("nash_cl_ros")) / "lib" / "nash_cl_ros" / name)


def _start(name, tmp_path, *args):
    log = open(tmp_path / f"{name}.log", "w")
    ns = "/" if name == "mujoco_robot" else "/nash_cl"
    proc = subprocess.Popen([_exe(name), "--ros-args", "-r", f"__ns:={ns}", "--params-file", str(CONFIG), *args],
                            stdout=log, stderr=subprocess.STDOUT)
    proc.log_path = tmp_path / f"{name}.log"
    return proc


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(2)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


def _override(tmp_path, **values):
    """A later params file (a node's own params-file section beats -p)."""
    import yaml

    path = tmp_path / f"override_{len(list(tmp_path.glob('override_*')))}.yaml"
    path.write_text(yaml.safe_dump({"/**/mujoco_robot": {"ros__parameters": values}}))
    return ["--params-file", str(path)]


def test_bad_model_file_exits_2_with_one_line(ros_domain, tmp_path):
    proc = _start("mujoco_robot", tmp_path, *_override(tmp_path, model_file="no/such/arm.xml"))
    assert proc.wait(DEADLINE) == 2
    out = proc.log_path.read_text().strip()
    assert out == "mujoco_robot: error: model_file: no model file 'no/such/arm.xml'", out
    proc = _start("mujoco_robot", tmp_path, *_override(tmp_path, joints=["shoulder", "wrist"]))
    assert proc.wait(DEADLINE) == 2
    assert "joints: unknown joint 'wrist'" in proc.log_path.read_text()


def test_lockstep_robot_through_the_bridge_equals_mujoco(ros_context, tmp_path):
    from nash_cl_msgs.msg import Control, State
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from nash_cl_ros.graph import topics
    from nash_cl_ros.robot.mujoco_sim import RobotSettings, SimulatedRobot

    node = Node("players", namespace="/nash_cl", context=ros_context)
    states = []
    node.create_subscription(State, topics.STATE, states.append, topics.LOCKSTEP_QOS)
    controls = node.create_publisher(Control, topics.CONTROL, topics.LOCKSTEP_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    # The robot publishes its joints in the model's order; the bridge is asked for them
    # elbow first in velocity, shoulder first in position (by name, not index).
    robot = _start("mujoco_robot", tmp_path)
    bridge = _start("robot_bridge", tmp_path)
    steps = 60

    def u_of(k):  # player 1's effort beyond the motor's range for a while: clipped to 5
        return [7.0 if 10 <= k < 20 else 0.3 * np.sin(0.1 * k)], [-0.2 + 0.01 * k]

    try:
        sent = -1
        end = time.monotonic() + DEADLINE
        while len(states) < steps + 1:
            assert robot.poll() is None and bridge.poll() is None, (robot.log_path.read_text(), bridge.log_path.read_text())
            assert time.monotonic() < end, f"{len(states)} states; bridge: {bridge.log_path.read_text()}"
            executor.spin_once(timeout_sec=0.05)
            if states and states[-1].step > sent and states[-1].step < steps:
                sent = states[-1].step
                u1, u2 = u_of(sent)
                controls.publish(Control(player=2, step=sent, u=u2))
                controls.publish(Control(player=1, step=sent, u=u1))
    finally:
        executor.shutdown()
        node.destroy_node()
        assert _stop(bridge) == 0
        assert _stop(robot) == 0
    assert [s.step for s in states] == list(range(steps + 1))
    reference = SimulatedRobot(RobotSettings.from_values({
        "model_file": str(ROOT / "config" / "models" / "two_link_arm.xml"), "joints": ["shoulder", "elbow"],
        "initial_positions": [0.02, -0.02]}))
    for k, state in enumerate(states):
        q, v, _ = reference.joint_state()
        assert np.array_equal(np.asarray(state.x), np.r_[q, v]), k  # bit for bit
        assert state.time == pytest.approx(k * 1e-3, abs=1e-9)  # the robot's stamps: simulated time
        if k:
            expected = np.clip(np.r_[u_of(k - 1)[0], u_of(k - 1)[1]], -5, 5)
            assert np.array_equal(np.asarray(state.applied_controls), expected), k  # after clipping
        if k < steps:
            reference.command(np.r_[u_of(k)[0], u_of(k)[1]], 0.0)
            reference.step(1)
    assert list(states[0].applied_controls) == []
    # 60 commands and the bridge's zero command on its stop; the bridge clipped (command_limit = ctrlrange).
    assert "after 61 steps; joint states 62; commands 61 (0 clipped, 0 refused)" in robot.log_path.read_text(), \
        robot.log_path.read_text()
