"""A run that diverges ends as an outcome in the graph: run_game.sh (every node its own process
over DDS) on test/support/diverging_game.py's game, lockstep and realtime, gives exit code 1, one
DIVERGED line, "diverged" in --json, every node stopped with exit code 1 and a log line saying
why, and a recording of the run up to that point that report and nash-gap refuse to read as a
result. A learning step the laws cannot take is refused before any node starts. Waits are on
process exits only."""
import json
import re
import subprocess

import pytest

from support.cli import run_cli
from support.diverging_game import write_diverging_game
from support.graph_nodes import ROOT
ONE_LINE_START = "run_game: DIVERGED: diverged at t = "


def _run_game(tmp_path, config, *args, timeout=240):
    out = tmp_path / "result.json"
    result = subprocess.run(["bash", str(ROOT / "scripts" / "run_game.sh"), str(config), "--json", str(out), "--quiet",
                             "--timeout", "200", *map(str, args)],
                            cwd=tmp_path, capture_output=True, text=True, timeout=timeout)
    return result, out


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["lockstep", pytest.param("realtime", marks=pytest.mark.realtime)])
def test_a_diverging_game_ends_with_one_line_exit_1_and_the_diverged_object(ros_domain, tmp_path, mode):
    # Realtime: samples at 50 Hz, the laws stepping 5 ms (within their stable step) four times a
    # sample: the same divergence at t ~ 2 s (simulate: 2.08 s). At 200 Hz, under two busy loops,
    # a quarter of the samples were late, and the run's learning took another path and converged.
    # The exchange of actor weights in realtime lags by a sample or two, as the machine's load
    # has it, and at eta_a1 = 10 that once took the learning on a converging path (no sample
    # late): eta_a1 = 30 diverges on every path (simulate: t = 1.72 s).
    # How late in real time depends on how far the learning lags its samples (the machine's load):
    # 2.1-2.5 s on a quiet machine, once 3.8 s; the run lasts long enough for any of them.
    duration = 4.0 if mode == "lockstep" else 8.0
    run = {"duration": duration} if mode == "lockstep" else {"duration": duration, "mode": "realtime", "time_step": 0.005,
                                                             "sample_period": 0.02, "eta_a1": 30.0}
    config = write_diverging_game(tmp_path / "diverging.yaml", **run)
    result, out = _run_game(tmp_path, config, "--out", tmp_path / "run")
    assert result.returncode == 1, result.stdout + result.stderr
    lines = [line for line in result.stderr.splitlines() if line.startswith("run_game: DIVERGED")]
    assert len(lines) == 1 and lines[0].startswith(ONE_LINE_START) and "eta_a1" in lines[0], result.stderr
    assert "Traceback" not in result.stdout + result.stderr
    assert "DIVERGED at t = " in result.stdout and "(not a result)" in result.stdout  # the heading over what it has
    diverged = json.loads(out.read_text())["diverged"]
    assert {"time", "what", "value", "bound"} <= set(diverged) and diverged["value"] > diverged["bound"]
    # test/support/diverging_game.py: t ~ 2.1-2.5 s in lockstep, before the end of the run in real time
    assert 1.0 < diverged["time"] < (3.5 if mode == "lockstep" else duration), diverged
    # Every node stopped with exit code 1 and said why (run_game fails on any other exit code).
    log_dir = ROOT / re.search(r"logs in (\S+)/$", result.stdout.splitlines()[0]).group(1)  # run_game.sh runs in ROOT
    logs = {p.name: p.read_text() for p in log_dir.glob("*.log")}
    assert {"plant.log", "coordinator.log", "player_1.log", "player_2.log"} <= set(logs), list(logs)
    assert "DIVERGED" in logs["coordinator.log"] and "every node stops" in logs["coordinator.log"]
    for name in ("plant.log", "player_1.log", "player_2.log"):
        assert "DIVERGED" in logs[name] or "the run diverged" in logs[name], logs[name][-2000:]
    # The recording holds the run up to that point; neither report nor nash-gap takes it for a result.
    for command in (["report", str(tmp_path / "run"), "--out", str(tmp_path / "report")],
                    ["nash-gap", "--weights", str(tmp_path / "run")]):
        code, stdout, stderr = run_cli(*command)
        assert code == 1 and stdout == "", stdout + stderr
        assert f"{command[0]}: DIVERGED: diverged at t = {diverged['time']:.6g} s" in stderr, stderr
    assert (tmp_path / "report" / "state.png").stat().st_size > 0  # the plots show how it went
    if mode == "lockstep":  # relearn reproduces it up to the divergence, and says it diverged
        code, stdout, stderr = run_cli("relearn", tmp_path / "run", "--player", "1")
        assert code == 1 and "reproduced exactly up to the divergence" in stdout, stdout + stderr
        assert stderr.startswith("relearn: DIVERGED (the recorded run): diverged at t = "), stderr


def test_a_learning_step_the_laws_cannot_take_is_refused_before_the_run_with_the_rate_that_works(ros_domain, tmp_path):
    # The players learn over every sample at run.time_step whatever the learning rate, so the
    # step checked is run.time_step: 10 ms, where the default game's laws diverge.
    import yaml

    document = yaml.safe_load((ROOT / "config" / "two_player.yaml").read_text())
    document["/**"]["ros__parameters"]["run"]["time_step"] = 0.01
    config = tmp_path / "coarse.yaml"
    config.write_text(yaml.safe_dump(document))
    result, _ = _run_game(tmp_path, config, "--mode", "realtime", "--control-rate", 100, "--no-record", timeout=120)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.strip().splitlines()[-1].startswith(
        "run_game: error: run.time_step: the learning laws' Euler step 10 ms is above the largest stable step")
    assert result.stdout == ""  # refused before any node started


def test_a_run_that_does_not_finish_says_so_and_prints_no_table(ros_domain, tmp_path):
    """--timeout ends a 600 s game after 5 s of wall time: one FAILED line, exit 1, no table
    on stdout, and --json with finished false."""
    result, out = _run_game(tmp_path, ROOT / "config" / "two_player.yaml", "--duration", 600, "--no-record",
                            "--timeout", 5, timeout=180)
    assert result.returncode == 1, result.stdout + result.stderr
    failed = [line for line in result.stderr.splitlines() if line.startswith("run_game: FAILED: the run did not finish")]
    assert len(failed) == 1 and "timed out" in failed[0], result.stderr
    assert "critic" not in result.stdout and "ideal" not in result.stdout, result.stdout
    assert json.loads(out.read_text())["finished"] is False
