"""The drift identifier (core/learning/identifier.py): exact integral pairs, the history stack, the gain's
stability bound, finite excitation, and the learning runs of issue "Unknown drift"."""
import numpy as np
import pytest
import yaml

from nash_cl_ros.core.learning import naive
from nash_cl_ros.core.runs.agents import PlantAgent, PlayerAgent
from nash_cl_ros.core.config.sections import IdentifierSettings, load_params_file
from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.core.learning.identifier import Identifier, identifier_warnings
from nash_cl_ros.core.learning.learner import LearnerState, drift_regressor_at
from nash_cl_ros.core.analysis.references import ideal_weights
from nash_cl_ros.core.runs.simulator import Simulator, build_learner

from support.paths import ROOT, THREE_PLAYER_LQ, TWO_PLAYER

UNKNOWN_DRIFT = ROOT / "config" / "two_player_unknown_drift.yaml"
VL_THETA = np.array([1.0, -2.0, -0.5, -1.0, 0.25, 0.25])


def _params(path, tmp_path, identifier=None, run=None):
    """A copy of a params file with every player's identifier settings replaced."""
    document = yaml.safe_load(path.read_text())
    for key, section in document.items():
        if key.startswith("/**/player_") and identifier is not None:
            section["ros__parameters"]["learner"]["identifier"] = identifier
    document["/**"]["ros__parameters"]["run"].update(run or {})
    out = tmp_path / f"params_{len(list(tmp_path.iterdir()))}.yaml"
    out.write_text(yaml.safe_dump(document, sort_keys=False))
    return out


def _at(trajectory, t):
    return int(np.argmin(np.abs(trajectory.time - t)))


@pytest.fixture(scope="module")
def unknown_drift_run():
    config = load_params_file(UNKNOWN_DRIFT)
    simulator = Simulator(config)
    return config, simulator.game, simulator.run()


def test_the_regressor_reproduces_the_drift():
    """Y(x) theta = f(x) for the V&L example and a linear model (theta = vec A), independent of
    the learner: the models' f against their regressors at random points."""
    rng = np.random.default_rng(0)
    for path in (TWO_PLAYER, THREE_PLAYER_LQ):
        model = load_params_file(path).game.build().model
        points = rng.uniform(-2, 2, (40, model.state_dim))
        rebuilt = np.einsum("mnq,q->mn", model.drift_regressor(points), model.drift_parameters)
        np.testing.assert_allclose(rebuilt, model.drift(points), rtol=1e-13, atol=1e-13)
        for x in points[:5]:
            np.testing.assert_allclose(drift_regressor_at(model, x), model.drift_regressor(x[None])[0], rtol=1e-15)
    np.testing.assert_array_equal(load_params_file(TWO_PLAYER).game.build().model.drift_parameters, VL_THETA)


def test_integral_pairs_are_exact_for_the_euler_step():
    """x_{k+W} - x_k - h sum g u = (h sum Y) theta holds to round-off for every stored pair,
    under inputs that change every step (the graph's Euler plant generates the data)."""
    config = load_params_file(TWO_PLAYER)
    game = config.game.build()
    h = config.run.time_step
    plant = PlantAgent(game, [1.0, 1.0], h)
    identifier = Identifier(IdentifierSettings(enabled=True, window=20, stack_size=200), 6, h, 0)
    rng = np.random.default_rng(1)
    for _ in range(2000):
        x = plant.state.copy()
        controls = [rng.normal(size=1), rng.normal(size=1)]
        terms = game.point_terms(x[None])
        effect = game.input_effect(terms, game.pad_controls(controls))
        plant.advance(controls)
        identifier.observe(x, drift_regressor_at(game.model, x), effect, plant.state)
    count = identifier.status().stack_count
    assert count == 100  # one pair per 20-step window
    regressors, targets = identifier._stack_regressors[:count], identifier._stack_targets[:count]
    residual = targets - regressors @ VL_THETA
    assert np.abs(residual).max() <= 1e-13 * np.abs(targets).max()


def test_a_full_stack_only_takes_pairs_that_raise_lambda_min():
    config = load_params_file(TWO_PLAYER)
    game = config.game.build()
    identifier = Identifier(IdentifierSettings(enabled=True, window=1, stack_size=8), 6, 1e-3, 0)
    rng = np.random.default_rng(2)
    history = []
    for _ in range(300):
        x = rng.uniform(-1, 1, 2)
        identifier.observe(x, drift_regressor_at(game.model, x) * 1e-3, np.zeros(2), x + rng.normal(size=2) * 1e-3)
        status = identifier.status()
        if status.stack_count == 8:
            history.append(status.lambda_min)
    assert len(history) > 200 and np.all(np.diff(history) >= 0) and history[-1] > history[0]


