"""How a realtime node reads its inputs, over real DDS in one process: a plant takes at its tick
the controls that have arrived, whether or not the executor has handed them on yet, and a
player answers only the newest of the states that queued up while it was busy, yet learns over
every one of them, exactly as the same samples learned one by one.

The nodes are real rclpy nodes; the tests call the tick or spin the executor themselves, and
wait on matched counts and acknowledgements, never on the clock."""
import time

import numpy as np
import pytest
from nash_cl_msgs.msg import ActorWeightsBundle, Control, GameStatus, State
from rclpy.duration import Duration
from rclpy.node import Node

from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.runs.agents import PlayerAgent
from nash_cl_ros.graph import topics
from nash_cl_ros.graph.lifecycle import make_executor
from nash_cl_ros.graph.messages import stamp, take_pending
from nash_cl_ros.graph.plant_node import PlantNode
from nash_cl_ros.graph.player_node import PlayerNode

from support.graph_nodes import CONFIG, DEADLINE, NAMESPACE

REALTIME = ["--ros-args", "--params-file", str(CONFIG), "-p", "run.mode:=realtime"]


def _until(condition, what: str, spin=None):
    """Wait for ``condition()``: a matched count or a message (``spin`` dispatches, if given)."""
    end = time.monotonic() + DEADLINE
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        if spin is not None:
            spin()
        else:
            time.sleep(0.01)  # the middleware's discovery threads work meanwhile; polled, not awaited


def _delivered(publisher):
    """Every sample of a reliable ``publisher`` acknowledged: in its readers' histories."""
    assert publisher.wait_for_all_acked(Duration(seconds=DEADLINE))


def _control(node, player: int, step: int, u: float) -> Control:
    msg = Control(player=player, step=step, u=[u])
    stamp(msg.header, node.get_clock())
    return msg


def test_take_pending_hands_over_what_arrived_and_the_executor_then_finds_nothing(ros_context):
    sender = Node("sender", namespace=NAMESPACE, context=ros_context)
    reader = Node("reader", namespace=NAMESPACE, context=ros_context)
    dispatched = []
    subscription = reader.create_subscription(Control, "pending_test", dispatched.append, topics.realtime_reader_qos(2))
    publisher = sender.create_publisher(Control, "pending_test", topics.REALTIME_QOS)
    executor = make_executor(ros_context)
    try:
        assert list(take_pending(subscription)) == []
        _until(lambda: publisher.get_subscription_count() == 1, "the reader matched")
        for step in range(3):
            publisher.publish(_control(sender, 1, step, 0.5 * step))
        _delivered(publisher)
        taken = list(take_pending(subscription))
        assert [msg.step for msg, _ in taken] == [0, 1, 2]
        assert [list(msg.u) for msg, _ in taken] == [[0.0], [0.5], [1.0]]
        assert all(info["publication_sequence_number"] > 0 for _, info in taken)
        # The executor was told of three messages; their events find nothing left to take.
        executor.add_node(reader)
        for _ in range(10):
            executor.spin_once(timeout_sec=0.0)
        assert dispatched == []
    finally:
        executor.shutdown()
        sender.destroy_node()
        reader.destroy_node()


def test_the_plant_takes_at_its_tick_the_controls_that_arrived_before_it(ros_context):
    plant = PlantNode(context=ros_context, namespace=NAMESPACE, cli_args=REALTIME + ["-p", "expected_subscribers:=0"])
    sender = Node("player_1", namespace=NAMESPACE, context=ros_context)
    publisher = sender.create_publisher(Control, topics.CONTROL, topics.hot_qos(True))
    try:
        plant._try_start()  # what its start-up timer does once the subscribers are matched: State 0 out
        assert plant.started and plant.plant.step == 0
        _until(lambda: publisher.get_subscription_count() == 1, "the plant's control subscription matched")
        for step, (u1, u2) in enumerate([(0.25, -0.5), (0.125, 0.75)]):
            publisher.publish(_control(sender, 1, step, u1))
            publisher.publish(_control(sender, 2, step, u2))
            _delivered(publisher)
            plant._on_tick()  # the executor has not run: the controls are still in the reader
            np.testing.assert_array_equal(plant.plant.applied, [u1, u2])
            assert plant.plant.step == step + 1
        assert (plant.late.taken, plant.late.total, plant.late.by_player) == (2, 0, [0, 0])
        plant._on_tick()  # no control for state 2: that sample is late for both players
        assert (plant.late.taken, plant.late.total, plant.late.by_player) == (3, 1, [1, 1])
        np.testing.assert_array_equal(plant.plant.applied, [0.125, 0.75])  # the latest controls held
    finally:
        plant.destroy_node()
        sender.destroy_node()


