"""The latency from a state's stamp to the publication of the control for it, kept cheaply.

A realtime player adds one latency per control (``add``: a few integer operations, no
allocation) and reports the mean, the maximum and the 99th percentile from a histogram of
``BIN_S`` bins (``summary``), so the figure costs the same at any length of run.
"""
from __future__ import annotations

import numpy as np

BIN_S = 1e-4  # histogram bin: 0.1 ms
BINS = 2000  # up to 0.2 s; anything longer falls in the last bin (the maximum stays exact)


class LatencyMeter:
    def __init__(self):
        self.histogram = np.zeros(BINS, dtype=np.int64)
        self.count = 0
        self.total = 0.0
        self.max = 0.0

    def add(self, seconds: float) -> None:
        """One control's latency; a negative one (clocks of two hosts apart) counts as 0."""
        seconds = max(seconds, 0.0)
        self.count += 1
        self.total += seconds
        if seconds > self.max:
            self.max = seconds
        self.histogram[min(int(seconds / BIN_S), BINS - 1)] += 1

    def percentile(self, fraction: float) -> float:
        """The upper edge of the bin that holds the ``fraction`` quantile (s; 0 with no data)."""
        if not self.count:
            return 0.0
        index = int(np.searchsorted(np.cumsum(self.histogram), fraction * self.count, side="left"))
        return min((index + 1) * BIN_S, self.max)

    def summary(self) -> tuple:
        """(mean, p99, max, count) in seconds."""
        mean = self.total / self.count if self.count else 0.0
        return mean, self.percentile(0.99), self.max, self.count


class LateSamples:
    """Where the deadline is: the plant or the robot side, taking sample k + 1, counts a player
    late whose newest control is for a state before k (its control of state k had not arrived
    before sample k + 1); a player that has not sent a control yet is starting up, not late."""

    def __init__(self, num_players: int):
        self.total = 0  # samples with at least one late player
        self.by_player = [0] * num_players
        self.taken = 0  # samples judged (once any player had sent a control)

    def take(self, previous_step: int, control_steps) -> bool:
        """Sample ``previous_step`` + 1 is taken with these controls (their states' steps, None
        for a player not heard from); whether it was late for any player."""
        late = False
        judged = False
        for i, step in enumerate(control_steps):
            if step is None:
                continue
            judged = True
            if step < previous_step:
                self.by_player[i] += 1
                late = True
        self.taken += judged
        self.total += late
        return late
