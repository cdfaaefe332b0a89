"""One progress line for a running game, shared by run_game and simulate.

On a terminal the line is rewritten in place (carriage return, clear to the end of the
line), at most ``period`` seconds apart; ``done`` ends it with a newline. Elsewhere (piped,
a log file) ``ProgressLine`` writes nothing: the callers keep their own behaviour there.
"""
from __future__ import annotations

import sys
import time


def progress_text(t: float, duration: float, elapsed: float, bellman_errors=(), weight_errors=(), extra: str = "") -> str:
    """``t = 1.23 / 10 s  2.1x real time  ETA 4 s  worst delta 1.2e-03  worst |Wc-W*| 3.4e-02``.

    ``elapsed``: wall seconds since simulated time 0; the rate and ETA follow from it.
    ``bellman_errors`` / ``weight_errors``: one value per player (None where unknown); the
    largest magnitude is shown.
    """
    parts = [f"t = {t:7.3f} / {duration:g} s"]
    if elapsed > 0 and t > 0:
        rate = t / elapsed
        parts.append(f"{rate:5.2f}x real time")
        parts.append(f"ETA {max(duration - t, 0.0) / rate:5.1f} s")
    deltas = [abs(v) for v in bellman_errors if v is not None]
    if deltas:
        parts.append(f"worst delta {max(deltas):.2e}")
    errors = [v for v in weight_errors if v is not None]
    if errors:
        parts.append(f"worst |Wc-W*| {max(errors):.2e}")
    if extra:
        parts.append(extra)
    return "  ".join(parts)


class ProgressLine:
    """A line rewritten in place on a terminal (``enabled`` is False elsewhere)."""

    def __init__(self, stream=None, period: float = 0.2, enabled: bool | None = None):
        self.stream = stream if stream is not None else sys.stdout
        self.period = period
        self.enabled = self._is_terminal() if enabled is None else enabled
        self._last = -float("inf")
        self._shown = False

    def _is_terminal(self) -> bool:
        try:
            return self.stream.isatty()
        except (AttributeError, ValueError):
            return False

    def due(self) -> bool:
        return self.enabled and time.perf_counter() - self._last >= self.period

    def show(self, text: str, force: bool = False) -> None:
        if not self.enabled or (not force and not self.due()):
            return
        self._last = time.perf_counter()
        self.stream.write("\r\033[K" + text)
        self.stream.flush()
        self._shown = True

    def done(self, text: str | None = None) -> None:
        """The final state of the line, then a newline (nothing if nothing was shown)."""
        if text is not None:
            self.show(text, force=True)
        if self.enabled and self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False
