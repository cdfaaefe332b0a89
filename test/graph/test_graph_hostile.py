"""Hostile input over real DDS: a foreign node publishes, into a running lockstep and a
running realtime game (run_game.sh, every node its own process), a short x, a NaN x, a
far-future step, a control for player 7, an infinite control, actor weights of the wrong
size and a second plant. Every game finishes; every refusal is counted by reason in the
nodes' final diagnostics / status / state and in run_game --json; lockstep still equals the
simulator; realtime ends near an undisturbed run. Waits are on messages, matched counts,
acknowledgements and process exits only.
"""
import json
import math
import subprocess

import numpy as np
import pytest

from support.graph_nodes import CONFIG, DEADLINE, NAMESPACE, ROOT, Probe

N = 2  # players of config/two_player.yaml


def _start_game(tmp_path, name, *args):
    out = tmp_path / f"{name}.json"
    log = open(tmp_path / f"{name}.log", "w")
    process = subprocess.Popen(
        ["bash", str(ROOT / "scripts" / "run_game.sh"), str(CONFIG), "--no-record", "--json", str(out),
         "--timeout", "150", *map(str, args)],
        cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, text=True)
    return process, out, tmp_path / f"{name}.log"


def _finish(process, out, log):
    try:
        code = process.wait(180)
    except subprocess.TimeoutExpired:
        process.kill()
        raise AssertionError(f"run_game did not finish:\n{log.read_text()}") from None
    assert code == 0, log.read_text()
    return json.loads(out.read_text())


class Intruders:
    """The foreign nodes and their publishers, made before the game starts: discovering them is
    done while the game's nodes come up, so the game need not last for a discovery under load."""

    def __init__(self, context):
        from nash_cl_msgs.msg import ActorWeights, Control, State
        from rclpy.node import Node

        from nash_cl_ros.graph import topics

        self.intruder = Node("intruder", namespace=NAMESPACE, context=context)
        self.second_plant = Node("plant_2", namespace=NAMESPACE, context=context)
        self.state_pub = self.intruder.create_publisher(State, topics.STATE, topics.LOCKSTEP_QOS)
        self.control_pub = self.intruder.create_publisher(Control, topics.CONTROL, topics.LOCKSTEP_QOS)
        self.weights_pub = self.intruder.create_publisher(ActorWeights, topics.ACTOR_WEIGHTS, topics.LOCKSTEP_QOS)
        self.plant_pub = self.second_plant.create_publisher(State, topics.STATE, topics.LOCKSTEP_QOS)

    def destroy(self):
        self.intruder.destroy_node()
        self.second_plant.destroy_node()


def _attack(probe, intruders: Intruders, realtime: bool, process):
    """Publish every hostile message once the game runs; return once each is acknowledged."""
    from nash_cl_msgs.msg import ActorWeights, Control, State
    from rclpy.duration import Duration

    probe.until(lambda: probe.last_step(1) >= 20 and probe.last_step(2) >= 20, what="the game running")
    intruder = intruders.intruder
    state_pub, control_pub = intruders.state_pub, intruders.control_pub
    weights_pub, plant_pub = intruders.weights_pub, intruders.plant_pub
    takers = N + 1 + int(realtime)  # players, this probe, the realtime coordinator
    probe.until(lambda: state_pub.get_subscription_count() >= takers and plant_pub.get_subscription_count() >= takers
                and control_pub.get_subscription_count() >= 1 and weights_pub.get_subscription_count() >= 1,
                what="the graph matching the intruder")
    probe.until(lambda: bool(probe.states), what="a state")
    step = probe.states[-1].step
    clock = intruder.get_clock()

    def stamped(msg):
        ns = clock.now().nanoseconds
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10 ** 9)
        return msg

    state_pub.publish(stamped(State(step=step + 1, time=0.0, x=[1.0])))  # short x
    state_pub.publish(stamped(State(step=step + 1, time=0.0, x=[math.nan, 1.0])))  # NaN x
    state_pub.publish(stamped(State(step=10 ** 12, time=1e9, x=[5.0, 5.0])))  # far-future step
    control_pub.publish(stamped(Control(player=7, step=step, u=[1.0])))  # no player 7
    control_pub.publish(stamped(Control(player=1, step=step, u=[math.inf])))  # infinite control
    weights_pub.publish(stamped(ActorWeights(player=1, step=step, actor_weights=[1.0, 2.0])))  # p = 3
    plant_pub.publish(stamped(State(step=0, time=0.0, x=[1.0, 1.0])))  # a second plant, from step 0
    for pub in (state_pub, control_pub, weights_pub, plant_pub):
        assert pub.wait_for_all_acked(Duration(seconds=DEADLINE)), "the graph did not acknowledge the intruder"
    # Stay on the graph until the game ends, so the discovery of the second publishers is seen.
    probe.until(lambda: process.poll() is not None or any(s.state == "finished" for s in probe.status),
                timeout=180, what="the game finishing")


