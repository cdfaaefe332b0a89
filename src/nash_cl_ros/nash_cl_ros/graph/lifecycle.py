"""A node's life: the executor and scheduling it runs under, the stop request, the start-up
wait for its peers, its finish and the exit codes. The loop that spins nodes is graph.process."""
from __future__ import annotations

import os
import sys
import time

from rclpy.duration import Duration


def make_executor(context=None):
    """The executor the nodes spin in.

    rclpy's C++ EventsExecutor (``rclpy.experimental``), which dispatches a message without
    rebuilding a wait set in Python: it cuts the lockstep cycle several-fold, and in realtime
    it holds 500 Hz where the SingleThreadedExecutor is late on most ticks (bench graph).
    Jazzy's EventsExecutor was seen to raise from ``spin_once`` ("Unable to convert call
    argument", a pybind11 cast error, i.e. a RuntimeError) in a timer-driven realtime player
    while a peer was killed; realtime nodes give the Finisher ``on_take_error``, which counts
    that as a lost message and spins on (test_graph_realtime kills a peer of such a player).
    Lockstep and realtime nodes spin the same executor; NASH_CL_EXECUTOR=single|events overrides.
    """
    from rclpy.executors import SingleThreadedExecutor

    choice = os.environ.get("NASH_CL_EXECUTOR", "events")
    if choice == "single":
        return SingleThreadedExecutor(context=context)
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:  # older rclpy
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def batch_scheduling() -> bool:
    """Put every thread of this process under SCHED_BATCH (Linux; no privilege needed).

    In lockstep each message hands the next piece of the step to another process. Under the
    default policy the woken process preempts the one that just published, on a machine with
    fewer cores than nodes, which adds a context switch (and cold caches) per message;
    a batch thread does not preempt on wake-up, so the publisher finishes its step first.
    Measured here: the 2-player lockstep cycle about 20 % shorter. Realtime nodes keep the
    default policy: their latency matters more than throughput. NASH_CL_SCHED=other keeps the
    default in lockstep too. Threads made later inherit the policy.
    """
    if os.environ.get("NASH_CL_SCHED", "batch") != "batch" or not hasattr(os, "SCHED_BATCH"):
        return False
    changed = False
    for tid in os.listdir("/proc/self/task"):
        try:
            os.sched_setscheduler(int(tid), os.SCHED_BATCH, os.sched_param(0))
            changed = True
        except OSError:  # a thread that has just ended, or a policy this system refuses
            pass
    return changed


class StopRequest:
    """SIGINT/SIGTERM handler that only sets a flag, which the spin loop looks at.

    rclpy's own handler shuts the context down from its signal thread while this node's
    executor is inside a wait or a timer callback; a realtime plant stopped that way was seen
    to die of SIGSEGV. Here the main thread leaves its loop and tears down by itself.
    ``hurry``: a SIGTERM or a second signal asks for a stop without draining (the recorder).
    """

    def __init__(self):
        self.requested = False
        self.hurry = False

    def __call__(self, signum=None, frame=None):
        import signal

        if self.requested or signum == signal.SIGTERM:
            self.hurry = True
        self.requested = True


LOCKSTEP_ACK_BUDGET_S = 3.0  # s for all of a lockstep node's last acknowledgements
REALTIME_ACK_BUDGET_S = 0.5  # the same in realtime: a node exits within about 1 s of "finished"
PEER_TIMEOUT_EXIT = 3  # exit code of a node that gave up waiting for its peers
DIVERGED_EXIT = 1  # exit code of every node of a run that left its bounds (core.runs.divergence)


class PeerWait:
    """A node's start-up wait for its peers, said aloud: after ``report_after`` seconds, and
    every ``period`` seconds after that, a warning names what it waits for and the discovery
    range and domain it uses; after ``timeout`` seconds (0: never) an error with the same
    words, and ``give_up()`` ends the node (exit code PEER_TIMEOUT_EXIT).

    ``missing()`` returns what is still awaited (text), or None once nothing is.
    """

    def __init__(self, node, missing, timeout: float, give_up, report_after: float = 5.0, period: float = 5.0):
        self.node = node
        self.missing = missing
        self.timeout = timeout
        self.give_up = give_up
        self.started = time.monotonic()
        self.next_report = self.started + report_after
        self.period = period
        self.gave_up = False
        self._timer = node.create_timer(min(1.0, report_after, timeout or 1.0), self._check)

    def _check(self) -> None:
        what = self.missing()
        if what is None:
            self._timer.cancel()
            return
        from .dds import discovery_hint, discovery_now

        now = time.monotonic()
        waited = now - self.started
        text = f"{what}; {discovery_now()}, namespace {self.node.get_namespace()}; {discovery_hint()}"
        if self.timeout and waited >= self.timeout:
            self._timer.cancel()
            self.gave_up = True
            self.node.get_logger().error(f"gave up after {self.timeout:g} s (peer_timeout) waiting for {text}")
            self.give_up()
        elif now >= self.next_report:
            self.next_report = now + self.period
            self.node.get_logger().warning(f"waiting {waited:.0f} s for {text}")


class Finisher:
    """A node's end: ``finish(code, publishers)`` marks it ``done`` with its exit ``code``; the
    spin loop of graph.process ends once every node it hosts is done.

    Before it completes, every publisher is given ``ack_timeout`` seconds to have its
    samples acknowledged, so the last state / weights / diagnostics reach the other nodes
    (and a recorder) even though this process exits right after.
    """

    def __init__(self, node, ack_timeout: float | None = None, lockstep: bool = True, on_take_error=None):
        self.node = node
        self.lockstep = lockstep  # lockstep nodes run under SCHED_BATCH (batch_scheduling)
        # Realtime nodes tolerate a message that rclpy fails to take (seen here under load, a
        # RuntimeError from take_message in spin_once): it is a lost message, counted by
        # ``on_take_error`` and logged, never the end of the node.
        self.on_take_error = on_take_error
        self.take_errors = 0
        self.done = False
        # One budget for all publishers together. Lockstep: the last samples must reach the
        # recorder. Realtime: latest-value topics; a peer that died is still matched (its
        # lease has not run out) and never acknowledges, so the wait is kept short.
        self.ack_timeout = ack_timeout if ack_timeout is not None else (
            LOCKSTEP_ACK_BUDGET_S if lockstep else REALTIME_ACK_BUDGET_S)
        self.code = 0

    def finish(self, code: int = 0, publishers=()) -> None:
        if self.done:
            return
        started = time.time()
        deadline = time.monotonic() + self.ack_timeout
        for publisher in publishers:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            publisher.wait_for_all_acked(Duration(seconds=left))
        if os.environ.get("NASH_CL_TIMELINE"):
            print(f"finish: {started:.3f}, acknowledged +{time.time() - started:.3f} s", file=sys.stderr, flush=True)
        self.code = code
        self.done = True
