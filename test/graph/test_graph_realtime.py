"""Realtime mode over DDS: a player process is killed and restarted; it rejoins from its
checkpoint (its weights continue, they do not restart from the initial ones) while the
other player keeps learning. Synchronised on messages and process exit only."""
import os
import signal
import time

import numpy as np
import pytest
from nash_cl_msgs.msg import LearningDiagnostics

from nash_cl_ros.graph import topics

from support.graph_nodes import DEADLINE, NodeProcess, Probe, ros_args

pytestmark = pytest.mark.realtime  # wall-clock timing: run alone (scripts/test.sh)

# A killed or frozen player's held control may let the open-loop unstable plant leave the default
# bounds (core.runs.divergence); what is tested here is not the learning, so they are out of the way.
REALTIME = ["run.mode:=realtime", "run.control_rate:=200.0", "run.duration:=600.0", "run.record_every:=20",
            "run.state_bound:=1e300", "run.weight_bound:=1e300"]


def test_killed_player_rejoins_from_checkpoint(ros_context, tmp_path):
    probe = Probe(ros_context)
    nodes = {}
    try:
        nodes["coordinator"] = NodeProcess("coordinator", ros_args(params=REALTIME + ["stale_timeout:=0.5"]), tmp_path, "coordinator")
        nodes["player_1"] = NodeProcess.player(1, tmp_path, params=REALTIME)
        nodes["player_2"] = NodeProcess.player(2, tmp_path, params=REALTIME)
        nodes["plant"] = NodeProcess("plant", ros_args(params=REALTIME + ["expected_subscribers:=3"]), tmp_path, "plant")
        alive = list(nodes.values())
        probe.until(lambda: probe.last_step(2) >= 200 and probe.last_step(1) >= 200, what="both players learning",
                    processes=alive)
        # Realtime nodes keep the default scheduling: latency matters more than throughput.
        assert os.SCHED_BATCH not in nodes["player_1"].scheduling_policies()
        before = probe.diagnostics[2][-1]
        initial = np.array([3.0, 3.0, 3.0])  # critic_initial of the params file
        assert np.abs(np.array(before.critic_weights) - initial).max() > 1e-3

        # The coordinator's checkpoints of player 2 as they are republished (every 0.5 s when changed).
        republished = probe.subscribe(LearningDiagnostics, topics.checkpoint_topic(2), topics.CHECKPOINT_QOS)
        nodes["player_2"].stop(signal.SIGKILL)
        others = [nodes[n] for n in ("coordinator", "player_1", "plant")]
        probe.until(lambda: any(2 in s.stale_players for s in probe.status[-3:]), what="player 2 reported stale",
                    processes=others)
        p1_at_kill = probe.last_step(1)
        probe.until(lambda: probe.last_step(1) >= p1_at_kill + 40, what="player 1 going on alone", processes=others)
        # What a restarted player is handed: a late subscriber to its checkpoint topic gets
        # the newest learning state the player published, first (not an older one).
        last_published = probe.diagnostics[2][-1]
        probe.until(lambda: republished and republished[-1].step == last_published.step,
                    what="the coordinator's checkpoint of player 2's last diagnostics", processes=others)
        latched = probe.subscribe(LearningDiagnostics, topics.checkpoint_topic(2), topics.CHECKPOINT_QOS)
        probe.until(lambda: latched, what="the latched checkpoint of player 2", processes=others)
        assert latched[0].player == 2
        assert latched[0].step == last_published.step
        assert latched[0].critic_weights == last_published.critic_weights

        # A generous checkpoint_wait: a loaded machine may take seconds to hand over the
        # latched sample, and the player joins as soon as it has it.
        restarted_ns = time.time_ns()
        nodes["player_2"] = NodeProcess.player(2, tmp_path, params=REALTIME + ["checkpoint_wait:=30.0"])

        def restarted():  # by stamp: a loaded probe may still be taking the killed player's last ones
            return [d for d in probe.diagnostics[2]
                    if d.header.stamp.sec * 1_000_000_000 + d.header.stamp.nanosec > restarted_ns]

        probe.until(lambda: restarted(), what="diagnostics of the restarted player 2",
                    processes=others + [nodes["player_2"]])
        resumed = restarted()[0]
        # It continued from its checkpoint (no later than the last diagnostics before the kill).
        assert resumed.step > 200, (f"restarted at step {resumed.step}: not from the checkpoint; its log:\n"
                                    + nodes["player_2"].output()[-3000:])
        assert resumed.step >= last_published.step >= before.step
        assert np.abs(np.array(resumed.critic_weights) - initial).max() > 1e-3
        probe.until(lambda: 2 not in probe.status[-1].stale_players and probe.last_step(2) >= resumed.step + 40,
                    what="player 2 back and learning", processes=list(nodes.values()))
        assert probe.diagnostics[1][-1].step > p1_at_kill
    finally:
        codes = {name: node.stop() for name, node in nodes.items()}
        probe.close()
    assert "rejoining from the checkpoint" in nodes["player_2"].output()
    assert all(code == 0 for code in codes.values()), "\n".join(
        f"{name} ({code}):\n{nodes[name].output()[-3000:]}" for name, code in codes.items() if code != 0)


