"""bench sweep: run-steps per second of the batched core (core/runs/batched.py) at 1, 10, 100 and 1000
runs of the default game against serial ``simulate`` (Simulator.run) measured in the same run;
the memory a run needs; a whole sweep of 1000 runs of the default 10 s game on every core; and
how far a batched run-step is from the arithmetic it does.

Every measurement runs in a fresh process with one BLAS thread (as the sweep's workers do), so
that the numbers are per core. Ratios are measured in this one run; absolute times are context
(the machine is shared and noisy).
"""
from __future__ import annotations

import math
import multiprocessing
import os
import time
import tracemalloc
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

DEFAULT_CONFIG = Path(__file__).resolve().parents[4] / "config" / "two_player.yaml"
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def _configs(count: int, duration: float):
    """``count`` runs of the default game, eta_a1 spread over [5, 10] (every one learns)."""
    from ..sweep.spec import SweepSpec, expand

    values = [float(v) for v in np.linspace(5.0, 10.0, count)] if count > 1 else [10.0]
    spec = SweepSpec(str(DEFAULT_CONFIG), {"learner.eta_a1": values, "run.duration": [duration]})
    return [run.config for run in expand(spec)]


def _serial(duration: float, repeats: int) -> tuple[float, float]:
    """Best wall and CPU seconds per step of Simulator.run on the default game."""
    from ..core.runs.simulator import Simulator

    config = _configs(1, duration)[0]
    simulator = Simulator(config)
    wall = cpu = math.inf
    for _ in range(repeats):
        started = time.process_time()
        wall = min(wall, simulator.run().wall_time_s / config.run.num_steps)
        cpu = min(cpu, (time.process_time() - started) / config.run.num_steps)
    return wall, cpu


def _batched(count: int, duration: float, repeats: int) -> float:
    """Best wall seconds per run-step of BatchedRuns.run on ``count`` runs."""
    from ..core.runs.batched import BatchedRuns

    configs = _configs(count, duration)
    game = configs[0].game.build()
    best = math.inf
    for _ in range(repeats):
        batch = BatchedRuns(configs, game)
        started = time.perf_counter()
        outcomes = batch.run()
        wall = time.perf_counter() - started
        run_steps = sum(o.steps for o in outcomes)
        best = min(best, wall / run_steps)
    return best


def _memory(counts=(100, 1000), steps: int = 20) -> tuple[float, float]:
    """Bytes per run: of the batch's arrays at their peak during a step (tracemalloc, numpy
    reports its allocations) and of a run's validated config (the driver keeps one per run)."""
    from ..core.runs.batched import BatchedRuns
    from ..core.config.sections import load_params_file  # noqa: F401  (imported before the measurement)

    peaks = []
    for count in counts:
        configs = _configs(count, steps * 0.001)
        game = configs[0].game.build()
        tracemalloc.start()
        BatchedRuns(configs, game).run()
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    tracemalloc.start()
    configs = _configs(counts[-1], 1.0)
    config_bytes = tracemalloc.get_traced_memory()[0] / counts[-1]
    tracemalloc.stop()
    del configs
    return (peaks[-1] - peaks[0]) / (counts[-1] - counts[0]), config_bytes


def _peak_flops(size: int = 384, repeats: int = 5) -> float:
    """This process's BLAS (one thread): floating-point operations per second of a square matmul."""
    a, b = np.random.default_rng(0).normal(size=(2, size, size))
    best = math.inf
    for _ in range(repeats):
        started = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - started)
    return 2.0 * size ** 3 / best


def _flops_per_run_step() -> int:
    """Multiply-adds of one batched step of one run of the default game, times 2: the points'
    products (omega, the costs, Gamma omega, omega' W_c, rho, the critic sum, the actor's coupling
    table and its contraction) and slot 0's; elementwise updates left out (a lower bound)."""
    from ..core.config.sections import load_params_file

    config = load_params_file(DEFAULT_CONFIG)
    N, p = config.game.num_players, config.game.basis_size
    M = max(len(s.extrapolation.build(config.game.state_dim)) for s in config.players)
    C, D = 1 + N * p, 1 + p * N * p
    points = N * M * (p * C + D + p * p + 3 * p + p * N * p) + N * p * N * p
    slot = N * (p * p + 3 * p) + 4 * N * N * p
    return 2 * (points + slot)


def _cpu_seconds() -> float:
    import resource

    return sum(resource.getrusage(who).ru_utime + resource.getrusage(who).ru_stime
               for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))


