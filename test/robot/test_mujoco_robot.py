"""mujoco_robot and robot_bridge as their own processes (the installed executables) with the real
MuJoCo over real DDS: the bridge reads sensor_msgs/JointState by joint name and writes
Float64MultiArray efforts; in lockstep the robot steps once per complete set of controls and the
states equal an in-process MuJoCo run with the same clipped efforts, bit for bit. The test plays
the two players. Every wait is on messages or process exits, with generous deadlines."""
import re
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
    assert re.fullmatch(r"\[FATAL\] \[[0-9.]+\] \[([\w.]+\.)?mujoco_robot\]: bad parameter model_file: no model file "
                        r"'no/such/arm.xml'", out), out
    proc = _start("mujoco_robot", tmp_path, *_override(tmp_path, joints=["shoulder", "wrist"]))
    assert proc.wait(DEADLINE) == 2
    assert "joints: unknown joint 'wrist'" in proc.log_path.read_text()


def test_a_sample_period_other_than_the_robots_exits_2_with_one_line(ros_domain, tmp_path):
    """Lockstep: one command a sample, so the model timestep x substeps must be run.sample_period."""
    proc = _start("mujoco_robot", tmp_path, *_override(tmp_path, run={"sample_period": 0.02}))
    assert proc.wait(DEADLINE) == 2
    out = proc.log_path.read_text().strip()
    assert re.fullmatch(r"\[FATAL\] \[[0-9.]+\] \[([\w.]+\.)?mujoco_robot\]: bad parameter run.sample_period: must be the "
                        r"robot's sample period, its model timestep 0.001 s x substeps 1 = 0.001 s, got 0.02 s", out), out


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
            assert np.array_equal(np.asarray(state.applied_controls), expected), k  # the robot's efforts: after clipping
        if k < steps:
            reference.command(np.r_[u_of(k)[0], u_of(k)[1]], 0.0)
            reference.step(1)
    assert list(states[0].applied_controls) == [0.0, 0.0]  # applied_fields: the efforts before any command
    # 60 commands and the bridge's zero command on its stop; the bridge clipped (command_limit = ctrlrange).
    assert "after 61 steps; joint states 62; commands 61 (0 clipped, 0 refused)" in robot.log_path.read_text(), \
        robot.log_path.read_text()


@pytest.mark.realtime
def test_realtime_timeouts_and_a_killed_robot(ros_context, tmp_path):
    """Realtime: the bridge publishes state latest-value (REALTIME_QOS); players that fall silent
    get their command zeroed by the bridge (control_timeout) and the robot zeroes a command it
    no longer receives (command_timeout: the efforts it reports drop to 0); a robot killed
    (SIGKILL) leaves the bridge running, and a new robot is served again."""
    from nash_cl_msgs.msg import Control, State
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from nash_cl_ros.graph import topics

    realtime = ["--mode", "realtime", "--control-rate", "100"]
    node = Node("players", namespace="/nash_cl", context=ros_context)
    states, joints = [], []
    node.create_subscription(State, topics.STATE, states.append, topics.realtime_reader_qos())
    node.create_subscription(JointState, "/joint_states", joints.append, 10)
    controls = node.create_publisher(Control, topics.CONTROL, topics.REALTIME_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)

    def until(condition, what, processes):
        end = time.monotonic() + DEADLINE
        while not condition():
            for p in processes:
                assert p.poll() is None, (what, p.log_path.read_text())
            assert time.monotonic() < end, f"timed out waiting for {what}"
            executor.spin_once(timeout_sec=0.02)

    robot = _start("mujoco_robot", tmp_path, "--", *realtime)
    bridge = _start("robot_bridge", tmp_path, "--", *realtime)
    try:
        until(lambda: len(states) > 20, "states", (robot, bridge))
        # The graph's latest-value QoS: a reader that joins late is handed the newest state, not
        # the history from step 0 (which the lockstep QoS would replay).
        late = []
        node.create_subscription(State, topics.STATE, late.append, topics.realtime_reader_qos())
        until(lambda: late, "a late joiner's first state", (robot, bridge))
        assert late[0].step > 20, late[0].step

        def send():
            k = states[-1].step
            controls.publish(Control(player=1, step=k, u=[0.5]))
            controls.publish(Control(player=2, step=k, u=[-0.25]))

        def efforts(msg):
            return dict(zip(msg.name, msg.effort))

        end = time.monotonic() + DEADLINE
        while not (joints and efforts(joints[-1]) == {"shoulder": 0.5, "elbow": -0.25}):
            assert time.monotonic() < end, "the robot never applied the players' efforts"
            send()
            executor.spin_once(timeout_sec=0.01)
        silent_from = time.monotonic()
        until(lambda: efforts(joints[-1]) == {"shoulder": 0.0, "elbow": 0.0}, "zeroed efforts", (robot, bridge))
        assert time.monotonic() - silent_from >= 0.5 - 0.05  # not before a timeout (the bridge's, 0.5 s)
        robot.kill()
        robot.wait(DEADLINE)
        # The bridge notices (state_timeout, 0.5 s) and says so; players keep sending meanwhile.
        until(lambda: "no robot state on /joint_states for 0.5 s" in bridge.log_path.read_text(), "the bridge's warning",
              (bridge,))
        count = len(states)
        # The bridge outlives its robot; a new robot is taken up again.
        robot = _start("mujoco_robot", tmp_path, "--", *realtime)
        until(lambda: len(states) > count + 10, "states from the new robot", (robot, bridge))
        assert bridge.poll() is None
    finally:
        executor.shutdown()
        node.destroy_node()
        code = _stop(bridge)
        _stop(robot)
    out = bridge.log_path.read_text()
    assert code == 0 and "Traceback" not in out, out
    assert "player 1: no control for 0.5 s, its command components are zeroed" in out, out
    assert "robot state again on /joint_states" in out and "robot silent 1 times" in out, out