def test_realtime_players_identify_the_drift_from_the_applied_inputs(ros_context, tmp_path):
    """Realtime, every player identifying f: each State carries the inputs the plant applied,
    so a player's data are exact whenever its timer ticks; a lost state only restarts a window."""
    from support.graph_nodes import ROOT

    config = ROOT / "config" / "two_player_unknown_drift.yaml"
    params = ["run.mode:=realtime", "run.control_rate:=100.0", "run.duration:=600.0", "run.record_every:=20"]
    probe = Probe(ros_context)
    nodes = {}
    try:
        nodes["coordinator"] = NodeProcess("coordinator", ros_args(config, params), tmp_path, "coordinator")
        for i in (1, 2):
            nodes[f"player_{i}"] = NodeProcess.player(i, tmp_path, config=config, params=params)
        nodes["plant"] = NodeProcess("plant", ros_args(config, params + ["expected_subscribers:=3"]), tmp_path, "plant")

        def identified(player):
            return any(d.identifier_identified and len(d.theta_hat) == 6 for d in probe.diagnostics.get(player, []))

        probe.until(lambda: identified(1) and identified(2), what="both players' stacks identifying theta",
                    processes=list(nodes.values()))
        theta = np.array([1.0, -2.0, -0.5, -1.0, 0.25, 0.25])
        for player in (1, 2):
            last = next(d for d in reversed(probe.diagnostics[player]) if d.identifier_identified)
            assert np.abs(np.array(last.theta_hat) - theta).max() < 1e-6, (player, list(last.theta_hat))
            assert last.identifier_rank == 6 and last.identifier_lambda_min > 0
    finally:
        codes = {name: node.stop() for name, node in nodes.items()}
        probe.close()
    assert all(code == 0 for code in codes.values()), "\n".join(
        f"{name} ({code}):\n{nodes[name].output()[-3000:]}" for name, code in codes.items() if code != 0)