def _expect(graph, realtime: bool):
    rejected = graph["rejected"]
    if not realtime:
        for i in range(1, N + 1):
            # None of another writer's states is believed (the publication sequence of the
            # plant's writer, graph.message_checks.SequenceLock), the second plant's included.
            assert rejected[f"player_{i}"] == {"not_the_source": 4}, rejected
        assert rejected["plant"] == {"bad_player": 1, "not_the_source": 1}, rejected
        assert rejected["coordinator"] == {"not_the_source": 1}, rejected
    else:
        # Realtime readers keep the newest few samples of a topic (topics.realtime_reader_qos):
        # a node starved of the CPU for longer than its depth lasts (two busy loops on the
        # cores: the coordinator once took none of the three foreign states) drops the oldest,
        # foreign ones included, unseen. So: no node refuses more than it was sent or for
        # another reason, and each hostile message is refused by a node that takes its topic.
        expected = {"player_1": {"wrong_size": 1, "non_finite": 1, "step_jump": 1},
                    "player_2": {"wrong_size": 1, "non_finite": 1, "step_jump": 1},
                    "plant": {"bad_player": 1, "non_finite": 1},
                    "coordinator": {"wrong_size": 1}}  # the short weights (it takes no state in realtime)
        counted = {node: rejected.get(node, {}) for node in expected}
        for node, counts in expected.items():
            assert set(counted[node]) <= set(counts), rejected
            assert all(counted[node][reason] <= counts[reason] for reason in counted[node]), rejected
        state_takers = ("player_1", "player_2")
        for reason in ("wrong_size", "non_finite", "step_jump"):  # the short, NaN and far-future states
            assert any(counted[node].get(reason, 0) >= 1 for node in state_takers), rejected
        assert counted["plant"] and counted["coordinator"].get("wrong_size", 0) >= 1, rejected
    conflicts = graph["source_conflicts"]
    assert any("/state: " in c and "/plant_2 (" in c for c in conflicts), conflicts
    assert any("/state: " in c and "/intruder (" in c for c in conflicts), conflicts
    assert any("/actor_weights: " in c and "/intruder (" in c for c in conflicts), conflicts


@pytest.mark.slow
def test_lockstep_game_under_attack_equals_the_simulator(ros_context, tmp_path):
    duration = 1.5
    probe = Probe(ros_context)
    intruders = Intruders(ros_context)
    process, out, log = _start_game(tmp_path, "lockstep", "--duration", duration)
    try:
        _attack(probe, intruders, False, process)
        graph = _finish(process, out, log)
    finally:
        if process.poll() is None:
            process.kill()
        intruders.destroy()
        probe.close()
    _expect(graph, realtime=False)
    _equals_the_simulator(graph, duration)


def _equals_the_simulator(graph, duration: float) -> None:
    from nash_cl_ros.core.config.sections import load_params_file
    from nash_cl_ros.core.runs.simulator import Simulator

    trajectory = Simulator(load_params_file(CONFIG, {"duration": duration, "integrator": "euler"})).run()
    assert graph["steps"] == trajectory.steps
    for i, player in enumerate(graph["players"]):
        for key, expected in (("critic_weights", trajectory.final_learner.critic[i]),
                              ("actor_weights", trajectory.final_learner.actor[i])):
            error = np.abs(np.asarray(player[key]) - expected).max() / np.abs(expected).max()
            assert error < 1e-9, (key, error)
    assert np.abs(np.asarray(graph["x_final"]) - trajectory.final_state).max() < 1e-9


