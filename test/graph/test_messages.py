"""nash_cl_msgs: installed ament layout, and every message through a real publisher/subscription."""
import math
import time
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

MESSAGES = ["State", "Control", "ActorWeights", "ActorWeightsBundle",
            "LearningDiagnostics", "GameStatus"]


def _filled(name):
    """A message of type `name` with every field set to a distinctive value."""
    import nash_cl_msgs.msg as m

    values = {
        "State": dict(step=7, time=0.07, x=[1.0, -2.5, 3.25]),
        "Control": dict(player=1, step=7, u=[0.5, -0.125]),
        "ActorWeights": dict(player=2, step=8, actor_weights=[0.1, 0.2, 0.3, 0.4]),
        "ActorWeightsBundle": dict(step=9, num_players=2, basis_size=3,
                                   actor_weights=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
                                   source_steps=[9, 2**40], present=[True, False]),
        "LearningDiagnostics": dict(player=0, step=10, critic_weights=[1.5, 2.5],
                                    actor_weights=[-1.5, -2.5], gamma=[1.0, 0.5, 0.5, 2.0],
                                    bellman_error=-0.01, bellman_error_extrapolation_rms=0.02,
                                    cx=1e-3, rank=2, gamma_norm=2.2, late_steps=3,
                                    lost_messages=4),
        "GameStatus": dict(step=11, time=0.11, mode="lockstep", state="running",
                           num_players=3, missing_players=[2], stale_players=[0, 1]),
    }[name]
    msg = getattr(m, name)(**values)
    msg.header.frame_id = "test_game"
    msg.header.stamp.sec = 12
    msg.header.stamp.nanosec = 345
    return msg, values


def _plain(v):
    return v if isinstance(v, (str, int, float, bool)) else list(v)


def test_ament_layout():
    for pkg in ("nash_cl_msgs", "nash_cl_ros"):
        assert Path(get_package_prefix(pkg)).is_dir()
    share = Path(get_package_share_directory("nash_cl_msgs"))
    for name in MESSAGES:
        text = (share / "msg" / f"{name}.msg").read_text()
        assert text.startswith("#"), f"{name}.msg should start with its explanation"
    exe_dir = Path(get_package_prefix("nash_cl_ros")) / "lib" / "nash_cl_ros"
    for exe in ("plant", "player", "coordinator", "robot_bridge", "recorder", "replay"):
        assert (exe_dir / exe).is_file(), exe


@pytest.mark.parametrize("name", MESSAGES)
def test_round_trip(ros_context, name):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    sent, values = _filled(name)
    received = []
    node = Node(f"test_{name.lower()}", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        topic = f"test_{name.lower()}"
        pub = node.create_publisher(type(sent), topic, 10)
        node.create_subscription(type(sent), topic, received.append, 10)

        deadline = time.monotonic() + 10.0
        while pub.get_subscription_count() < 1:  # wait for the match, then publish once
            assert time.monotonic() < deadline, "subscription never matched"
            executor.spin_once(timeout_sec=0.01)
        pub.publish(sent)
        while not received:
            assert time.monotonic() < deadline, "message never received"
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()

    got = received[0]
    assert got is not sent
    assert got.header.frame_id == "test_game"
    assert (got.header.stamp.sec, got.header.stamp.nanosec) == (12, 345)
    for field, want in values.items():
        have = _plain(getattr(got, field))
        if isinstance(want, float):
            assert math.isclose(have, want), field
        else:
            assert have == want, field
    assert got == sent