def test_a_stack_of_one_pair_is_reported_rank_deficient(tmp_path):
    config = load_params_file(_params(TWO_PLAYER, tmp_path, {"enabled": True, "stack_size": 1}), {"duration": 1.0})
    trajectory = Simulator(config).run()
    status = trajectory.final_identifiers[0]
    # One pair holds n = 2 equations for q = 6 parameters.
    assert status.stack_count == 1 and status.rank == 2 and not status.identified
    warnings = identifier_warnings(trajectory.final_identifiers)
    assert len(warnings) == 2 and "rank-deficient (rank 2 of 6" in warnings[0]


def test_an_explicit_gain_beyond_the_euler_bound_is_refused_at_start(tmp_path):
    path = _params(TWO_PLAYER, tmp_path, {"enabled": True, "gain": 1e6})
    with pytest.raises(ConfigError, match=r"player_1\.learner\.identifier\.gain: 1e\+06 can make the identifier's Euler step unstable.*use a gain below"):
        Simulator(load_params_file(path))
    # A gain below the bound it names runs, and stays finite.
    message = ""
    try:
        Simulator(load_params_file(path))
    except ConfigError as exc:
        message = str(exc)
    limit = float(message.split("use a gain below ")[1].split(",")[0])
    stable = load_params_file(_params(TWO_PLAYER, tmp_path, {"enabled": True, "gain": 0.9 * limit}), {"duration": 1.0})
    trajectory = Simulator(stable).run()
    assert np.all(np.isfinite(trajectory.theta))


@pytest.mark.parametrize("settings, parameter", [
    ({"enabled": "yes"}, "identifier.enabled: must be true or false"),
    ({"enabled": True, "theta_initial": [0.0, 1.0]}, "identifier.theta_initial: must have 6 values"),
    ({"enabled": True, "step_fraction": 2.5}, "identifier.step_fraction: must be below 2"),
    ({"enabled": True, "pair_form": "magic"}, "identifier.pair_form: must be one of integral, derivative"),
    ({"enabled": True, "window": 0}, "identifier.window: must be a positive integer"),
    ({"enabled": True, "gamma": [1.0, 2.0]}, "identifier.gamma: must have 6 values"),
    ({"enabled": True, "excitation": {"mode": "sometimes"}}, "identifier.excitation.mode: must be one of auto, on, off"),
    ({"enabled": True, "excitation": {"threshold": 1.5}}, "identifier.excitation.threshold: must be below 1"),
])
def test_bad_identifier_settings_name_the_parameter(tmp_path, settings, parameter):
    with pytest.raises(ConfigError, match=parameter.replace(".", r"\.")):
        Simulator(load_params_file(_params(TWO_PLAYER, tmp_path, settings)))


def test_rk4_with_the_identifier_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="run.integrator"):
        Simulator(load_params_file(_params(TWO_PLAYER, tmp_path, {"enabled": True}, {"integrator": "rk4"})))


def test_vectorised_rates_with_theta_hat_equal_the_per_point_loop():
    """omega with f_hat = Y(x) theta_hat at the trajectory and every point, against the loop."""
    config = load_params_file(UNKNOWN_DRIFT)
    game = config.game.build()
    learner = build_learner(config, game)
    points = [s.extrapolation.build(game.state_dim) for s in config.players]
    gains = [s.gains for s in config.players]
    rng = np.random.default_rng(4)
    for _ in range(3):
        p = game.basis_size
        root = rng.normal(size=(2, p, p))
        state = LearnerState(rng.normal(size=(2, p)), root @ np.swapaxes(root, 1, 2) + 5 * np.eye(p), rng.normal(size=(2, p)))
        theta = rng.normal(size=(2, 6))
        x = rng.uniform(-1.5, 1.5, 2)
        rate = learner.evaluate(x, state, state.actor, theta=theta).rate
        expected = naive.rates(game, gains, points, x, state.critic, state.gamma, state.actor, theta=theta)
        for got, want in zip((rate.critic, rate.gamma, rate.actor), expected):
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * np.abs(want).max())


