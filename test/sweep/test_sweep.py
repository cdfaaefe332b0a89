"""python -m nash_cl_ros sweep and the sweep API: the runs a sweep makes, its table, a diverging
configuration among learning ones, Ctrl-C, and bad input."""
import csv
import io
import os
import signal
import time
import subprocess
import sys
from contextlib import redirect_stderr
from pathlib import Path

import numpy as np
import pytest

from support.diverging_game import write_diverging_game

from nash_cl_ros import sweep
from nash_cl_ros.__main__ import main
from nash_cl_ros.core.runs.batched import run_serial
from nash_cl_ros.core.analysis.references import ideal_weights
from nash_cl_ros.sweep.spec import SweepSpec, expand, parse_initial_states

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "two_player.yaml"


def read_rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_the_runs_are_the_product_and_each_config_has_its_values():
    spec = SweepSpec(str(CONFIG), {"learner.eta_a1": [1, 5], "player_2.learner.beta": [0.5, 1.0, 2.0]}, seeds=2,
                     initial_states=parse_initial_states("random:2", 2))
    runs = expand(spec)
    assert len(runs) == 2 * 3 * 2 * 2
    for r in runs:
        c = r.config
        assert [p.gains.eta_a1 for p in c.players] == [r.values["learner.eta_a1"]] * 2
        assert c.players[1].gains.beta == r.values["player_2.learner.beta"] and c.players[0].gains.beta == 3.0
        assert np.all(np.abs(c.run.initial_state) <= 2.0)  # drawn in the extrapolation box
        assert c.run.noise_seed == r.values["seed"]
    assert len({r.config.run.initial_state for r in runs}) == 2


def test_a_diverging_configuration_is_marked_and_the_others_finish(tmp_path):
    """eta_a1 = 100 diverges at t = 2.2 s; eta_a1 = 1 and 2 learn: one row each, the diverged one
    with its time and no results, the learned ones equal to their own serial runs."""
    config = write_diverging_game(tmp_path / "game.yaml", duration=3.0)
    progress = io.StringIO()
    result = sweep.run(config, set={"learner.eta_a1": [1, 100, 2]}, out=tmp_path / "out", workers=1, progress=progress)
    last = progress.getvalue().split("\r")[-1]  # the progress line as it was left
    assert "sweep: 3/3 runs" in last and "ETA 0 s" in last and "diverged 1" in last, last
    rows = read_rows(result.csv_path)
    assert [r["run"] for r in rows] == ["0", "1", "2"]
    assert [r["outcome"] for r in rows] == ["finished", "diverged", "finished"]
    assert float(rows[1]["diverged_at"]) == pytest.approx(2.2) and rows[1]["diverged_what"] == "the state |x|_inf"
    assert rows[1]["critic_error"] == "" and rows[1]["settled_p1"] == ""
    runs = expand(SweepSpec(str(config), {"learner.eta_a1": [1, 100, 2]}))
    game = runs[0].config.game.build()
    ideal = ideal_weights(runs[0].config.game, game)
    for row, r in zip(rows, runs):
        if row["outcome"] == "finished":
            serial = run_serial(r.config, ideal)
            error = max(np.linalg.norm(serial.critic[i] - ideal[i]) / np.linalg.norm(ideal[i]) for i in range(2))
            assert float(row["critic_error"]) == pytest.approx(error, rel=1e-9)
            assert row["settled_p1"] == str(bool(serial.settled[0]))
    assert "diverged 1" in result.summary and "run 1 at t = 2.2 s" in result.summary
    assert len(result.plots) == 1
    png = result.plots[0].read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10000
    assert (tmp_path / "out" / "summary.txt").read_text().startswith("sweep of")


def test_two_varied_parameters_give_a_heat_map_and_samples_are_drawn_in_their_range(tmp_path):
    result = sweep.run(CONFIG, set={"run.duration": [0.3]}, sample={"learner.beta": "log:0.5:5", "learner.eta_a1": "lin:5:10"},
                       samples=4, out=tmp_path, workers=1)
    rows = result.rows
    assert len(rows) == 4
    assert all(0.5 <= r["learner.beta"] <= 5 and 5 <= r["learner.eta_a1"] <= 10 for r in rows)
    names = sorted(p.name for p in result.plots)
    assert "critic_error_heatmap.png" in names and len(names) == 3  # run.duration does not vary: no plot


def test_ctrl_c_keeps_the_finished_runs(tmp_path):
    """SIGINT while a sweep runs in one process: exit 130, the CSV holds the finished runs. The
    signal goes once the CSV holds two finished runs (a process started on a loaded machine,
    its imports and first run, can take minutes to get there), and there are so many runs that
    the rest cannot be over before it lands."""
    RUNS = 2000  # about 0.1 s each here: minutes of runs left when the signal is sent
    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "nash_cl_ros", "sweep", str(CONFIG), "--set", "learner.eta_a1=" + ",".join(["5"] * RUNS),
         "--set", "run.duration=0.5", "--workers", "1", "--batch-size", "1", "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        csv_path = out / "results.csv"
        deadline = time.monotonic() + 600.0
        # The header and two rows, flushed as each run finishes; the file is rewritten only at
        # the end, so a partial read can only be short.
        while not (csv_path.exists() and len(csv_path.read_text().splitlines()) >= 3):
            assert process.poll() is None, f"the sweep ended ({process.returncode}) before two runs were in its CSV"
            assert time.monotonic() < deadline, "no two finished runs in the sweep's CSV within 600 s"
            try:
                process.wait(timeout=0.05)
            except subprocess.TimeoutExpired:
                pass
        process.send_signal(signal.SIGINT)
        # What is left after the signal: the run under way is given up, the CSV and the summary
        # written, two plots drawn.
        stdout, stderr = process.communicate(timeout=300)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 130, stderr
    rows = read_rows(out / "results.csv")
    assert 2 <= len(rows) < RUNS
    assert [int(r["run"]) for r in rows] == list(range(len(rows)))
    assert "interrupted" in stderr and f"{len(rows)} of {RUNS} runs done" in stderr


