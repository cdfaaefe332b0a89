"""Small helpers the graph's nodes share: array fields, executor, clean finish."""
from __future__ import annotations

import os
import sys
import time
from array import array

import numpy as np
from rclpy.duration import Duration


def doubles(values) -> array:
    """numpy -> the array('d') a float64[] field holds (no per-element Python checks)."""
    out = array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=float).tobytes())
    return out


def now_ns(clock) -> int:
    """Now on ``clock`` in nanoseconds: the system time unless the clock follows /clock
    (use_sim_time). ``time.time_ns()`` is what the node's clock reads then, at about a
    tenth of ``clock.now()``'s cost (bench messages), which is paid per message."""
    if getattr(clock, "ros_time_is_active", False):
        return clock.now().nanoseconds
    return time.time_ns()


def stamp(header, clock) -> None:
    """header.stamp = now on ``clock`` (system time unless use_sim_time), set in place.

    Filling the existing Time avoids building two Python objects per message, which is
    measurable at thousands of messages a second.
    """
    header.stamp.sec, header.stamp.nanosec = divmod(now_ns(clock), 1000000000)


def fill_diagnostics(msg, diag) -> None:
    """A LearningDiagnostics message's learning fields from core.runs.agents.PlayerDiagnostics."""
    msg.critic_weights = doubles(diag.critic_weights)
    msg.actor_weights = doubles(diag.actor_weights)
    msg.gamma = doubles(diag.gamma)
    msg.bellman_error = diag.bellman_error
    msg.bellman_error_extrapolation_rms = diag.bellman_error_extrapolation_rms
    msg.cx = diag.cx
    msg.rank = diag.rank
    msg.gamma_norm = diag.gamma_norm
    msg.settle_rate = diag.settle_rate
    msg.settled = diag.settled
    status = diag.identifier
    if status is not None:
        msg.theta_hat = doubles(status.theta)
        msg.identifier_lambda_min = status.lambda_min
        msg.identifier_lambda_max = status.lambda_max
        msg.identifier_rank = status.rank
        msg.identifier_stack_count = status.stack_count
        msg.identifier_excitation_active = status.excitation_active
        msg.identifier_identified = status.identified
        msg.input_gains_hat, msg.input_gains_identified = doubles(() if status.input_gains is None else status.input_gains), status.input_gains_identified
        msg.input_gain_mismatch = doubles(() if status.input_gains_identified or not status.input_gain_mismatch else status.input_gain_mismatch)


def subscribe_with_info(node, msg_type, topic: str, callback, qos):
    """A subscription whose ``callback(msg, info)`` also gets the message info (a dict with
    ``publication_sequence_number``, see graph.message_checks.SequenceLock), under either
    executor. Jazzy's C++ EventsExecutor hands a callback marked WithMessageInfo the
    (msg, info) tuple as one argument (rclpy's events_executor.cpp, HandleSubscriptionReady),
    the SingleThreadedExecutor unpacks it; rclpy marks a callback WithMessageInfo only if it
    cannot take one argument, so the mark is set here."""
    from rclpy.subscription import Subscription

    def take(msg, info=None):
        if info is None and isinstance(msg, tuple):
            msg, info = msg
        callback(msg, info)

    subscription = node.create_subscription(msg_type, topic, take, qos)
    subscription._callback_type = Subscription.CallbackType.WithMessageInfo
    return subscription


def sequence_number(info):
    """The publication sequence number of a message's info, or None."""
    return None if info is None else info.get("publication_sequence_number")


def make_executor(context=None, events: bool = True):
    """The executor the nodes spin in.

    rclpy's C++ EventsExecutor (``rclpy.experimental``), which dispatches a message without
    rebuilding a wait set in Python: it cuts the lockstep cycle several-fold, and in realtime
    it holds 500 Hz where the SingleThreadedExecutor is late on most ticks (bench graph).
    Jazzy's EventsExecutor was seen to raise from ``spin_once`` ("Unable to convert call
    argument", a pybind11 cast error, i.e. a RuntimeError) in a timer-driven realtime player
    while a peer was killed; realtime nodes give the Finisher ``on_take_error``, which counts
    that as a lost message and spins on (test_graph_realtime kills a peer of such a player).
    ``events`` is kept for the callers' sake; NASH_CL_EXECUTOR=single|events overrides.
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
    """

    def __init__(self):
        self.requested = False

    def __call__(self, signum=None, frame=None):
        self.requested = True


