"""A sweep from start to end: the runs, their batches on an engine, the rows streamed to
``results.csv`` as batches finish, then the summary and the plots.

Ctrl-C (KeyboardInterrupt) keeps what is done: the rows of the finished batches are in the CSV,
and ``SweepResult.interrupted`` says the sweep did not end.
"""
from __future__ import annotations

import csv
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..core.runs.batched import batch_key
from ..core.errors import ConfigError
from ..core.results.progress import ProgressLine
from ..core.analysis.references import ideal_weights
from ..core.results.summary import true_drift_parameters
from .engines import Batch, engine_for
from .rows import METRICS, columns, row_of
from .spec import _check_key, Sampled, SweepSpec, expand, parse_initial_states, parse_sample, parse_set

MAX_BATCH = 256  # runs per batch: beyond it the arrays of a step leave the caches (bench sweep)
MIN_BATCH = 64  # below it a step's fixed cost of numpy calls dominates


@dataclass
class SweepResult:
    rows: list  # one dict per run done, in run order
    columns: list
    csv_path: Path
    summary: str
    plots: list = field(default_factory=list)
    wall_time_s: float = 0.0
    runs: int = 0  # runs the sweep has (rows may be fewer if interrupted)
    interrupted: bool = False
    engine: str = ""
    restarts: int = 0  # local pools restarted because a worker process died (their batches ran again)

    @property
    def diverged(self) -> list:
        return [row for row in self.rows if row["outcome"] == "diverged"]


def _values(mapping, parse, option):
    """{key: list or 'v1,v2'} or ['key=v1,v2', ...] -> {key: parsed}."""
    result = {}
    items = mapping.items() if isinstance(mapping, dict) else [(None, text) for text in mapping]
    for key, value in items:
        if key is None:
            key, value = parse(value, option)
        elif isinstance(value, str):
            key, value = parse(f"{key}={value}", option)
        else:
            _check_key(key, option)
            if not isinstance(value, (list, tuple)) or not len(value):
                raise ConfigError(option, f"{key}: needs a non-empty list of values, got {value!r}")
            value = list(value)
        if key in result:
            raise ConfigError(option, f"{key} is given twice")
        result[key] = value
    return result


def _samples(mapping):
    result = {}
    items = mapping.items() if isinstance(mapping, dict) else [(None, text) for text in mapping]
    for key, value in items:
        if key is None:
            key, value = parse_sample(value)
        elif not isinstance(value, Sampled):
            key, value = parse_sample(f"{key}={value}")
        if key in result:
            raise ConfigError("--sample", f"{key} is given twice")
        result[key] = value
    return result


def batches_of(runs, ideal, error_tolerance, nash_gap, workers: int, batch_size: int | None = None) -> list[Batch]:
    """Runs grouped by structure (``core.runs.batched.batch_key``), cut into batches: by default
    about four per worker, of ``MIN_BATCH`` to ``MAX_BATCH`` runs (fewer where there are not
    enough runs for every worker); a run that cannot be batched is its own."""
    groups = {}
    for run in runs:
        groups.setdefault(batch_key(run.config), []).append(run)
    batches = []
    for key, members in groups.items():
        # about four batches per worker, but not below MIN_BATCH runs unless that leaves a worker idle
        share = math.ceil(len(members) / workers)
        size = 1 if key is None else (batch_size or min(MAX_BATCH, max(math.ceil(share / 4), min(MIN_BATCH, share))))
        for start in range(0, len(members), size):
            chunk = members[start : start + size]
            batches.append(Batch(len(batches), [r.index for r in chunk], [r.config for r in chunk], ideal,
                                 error_tolerance, nash_gap))
    return batches


def _cell(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(repr(float(v)) for v in value) + "]"
    return value


def write_csv(path: Path, header, rows) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=header, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _cell(v) for k, v in row.items()})


