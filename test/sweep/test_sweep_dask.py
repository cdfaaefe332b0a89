"""A sweep on real Dask clusters gives the table of the local run: a LocalCluster, and a
`dask scheduler` with two `dask worker` processes over loopback TCP; a worker killed while it
runs a batch loses no run."""
import csv
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

from support.diverging_game import write_diverging_game

from nash_cl_ros import sweep

distributed = pytest.importorskip("distributed")  # a pinned dependency: skipped only in a broken environment
START_TIMEOUT = 120  # s: a scheduler and its workers up, under load
GAINS = {"learner.eta_a1": [1, 100, 2, 3, 1.5, 2.5]}  # eta_a1 = 100 diverges at t = 2.2 s


def read_rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def assert_same_table(rows, reference):
    assert len(rows) == len(reference)
    for row, ref in zip(rows, reference):
        assert row.keys() == ref.keys()
        for key in ref:
            try:
                a, b = float(row[key]), float(ref[key])
            except ValueError:
                assert row[key] == ref[key], key
                continue
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=1e-12, abs=1e-300), key


@pytest.fixture(scope="module")
def game(tmp_path_factory):
    return write_diverging_game(tmp_path_factory.mktemp("game") / "game.yaml", duration=2.5)


@pytest.fixture(scope="module")
def reference(game, tmp_path_factory):
    """The same sweep in this process, in the same batches."""
    result = sweep.run(game, set=GAINS, out=tmp_path_factory.mktemp("local"), workers=1, batch_size=2, plots=False)
    rows = read_rows(result.csv_path)
    assert [r["outcome"] for r in rows].count("diverged") == 1
    return rows


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def dask_cluster(log_dir: Path, workers: int = 2):
    """`dask scheduler` and ``workers`` `dask worker` processes on 127.0.0.1, each in its own
    process group (the worker's nanny and its process); stopped in the end, whatever happened."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    processes = {}
    log = open(log_dir / "dask.log", "w")
    try:
        processes["scheduler"] = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
             "--dashboard-address", ":0"], stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        for k in range(workers):
            processes[f"w{k}"] = subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--no-dashboard",
                 "--name", f"w{k}"], stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
        with distributed.Client(address, timeout=START_TIMEOUT) as client:
            client.wait_for_workers(workers, timeout=START_TIMEOUT)
        yield address, processes
    finally:
        for process in reversed(list(processes.values())):
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)
        for process in processes.values():
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=20)
        log.close()


def test_a_local_cluster_gives_the_local_table(game, reference, tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        result = sweep.run(game, set=GAINS, out=tmp_path, scheduler=client, batch_size=2, plots=False)
        assert "Dask cluster" in result.engine
    assert_same_table(read_rows(result.csv_path), reference)


def test_dask_scheduler_and_two_workers_over_tcp_give_the_local_table(game, reference, tmp_path):
    with dask_cluster(tmp_path) as (address, _):
        result = sweep.run(game, set=GAINS, out=tmp_path, scheduler=address, batch_size=2, plots=False)
        assert result.engine.endswith("2 workers")
    assert_same_table(read_rows(result.csv_path), reference)


def test_a_worker_killed_while_it_runs_a_batch_loses_no_run(game, reference, tmp_path):
    """Worker w0 (its nanny and process) is killed once it is running a batch; the scheduler
    gives that batch to w1 and every run is in the table, as in the local run."""
    with dask_cluster(tmp_path) as (address, processes):
        killed = {}

        def kill_w0_when_busy():
            with distributed.Client(address, timeout=START_TIMEOUT) as monitor:
                deadline = time.monotonic() + START_TIMEOUT
                while time.monotonic() < deadline and not killed:
                    workers = monitor.scheduler_info()["workers"]
                    w0 = next((a for a, w in workers.items() if w.get("name") == "w0"), None)
                    busy = monitor.processing().get(w0) if w0 else None
                    if busy and any(str(key).startswith("nash-cl-sweep") for key in busy):
                        os.killpg(processes["w0"].pid, signal.SIGKILL)
                        killed["task"] = list(busy)
                    time.sleep(0.02)

        killer = threading.Thread(target=kill_w0_when_busy, daemon=True)
        killer.start()
        result = sweep.run(game, set=GAINS, out=tmp_path, scheduler=address, batch_size=2, plots=False)
        killer.join(timeout=START_TIMEOUT)
        assert killed, "w0 never ran a batch"
        assert processes["w0"].wait(timeout=20) is not None
    assert_same_table(read_rows(result.csv_path), reference)
