"""Bad input is refused with an error that names the parameter."""
import copy

import numpy as np
import pytest

from nash_cl_ros.core.config.sections import ExtrapolationSpec, GameConfig, load_params_file, read_params_file
from nash_cl_ros.core.errors import ConfigError

from support.paths import THREE_PLAYER_LQ, TWO_PLAYER


def _sections(path=TWO_PLAYER):
    return read_params_file(path)


def _expect(shared, nodes, parameter, message):
    with pytest.raises(ConfigError) as caught:
        GameConfig.from_sections(shared, nodes).game.build()
    assert caught.value.parameter == parameter
    assert message in str(caught.value)


def test_the_shipped_configs_load():
    assert load_params_file(TWO_PLAYER).game.num_players == 2
    assert load_params_file(THREE_PLAYER_LQ).game.num_players == 3


@pytest.mark.parametrize(
    "edit, parameter, message",
    [
        (lambda s, n: s["game"]["player_1"].update(Q=[1.0, 0.0, 0.0]), "game.player_1.Q", "needs 2x2"),
        (lambda s, n: s["game"]["player_1"].update(Q=[1.0, 0.0, 0.0, -1.0]), "game.player_1.Q", "positive semidefinite"),
        (lambda s, n: s["game"]["player_2"].update(Q=[1.0, 0.5, 0.0, 1.0]), "game.player_2.Q", "symmetric"),
        (lambda s, n: s["game"]["player_1"].update(R=[0.0, 2.0]), "game.player_1.R (block R_11)", "positive definite"),
        (lambda s, n: s["game"].update(model="no_such_model"), "game.model", "unknown model"),
        (lambda s, n: s["game"].update(input_dims=[1, 1, 1]), "game.input_dims", "one entry per player"),
        (lambda s, n: s["run"].update(time_step=-0.001), "run.time_step", "positive"),
        (lambda s, n: s["run"].update(initial_state=[1.0]), "run.initial_state", "2 values"),
        (lambda s, n: s["run"].update(integrator="leapfrog"), "run.integrator", "euler, rk4"),
        (lambda s, n: n["player_1"]["learner"].update(eta_c1=-1.0), "player_1.learner.eta_c1", "positive"),
        (lambda s, n: n["player_2"]["learner"].update(nu=float("nan")), "player_2.learner.nu", "finite"),
        (lambda s, n: n["player_1"]["learner"].update(critic_initial=[1.0, 2.0]), "player_1.learner.critic_initial", "3 values"),
        (lambda s, n: n["player_1"]["learner"].update(gamma_initial=1e9), "player_1.learner.gamma_initial", "gamma_max"),
        (lambda s, n: n["player_1"]["learner"]["extrapolation"].update(kind="spiral"), "player_1.learner.extrapolation.kind", "grid"),
        (lambda s, n: n["player_1"]["learner"]["extrapolation"].update(high=[-3.0, 2.0]), "player_1.learner.extrapolation.high", "exceed"),
        (lambda s, n: n.pop("player_2"), "player_2.learner", "is required"),
        (lambda s, n: n["player_1"]["learner"].update(eta_a1="fast"), "player_1.learner.eta_a1", "a finite number"),
    ],
)
def test_bad_values_name_the_parameter(edit, parameter, message):
    shared, nodes = copy.deepcopy(_sections())
    edit(shared, nodes)
    _expect(shared, nodes, parameter, message)


def test_unequal_basis_sizes_are_refused_for_the_actor_law():
    from nash_cl_ros.core.games.basis import PolynomialBasis
    from nash_cl_ros.core.games.game import Game
    from nash_cl_ros.core.games.models import VamvoudakisLewis2011

    with pytest.raises(ConfigError, match="same size"):
        Game(VamvoudakisLewis2011(), [np.eye(2), np.eye(2)], [[np.eye(1)] * 2] * 2, [PolynomialBasis(2, (2,)), PolynomialBasis(2, (2, 4))])


