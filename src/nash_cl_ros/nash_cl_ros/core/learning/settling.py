"""Whether a player's learning had settled by the end of a run, so that "still learning" is
not read as a result.

A player has settled when, over the last ``SETTLE_WINDOW`` of the run, the largest rate of
change of its critic and actor weights, max(|dW_c/dt|_inf, |dW_a/dt|_inf) (the right-hand sides
of eqs. CriticUpdate and ActorUpdate), stayed below ``tolerance`` times max(1, |W_c|_inf) per
second. The rates are those the learner computed at every step of that window.
"""
from __future__ import annotations

import numpy as np

SETTLE_TOLERANCE = 1e-2  # 1/s: the weights move by less than 1 % of their size per second
SETTLE_WINDOW = 0.1  # the last tenth of the run


class SettleMeter:
    """The largest weight rate of each of P players from ``start_time`` (s) on.

    ``observe(time, critic_rate, actor_rate)`` takes (P, p) rates; ``result(critic, tolerance)``
    gives, per player, the largest rate and whether it is below tolerance * max(1, |W_c|_inf)."""

    def __init__(self, num_players: int, duration: float, window: float = SETTLE_WINDOW):
        self.start_time = (1.0 - window) * duration
        self.max_rate = np.zeros(num_players)
        self.seen = False  # any step inside the window

    def observe(self, time: float, critic_rate, actor_rate) -> None:
        if time < self.start_time - 1e-12:
            return
        self.seen = True
        rates = np.maximum(np.max(np.abs(critic_rate), axis=-1), np.max(np.abs(actor_rate), axis=-1))
        np.maximum(self.max_rate, rates, out=self.max_rate)

    def result(self, critic, tolerance: float = SETTLE_TOLERANCE):
        """(max_rate (P,), settled (P,) bool); not settled where the window was never reached,
        nor where no weight moved in it at all (``never_started``)."""
        return self.max_rate.copy(), settled_of(self.max_rate, critic, tolerance, self.seen)


def settled_of(max_rate, critic, tolerance, seen):
    """Settled: the window was reached, its largest rate was below tolerance * max(1, |W_c|_inf),
    and it was not exactly zero. A rate of exactly zero over the whole window is a learner that
    never started (its critic waited for its identifier's model all run, or every law was zero),
    not one that converged: a learning one's rates do not vanish to the last bit."""
    scale = np.maximum(1.0, np.max(np.abs(np.asarray(critic, dtype=float)), axis=-1))
    max_rate = np.asarray(max_rate, dtype=float)
    return (max_rate <= tolerance * scale) & seen & ~never_started(max_rate)


def never_started(max_rate) -> np.ndarray:
    """Per player: no weight moved over the settling window (its largest rate exactly zero)."""
    return np.asarray(max_rate, dtype=float) == 0.0