def run(config, set=None, sample=None, samples: int = 10, sample_seed: int = 0, seeds: int = 0,
        initial_states=None, out="sweep", metric: str | None = None, nash_gap: bool = False,
        error_tolerance: float = 0.02, scheduler=None, workers: int | None = None, batch_size: int | None = None,
        plots: bool = True, progress=None, top: int = 5) -> SweepResult:
    """Run a sweep over the params file ``config`` and write ``out``/results.csv, summary.txt
    and the plots. ``set``: {key: [values]} (or ["key=v1,v2", ...]); ``sample``: {key:
    "log:LOW:HIGH"}; ``initial_states``: "random:K", "random:K:LOW:HIGH" or a list of states;
    ``scheduler``: a Dask scheduler address or Client (default: this machine's ``workers``
    processes, all cores; 1: in this process). ``progress``: a stream for the progress line
    (default stderr when it is a terminal)."""
    started = time.perf_counter()
    if not (isinstance(error_tolerance, (int, float)) and error_tolerance > 0):
        raise ConfigError("--error-tolerance", f"must be positive, got {error_tolerance!r}")
    if scheduler is not None and workers is not None:
        raise ConfigError("--workers", "is for the local processes; with --scheduler the cluster's workers run the batches")
    if batch_size is not None and batch_size < 1:
        raise ConfigError("--batch-size", f"must be a positive integer, got {batch_size}")
    if metric is not None and metric not in METRICS:
        raise ConfigError("--metric", f"must be one of {', '.join(METRICS)}, got {metric!r}")
    spec = SweepSpec(str(config), _values(set or {}, parse_set, "--set"), _samples(sample or {}), samples, sample_seed, seeds)
    runs_probe = expand(SweepSpec(str(config)))[0].config  # the file alone: its dimensions
    if initial_states is not None:
        spec.initial_states = (parse_initial_states(initial_states, runs_probe.game.state_dim)
                               if isinstance(initial_states, str) else ("list", [tuple(map(float, s)) for s in initial_states]))
        if spec.initial_states[0] == "list" and any(len(s) != runs_probe.game.state_dim for s in spec.initial_states[1]):
            raise ConfigError("--initial-states", f"each state needs {runs_probe.game.state_dim} values")
        if "run.initial_state" in spec.values or "run.initial_state" in spec.sampled:
            raise ConfigError("--initial-states", "run.initial_state is also given with --set or --sample")
    if nash_gap and metric is None:
        metric = "nash_gap"
    runs = expand(spec)
    base = runs[0].config
    game = base.game.build()
    ideal = ideal_weights(base.game, game)
    theta = true_drift_parameters(game)
    if metric is None:
        metric = "critic_error" if any(w is not None for w in ideal) else "bellman_rms"
    if metric in ("critic_error", "actor_error", "critic_below_time") and all(w is None for w in ideal):
        raise ConfigError("--metric", f"{metric} needs the ideal weights W*, which this game does not know; use bellman_rms")
    identified = any(s.identifier.enabled for r in runs for s in r.config.players)
    if metric == "theta_error" and not identified:
        raise ConfigError("--metric", "theta_error needs the identifier on (learner.identifier.enabled)")
    if metric == "nash_gap" and not nash_gap:
        raise ConfigError("--metric", "nash_gap needs --nash-gap")
    keys = list(dict.fromkeys([*spec.values, *spec.sampled, *(["seed"] if seeds else []),
                               *(["run.initial_state"] if spec.initial_states is not None else [])]))
    header = columns(keys, game.num_players, game.state_dim, nash_gap, identified)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "results.csv"
    engine = engine_for(scheduler, workers)
    batches = batches_of(runs, ideal, error_tolerance, nash_gap, engine.workers, batch_size)
    by_index = {r.index: r for r in runs}
    line = ProgressLine(stream=progress or sys.stderr, enabled=None if progress is None else True)
    rows, diverged, interrupted = [], 0, False
    line.show(f"sweep: 0/{len(runs)} runs  ({len(batches)} batches on {engine.name})", force=True)
    with open(csv_path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=header, extrasaction="ignore")
        writer.writeheader()
        handle.flush()
        try:
            for result in engine.results(batches):
                for index, outcome, gap in zip(result.indices, result.outcomes, result.gaps):
                    row = row_of(by_index[index], outcome, ideal, theta, gap)
                    rows.append(row)
                    diverged += row["outcome"] != "finished"
                    writer.writerow({k: _cell(v) for k, v in row.items()})
                handle.flush()
                elapsed = time.perf_counter() - started
                eta = elapsed / len(rows) * (len(runs) - len(rows))
                line.show(f"sweep: {len(rows)}/{len(runs)} runs  {elapsed:.0f} s  ETA {eta:.0f} s  "
                          f"diverged {diverged}", force=True)
            engine.close()
        except KeyboardInterrupt:
            interrupted = True
            engine.close(cancel=True)
        except BaseException:
            engine.close(cancel=True)
            raise
    line.done()
    rows.sort(key=lambda r: r["run"])
    write_csv(csv_path.with_suffix(".tmp"), header, rows)
    os.replace(csv_path.with_suffix(".tmp"), csv_path)  # in run order, once every row is in
    wall = time.perf_counter() - started
    result = SweepResult(rows, header, csv_path, "", wall_time_s=wall, runs=len(runs), interrupted=interrupted,
                         engine=engine.name, restarts=getattr(engine, "restarts", 0))
    result.summary = summarize(result, keys, metric, str(config), top)
    (out / "summary.txt").write_text(result.summary + "\n")
    if plots and rows:
        from .plots import plot

        result.plots = plot(rows, keys, metric, out)
    return result


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(f"{float(v):.3g}" for v in value) + "]"
    return str(value)


