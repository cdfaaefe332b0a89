"""launch.plan: the run's settings and every node's command, before anything starts."""
import argparse

import pytest

from nash_cl_ros.launch.plan import make_plan
from nash_cl_ros.launch.run_game import add_arguments

from support.paths import ROOT

ROBOT = str(ROOT / "config" / "robot_two_link_arm.yaml")


def _plan(monkeypatch, tmp_path, *argv):
    monkeypatch.chdir(tmp_path)  # the plan makes its log directory here
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    return make_plan(parser.parse_args(list(argv) + ["--no-record"]))


def _sample_period_option(command):
    return float(command[command.index("--sample-period") + 1]) if "--sample-period" in command else None


@pytest.mark.parametrize("rate, period", [("200", 0.005), ("50", 0.02), ("1000", None)])
def test_a_realtime_robot_samples_at_the_control_rate_in_whole_learning_steps(monkeypatch, tmp_path, rate, period):
    plan = _plan(monkeypatch, tmp_path, ROBOT, "--robot", "--mode", "realtime", "--control-rate", rate)
    assert plan.config.run.substeps == (1 if period is None else round(period / 0.001))
    for name, command in plan.nodes:  # every node is told, the robot and the bridge too
        assert _sample_period_option(command) == (None if period is None else pytest.approx(period)), name


def test_the_plant_graph_and_a_lockstep_robot_keep_the_sample_period_they_were_given(monkeypatch, tmp_path):
    plant = _plan(monkeypatch, tmp_path, str(ROOT / "config" / "two_player.yaml"), "--mode", "realtime", "--control-rate", "200")
    assert plant.config.run.sample_period is None and all(_sample_period_option(c) is None for _, c in plant.nodes)
    lockstep = _plan(monkeypatch, tmp_path, ROBOT, "--robot")
    assert lockstep.config.run.sample_period is None
    given = _plan(monkeypatch, tmp_path, ROBOT, "--robot", "--mode", "realtime", "--sample-period", "0.01")
    assert given.config.run.sample_period == pytest.approx(0.01)