STOP = StopRequest()  # the process's one stop flag (signals are per process)


LOCKSTEP_ACK_BUDGET_S = 3.0  # s for all of a lockstep node's last acknowledgements
REALTIME_ACK_BUDGET_S = 0.5  # the same in realtime: a node exits within about 1 s of "finished"
PEER_TIMEOUT_EXIT = 3  # exit code of a node that gave up waiting for its peers
DIVERGED_EXIT = 1  # exit code of every node of a run that left its bounds (core.runs.divergence)


def divergence_msg(divergence, node: str):
    """A nash_cl_msgs/Divergence from core.runs.divergence.Divergence, seen by ``node``."""
    from nash_cl_msgs.msg import Divergence

    return Divergence(time=float(divergence.time), what=divergence.what, value=float(divergence.value),
                      bound=float(divergence.bound), node=node)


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
    """A future that ends ``spin_until_future_complete`` once the node is done.

    Before it completes, every publisher is given ``ack_timeout`` seconds to have its
    samples acknowledged, so the last state / weights / diagnostics reach the other nodes
    (and a recorder) even though this process exits right after.
    """

    def __init__(self, node, ack_timeout: float | None = None, events_executor: bool = True, on_take_error=None):
        self.node = node
        self.events_executor = events_executor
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
            LOCKSTEP_ACK_BUDGET_S if events_executor else REALTIME_ACK_BUDGET_S)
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

    def spin(self) -> int:
        if self.events_executor:  # lockstep
            batch_scheduling()
        executor = make_executor(self.node.context, self.events_executor)
        executor.add_node(self.node)
        context = self.node.context
        try:
            # A spin_once loop, not spin_until_future_complete: the EventsExecutor of Jazzy
            # does not wake for an rclpy Future and spins hot. The timeout only bounds how
            # late `done` or a stop (SIGINT/SIGTERM, see StopRequest) is noticed; messages
            # dispatch at once.
            profile = os.environ.get("NASH_CL_PROFILE")
            if profile:  # development aid: NASH_CL_PROFILE=DIR writes DIR/<node>.prof
                import cProfile

                profiler = cProfile.Profile()
                profiler.enable()
            try:
                while not self.done and not STOP.requested and context.ok():
                    try:
                        executor.spin_once(timeout_sec=0.2)
                    except RuntimeError as exc:
                        if self.on_take_error is None or not context.ok():
                            raise
                        self.take_errors += 1
                        self.on_take_error()
                        if self.take_errors <= 3:
                            self.node.get_logger().warning(f"a message could not be taken ({exc}); counted as lost")
            except Exception:
                # A context shut down from outside (another owner of it) under a running
                # callback or wait: whatever that raises is the end of a stop, not a failure.
                if context.ok():
                    raise
            if profile:
                profiler.disable()
                profiler.dump_stats(os.path.join(profile, self.node.get_name() + ".prof"))
        finally:
            executor.remove_node(self.node)
            if hasattr(executor, "shutdown"):
                executor.shutdown()
        return self.code