def _parameters(row, keys) -> str:
    parts = []
    for key in keys:
        if key == "run.initial_state":
            values = [row[k] for k in sorted(r for r in row if r.startswith("x0_"))]
            parts.append(f"x0={_fmt(values)}")
        else:
            parts.append(f"{key}={_fmt(row.get(key))}")
    return " ".join(parts) if parts else "(the file's own settings)"


def summarize(result: SweepResult, keys, metric: str, config: str, top: int = 5) -> str:
    rows = result.rows
    finished = [r for r in rows if r["outcome"] == "finished"]
    diverged = [r for r in rows if r["outcome"] == "diverged"]
    failed = [r for r in rows if r["outcome"] == "error"]
    refused = [r for r in rows if r["outcome"] == "refused"]
    converged = [r for r in finished if r["converged"]]
    lines = [f"sweep of {config}: {len(rows)} of {result.runs} runs in {result.wall_time_s:.1f} s ({result.engine})"
             + ("  INTERRUPTED: the rows of the finished batches are kept" if result.interrupted else ""),
             f"  finished {len(finished)} (converged, every player settled: {len(converged)}), diverged {len(diverged)}, "
             f"failed {len(failed)}, refused {len(refused)}"]
    ranked = sorted((r for r in finished if r.get(metric) is not None), key=lambda r: r[metric])
    if ranked:
        lines.append(f"best {min(top, len(ranked))} by {metric} ({METRICS[metric]}):")
        for r in ranked[:top]:
            settled = "settled" if r["converged"] else "NOT settled"
            lines.append(f"  run {r['run']:>5}  {metric} {_fmt(r[metric])}  {settled}  {_parameters(r, keys)}")
    if diverged:
        shown = ", ".join(f"run {r['run']} at t = {_fmt(r['diverged_at'])} s ({_parameters(r, keys)})" for r in diverged[:3])
        more = f" and {len(diverged) - 3} more" if len(diverged) > 3 else ""
        lines.append(f"diverged: {shown}{more}")
    if failed:
        lines.append(f"failed: run {failed[0]['run']}: {failed[0]['note']}" + (f" and {len(failed) - 1} more" if len(failed) > 1 else ""))
    if refused:
        lines.append(f"refused: run {refused[0]['run']} ({_parameters(refused[0], keys)}): {refused[0]['note']}"
                     + (f" and {len(refused) - 1} more" if len(refused) > 1 else ""))
    return "\n".join(lines)
