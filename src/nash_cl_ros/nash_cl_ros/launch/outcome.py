"""What a run came to, said once: DIVERGED, FAILED (unfinished) or the per-player table
(``outcome``); the table's and --json's content (``_summary``), what the nodes refused
(``rejection_report``) and the warnings beside a finished run's table (``_warnings``).
"""
from __future__ import annotations

import os
import sys

import numpy as np

from ..core.results.summary import format_table, no_learning, summarize, unsettled_warning, write_json
from ..core.learning.settling import SETTLE_WINDOW
from ..core.runs.divergence import Divergence
from ..graph.message_checks import merge_counts
from .plan import Plan
from .watch import Monitor, Watched


def outcome(plan: Plan, watched: Watched, marks: dict, command_wall: float) -> int:
    """What the run came to, said once: DIVERGED, FAILED (unfinished) or the result table;
    --json in every case. Returns the exit code."""
    args, run_settings = plan.args, plan.config.run
    monitor, failed, interrupted = watched.monitor, watched.failed, watched.interrupted
    if plan.record:
        print(f"run_game: recorded to {plan.out_dir}")
    diagnostics = [f if f is not None else d for f, d in zip(monitor.final, monitor.diagnostics)]
    state = monitor.state
    diverged = None if monitor.diverged is None else Divergence(
        monitor.diverged.time, f"{monitor.diverged.node}: {monitor.diverged.what}", monitor.diverged.value, monitor.diverged.bound)
    if any(d is None for d in diagnostics) or state is None:
        if diverged is not None:  # it diverged before every player had reported a learning state
            print(f"run_game: DIVERGED: {diverged.line()}", file=sys.stderr)
            if args.json:
                write_json({"diverged": diverged.as_dict(), "players": None}, args.json)
        else:
            print("run_game: no result (the graph did not run)", file=sys.stderr)
        return 130 if interrupted else 1
    summary = _summary(plan, monitor, diagnostics, diverged, marks, command_wall)
    if diverged is not None:
        # An outcome, not a result: the one line, then what there is under a heading that says so.
        print(f"run_game: DIVERGED: {diverged.line()}", file=sys.stderr, flush=True)
        print(f"DIVERGED at t = {diverged.time:.6g} s: each player's last learning state before the run stopped "
              "(not a result)")
        print(format_table(summary), flush=True)
        if args.json:
            write_json(summary, args.json)
        return 130 if interrupted else 1
    if failed or interrupted:  # an unfinished run: no table of it; --json says finished false
        why = "interrupted" if interrupted else ", ".join(
            "timed out" if child is None else f"{child.name} exited with code {watched.codes.get(child.name)}" for child in failed)
        print(f"run_game: FAILED: the run did not finish ({why}) at t = {state.time:.6g} s of {run_settings.duration:g} s; "
              "its last learning states are in --json, not a result", file=sys.stderr)
        if args.json:
            write_json({**summary, "finished": False}, args.json)
        return 130 if interrupted else 1
    idle = no_learning(summary)
    if idle:  # an outcome, not a result: one line, no table; --json has the players' states
        print(f"run_game: NO LEARNING: {idle}", file=sys.stderr)
        if args.json:
            write_json(summary, args.json)
        return 1
    print(format_table(summary))
    _warnings(summary, diagnostics, run_settings, [p.identifier.input_gain_tolerance for p in plan.config.players])
    if args.json:
        write_json(summary, args.json)
    return 1 if any(code not in (0, None) for name, code in watched.codes.items()
                    if name != "recorder" and name not in watched.lingering) else 0


