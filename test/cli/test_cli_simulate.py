import json
import subprocess
import sys

from pathlib import Path
from types import SimpleNamespace

from support.cli import run_cli

ROOT = Path(__file__).resolve().parents[2]
TWO_PLAYER = ROOT / "config" / "two_player.yaml"

ENV_PATH = str(ROOT / "src" / "nash_cl_ros")


def _run(*args):
    """simulate ARGS in-process (support.cli): returncode, stdout and stderr as a process gives them."""
    code, stdout, stderr = run_cli(*args, cwd=ROOT)
    return SimpleNamespace(returncode=code, stdout=stdout, stderr=stderr)


def _run_process(*args):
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
    result = _run_process("simulate", "--config", str(bad))  # the exit code and stderr of the process itself
    assert result.returncode == 2
    assert result.stderr.strip() == "error: player_1.learner.eta_a1: must be positive, got -10.0"


def test_compare_baseline_shows_what_the_extrapolation_buys():
    result = _run("simulate", "--config", str(TWO_PLAYER), "--duration", "2", "--compare-baseline")
    assert result.returncode == 0, result.stderr
    row = next(line for line in result.stdout.splitlines() if line.strip().startswith("2.00"))
    cl_1, base_1, cl_2, base_2 = (float(v) for v in row.split("|", 1)[1].replace("|", " ").split())
    assert cl_1 < 1e-3 < base_1 and cl_2 < 1e-3 < base_2


def _table(stdout):
    """{t: (CL p1, base p1, CL p2, base p2)} of the --compare-baseline table."""
    rows = {}
    for line in stdout.splitlines():
        head, _, rest = line.partition("|")
        try:
            t = float(head)
        except ValueError:
            continue
        rows[t] = tuple(float(v) for v in rest.replace("|", " ").split())
    return rows


def test_probing_excites_the_baseline_only_as_documented():
    """--probing A adds A * sum_k sin(w_k t), w = 1, 3.7, 7.3, 11.1 rad/s, to every input of the
    baseline for the first half of the run; the concurrent-learning run is untouched."""
    import numpy as np

    from nash_cl_ros.core.config.sections import ProbingSettings, load_params_file
    from nash_cl_ros.core.runs.simulator import Simulator

    plain = _run("simulate", "--config", str(TWO_PLAYER), "--duration", "2", "--compare-baseline")
    probed = _run("simulate", "--config", str(TWO_PLAYER), "--duration", "2", "--compare-baseline", "--probing", "0.5")
    assert plain.returncode == 0 and probed.returncode == 0, plain.stderr + probed.stderr
    plain, probed = _table(plain.stdout), _table(probed.stdout)
    assert plain.keys() == probed.keys() and 2.0 in probed
    for t in probed:
        assert (probed[t][0], probed[t][2]) == (plain[t][0], plain[t][2]), t  # CL: no probing
    assert probed[0.0] == plain[0.0]
    assert all(probed[t][1] != plain[t][1] for t in probed if t > 0), "the baseline was not probed"

    # The same baseline in-process, with the signal written out here.
    frequencies = np.array([1.0, 3.7, 7.3, 11.1])
    probing = ProbingSettings(0.5, tuple(frequencies), 1.0)
    for t in (0.0, 0.3, 0.999, 1.0, 1.7):
        expected = 0.5 * np.sin(frequencies * t).sum() if t < 1.0 else 0.0
        assert probing.signal(t, 1) == [expected]
    config = load_params_file(TWO_PLAYER, {"duration": 2.0})
    baseline = Simulator(config.without_extrapolation(probing)).run()
    ideal = np.array(config.game.ideal_weights)
    k = int(np.argmin(np.abs(baseline.time - 2.0)))
    for i, column in ((0, 1), (1, 3)):
        assert f"{np.abs(baseline.critic[k, i] - ideal[i]).max():.2e}" == f"{probed[2.0][column]:.2e}"


def test_a_run_in_which_no_player_learned_is_an_outcome_not_a_table(tmp_path):
    # identify_inputs with the excitation off: the critics wait for a model of the g_i that
    # the data never give (the stack over [theta; theta_g] stays rank-deficient).
    config = tmp_path / "idle.yaml"
    text = (ROOT / "config" / "two_player_unknown_inputs.yaml").read_text()
    config.write_text(text.replace("mode: auto ", 'mode: "off"'))
    assert text.count("mode: auto ") == 2
    out = tmp_path / "idle.json"
    code, stdout, stderr = run_cli("simulate", "--config", str(config), "--duration", "1", "--json", str(out))
    assert code == 1 and "simulate: NO LEARNING: no player learned" in stderr and "critic" not in stdout
    players = json.loads(out.read_text())["players"]
    assert [(p["settled"], p["never_started"]) for p in players] == [(False, True), (False, True)]
