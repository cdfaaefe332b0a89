"""Helpers of the graph tests: node processes (the installed executables) and a probe node.

Every wait is on a message, a future or a process exit, with a generous deadline; none is a
sleep that hopes the other side is ready.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

from nash_cl_ros.graph.supervisor import ChildProcess, installed_executable

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "two_player.yaml"
NAMESPACE = "/nash_cl"
DEADLINE = 60.0  # s, for any single wait (a loaded 2-core machine starts Python slowly)
STOP_WAIT_S = 15.0  # s a node may take to exit after each stop signal


executable = installed_executable  # the installed node executable ``name`` (graph.supervisor's lookup)


def ros_args(config=CONFIG, params=()) -> list[str]:
    args = ["--ros-args", "-r", f"__ns:={NAMESPACE}", "--params-file", str(config)]
    for item in params:
        args += ["-p", item]
    return args


MIN_DATAGRAM_TRUESIZE = 512  # bytes of socket buffer the kernel charges a datagram at least (sk_buff + shared info)


def datagrams_queued_at_most(pid: int) -> int:
    """How many datagrams the kernel can hold for one UDP socket of process ``pid`` while the
    process is stopped: its largest receive buffer (ss -m; else net.core.rmem_max) over the
    smallest charge of a datagram. A stopped node's DDS threads take that many samples when it
    resumes, beside the reader's history."""
    import re

    try:
        text = subprocess.run(["ss", "-uanmp"], capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.TimeoutExpired):
        text = ""
    buffers = [int(rb) for owner, rb in re.findall(r"users:\(\((.*?)\)\)\s*skmem:\(r\d+,rb(\d+)", text)
               if f"pid={pid}," in owner]
    if not buffers:
        buffers = [int(Path("/proc/sys/net/core/rmem_max").read_text())]
    return max(buffers) // MIN_DATAGRAM_TRUESIZE


class NodeProcess(ChildProcess):
    """One node as its own process (graph.supervisor); output kept for the assertion messages."""

    def __init__(self, exe: str, args: list[str], log_dir: Path, name: str):
        super().__init__(name, [executable(exe), *args], log_dir / f"{name}-{time.monotonic_ns()}.log")

    @classmethod
    def player(cls, index: int, log_dir: Path, config=CONFIG, params=()):
        args = ros_args(config, params) + ["-r", f"__node:=player_{index}", "-p", f"player_index:={index}"]
        return cls("player", args, log_dir, f"player_{index}")

    def scheduling_policies(self) -> set:
        """The scheduling policies (os.SCHED_*) of the process's threads."""
        policies = set()
        for tid in os.listdir(f"/proc/{self.process.pid}/task"):
            try:
                policies.add(os.sched_getscheduler(int(tid)))
            except OSError:  # a thread that has just ended
                pass
        return policies

    def wait(self, timeout: float = DEADLINE) -> int:
        """The exit code; a node that does not exit within ``timeout`` is stopped and fails the test."""
        code = super().wait(timeout)
        if code is None:
            self.stop()  # leave no node behind
            raise AssertionError(f"{self.name} did not exit within {timeout} s; output:\n{self.output()}")
        return code

    def stop(self, sig=signal.SIGINT) -> int:
        """``sig``, then SIGTERM and SIGKILL, each after 15 s."""
        return super().stop(timeout=STOP_WAIT_S, first=sig)


# The probe's executor. rclpy's EventsExecutor takes a lockstep game's messages fast enough not
# to pace it (behind a SingleThreadedExecutor a lockstep game ran 2-3x slower); the realtime tests
# keep the SingleThreadedExecutor (test/conftest.py), under which their probes ran for long:
# a realtime test process with an EventsExecutor probe once died of a segmentation fault.
PROBE_EXECUTOR = "events"


class Probe:
    """A node of the test's own: collects status, diagnostics and state messages."""

    def __init__(self, context, states: bool = True):
        """``states`` False: no subscription of ``state`` yet (``take_states``), so that a plant
        waiting for this probe (--extra-subscribers) holds step 0 until the test says."""
        from nash_cl_msgs.msg import GameStatus, LearningDiagnostics, State
        from rclpy.node import Node

        from nash_cl_ros.graph import topics
        from nash_cl_ros.graph.lifecycle import make_executor

        self.node = Node("probe", namespace=NAMESPACE, context=context)
        self.status = []
        self.diagnostics = {}
        self.states = []
        self.node.create_subscription(GameStatus, topics.STATUS, self.status.append, topics.MONITOR_QOS)
        self.diagnostics_subscription = self.node.create_subscription(
            LearningDiagnostics, topics.DIAGNOSTICS, self._on_diag, topics.MONITOR_QOS)
        if states:
            self.take_states()
        if PROBE_EXECUTOR == "events":
            self.executor = make_executor(context)
        else:
            from rclpy.executors import SingleThreadedExecutor

            self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def take_states(self) -> None:
        from nash_cl_msgs.msg import State

        from nash_cl_ros.graph import topics

        self.node.create_subscription(State, topics.STATE, self.states.append, topics.MONITOR_QOS)

    def _on_diag(self, msg):
        self.diagnostics.setdefault(msg.player, []).append(msg)

    def subscribe(self, msg_type, topic: str, qos) -> list:
        """A subscription made now (a late joiner): the list its messages are appended to."""
        received = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def until(self, condition, timeout: float = DEADLINE, what: str = "condition", processes=()):
        """Spin until ``condition()`` holds; fail if it does not within ``timeout`` or if a
        node process of ``processes`` exits meanwhile."""
        end = time.monotonic() + timeout
        while not condition():
            for proc in processes:
                if proc.process.poll() is not None:
                    raise AssertionError(f"{proc.name} exited ({proc.process.returncode}) while waiting for {what}:\n{proc.output()}")
            if time.monotonic() > end:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}")
            self.executor.spin_once(timeout_sec=0.1)

    def last_step(self, player: int) -> int:
        return self.diagnostics[player][-1].step if self.diagnostics.get(player) else -1

    def close(self):
        self.executor.remove_node(self.node)
        self.executor.shutdown()
        self.node.destroy_node()


def call_service(context, node, client, request, timeout: float = DEADLINE, attempt: float = 3.0):
    """The response to ``request``, sent again every ``attempt`` seconds until ``timeout``.

    ``wait_for_service`` only says the server's request reader matched ours. Fast DDS's
    server then waits 100 ms for our response reader and otherwise drops the response
    (ros2/rmw_fastrtps#390, #467), which a loaded machine's discovery can exceed, so one
    call may never be answered. The requests sent here are idempotent, so repeating is safe.
    """
    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            future = client.call_async(request)
            executor.spin_until_future_complete(future, timeout_sec=min(attempt, max(end - time.monotonic(), 0.0)))
            if future.done():
                return future.result()
            client.remove_pending_request(future)
    finally:
        executor.remove_node(node)
        executor.shutdown()
    raise AssertionError(f"no answer from {client.srv_name} within {timeout} s")