def test_a_player_that_identifies_never_evaluates_the_true_drift():
    """Poison f in the player's model: its controls and updates are unchanged."""
    config = load_params_file(UNKNOWN_DRIFT)
    honest = PlayerAgent(config, 0, config.game.build())
    blind_game = config.game.build()
    poisoned = PlayerAgent(config, 0, blind_game)
    blind_game.model.drift = lambda points: np.full(points.shape, np.nan)
    blind_game.model.at_point = lambda x, at_point=blind_game.model.at_point: (np.full(2, np.nan), at_point(x)[1])
    bundle = np.array([[3.0, 3.0, 3.0], [3.0, 3.0, 3.0]])
    rng = np.random.default_rng(5)
    applied = np.zeros(0)
    for k in range(200):
        x = rng.uniform(-1, 1, 2)
        for agent in (honest, poisoned):
            agent.observe(k, x, applied)
        controls = [honest.control(x, k * 1e-3), poisoned.control(x, k * 1e-3)]
        np.testing.assert_array_equal(controls[0], controls[1])
        a, b = honest.update(x, bundle, 1e-3), poisoned.update(x, bundle, 1e-3)
        np.testing.assert_array_equal(a.critic_weights, b.critic_weights)
        applied = np.array([controls[0][0], 0.1])
    assert np.all(np.isfinite(poisoned.identifier.theta)) and poisoned.identifier.status().stack_count > 0


def test_default_game_with_unknown_drift_learns_theta_and_the_nash_weights(unknown_drift_run):
    """theta_hat(0) = 0, no noise, the authors' gains: |theta_hat - theta| <= 1e-6, critic within
    1e-3 and actor within 3e-2 of W* at 10 s, critic within 2e-2 by 1.5 s; auto excitation never
    probes (the nonlinearity excites the stack enough)."""
    config, game, trajectory = unknown_drift_run
    ideal = np.array(ideal_weights(config.game, game))
    assert np.abs(trajectory.theta[-1] - VL_THETA).max() <= 1e-6
    assert np.abs(trajectory.critic[-1] - ideal).max() <= 1e-3
    assert np.abs(trajectory.actor[-1] - ideal).max() <= 3e-2
    assert np.abs(trajectory.critic[_at(trajectory, 1.5)] - ideal).max() <= 2e-2
    assert not trajectory.excitation_active.any()
    assert all(status.identified for status in trajectory.final_identifiers)
    assert identifier_warnings(trajectory.final_identifiers) == []


@pytest.mark.slow
def test_measurement_noise_keeps_the_critic_close(tmp_path):
    config = load_params_file(UNKNOWN_DRIFT, {"measurement_noise": 1e-3})
    simulator = Simulator(config)
    trajectory = simulator.run()
    ideal = np.array(ideal_weights(config.game, simulator.game))
    assert np.abs(trajectory.critic[-1] - ideal).max() <= 1e-2
    assert np.abs(trajectory.theta[-1] - VL_THETA).max() <= 5e-2
    # The noise is really there: the same run without it identifies theta to round-off.
    assert np.abs(trajectory.theta[-1] - VL_THETA).max() > 1e-4


def test_derivative_pairs_identify_less_accurately_than_integral_ones(tmp_path):
    """The Savitzky-Golay x' form is offered, and is biased where the integral form is exact."""
    config = load_params_file(_params(TWO_PLAYER, tmp_path, {"enabled": True, "pair_form": "derivative"}), {"duration": 3.0})
    trajectory = Simulator(config).run()
    error = np.abs(trajectory.theta[-1] - VL_THETA).max()
    assert 1e-8 < error < 0.2


@pytest.fixture(scope="module")
def lq_identified(tmp_path_factory):
    path = _params(THREE_PLAYER_LQ, tmp_path_factory.mktemp("lq"), {"enabled": True})
    config = load_params_file(path)
    simulator = Simulator(config)
    return config, simulator.game, simulator.run()


def test_lq_game_with_unknown_a_is_identified_with_a_short_auto_excitation(lq_identified):
    """enabled: true alone (auto excitation): A to 1e-3 relative, probing over within 3 s, every
    critic within 1e-2 relative of the coupled-Riccati solution at the end."""
    config, game, trajectory = lq_identified
    A = game.model.A.ravel()
    assert np.linalg.norm(trajectory.theta[-1] - A, axis=1).max() <= 1e-3 * np.linalg.norm(A)
    probing = trajectory.excitation_active.any(axis=1)
    assert probing.any(), "the closed loop alone is ill-conditioned: auto must probe"
    assert not probing[trajectory.time >= 3.0].any()
    ideal = np.array(ideal_weights(config.game, game))
    relative = np.linalg.norm(trajectory.critic[-1] - ideal, axis=1) / np.linalg.norm(ideal, axis=1)
    assert relative.max() <= 1e-2


