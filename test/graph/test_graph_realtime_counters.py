"""Realtime promises of the README, over DDS with real node processes: a sample the plant takes
before a player's control of the one before has come counts as late for that player, a gap in
received steps as lost messages, and a restarted player whose
checkpoint does not come within checkpoint_wait starts from the initial weights, with a warning.
Synchronised on messages and process exits only."""
import signal
import time

import numpy as np
import pytest
from nash_cl_msgs.msg import ActorWeights, ActorWeightsBundle, LearningDiagnostics

from nash_cl_ros.graph import topics

from support.graph_nodes import NAMESPACE, NodeProcess, Probe, datagrams_queued_at_most, ros_args

pytestmark = pytest.mark.realtime  # wall-clock timing: run alone (scripts/test.sh)

RATE = 400.0  # Hz
KEPT = 10 + 1  # samples of one realtime topic a frozen reader can still take: its depth (topics.realtime_reader_qos) and the writer's one
# The test starves the players of bundles, then player 1 of everything for 2 s or more: the
# plant holds its last control meanwhile, and from the params file's x(0) the open-loop unstable
# plant grew (|x| = 2.6e3 at t = 3.2 s, and under two busy loops past what the learning laws can
# take: the critic overflowed and player 1 rightly ended as diverged). What is counted here does
# not depend on x, so the game starts at its equilibrium x = 0 and stays there (u(0) = 0); the
# players learn at their extrapolation points, and the bounds are out of the way.
# The weights exchanged every tick (run.learning_rate = the control rate; the default, 100 Hz,
# would make the 800 bundles the freeze waits for take four times as long).
REALTIME = ["run.mode:=realtime", f"run.control_rate:={RATE}", f"run.learning_rate:={RATE}", "run.duration:=600.0", "run.record_every:=20",
            "run.initial_state:=[0.0, 0.0]", "run.state_bound:=1e300", "run.weight_bound:=1e300"]