@pytest.mark.parametrize("arguments, option", [
    (["--set", "learner.eta_a1"], "--set"),
    (["--set", "game.A=1,2"], "--set"),
    (["--set", "learner.eta_a1=1,,2"], "--set"),
    (["--set", "learner.eta_a1=-1"], "player_1.learner.eta_a1"),
    (["--set", "player_3.learner.eta_a1=1"], "player_3.learner.eta_a1"),
    (["--sample", "learner.beta=log:0:1"], "--sample"),
    (["--sample", "learner.beta=cube:1:2"], "--sample"),
    (["--initial-states", "random:0"], "--initial-states"),
    (["--initial-states", "1,2,3"], "--initial-states"),
    (["--samples", "0", "--sample", "learner.beta=lin:1:2"], "--samples"),
    (["--metric", "nash_gap"], "--metric"),
    (["--workers", "0"], "--workers"),
    (["--scheduler", "tcp://127.0.0.1:9"], "--scheduler"),
])
def test_bad_input_is_one_line_naming_the_option(tmp_path, arguments, option):
    stderr = io.StringIO()
    with redirect_stderr(stderr):
        code = main(["sweep", str(CONFIG), "--out", str(tmp_path), "--quiet", *arguments])
    lines = stderr.getvalue().strip().splitlines()
    assert code == 2, stderr.getvalue()
    assert len(lines) == 1 and lines[0].startswith("error: ") and option in lines[0], lines


def test_a_local_worker_process_killed_mid_sweep_loses_no_run(tmp_path):
    """A pool process killed as soon as it is started (the batches are submitted): the broken
    pool is restarted, the unfinished batches run again, and the table equals the one of a run
    in this process."""
    import threading

    import psutil

    config = write_diverging_game(tmp_path / "game.yaml", duration=2.5)
    gains = {"learner.eta_a1": [1, 100, 2, 3]}
    reference = read_rows(sweep.run(config, set=gains, out=tmp_path / "ref", workers=1, batch_size=1, plots=False).csv_path)
    killed = []

    def kill_a_worker():
        me = psutil.Process()
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            for child in me.children():
                try:
                    if "spawn_main" in " ".join(child.cmdline()):  # a pool worker: the sweep has submitted its batches
                        child.kill()
                        killed.append(child.pid)
                        return
                except psutil.NoSuchProcess:
                    pass
            time.sleep(0.02)

    killer = threading.Thread(target=kill_a_worker, daemon=True)
    killer.start()
    result = sweep.run(config, set=gains, out=tmp_path / "out", workers=2, batch_size=1, plots=False)
    killer.join(timeout=120)
    assert killed, "no worker process was seen"
    assert result.restarts >= 1  # the pool broke and was started again
    rows = read_rows(result.csv_path)
    assert [r["run"] for r in rows] == [r["run"] for r in reference]
    for row, ref in zip(rows, reference):
        assert row["outcome"] == ref["outcome"]
        for key in ("critic_error", "diverged_at", "bellman_rms"):
            assert (row[key] == ref[key] == "") or float(row[key]) == pytest.approx(float(ref[key]), rel=1e-12)


def test_a_sweep_where_no_run_finishes_says_so_and_exits_1(tmp_path):
    """eta_a1 = 100 diverges; eta_a1 = 3000 is refused before it starts, as simulate refuses it
    (core.runs.step_limit): one row each, one line, exit 1."""
    from contextlib import redirect_stdout

    config = write_diverging_game(tmp_path / "game.yaml", duration=2.5)
    stderr, stdout = io.StringIO(), io.StringIO()
    with redirect_stderr(stderr), redirect_stdout(stdout):
        code = main(["sweep", str(config), "--set", "learner.eta_a1=100,3000", "--workers", "1",
                     "--out", str(tmp_path / "out"), "--quiet", "--no-plots"])
    assert code == 1
    assert stderr.getvalue().strip().splitlines() == [
        f"sweep: DIVERGED: none of the 2 runs finished (1 diverged, 1 refused, 0 failed; see {tmp_path / 'out' / 'results.csv'})"]
    rows = read_rows(tmp_path / "out" / "results.csv")
    assert [r["outcome"] for r in rows] == ["diverged", "refused"]
    assert rows[1]["note"].startswith("run.time_step: the learning laws' Euler step") and rows[1]["critic_error"] == ""
    with pytest.raises(Exception) as refused:  # simulate refuses the same config in the same words
        from nash_cl_ros.core.runs.simulator import Simulator

        Simulator(expand(SweepSpec(str(config), {"learner.eta_a1": [3000]}))[0].config)
    assert str(refused.value) == rows[1]["note"]
