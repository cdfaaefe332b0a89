"""Identified and checked input gains (core/games/input_gains.py, core/learning/identifier.py
with identify_inputs): the parameterisation against the models' own g_i, joint identification
of f and every g_i on Euler plants against coupled-Riccati and known references, and the check
of given g_i (a wrong scale, a wrong sign, swapped players) on data of a plant they do not fit."""
import dataclasses

import numpy as np
import pytest

from nash_cl_ros.core.analysis.references import quadratic_weights, solve_coupled_riccati
from nash_cl_ros.core.config.generated import lq_game_sections
from nash_cl_ros.core.config.sections import GameConfig, IdentifierSettings, load_params_file
from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.core.games.input_gains import EstimatedInputsModel, InputGainBasis
from nash_cl_ros.core.games.models import LinearModel, VamvoudakisLewis2011
from nash_cl_ros.core.learning.identifier import Identifier, identifier_warnings
from nash_cl_ros.core.runs.agents import PlayerAgent
from nash_cl_ros.core.runs.simulator import Simulator

from support.paths import ROOT

UNKNOWN_DRIFT = ROOT / "config" / "two_player_unknown_drift.yaml"


def _with_identifier(config, **changes):
    players = [dataclasses.replace(p, identifier=dataclasses.replace(p.identifier, **changes)) for p in config.players]
    return dataclasses.replace(config, players=type(config.players)(players))


def test_the_parameterisations_reproduce_the_models_input_gains():
    rng = np.random.default_rng(0)
    linear = LinearModel(rng.normal(size=(3, 3)), [rng.normal(size=(3, 1)), rng.normal(size=(3, 2))])
    for model in (linear, VamvoudakisLewis2011()):
        basis = InputGainBasis.of(model)
        points = rng.uniform(-2, 2, (20, model.state_dim))
        for mine, theirs in zip(basis.gains(points, basis.given), model.input_matrices(points)):
            np.testing.assert_allclose(mine, theirs, atol=1e-14)
        # U(x, u) theta_g = sum_j g_j(x) u_j at every point
        for x in points[:5]:
            u = np.zeros((len(model.input_dims), max(model.input_dims)))
            for j, m in enumerate(model.input_dims):
                u[j, :m] = rng.normal(size=m)
            effect = sum(g[0] @ u[j, : g.shape[-1]] for j, g in enumerate(model.input_matrices(x[None])))
            np.testing.assert_allclose(basis.regressor(x, u) @ basis.given, effect, atol=1e-13)
        estimated = EstimatedInputsModel(model, basis, basis.given)
        for x in points[:3]:
            drift, g = estimated.at_point(x)
            np.testing.assert_allclose(drift, model.drift(x[None])[0], atol=1e-14)
            for j, gj in enumerate(model.input_matrices(x[None])):
                np.testing.assert_allclose(g[j, :, : gj.shape[-1]], gj[0], atol=1e-14)


def test_a_random_four_player_lq_game_with_a_and_every_b_unknown_learns_its_nash_solution():
    """A (9) and four B_i (12) from theta_hat(0) = 0 and g_hat(0) = 0, `enabled` and
    `identify_inputs` alone: 4 s of simulate, against the coupled-Riccati solution."""
    shared, nodes = lq_game_sections(4, 3, num_points=25, duration=4.0, seed=5)
    rng = np.random.default_rng(11)
    for i in range(4):
        shared["game"][f"player_{i + 1}"]["B"] = rng.normal(size=3).tolist()
    for tree in nodes.values():
        tree["learner"]["identifier"] = {"enabled": True, "identify_inputs": True}
    simulator = Simulator(GameConfig.from_sections(shared, nodes))
    trajectory = simulator.run()
    game = simulator.game
    A, B = game.model.A, game.model.B
    status = trajectory.final_identifiers[0]
    assert status.identified and status.input_gains_identified
    np.testing.assert_allclose(status.theta, A.ravel(), atol=1e-10)
    np.testing.assert_allclose(status.input_gains, np.concatenate([b.ravel() for b in B]), atol=1e-10)
    nash = solve_coupled_riccati(A, B, game.state_costs, game.input_costs)
    ideal = np.array([quadratic_weights(nash.P[i], game.bases[i].exponents) for i in range(4)])
    assert np.abs(trajectory.final_learner.critic - ideal).max() <= 2e-2  # measured 3.9e-4


def test_the_default_nonlinear_game_with_its_input_basis_identified_learns_w_star():
    """f (6 parameters) and g_i(x) = [0; a_i + b_i cos 2x1 + c_i sin 4x1^2] (6) from zeros: the
    critic and actor wait for the model (full rank once the excitation is over)."""
    config = _with_identifier(load_params_file(UNKNOWN_DRIFT), identify_inputs=True)
    trajectory = Simulator(config).run(3.0)
    status = trajectory.final_identifiers[0]
    np.testing.assert_allclose(status.input_gains, [2.0, 1.0, 0.0, 2.0, 0.0, 1.0], atol=1e-9)
    ideal = np.array([[0.5, 0.0, 1.0], [0.25, 0.0, 0.5]])
    assert np.abs(trajectory.final_learner.critic - ideal).max() <= 1e-2  # measured 1.9e-4 (7.4e-5 after 10 s)