def _sweep(count: int, duration: float, workers: int) -> tuple[float, float]:
    """Wall and CPU seconds (this process and its workers) of a whole sweep of ``count`` runs
    (sweep.run, local engine)."""
    import tempfile

    from .. import sweep

    values = [float(v) for v in np.linspace(5.0, 10.0, count)]
    with tempfile.TemporaryDirectory() as out:
        cpu = _cpu_seconds()
        started = time.perf_counter()
        result = sweep.run(str(DEFAULT_CONFIG), set={"learner.eta_a1": values, "run.duration": [duration]}, out=out,
                           workers=workers, plots=False, progress=open(os.devnull, "w"))
        wall = time.perf_counter() - started
        cpu = _cpu_seconds() - cpu  # the pool's workers are reaped by the end of sweep.run
    finished = sum(r["outcome"] == "finished" for r in result.rows)
    if finished != count:
        raise RuntimeError(f"bench sweep: {count - finished} of the {count} runs did not finish")
    return wall, cpu


def _child():
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    return ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"))


def _in_child(function, *args):
    with _child() as pool:
        return pool.submit(function, *args).result()


def run(args) -> int:
    quick = getattr(args, "quick", False)
    cores = os.cpu_count() or 1
    duration = 0.2 if quick else 1.0  # of the batched measurements
    counts = (1, 10, 100) if quick else (1, 10, 100, 1000)
    print(f"# bench sweep ({'quick' if quick else 'full'}): default game ({DEFAULT_CONFIG.name}), "
          f"every measurement in a fresh process with one BLAS thread")
    print(f"load average at the start: {os.getloadavg()[0]:.1f} ({cores} cores)")
    serial, serial_cpu = _in_child(_serial, 2.0 if quick else 10.0, 2)
    print(f"serial simulate (Simulator.run, {2.0 if quick else 10.0:g} s game, best of 2): {1 / serial:9.0f} steps/s  "
          f"({serial * 1e6:.1f} us/step wall, {serial_cpu * 1e6:.1f} us/step CPU)")
    print(f"batched core, one process, {duration:g} s of the game per run (best of 2):")
    print(f"{'runs':>6} | {'run-steps/s':>12} | {'us/run-step':>11} | x serial")
    per_step = {}
    for count in counts:
        cost = per_step[count] = _in_child(_batched, count, duration, 2 if count < 1000 else 1)
        print(f"{count:>6} | {1 / cost:12.0f} | {cost * 1e6:11.2f} | {serial / cost:7.1f}x")
    best = min(per_step.values())
    bytes_per_run, config_bytes = _in_child(_memory)
    print(f"memory per run: {bytes_per_run / 1024:.1f} KiB of arrays in a step (peak, 1000 vs 100 runs) + "
          f"{config_bytes / 1024:.1f} KiB for its config in the driver; 10 000 runs: "
          f"{(bytes_per_run * 256 * cores + config_bytes * 10000) / 2 ** 20:.0f} MiB "
          f"(batches of at most 256 runs on {cores} cores)")
    flops, peak = _flops_per_run_step(), _in_child(_peak_flops)
    floor = flops / peak
    print(f"arithmetic: {flops} flops per run-step (the products of the laws); this BLAS does "
          f"{peak / 1e9:.2f} GFLOP/s on one core (384 x 384 matmul), so a run-step needs at least "
          f"{floor * 1e6:.2f} us; the best batched run-step took {best * 1e6:.2f} us, {best / floor:.1f}x that floor")
    count, game_s = (100, 2.0) if quick else (1000, 10.0)
    wall, cpu = _sweep(count, game_s, cores)
    steps = count * round(game_s / 0.001)
    serial_wall = steps * serial
    target = " (target: under 60 s)" if not quick else ""
    print(f"whole sweep: {count} runs of the {game_s:g} s default game on {cores} processes: {wall:.1f} s wall{target}, "
          f"{steps / wall:.0f} run-steps/s; serial simulate would take {serial_wall:.0f} s: {serial_wall / wall:.1f}x "
          f"(target >= 16x)")
    print(f"  CPU: {cpu:.1f} s in all ({cpu / wall:.2f} cores busy on average; the rest went to the machine's other "
          f"work, load average now {os.getloadavg()[0]:.1f}); per CPU second {steps * serial_cpu / cpu:.1f}x serial simulate")
    return 0
