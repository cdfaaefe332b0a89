import json
import subprocess
import sys

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TWO_PLAYER = ROOT / "config" / "two_player.yaml"

ENV_PATH = str(ROOT / "src" / "nash_cl_ros")


def _run(*args):
    import os

    env = {**os.environ, "PYTHONPATH": ENV_PATH + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "nash_cl_ros", *args], capture_output=True, text=True, env=env, cwd=ROOT)


def test_simulate_prints_the_table_and_writes_the_json(tmp_path):
    out = tmp_path / "result.json"
    result = _run("simulate", "--config", str(TWO_PLAYER), "--duration", "1.5", "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "critic" in result.stdout and "ideal" in result.stdout
    summary = json.loads(out.read_text())
    assert summary["steps"] == 1500 and summary["t_final"] == 1.5
    assert len(summary["x_final"]) == 2 and summary["wall_time_s"] > 0
    players = summary["players"]
    assert [p["ideal_weights"] for p in players] == [[0.5, 0.0, 1.0], [0.25, 0.0, 0.5]]
    for p in players:
        assert max(abs(a - b) for a, b in zip(p["critic_weights"], p["ideal_weights"])) < 1e-2


def test_a_bad_config_is_one_line_on_stderr(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(TWO_PLAYER.read_text().replace("eta_a1: 10.0", "eta_a1: -10.0", 1))
    result = _run("simulate", "--config", str(bad))
    assert result.returncode == 2
    assert result.stderr.strip() == "error: player_1.learner.eta_a1: must be positive, got -10.0"


def test_compare_baseline_shows_what_the_extrapolation_buys():
    result = _run("simulate", "--config", str(TWO_PLAYER), "--duration", "2", "--compare-baseline")
    assert result.returncode == 0, result.stderr
    row = next(line for line in result.stdout.splitlines() if line.strip().startswith("2.00"))
    cl_1, base_1, cl_2, base_2 = (float(v) for v in row.split("|", 1)[1].replace("|", " ").split())
    assert cl_1 < 1e-3 < base_1 and cl_2 < 1e-3 < base_2
