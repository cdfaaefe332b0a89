import pytest

from support.paths import TWO_PLAYER
from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.errors import ConfigError
from nash_cl_ros.core.runs.simulator import Simulator
from nash_cl_ros.core.runs.step_limit import REFUSE_FACTOR, check_graph_learning_step, learning_step_limit


def test_the_estimate_lies_between_the_steps_that_learn_and_the_one_that_diverges():
    # The default game learns at 5 ms and diverges at 10 ms (simulate, 10 s).
    limit = learning_step_limit(load_params_file(TWO_PLAYER))
    assert 0.005 <= limit < 0.01 / REFUSE_FACTOR * 1.5  # 5.6 ms
    assert Simulator(load_params_file(TWO_PLAYER, {"time_step": 0.005})).run(duration=5.0).diverged is None
    diverging = Simulator(load_params_file(TWO_PLAYER, {"time_step": 0.01, "step_check": "warn"}))
    assert diverging.warnings and "5.61 ms" in diverging.warnings[0]
    assert diverging.run(duration=5.0).diverged is not None


def test_a_step_above_the_estimate_warns_and_one_far_above_is_refused_naming_what_works():
    assert Simulator(load_params_file(TWO_PLAYER)).warnings == []
    warned = Simulator(load_params_file(TWO_PLAYER, {"time_step": 0.006})).warnings
    assert len(warned) == 1 and "a run.time_step of 0.005 s or less should be stable" in warned[0]
    with pytest.raises(ConfigError, match=r"run.time_step: the learning laws' Euler step 10 ms .* 0.005 s or less"):
        Simulator(load_params_file(TWO_PLAYER, {"time_step": 0.01}))
    assert Simulator(load_params_file(TWO_PLAYER, {"time_step": 0.01, "step_check": "off"})).warnings == []


def test_in_realtime_the_advice_is_the_learning_rate_that_works():
    config = load_params_file(TWO_PLAYER, {"mode": "realtime", "control_rate": 1000.0, "learning_rate": 100.0})
    with pytest.raises(ConfigError, match=r"run.learning_rate: .*\(--learning-rate 200, a divisor of the control rate 1000 Hz\)"):
        check_graph_learning_step(config)
    assert check_graph_learning_step(load_params_file(TWO_PLAYER, {"mode": "realtime", "control_rate": 1000.0,
                                                                  "learning_rate": 200.0})) is None
    # A player node knows only its own learner: its estimate is its own laws' (here the tighter one).
    assert learning_step_limit(config, players=[0]) == pytest.approx(learning_step_limit(config), rel=1e-3)
