"""relearn and report on a recorded lockstep run."""
import json

import numpy as np
import pytest

from nash_cl_ros.recording.report import IDENTIFIER_PLOT, PLOTS
from support.recording_helpers import STEPS, cli, tampered_copy

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("player", [1, 2])
def test_relearn_reproduces_the_recorded_weights_exactly(recorded_run, player, tmp_path):
    bag_dir, _, _ = recorded_run
    code, out, err = cli("relearn", bag_dir, "--player", player, "--json", tmp_path / "relearn.json")
    assert code == 0, out + err
    document = json.loads((tmp_path / "relearn.json").read_text())
    assert document["exact"] and document["player"] == player and document["steps"] == STEPS
    assert f"{STEPS} learning updates" in out and f"compared with {STEPS} recorded diagnostics" in out
    assert "reproduced exactly" in out
    for key in ("critic", "actor", "gamma"):
        assert f"max |{key:6} - recorded| = 0.000e+00" in out


def test_relearn_names_a_player_the_game_does_not_have(recorded_run):
    bag_dir, _, _ = recorded_run
    code, _, err = cli("relearn", bag_dir, "--player", 3)
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


_DEFAULT_REPORT = {}


@pytest.fixture
def default_report(recorded_run):
    """``report RUN`` with no --out (into RUN/report/), run once for the tests of its output
    (recorded_run, made once per test run, is function-scoped: hence the cache)."""
    bag_dir, _, _ = recorded_run
    if "report" not in _DEFAULT_REPORT:
        code, out, err = cli("report", bag_dir)
        _DEFAULT_REPORT["report"] = code, out, err, bag_dir / "report"
    return _DEFAULT_REPORT["report"]


def test_report_writes_pngs_and_prints_the_summary_table(default_report):
    code, out, err, out_dir = default_report
    assert code == 0, err
    for name in PLOTS:
        data = (out_dir / f"{name}.png").read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 5000, name
    assert "game vamvoudakis_lewis_2011" in out and f"after {STEPS} steps" in out
    assert "ideal" in out and "[ 0.50000,  0.00000,  1.00000]" in out
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["steps"] == STEPS and summary["complete"] is True and len(summary["players"]) == 2
    # The eps-Nash table of the last recorded actor weights, also as JSON beside the plots.
    assert "nash gap over 1 initial state" in out
    gap = json.loads((out_dir / "nash_gap.json").read_text())
    assert gap["states"] == [[1.0, 1.0]] and [p["player"] for p in gap["players"]] == [1, 2]
    assert all(p["epsilon"] > 0 for p in gap["players"])  # 0.12 s of learning: far from Nash


def test_nash_gap_reads_the_weights_of_a_recording(recorded_run, tmp_path):
    bag_dir, _, _ = recorded_run
    out = tmp_path / "gap.json"
    code, _, err = cli("nash-gap", "--weights", bag_dir, "--tolerance", "1e-3", "--json", out)  # the recording's own config
    assert code == 0, err
    # J_i of the recording's last actor weights from its x(0), computed here from the recording.
    from nash_cl_ros.core.analysis.policy_cost import ClosedLoop, policy_costs
    from nash_cl_ros.recording.load import load_recording

    rec = load_recording(bag_dir)
    config = rec.config()
    game = config.game.build()
    weights = [rec.diagnostics[i][max(rec.diagnostics[i])]["actor"] for i in (1, 2)]
    expected = policy_costs(ClosedLoop(game, weights), [config.run.initial_state]).costs[0]
    assert [p["cost"] for p in json.loads(out.read_text())["players"]] == pytest.approx(expected, rel=1e-9)


def test_report_defaults_to_run_report(default_report, recorded_run):
    code, _, err, out_dir = default_report
    assert code == 0, err
    assert out_dir == recorded_run[0] / "report"
    assert all((out_dir / f"{name}.png").is_file() for name in PLOTS)


@pytest.mark.parametrize("player", [1, 2])
def test_relearn_reproduces_a_run_with_the_identifier_exactly(recorded_identifier_run, player):
    """The recorded states' applied inputs feed the player's identifier as in the node."""
    bag_dir, _, _ = recorded_identifier_run
    code, out, err = cli("relearn", bag_dir, "--player", player)
    assert code == 0, out + err
    assert "reproduced exactly" in out
    assert "max |theta_hat - recorded| = 0.000e+00" in out


def test_report_and_info_show_theta_hat_against_theta(recorded_identifier_run, tmp_path):
    bag_dir, _, _ = recorded_identifier_run
    out_dir = tmp_path / "report"
    code, out, err = cli("report", bag_dir, "--out", out_dir)
    assert code == 0, err
    data = (out_dir / f"{IDENTIFIER_PLOT}.png").read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 5000
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["theta"] == [1.0, -2.0, -0.5, -1.0, 0.25, 0.25]
    for player in summary["players"]:
        assert len(player["theta_hat"]) == 6 and player["theta_error"] < 1e-9
    assert "theta^" in out
    code, out, err = cli("info", bag_dir)
    assert code == 0, err
    lines = [line for line in out.splitlines() if "|theta^ - theta|" in line]
    assert len(lines) == 2 and "identified" in lines[0] and "NOT" not in lines[0]
    assert float(lines[0].split("|theta^ - theta| = ")[1].split(",")[0]) < 1e-9


def test_report_of_a_run_without_the_identifier_draws_no_identifier_plot(default_report):
    code, _, err, out_dir = default_report
    assert code == 0, err
    assert (out_dir / "weights.png").is_file() and not (out_dir / f"{IDENTIFIER_PLOT}.png").exists()


def _next_up(values, index):
    values[index] = float(np.nextafter(values[index], np.inf))  # one ulp: the smallest change there is


def _nan(values, index):
    values[index] = float("nan")


@pytest.mark.parametrize("topic, field, step, change, worst", [
    ("diagnostics", "gamma", 37, _next_up, "gamma "),
    ("diagnostics", "critic_weights", 64, _nan, "critic"),
    ("actor_weights", "actor_weights", 90, _nan, "actor "),
])
def test_relearn_reports_a_tampered_value_as_not_reproduced(recorded_run, tmp_path, topic, field, step, change, worst):
    """One recorded value changed (by one ulp, or to NaN) in a copy of the recording: relearn
    says "NOT reproduced", exits non-zero and names the step and the field."""
    bag_dir, _, _ = recorded_run

    def tamper(msg):
        values = list(getattr(msg, field))
        change(values, 1)
        setattr(msg, field, values)

    copy = tampered_copy(bag_dir, tmp_path / "tampered", topic, 1, step, tamper)
    code, out, err = cli("relearn", copy, "--player", 1)
    assert code == 1, out + err
    assert "NOT reproduced" in out and "reproduced exactly" not in out, out
    assert f"first difference at step {step}: {topic}.{field} of player 1" in out, out
    line = next(line for line in out.splitlines() if f"max |{worst} - recorded|" in line)
    expected = "inf" if change is _nan else "e-"
    assert expected in line and "0.000e+00" not in line, line
    # the untampered player is still reproduced exactly from the same copy
    code, out, err = cli("relearn", copy, "--player", 2)
    assert code == 0 and "reproduced exactly" in out, out + err