def test_missing_and_malformed_files_give_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_params_file(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("game: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_params_file(bad)
    flat = tmp_path / "flat.yaml"
    flat.write_text("game: {model: x}\n")
    with pytest.raises(ConfigError, match="ros__parameters"):
        load_params_file(flat)


def test_extrapolation_points_grid_random_and_list():
    grid = ExtrapolationSpec.from_params({"kind": "grid", "low": [-2, -2], "high": [2, 2], "counts": [5, 5]}, 2, "x").build(2)
    assert grid.shape == (25, 2) and grid.min() == -2 and grid.max() == 2
    assert len(np.unique(grid, axis=0)) == 25
    spec = {"kind": "random", "low": [-1, -1, -1], "high": [1, 1, 1], "num_points": 40, "seed": 5}
    a = ExtrapolationSpec.from_params(spec, 3, "x").build(3)
    b = ExtrapolationSpec.from_params(spec, 3, "x").build(3)
    np.testing.assert_array_equal(a, b)  # seeded: the same points every time
    assert a.shape == (40, 3) and np.all(np.abs(a) <= 1)
    listed = ExtrapolationSpec.from_params({"kind": "list", "points": [0.0, 1.0, 2.0, 3.0]}, 2, "x").build(2)
    np.testing.assert_array_equal(listed, [[0.0, 1.0], [2.0, 3.0]])
    with pytest.raises(ConfigError, match="M x 2"):
        ExtrapolationSpec.from_params({"kind": "list", "points": [0.0, 1.0, 2.0]}, 2, "x.extrapolation")


def test_a_realtime_control_rate_below_the_learning_step_is_a_sample_period_of_whole_steps():
    from nash_cl_ros.core.config.sections import RunSettings

    base = {"time_step": 0.001, "duration": 1.0, "initial_state": [1.0, -1.0], "mode": "realtime"}
    for rate, period in ((200.0, 0.005), (50.0, 0.02), (500.0, 0.002)):
        assert RunSettings.from_params({**base, "control_rate": rate}, 2).control_sample_period == pytest.approx(period)
    for rate in (1000.0, 300.0, 400.0, 2000.0):  # one step a sample, or not a whole number of them
        assert RunSettings.from_params({**base, "control_rate": rate}, 2).control_sample_period is None
    assert RunSettings.from_params(base, 2).control_sample_period is None  # no control rate given
    assert RunSettings.from_params({**base, "mode": "lockstep", "control_rate": 200.0}, 2).control_sample_period is None
    set_already = RunSettings.from_params({**base, "sample_period": 0.005}, 2)
    assert set_already.control_sample_period is None and set_already.substeps == 5


def test_learning_rate_divides_the_control_rate():
    from nash_cl_ros.core.config.sections import RunSettings

    base = {"time_step": 0.001, "duration": 1.0, "initial_state": [1.0, -1.0], "mode": "realtime"}
    # Default: the exchange at 100 Hz or below, the control rate over a whole number.
    assert RunSettings.from_params(base, 2).learning_every == 10
    assert RunSettings.from_params({**base, "learning_rate": 0.0}, 2).exchange_rate == 100.0
    for rate, every in ((100.0, 1), (50.0, 1), (200.0, 2), (250.0, 3), (500.0, 5), (101.0, 2)):
        settings = RunSettings.from_params({**base, "control_rate": rate}, 2)
        assert settings.learning_every == every and settings.exchange_rate == pytest.approx(rate / every), rate
    assert RunSettings.from_params({**base, "learning_rate": 1000.0}, 2).learning_every == 1
    assert RunSettings.from_params({**base, "learning_rate": 100.0}, 2).learning_every == 10
    assert RunSettings.from_params({**base, "control_rate": 500.0, "learning_rate": 50.0}, 2).learning_every == 10
    for bad in (300.0, 2000.0, -1.0):
        with pytest.raises(ConfigError, match="run.learning_rate"):
            RunSettings.from_params({**base, "learning_rate": bad}, 2)
