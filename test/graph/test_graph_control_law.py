"""The Control a real player node publishes over DDS is eq. Vu in closed form.

The test stands in for the plant and the coordinator: it publishes State k at chosen points
and Bundle k, and checks each player's Control k against u_i typed out by hand from the
Vamvoudakis-Lewis example at the actor weights the player itself published for step k
(ActorWeights k). At step 0 those are the initial weights, set to W*, so Control 0 is the
exact Nash policy u_1* = -1/2 (cos 2x1 + 2) x2, u_2* = -1/2 (sin 4x1^2 + 2) x2.
"""
import time

import numpy as np
import yaml

from support.graph_nodes import CONFIG, DEADLINE, NAMESPACE, NodeProcess

W_STAR = np.array([[0.5, 0.0, 1.0], [0.25, 0.0, 0.5]])
POINTS = np.array([[1.0, 1.0], [-0.7, 0.3], [0.25, -1.9], [1.9, -0.4], [-1.3, -1.1], [0.6, 2.0]])
ROUND_OFF = 4e-15  # relative to max(1, |u|); measured in-process: at most 1 ulp


def policies_by_hand(x, weights):
    g1, g2 = np.cos(2.0 * x[0]) + 2.0, np.sin(4.0 * x[0] ** 2) + 2.0
    return np.array([-0.25 * g1 * (weights[0, 1] * x[0] + 2.0 * weights[0, 2] * x[1]),
                     -0.5 * g2 * (weights[1, 1] * x[0] + 2.0 * weights[1, 2] * x[1])])


def test_a_player_node_publishes_the_closed_form_control(ros_context, tmp_path):
    from nash_cl_msgs.msg import ActorWeights, ActorWeightsBundle, Control, State
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from nash_cl_ros.graph import topics

    node = Node("plant_and_coordinator", namespace=NAMESPACE, context=ros_context)
    controls, weights = {}, {}
    node.create_subscription(Control, topics.CONTROL, lambda m: controls.__setitem__((m.player, m.step), list(m.u)),
                             topics.LOCKSTEP_QOS)
    node.create_subscription(ActorWeights, topics.ACTOR_WEIGHTS,
                             lambda m: weights.__setitem__((m.player, m.step), np.array(m.actor_weights)), topics.LOCKSTEP_QOS)
    state_pub = node.create_publisher(State, topics.STATE, topics.LOCKSTEP_QOS)
    bundle_pub = node.create_publisher(ActorWeightsBundle, topics.BUNDLE, topics.LOCKSTEP_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    params = yaml.safe_load(CONFIG.read_text())
    for i in (1, 2):
        params[f"/**/player_{i}"]["ros__parameters"]["learner"]["actor_initial"] = W_STAR[i - 1].tolist()
    config = tmp_path / "w_star.yaml"
    config.write_text(yaml.safe_dump(params))
    players = [NodeProcess.player(i, tmp_path, config=config) for i in (1, 2)]

    def until(condition, what):
        end = time.monotonic() + DEADLINE
        while not condition():
            for player in players:
                assert player.process.poll() is None, f"{player.name} exited while waiting for {what}:\n{player.output()}"
            assert time.monotonic() < end, f"timed out after {DEADLINE} s waiting for {what}"
            executor.spin_once(timeout_sec=0.1)

    try:
        until(lambda: (1, 0) in weights and (2, 0) in weights, "the players' initial actor weights")
        for k, x in enumerate(POINTS):
            actor = np.array([weights[(1, k)], weights[(2, k)]])
            if k == 0:
                np.testing.assert_array_equal(actor, W_STAR)
            state_pub.publish(State(step=k, time=k * 1e-3, x=x.tolist()))
            bundle_pub.publish(ActorWeightsBundle(step=k, num_players=2, basis_size=3, actor_weights=actor.ravel().tolist(),
                                                  source_steps=[k, k], present=[True, True]))
            until(lambda: all((i, k) in controls and (i, k + 1) in weights for i in (1, 2)), f"controls and weights of step {k}")
            expected = policies_by_hand(x, actor)
            got = np.array([controls[(1, k)], controls[(2, k)]]).ravel()
            np.testing.assert_allclose(got, expected, rtol=0, atol=ROUND_OFF * max(1.0, np.abs(expected).max()),
                                       err_msg=f"Control {k} at x = {x}")
            if k == 0:  # the exact Nash policies
                np.testing.assert_allclose(got, [-0.5 * (np.cos(2.0) + 2.0), -0.5 * (np.sin(4.0) + 2.0)], rtol=1e-15)
        assert len(controls) == 2 * len(POINTS)
    finally:
        codes = [player.stop() for player in players]
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_node()
    assert codes == [0, 0], [player.output() for player in players]
