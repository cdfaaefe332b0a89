"""The samples a player has received and not yet learned over, and what a learning pass reports.

A plant or robot hands a player one sample every run.sample_period: the state x_k at t_k with
the inputs applied over the period before it. The learning laws integrate at their own
step run.time_step, so each sample stands for ``substeps`` Euler steps of them, the state
held over its period (eqs. CriticUpdate, ActorUpdate evaluated at x_k). A player that learns
less often than it samples (run.learning_rate, or a learning pass late behind wall time)
keeps every sample here until its next pass: nothing is dropped, and the pass integrates
them in order, so it learns from the same data with the same step at any rate. (A realtime
player learns each sample right after answering it and exchanges its weights at
run.learning_rate; a pass that could not keep up leaves a backlog here, which it catches up.)
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

LAG_WARNING_S = 0.1  # seconds of samples pending at the start of a pass beyond which the pass says so
SPACING_FACTOR = 1.5  # samples further apart than this many periods (median): spacing_warning


@dataclass(frozen=True)
class Sample:
    """One sample as a player receives it: its number k (the plant's or robot's count), t_k,
    x_k and, with an identifier, the law theta_hat follows over the sample's period (the
    stack as it stood once the sample's data were in)."""

    step: int
    time: float
    state: np.ndarray
    identifier_law: tuple | None = None


class SampleBuffer:
    """Samples received and not yet learned over, oldest first."""

    def __init__(self):
        self._pending: deque = deque()

    def append(self, sample: Sample) -> None:
        self._pending.append(sample)

    def take(self, limit: int | None = None) -> list:
        """The pending samples, oldest first, at most ``limit`` of them (default every one);
        the rest stays for the next pass."""
        if limit is None or limit >= len(self._pending):
            taken = list(self._pending)
            self._pending.clear()
            return taken
        return [self._pending.popleft() for _ in range(limit)]

    def newest_step(self) -> int | None:
        """The newest pending sample's number, or None."""
        return self._pending[-1].step if self._pending else None

    def clear(self) -> None:
        self._pending.clear()

    def __len__(self) -> int:
        return len(self._pending)


@dataclass
class LearningPass:
    """What one pass over the pending samples did (``PlayerAgent.learn``)."""

    samples: int  # samples learned over
    substeps: int  # Euler steps of run.time_step taken
    lag_samples: int  # how far the pass started behind the newest sample: samples (steps) ...
    lag_s: float  # ... and seconds of sample time
    diagnostics: object | None = None  # PlayerDiagnostics of the last sub-step, if asked for

    @property
    def warning(self) -> str | None:
        """A line to log when the pass started more than LAG_WARNING_S behind its newest sample."""
        if self.lag_s <= LAG_WARNING_S:
            return None
        return (f"the learning is {self.lag_s:.3g} s ({self.lag_samples} samples) behind the newest sample; "
                f"it catches up from its buffer (no sample is dropped)")


def spacing_warning(times, period: float) -> str | None:
    """A line when the samples at ``times`` come further apart than the sample period ``period``
    (median spacing above SPACING_FACTOR periods: a robot at 200 Hz with run.sample_period left
    at a 1 ms time step). They are still learned over step by step, but an identifier's windows
    count samples of the period, so they span that many times what they are set to."""
    spacing = float(np.median(np.diff(np.asarray(times, dtype=float))))
    if not spacing > SPACING_FACTOR * period:
        return None
    ratio = spacing / period
    return (f"the states come every {1e3 * spacing:.3g} ms, run.sample_period is {1e3 * period:g} ms: the "
            f"identifier's windows, set in steps of the sample period, span {ratio:.3g} times as long; set "
            f"run.sample_period: {round(ratio) * period:g} (the robot's period; run_robot.sh sets it)")
