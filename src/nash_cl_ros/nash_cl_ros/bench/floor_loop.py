"""The floor of a realtime game loop in rclpy: the same shape as the game, none of its work.

A "robot" timer publishes a sample at ``rate``; two "players" each answer it at once with a
control for that sample; the robot counts, at each tick, whether the answers for the previous
sample came back before it (the same deadline as the game's late count: the controls for
sample k arrive before sample k + 1). EventsExecutor, reliable depth-10 QoS, Float64MultiArray
of 2-4 doubles. One process (the three nodes on one executor) or three processes.

What the game graph costs per tick is compared against this (``bench realtime``): what the
loop spends is rclpy's and the DDS's own, what the graph spends beyond it is the project's.

    python -m nash_cl_ros.bench.floor_loop --rate 1000 --seconds 3 [--processes 3]

prints one JSON line: ticks, in_time (fraction), cpu_us_per_tick (every process together).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import select
import subprocess
import sys
import time

SAMPLE_TOPIC = "floor_sample"
ANSWER_TOPIC = "floor_answer"
PLAYERS = 2
SPIN_TIMEOUT_S = 0.1  # spin_once in a loop: EventsExecutor.spin() keeps a core busy on Jazzy


def _qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def _executor(context):
    from rclpy.experimental import EventsExecutor

    return EventsExecutor(context=context)


class FloorRobot:
    """Publishes sample k every period; at tick k + 1 counts the answers to k that came in."""

    def __init__(self, context, rate: float, ticks: int, answers_expected: int = PLAYERS):
        from rclpy.node import Node
        from std_msgs.msg import Float64MultiArray

        self.node = Node("floor_robot", context=context)
        self.msg_type = Float64MultiArray
        self.ticks = ticks
        self.expected = answers_expected
        self.k = -1
        self.answered = {}  # sample -> answers seen so far
        self.in_time = 0
        self.counted = 0
        self.done = False
        self.pub = self.node.create_publisher(Float64MultiArray, SAMPLE_TOPIC, _qos())
        self.node.create_subscription(Float64MultiArray, ANSWER_TOPIC, self._on_answer, _qos())
        self.period = 1.0 / rate
        self.timer = None

    def start(self):
        self.timer = self.node.create_timer(self.period, self._on_tick)

    def matched(self) -> bool:
        return self.pub.get_subscription_count() >= self.expected and \
            self.node.count_publishers(ANSWER_TOPIC) >= self.expected

    def _on_answer(self, msg):
        k = int(msg.data[0])
        if k == self.k:  # an answer to the newest sample, before the next tick
            self.answered[k] = self.answered.get(k, 0) + 1

    def _on_tick(self):
        if self.k >= 0:
            self.counted += self.expected
            self.in_time += min(self.answered.pop(self.k, 0), self.expected)
        if self.k + 1 >= self.ticks:
            self.done = True
            self.timer.cancel()
            return
        self.k += 1
        self.pub.publish(self.msg_type(data=[float(self.k), 0.5, -0.25]))


class FloorPlayer:
    """Answers every sample at once with a control tagged with the sample's number."""

    def __init__(self, context, index: int):
        from rclpy.node import Node
        from std_msgs.msg import Float64MultiArray

        self.node = Node(f"floor_player_{index}", context=context)
        self.msg_type = Float64MultiArray
        self.pub = self.node.create_publisher(Float64MultiArray, ANSWER_TOPIC, _qos())
        self.node.create_subscription(Float64MultiArray, SAMPLE_TOPIC, self._on_sample, _qos())
        self.index = index

    def _on_sample(self, msg):
        self.pub.publish(self.msg_type(data=[msg.data[0], float(self.index), msg.data[1] * -0.5]))


def _cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _spin_until(executor, condition, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    return True


def _robot_run(executor, robot: FloorRobot, seconds: float, discovery_timeout: float) -> float:
    """Once every node is matched, the robot's ticks; the CPU seconds this process spent on them."""
    if not _spin_until(executor, robot.matched, discovery_timeout):
        raise RuntimeError("floor loop: the players did not start or were not discovered")
    cpu = _cpu_seconds()
    robot.start()
    _spin_until(executor, lambda: robot.done, seconds * 10 + 30)
    return _cpu_seconds() - cpu


def run_one_process(rate: float, seconds: float, discovery_timeout: float = 30.0) -> dict:
    """The robot and both players in this process on one executor."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        robot = FloorRobot(context, rate, int(rate * seconds))
        players = [FloorPlayer(context, i + 1) for i in range(PLAYERS)]
        executor = _executor(context)
        for node in [robot.node] + [p.node for p in players]:
            executor.add_node(node)
        return _result(rate, 1, robot, _robot_run(executor, robot, seconds, discovery_timeout))
    finally:
        rclpy.try_shutdown(context=context)


def _result(rate, processes, robot, cpu) -> dict:
    ticks = max(robot.k + 1, 1)
    return {"rate": rate, "processes": processes, "ticks": robot.k + 1,
            "in_time": robot.in_time / max(robot.counted, 1), "cpu_us_per_tick": 1e6 * cpu / ticks}


def _player_process(index: int) -> int:
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    player = FloorPlayer(context, index)
    executor = _executor(context)
    executor.add_node(player.node)
    cpu = _cpu_seconds()
    try:
        # Until the parent closes our stdin (EOF): it is done measuring.
        while True:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            ready, _, _ = select.select([sys.stdin.fileno()], [], [], 0)
            if ready and os.read(sys.stdin.fileno(), 4096) == b"":
                break
    finally:
        print(json.dumps({"cpu_s": _cpu_seconds() - cpu}), flush=True)
        rclpy.try_shutdown(context=context)
    return 0


def run_three_processes(rate: float, seconds: float, discovery_timeout: float = 30.0) -> dict:
    """The robot in this process, each player in a process of its own."""
    import rclpy
    from rclpy.context import Context

    children = [subprocess.Popen([sys.executable, "-m", "nash_cl_ros.bench.floor_loop", "--player", str(i + 1)],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
                for i in range(PLAYERS)]
    context = Context()
    rclpy.init(context=context)
    try:
        robot = FloorRobot(context, rate, int(rate * seconds))
        executor = _executor(context)
        executor.add_node(robot.node)
        cpu = _robot_run(executor, robot, seconds, discovery_timeout)
    finally:
        rclpy.try_shutdown(context=context)
        outputs = []
        for child in children:
            out, _ = child.communicate(timeout=30)
            outputs.append(out)
    for out in outputs:
        lines = [line for line in out.splitlines() if line.startswith("{")]
        if lines:
            cpu += json.loads(lines[-1])["cpu_s"]
    return _result(rate, 3, robot, cpu)


def measure(rate: float, seconds: float, processes: int) -> dict:
    return (run_one_process if processes == 1 else run_three_processes)(rate, seconds)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m nash_cl_ros.bench.floor_loop", description=__doc__.split("\n")[0])
    parser.add_argument("--rate", type=float, default=1000.0, help="robot sample rate in Hz")
    parser.add_argument("--seconds", type=float, default=3.0, help="length of the measurement")
    parser.add_argument("--processes", type=int, choices=(1, 3), default=1)
    parser.add_argument("--player", type=int, help=argparse.SUPPRESS)  # a child: one player
    args = parser.parse_args(argv)
    if args.player:
        return _player_process(args.player)
    print(json.dumps(measure(args.rate, args.seconds, args.processes)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
