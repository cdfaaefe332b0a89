"""simulate: the monolithic closed-loop simulator on a params file."""
from __future__ import annotations

import sys
import time

import numpy as np

from ..core.config.sections import ProbingSettings, load_params_file
from ..core.analysis.references import ideal_weights
from ..core.learning.identifier import identifier_warnings
from ..core.results.progress import ProgressLine, progress_text
from ..core.runs.simulator import Simulator
from ..core.results.summary import format_table, no_learning, summarize, unsettled_warning, write_json


def add_arguments(parser) -> None:
    parser.add_argument("--config", default="config/two_player.yaml", help="ROS 2 params file (default %(default)s)")
    parser.add_argument("--duration", type=float, help="simulated seconds (default: run.duration)")
    parser.add_argument("--integrator", choices=("euler", "rk4"), help="override run.integrator")
    parser.add_argument("--no-extrapolation", action="store_true", help="baseline: drop every extrapolation point")
    parser.add_argument(
        "--compare-baseline", action="store_true",
        help="also run the baseline without extrapolation points and print both error histories side by side",
    )
    parser.add_argument(
        "--probing", type=float, default=0.0, metavar="A",
        help="baseline only: add A * sum_k sin(w_k t) (w = 1, 3.7, 7.3, 11.1 rad/s) to every input for the first half of the run",
    )
    parser.add_argument("--measurement-noise", type=float, metavar="SIGMA", help="override run.measurement_noise")
    parser.add_argument("--json", metavar="FILE", help="write the summary as JSON (with \"diverged\": null, or where the run left its bounds)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument("--nash-gap", action="store_true",
                        help="also print each player's gain from deviating alone (eps-Nash) for the learned weights")


def run(args) -> int:
    overrides = {}
    if args.duration is not None:
        overrides["duration"] = args.duration
    if args.integrator:
        overrides["integrator"] = args.integrator
    if args.measurement_noise is not None:
        overrides["measurement_noise"] = args.measurement_noise
    config = load_params_file(args.config, overrides)
    if args.no_extrapolation:
        config = _baseline(config, args.probing)
    if args.compare_baseline:
        print(compare_with_baseline(config, _baseline(config, args.probing)))
        return 0
    simulator = Simulator(config)
    for warning in simulator.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    line = ProgressLine(stream=sys.stderr, enabled=False if args.quiet else None)  # a terminal only; nothing when piped
    trajectory = simulator.run(progress=_progress(line, config, simulator.game) if line.enabled else None)
    line.done()
    summary = summarize(
        config, simulator.game, trajectory.final_learner.critic, trajectory.final_learner.actor,
        trajectory.final_state, trajectory.steps * config.run.time_step, trajectory.steps, trajectory.wall_time_s,
        cx=trajectory.cx[-1], extra={"integrator": config.run.integrator},
        theta_hat=None if trajectory.final_identifiers is None else [None if s is None else s.theta for s in trajectory.final_identifiers],
        diverged=trajectory.diverged, settle_rate=trajectory.settle_rate, settled=trajectory.settled,
        input_gains_hat=None if trajectory.final_identifiers is None else [
            s.input_gains if s is not None and s.input_gains_identified else None for s in trajectory.final_identifiers],
    )
    if trajectory.diverged is not None:  # an outcome, not a result: one line, no table
        print(f"simulate: DIVERGED: {trajectory.diverged.line()}", file=sys.stderr)
        if args.json:
            write_json(summary, args.json)
        return 1
    idle = no_learning(summary)
    if idle:  # an outcome, not a result: one line, no table
        print(f"simulate: NO LEARNING: {idle}", file=sys.stderr)
        if args.json:
            write_json(summary, args.json)
        return 1
    print(format_table(summary))
    warning = unsettled_warning(summary)
    for line in (warning.splitlines() if warning else ()):
        print(f"warning: {line}", file=sys.stderr)
    for line in identifier_warnings(trajectory.final_identifiers):
        print(f"warning: {line}", file=sys.stderr)
    if args.json:
        write_json(summary, args.json)
    if args.nash_gap:
        from . import nash_gap

        # the policies the players applied: with identify_inputs, eq. Vu with their final g_hat_j
        print(nash_gap.format_table(nash_gap.gap_of(config, simulator.player_game, trajectory.final_learner.actor)))
    return 0


def _progress(line, config, game, after_s: float = 1.0):
    """The run_game progress line, shown once the run has taken ``after_s`` wall seconds."""
    ideal = ideal_weights(config.game, game)
    started = time.perf_counter()
    duration = config.run.duration

    def show(t, delta, critic):
        elapsed = time.perf_counter() - started
        if elapsed < after_s or not line.due():
            return
        errors = [None if w is None else float(np.abs(critic[i] - w).max()) for i, w in enumerate(ideal)]
        line.show(progress_text(t, duration, elapsed, [float(d) for d in delta], errors), force=True)

    return show


PROBING_FREQUENCIES = (1.0, 3.7, 7.3, 11.1)


def _baseline(config, amplitude: float):
    probing = ProbingSettings(amplitude, PROBING_FREQUENCIES, 0.5 * config.run.duration) if amplitude > 0 else None
    return config.without_extrapolation(probing)


def compare_with_baseline(config, baseline_config) -> str:
    """Critic errors max|W_ci - W_i*| over time, concurrent learning against the baseline."""
    runs = []
    for cfg in (config, baseline_config):
        simulator = Simulator(cfg)
        runs.append((simulator.run(), simulator.game))
    ideal = ideal_weights(config.game, runs[0][1])
    if any(w is None for w in ideal):
        return "the ideal weights of this game are unknown: nothing to compare against"
    ideal = np.array(ideal)
    times = runs[0][0].time
    marks = sorted({float(t) for t in np.linspace(0, times[-1], 11)} | {1.5})
    lines = [f"max |W_ci - W_i*| per player: concurrent learning (CL) vs no extrapolation points (baseline)",
             f"{'t [s]':>7} | " + " | ".join(f"CL p{i + 1:<6} base p{i + 1:<4}" for i in range(len(ideal)))]
    for t in marks:
        k = int(np.argmin(np.abs(times - t)))
        cells = []
        for i in range(len(ideal)):
            cells.append(" ".join(f"{np.abs(run.critic[k, i] - ideal[i]).max():.2e}".rjust(9) for run, _ in runs))
        lines.append(f"{times[k]:7.2f} | " + " | ".join(cells))
    return "\n".join(lines)
