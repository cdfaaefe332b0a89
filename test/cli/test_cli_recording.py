"""relearn and report on a recorded lockstep run."""
import json

import numpy as np
import pytest

from nash_cl_ros.recording.report import PLOTS
from recording_helpers import STEPS, cli, tampered_copy

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("player", [1, 2])
def test_relearn_reproduces_the_recorded_weights_exactly(recorded_run, player):
    bag_dir, _, _ = recorded_run
    code, out, err = cli("relearn", bag_dir, "--player", player)
    assert code == 0, out + err
    assert f"{STEPS} learning updates" in out and f"compared with {STEPS} recorded diagnostics" in out
    assert "reproduced exactly" in out
    for key in ("critic", "actor", "gamma"):
        assert f"max |{key:6} - recorded| = 0.000e+00" in out


def test_relearn_names_a_player_the_game_does_not_have(recorded_run):
    bag_dir, _, _ = recorded_run
    code, _, err = cli("relearn", bag_dir, "--player", 3)
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_report_writes_pngs_and_prints_the_summary_table(recorded_run, tmp_path):
    bag_dir, _, _ = recorded_run
    out_dir = tmp_path / "report"
    code, out, err = cli("report", bag_dir, "--out", out_dir)
    assert code == 0, err
    for name in PLOTS:
        data = (out_dir / f"{name}.png").read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 5000, name
    assert "game vamvoudakis_lewis_2011" in out and f"after {STEPS} steps" in out
    assert "ideal" in out and "[ 0.50000,  0.00000,  1.00000]" in out
    summary = json.loads((out_dir / "summary.json").read_text())
    assert summary["steps"] == STEPS and summary["complete"] is True and len(summary["players"]) == 2


def test_report_defaults_to_run_report(recorded_run):
    bag_dir, _, _ = recorded_run
    code, out, err = cli("report", bag_dir)
    assert code == 0, err
    assert all((bag_dir / "report" / f"{name}.png").is_file() for name in PLOTS)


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
