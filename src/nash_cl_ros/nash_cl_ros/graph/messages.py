"""Message helpers the graph's nodes share: array fields, stamps, diagnostics, message info."""
from __future__ import annotations

import time
from array import array

import numpy as np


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
        msg.input_gains_hat = doubles(() if status.input_gains is None else status.input_gains)
        msg.input_gains_identified = status.input_gains_identified
        msg.input_gain_mismatch = doubles(() if status.input_gains_identified or not status.input_gain_mismatch
                                          else status.input_gain_mismatch)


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


def take_pending(subscription, on_error=None):
    """The messages ``subscription`` has received that the executor has not handed to its
    callback yet, oldest first, as (msg, info). A control loop reads its inputs this way at its
    tick, as a ros2_control hardware interface reads its command at write(): what arrived
    before the tick is used at the tick, even while its event still waits in the executor's
    queue behind the tick's own (the executor then finds nothing to take and skips it). A take
    that fails (rclpy raises RuntimeError under load) ends the drain after ``on_error()``."""
    take = subscription.handle.take_message
    while True:
        try:
            taken = take(subscription.msg_type, subscription.raw)
        except RuntimeError:
            if on_error is not None:
                on_error()
            return
        if taken is None:
            return
        yield taken


def sequence_number(info):
    """The publication sequence number of a message's info, or None."""
    return None if info is None else info.get("publication_sequence_number")


def divergence_msg(divergence, node: str):
    """A nash_cl_msgs/Divergence from core.runs.divergence.Divergence, seen by ``node``."""
    from nash_cl_msgs.msg import Divergence

    return Divergence(time=float(divergence.time), what=divergence.what, value=float(divergence.value),
                      bound=float(divergence.bound), node=node)
