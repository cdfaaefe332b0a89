"""The per-player result table and JSON object shared by ``simulate`` and ``run_game.sh``."""
from __future__ import annotations

import json

import numpy as np



def true_drift_parameters(game):
    """The plant's theta of f(x) = Y(x) theta where the model knows it, else None."""
    theta = getattr(game.model, "drift_parameters", None)
    return None if theta is None else np.asarray(theta, dtype=float)


def given_input_gains(game):
    """theta_g of the game's own g_i (core.games.input_gains) where they have a parameterisation, else None."""
    from ..games.input_gains import InputGainBasis

    basis = InputGainBasis.of(game.model)
    return None if basis is None or basis.given is None else basis.given


def summarize(config, game, critic, actor, final_state, t_final, steps, wall_time_s, cx=None, extra=None, theta_hat=None,
              diverged=None, settle_rate=None, settled=None, input_gains_hat=None) -> dict:
    """Learned weights against W_i* where known; errors are max-abs and relative 2-norm.
    ``theta_hat[i]``: player i's drift estimate (None where it knows f), against the plant's theta.
    ``diverged``: the run's core.runs.divergence.Divergence, or None when it finished;
    ``settle_rate[i]``, ``settled[i]``: player i's largest weight rate over the last tenth of
    the run and whether it was below run.settle_tolerance (core.learning.settling), None where unknown.
    ``input_gains_hat[i]``: player i's identified theta_g (identify_inputs; None where it is told
    the g_i), against the game's own g_i."""
    from ..analysis.references import ideal_weights  # scipy: only once there is a result to compare

    ideal = ideal_weights(config.game, game)
    theta = true_drift_parameters(game)
    gains = given_input_gains(game) if input_gains_hat is not None and any(g is not None for g in input_gains_hat) else None
    players = []
    for i in range(game.num_players):
        entry = {
            "player": i + 1,
            "critic_weights": [float(v) for v in critic[i]],
            "actor_weights": [float(v) for v in actor[i]],
            "ideal_weights": None if ideal[i] is None else [float(v) for v in ideal[i]],
            "critic_error": None,
            "actor_error": None,
            "critic_relative_error": None,
            "cx": None if cx is None else float(cx[i]),
            "theta_hat": None,
            "theta_error": None,
            "settled": None if settled is None or settled[i] is None or diverged is not None else bool(settled[i]),
            "settle_rate": None if settle_rate is None or settle_rate[i] is None else float(settle_rate[i]),
        }
        # core.learning.settling.never_started: not one weight moved over the settling window
        entry["never_started"] = None if entry["settled"] is None or entry["settle_rate"] is None else \
            bool(entry["settle_rate"] == 0.0)
        identified_gains = None if input_gains_hat is None else input_gains_hat[i]
        if identified_gains is not None and len(identified_gains):
            entry["input_gains_hat"] = [float(v) for v in identified_gains]
            entry["input_gains_error"] = (float(np.abs(np.asarray(identified_gains, float) - gains).max())
                                          if gains is not None and len(identified_gains) == gains.size else None)
        estimate = None if theta_hat is None else theta_hat[i]
        if estimate is not None and len(estimate):
            entry["theta_hat"] = [float(v) for v in estimate]
            if theta is not None and len(estimate) == theta.size:
                entry["theta_error"] = float(np.abs(np.asarray(estimate, dtype=float) - theta).max())
        if ideal[i] is not None:
            entry["critic_error"] = float(np.abs(critic[i] - ideal[i]).max())
            entry["actor_error"] = float(np.abs(actor[i] - ideal[i]).max())
            entry["critic_relative_error"] = float(np.linalg.norm(critic[i] - ideal[i]) / max(np.linalg.norm(ideal[i]), 1e-300))
        players.append(entry)
    result = {
        "game": game.name,
        "config": config.source,
        "t_final": float(t_final),
        "x_final": [float(v) for v in final_state],
        "steps": int(steps),
        "wall_time_s": float(wall_time_s),
        "steps_per_second": float(steps / wall_time_s) if wall_time_s > 0 else None,
        "basis": game.bases[0].names(),
        "players": players,
        "theta": None if theta is None else [float(v) for v in theta],
        "input_gains": None if gains is None else [float(v) for v in gains],
        "diverged": None if diverged is None else diverged.as_dict(),
        "settle_tolerance": float(config.run.settle_tolerance),
    }
    result.update(extra or {})
    return result


