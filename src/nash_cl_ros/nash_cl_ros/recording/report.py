"""PNG plots and the summary of a recording (matplotlib, Agg backend: no display needed).

Works on whatever a recording holds: lockstep or realtime, finished or cut off. Every plot
is drawn against simulated time t = step * run.sample_period (default run.time_step; state
messages carry their own t).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .load import Recording

PLOTS = ("weights", "state", "controls", "bellman_errors", "cx")
IDENTIFIER_PLOT = "identifier"  # written where a player identified the drift
INPUT_GAINS_PLOT = "input_gains"  # written where a player identified (or checked) its input gains


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _series(per_step: dict, h: float, pick=lambda v: v):
    steps = sorted(per_step)
    return np.array(steps, float) * h, np.array([pick(per_step[s]) for s in steps], float)


def _basis_names(game, p):
    return game.bases[0].names() if game is not None else [f"sigma_{j + 1}" for j in range(p)]


def write_plots(rec: Recording, out_dir, config=None, game=None, ideal=None) -> list[Path]:
    """One PNG per quantity into ``out_dir``; returns the paths written."""
    plt = _pyplot()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    h = config.run.period if config is not None else _guess_time_step(rec)  # a step of the messages: a sample
    players = sorted(set(rec.diagnostics) | set(rec.actor_weights) | set(rec.controls))
    num = max(len(players), 1)
    written = []

    def save(fig, name):
        path = out_dir / f"{name}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    # Critic and actor weights against W_i*.
    fig, axes = plt.subplots(num, 1, figsize=(9, 3.2 * num), squeeze=False)
    for ax, player in zip(axes[:, 0], players):
        diags = rec.diagnostics.get(player, {})
        if diags:
            t, critic = _series(diags, h, lambda d: d["critic"])
            _, actor = _series(diags, h, lambda d: d["actor"])
        else:
            t, actor = _series(rec.actor_weights.get(player, {}), h)
            critic = None
        p = actor.shape[1] if actor.ndim == 2 and actor.size else 0
        names = _basis_names(game, p)
        for j in range(p):
            color = f"C{j % 10}"
            if critic is not None:
                ax.plot(t, critic[:, j], color=color, label=f"W_c {names[j]}")
            ax.plot(t, actor[:, j], color=color, linestyle="--", label=f"W_a {names[j]}")
            if ideal is not None and ideal[player - 1] is not None:
                ax.axhline(ideal[player - 1][j], color=color, linestyle=":", linewidth=1)
        title = f"player {player}: critic (solid), actor (dashed)"
        ax.set_title(title + (", ideal W* (dotted)" if ideal is not None and ideal[player - 1] is not None else ""))
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7, ncol=2, loc="best")
        ax.grid(alpha=0.3)
    save(fig, "weights")

    fig, ax = plt.subplots(figsize=(9, 3.5))
    if rec.states:
        steps = sorted(rec.states)
        t = np.array([rec.states[s][0] for s in steps])
        x = np.array([rec.states[s][1] for s in steps])
        for j in range(x.shape[1]):
            ax.plot(t, x[:, j], label=f"x{j + 1}")
        ax.legend()
    ax.set_title("state x(t)")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    save(fig, "state")

    fig, ax = plt.subplots(figsize=(9, 3.5))
    for player in sorted(rec.controls):
        t, u = _series(rec.controls[player], h)
        for j in range(u.shape[1] if u.ndim == 2 else 0):
            ax.plot(t, u[:, j], label=f"u{player}" + (f"[{j + 1}]" if u.shape[1] > 1 else ""))
    if rec.controls:
        ax.legend()
    ax.set_title("controls u_i(t)")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    save(fig, "controls")

    fig, ax = plt.subplots(figsize=(9, 3.5))
    for player in sorted(rec.diagnostics):
        t, delta = _series(rec.diagnostics[player], h, lambda d: abs(d["bellman_error"]))
        _, rms = _series(rec.diagnostics[player], h, lambda d: d["bellman_error_extrapolation_rms"])
        ax.semilogy(t, np.maximum(delta, 1e-300), color=f"C{player - 1}", label=f"|delta_{player}| on trajectory")
        if np.any(rms > 0):
            ax.semilogy(t, np.maximum(rms, 1e-300), color=f"C{player - 1}", linestyle="--",
                        label=f"RMS delta_{player} at extrapolation points")
    if rec.diagnostics:
        ax.legend(fontsize=8)
    ax.set_title("Bellman errors")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3, which="both")
    save(fig, "bellman_errors")

    fig, ax = plt.subplots(figsize=(9, 3.5))
    for player in sorted(rec.diagnostics):
        t, cx = _series(rec.diagnostics[player], h, lambda d: d["cx"])
        ax.plot(t, cx, label=f"c_x player {player}")
    if rec.diagnostics:
        ax.legend()
    ax.set_title("c_x = lambda_min(sum omega omega' / rho) / M  (Assumption 1: > 0)")
    ax.set_xlabel("t [s]")
    ax.grid(alpha=0.3)
    save(fig, "cx")

    identifying = [player for player in sorted(rec.diagnostics)
                   if any(d["theta_hat"].size for d in rec.diagnostics[player].values())]
    if identifying:
        theta = None if game is None else getattr(game.model, "drift_parameters", None)
        fig, axes = plt.subplots(len(identifying) + 1, 1, figsize=(9, 3.2 * (len(identifying) + 1)), squeeze=False)
        for ax, player in zip(axes[:, 0], identifying):
            diags = {k: d for k, d in rec.diagnostics[player].items() if d["theta_hat"].size}
            t, estimate = _series(diags, h, lambda d: d["theta_hat"])
            _, probing = _series(diags, h, lambda d: float(d["identifier_excitation_active"]))
            for j in range(estimate.shape[1]):
                ax.plot(t, estimate[:, j], color=f"C{j % 10}", label=f"theta^_{j + 1}")
                if theta is not None and len(theta) == estimate.shape[1]:
                    ax.axhline(theta[j], color=f"C{j % 10}", linestyle=":", linewidth=1)
            if probing.any():
                ax.fill_between(t, 0, 1, where=probing > 0, transform=ax.get_xaxis_transform(), color="0.85", label="excitation")
            ax.set_title(f"player {player}: drift parameters theta^ (solid)" + (", true theta (dotted)" if theta is not None else ""))
            ax.set_xlabel("t [s]")
            ax.legend(fontsize=7, ncol=4, loc="best")
            ax.grid(alpha=0.3)
        ax = axes[-1, 0]
        for player in identifying:
            diags = {k: d for k, d in rec.diagnostics[player].items() if d["theta_hat"].size}
            t, smallest = _series(diags, h, lambda d: d["identifier_lambda_min"])
            # Before the stack has q pairs lambda_min is 0 (or round-off): not drawn.
            shown = np.where(smallest > 1e-12 * max(smallest.max(), 1e-300), smallest, np.nan)
            ax.semilogy(t, shown, color=f"C{player - 1}", label=f"player {player}")
        ax.set_title("history stack: lambda_min(sum Y_j' Y_j)  (> 0: theta identifiable)")
        ax.set_xlabel("t [s]")
        ax.legend()
        ax.grid(alpha=0.3, which="both")
        save(fig, IDENTIFIER_PLOT)

    with_gains = [player for player in sorted(rec.diagnostics)
                  if any(d.get("input_gains_hat", np.zeros(0)).size for d in rec.diagnostics[player].values())]
    if with_gains:
        given = None
        if game is not None:
            from ..core.results.summary import given_input_gains

            given = given_input_gains(game)
        fig, axes = plt.subplots(len(with_gains), 1, figsize=(9, 3.2 * len(with_gains)), squeeze=False)
        for ax, player in zip(axes[:, 0], with_gains):
            diags = {k: d for k, d in rec.diagnostics[player].items() if d["input_gains_hat"].size}
            t, estimate = _series(diags, h, lambda d: d["input_gains_hat"])
            identified = any(d["input_gains_identified"] for d in diags.values())
            for j in range(estimate.shape[1]):
                ax.plot(t, estimate[:, j], color=f"C{j % 10}", label=f"theta_g^_{j + 1}")
                if given is not None and len(given) == estimate.shape[1]:
                    ax.axhline(given[j], color=f"C{j % 10}", linestyle=":", linewidth=1)
            what = "identified input gains g^ (solid)" if identified else "the data's fit of the input gains (solid)"
            ax.set_title(f"player {player}: {what}" + (", the params file's g_i (dotted)" if given is not None else ""))
            ax.set_xlabel("t [s]")
            ax.legend(fontsize=7, ncol=4, loc="best")
            ax.grid(alpha=0.3)
        save(fig, INPUT_GAINS_PLOT)
    return written


def _guess_time_step(rec: Recording) -> float:
    steps = sorted(rec.states)
    if len(steps) >= 2 and steps[-1] > steps[0]:
        return (rec.states[steps[-1]][0] - rec.states[steps[0]][0]) / (steps[-1] - steps[0])
    return 1.0


def summary(rec: Recording, config=None, game=None) -> dict:
    """The summary table's dict (summary.summarize) from the last recorded learning state."""
    from ..core.results.summary import summarize

    players = sorted(set(rec.diagnostics) | set(rec.actor_weights))
    num = config.game.num_players if config is not None else (max(players) if players else 0)
    p = config.game.basis_size if config is not None else 0
    critic, actor, cx, theta_hat, gains = [], [], [], [], []
    for i in range(1, num + 1):
        diags = rec.diagnostics.get(i, {})
        weights = rec.actor_weights.get(i, {})
        if diags:
            last = diags[max(diags)]
            critic.append(last["critic"])
            actor.append(last["actor"])
            cx.append(last["cx"])
            theta_hat.append(last["theta_hat"] if last["theta_hat"].size else None)
            gains.append(last["input_gains_hat"] if last.get("input_gains_identified") and last["input_gains_hat"].size else None)
        else:
            size = p or (len(next(iter(weights.values()))) if weights else 0)
            critic.append(np.full(size, np.nan))
            actor.append(weights[max(weights)] if weights else np.full(size, np.nan))
            cx.append(np.nan)
            theta_hat.append(None)
            gains.append(None)
    last_step = max(rec.states) if rec.states else 0
    t_final, x_final = rec.states[last_step] if rec.states else (0.0, np.zeros(0))
    wall = (rec.last_ns - rec.first_ns) / 1e9 if rec.first_ns is not None else 0.0
    extra = {"recording": rec.path, "complete": rec.complete, "mode": rec.mode}
    if config is not None:
        steps = last_step * config.run.substeps  # Euler steps of run.time_step, as simulate and run_game count them
        return summarize(config, game, critic, actor, x_final, t_final, steps, wall, cx=cx, extra=extra, theta_hat=theta_hat,
                         diverged=rec.diverged, input_gains_hat=gains)
    return {
        "game": "(unknown: no params file in the recording)", "config": None, "t_final": float(t_final),
        "x_final": [float(v) for v in x_final], "steps": int(last_step), "wall_time_s": wall,
        "basis": [f"sigma_{j + 1}" for j in range(len(actor[0]) if actor else 0)],
        "players": [{"player": i + 1, "critic_weights": [float(v) for v in critic[i]],
                     "actor_weights": [float(v) for v in actor[i]], "ideal_weights": None, "critic_error": None,
                     "actor_error": None, "critic_relative_error": None, "cx": float(cx[i])} for i in range(num)],
        **extra,
    }
