"""The arm's input gains unknown too (config/robot_two_link_arm_unknown_inputs.yaml): the
players identify A and B_1, B_2 on the real MuJoCo arm in one process
(robot.mujoco_game.play_lockstep), against MuJoCo's linearisation; and the shipped arm told
input gains 30 % too small (identify_inputs off) says so.

Measured (one 10 s run from g_hat(0) = 0): A 0.31 %, B_i 0.17 % off MuJoCo's linearisation,
critics 0.08 % and 0.82 % off the coupled-Riccati W* of the linearised game (the shipped arm with
the exact g_i: 1.7 %, 4.0 %); from the 30 %-off guess the same to the last digit (the critic and
actor wait for the identifier's model, whose least-squares law forgets its start)."""
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from nash_cl_ros.core.analysis.references import quadratic_weights, solve_coupled_riccati
from nash_cl_ros.core.config.sections import load_params_file
from nash_cl_ros.core.learning.identifier import identifier_warnings
from nash_cl_ros.robot.mujoco_game import play_lockstep
from nash_cl_ros.robot.mujoco_sim import RobotSettings, linearise, load_model

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "config" / "robot_two_link_arm_unknown_inputs.yaml"
SHIPPED = ROOT / "config" / "robot_two_link_arm.yaml"
ARM = str(ROOT / "config" / "models" / "two_link_arm.xml")
JOINTS = ["shoulder", "elbow"]


def _robot(config):
    return RobotSettings.from_values({"model_file": ARM, "joints": JOINTS, "initial_positions": list(config.run.initial_state[:2])})


def _linearisation():
    lin = linearise(load_model(ARM), JOINTS)
    return lin, np.concatenate([lin.B[:, 0], lin.B[:, 1]])


@pytest.fixture(scope="module")
def learned():
    config = load_params_file(str(CONFIG))
    run = play_lockstep(config, _robot(config), config.run.num_steps, command_limit=5.0)
    return config, run


@pytest.mark.slow
def test_a_and_every_b_from_zero_within_one_percent_and_the_critics_within_five(learned):
    config, run = learned
    settings = config.players[0].identifier
    assert settings.identify_inputs and not any(settings.input_gains_initial) and not any(settings.theta_initial)
    lin, B = _linearisation()
    game = config.game.build()
    nash = solve_coupled_riccati(lin.A, [lin.B[:, :1], lin.B[:, 1:]], game.state_costs, game.input_costs)
    for i, status in enumerate(run.statuses):
        assert status.identified and status.input_gains_identified
        assert np.abs(status.theta.reshape(4, 4) - lin.A).max() <= 0.01 * np.abs(lin.A).max()  # measured 0.31 %
        assert np.abs(status.input_gains - B).max() <= 0.01 * np.abs(B).max()  # measured 0.17 %
        ideal = quadratic_weights(nash.P[i], game.bases[i].exponents)
        assert np.abs(run.critic[i] - ideal).max() <= 0.05 * np.abs(ideal).max()  # measured 0.08 %, 0.82 %


@pytest.mark.slow
def test_from_the_thirty_percent_off_guess_the_gains_are_identified_within_two_seconds():
    config = load_params_file(str(CONFIG))
    lin, B = _linearisation()
    guess = tuple(0.7 * B)
    players = [dataclasses.replace(p, identifier=dataclasses.replace(p.identifier, input_gains_initial=guess)) for p in config.players]
    config = dataclasses.replace(config, players=tuple(players))
    run = play_lockstep(config, _robot(config), 2000, command_limit=5.0)
    for status in run.statuses:
        assert np.abs(status.input_gains - B).max() <= 0.01 * np.abs(B).max()
        assert np.abs(status.theta.reshape(4, 4) - lin.A).max() <= 0.01 * np.abs(lin.A).max()


def _shipped_with_b_scaled(tmp_path, scale):
    document = yaml.safe_load(SHIPPED.read_text())
    game = document["/**"]["ros__parameters"]["game"]
    for player in ("player_1", "player_2"):
        game[player]["B"] = [scale * b for b in game[player]["B"]]
    path = tmp_path / f"arm_{scale}.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return load_params_file(str(path))


@pytest.mark.parametrize("scale", [1.0, 0.7], ids=["exact g_i", "g_i 30 % small"])
def test_given_input_gains_are_checked_against_the_arms_response(tmp_path, scale):
    config = _shipped_with_b_scaled(tmp_path, scale)
    run = play_lockstep(config, _robot(config), 2000, command_limit=5.0)
    warnings = [line for line in identifier_warnings(run.statuses) if "input gains" in line]
    for status in run.statuses:
        assert not status.input_gains_identified and status.input_gain_mismatch is not None
        assert max(status.input_gain_mismatch) == pytest.approx(1.0 - scale, abs=0.03)  # measured 1.6 % exact
    if scale == 1.0:
        assert warnings == []
    else:
        assert len(warnings) == 2  # the size as measured: 29 % (the rectangle rule's bias on MuJoCo's motion)
        assert all(re.search(r"g_1 (29|30|31) %.*g_2 (29|30|31) %", line) for line in warnings), warnings