INITIAL = np.array([3.0, 3.0, 3.0])  # critic_initial and actor_initial of the params file


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_late_steps_lost_messages_and_the_checkpoint_wait_fallback(ros_context, tmp_path, monkeypatch):
    # The nodes talk over UDP only. Over the default transports (shared memory first) player 1
    # once made no step in 60 s while the coordinator was frozen (1 run in about 10), presumably
    # a shared-memory lock held by the frozen process; with UDPv4 only, 8 runs of 8 passed.
    # Counting does not depend on the transport.
    monkeypatch.setenv("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    probe = Probe(ros_context)
    bundles = probe.subscribe(ActorWeightsBundle, topics.BUNDLE, topics.MONITOR_QOS)
    # A publisher of a checkpoint topic that never sends: what a restarted player finds when
    # the coordinator has no checkpoint of it to give.
    silent = probe.node.create_publisher(LearningDiagnostics, f"{NAMESPACE}/silent_checkpoint", topics.CHECKPOINT_QOS)
    nodes = {}
    try:
        nodes["coordinator"] = NodeProcess("coordinator", ros_args(params=REALTIME + ["stale_timeout:=600.0"]), tmp_path, "coordinator")
        nodes["player_1"] = NodeProcess.player(1, tmp_path, params=REALTIME)
        nodes["player_2"] = NodeProcess.player(2, tmp_path, params=REALTIME)
        nodes["plant"] = NodeProcess("plant", ros_args(params=REALTIME + ["expected_subscribers:=3"]), tmp_path, "plant")
        everyone = list(nodes.values())
        probe.until(lambda: probe.last_step(1) >= 200 and probe.last_step(2) >= 200 and probe.states and bundles,
                    what="both players learning, states and bundles here", processes=everyone)

        # lost_messages: player 1 frozen while the plant and the coordinator publish 800 steps;
        # latest-value topics keep only the newest few for it, so it sees gaps in the step
        # numbers of state and bundle: all but KEPT a topic are lost.
        before = probe.diagnostics[1][-1]
        queued = datagrams_queued_at_most(nodes["player_1"].process.pid)
        nodes["player_1"].process.send_signal(signal.SIGSTOP)
        stopped_ns = time.time_ns()
        try:
            # 800 states and bundles published after the freeze, by their stamps (the probe may
            # lag behind the plant and the coordinator on a loaded machine).
            def published_since_stop(messages):
                return sum(1 for m in messages if _stamp_ns(m) > stopped_ns)

            probe.until(lambda: published_since_stop(probe.states) >= 800 and published_since_stop(bundles) >= 800,
                        what="800 states and bundles while player 1 is frozen", processes=[nodes["plant"], nodes["coordinator"]])
        finally:
            nodes["player_1"].process.send_signal(signal.SIGCONT)
            resumed_ns = time.time_ns()
        during = [sum(1 for m in messages if stopped_ns < _stamp_ns(m) < resumed_ns) for messages in (probe.states, bundles)]
        # Late where the deadline is: every sample the plant took while player 1 was frozen held
        # a control of player 1 for an older state than the one before (but the first few, the
        # freeze landing between a state and its answer), counted in the states for player 1.
        frozen_states = sorted((m for m in probe.states if stopped_ns < _stamp_ns(m) < resumed_ns), key=lambda m: m.step)
        first_frozen, last_frozen = frozen_states[0], frozen_states[-1]
        late_meanwhile = last_frozen.late_by_player[0] - first_frozen.late_by_player[0]
        span = last_frozen.step - first_frozen.step
        assert span - KEPT <= late_meanwhile <= span, (late_meanwhile, span)
        for state in (first_frozen, last_frozen):
            assert len(state.late_by_player) == 2
            assert max(state.late_by_player) <= state.late_samples <= state.step, state
        # Diagnostics published a second after the freeze ended, when player 1 has long taken what
        # was queued for it: on a loaded machine the probe may still be taking ones published before
        # SIGSTOP landed, and the first ticks after SIGCONT may run before the queued states do
        # (both seen as lost 0).
        settled_ns = resumed_ns + 1_000_000_000
        probe.until(lambda: any(_stamp_ns(d) > settled_ns for d in probe.diagnostics[1]), what="player 1 back", processes=everyone)
        after = next(d for d in probe.diagnostics[1] if _stamp_ns(d) > settled_ns)
        lost = after.lost_messages - before.lost_messages
        # The probe takes its topics one message at a time: once it has a state and a bundle
        # stamped after `after`, it has taken every earlier one it was given.
        probe.until(lambda: any(_stamp_ns(m) > _stamp_ns(after) for m in probe.states)
                    and any(_stamp_ns(m) > _stamp_ns(after) for m in bundles), what="the probe past player 1's diagnostics",
                    processes=everyone)
        # What was published between the two diagnostics, by step numbers (the probe itself may
        # miss some of them on a loaded machine, so counting what it received undercounts).
        def step_span(messages):
            steps = [m.step for m in messages if _stamp_ns(before) < _stamp_ns(m) < _stamp_ns(after)]
            return max(steps) - min(steps) + 1 if steps else 0

        published_meanwhile = step_span(probe.states) + step_span(bundles)
        # At least all that was published during the freeze but what the player could still
        # take: KEPT a topic, and what the kernel queued on its socket while it was stopped
        # (states and bundles arrive on one; its DDS threads hand those on as it resumes, and
        # under load the executor takes some before the history drops them; a bound of KEPT and
        # 40 alone failed one run in a few). No more than was published in all.
        assert sum(during) - 2 * KEPT - 2 * 40 - queued <= lost <= published_meanwhile, (
            lost, during, queued, published_meanwhile)

        # checkpoint_wait: player 2 restarted, its checkpoint topic remapped onto the silent one.
        # What it starts from is its first ActorWeights, published on its first bundle after
        # joining (to a probe subscribed before it starts).
        nodes["player_2"].stop(signal.SIGKILL)
        old_step = probe.last_step(2)
        old_actor = np.array(probe.diagnostics[2][-1].actor_weights)
        weights = probe.subscribe(ActorWeights, topics.ACTOR_WEIGHTS, topics.LOCKSTEP_QOS)
        restarted_ns = time.time_ns()
        args = ros_args(params=REALTIME + ["checkpoint_wait:=2.0"]) + [
            "-r", "__node:=player_2", "-p", "player_index:=2", "-r", f"checkpoints/player_2:={NAMESPACE}/silent_checkpoint"]
        nodes["player_2"] = NodeProcess("player", args, tmp_path, "player_2_restarted")
        others = [nodes[n] for n in ("coordinator", "player_1", "plant")]

        def restarted():
            return sorted((w for w in weights if w.player == 2 and _stamp_ns(w) >= restarted_ns), key=lambda w: w.step)

        # Its first weights are enough (they are what it starts from); a loaded machine may take
        # long to start the process and to hand the probe 1600 messages a second besides.
        probe.until(lambda: restarted(), timeout=150.0, what="the restarted player 2's weights",
                    processes=others + [nodes["player_2"]])
        first = restarted()[0]
        # From the initial weights (a checkpoint would have continued the learned ones), and
        # numbered on from its predecessor's last, so that the coordinator shares them.
        # (The probe may miss the very first, step for step: the writer keeps only its newest.)
        assert first.step > old_step > 200, (first.step, old_step)

        def nearer_initial(actor):
            actor = np.asarray(actor)
            return np.abs(actor - INITIAL).max() < np.abs(actor - old_actor).max()

        assert nearer_initial(first.actor_weights), (list(first.actor_weights), old_actor)
        shared = []

        def shared_rows():
            shared[:] = [b for b in bundles if b.source_steps[1] >= first.step]
            return shared

        probe.until(shared_rows, what="a bundle with the restarted player 2's weights", processes=others + [nodes["player_2"]])
        assert nearer_initial(shared[0].actor_weights[3:6]), (list(shared[0].actor_weights), old_actor)
    finally:
        # (the restarted player first: it joined last)
        codes = {name: nodes[name].stop() for name in ("player_2", "player_1", "plant", "coordinator") if name in nodes}
        silent.destroy()
        probe.close()
    output = nodes["player_2"].output()
    assert "no checkpoint of this player arrived within 2 s of finding the coordinator; starting from the initial weights" in output, output
    assert "rejoining from the checkpoint" not in output
    assert all(code == 0 for code in codes.values()), "\n".join(
        f"{name} ({code}):\n{nodes[name].output()[-3000:]}" for name, code in codes.items() if code != 0)
