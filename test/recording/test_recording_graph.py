"""End to end: a short real graph run (the launcher: plant, players, coordinator, recorder as
separate processes) is recorded completely, and relearn reproduces it exactly."""
import json
import subprocess
import sys

import yaml

from nash_cl_ros.recording.bag import BagReader
from support.recording_helpers import NAMESPACE, ROOT, cli

STEPS = 200


def test_a_graph_run_is_recorded_completely_and_relearns_exactly(ros_domain, tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "nash_cl_ros.launch", str(ROOT / "config" / "two_player.yaml"),
         "--duration", str(STEPS * 0.001), "--out", str(out), "--quiet", "--timeout", "120",
         "--namespace", NAMESPACE, "--json", str(tmp_path / "summary.json")],
        capture_output=True, text=True, timeout=300, cwd=tmp_path)
    logs = "".join(f"\n--- {log}\n" + log.read_text()[-2000:] for log in sorted(tmp_path.glob("log/graph/*/*.log")))
    assert proc.returncode == 0, proc.stdout + proc.stderr + logs
    assert f"recorded to {out}" in proc.stdout
    summary = json.loads((tmp_path / "summary.json").read_text())
    # Start-up (command to State 0) and shut-down (last state to the last node's exit) are
    # measured and positive; how long they take is bench graph's business, not a test's.
    assert summary["startup_s"] > 0 and summary["shutdown_s"] > 0, summary
    counts = BagReader(out).scan().counts
    assert counts[f"{NAMESPACE}/state"] == STEPS + 1
    assert counts[f"{NAMESPACE}/control"] == 2 * STEPS
    assert counts[f"{NAMESPACE}/actor_weights"] == 2 * (STEPS + 1)
    assert counts[f"{NAMESPACE}/actor_weights_bundle"] >= STEPS
    assert counts[f"{NAMESPACE}/diagnostics"] >= 2 * (STEPS // 10)
    info = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]
            if t["message_count"]} == counts
    for player in (1, 2):
        code, text, err = cli("relearn", out, "--player", player)
        assert code == 0 and "reproduced exactly" in text and f"{STEPS} learning updates" in text, text + err
