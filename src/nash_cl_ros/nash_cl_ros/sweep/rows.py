"""One row per run: its parameters, its outcome and what it learned (the CSV's columns).

A run that diverged or failed has its outcome, when and why, and no learning results: those of
a run that left its bounds are not results.
"""
from __future__ import annotations

import math

import numpy as np

OUTCOMES = ("finished", "diverged", "error", "refused")
METRICS = {
    "critic_error": "largest relative critic error |W_ci - W_i*| / |W_i*| at the end",
    "actor_error": "largest relative actor error |W_ai - W_i*| / |W_i*| at the end",
    "critic_below_time": "time from which every player's relative critic error stays below the tolerance",
    "bellman_error": "largest |delta_i| on the trajectory at the end",
    "bellman_rms": "largest rms of delta_i over the extrapolation points at the end",
    "nash_gap": "largest eps_i (--nash-gap)",
    "theta_error": "largest |theta_hat_i - theta|_inf (identifier on)",
}


def columns(keys, num_players: int, state_dim: int, nash_gap: bool, identified: bool) -> list[str]:
    """The CSV header: run, the varied parameters, outcome, then per-player results."""
    cols = ["run"]
    for key in keys:
        if key == "run.initial_state":
            cols += [f"x0_{k + 1}" for k in range(state_dim)]
        else:
            cols.append(key)
    cols += ["outcome", "diverged_at", "diverged_what", "note", "t_final", "converged", "critic_error", "actor_error",
             "critic_below_time", "bellman_error", "bellman_rms", "cx_min"]
    if identified:
        cols.append("theta_error")
    if nash_gap:
        cols.append("nash_gap")
    for i in range(1, num_players + 1):
        cols += [f"settled_p{i}", f"critic_error_p{i}", f"actor_error_p{i}", f"critic_below_time_p{i}",
                 f"bellman_error_p{i}", f"bellman_rms_p{i}", f"cx_p{i}"]
        if identified:
            cols.append(f"theta_error_p{i}")
        if nash_gap:
            cols.append(f"nash_gap_p{i}")
    return cols


def _time(t: float) -> float:
    """A time k h, without the last bits of the product (5.2700000000000005 -> 5.27)."""
    return float(f"{t:.12g}")


def _largest(values):
    finite = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return max(finite) if finite else None


def row_of(run, outcome, ideal, theta=None, gap=None) -> dict:
    """``run``: spec.Run; ``outcome``: core.runs.batched.RunOutcome; ``ideal``: W_i* per player (None
    where unknown); ``theta``: the plant's true theta, if known; ``gap``: eps_i per player."""
    row = {"run": run.index}
    for key, value in run.values.items():
        if key == "run.initial_state":
            for k, v in enumerate(value):
                row[f"x0_{k + 1}"] = float(v)
        else:
            row[key] = value
    if outcome.diverged is not None:
        row.update(outcome="diverged", diverged_at=_time(outcome.diverged.time), diverged_what=outcome.diverged.what,
                   t_final=_time(outcome.diverged.time), converged=False, note=outcome.warning)
        return row
    if outcome.refused is not None:
        row.update(outcome="refused", note=outcome.refused, converged=False)
        return row
    if outcome.error is not None:
        row.update(outcome="error", note=outcome.error, converged=False)
        return row
    N = outcome.critic.shape[0]
    row.update(outcome="finished", t_final=_time(outcome.t_final), note=outcome.warning)
    critic_errors, actor_errors = [], []
    for i in range(N):
        w = None if ideal is None else ideal[i]
        if w is not None:
            w = np.asarray(w, float)
            scale = max(float(np.linalg.norm(w)), 1e-300)
            critic_errors.append(float(np.linalg.norm(outcome.critic[i] - w) / scale))
            actor_errors.append(float(np.linalg.norm(outcome.actor[i] - w) / scale))
        else:
            critic_errors.append(None)
            actor_errors.append(None)
        below = outcome.critic_below_time[i] if outcome.critic_below_time is not None else math.nan
        row[f"settled_p{i + 1}"] = bool(outcome.settled[i])
        row[f"critic_error_p{i + 1}"] = critic_errors[i]
        row[f"actor_error_p{i + 1}"] = actor_errors[i]
        row[f"critic_below_time_p{i + 1}"] = None if w is None or math.isnan(below) else _time(below)
        row[f"bellman_error_p{i + 1}"] = float(abs(outcome.bellman_error[i]))
        row[f"bellman_rms_p{i + 1}"] = float(outcome.extrapolation_rms[i])
        row[f"cx_p{i + 1}"] = float(outcome.cx[i])
        if outcome.theta_hat is not None:
            estimate = outcome.theta_hat[i]
            row[f"theta_error_p{i + 1}"] = (None if estimate is None or theta is None or len(estimate) != len(theta)
                                             else float(np.abs(np.asarray(estimate) - theta).max()))
        if gap is not None:
            row[f"nash_gap_p{i + 1}"] = float(gap[i])
    row["converged"] = bool(np.all(outcome.settled))
    row["critic_error"] = _largest(critic_errors)
    row["actor_error"] = _largest(actor_errors)
    below_times = [row[f"critic_below_time_p{i + 1}"] for i in range(N)]
    known = [ideal is not None and ideal[i] is not None for i in range(N)]
    if any(known):
        # every player whose W* is known must be below; one that never is: no time
        times = [t for t, k in zip(below_times, known) if k]
        row["critic_below_time"] = None if any(t is None for t in times) else max(times)
    row["bellman_error"] = _largest([row[f"bellman_error_p{i + 1}"] for i in range(N)])
    row["bellman_rms"] = _largest([row[f"bellman_rms_p{i + 1}"] for i in range(N)])
    row["cx_min"] = outcome.cx_min
    if outcome.theta_hat is not None:
        row["theta_error"] = _largest([row.get(f"theta_error_p{i + 1}") for i in range(N)])
    if gap is not None:
        row["nash_gap"] = _largest([float(g) for g in gap])
    return row