def _check_run(given_B, true_B, steps=3000, seed=3):
    """An identifier told the g_i ``given_B`` on data of x' = A x + sum B_i u_i (true_B), Euler."""
    A = np.array([[0.0, 1.0], [-2.0, -0.5]])
    given, true = LinearModel(A, given_B), LinearModel(A, true_B)
    basis = InputGainBasis(given)
    identifier = Identifier(IdentifierSettings(enabled=True, stack="accumulate", window_stride=1), 4, 1e-3, 0,
                            input_basis=basis)
    rng = np.random.default_rng(seed)
    x, h = np.array([0.5, -0.2]), 1e-3
    phases = rng.uniform(0, 2 * np.pi, (2, 3))
    for k in range(steps):
        t = k * h
        u = np.sin(np.array([1.3, 2.9, 4.7]) * t + phases).sum(axis=1)[:, None] - 0.5 * x[:1]
        effect = sum(b @ u[j] for j, b in enumerate(given_B))
        nxt = x + h * (A @ x + sum(b @ u[j] for j, b in enumerate(true_B)))
        identifier.observe(x, np.kron(np.eye(2), x), effect, nxt, input_regressor=basis.regressor(x, u))
        identifier.advance(h)
        x = nxt
    return identifier.status()


B1, B2 = np.array([[0.0], [1.0]]), np.array([[0.3], [2.0]])


def test_given_input_gains_that_fit_the_data_raise_no_warning():
    status = _check_run([B1, B2], [B1, B2])
    assert max(status.input_gain_mismatch) < 1e-9
    assert identifier_warnings([status]) == []


@pytest.mark.parametrize("given, expected, hint", [
    ([0.7 * B1, 0.7 * B2], (0.3, 0.3), ""),  # a heavier payload: every g_i 30 % too small
    ([B1, -B2], (0.0, 2.0), "sign of g_2 looks reversed"),
    ([B2, B1], (None, None), "g_1 and g_2 look swapped"),
], ids=["30 % small", "wrong sign", "swapped players"])
def test_given_input_gains_the_data_contradict_are_reported_with_the_mismatch(given, expected, hint):
    status = _check_run(given, [B1, B2])
    for mismatch, want in zip(status.input_gain_mismatch, expected):
        if want is not None:
            assert mismatch == pytest.approx(want, abs=1e-6)
    np.testing.assert_allclose(status.input_gains, np.concatenate([B1.ravel(), B2.ravel()]), atol=1e-8)  # the data's fit
    warnings = identifier_warnings([status])
    assert len(warnings) == 1 and "departs from the given input gains" in warnings[0]
    assert hint in warnings[0]
    if expected[0] == 0.3:
        assert "g_1 30 %" in warnings[0] and "g_2 30 %" in warnings[0]


def test_input_gain_settings_are_checked_with_the_parameter_named():
    config = load_params_file(UNKNOWN_DRIFT)
    with pytest.raises(ConfigError, match="input_gains_initial.*6 values"):
        PlayerAgent(_with_identifier(config, identify_inputs=True, input_gains_initial=(1.0, 2.0)), 0)
    with pytest.raises(ConfigError, match="identify_inputs.*enabled"):
        PlayerAgent(_with_identifier(config, enabled=False, identify_inputs=True), 0)
    with pytest.raises(ConfigError, match="input_gains_initial.*only with identify_inputs"):
        PlayerAgent(_with_identifier(config, input_gains_initial=(1.0,) * 6), 0)
    mixed = dataclasses.replace(config, players=(config.players[0], _with_identifier(config, identify_inputs=True).players[1]))
    with pytest.raises(ConfigError, match="identify_inputs.*same for every player"):
        Simulator(mixed)


def test_the_table_json_and_nash_gap_use_each_players_identified_gains():
    from nash_cl_ros.core.analysis.nash_gap import policy_game
    from nash_cl_ros.core.results.summary import format_table, summarize

    model = LinearModel(np.array([[0.0, 1.0], [-1.0, -1.0]]), [B1, B2])
    config = GameConfig.from_sections(*_linear_sections(model))
    game = config.game.build()
    own = [np.array([0.0, 1.1, 9.0, 9.0]), np.array([9.0, 9.0, 0.3, 2.2])]  # each player's estimate of both g_j
    composed = policy_game(game, own)
    np.testing.assert_allclose(composed.model.input_matrices(np.zeros((1, 2)))[0][0], [[0.0], [1.1]])  # player 1's g_1
    np.testing.assert_allclose(composed.model.input_matrices(np.zeros((1, 2)))[1][0], [[0.3], [2.2]])  # player 2's g_2
    assert policy_game(game, [None, None]) is game
    p = game.basis_size
    summary = summarize(config, game, np.zeros((2, p)), np.zeros((2, p)), np.zeros(2), 1.0, 1000, 1.0, input_gains_hat=own)
    assert summary["input_gains"] == [0.0, 1.0, 0.3, 2.0]
    assert summary["players"][0]["input_gains_error"] == pytest.approx(8.7)  # its 9 for g_2 against 0.3
    assert "g^" in format_table(summary)


def _linear_sections(model):
    shared, nodes = lq_game_sections(2, 2, num_points=4, duration=0.1, seed=0)
    shared["game"]["A"] = model.A.ravel().tolist()
    for i, b in enumerate(model.B):
        shared["game"][f"player_{i + 1}"]["B"] = b.ravel().tolist()
    return shared, nodes