@pytest.mark.parametrize("queued", [1, 3])
def test_a_player_answers_the_newest_queued_state_and_learns_over_every_one(ros_context, queued):
    player = PlayerNode(context=ros_context, namespace=NAMESPACE,
                        cli_args=REALTIME + ["-r", "__node:=player_1", "-p", "player_index:=1"])
    coordinator = Node("coordinator", namespace=NAMESPACE, context=ros_context)  # its status and bundle
    plant = Node("plant", namespace=NAMESPACE, context=ros_context)
    status_pub = coordinator.create_publisher(GameStatus, topics.STATUS, topics.MONITOR_WRITER_QOS)
    bundle_pub = coordinator.create_publisher(ActorWeightsBundle, topics.BUNDLE, topics.hot_qos(True))
    state_pub = plant.create_publisher(State, topics.STATE, topics.hot_qos(True))
    controls = []
    plant.create_subscription(Control, topics.CONTROL, controls.append, topics.realtime_reader_qos(2))
    executor = make_executor(ros_context)
    for node in (player, coordinator, plant):
        executor.add_node(node)
    spin = lambda: executor.spin_once(timeout_sec=0.05)  # noqa: E731
    config = load_params_file(CONFIG, {"mode": "realtime"})
    bundle = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 2.0]])  # player 2's weights: its own row is its own
    try:
        _until(lambda: status_pub.get_subscription_count() >= 1 and bundle_pub.get_subscription_count() >= 1
               and state_pub.get_subscription_count() >= 1, "the player's subscriptions matched", spin)
        status = GameStatus(state="waiting", mode="realtime", num_players=2)
        message = ActorWeightsBundle(step=0, num_players=2, basis_size=3, actor_weights=bundle.ravel().tolist(),
                                     source_steps=[0, 0], present=[True, True])
        for msg in (status, message):
            stamp(msg.header, coordinator.get_clock())
        status_pub.publish(status)
        bundle_pub.publish(message)
        _until(lambda: player.joined and player.latest_bundle is not None, "the player joined, a bundle held", spin)
        # States queued while the player's executor did not run (a busy player), all delivered.
        states = [np.array([1.0, -0.5]) * (1.0 - 0.01 * k) for k in range(queued)]
        for k, x in enumerate(states):
            msg = State(step=k, time=k * config.run.period, x=x.tolist(), applied_controls=[0.0, 0.0])
            stamp(msg.header, plant.get_clock())
            state_pub.publish(msg)
        _delivered(state_pub)
        _until(lambda: controls and player.agent.step == queued and not player.pass_posted,
               "the answer and the learning over every state", spin)
        for _ in range(10):  # whatever else was queued: nothing more is answered
            executor.spin_once(timeout_sec=0.0)
        assert [c.step for c in controls] == [queued - 1]  # the newest state only
        assert player.controls_sent == 1 and player.lost_messages == 0
        # The learning: the same updates as the same samples learned one by one, bit for bit.
        reference = PlayerAgent(config, 0)
        for k, x in enumerate(states):
            reference.observe(k, x, np.zeros(2), k * config.run.period, learning_step=k)
            reference.control(x, k * config.run.period)
            reference.learn(bundle, diagnostics=False)
        assert reference.step == player.agent.step == queued
        np.testing.assert_array_equal(player.agent.learning.flat, reference.learning.flat)
        # The answer went out before any of that learning: from the initial actor weights.
        np.testing.assert_array_equal(controls[0].u, PlayerAgent(config, 0).control(states[-1], (queued - 1) * config.run.period))
    finally:
        executor.shutdown()
        for node in (player, coordinator, plant):
            node.destroy_node()
