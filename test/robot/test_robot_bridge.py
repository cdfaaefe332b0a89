"""robot_bridge as its own process (the installed executable) between a stand-in robot that
speaks only geometry_msgs and "players" played by the test, over real DDS.

Every wait is on messages or process exit, with generous deadlines; no sleeps.
"""
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from support.standin_robot import StandinRobot

ROOT = Path(__file__).resolve().parents[2]
GAME = ROOT / "config" / "two_player.yaml"
BRIDGE_PARAMS = ROOT / "config" / "robot_bridge.yaml"
X0 = (1.0, -2.0)
DEADLINE = 15.0  # s, for any single wait


def _executable() -> Path:
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix("nash_cl_ros")) / "lib" / "nash_cl_ros" / "robot_bridge"


class Bridge:
    """The bridge process, its stderr in a file."""

    def __init__(self, tmp_path, *ros_args, command=None):
        self.log = tmp_path / "robot_bridge.log"
        command = command or [str(_executable()), "--ros-args"]
        with open(self.log, "w") as log:
            self.proc = subprocess.Popen([*command, *ros_args], stdout=log, stderr=subprocess.STDOUT)

    def output(self) -> str:
        return self.log.read_text()

    def wait(self, timeout=DEADLINE) -> int:
        return self.proc.wait(timeout=timeout)

    def interrupt(self) -> int:
        self.proc.send_signal(signal.SIGINT)
        return self.wait()

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


class Graph:
    """The test's side: the stand-in robot, a State subscriber and the players' Control publisher."""

    def __init__(self, context):
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from nash_cl_msgs.msg import Control, State
        from nash_cl_ros.graph import topics

        self.Control = Control
        self.robot = StandinRobot(x0=X0, rate=50.0, context=context)
        self.node = Node("players", context=context)
        self.states = []
        self.node.create_subscription(State, topics.STATE, self.states.append, topics.LOCKSTEP_QOS)
        self.control_pub = self.node.create_publisher(Control, topics.CONTROL, topics.LOCKSTEP_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.robot)
        self.executor.add_node(self.node)
        self.last_sent = {}  # player -> time.monotonic() of its last control

    def send(self, player, u, step=None):
        step = self.states[-1].step if step is None else step
        self.control_pub.publish(self.Control(player=player, step=step, u=list(u)))
        self.last_sent[player] = time.monotonic()

    def spin_until(self, predicate, what, bridge, timeout=DEADLINE, each=None):
        """Spin until predicate() holds; `each()` runs between spins (the players' "timer").
        Fails early if `bridge` (None: a bridge that exited on purpose) exits."""
        deadline = time.monotonic() + timeout
        while not predicate():
            if bridge is not None and bridge.proc.poll() is not None:
                pytest.fail(f"bridge exited ({bridge.proc.returncode}) waiting for {what}:\n{bridge.output()}")
            if time.monotonic() > deadline:
                pytest.fail(f"timed out waiting for {what}; bridge said:\n{bridge and bridge.output()}")
            self.executor.spin_once(timeout_sec=0.02)
            if each:
                each()

    def first_command_index(self, value, start=0):
        for j, (_, *u) in enumerate(self.robot.commands[start:], start):
            if tuple(u) == pytest.approx(value):
                return j
        return None

    def close(self):
        self.executor.shutdown()
        self.robot.destroy_node()
        self.node.destroy_node()


@pytest.fixture
def graph(ros_context):
    g = Graph(ros_context)
    yield g
    g.close()


@pytest.fixture
def bridges(tmp_path):
    started = []

    def start(*ros_args, **kwargs):
        started.append(Bridge(tmp_path, *ros_args, **kwargs))
        return started[-1]

    yield start
    for b in started:
        b.close()


def _params(tmp_path, **overrides):
    """ros args: the game file, and config/robot_bridge.yaml with `overrides` in a file of its own
    (a node's own params-file section beats `-p`, so `-p` cannot override that example)."""
    bridge = yaml.safe_load(BRIDGE_PARAMS.read_text())
    bridge["/**/robot_bridge"]["ros__parameters"].update({"state_reliability": "reliable", **overrides})
    path = tmp_path / "robot_bridge.yaml"
    path.write_text(yaml.safe_dump(bridge))
    return ["--params-file", str(GAME), "--params-file", str(path)]


