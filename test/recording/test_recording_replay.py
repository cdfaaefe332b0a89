"""replay republishes a recording: a subscriber receives the same messages on the same topics."""
import collections
import subprocess
import sys
import time

from nash_cl_ros.graph.topics import GRAPH_TOPICS
from recording_helpers import NAMESPACE, decoded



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


def test_replay_keeps_the_recorded_timing_scaled_by_rate(recorded_run, ros_context):
    """Replaying only state at rate 0.5 takes twice the recorded span (within scheduling slack)."""
    from nash_cl_ros.recording.bag import BagReader

    bag_dir, _, _ = recorded_run
    times = [m.log_time for m in BagReader(bag_dir).messages([f"{NAMESPACE}/state"])]
    span = (times[-1] - times[0]) / 1e9
    started = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "nash_cl_ros", "replay", str(bag_dir), "--rate", "0.5",
                           "--topics", "state"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert f"published {len(times)} messages" in proc.stderr
    assert time.monotonic() - started >= 2 * span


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