def _fmt(values) -> str:
    return "—" if values is None else "[" + ", ".join(f"{v: .5f}" for v in values) + "]"


def format_table(summary: dict) -> str:
    lines = [
        f"game {summary['game']}: t = {summary['t_final']:.3f} s after {summary['steps']} steps "
        f"({summary['wall_time_s']:.2f} s wall), x = {_fmt(summary['x_final'])}",
        f"basis sigma = [{', '.join(summary['basis'])}]",
        f"{'player':>6}  {'':8} {'weights':<40} {'max |error|':>12}",
    ]
    for entry in summary["players"]:
        def err(key):
            return "—" if entry[key] is None else f"{entry[key]:.3e}"
        lines.append(f"{entry['player']:>6}  {'critic':8} {_fmt(entry['critic_weights']):<40} {err('critic_error'):>12}")
        lines.append(f"{'':>6}  {'actor':8} {_fmt(entry['actor_weights']):<40} {err('actor_error'):>12}")
        lines.append(f"{'':>6}  {'ideal':8} {_fmt(entry['ideal_weights']):<40}")
        if entry["cx"] is not None:
            lines.append(f"{'':>6}  {'c_x':8} {entry['cx']:.4e}")
        if entry.get("theta_hat") is not None:
            lines.append(f"{'':>6}  {'theta^':8} {_fmt(entry['theta_hat']):<40} {err('theta_error'):>12}")
        if entry.get("input_gains_hat") is not None:  # identified g_i against the game's own
            lines.append(f"{'':>6}  {'g^':8} {_fmt(entry['input_gains_hat']):<40} {err('input_gains_error'):>12}")
        if entry.get("settled") is not None:
            verdict = "yes" if entry["settled"] else (NEVER_STARTED if entry.get("never_started") else "NO, still learning")
            lines.append(f"{'':>6}  {'settled':8} {verdict} (max |dW/dt| over the last 10 % of the run "
                         f"{entry['settle_rate']:.2e}/s, tolerance {summary['settle_tolerance']:g} x max(1, |W_c|))")
    return "\n".join(lines)


NEVER_STARTED = ("NO, never started: no weight moved (its critic waited for the identifier's model all run, "
                 "or every law was zero)")


def unsettled_warning(summary: dict) -> str | None:
    """One line naming the players still learning at the end, and one naming those that never
    started, or None."""
    players = [entry["player"] for entry in summary["players"]
               if entry.get("settled") is False and not entry.get("never_started")]
    idle = [entry["player"] for entry in summary["players"] if entry.get("never_started")]
    lines = []
    if players:
        lines.append(f"player(s) {players} had not settled by the end of the run (still learning): the table is not a "
                     "converged result; a longer run.duration helps")
    if idle:
        lines.append(f"player(s) {idle} never started learning (no weight moved): its identifier's first pair or, "
                     "with identify_inputs, its model of the g_i never came (a longer run, inputs that move: "
                     "identifier.excitation.mode: on)")
    return "\n".join(lines) or None


def no_learning(summary: dict) -> str | None:
    """The one line of a run in which no player learned (every one never started), or None."""
    entries = summary["players"]
    if not entries or not all(entry.get("never_started") for entry in entries):
        return None
    return ("no player learned: no weight moved all run (an identifier's first pair or, with identify_inputs, its "
            "model of the g_i never came: a run longer than identifier.window and identifier.excitation.duration, "
            "and inputs that move, identifier.excitation.mode: on); the weights are their initial ones, not a result")


def write_json(summary: dict, path) -> None:
    with open(path, "w") as handle:
        json.dump(summary, handle, indent=2)
        handle.write("\n")