class InputGuard:
    """A node's side of graph.message_checks: counts a refused message by reason, warns about
    it (once per reason per few seconds, naming the stream and the message's claimed sender),
    and fills the rejected_* / source_conflicts fields of the node's status messages.

    It also watches who publishes the node's input streams (discovery, once a second): the
    first publisher of a stream found among the nodes allowed to publish it is its source;
    any other is a conflict, reported by node name and GID. When the source leaves the
    graph, the next publisher found takes over (a restarted plant or bridge). rclpy of Jazzy gives no publisher GID with a message (MessageInfo has
    only timestamps and sequence numbers), so a conflicting publisher's messages are refused
    by their content (the checks), not by their sender.
    """

    def __init__(self, node, warn_period: float = 5.0):
        from .message_checks import Rejections

        self.node = node
        self.rejections = Rejections(warn_period)
        self.sources: dict = {}  # resolved topic -> (node, gid) locked onto
        self.allowed: dict = {}  # resolved topic -> set of node names that may publish it
        self.conflicts: list = []  # "topic: /ns/node (gid)"
        self.single: set = set()  # topics with one source, locked by GID
        self._watch: list = []
        from .message_checks import SequenceLock

        # The writer of each single-source stream, by its messages' sequence numbers: the lock
        # moves to a new writer only when the locked source has left the graph.
        self.sequences = SequenceLock()
        self._relative: dict = {}

    def reject(self, reason: str, stream: str, detail: str = "") -> None:
        now = time.monotonic()
        if self.rejections.reject(reason, now):
            count = self.rejections.counts[reason]
            self.node.get_logger().warning(
                f"refused a message on {stream} ({reason}{': ' + detail if detail else ''}); "
                f"{count} refused for this reason so far")

    def from_source(self, topic: str, info, stream=None) -> bool:
        """Whether a message of ``topic`` (with its message ``info``) continues the publication
        sequence of the writer the stream is locked onto (``stream``, default the topic: one
        lock per player on a shared topic, say); refused ones are counted (NOT_THE_SOURCE).
        The node calls ``source_took`` once the message has passed its other checks."""
        from .message_checks import NOT_THE_SOURCE

        key = topic if stream is None else (topic, stream)
        if self.sequences.check(key, sequence_number(info)) is None:
            return True
        self.reject(NOT_THE_SOURCE, topic, f"publication {sequence_number(info)} is not the next of the locked writer")
        return False

    def source_took(self, topic: str, info, stream=None) -> None:
        """A message that from_source let through passed every other check: the lock moves on."""
        self.sequences.took(topic if stream is None else (topic, stream), sequence_number(info))

    def watch(self, topic: str, allowed_nodes=None, single: bool = False) -> None:
        """Report every publisher of ``topic`` from a node not in ``allowed_nodes`` (None: any
        node) and, if ``single``, every one but the first found (one source per stream)."""
        resolved = self.node.resolve_topic_name(topic)
        self._watch.append(resolved)
        self._relative[resolved] = topic  # from_source keys its locks by the name the node uses
        if allowed_nodes is not None:
            self.allowed[resolved] = set(allowed_nodes)
        if single:
            self.single.add(resolved)
        if len(self._watch) == 1:
            self.node.create_timer(1.0, self.check_sources)

    def check_sources(self) -> None:
        own = self.node.get_name()
        for topic in self._watch:
            try:
                infos = self.node.get_publishers_info_by_topic(topic)
            except Exception:  # noqa: BLE001 - a graph query during shutdown
                return
            gids = {"".join(f"{b:02x}" for b in info.endpoint_gid[:16]) for info in infos}
            if topic in self.sources and self.sources[topic] not in gids:
                del self.sources[topic]  # the source left the graph: the next one takes over
                self.sequences.unlock(self._relative[topic])
            for info in infos:
                if info.node_name == own and info.node_namespace == self.node.get_namespace():
                    continue
                gid = "".join(f"{b:02x}" for b in info.endpoint_gid[:16])
                who = f"{info.node_namespace.rstrip('/')}/{info.node_name} ({gid})"
                allowed = self.allowed.get(topic)
                if allowed is not None and info.node_name not in allowed:
                    ok = False
                elif topic in self.single:
                    self.sources.setdefault(topic, gid)
                    ok = self.sources[topic] == gid
                else:
                    ok = True
                entry = f"{topic}: {who}"
                if not ok and entry not in self.conflicts:
                    self.conflicts.append(entry)
                    self.node.get_logger().warning(f"a second publisher on {topic}: {who}; its messages are checked, "
                                                   "not believed")

    def fill(self, msg, conflicts: bool = True) -> None:
        msg.rejected_reasons, msg.rejected_counts = self.rejections.fields()
        if conflicts:
            msg.source_conflicts = list(self.conflicts)
