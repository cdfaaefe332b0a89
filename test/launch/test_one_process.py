"""run_game.sh --one-process over real DDS: a machine's nodes in one process play the lockstep
game bit for bit as separate processes do (and as simulate does); a realtime run reports its
late samples, latency and learning lag, consistently; Ctrl-C and a node's failure end every
node of the process cleanly, the failure named. Synchronised on messages and exits only."""
import json
import re
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest

from support.graph_nodes import DEADLINE, NAMESPACE, Probe

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "two_player.yaml"


def _run_game(tmp_path, name, *options, config=CONFIG):
    summary = tmp_path / f"{name}.json"
    proc = subprocess.run([str(ROOT / "scripts" / "run_game.sh"), str(config), *options, "--no-record", "--quiet",
                           "--json", str(summary), "--timeout", "300"],
                          capture_output=True, text=True, timeout=400, cwd=tmp_path)
    return proc, (json.loads(summary.read_text()) if summary.exists() else None)


def test_one_process_plays_the_lockstep_game_as_separate_processes_and_simulate(ros_domain, tmp_path):
    from nash_cl_ros.core.config.sections import load_params_file
    from nash_cl_ros.core.runs.simulator import Simulator

    one, a = _run_game(tmp_path, "one", "--duration", "0.2", "--one-process")
    assert one.returncode == 0, one.stdout + one.stderr
    separate, b = _run_game(tmp_path, "separate", "--duration", "0.2")
    assert separate.returncode == 0, separate.stdout + separate.stderr
    assert a["steps"] == b["steps"] == 200
    assert a["x_final"] == b["x_final"]
    trajectory = Simulator(load_params_file(str(CONFIG), {"duration": 0.2, "integrator": "euler"})).run()
    assert np.array_equal(np.array(a["x_final"]), trajectory.final_state)
    for i, (pa, pb) in enumerate(zip(a["players"], b["players"])):
        assert pa["critic_weights"] == pb["critic_weights"] and pa["actor_weights"] == pb["actor_weights"]
        assert np.array_equal(np.array(pa["critic_weights"]), trajectory.final_learner.critic[i])
    assert "late_samples" not in a  # lockstep: nothing is late


@pytest.mark.realtime
def test_a_realtime_run_in_one_process_reports_late_samples_latency_and_lag(ros_domain, tmp_path):
    proc, summary = _run_game(tmp_path, "rt", "--mode", "realtime", "--control-rate", "200", "--duration", "1",
                              "--one-process")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    late = summary["late_samples"]
    assert late["samples"] == summary["steps"] > 0
    assert 0 <= late["total"] <= late["samples"] and late["fraction"] == late["total"] / late["samples"]
    assert len(late["by_player"]) == 2 and all(0 <= n <= late["total"] for n in late["by_player"])
    for player, latency in zip(summary["players"], summary["latency"]):
        # every state after the player joined is answered: at most the states, at least most of them
        assert 0 < latency["count"] <= late["samples"] + 1
        assert 0 < latency["mean"] <= latency["max"] and latency["p99"] <= latency["max"]
    assert all(lag >= 0 for lag in summary["learning_lag"])
    # every sample learned over, none dropped: the learning steps reach the samples' count
    assert all(abs(steps - late["samples"]) <= 2 for steps in summary["learning_steps"]), summary["learning_steps"]
    assert re.search(r"late samples \d+/\d+ \(\d+\.\d+ %; by player P1 \d+, P2 \d+\); latency P1 mean", proc.stdout), proc.stdout
    # a plant tick is one 1 ms step at 200 Hz: the samples end far short of the run's last tenth, where
    # the players judge their settling, so no verdict is given (a "not settled" would say nothing)
    assert summary["t_final"] < 0.9 * 1.0
    assert all(player["settled"] is None for player in summary["players"]) and "settled " not in proc.stdout
    # the rate the plant kept: its samples over the wall time their stamps span, against the rate asked
    # (unknown when the watch, which looks at the state a few times a second, took only one)
    rate = summary["sample_rate"]
    assert rate["asked_hz"] == 200.0
    if summary["wall_time_s"] > 0:
        assert rate["kept_hz"] == pytest.approx(late["samples"] / summary["wall_time_s"])
        assert rate["kept"] == pytest.approx(rate["kept_hz"] / 200.0) and 0 < rate["kept"]
        assert re.search(r"samples at \d+ Hz \(\d+\.\d % of the 200 Hz asked\)", proc.stdout), proc.stdout
    else:
        assert rate["kept_hz"] is None and rate["kept"] is None and "samples at" not in proc.stdout


def _log_dir(first_line: str) -> Path:
    return Path(re.search(r"logs in (\S+)/", first_line).group(1))


def test_ctrl_c_ends_every_node_of_the_one_process(ros_context, tmp_path):
    probe = Probe(ros_context)
    run = subprocess.Popen([str(ROOT / "scripts" / "run_game.sh"), str(CONFIG), "--mode", "realtime", "--control-rate",
                            "100", "--duration", "600", "--no-record", "--quiet", "--one-process",
                            "--namespace", NAMESPACE], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           cwd=tmp_path)
    node = probe.node
    try:
        probe.until(lambda: all(probe.diagnostics.get(i) for i in (1, 2)), what="both players' diagnostics")
        run.send_signal(signal.SIGINT)
        output = run.communicate(timeout=DEADLINE)[0]
        assert run.returncode == 130, output
        probe.until(lambda: node.count_publishers(f"{NAMESPACE}/state") == 0
                    and node.count_publishers(f"{NAMESPACE}/actor_weights") == 0
                    and node.count_publishers(f"{NAMESPACE}/status") == 0, what="every node gone from the graph")
    finally:
        if run.poll() is None:
            run.kill()
        probe.close()
    host_log = (ROOT / _log_dir(output.splitlines()[0]) / "host.log").read_text()  # run_game.sh runs in ROOT
    assert "Traceback" not in host_log, host_log
    for name in ("plant", "coordinator", "player_1", "player_2"):
        assert f"[{NAMESPACE.strip('/')}.{name}]: " in host_log, host_log


def test_a_node_that_fails_in_the_one_process_ends_it_and_is_named(ros_domain, tmp_path):
    """Player 2 is not started here and never comes: the first hosted node whose peer wait runs
    out (exit 3) ends the other two; the launcher names the process, its log the node."""
    proc, _ = _run_game(tmp_path, "alone", "--duration", "0.2", "--one-process", "--nodes", "plant,coordinator,player_1",
                        "--peer-timeout", "1")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "run_game: node host failed (exit code 3)" in proc.stderr, proc.stderr
    named = re.findall(r"\[nash_cl\.(\w+)\]: (\w+) ended with exit code 3; the process stops its other 2 node\(s\)",
                       proc.stderr)
    assert len(named) == 1 and named[0][0] == named[0][1] and named[0][0] in ("plant", "coordinator", "player_1"), \
        proc.stderr
