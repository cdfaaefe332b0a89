"""A player node's and the plant node's computations, in lockstep, equal the monolithic simulator."""
import numpy as np
import pytest

from nash_cl_ros.core.agents import PlantAgent, PlayerAgent
from nash_cl_ros.core.config import load_params_file
from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.core.simulator import Simulator

from helpers import THREE_PLAYER_LQ, TWO_PLAYER


def _lockstep(config, steps):
    game = config.game.build()
    players = [PlayerAgent(config, i, game) for i in range(game.num_players)]
    plant = PlantAgent(game, config.run.initial_state, config.run.time_step)
    bundle = np.array([p.actor_weights for p in players])
    for _ in range(steps):
        x, t = plant.state.copy(), plant.time
        controls = [p.control(x, t) for p in players]
        for p in players:
            p.update(x, bundle, config.run.time_step)
        plant.advance(controls)
        bundle = np.array([p.actor_weights for p in players])
    return plant, players


@pytest.mark.parametrize("path", [TWO_PLAYER, THREE_PLAYER_LQ])
def test_lockstep_agents_reproduce_the_euler_simulator(path):
    config = load_params_file(path, {"duration": 0.5})
    trajectory = Simulator(config).run()
    plant, players = _lockstep(config, trajectory.steps)
    np.testing.assert_allclose(plant.state, trajectory.final_state, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.array([p.learning.critic[0] for p in players]), trajectory.final_learner.critic, rtol=1e-12)
    np.testing.assert_allclose(np.array([p.actor_weights for p in players]), trajectory.final_learner.actor, rtol=1e-12)


def test_restore_continues_where_the_published_state_left_off():
    config = load_params_file(TWO_PLAYER, {"duration": 0.2})
    game = config.game.build()
    original = PlayerAgent(config, 0, game)
    bundle = np.array([[1.0, 0.0, 1.0], [0.5, 0.0, 0.5]])
    x = np.array([0.5, -0.2])
    for _ in range(5):
        diag = original.update(x, bundle, 0.001)
    resumed = PlayerAgent(config, 0, game)
    resumed.restore(original.step, diag.critic_weights, diag.gamma, diag.actor_weights)
    a, b = original.update(x, bundle, 0.001), resumed.update(x, bundle, 0.001)
    np.testing.assert_array_equal(a.critic_weights, b.critic_weights)
    assert resumed.step == 6


def test_bad_player_index_and_control_length():
    config = load_params_file(TWO_PLAYER)
    with pytest.raises(ConfigError, match="player_index"):
        PlayerAgent(config, 2)
    plant = PlantAgent(config.game.build(), [1.0, 1.0], 0.001)
    with pytest.raises(ConfigError, match="player 2 must send 1"):
        plant.advance([np.zeros(1), np.zeros(2)])
