"""nash-gap on the command line: the table, the JSON schema, weights from a simulate --json file,
simulate --nash-gap, one-line errors."""
import json
from pathlib import Path
from types import SimpleNamespace

from support.cli import run_cli

ROOT = Path(__file__).resolve().parents[2]
TWO_PLAYER = ROOT / "config" / "two_player.yaml"
PLAYER_KEYS = {"player", "cost", "best_response_cost", "epsilon", "relative_epsilon", "method", "epsilon_numerical", "tolerance"}


def _run(*args):
    """python -m nash_cl_ros ARGS in-process (support.cli); test_cli_simulate.py runs one as a process."""
    code, stdout, stderr = run_cli(*args, cwd=ROOT)
    return SimpleNamespace(returncode=code, stdout=stdout, stderr=stderr)


def _table_rows(stdout):
    """player -> (J_i, best-response J_i, eps_i) from the printed nash-gap table."""
    rows = {}
    lines = stdout.splitlines()
    start = next(k for k, line in enumerate(lines) if line.startswith("nash gap over"))
    for line in lines[start + 3 :]:
        fields = line.split()
        if len(fields) != 8 or not fields[0].isdigit():
            break
        rows[int(fields[0])] = tuple(float(v) for v in fields[1:4])
    return rows


def test_ideal_weights_table_and_json(tmp_path):
    out = tmp_path / "gap.json"
    result = _run("nash-gap", "--config", TWO_PLAYER, "--weights", "ideal", "--json", out)
    assert result.returncode == 0, result.stderr
    assert "shooting grid" in result.stderr and "cost of the policies" in result.stderr  # progress
    document = json.loads(out.read_text())
    assert set(document) == {"states", "players"} and document["states"] == [[1.0, 1.0]]
    for entry, value in zip(document["players"], (1.5, 0.75)):  # V_i*(x0) (eq. Vi)
        assert set(entry) == PLAYER_KEYS and entry["method"] == "numerical"
        assert abs(entry["cost"] - value) < 1e-8 and abs(entry["relative_epsilon"]) < 1e-4
        assert entry["epsilon"] == entry["epsilon_numerical"] and entry["tolerance"] < 1e-4
    rows = _table_rows(result.stdout)
    assert sorted(rows) == [1, 2] and abs(rows[1][0] - 1.5) < 1e-6
    quiet = _run("nash-gap", "--config", TWO_PLAYER, "--weights", "ideal", "--quiet")
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.stdout == result.stdout  # the same table, no progress


def test_simulate_nash_gap_and_the_weights_of_its_json(tmp_path):
    summary = tmp_path / "run.json"
    simulated = _run("simulate", "--config", TWO_PLAYER, "--duration", "2", "--json", summary, "--nash-gap")
    assert simulated.returncode == 0, simulated.stderr
    assert "critic" in simulated.stdout and "nash gap over 1 initial state" in simulated.stdout
    out = tmp_path / "gap.json"
    from_file = _run("nash-gap", "--config", TWO_PLAYER, "--weights", summary, "--json", out)
    assert from_file.returncode == 0, from_file.stderr
    printed = _table_rows(simulated.stdout)
    for entry in json.loads(out.read_text())["players"]:
        cost, best, eps = printed[entry["player"]]
        assert abs(entry["cost"] - cost) <= 1e-7 * cost and abs(entry["best_response_cost"] - best) <= 1e-7 * best
        assert entry["epsilon"] > 0 and abs(entry["epsilon"] - eps) <= 1e-3 * eps


def test_bad_input_is_one_line_on_stderr(tmp_path):
    unstable = tmp_path / "unstable.json"
    unstable.write_text(json.dumps({"players": [{"actor_weights": [-0.5, 0.0, -1.0]}, {"actor_weights": [-0.25, 0.0, -0.5]}]}))
    short = tmp_path / "short.json"
    short.write_text(json.dumps({"players": [{"actor_weights": [0.5, 0.0]}, {"actor_weights": [0.25, 0.0]}]}))
    cases = [
        (("--weights", tmp_path / "missing.json"), "error: --weights: must be learned, initial, ideal"),
        (("--weights", short), "error: --weights: needs 2 x 3 finite actor weights"),
        (("--weights", unstable), "error: weights: the closed loop of these policies is not asymptotically stable"),
        (("--states", "random:0"), "error: --states: random:N needs a positive integer N"),
        (("--tolerance", "0"), "error: --tolerance: must be positive"),
        (("--weights", TWO_PLAYER), "error: --weights:"),
    ]
    for args, message in cases:
        result = _run("nash-gap", "--config", TWO_PLAYER, *args)
        assert result.returncode == 2, (args, result.stderr)
        assert len(result.stderr.strip().splitlines()) == 1 and result.stderr.startswith(message), (args, result.stderr)
