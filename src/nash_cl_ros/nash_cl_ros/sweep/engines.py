"""Where batches run: in this process, on the machine's cores (processes), or on a Dask
distributed cluster (``dask scheduler`` / ``dask worker``). A batch is one task; its result comes
back as soon as it is done, in whatever order the batches finish.

A lost worker loses only its batch: on a Dask cluster the scheduler gives the tasks of a worker
that left to another (``distributed.scheduler.allowed-failures`` times); locally a pool whose
process died is restarted and the unfinished batches resubmitted (``LOCAL_RETRIES`` times).
"""
from __future__ import annotations

import os
import signal
import socket
import time
import uuid
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
import multiprocessing

import numpy as np

from ..core.runs.batched import run_batch
from ..core.errors import ConfigError

LOCAL_RETRIES = 3


@dataclass
class Batch:
    """Runs to advance together (or one by one where they cannot be batched)."""

    number: int
    indices: list  # the runs' numbers
    configs: list  # their GameConfigs
    ideal: list | None  # W_i* per player (None where unknown)
    error_tolerance: float
    nash_gap: bool = False


@dataclass
class BatchResult:
    number: int
    indices: list
    outcomes: list  # core.runs.batched.RunOutcome per run
    gaps: list  # eps_i per player per run (None without --nash-gap or for a run that did not finish)
    wall_time_s: float
    host: str = field(default_factory=socket.gethostname)
    pid: int = field(default_factory=os.getpid)


def execute(batch: Batch) -> BatchResult:
    """Run one batch (what a worker does)."""
    started = time.perf_counter()
    game = batch.configs[0].game.build()
    outcomes = run_batch(batch.configs, batch.ideal, batch.error_tolerance, game)
    gaps = [None] * len(outcomes)
    if batch.nash_gap:
        from ..core.analysis.nash_gap import nash_gap

        for k, (config, outcome) in enumerate(zip(batch.configs, outcomes)):
            if outcome.finished:
                gap = nash_gap(game, outcome.actor, np.asarray(config.run.initial_state, float)[None])
                gaps[k] = [player.epsilon for player in gap.players]
    return BatchResult(batch.number, batch.indices, outcomes, gaps, time.perf_counter() - started)


class InProcessEngine:
    """Batches one after the other in this process (``workers=1``)."""

    name = "this process"
    workers = 1

    def results(self, batches):
        for batch in batches:
            yield execute(batch)

    def close(self, cancel: bool = False) -> None:
        pass


def _ignore_interrupt() -> None:  # Ctrl-C is the driver's to handle: it ends the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalEngine:
    """Batches spread over ``workers`` processes of this machine."""

    def __init__(self, workers: int | None = None):
        self.workers = workers or os.cpu_count() or 1
        self.name = f"local, {self.workers} processes"
        self.restarts = 0  # pools restarted after a worker process died
        self._pool = None

    def _start(self):
        # one BLAS thread per worker: the workers are the parallelism (read by the spawned processes)
        for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(name, "1")
        self._pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("spawn"),
                                         initializer=_ignore_interrupt)

    def results(self, batches):
        pending = {batch.number: batch for batch in batches}
        retries = 0
        while pending:
            self._start()
            try:  # a worker may die while the batches are still being submitted, too
                futures = {self._pool.submit(execute, batch): number for number, batch in pending.items()}
                while futures:
                    done, _ = wait(futures, return_when=FIRST_COMPLETED)
                    for future in done:
                        number = futures.pop(future)
                        result = future.result()
                        pending.pop(number)
                        yield result
            except BrokenProcessPool:
                retries += 1
                self.restarts += 1
                self.close(cancel=True)
                if retries > LOCAL_RETRIES:
                    raise RuntimeError(f"the local worker processes died {retries} times; {len(pending)} batches not run") from None
            else:
                self.close()

    def close(self, cancel: bool = False) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        if cancel:  # end the workers now rather than after their batches
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
        pool.shutdown(wait=True, cancel_futures=cancel)


class DaskEngine:
    """Batches as tasks of a Dask distributed cluster: ``scheduler`` is its address
    (``tcp://HOST:8786``) or a ``distributed.Client``."""

    def __init__(self, scheduler, timeout: float = 30.0):
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - a dependency of the project
            raise ConfigError("--scheduler", "needs dask[distributed] (pip install -r requirements.txt)") from None
        self._own = not isinstance(scheduler, Client)
        if self._own:
            _reachable(str(scheduler))
        try:
            self.client = Client(scheduler, timeout=timeout) if self._own else scheduler
        except (OSError, TimeoutError) as exc:
            raise ConfigError("--scheduler", f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        info = self.client.scheduler_info()
        workers = info.get("workers", {})
        self.workers = max(1, sum(w.get("nthreads", 1) for w in workers.values()))
        self.name = f"Dask cluster {self.client.scheduler.address}, {len(workers)} workers"
        self._futures = []

    def results(self, batches):
        from distributed import as_completed

        token = uuid.uuid4().hex[:8]
        self._futures = [self.client.submit(execute, batch, key=f"nash-cl-sweep-{token}-{batch.number}", pure=False)
                         for batch in batches]
        for future in as_completed(self._futures):
            yield future.result()
            future.release()

    def close(self, cancel: bool = False) -> None:
        if cancel and self._futures:
            self.client.cancel(self._futures)
        self._futures = []
        if self._own:
            self.client.close()


def _reachable(address: str) -> None:
    """A refused tcp://HOST:PORT in one line now, not after the client's connect timeout."""
    if not address.startswith("tcp://"):
        raise ConfigError("--scheduler", f"expected tcp://HOST:PORT, got {address!r}")
    host, _, port = address[len("tcp://"):].rpartition(":")
    if not host or not port.isdigit():
        raise ConfigError("--scheduler", f"expected tcp://HOST:PORT, got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=10).close()
    except OSError as exc:
        raise ConfigError("--scheduler", f"cannot reach the Dask scheduler at {address}: {exc.strerror or exc}") from None


def engine_for(scheduler=None, workers: int | None = None):
    if scheduler is not None:
        return DaskEngine(scheduler)
    if workers is not None and workers < 1:
        raise ConfigError("--workers", f"must be a positive integer, got {workers}")
    if workers == 1:
        return InProcessEngine()
    return LocalEngine(workers)