@pytest.mark.realtime
def test_state_and_commands_at_rate(graph, bridges, tmp_path):
    bridge = bridges(*_params(tmp_path, command_rate=20.0, control_timeout=0.5))
    g = graph

    # Robot pose -> State: the mapped fields, steps 0, 1, 2, ..., time from 0, game name.
    g.spin_until(lambda: len(g.states) >= 3, "three states", bridge)
    assert [s.step for s in g.states] == list(range(len(g.states)))
    assert g.states[0].time == 0.0
    assert all(a.time <= b.time for a, b in zip(g.states, g.states[1:]))
    assert all(list(s.x) == list(X0) for s in g.states[:3])  # commands are zero so far
    assert g.states[0].header.frame_id == "vamvoudakis_lewis_2011"
    assert g.states[0].header.stamp.sec > 0

    # Two players' controls -> Twist (linear.x = u_1, linear.y = u_2); the robot moves.
    sending = {1: [0.3], 2: [-0.2]}

    def players():
        for player, u in sending.items():
            g.send(player, u)

    g.spin_until(lambda: g.first_command_index((0.3, -0.2)) is not None, "command (0.3, -0.2)", bridge, each=players)
    g.spin_until(lambda: g.states[-1].x[0] > X0[0] + 0.01 and g.states[-1].x[1] < X0[1] - 0.005,
                 "the robot to move", bridge, each=players)
    steps = [s.step for s in g.states]
    assert steps == list(range(len(steps)))

    # Player 2 falls silent: after control_timeout its component is zeroed, player 1's stays.
    del sending[2]
    start = len(g.robot.commands)
    g.spin_until(lambda: g.first_command_index((0.3, 0.0), start) is not None, "command (0.3, 0)", bridge, each=players)
    arrival = g.robot.commands[g.first_command_index((0.3, 0.0), start)][0]
    assert arrival - g.last_sent[2] >= 0.5 - 1e-3

    # Player 1 too: the whole command is zero.
    sending.clear()
    start = len(g.robot.commands)
    g.spin_until(lambda: g.first_command_index((0.0, 0.0), start) is not None, "command (0, 0)", bridge)
    arrival = g.robot.commands[g.first_command_index((0.0, 0.0), start)][0]
    assert arrival - g.last_sent[1] >= 0.5 - 1e-3

    # Both back (the example file clips at 1.0); then SIGINT: a last zero command, exit 0.
    sending.update({1: [0.1], 2: [5.0]})
    start = len(g.robot.commands)
    g.spin_until(lambda: g.first_command_index((0.1, 1.0), start) is not None, "command (0.1, 1.0)", bridge,
                 each=players)
    assert bridge.interrupt() == 0
    g.spin_until(lambda: tuple(g.robot.commands[-1][1:]) == (0.0, 0.0), "the stop command", None)
    out = bridge.output()
    # At least one stale episode each (a loaded machine may add more: the sender pauses too).
    assert re.search(r"player 1: \d+ controls, [1-9]\d* stale; player 2: \d+ controls, [1-9]\d* stale$", out, re.M), out
    assert "controls rejected 0" in out and "Traceback" not in out, out


@pytest.mark.realtime
def test_commands_per_complete_set(graph, bridges, tmp_path):
    bridge = bridges(*_params(tmp_path, command_rate=0.0, control_timeout=1.0))
    g = graph
    g.spin_until(lambda: len(g.states) >= 1, "a state", bridge)

    # A command only once both players have sent a control of the same step.
    step = iter(range(10, 10**6))

    def both():
        k = next(step)
        g.send(1, [0.1], k)
        g.send(2, [0.2], k)

    g.spin_until(lambda: g.robot.commands, "a command", bridge, each=both)
    assert tuple(g.robot.commands[0][1:]) == pytest.approx((0.1, 0.2))
    g.send(1, [0.5], 2_000_000)  # incomplete: no command with u_1 = 0.5 yet
    g.send(2, [0.6], 2_000_000)
    g.spin_until(lambda: g.first_command_index((0.5, 0.6)) is not None, "command (0.5, 0.6)", bridge)
    seen = {tuple(round(v, 9) for v in c[1:]) for c in g.robot.commands}
    assert seen <= {(0.1, 0.2), (0.5, 0.6), (0.0, 0.0)}, seen

    # Silence: the watchdog sends a zero command after control_timeout.
    start = len(g.robot.commands)
    g.spin_until(lambda: g.first_command_index((0.0, 0.0), start) is not None, "command (0, 0)", bridge)
    arrival = g.robot.commands[g.first_command_index((0.0, 0.0), start)][0]
    assert arrival - max(g.last_sent.values()) >= 1.0 - 1e-3
    assert bridge.interrupt() == 0


@pytest.mark.parametrize("parameter, value, detail", [
    ("state_fields", ["position.x", "position.q"], "position.q"),
    ("command_fields", ["linear.x", "linaer.y"], "linaer.y"),
    ("command_fields", ["linear.x"], "2 entries"),
    ("state_type", "geometry_msgs/msg/Posse", "Posse"),
    ("control_timeout", 0.0, "> 0"),
    ("command_rate", "fast", "fast"),
    ("input_dims", [1.0, 1.0], "type"),
    ("state_topic", "not a topic", "topic"),
])
def test_bad_parameter_exits_2(ros_domain, bridges, tmp_path, parameter, value, detail):
    bridge = bridges(*_params(tmp_path, **{parameter: value}))
    assert bridge.wait() == 2
    out = bridge.output().strip()
    assert len(out.splitlines()) == 1 and "Traceback" not in out, out
    assert re.match(rf"\[FATAL\] \[[0-9.]+\] \[([\w.]+\.)?robot_bridge\]: bad parameter {parameter}:", out) \
        and detail in out, out


def test_script_starts_bridge_with_params_file(ros_domain, bridges):
    """scripts/robot_bridge.sh CONFIG [ros args]: the params file's /** section is read (N = 2)."""
    bridge = bridges("state_fields:=[position.q]", command=[str(ROOT / "scripts" / "robot_bridge.sh"),
                                                             "config/two_player.yaml", "-p"])
    assert bridge.wait() == 2
    assert "state_fields" in bridge.output() and "position.q" in bridge.output()
    bridge = bridges("command_fields:=[linear.x, linear.y, linear.z]",
                     command=[str(ROOT / "scripts" / "robot_bridge.sh"), "-p"])
    assert bridge.wait() == 2
    assert "must have 2 entries" in bridge.output()