def test_lq_game_without_excitation_reports_the_ill_conditioned_stack(tmp_path):
    path = _params(THREE_PLAYER_LQ, tmp_path, {"enabled": True, "excitation": {"mode": "off"}})
    trajectory = Simulator(load_params_file(path, {"duration": 5.0})).run()
    assert not trajectory.excitation_active.any()
    statuses = trajectory.final_identifiers
    assert all(not s.identified and s.condition_ratio < 1e-4 for s in statuses)
    warnings = identifier_warnings(statuses)
    assert len(warnings) == 3 and all("ill-conditioned" in line for line in warnings)


@pytest.mark.parametrize("num_players, state_dim, seed", [(2, 2, 3), (4, 3, 5)])
def test_enabled_alone_identifies_generated_lq_games(num_players, state_dim, seed):
    """`enabled: true` and nothing else, on LQ games of the shipped games' scale it was not tuned on."""
    from nash_cl_ros.core.config.sections import GameConfig
    from nash_cl_ros.core.config.generated import lq_game_sections

    shared, nodes = lq_game_sections(num_players, state_dim, num_points=25, duration=4.0, seed=seed)
    for tree in nodes.values():
        tree["learner"]["identifier"] = {"enabled": True}
    config = GameConfig.from_sections(shared, nodes)
    simulator = Simulator(config)
    trajectory = simulator.run()
    A = simulator.game.model.A.ravel()
    assert np.linalg.norm(trajectory.theta[-1] - A, axis=1).max() <= 1e-3 * np.linalg.norm(A)
    assert all(status.identified for status in trajectory.final_identifiers)


def test_trapezoid_quadrature_for_a_continuous_time_plant():
    """A plant that evolves in continuous time (sampled exactly, here by the matrix
    exponential): the rectangle sum is biased by O(h), the trapezoid rule by O(h^2)."""
    from scipy.linalg import expm

    from nash_cl_ros.core.config.sections import IdentifierSettings
    from nash_cl_ros.core.learning.identifier import Identifier

    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    h = 1e-3
    step = expm(A * h)
    errors = {}
    for quadrature in ("rectangle", "trapezoid"):
        identifier = Identifier(IdentifierSettings(enabled=True, quadrature=quadrature), 4, h, 0)
        x = np.array([1.0, 0.0])
        for _ in range(3000):
            nxt = step @ x
            identifier.observe(x, np.kron(np.eye(2), x), np.zeros(2), nxt, None, np.kron(np.eye(2), nxt))
            identifier.advance(h)
            x = nxt
        for _ in range(200):
            identifier.advance(h)
        errors[quadrature] = np.abs(identifier.theta - A.ravel()).max()
    assert errors["rectangle"] > 1e-3 and errors["trapezoid"] < 1e-5, errors
    with pytest.raises(ConfigError, match="quadrature"):
        Identifier(IdentifierSettings(enabled=True, quadrature="trapezoid"), 4, h, 0).observe(
            np.ones(2), np.kron(np.eye(2), np.ones(2)), np.zeros(2), np.ones(2))


def test_sliding_windows_and_accumulated_pairs_average_sensor_noise(tmp_path):
    """The default game with sensor noise sigma = 1e-3 (simulate, 10 s): the default identifier
    (30 selected pairs of disjoint 50-step windows) leaves theta_hat 3.9e-2 and the critic 8.5e-3
    off; a pair every step of the last 20 (window_stride 1) with every pair in the least-squares
    sums (stack: accumulate) uses every sample's noise in many pairs and forgets none: measured
    3.7e-3 and 1.3e-3."""
    import json

    from nash_cl_ros.__main__ import main

    doc = yaml.safe_load(open(ROOT / "config" / "two_player_unknown_drift.yaml"))
    for section in ("/**/player_1", "/**/player_2"):
        doc[section]["ros__parameters"]["learner"]["identifier"].update(window=20, window_stride=1, stack="accumulate")
    path = tmp_path / "sliding.yaml"
    path.write_text(yaml.safe_dump(doc))
    out = tmp_path / "sliding.json"
    assert main(["simulate", "--config", str(path), "--measurement-noise", "1e-3", "--json", str(out)]) == 0
    players = json.loads(out.read_text())["players"]
    assert max(p["theta_error"] for p in players) <= 1e-2
    assert max(p["critic_error"] for p in players) <= 3e-3