def _summary(plan: Plan, monitor: Monitor, diagnostics, diverged, marks: dict, command_wall: float) -> dict:
    """The table's and --json's content (the schema of simulate --json, plus the graph's own)."""
    config, state, N, p = plan.config, monitor.state, plan.config.game.num_players, plan.config.game.basis_size
    critic = np.array([np.asarray(d.critic_weights) for d in diagnostics]).reshape(N, p)
    actor = np.array([np.asarray(d.actor_weights) for d in diagnostics]).reshape(N, p)
    # Wall time on the plant's clock (header stamps) from the first state this launcher saw
    # to the last, scaled to all steps (it samples the state, it does not take every one).
    last_stamp = state.header.stamp.sec + 1e-9 * state.header.stamp.nanosec
    first_step, first_stamp = monitor.first_state
    wall = (last_stamp - first_stamp) * state.step / (state.step - first_step) if state.step > first_step else 0.0
    # Start-up: the command to State 0 (its stamp, from the first state seen and the step
    # rate); shut-down: the last state to the last node process's exit (recorder included).
    first_state_stamp = first_stamp - (wall / state.step * first_step if state.step else 0.0)
    startup_s = first_state_stamp - command_wall
    shutdown_s = marks["all_exited"] - last_stamp
    if os.environ.get("NASH_CL_TIMELINE"):
        events = {"command": command_wall, **marks, "first_state": first_state_stamp, "last_state": last_stamp}
        if monitor.finished_wall is not None:
            events["finished_seen"] = monitor.finished_time
        print("run_game timeline: " + ", ".join(f"{k} {v - command_wall:+.3f}" for k, v in sorted(events.items(), key=lambda kv: kv[1])),
              file=sys.stderr)
    # Whether the samples reached the last tenth of the run, where a player judges its settling
    # (core.learning.settling): a realtime plant that could not keep its rate ends short of it,
    # and its players' "not settled" would say nothing of their learning.
    reached_window = state.time >= (1.0 - SETTLE_WINDOW) * config.run.duration - config.run.period
    return summarize(
        config, plan.game, critic, actor, np.asarray(state.x), state.time, euler_steps(config.run, state), wall,
        cx=[d.cx for d in diagnostics],
        theta_hat=[np.asarray(d.theta_hat) if len(d.theta_hat) else None for d in diagnostics],
        input_gains_hat=[np.asarray(d.input_gains_hat) if d.input_gains_identified and len(d.input_gains_hat) else None
                         for d in diagnostics],
        diverged=diverged, settle_rate=[d.settle_rate for d in diagnostics],
        settled=[d.settled if d.final and reached_window else None for d in diagnostics],
        extra={
            "mode": config.run.mode,
            "integrator": "euler",
            "namespace": plan.namespace,
            "recording": plan.out_dir if plan.record else None,
            "finished": monitor.finished_wall is not None,
            "samples": int(state.step),
            "learning_steps": [int(d.step) * config.run.substeps for d in diagnostics],
            "final_results": [bool(d.final) for d in diagnostics],  # each player's own last learning state
            "late_steps": [int(d.late_steps) for d in diagnostics],
            "lost_messages": [int(d.lost_messages) for d in diagnostics],
            **realtime_report(config, state, diagnostics, wall),
            "startup_s": round(startup_s, 3),
            "shutdown_s": round(shutdown_s, 3),
            **rejection_report(monitor, diagnostics),
        },
    )


def _warnings(summary: dict, diagnostics, run_settings, gain_tolerances=None) -> None:
    """What a finished run's table needs said beside it: unsettled players, rows that are not
    final, an identifier that did not identify, realtime late steps."""
    warning = unsettled_warning(summary)
    for line in (warning.splitlines() if warning else ()):
        print(f"run_game: warning: {line}", file=sys.stderr)
    not_final = [i + 1 for i, d in enumerate(diagnostics) if not d.final]
    if not_final:
        print(f"run_game: warning: no final diagnostics of player(s) {not_final}: their rows are their last "
              "checkpoints, from before the end of the run", file=sys.stderr)
    for i, d in enumerate(diagnostics):
        if len(d.theta_hat) and not d.identifier_identified:
            unknowns = len(d.theta_hat) + (len(d.input_gains_hat) if d.input_gains_identified else 0)
            print(f"run_game: warning: player {i + 1}'s identifier stack does not identify theta (rank {d.identifier_rank} of "
                  f"{unknowns}, lambda_min {d.identifier_lambda_min:.2e}); excitation helps", file=sys.stderr)
        if gain_tolerances and len(d.input_gain_mismatch) and max(d.input_gain_mismatch) > gain_tolerances[i]:
            each = ", ".join(f"g_{j + 1} {100 * m:.0f} %" for j, m in enumerate(d.input_gain_mismatch))
            print(f"run_game: warning: player {i + 1}: the recorded response departs from the given input gains ({each} "
                  "off): check g_i (a mass, a sign, the joints' order), or set identifier.identify_inputs: true", file=sys.stderr)
    if run_settings.mode == "realtime":
        late = summary["late_samples"]
        rate = summary["sample_rate"]
        print((f"samples at {rate['kept_hz']:.0f} Hz ({100 * rate['kept']:.1f} % of the {rate['asked_hz']:g} Hz asked); "
               if rate["kept"] is not None else "")
              + f"late samples {late['total']}/{late['samples']} ({100 * late['fraction']:.2f} %; by player "
              + ", ".join(f"P{i + 1} {n}" for i, n in enumerate(late["by_player"])) + "); latency "
              + ", ".join(f"P{i + 1} mean {1e3 * x['mean']:.3f} p99 {1e3 * x['p99']:.3f} max {1e3 * x['max']:.3f} ms"
                          for i, x in enumerate(summary["latency"]))
              + "; learning lag " + ", ".join(f"P{i + 1} {lag:.3g} s" for i, lag in enumerate(summary["learning_lag"]))
              + "; lost messages " + ", ".join(f"P{i + 1} {d.lost_messages}" for i, d in enumerate(diagnostics)))
        if late["fraction"] > 0.1:
            print(f"run_game: warning: {100 * late['fraction']:.0f} % of the samples were late; this machine does not "
                  f"sustain {run_settings.rate:g} Hz with this graph: lower it with --control-rate, or --one-process "
                  f"(bench realtime prints the late fraction and the rate kept by rate)", file=sys.stderr)
        elif rate["kept"] is not None and rate["kept"] < 0.9:
            print(f"run_game: warning: the plant or robot kept {100 * rate['kept']:.0f} % of the {run_settings.rate:g} Hz "
                  f"asked: the process that hosts it could not keep up; lower it with --control-rate (bench realtime "
                  f"prints the late fraction and the rate kept by rate)", file=sys.stderr)


