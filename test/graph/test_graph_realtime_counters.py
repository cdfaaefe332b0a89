"""Realtime promises of the README, over DDS with real node processes: a tick on a stale input
counts as a late step, a gap in received steps as lost messages, and a restarted player whose
checkpoint does not come within checkpoint_wait starts from the initial weights, with a warning.
Synchronised on messages and process exits only."""
import signal

import numpy as np
from nash_cl_msgs.msg import ActorWeightsBundle, LearningDiagnostics
from rclpy.qos import QoSProfile

from nash_cl_ros.graph import topics

from graph_nodes import NAMESPACE, NodeProcess, Probe, ros_args

RATE = 400.0  # Hz: the players' subscriptions keep 1000 samples, so a 4 s freeze overflows them
REALTIME = ["run.mode:=realtime", f"run.control_rate:={RATE}", "run.duration:=600.0", "run.record_every:=20"]
INITIAL = np.array([3.0, 3.0, 3.0])  # critic_initial and actor_initial of the params file


def _first_after(probe, player, step, processes, what):
    probe.until(lambda: probe.last_step(player) >= step, what=what, processes=processes)
    return next(d for d in probe.diagnostics[player] if d.step >= step)


def test_late_steps_lost_messages_and_the_checkpoint_wait_fallback(ros_context, tmp_path):
    probe = Probe(ros_context)
    bundles = probe.subscribe(ActorWeightsBundle, topics.BUNDLE, topics.MONITOR_QOS)
    # A publisher of a checkpoint topic that never sends: what a restarted player finds when
    # the coordinator has no checkpoint of it to give.
    silent = probe.node.create_publisher(LearningDiagnostics, f"{NAMESPACE}/silent_checkpoint", QoSProfile(depth=1))
    nodes = {}
    try:
        nodes["coordinator"] = NodeProcess("coordinator", ros_args(params=REALTIME + ["stale_timeout:=600.0"]), tmp_path, "coordinator")
        nodes["player_1"] = NodeProcess.player(1, tmp_path, params=REALTIME)
        nodes["player_2"] = NodeProcess.player(2, tmp_path, params=REALTIME)
        nodes["plant"] = NodeProcess("plant", ros_args(params=REALTIME + ["expected_subscribers:=3"]), tmp_path, "plant")
        everyone = list(nodes.values())
        probe.until(lambda: probe.last_step(1) >= 200 and probe.last_step(2) >= 200, what="both players learning",
                    processes=everyone)

        # late_steps: with the coordinator frozen every tick of player 1 acts on a bundle older
        # than 1.5 control periods, so from 40 ticks after the freeze on, each step is late.
        nodes["coordinator"].process.send_signal(signal.SIGSTOP)
        try:
            seen = probe.last_step(1)
            first = _first_after(probe, 1, seen + 60, [nodes["player_1"], nodes["plant"]], "player 1 going on, coordinator frozen")
            second = _first_after(probe, 1, first.step + 100, [nodes["player_1"], nodes["plant"]], "100 more steps")
        finally:
            nodes["coordinator"].process.send_signal(signal.SIGCONT)
        assert second.late_steps - first.late_steps == second.step - first.step, (first, second)
        assert second.late_steps <= second.step

        # lost_messages: player 1 frozen while the plant and the coordinator publish 1600 steps;
        # its subscriptions (1000 samples, as the publishers' histories) cannot hold them all,
        # so it sees gaps in the step numbers of state and bundle.
        before = probe.diagnostics[1][-1]
        nodes["player_1"].process.send_signal(signal.SIGSTOP)
        try:
            state_at_stop = probe.states[-1].step
            bundles_at_stop = len(bundles)
            probe.until(lambda: probe.states[-1].step >= state_at_stop + 1600 and len(bundles) >= bundles_at_stop + 1600,
                        what="1600 states and bundles while player 1 is frozen", processes=[nodes["plant"], nodes["coordinator"]])
            published_meanwhile = (probe.states[-1].step - state_at_stop) + (len(bundles) - bundles_at_stop)
        finally:
            nodes["player_1"].process.send_signal(signal.SIGCONT)
        after = _first_after(probe, 1, before.step + 40, everyone, "player 1 back")
        lost = after.lost_messages - before.lost_messages
        # at least what overflowed one 1000-sample history per topic, no more than was published
        # (measured: 1223 of 3207, i.e. all but the 2 x 1000 kept)
        assert 2 * (1600 - 1000) <= lost <= published_meanwhile + 2 * 40, (lost, published_meanwhile)

        # checkpoint_wait: player 2 restarted, its checkpoint topic remapped onto the silent one.
        nodes["player_2"].stop(signal.SIGKILL)
        seen = len(probe.diagnostics[2])
        args = ros_args(params=REALTIME + ["checkpoint_wait:=1.0"]) + [
            "-r", "__node:=player_2", "-p", "player_index:=2", "-r", f"checkpoints/player_2:={NAMESPACE}/silent_checkpoint"]
        nodes["player_2"] = NodeProcess("player", args, tmp_path, "player_2_restarted")
        others = [nodes[n] for n in ("coordinator", "player_1", "plant")]
        probe.until(lambda: len(probe.diagnostics[2]) > seen, what="diagnostics of the restarted player 2",
                    processes=others + [nodes["player_2"]])
        resumed = probe.diagnostics[2][seen]
        assert resumed.step == 20, f"first diagnostics at step {resumed.step}: not a fresh start from step 0"
        # Not the weights it had before the kill (which a checkpoint would have continued):
        # 20 steps from the initial ones, far from where the killed player had got to.
        last = probe.diagnostics[2][seen - 1]
        assert np.abs(np.array(resumed.critic_weights) - np.array(last.critic_weights)).max() > 0.5, (resumed, last)
    finally:
        codes = {name: node.stop() for name, node in nodes.items()}
        silent.destroy()
        probe.close()
    output = nodes["player_2"].output()
    assert "no checkpoint of this player arrived within 1 s of finding the coordinator; starting from the initial weights" in output, output
    assert "rejoining from the checkpoint" not in output
    assert all(code == 0 for code in codes.values()), "\n".join(
        f"{name} ({code}):\n{nodes[name].output()[-3000:]}" for name, code in codes.items() if code != 0)
