"""Checks of every message a graph node takes, before it is used (pure: plain values in).

Anything on the DDS domain can publish on the graph's topics, so a node believes a message
only if it fits the game (sizes n, m_i, N, p; finite values; player numbers 1..N), its own
progress (lockstep: the step it waits for or at most ``LOCKSTEP_WINDOW`` ahead; realtime:
newer than the last one taken and at most ``max_step_jump`` ahead) and the clock (a stamp
more than ``STAMP_FUTURE_S`` in the future is absurd). Each check returns None (take it) or
the reason it is refused; ``Rejections`` counts refusals by reason and says when to warn
(once per reason per ``warn_period`` seconds).
"""
from __future__ import annotations

import math
from typing import Optional


# Reasons, as counted in LearningDiagnostics / GameStatus / State and by run_game --json.
WRONG_SIZE = "wrong_size"  # a vector or matrix of the wrong length for this game
NON_FINITE = "non_finite"  # NaN or +-inf in a value
BAD_PLAYER = "bad_player"  # a player number outside 1..N
STEP_OUT_OF_WINDOW = "step_out_of_window"  # lockstep: beyond the step waited for + window
STEP_JUMP = "step_jump"  # realtime: more than max_step_jump steps past the last one taken
DUPLICATE_CONFLICT = "duplicate_conflict"  # lockstep: a second, different message for a step already held
BAD_STAMP = "bad_stamp"  # header stamp in the far future or not a valid time
NOT_THE_SOURCE = "not_the_source"  # not the next publication of the writer its stream is locked onto
REASONS = (WRONG_SIZE, NON_FINITE, BAD_PLAYER, STEP_OUT_OF_WINDOW, STEP_JUMP, DUPLICATE_CONFLICT, BAD_STAMP, NOT_THE_SOURCE)

LOCKSTEP_WINDOW = 2  # a lockstep input is at most this many steps ahead of the one waited for
STAMP_FUTURE_S = 60.0  # a stamp this far ahead of the receiver's clock is absurd
DEFAULT_MAX_STEP_JUMP = 1000  # realtime default of the nodes' max_step_jump parameter


def finite(values) -> bool:
    """All values finite (an empty vector is). Element by element, not through numpy: at the
    few values of a message it is about 6x cheaper (bench messages), once per field taken."""
    return all(map(math.isfinite, values))


def check_vector(values, size: int) -> Optional[str]:
    if len(values) != size:
        return WRONG_SIZE
    return None if finite(values) else NON_FINITE


def check_player(player: int, num_players: int) -> Optional[str]:
    return None if 1 <= player <= num_players else BAD_PLAYER


def check_stamp(sec: int, nanosec: int, now_ns: int) -> Optional[str]:
    if nanosec >= 1_000_000_000:
        return BAD_STAMP
    return BAD_STAMP if sec * 1_000_000_000 + nanosec > now_ns + int(STAMP_FUTURE_S * 1e9) else None


def check_lockstep_step(step: int, waited_for: int, window: int = LOCKSTEP_WINDOW) -> Optional[str]:
    """A step behind ``waited_for`` is an old sample (transient-local history): the caller
    drops it without counting; one more than ``window`` ahead is refused."""
    return STEP_OUT_OF_WINDOW if step > waited_for + window else None


def check_realtime_step(step: int, last: Optional[int], max_jump: int, gates: Optional[dict] = None, stream=None) -> Optional[str]:
    """None also for an old step (step <= last): the caller ignores it as before, uncounted.

    A step more than ``max_jump`` ahead is refused, unless the stream confirms it: with
    ``gates`` (a dict the caller keeps, one entry per ``stream``), a message that follows a
    refused jump within ``max_jump`` is believed. A cut link or a frozen peer thus resumes after
    one refused message; a lone far-future step (repeated or not) is never believed. Without
    the confirmation a stream that once fell max_jump behind would be refused for good."""
    if last is None or step <= last:
        return None
    if step - last <= max_jump:
        if gates is not None:
            gates.pop(stream, None)
        return None
    if gates is not None:
        pending = gates.get(stream)
        if pending is not None and 0 < step - pending <= max_jump:
            del gates[stream]
            return None
        gates[stream] = step
    return STEP_JUMP