def test_a_learning_rate_below_the_control_rate(ros_context, tmp_path):
    """run.learning_rate = control_rate / 5: the control law acts on every state, the players
    learn over every state (each pass integrating the five or so buffered since the last one, at
    run.time_step) and exchange weights at the learning rate."""
    params = ["run.mode:=realtime", "run.control_rate:=100.0", "run.learning_rate:=20.0", "run.duration:=600.0",
              "run.record_every:=4"]
    probe = Probe(ros_context)
    nodes = {}
    try:
        nodes["coordinator"] = NodeProcess("coordinator", ros_args(params=params), tmp_path, "coordinator")
        for i in (1, 2):
            nodes[f"player_{i}"] = NodeProcess.player(i, tmp_path, params=params)
        nodes["plant"] = NodeProcess("plant", ros_args(params=params + ["expected_subscribers:=3"]), tmp_path, "plant")
        probe.until(lambda: probe.last_step(1) >= 40 and probe.last_step(2) >= 40, what="both players learning",
                    processes=list(nodes.values()))
        # Every state is learned over: the learning steps follow the states one to one (behind
        # by at most the buffer of one learning period and the diagnostics' record period), while
        # the bundles come at the learning rate, about one per five states.
        from nash_cl_msgs.msg import ActorWeightsBundle, Control

        bundles = probe.subscribe(ActorWeightsBundle, topics.BUNDLE, topics.MONITOR_QOS)
        controls = probe.subscribe(Control, topics.CONTROL, topics.MONITOR_QOS)

        def stamp_ns(msg) -> int:
            return msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec

        # The probe may discover the plant after the players (the plant waits for these three
        # only): the bundles and diagnostics compared are those since its first state.
        def bundles_since_the_first_state():
            return [b for b in bundles if probe.states and stamp_ns(b) >= stamp_ns(probe.states[0])]

        probe.until(lambda: len(bundles_since_the_first_state()) >= 20
                    and stamp_ns(probe.diagnostics[1][-1]) >= stamp_ns(probe.states[0]),
                    what="20 bundles and player 1's diagnostics after the probe's first state", processes=list(nodes.values()))
        diag = probe.diagnostics[1][-1]
        state_steps = [s.step for s in probe.states if stamp_ns(s) <= stamp_ns(diag)]
        assert max(state_steps) - 20 <= diag.step <= max(state_steps) + 1, (diag.step, max(state_steps))
        window = bundles_since_the_first_state()
        span = 1e-9 * (stamp_ns(window[-1]) - stamp_ns(window[0]))
        # (by the states' step numbers: the probe may miss some of a latest-value writer's states)
        meanwhile = [s.step for s in probe.states if stamp_ns(window[0]) <= stamp_ns(s) <= stamp_ns(window[-1])]
        assert span > 0 and meanwhile and max(meanwhile) - min(meanwhile) >= 3 * (len(window) - 1), (meanwhile, len(window))
        # A control answers each state: player 1's controls carry the states' steps, none twice.
        own = [c.step for c in controls if c.player == 1]
        assert own and len(own) == len(set(own)), own[:50]
        initial = np.array([3.0, 3.0, 3.0])  # critic_initial of the params file
        assert np.abs(np.array(probe.diagnostics[1][-1].critic_weights) - initial).max() > 1e-3
    finally:
        codes = {name: node.stop() for name, node in nodes.items()}
        probe.close()
    assert all(code == 0 for code in codes.values()), "\n".join(
        f"{name} ({code}):\n{nodes[name].output()[-3000:]}" for name, code in codes.items() if code != 0)


def test_realtime_with_a_sample_period_above_the_learning_step(ros_domain, tmp_path):
    """run.sample_period 5 ms, run.time_step 1 ms, realtime, the game's nodes in one process: the
    plant's timer ticks every 5 ms (run.control_rate 0: 1 / sample_period) and takes five Euler
    steps a tick, the players learn five steps a sample; the run reports its late samples and
    learning lag and learns. Nothing here depends on how fast the machine is: the counts are
    checked against each other, the learning against the initial weights."""
    import json
    import subprocess

    import yaml

    from support.graph_nodes import ROOT

    document = yaml.safe_load((ROOT / "config" / "two_player.yaml").read_text())
    document["/**"]["ros__parameters"]["run"]["sample_period"] = 0.005
    config = tmp_path / "two_player_5ms.yaml"
    config.write_text(yaml.safe_dump(document, sort_keys=False))
    out = tmp_path / "result.json"
    result = subprocess.run(
        ["bash", str(ROOT / "scripts" / "run_game.sh"), str(config), "--mode", "realtime", "--duration", "2",
         "--one-process", "--no-record", "--json", str(out), "--timeout", "120"],
        cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stdout + result.stderr
    graph = json.loads(out.read_text())
    samples = graph["samples"]
    assert samples > 0 and graph["steps"] == 5 * samples  # Euler steps of run.time_step, five a sample
    assert graph["t_final"] == pytest.approx(samples * 0.005, abs=1e-9)  # the plant's clock: samples x sample period
    late = graph["late_samples"]
    assert late["samples"] == samples and 0 <= late["total"] <= samples and late["fraction"] == late["total"] / samples
    assert len(late["by_player"]) == 2
    assert "late samples" in result.stdout and "learning lag" in result.stdout
    for i, player in enumerate(graph["players"]):
        assert graph["learning_lag"][i] >= 0.0 and graph["latency"][i]["count"] > 0
        learned = graph["learning_steps"][i]
        assert learned % 5 == 0 and 0 < learned <= 5 * (samples + 1)  # whole samples, five steps each
        ideal = np.asarray(player["ideal_weights"])
        initial_error = np.abs(np.array([3.0, 3.0, 3.0]) - ideal).max()  # critic_initial of the params file
        assert player["critic_error"] < 0.1 * initial_error, (i, player["critic_error"])
