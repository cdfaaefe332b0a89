"""The Finisher's spin loop in realtime: Jazzy's EventsExecutor, which realtime nodes now spin
too, was seen to raise "Unable to convert call argument" (a RuntimeError) from spin_once in a
timer-driven player while a peer was killed. That is a lost message, never the node's end."""
import pytest

from nash_cl_ros.graph import node_util


class _Context:
    def ok(self):
        return True


class _Logger:
    def __init__(self):
        self.warnings = []

    def warning(self, text):
        self.warnings.append(text)


class _Node:
    def __init__(self):
        self.context = _Context()
        self.logger = _Logger()

    def get_logger(self):
        return self.logger

    def get_name(self):
        return "player_1"


class _RaisingExecutor:
    """spin_once raises the cast error ``fails`` times, then the node finishes."""

    def __init__(self, finisher, fails):
        self.finisher, self.fails, self.spins = finisher, fails, 0

    def add_node(self, node):
        pass

    def remove_node(self, node):
        pass

    def spin_once(self, timeout_sec=None):
        self.spins += 1
        if self.spins <= self.fails:
            raise RuntimeError("Unable to convert call argument to Python object")
        self.finisher.done = True


def test_the_events_executor_is_the_default_in_realtime_too(monkeypatch):
    monkeypatch.delenv("NASH_CL_EXECUTOR", raising=False)
    executor = node_util.make_executor(None, events=False)
    assert type(executor).__name__ == "EventsExecutor"


def test_a_take_error_is_counted_as_lost_and_the_spin_goes_on(monkeypatch):
    lost = []
    node = _Node()
    finisher = node_util.Finisher(node, events_executor=False, on_take_error=lambda: lost.append(1))
    executor = _RaisingExecutor(finisher, fails=5)
    monkeypatch.setattr(node_util, "make_executor", lambda context, events: executor)
    assert finisher.spin() == 0
    assert len(lost) == 5 and finisher.take_errors == 5
    assert len(node.logger.warnings) == 3  # the first three are logged


def test_in_lockstep_a_take_error_ends_the_node(monkeypatch):
    node = _Node()
    finisher = node_util.Finisher(node, events_executor=False)
    monkeypatch.setattr(node_util, "make_executor", lambda context, events: _RaisingExecutor(finisher, fails=1))
    with pytest.raises(RuntimeError):
        finisher.spin()


def test_one_acknowledgement_budget_for_all_publishers_when_a_peer_is_frozen(ros_context):
    """A matched reader that never acknowledges (a frozen or killed peer, still matched until its
    lease runs out) holds a node's exit for the budget once, not once per publisher."""
    import signal
    import sys
    import time
    from pathlib import Path

    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from nash_cl_ros.graph.supervisor import ChildProcess

    node = Node("finishing", context=ros_context)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    publishers = [node.create_publisher(Float64, f"budget_{i}", qos) for i in range(3)]
    peer = ChildProcess("silent_peer", [sys.executable, str(Path(__file__).with_name("silent_peer.py"))], pipe=True)
    try:
        deadline = time.monotonic() + 60
        while not all(p.get_subscription_count() >= 1 for p in publishers):
            assert time.monotonic() < deadline, "the peer never matched"
            time.sleep(0.05)  # polling a graph count, not waiting for a result
        peer.send(signal.SIGSTOP)
        for publisher in publishers:
            publisher.publish(Float64(data=1.0))
        finisher = node_util.Finisher(node, ack_timeout=0.5, events_executor=False)
        started = time.monotonic()
        finisher.finish(0, publishers)
        elapsed = time.monotonic() - started
        assert finisher.done and 0.45 <= elapsed < 1.2, elapsed  # one 0.5 s budget; per publisher it was 1.5 s
    finally:
        peer.send(signal.SIGCONT)
        peer.stop(timeout=10, first=signal.SIGKILL)
        node.destroy_node()