def test_sliding_windows_keep_running_sums_equal_to_each_window_summed_afresh():
    """A pair every step from the last W steps (window_stride 1): the identifier keeps the window's
    sums running (a step adds the new row and takes off the one leaving, re-summed each time the
    ring comes round). The stack it builds is the one of each window summed afresh, over several
    rounds of the ring."""
    W, h, steps = 7, 1e-3, 40
    identifier = Identifier(IdentifierSettings(enabled=True, stack="accumulate", window=W, window_stride=1), 4, h, 0)
    rng = np.random.default_rng(5)
    states = rng.normal(size=(steps + 1, 2))
    regressors = rng.normal(size=(steps, 2, 4))
    inputs = rng.normal(size=(steps, 2))
    information, target = np.zeros((4, 4)), np.zeros(4)
    for k in range(steps):
        identifier.observe(states[k], regressors[k], inputs[k], states[k + 1])
        if k >= W - 1:  # the window of steps k - W + 1 .. k
            window = slice(k - W + 1, k + 1)
            regressor = h * regressors[window].sum(axis=0)
            change = states[k + 1] - states[k - W + 1] - h * inputs[window].sum(axis=0)
            information += regressor.T @ regressor
            target += regressor.T @ change
    assert identifier.status().stack_count == steps - W + 1
    np.testing.assert_allclose(identifier._information, information, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(identifier._information_target, target, rtol=1e-12, atol=1e-18)


def test_the_window_counts_learning_steps_so_pairs_span_the_same_time_at_any_sample_rate():
    """window and window_stride count run.time_step steps: with samples S steps long
    (sample_steps S) a pair spans window / S samples (the nearest whole number, at least one),
    so 50 steps are 10 samples of 5 steps. The stack equals that of an identifier stepping at
    the sample period with a 10-sample window (to rounding: each sample's regressor is weighted
    by its S steps), and the same data at 1 ms, sampled every step, gives 50-sample pairs."""
    from nash_cl_ros.core.learning.identifier import samples_of

    assert [samples_of(50, s) for s in (1, 2, 5, 20, 50, 100)] == [50, 25, 10, 3, 1, 1]
    h, S, steps = 1e-3, 5, 60
    rng = np.random.default_rng(3)
    states, regressors, inputs = rng.normal(size=(steps + 1, 2)), rng.normal(size=(steps, 2, 4)), rng.normal(size=(steps, 2))
    settings = IdentifierSettings(enabled=True, stack="accumulate", window=50, window_stride=5)
    sub_stepped = Identifier(settings, 4, h, 0, sample_steps=S)
    at_sample_rate = Identifier(IdentifierSettings(enabled=True, stack="accumulate", window=10, window_stride=1), 4, S * h, 0)
    assert (sub_stepped.window_samples, sub_stepped._stride) == (10, 1)
    for k in range(steps):
        sub_stepped.observe(states[k], regressors[k], inputs[k], states[k + 1], S * h)
        at_sample_rate.observe(states[k], regressors[k], inputs[k], states[k + 1])
    assert sub_stepped.status().stack_count == at_sample_rate.status().stack_count == steps - 10 + 1
    np.testing.assert_allclose(sub_stepped._information, at_sample_rate._information, rtol=1e-12)
    np.testing.assert_allclose(sub_stepped._information_target, at_sample_rate._information_target, rtol=1e-12)
    assert Identifier(settings, 4, h, 0).window_samples == 50  # a sample every step: as before


def test_auto_excitation_identifies_a_four_player_games_unknown_a_and_b_and_the_critics_learn_nash():
    """A random four-player LQ game (n = 4) with A and every B_i unknown, identify_inputs and
    the excitation at its default (auto): 32 unknowns against a stack of 30 pairs. The decision
    to excite is taken once the stack is full, and a rank-deficient stack takes the pairs that
    raise its rank: the identifier reaches full rank and every critic comes within 2e-2 of the
    coupled-Riccati W* (relative, Euclidean); none reads settled while it had not learned."""
    from nash_cl_ros.core.analysis.references import ideal_weights
    from nash_cl_ros.core.config.generated import lq_game_sections
    from nash_cl_ros.core.config.sections import GameConfig
    from nash_cl_ros.core.runs.simulator import Simulator

    shared, nodes = lq_game_sections(4, 4, 25, 20.0, 1)
    for tree in nodes.values():
        tree.setdefault("learner", {})["identifier"] = {"enabled": True, "identify_inputs": True}
    config = GameConfig.from_sections(shared, nodes, source="four-player LQ, A and B unknown")
    assert all(s.identifier.excitation.mode == "auto" for s in config.players)
    simulator = Simulator(config)
    trajectory = simulator.run()
    ideal = ideal_weights(config.game, simulator.game)
    for i, status in enumerate(trajectory.final_identifiers):
        assert status.rank == status.theta.size + status.input_gains.size == 32
        critic = trajectory.final_learner.critic[i]
        assert np.linalg.norm(critic - ideal[i]) / np.linalg.norm(ideal[i]) < 2e-2
    assert trajectory.settled.all()