def check_state(x, applied, state_dim: int, input_total: int, time: float) -> Optional[str]:
    """A State's vectors: x has n values, applied_controls sum m_i values or none (State 0)."""
    reason = check_vector(x, state_dim)
    if reason:
        return reason
    if len(applied) not in (0, input_total):
        return WRONG_SIZE
    if not finite(applied) or not math.isfinite(time):
        return NON_FINITE
    return None


def check_bundle(num_players: int, basis_size: int, weights, source_steps, present, N: int, p: int) -> Optional[str]:
    if num_players != N or basis_size != p or len(weights) != N * p or len(source_steps) != N or len(present) != N:
        return WRONG_SIZE
    return None if finite(weights) else NON_FINITE


class SequenceLock:
    """One writer per stream, told apart by the publication sequence number DDS gives each of
    its messages (1, 2, 3, ... per writer; the only sign of the sender rclpy hands a
    subscription). The first message a stream takes locks the stream onto its writer; after
    that only that writer's next number is believed, so a well-formed message of another writer
    (which counts its own numbers) is refused whatever it claims, even when it comes first.
    A message moves the lock on (``took``) only once every other check has passed.
    For streams that lose nothing (lockstep's reliable, deep-history topics, status): a gap in
    the numbers is another writer. ``unlock`` when the writer left the graph (a restart)."""

    def __init__(self):
        self._next: dict = {}

    def check(self, stream, sequence) -> Optional[str]:
        """None (the writer's next number, or the stream is not locked yet) or NOT_THE_SOURCE.
        ``sequence`` None: the middleware gave no number, and nothing tells writers apart."""
        if sequence is None:
            return None
        expected = self._next.get(stream)
        return NOT_THE_SOURCE if expected is not None and sequence != expected else None

    def took(self, stream, sequence) -> None:
        """The message numbered ``sequence`` passed every other check too: the lock moves on.
        Only then, so that a foreign message whose number happens to be the next one (a writer
        that has sent as many) but whose content does not fit cannot take the real one's place."""
        if sequence is not None:
            self._next[stream] = sequence + 1

    def unlock(self, stream=None) -> None:
        """Forget the writer of ``stream`` and of its sub-streams ``(stream, ...)`` (every
        stream with None): the next message locks it."""
        for key in list(self._next):
            if stream is None or key == stream or (isinstance(key, tuple) and key[0] == stream):
                del self._next[key]


class Rejections:
    """Counts of refused messages by reason, and when to warn about them."""

    def __init__(self, warn_period: float = 5.0):
        self.counts: dict = {}
        self.warn_period = warn_period
        self._warned: dict = {}  # reason -> time of the last warning (s)

    def reject(self, reason: str, now_s: float) -> bool:
        """Count one; True if this reason has not been warned about for warn_period seconds."""
        self.counts[reason] = self.counts.get(reason, 0) + 1
        last = self._warned.get(reason)
        if last is None or now_s - last >= self.warn_period:
            self._warned[reason] = now_s
            return True
        return False

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def fields(self) -> tuple[list, list]:
        """(reasons, counts) in REASONS order: the messages' rejected_reasons / rejected_counts."""
        reasons = [r for r in REASONS if r in self.counts] + sorted(set(self.counts) - set(REASONS))
        return reasons, [int(self.counts[r]) for r in reasons]


def merge_counts(*pairs) -> dict:
    """{reason: count} summed over (reasons, counts) pairs, e.g. from several nodes' messages."""
    total: dict = {}
    for reasons, counts in pairs:
        for reason, count in zip(reasons, counts):
            total[reason] = total.get(reason, 0) + int(count)
    return total
