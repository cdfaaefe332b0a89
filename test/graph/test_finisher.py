"""The runner's spin loop (graph.process.spin) in realtime: Jazzy's EventsExecutor, which
realtime nodes now spin too, was seen to raise "Unable to convert call argument" (a
RuntimeError) from spin_once in a timer-driven player while a peer was killed. That is a lost
message, never the node's end. And the Finisher's one acknowledgement budget."""
import pytest

from nash_cl_ros.graph import lifecycle, process


class _Context:
    def ok(self):
        return True


class _Logger:
    def __init__(self):
        self.warnings = []

    def warning(self, text):
        self.warnings.append(text)


class _Node:
    def __init__(self, name="player_1"):
        self.context = _Context()
        self.logger = _Logger()
        self.name = name

    def get_logger(self):
        return self.logger

    def get_name(self):
        return self.name


class _RaisingExecutor:
    """spin_once raises the cast error ``fails`` times, then the node finishes."""

    def __init__(self, finisher, fails):
        self.finisher, self.fails, self.spins = finisher, fails, 0
        self.nodes = []

    def add_node(self, node):
        self.nodes.append(node)

    def remove_node(self, node):
        self.nodes.remove(node)

    def spin_once(self, timeout_sec=None):
        self.spins += 1
        if self.spins <= self.fails:
            raise RuntimeError("Unable to convert call argument to Python object")
        self.finisher.done = True


def test_the_events_executor_is_the_default_in_realtime_too(monkeypatch):
    monkeypatch.delenv("NASH_CL_EXECUTOR", raising=False)
    executor = lifecycle.make_executor(None)
    assert type(executor).__name__ == "EventsExecutor"


def test_a_take_error_is_counted_as_lost_and_the_spin_goes_on():
    lost = []
    node = _Node()
    node.finisher = lifecycle.Finisher(node, lockstep=False, on_take_error=lambda: lost.append(1))
    executor = _RaisingExecutor(node.finisher, fails=5)
    assert process.spin([node], lifecycle.StopRequest(), executor) == 0
    assert len(lost) == 5 and node.finisher.take_errors == 5
    assert len(node.logger.warnings) == 3  # the first three are logged
    assert executor.nodes == []  # every node taken off the executor at the end


def test_in_lockstep_a_take_error_ends_the_node():
    node = _Node()
    node.finisher = lifecycle.Finisher(node, lockstep=False)
    with pytest.raises(RuntimeError):
        process.spin([node], lifecycle.StopRequest(), _RaisingExecutor(node.finisher, fails=1))


def test_a_take_error_is_tolerated_only_if_every_hosted_node_tolerates_it():
    tolerant, strict = _Node("player_1"), _Node("coordinator")
    tolerant.finisher = lifecycle.Finisher(tolerant, lockstep=False, on_take_error=lambda: None)
    strict.finisher = lifecycle.Finisher(strict, lockstep=False)
    with pytest.raises(RuntimeError):
        process.spin([tolerant, strict], lifecycle.StopRequest(), _RaisingExecutor(tolerant.finisher, fails=1))


class _FinishingExecutor(_RaisingExecutor):
    """Each spin finishes the next of ``codes`` (one per hosted node, in order)."""

    def __init__(self, nodes, codes):
        super().__init__(None, 0)
        self.pending = list(zip(nodes, codes))

    def spin_once(self, timeout_sec=None):
        self.spins += 1
        if self.pending:
            node, code = self.pending.pop(0)
            node.finisher.finish(code)


def test_the_loop_runs_until_every_hosted_node_is_done():
    nodes = [_Node(name) for name in ("plant", "coordinator", "player_1")]
    for node in nodes:
        node.finisher = lifecycle.Finisher(node, lockstep=False)
    executor = _FinishingExecutor(nodes, [0, 0, 0])
    assert process.spin(nodes, lifecycle.StopRequest(), executor) == 0
    assert executor.spins == 3 and all(node.finisher.done for node in nodes)


def test_one_failing_node_ends_all_and_is_named():
    nodes = [_Node(name) for name in ("plant", "player_1", "player_2")]
    for node in nodes:
        node.finisher = lifecycle.Finisher(node, lockstep=False)
        node.logger.error = node.logger.warnings.append  # the error line, kept like the warnings
    executor = _FinishingExecutor(nodes, [0, 1, 0])
    assert process.spin(nodes, lifecycle.StopRequest(), executor) == 1
    assert executor.spins == 2 and not nodes[2].finisher.done  # player_2 was never waited for
    assert nodes[1].logger.warnings == ["player_1 ended with exit code 1; the process stops its other 2 node(s)"]


def test_a_stop_request_ends_the_loop_and_runs_each_on_stop():
    stop = lifecycle.StopRequest()
    node = _Node("robot_bridge")  # no finisher: runs until the stop
    stopped = []
    node.on_stop = lambda spin_once, request: stopped.append(request.hurry)
    executor = _RaisingExecutor(None, 0)
    executor.spin_once = lambda timeout_sec=None: stop()
    assert process.spin([node], stop, executor) == 0
    assert stopped == [False]  # a first SIGINT: a drained stop
    import signal

    stop(signal.SIGTERM)
    assert stop.hurry


@pytest.mark.realtime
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
        finisher = lifecycle.Finisher(node, ack_timeout=0.5, lockstep=False)
        started = time.monotonic()
        finisher.finish(0, publishers)
        elapsed = time.monotonic() - started
        assert finisher.done and 0.45 <= elapsed < 1.2, elapsed  # one 0.5 s budget; per publisher it was 1.5 s
    finally:
        peer.send(signal.SIGCONT)
        peer.stop(timeout=10, first=signal.SIGKILL)
        node.destroy_node()
