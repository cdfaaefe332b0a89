"""A lockstep run computed in one process and published message for message as the graph does.

For tests and benchmarks of the recording tools without the node graph: the same core
agents (PlantAgent, PlayerAgent) and the same exchange per step k < num_steps:
State k + Bundle k -> Control k of every player, learning update -> ActorWeights k+1 and
LearningDiagnostics k+1; the plant applies the controls -> State k+1.
"""
from __future__ import annotations

import copy
import time
from typing import Iterator

import numpy as np

from ..core.runs.agents import PlantAgent, PlayerAgent
from ..graph.messages import fill_diagnostics
from ..graph.topics import ACTOR_WEIGHTS, BUNDLE, CLOCK, CONTROL, DIAGNOSTICS, GRAPH_TOPICS, STATE, STATUS


def _stamp(header, frame_id: str) -> None:
    ns = time.time_ns()
    header.stamp.sec, header.stamp.nanosec = ns // 10**9, ns % 10**9
    header.frame_id = frame_id


def lockstep_messages(config, num_steps: int | None = None) -> Iterator[tuple[str, object]]:
    """(topic, message) in publishing order for ``num_steps`` steps (default run.num_steps)."""
    from builtin_interfaces.msg import Time

    from nash_cl_msgs.msg import ActorWeights, ActorWeightsBundle, Control, GameStatus, LearningDiagnostics, State
    from rosgraph_msgs.msg import Clock

    steps = config.run.num_steps if num_steps is None else int(num_steps)
    game = config.game.build()
    name, h, N, p = config.game.name, config.run.time_step, game.num_players, game.basis_size
    players = [PlayerAgent(config, i, game) for i in range(N)]
    plant = PlantAgent(game, config.run.initial_state, h, config.run.measurement_noise, config.run.noise_seed)

    def status(k, state):
        msg = GameStatus(step=k, time=k * h, mode=config.run.mode, state=state, num_players=N)
        _stamp(msg.header, name)
        return msg

    def weights(i, k):
        msg = ActorWeights(player=i + 1, step=k, actor_weights=players[i].actor_weights.tolist())
        _stamp(msg.header, name)
        return msg

    def state(k):
        msg = State(step=k, time=k * h, x=plant.measured.tolist(), applied_controls=plant.applied.tolist())
        _stamp(msg.header, name)
        return msg

    yield STATUS, status(0, "running")
    for i in range(N):
        yield ACTOR_WEIGHTS, weights(i, 0)
    for k in range(steps):
        t = k * h
        yield CLOCK, Clock(clock=Time(sec=int(t), nanosec=int(round((t - int(t)) * 1e9))))
        yield STATE, state(k)
        bundle = np.array([pl.actor_weights for pl in players])
        msg = ActorWeightsBundle(step=k, num_players=N, basis_size=p, actor_weights=bundle.ravel().tolist(),
                                 source_steps=[k] * N, present=[True] * N)
        _stamp(msg.header, name)
        yield BUNDLE, msg
        x = plant.measured.copy()
        for pl in players:
            pl.observe(k, x, plant.applied, t)
        controls = [pl.control(x, t) for pl in players]
        for i, u in enumerate(controls):
            msg = Control(player=i + 1, step=k, u=np.asarray(u, float).tolist())
            _stamp(msg.header, name)
            yield CONTROL, msg
        for i, pl in enumerate(players):
            d = pl.update(x, bundle, h)
            yield ACTOR_WEIGHTS, weights(i, k + 1)
            msg = LearningDiagnostics(player=i + 1, step=k + 1)
            fill_diagnostics(msg, d)
            _stamp(msg.header, name)
            yield DIAGNOSTICS, msg
        plant.advance(controls)
    yield STATE, state(steps)
    yield STATUS, status(steps, "finished")


class SyntheticGraph:
    """Publishers for every graph topic on one rclpy node (in the caller's context).

    Publishing is not paced by round trips as in the graph, so every publisher keeps at least
    ``depth`` samples (the contract's /clock keeps 10) and a burst reaches a slower subscriber whole."""

    def __init__(self, node, depth: int = 1000):
        self.node = node
        self.publishers = {}
        for name, (msg_type, qos) in GRAPH_TOPICS.items():
            offered = copy.copy(qos)
            offered.depth = max(qos.depth, depth)
            self.publishers[name] = node.create_publisher(msg_type, name, offered)

    def wait_for_subscribers(self, count: int = 1, timeout: float = 60.0) -> None:
        """Until ``count`` subscriptions are matched on every topic (e.g. a recorder started)."""
        deadline = time.monotonic() + timeout
        while any(pub.get_subscription_count() < count for pub in self.publishers.values()):
            if time.monotonic() > deadline:
                missing = [n for n, pub in self.publishers.items() if pub.get_subscription_count() < count]
                raise TimeoutError(f"no subscriber matched on {', '.join(missing)} within {timeout} s")
            time.sleep(0.01)

    def publish(self, topic: str, msg) -> None:
        self.publishers[topic].publish(msg)

    def wait_for_acks(self, timeout: float = 60.0) -> bool:
        """Whether every reliable subscriber has acknowledged everything published."""
        from rclpy.duration import Duration

        return all(pub.wait_for_all_acked(Duration(seconds=timeout)) for pub in self.publishers.values())
