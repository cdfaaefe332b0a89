"""Realtime start and end over DDS: no player is stale while the game waits for the plant's
first state; the run ends with every player's final diagnostics, which become the
coordinator's last checkpoints; a player that cannot send them is waited for final_timeout
only, and named. Synchronised on messages (their stamps) and process exits only."""
import signal

import pytest
from nash_cl_msgs.msg import LearningDiagnostics

from nash_cl_ros.graph import topics

from support.graph_nodes import DEADLINE, NodeProcess, Probe, ros_args

pytestmark = pytest.mark.realtime  # wall-clock timing: run alone (scripts/test.sh)

# A killed or frozen player's held control may let the open-loop unstable plant leave the default
# bounds (core.runs.divergence); what is tested here is not the learning, so they are out of the way.
REALTIME = ["run.mode:=realtime", "run.control_rate:=100.0", "run.record_every:=10",
            "run.state_bound:=1e300", "run.weight_bound:=1e300"]


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _running_span(probe) -> float:
    running = [_stamp(s) for s in probe.status if s.state == "running"]
    return running[-1] - running[0] if running else 0.0


def test_waiting_players_are_not_stale_and_the_run_ends_with_their_final_diagnostics(ros_context, tmp_path):
    probe = Probe(ros_context)
    params = REALTIME + ["run.duration:=2.0"]
    checkpoints = {i: probe.subscribe(LearningDiagnostics, topics.checkpoint_topic(i), topics.CHECKPOINT_QOS) for i in (1, 2)}
    nodes = {}
    try:
        nodes["coordinator"] = NodeProcess("coordinator", ros_args(params=params), tmp_path, "coordinator")
        nodes["player_1"] = NodeProcess.player(1, tmp_path, params=params)
        nodes["player_2"] = NodeProcess.player(2, tmp_path, params=params)
        # No plant yet: the players have joined (the coordinator runs) and wait for the first
        # state. Watch the status for more than twice stale_timeout (1 s) of its own stamps.
        probe.until(lambda: _running_span(probe) >= 2.5, what="2.5 s of status while waiting for the plant",
                    processes=list(nodes.values()))
        waiting = [s for s in probe.status if s.state == "running"]
        assert not any(list(s.stale_players) for s in waiting), [list(s.stale_players) for s in waiting]

        nodes["plant"] = NodeProcess("plant", ros_args(params=params), tmp_path, "plant")  # 3 subscribers, from the game
        for name, node in nodes.items():
            assert node.wait(DEADLINE + 60) == 0, node.output()
        probe.until(lambda: all(c and c[-1].final for c in checkpoints.values())
                    and all(any(d.final for d in probe.diagnostics.get(i, [])) for i in (1, 2)),
                    what="the final diagnostics and checkpoints")
        for i in (1, 2):
            finals = [d for d in probe.diagnostics[i] if d.final]
            assert len(finals) == 1, [d.step for d in finals]
            final = finals[0]
            assert final.step == max(d.step for d in probe.diagnostics[i])  # nothing after it
            last = checkpoints[i][-1]
            assert (last.step, list(last.critic_weights), list(last.actor_weights)) == \
                (final.step, list(final.critic_weights), list(final.actor_weights))
            logged = f"finished after {final.step} learning steps"
            assert logged in nodes[f"player_{i}"].output(), nodes[f"player_{i}"].output()
        assert "did not arrive" not in nodes["coordinator"].output()
    finally:
        for node in nodes.values():
            node.stop()
        probe.close()


def test_a_player_that_sends_no_final_diagnostics_is_waited_for_final_timeout_and_named(ros_context, tmp_path):
    probe = Probe(ros_context)
    params = REALTIME + ["run.duration:=6.0"]
    nodes = {}
    try:
        # stale_timeout long: the frozen player stays present and not stale, so it is waited for.
        nodes["coordinator"] = NodeProcess("coordinator", ros_args(params=params + ["stale_timeout:=600.0", "final_timeout:=1.5"]),
                                           tmp_path, "coordinator")
        nodes["player_1"] = NodeProcess.player(1, tmp_path, params=params)
        nodes["player_2"] = NodeProcess.player(2, tmp_path, params=params)
        nodes["plant"] = NodeProcess("plant", ros_args(params=params), tmp_path, "plant")
        probe.until(lambda: probe.last_step(1) >= 20 and probe.last_step(2) >= 20, what="both players learning",
                    processes=list(nodes.values()))
        nodes["player_2"].process.send_signal(signal.SIGSTOP)
        assert not any(s.state == "finished" for s in probe.status), "the run ended before player 2 was frozen"
        for name in ("coordinator", "plant", "player_1"):
            assert nodes[name].wait(DEADLINE + 60) == 0, nodes[name].output()
        probe.until(lambda: any(d.final for d in probe.diagnostics[1]), what="player 1's final diagnostics")
        out = nodes["coordinator"].output()
        assert "player 2's final diagnostics did not arrive within 1.5 s of finished; its result is its checkpoint of step" in out, out
        assert "player 1's final" not in out
        assert any(d.final for d in probe.diagnostics[1]) and not any(d.final for d in probe.diagnostics[2])
    finally:
        if nodes.get("player_2") is not None and nodes["player_2"].process.poll() is None:
            nodes["player_2"].process.send_signal(signal.SIGCONT)
        for node in nodes.values():
            node.stop()
        probe.close()
