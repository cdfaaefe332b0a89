"""Learning at its own step over every sample (core.runs.samples, PlayerAgent.observe/learn):
a pass over buffered samples is the same Euler steps as one update after each, at any sample
period and learning rate; what it reports when it runs behind; run.sample_period."""
import functools

import numpy as np
import pytest

from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.core.runs.agents import PlantAgent, PlayerAgent
from nash_cl_ros.core.runs.samples import LAG_WARNING_S
from nash_cl_ros.core.runs.simulator import Simulator
from nash_cl_ros.core.runs.step_limit import check_graph_learning_step

from support.paths import TWO_PLAYER
from test_agents import _with_identifier


@functools.lru_cache(maxsize=None)
def _closed_loop():
    return Simulator(load_params_file(TWO_PLAYER, {"duration": 1.0, "record_every": 1})).run()


def _samples(config, count):
    """``count`` samples of the default game's closed loop (the plant's own Euler run)."""
    trajectory = _closed_loop()
    states = trajectory.state[:: max(1, 1000 // count)][:count]
    applied = trajectory.controls[:count]
    return states, applied


def _learning(agent):
    state = [agent.learning.critic, agent.learning.gamma, agent.learning.actor]
    return state + ([agent.identifier.theta] if agent.identifier is not None else [])


@pytest.mark.parametrize("sample_period", [0.001, 0.01])
@pytest.mark.parametrize("identified", [False, True], ids=["f known", "identifier"])
def test_a_pass_over_buffered_samples_is_the_updates_one_by_one(sample_period, identified, tmp_path):
    path = _with_identifier(TWO_PLAYER, tmp_path) if identified else TWO_PLAYER
    config = load_params_file(str(path), {"sample_period": sample_period, "duration": 1.0})
    S, h = config.run.substeps, config.run.time_step
    assert S == round(sample_period / h)
    states, applied = _samples(config, 40)
    bundle = np.array([[0.4, 0.1, 0.9], [0.2, 0.05, 0.45]])  # the others' weights, held over the pass
    batched, one_by_one = PlayerAgent(config, 0), PlayerAgent(config, 0)
    for k in range(len(states)):
        batched.observe(k, states[k], applied[k])
    learning_pass = batched.learn(bundle)
    for k in range(len(states)):
        one_by_one.observe(k, states[k], applied[k])  # the identifier's data of the period before
        law = None if one_by_one.identifier is None else one_by_one.identifier.step_law()
        for j in range(S):
            one_by_one.update(states[k], bundle, h, diagnostics=False, time=(k * S + j) * h)
        assert law is None or law[0] is one_by_one.identifier.step_law()[0]  # update advanced theta_hat with it
    assert (learning_pass.samples, learning_pass.substeps) == (len(states), len(states) * S)
    assert batched.step == len(states)
    for a, b in zip(_learning(batched), _learning(one_by_one)):
        assert np.array_equal(a, b)
    assert not np.array_equal(batched.learning.critic, PlayerAgent(config, 0).learning.critic)  # it did learn


def test_a_pass_every_sample_is_update_bit_for_bit():
    """Lockstep: observe then learn after each sample is the update of step k exactly (the graph's
    lockstep player, simulate and robot.mujoco_game rely on it)."""
    config = load_params_file(TWO_PLAYER, {"duration": 1.0})
    states, applied = _samples(config, 30)
    bundle = np.array([[0.5, 0.0, 1.0], [0.25, 0.0, 0.5]])
    learned, updated = PlayerAgent(config, 1), PlayerAgent(config, 1)
    for k in range(len(states)):
        learned.observe(k, states[k], applied[k])
        diag = learned.learn(bundle).diagnostics
        reference = updated.update(states[k], bundle, config.run.time_step)
        assert np.array_equal(diag.critic_weights, reference.critic_weights)
        assert diag.bellman_error == reference.bellman_error and diag.learning_lag == 0.0
        assert (diag.cx, diag.rank, diag.bellman_error_extrapolation_rms) == \
            (reference.cx, reference.rank, reference.bellman_error_extrapolation_rms)
    assert learned.step == updated.step == len(states)


def test_a_late_pass_catches_up_and_says_how_far_behind_it_was():
    config = load_params_file(TWO_PLAYER, {"duration": 1.0})
    states, applied = _samples(config, 300)
    agent = PlayerAgent(config, 0)
    bundle = np.array([agent.actor_weights, agent.actor_weights])
    for k in range(10):
        agent.observe(k, states[k], applied[k])
    first = agent.learn(bundle)
    assert (first.samples, first.lag_samples) == (10, 9) and first.lag_s == pytest.approx(0.009)
    assert first.warning is None and first.diagnostics.learning_lag == pytest.approx(0.009)
    for k in range(10, 300):  # 290 ms of samples behind: more than the bound
        agent.observe(k, states[k], applied[k])
    late = agent.learn(bundle)
    assert late.lag_s > LAG_WARNING_S and "0.289 s (289 samples) behind" in late.warning
    assert late.samples == 290 and agent.step == 300  # every sample learned over, none dropped
    assert agent.learn(bundle).samples == 0  # nothing pending


def test_a_lost_sample_is_learned_over_by_the_next_and_an_old_one_adds_nothing():
    config = load_params_file(TWO_PLAYER, {"duration": 1.0, "sample_period": 0.005})
    x = np.array([0.3, -0.1])
    agent = PlayerAgent(config, 0)
    bundle = np.array([agent.actor_weights, agent.actor_weights])
    for k in (0, 1, 4):  # samples 2 and 3 lost
        agent.observe(k, x, np.zeros(2))
    learning_pass = agent.learn(bundle)
    assert (learning_pass.samples, learning_pass.substeps, agent.step) == (3, 5 * 5, 5)
    agent.observe(3, x, np.zeros(2))  # a straggler from before the learning's clock
    assert agent.learn(bundle).substeps == 0 and agent.step == 5


def test_update_takes_the_pending_samples_as_learned():
    config = load_params_file(TWO_PLAYER, {"duration": 1.0})
    agent = PlayerAgent(config, 0)
    for k in range(3):
        agent.observe(k, [0.1, 0.2], np.zeros(2))
    agent.update([0.1, 0.2], np.zeros((2, 3)), config.run.time_step)
    assert agent.learn(np.zeros((2, 3))).samples == 0


def test_the_plant_holds_the_controls_over_its_sample_period():
    config = load_params_file(TWO_PLAYER, {"duration": 1.0})
    game = config.game.build()
    sampled = PlantAgent(game, [1.0, -0.5], 0.001, substeps=7)
    stepped = PlantAgent(game, [1.0, -0.5], 0.001)
    u = [np.array([0.3]), np.array([-0.2])]
    sampled.advance(u)
    for _ in range(7):
        stepped.advance(u)
    assert np.array_equal(sampled.state, stepped.state)
    assert sampled.step == 1 and sampled.time == pytest.approx(0.007)


def test_sample_period_must_be_a_whole_multiple_of_the_time_step():
    with pytest.raises(ConfigError, match=r"run\.sample_period: must be a whole multiple of run\.time_step"):
        load_params_file(TWO_PLAYER, {"sample_period": 0.0015})
    with pytest.raises(ConfigError, match=r"run\.sample_period"):
        load_params_file(TWO_PLAYER, {"sample_period": 0.0005})
    run = load_params_file(TWO_PLAYER, {"sample_period": 0.02}).run
    assert (run.substeps, run.num_samples, run.period) == (20, 500, 0.02)
    default = load_params_file(TWO_PLAYER).run
    assert (default.substeps, default.num_samples, default.period) == (1, default.num_steps, default.time_step)


def test_the_step_check_is_on_the_time_step_not_the_sample_period():
    """20 ms samples with a 1 ms learning step are accepted; a 20 ms learning step is refused."""
    assert Simulator(load_params_file(TWO_PLAYER, {"sample_period": 0.02})).warnings == []
    with pytest.raises(ConfigError, match=r"run\.time_step: the learning laws' Euler step 20 ms"):
        Simulator(load_params_file(TWO_PLAYER, {"time_step": 0.02}))
    # the graph's nodes sub-step too: checked at run.time_step, in lockstep and in realtime
    assert check_graph_learning_step(load_params_file(TWO_PLAYER, {"sample_period": 0.02})) is None
    assert check_graph_learning_step(load_params_file(TWO_PLAYER, {"sample_period": 0.02, "mode": "realtime"}),
                                     buffered=True) is None
    with pytest.raises(ConfigError, match=r"run\.time_step: the learning laws' Euler step 20 ms"):
        check_graph_learning_step(load_params_file(TWO_PLAYER, {"time_step": 0.02, "sample_period": 0.02}))


def test_the_control_rate_is_a_sample_per_tick():
    """Realtime: the plant's timer takes a sample a tick, so run.control_rate is 1 / run.sample_period
    by default, and another rate beside a sample period is a contradiction, refused in one line."""
    run = load_params_file(TWO_PLAYER, {"sample_period": 0.005, "mode": "realtime"}).run
    assert run.rate == pytest.approx(200.0) and run.substeps == 5
    assert load_params_file(TWO_PLAYER, {"sample_period": 0.005, "control_rate": 200.0}).run.rate == 200.0
    assert load_params_file(TWO_PLAYER, {"sample_period": 0.005, "learning_rate": 50.0}).run.learning_every == 4
    assert load_params_file(TWO_PLAYER).run.rate == 1000.0  # no sample period: 1 / run.time_step, as before
    with pytest.raises(ConfigError, match=r"^run\.control_rate: 1000 Hz contradicts run\.sample_period 0\.005 s .*set 200\)$"):
        load_params_file(TWO_PLAYER, {"sample_period": 0.005, "control_rate": 1000.0})


def test_a_sweep_simulates_a_longer_sample_period_on_its_own():
    from nash_cl_ros.core.runs.batched import batch_key

    assert batch_key(load_params_file(TWO_PLAYER)) is not None
    assert batch_key(load_params_file(TWO_PLAYER, {"sample_period": 0.01})) is None  # the serial simulator samples


def test_derivative_pairs_need_a_sample_every_time_step(tmp_path):
    import yaml

    path = _with_identifier(TWO_PLAYER, tmp_path)
    document = yaml.safe_load(path.read_text())
    document["/**/player_2"]["ros__parameters"]["learner"]["identifier"]["pair_form"] = "derivative"
    path.write_text(yaml.safe_dump(document))
    config = load_params_file(str(path), {"sample_period": 0.01})
    with pytest.raises(ConfigError, match=r"player_2\.learner\.identifier\.pair_form: derivative needs a sample"):
        PlayerAgent(config, 1)
    with pytest.raises(ConfigError, match="pair_form"):
        Simulator(config)


def _critic_error(config, critic):
    ideal = np.array(config.game.ideal_weights, dtype=float)
    return np.abs(np.asarray(critic) - ideal).max(axis=1)


def _agents_run(config, learn_every=1):
    """What a player graph computes in process: a sample every run.sample_period, each player's
    control from its latest actor weights, a learning pass and the exchange of the weights every
    ``learn_every`` samples (the others' weights held in between)."""
    game = config.game.build()
    run = config.run
    players = [PlayerAgent(config, i, game) for i in range(game.num_players)]
    plant = PlantAgent(game, run.initial_state, run.time_step, substeps=run.substeps)
    bundle = np.array([p.actor_weights for p in players])
    lags = []
    for k in range(run.num_samples):
        x, t = plant.measured.copy(), plant.time
        for p in players:
            p.observe(k, x, plant.applied, t)
        controls = [p.control(x, t) for p in players]
        if (k + 1) % learn_every == 0:
            lags += [p.learn(bundle, diagnostics=False).lag_samples for p in players]
            bundle = np.array([p.actor_weights for p in players])
        plant.advance(controls)
    return np.array([p.learning.critic[0] for p in players]), lags


DURATION = 3.0  # s: the default game's critic has settled by 2.5 s (its error at 3 s is the 10 s one to 4 digits)


@pytest.fixture(scope="module")
def one_ms_samples():
    config = load_params_file(TWO_PLAYER, {"duration": DURATION})
    return config, Simulator(config).run().final_learner.critic


def test_samples_every_10ms_learn_what_samples_every_1ms_learn(one_ms_samples):
    """The default game sampled every 10 ms (controls held, the laws' ten 1 ms steps at the
    sample): the critic's error against W* within 20 % of the 1 kHz run's (measured +9 %,
    1.419e-4 against 1.306e-4 for player 1, over 10 s the same). Only the trajectory's slot of
    the Bellman error sees the coarser samples; the extrapolation points, which carry most of
    the learning, do not. A graph holds the others' weights over each 10 ms sample, and so does
    simulate: the players' run in process is simulate's to the last bit or two."""
    config, critic_1ms = one_ms_samples
    config_10ms = load_params_file(TWO_PLAYER, {"duration": DURATION, "sample_period": 0.01})
    trajectory = Simulator(config_10ms).run()
    error_1ms, error_10ms = _critic_error(config, critic_1ms), _critic_error(config, trajectory.final_learner.critic)
    assert np.all(error_1ms < 2e-4)
    assert np.all(np.abs(error_10ms - error_1ms) <= 0.2 * error_1ms), (error_1ms, error_10ms)
    assert trajectory.time[1] == pytest.approx(config_10ms.run.record_every * 0.01)  # record_every counts samples
    critic_graph, _ = _agents_run(config_10ms)
    assert np.abs(critic_graph - trajectory.final_learner.critic).max() <= 2e-6
    assert np.abs(critic_graph - trajectory.final_learner.critic).max() <= 1e-14  # measured 2.2e-16


def test_learning_at_100hz_over_1khz_samples_learns_what_every_sample_learns(one_ms_samples):
    """run.learning_rate 100 Hz with 1 kHz samples: each pass takes the ten buffered samples at
    the 1 ms step, so the learning is that of every sample but for the weights exchanged (and the
    controls' actor weights renewed) every 10 ms: critic within 1e-3 of W* (measured 1.36e-4,
    6.8e-5 after 3 s and after 10 s, against 1.31e-4, 6.5e-5 learning every sample)."""
    config, critic_every_sample = one_ms_samples
    critic, lags = _agents_run(config, learn_every=10)
    error = _critic_error(config, critic)
    assert np.all(error <= 1e-3)
    assert np.all(error <= 1.1 * _critic_error(config, critic_every_sample)), error
    assert set(lags) == {9}  # each pass started nine samples behind the newest


def test_passes_of_a_few_samples_learn_exactly_what_one_pass_over_all_learns():
    """A realtime player learns each sample right after answering it, at most two a pass (the new
    one and one of a backlog): passes of a few samples, the bundle held, are the one pass over all
    of them step for step, and each reports its lag from the newest sample pending."""
    config = load_params_file(TWO_PLAYER, {"duration": 0.05, "mode": "realtime"})
    game = config.game.build()
    bundle = np.array([PlayerAgent(config, i, game).actor_weights for i in range(game.num_players)])
    whole, parts = PlayerAgent(config, 0, game), PlayerAgent(config, 0, game)
    x = np.array(config.run.initial_state, dtype=float)
    for k in range(7):
        for agent in (whole, parts):
            agent.observe(k, x * np.cos(0.1 * k), np.zeros(2), k * config.run.time_step)
    one_pass = whole.learn(bundle, diagnostics=False)
    assert (one_pass.samples, one_pass.lag_samples) == (7, 6)
    passes = [parts.learn(bundle, diagnostics=False, limit=2) for _ in range(4)]
    assert [(p.samples, p.lag_samples) for p in passes] == [(2, 6), (2, 4), (2, 2), (1, 0)]
    assert parts.step == whole.step == 7 and not len(parts.samples)
    np.testing.assert_array_equal(parts.learning.flat, whole.learning.flat)


def test_states_further_apart_than_the_sample_period_are_said_with_the_setting():
    from nash_cl_ros.core.runs.samples import spacing_warning

    robot = 0.005 * np.arange(20) + np.random.default_rng(0).uniform(-5e-4, 5e-4, 20)  # 200 Hz, jittered
    line = spacing_warning(robot, 0.001)
    assert line is not None and "run.sample_period: 0.005" in line and "run.sample_period is 1 ms" in line
    assert spacing_warning(robot, 0.005) is None  # the period set to the robot's
    assert spacing_warning(0.001 * np.arange(20), 0.001) is None  # a plant's sample a step