@pytest.mark.slow
def test_lockstep_game_believes_neither_a_foreign_finished_nor_well_formed_foreign_states_and_controls(ros_context, tmp_path):
    """Messages a content check cannot tell from the real ones: a GameStatus "finished" with the
    game's player count and mode, and States and Controls of the right sizes for every step
    ahead of the game (some within the window, there before the real ones). Without the
    sources' sequence lock the first ends the game early and the others win their steps. An
    intruder that starts while the real writers have sent fewer than ``ahead`` messages passes
    their numbers: its message numbered like the next real one must not take that one's place."""
    from nash_cl_msgs.msg import Control, GameStatus, State
    from rclpy.duration import Duration
    from rclpy.node import Node

    from nash_cl_ros.graph import topics

    duration, ahead = 1.5, 300
    probe = Probe(ros_context)
    # Made before the game starts (Intruders), so that it is discovered while the game comes up.
    intruder = Node("intruder", namespace=NAMESPACE, context=ros_context)
    status_pub = intruder.create_publisher(GameStatus, topics.STATUS, topics.MONITOR_QOS)
    state_pub = intruder.create_publisher(State, topics.STATE, topics.LOCKSTEP_QOS)
    control_pub = intruder.create_publisher(Control, topics.CONTROL, topics.LOCKSTEP_QOS)
    process, out, log = _start_game(tmp_path, "lockstep", "--duration", duration)
    try:
        probe.until(lambda: probe.last_step(1) >= 20 and probe.last_step(2) >= 20, what="the game running")
        # status: the players, the plant, run_game's watch and this probe (a volatile status is
        # lost on a reader not matched yet: under load run_game's was once late)
        probe.until(lambda: status_pub.get_subscription_count() >= N + 3 and state_pub.get_subscription_count() >= N + 1
                    and control_pub.get_subscription_count() >= 1, what="the graph matching the intruder")
        probe.until(lambda: bool(probe.states), what="a state")
        step = probe.states[-1].step
        clock = intruder.get_clock()

        def stamped(msg):
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(clock.now().nanoseconds, 10 ** 9)
            return msg

        status_pub.publish(stamped(GameStatus(state="finished", mode="lockstep", num_players=N, step=step)))
        for k in range(step + 1, step + 1 + ahead):
            state_pub.publish(stamped(State(step=k, time=k * 0.001, x=[0.5, -0.5], applied_controls=[0.1, 0.1])))
            control_pub.publish(stamped(Control(player=1, step=k, u=[2.0])))
        for pub in (status_pub, state_pub, control_pub):
            assert pub.wait_for_all_acked(Duration(seconds=DEADLINE)), "the graph did not acknowledge the intruder"
        graph = _finish(process, out, log)
    finally:
        if process.poll() is None:
            process.kill()
        intruder.destroy_node()
        probe.close()
    rejected = graph["rejected"]
    # Every foreign state and the status refused, nearly all before any other check; one that
    # happens to carry the next number of the real writer (the intruder has sent as many) fails
    # the step window instead, and does not take the real one's number. How often the two
    # numberings meet depends on how fast each advances (three times under two busy loops).
    for node in [f"player_{i}" for i in range(1, N + 1)] + ["plant"]:  # the plant: the controls and the status
        assert sum(rejected[node].values()) == ahead + 1, rejected
        assert set(rejected[node]) <= {"not_the_source", "step_out_of_window"}, rejected
        assert rejected[node]["not_the_source"] >= 0.95 * ahead, rejected
    assert rejected["run_game"] == {"status": 1}, rejected  # its watch of the game too
    assert any("/status: " in c and "/intruder (" in c for c in graph["source_conflicts"]), graph["source_conflicts"]
    _equals_the_simulator(graph, duration)  # the whole run, as if nobody had spoken


REALTIME = ("--mode", "realtime", "--control-rate", 200, "--duration", 6.0)


@pytest.mark.realtime
def test_realtime_game_under_attack_ends_near_the_undisturbed_run(ros_context, tmp_path):
    process, out, log = _start_game(tmp_path, "undisturbed", *REALTIME)
    quiet = _finish(process, out, log)
    assert quiet["rejected_total"] == {} and quiet["source_conflicts"] == [], quiet["rejected"]
    probe = Probe(ros_context)
    intruders = Intruders(ros_context)
    process, out, log = _start_game(tmp_path, "attacked", *REALTIME)
    try:
        _attack(probe, intruders, True, process)
        graph = _finish(process, out, log)
    finally:
        if process.poll() is None:
            process.kill()
        intruders.destroy()
        probe.close()
    _expect(graph, realtime=True)
    # Not the attack's state: far from x = [5, 5], near the undisturbed run.
    critic = np.array([p["critic_weights"] for p in graph["players"]])
    critic_quiet = np.array([p["critic_weights"] for p in quiet["players"]])
    difference = np.abs(critic - critic_quiet).max() / np.abs(critic_quiet).max()
    state_difference = np.abs(np.asarray(graph["x_final"]) - np.asarray(quiet["x_final"])).max()
    print(f"realtime: critic max relative difference {difference:.3g}, |x_final difference| {state_difference:.3g}, "
          f"x_final {graph['x_final']} vs {quiet['x_final']}, steps {graph['steps']} vs {quiet['steps']}")
    # Measured here: 3e-4 and 3e-3 with ~1130 steps each; a loaded machine that runs one of the
    # two games for fewer steps than the other (realtime steps are wall-clock ticks) parts them
    # more (0.05 with 614 vs 652 steps of a 5 s game), hence the margin.
    assert np.abs(graph["x_final"]).max() < 1.0  # nowhere near the step-1e12 state's x = [5, 5]
    assert difference < 0.2 and state_difference < 0.2
