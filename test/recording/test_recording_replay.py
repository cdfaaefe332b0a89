"""replay republishes a recording: a subscriber receives the same messages on the same topics."""
import collections
import subprocess
import sys
import time

from nash_cl_ros.graph.topics import GRAPH_TOPICS
from support.recording_helpers import NAMESPACE, copy_recording, decoded



def test_replay_republishes_every_message_with_its_type_and_content(recorded_run, ros_context, tmp_path):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    bag_dir, published, _ = recorded_run
    expected = collections.defaultdict(list)
    for topic, data in published:
        expected[topic].append(data)
    node = Node("replay_listener", context=ros_context)
    received = collections.defaultdict(list)
    qos = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
    for name, (msg_type, _) in GRAPH_TOPICS.items():
        topic = name if name.startswith("/") else f"{NAMESPACE}/{name}"
        node.create_subscription(msg_type, topic, lambda data, t=topic: received[t].append(data), qos, raw=True)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    log = open(tmp_path / "replay.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "nash_cl_ros", "replay", str(bag_dir), "--rate", "0",
                             "--wait-for-subscribers", "1"], stdout=log, stderr=subprocess.STDOUT)
    try:
        total = len(published)
        deadline = time.monotonic() + 120
        while sum(map(len, received.values())) < total and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert proc.wait(60) == 0, (tmp_path / "replay.log").read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
        executor.shutdown()
        node.destroy_node()
    assert {t: len(v) for t, v in received.items()} == {t: len(v) for t, v in expected.items()}
    for topic, sent in expected.items():
        assert decoded(topic, received[topic]) == decoded(topic, sent), topic
    assert f"published {total} messages" in (tmp_path / "replay.log").read_text()


def test_replay_keeps_the_recorded_timing_scaled_by_rate(recorded_run, ros_context, tmp_path):
    """The recording's 121 states re-timed 10 ms apart (a 1.2 s span) and replayed at rate 0.5:
    the subscriber receives them over 2.4 s. Timed between the first and the last message
    received, not from the process start: a replay that ignores --rate takes 1.2 s and fails
    the lower bound (2.4 s less 0.5 s for a late first delivery); one that applies it twice
    takes 4.8 s and fails the upper bound (2.4 s plus 1.5 s for a late last delivery)."""
    from nash_cl_msgs.msg import State
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile

    bag_dir, published, _ = recorded_run
    states = sum(topic.endswith("/state") for topic, _ in published)
    spacing_ns = 10_000_000
    index = iter(range(states))

    def retime(message):
        if not message.topic.endswith("/state"):
            return None
        return message.data, 1_000_000_000_000 + next(index) * spacing_ns

    retimed = copy_recording(bag_dir, tmp_path / "retimed", retime)
    span = (states - 1) * spacing_ns / 1e9
    node = Node("rate_listener", context=ros_context)
    arrivals = []
    node.create_subscription(State, f"{NAMESPACE}/state", lambda _msg: arrivals.append(time.monotonic()),
                             QoSProfile(depth=5000))
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    proc = subprocess.Popen([sys.executable, "-m", "nash_cl_ros", "replay", str(retimed), "--rate", "0.5", "--topics", "state",
                             "--wait-for-subscribers", "1"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(arrivals) < states and time.monotonic() < deadline and proc.poll() is None:
            executor.spin_once(timeout_sec=0.05)
        while len(arrivals) < states and time.monotonic() < deadline:  # what is still on its way
            executor.spin_once(timeout_sec=0.05)
        output, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        executor.shutdown()
        node.destroy_node()
    assert proc.returncode == 0 and f"published {states} messages" in output, output
    assert len(arrivals) == states
    received_span = arrivals[-1] - arrivals[0]
    assert 2 * span - 0.5 <= received_span <= 2 * span + 1.5, f"{received_span:.3f} s for a recorded span of {span} s at rate 0.5"


def test_replay_loop_runs_until_sigint_and_exits_cleanly(recorded_run, ros_context):
    import signal

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile

    from nash_cl_msgs.msg import State

    bag_dir, published, _ = recorded_run
    per_loop = sum(topic.endswith("/state") for topic, _ in published)
    node = Node("loop_listener", context=ros_context)
    received = []
    node.create_subscription(State, f"{NAMESPACE}/state", lambda data: received.append(data), QoSProfile(depth=5000),
                             raw=True)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    proc = subprocess.Popen([sys.executable, "-m", "nash_cl_ros", "replay", str(bag_dir), "--rate", "0", "--loop",
                             "--topics", "state", "--wait-for-subscribers", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(received) <= per_loop and time.monotonic() < deadline:  # into the second loop
            executor.spin_once(timeout_sec=0.1)
        assert len(received) > per_loop
        proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        executor.shutdown()
        node.destroy_node()
    assert proc.returncode == 0 and "(stopped)" in output and "Traceback" not in output, output
