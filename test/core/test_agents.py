"""A player node's and the plant node's computations, in lockstep, equal the monolithic simulator."""
import numpy as np
import pytest

from nash_cl_ros.core.runs.agents import PlantAgent, PlayerAgent
from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.core.runs.simulator import Simulator

from support.paths import THREE_PLAYER_LQ, TWO_PLAYER


def _lockstep(config, steps):
    """What the nodes do, step for step: State k (measured x, inputs applied over step k - 1)
    -> every player observes it and sends Control k -> updates -> the plant advances."""
    game = config.game.build()
    players = [PlayerAgent(config, i, game) for i in range(game.num_players)]
    run = config.run
    plant = PlantAgent(game, run.initial_state, run.time_step, run.measurement_noise, run.noise_seed)
    bundle = np.array([p.actor_weights for p in players])
    for k in range(steps):
        x, t = plant.measured.copy(), plant.time
        for p in players:
            p.observe(k, x, plant.applied)
        controls = [p.control(x, t) for p in players]
        for p in players:
            p.update(x, bundle, config.run.time_step)
        plant.advance(controls)
        bundle = np.array([p.actor_weights for p in players])
    for p in players:  # the last State: its data, as the simulator's last sample has them
        p.observe(steps, plant.measured, plant.applied)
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


def _with_identifier(path, tmp_path, **run):
    """A copy of a shipped params file with every player's identifier enabled."""
    import yaml

    document = yaml.safe_load(path.read_text())
    for key, section in document.items():
        if key.startswith("/**/player_"):
            section["ros__parameters"]["learner"]["identifier"] = {"enabled": True}
    document["/**"]["ros__parameters"]["run"].update(run)
    out = tmp_path / path.name
    out.write_text(yaml.safe_dump(document, sort_keys=False))
    return out


@pytest.mark.parametrize("path, noise", [(TWO_PLAYER, 0.0), (TWO_PLAYER, 1e-3), (THREE_PLAYER_LQ, 0.0)])
def test_lockstep_agents_with_identifiers_reproduce_the_simulator(path, noise, tmp_path):
    """Each player's own identifier (fed by State's applied_controls) and the plant's measurement
    noise give, step for step, what the simulator computes; theta_hat included."""
    config = load_params_file(_with_identifier(path, tmp_path, measurement_noise=noise), {"duration": 0.6})
    trajectory = Simulator(config).run()
    plant, players = _lockstep(config, trajectory.steps)
    # One learner per player against one for all differs in the last bit; while the stack is
    # still rank-deficient (the LQ game's first 0.45 s) its least-squares gain amplifies that by
    # up to 1 / AUTO_REGULARISATION = 1e6 in the weak directions: 1e-9 to 1e-8 relative measured.
    np.testing.assert_allclose(plant.state, trajectory.final_state, rtol=1e-7, atol=1e-13)
    np.testing.assert_allclose(np.array([p.learning.critic[0] for p in players]), trajectory.final_learner.critic, rtol=1e-7, atol=1e-13)
    np.testing.assert_allclose(np.array([p.actor_weights for p in players]), trajectory.final_learner.actor, rtol=1e-7, atol=1e-13)
    np.testing.assert_allclose(np.array([p.identifier.theta for p in players]),
                               [s.theta for s in trajectory.final_identifiers], rtol=1e-7, atol=1e-9)
    assert [p.identifier.status().stack_count for p in players] == [s.stack_count for s in trajectory.final_identifiers]


def test_the_excitation_lasts_its_duration_from_the_players_first_sample():
    """A robot runs before the players join: the identifier's excitation (the robot example's
    1 s of sinusoids) and the probing count from the player's first sample, so a player whose
    first sample is at t = 2.5 s probes until 3.5 s with the signal a player starting at 0
    sends over its first second; a player resumed from a checkpoint keeps the run's clock."""
    from support.paths import ROOT

    config = load_params_file(ROOT / "config" / "robot_two_link_arm.yaml", {"mode": "realtime"})
    x, applied = np.asarray(config.run.initial_state, dtype=float), np.zeros(2)
    from_zero, joined_late = PlayerAgent(config, 0), PlayerAgent(config, 0)
    from_zero.observe(0, x, applied, 0.0)
    joined_late.observe(2500, x, applied, 2.5)
    for t in (0.0, 0.3, 0.999):
        np.testing.assert_array_equal(joined_late.control(x, 2.5 + t), from_zero.control(x, t))
    assert np.any(joined_late.control(x, 2.7) != joined_late.control(x, 2.7 + 1.0))  # probing at 2.7 s, not at 3.7 s
    plain = PlayerAgent(config, 0)
    plain.identifier.probing(1.0)  # its excitation is over
    np.testing.assert_array_equal(joined_late.control(x, 3.7), plain.control(x, 3.7))
    resumed = PlayerAgent(config, 0)
    resumed.restore(2500, from_zero.learning.critic[0], from_zero.learning.gamma[0], from_zero.actor_weights)
    resumed.observe(2500, x, applied, 2.5)
    np.testing.assert_array_equal(resumed.control(x, 2.7), plain.control(x, 2.7))  # no second second of probing


def test_a_compiled_learning_pass_is_the_step_by_step_euler_steps_bit_for_bit():
    """learn() over buffered samples (one compiled pass a sample) against update() (one Euler
    step at a time in Python) on the arm, f identified: the weights, the identifier's estimate
    and the settling meter's rates the same bits, across a lost sample (two steps at one state)
    and into the settling window."""
    from support.paths import ARM

    config = load_params_file(ARM, {"duration": 0.06})
    compiled, stepped = PlayerAgent(config, 0), PlayerAgent(config, 0)
    rng = np.random.default_rng(4)
    bundle = np.array([compiled.actor_weights, rng.normal(size=compiled.game.basis_size) * 0.1])
    x, h = np.array(config.run.initial_state, dtype=float), config.run.time_step
    for k in range(60):
        x = x + h * rng.normal(size=4)
        applied = rng.normal(size=2) * 0.1
        if k == 30:
            continue  # a lost sample: the next one is learned over two periods
        for agent in (compiled, stepped):
            agent.observe(k, x, applied)
        compiled.learn(bundle, diagnostics=False)
        for _ in range(2 if k == 31 else 1):
            stepped.update(x, bundle, h, diagnostics=False)
        assert compiled.step == stepped.step
        assert compiled.learning.flat.tobytes() == stepped.learning.flat.tobytes(), k
        assert compiled.identifier.estimate.tobytes() == stepped.identifier.estimate.tobytes(), k
    assert compiled.settle.seen and compiled.settle.max_rate.tobytes() == stepped.settle.max_rate.tobytes()
    assert compiled.settle.max_rate[0] > 0