def euler_steps(run, state) -> int:
    """The run's steps as simulate counts them, Euler steps of run.time_step: the newest state's
    step at one step a sample (as before); with run.sample_period, its time over run.time_step
    (a plant's k x S; a realtime robot's samples need not come one every period)."""
    if run.substeps == 1:
        return int(state.step)
    return int(round(state.time / run.time_step))


def realtime_report(config, state, diagnostics, wall: float = 0.0) -> dict:
    """Realtime: the late samples where the deadline is (the plant's or robot side's count in the
    newest state), the sample rate the plant or robot kept over the run's ``wall`` seconds
    (a tick it could not keep is a sample fewer, not a late one), each player's latency from a
    state's stamp to its control and its learning lag; empty in lockstep."""
    if config.run.mode != "realtime":
        return {}
    samples = int(state.step)
    kept = samples / wall if wall > 0 else None  # None: the watch took too few states to time them
    total = int(state.late_samples)
    by_player = [int(n) for n in state.late_by_player] or [0] * len(diagnostics)
    return {
        "late_samples": {"total": total, "samples": samples, "fraction": total / samples if samples else 0.0,
                         "by_player": by_player},
        "sample_rate": {"asked_hz": float(config.run.rate), "kept_hz": kept,
                        "kept": None if kept is None else kept / config.run.rate},
        "latency": [{"mean": d.latency_mean, "p99": d.latency_p99, "max": d.latency_max, "count": int(d.latency_count)}
                    for d in diagnostics],
        "learning_lag": [float(d.learning_lag) for d in diagnostics],
    }


def rejection_report(monitor: Monitor, diagnostics) -> dict:
    """What the nodes refused (graph.message_checks), by node and reason, and the publishers
    they reported beside their sources: from the plant's last state, the coordinator's
    status and each player's final diagnostics."""
    by_node = {}
    if monitor.state is not None:
        by_node["plant"] = merge_counts((monitor.state.rejected_reasons, monitor.state.rejected_counts))
    if monitor.status is not None:
        by_node["coordinator"] = merge_counts((monitor.status.rejected_reasons, monitor.status.rejected_counts))
    conflicts = list(monitor.status.source_conflicts) if monitor.status is not None else []
    for i, d in enumerate(diagnostics):
        by_node[f"player_{i + 1}"] = merge_counts((d.rejected_reasons, d.rejected_counts))
        conflicts += [c for c in d.source_conflicts if c not in conflicts]
    if monitor.refused_states or monitor.refused_status:
        by_node["run_game"] = {stream: count for stream, count in
                               (("state", monitor.refused_states), ("status", monitor.refused_status)) if count}
    total = merge_counts(*[(list(c), list(c.values())) for c in by_node.values()])
    return {"rejected": by_node, "rejected_total": total, "source_conflicts": conflicts}
