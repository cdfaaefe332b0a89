"""The run's progress line, from what the watch has seen: ``progress_view`` gathers it once;
``compact_progress`` renders it for a terminal (one line rewritten in place,
core.results.progress), ``progress_line`` for a pipe or log (every player's numbers, a line
every 0.5 s).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..core.results.progress import progress_text


@dataclass
class PlayerProgress:
    """One player's latest learning state, as the progress line shows it."""

    player: int  # 1-based
    bellman_error: float
    weight_error: float | None  # max |W_c - W*|, None where W* is not known
    late_steps: int
    lost_messages: int


@dataclass
class ProgressView:
    t: float  # simulated time of the newest state (or status)
    status: list  # the coordinator's word: its state, missing and stale players
    players: list  # PlayerProgress of every player that has reported


def progress_view(monitor, ideal) -> ProgressView:
    """What both renderings show, from the monitor's latest status, state and diagnostics."""
    status, state = monitor.status, monitor.state
    t = state.time if state is not None else (status.time if status is not None else 0.0)
    words = []
    if status is not None:
        words.append(status.state)
        if status.missing_players:
            words.append(f"missing {list(status.missing_players)}")
        if status.stale_players:
            words.append(f"stale {list(status.stale_players)}")
    players = [PlayerProgress(i + 1, d.bellman_error,
                              None if ideal[i] is None else np.abs(np.asarray(d.critic_weights) - ideal[i]).max(),
                              d.late_steps, d.lost_messages)
               for i, d in enumerate(monitor.diagnostics) if d is not None]
    return ProgressView(t, words, players)


def compact_progress(monitor, ideal, duration: float) -> str:
    """The terminal's one line: simulated time, rate, ETA, the worst player's delta and weight error."""
    view = progress_view(monitor, ideal)
    elapsed = time.time() - monitor.first_state_wall if monitor.first_state is not None else 0.0
    extra = list(view.status)
    late = sum(p.late_steps for p in view.players)
    if late:
        extra.append(f"late steps {late}")
    return progress_text(view.t, duration, elapsed, [p.bellman_error for p in view.players],
                         [p.weight_error for p in view.players], "  ".join(extra))


def progress_line(monitor, ideal, duration: float) -> str:
    """The piped line: simulated time, the coordinator's word, every player's delta and weight error."""
    view = progress_view(monitor, ideal)
    parts = [f"t = {view.t:7.3f} / {duration:g} s", *view.status]
    for p in view.players:
        text = f"P{p.player}: delta {p.bellman_error: .2e}"
        if p.weight_error is not None:
            text += f" |Wc-W*| {p.weight_error:.2e}"
        if p.late_steps or p.lost_messages:
            text += f" late {p.late_steps} lost {p.lost_messages}"
        parts.append(text)
    return "  ".join(parts)
