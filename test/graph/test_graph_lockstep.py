"""The node graph over real DDS: ament layout, start-up, a full lockstep run equal to the
monolithic simulator, bad parameters, runtime parameter changes."""
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from support.graph_nodes import CONFIG, DEADLINE, NAMESPACE, ROOT, NodeProcess, Probe, call_service, ros_args


def test_ament_layout():
    install = ROOT / "install"
    for exe in ("plant", "player", "coordinator"):
        path = install / "nash_cl_ros" / "lib" / "nash_cl_ros" / exe
        assert path.is_file() and path.stat().st_mode & 0o111, f"{path} is not an executable (ros2 run looks there)"
    assert (install / "nash_cl_ros" / "share" / "ament_index" / "resource_index" / "packages" / "nash_cl_ros").exists()
    for msg in ("State", "Control", "ActorWeights", "ActorWeightsBundle", "LearningDiagnostics", "GameStatus"):
        assert (install / "nash_cl_msgs" / "share" / "nash_cl_msgs" / "msg" / f"{msg}.msg").is_file()
    from ament_index_python.packages import get_package_prefix

    assert Path(get_package_prefix("nash_cl_ros")) == install / "nash_cl_ros"


def _relative(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def _one_player_lq(tmp_path):
    import yaml

    from nash_cl_ros.bench.graph import lq_params

    path = tmp_path / "one_player_lq.yaml"
    path.write_text(yaml.safe_dump(lq_params(1, 0.3)))
    return path


@pytest.mark.parametrize("game, noise", [("two_player", 0.0), ("three_player_lq", 0.0), ("one_player_lq", 0.0),
                                         ("two_player_unknown_drift", 0.0), ("two_player_unknown_drift", 1e-3)])
def test_lockstep_run_equals_simulator(ros_domain, tmp_path, game, noise):
    """run_game.sh: every node its own process over DDS; the result equals Simulator (euler).
    Two and three players: the coordinator leaves the state alone; one player: it takes it.
    Unknown drift: each player's identifier, fed by the plant's applied inputs, gives the
    simulator's theta_hat; with measurement noise the plant draws the simulator's noise."""
    from nash_cl_ros.core.config.sections import load_params_file
    from nash_cl_ros.core.runs.simulator import Simulator

    config = _one_player_lq(tmp_path) if game == "one_player_lq" else ROOT / "config" / f"{game}.yaml"
    duration = 0.3
    out = tmp_path / "result.json"
    result = subprocess.run(
        ["bash", str(ROOT / "scripts" / "run_game.sh"), str(config), "--duration", str(duration), "--no-record",
         "--json", str(out), "--timeout", "150"] + (["--measurement-noise", str(noise)] if noise else []),
        cwd=ROOT, capture_output=True, text=True, timeout=180,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "critic" in result.stdout and "ideal" in result.stdout  # the simulate table
    graph = json.loads(out.read_text())
    overrides = {"duration": duration, "integrator": "euler", "measurement_noise": noise}
    trajectory = Simulator(load_params_file(config, overrides)).run()
    # Known f: the graph repeats the simulator to the last bit or two. With identifiers the joint
    # learner's products differ from one player's in the last bit and the stack's least-squares
    # gain amplifies that while it holds few pairs: 1e-11 measured with noise (the bound: 1e-9).
    tolerance = 1e-14 if trajectory.final_identifiers is None else 1e-9
    if trajectory.final_identifiers is not None:
        assert graph["theta"] == pytest.approx([1.0, -2.0, -0.5, -1.0, 0.25, 0.25])
        for i, player in enumerate(graph["players"]):
            assert player["theta_hat"] is not None and player["theta_error"] is not None
            assert _relative(player["theta_hat"], trajectory.final_identifiers[i].theta) < tolerance
    else:
        assert all(player["theta_hat"] is None for player in graph["players"])
    assert graph["steps"] == trajectory.steps == 300
    assert graph["mode"] == "lockstep"
    if noise:  # the graph reports the state it saw, the measured one; the weights say whether it was the same
        assert np.abs(np.asarray(graph["x_final"]) - trajectory.final_state).max() < 6 * noise
    else:
        assert _relative(graph["x_final"], trajectory.final_state) < tolerance
    for i, player in enumerate(graph["players"]):
        assert _relative(player["critic_weights"], trajectory.final_learner.critic[i]) < tolerance
        assert _relative(player["actor_weights"], trajectory.final_learner.actor[i]) < tolerance
    # 0.3 s is no converged result: each player is reported as still learning, with the
    # simulator's own largest weight rate over the last tenth of the run
    assert graph["diverged"] is None
    for i, player in enumerate(graph["players"]):
        assert player["settled"] is False and not trajectory.settled[i]
        assert player["settle_rate"] == pytest.approx(trajectory.settle_rate[i], rel=1e-6)
    assert "NO, still learning" in result.stdout and "had not settled" in result.stderr
    # the same schema as simulate --json
    for key in ("game", "config", "t_final", "x_final", "steps", "wall_time_s", "basis", "players", "diverged"):
        assert key in graph


def _with_sample_period(config: Path, tmp_path, sample_period: float) -> Path:
    import yaml

    document = yaml.safe_load(config.read_text())
    document["/**"]["ros__parameters"]["run"]["sample_period"] = sample_period
    path = tmp_path / f"{config.stem}_sampled.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


@pytest.mark.parametrize("game", ["two_player", "two_player_unknown_drift"])
def test_lockstep_run_with_a_sample_period_equals_simulator(ros_domain, tmp_path, game):
    """run.sample_period 5 x run.time_step, the game's nodes in one process over DDS: the plant
    holds Control k over five Euler steps, each player learns over sample k in five steps with
    Bundle k held; the result is simulate's with the same sample period (to the last bit or two,
    as at one step a sample), and --json counts the Euler steps as simulate does."""
    from nash_cl_ros.core.config.sections import load_params_file
    from nash_cl_ros.core.runs.simulator import Simulator

    config = _with_sample_period(ROOT / "config" / f"{game}.yaml", tmp_path, 0.005)
    duration = 0.3
    out = tmp_path / "result.json"
    recording = tmp_path / "run"
    result = subprocess.run(
        ["bash", str(ROOT / "scripts" / "run_game.sh"), str(config), "--duration", str(duration), "--out", str(recording),
         "--one-process", "--json", str(out), "--timeout", "150"],
        cwd=ROOT, capture_output=True, text=True, timeout=180,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "60 samples of 0.005 s" in result.stdout, result.stdout
    from support.cli import run_cli

    for player in (1, 2):  # relearn takes each recorded sample's five steps as the node did
        code, stdout, stderr = run_cli("relearn", "--player", player, recording)
        assert code == 0 and "reproduced exactly" in stdout and "60 learning updates" in stdout, stdout + stderr
    graph = json.loads(out.read_text())
    settings = load_params_file(config, {"duration": duration, "integrator": "euler"})
    trajectory = Simulator(settings).run()
    assert (graph["steps"], graph["samples"], graph["learning_steps"]) == (trajectory.steps, 60, [300, 300])
    assert graph["t_final"] == pytest.approx(duration, abs=1e-12)
    from nash_cl_ros.recording.load import load_recording
    from nash_cl_ros.recording.report import summary

    recorded = summary(load_recording(recording), settings, settings.game.build())  # report's table of the recording
    assert (recorded["steps"], recorded["t_final"]) == (300, graph["t_final"])
    tolerance = 1e-14 if trajectory.final_identifiers is None else 1e-9
    assert _relative(graph["x_final"], trajectory.final_state) < tolerance
    for i, player in enumerate(graph["players"]):
        assert _relative(player["critic_weights"], trajectory.final_learner.critic[i]) < tolerance
        assert _relative(player["actor_weights"], trajectory.final_learner.actor[i]) < tolerance
        assert player["settle_rate"] == pytest.approx(trajectory.settle_rate[i], rel=1e-6)
        if trajectory.final_identifiers is not None:
            assert _relative(player["theta_hat"], trajectory.final_identifiers[i].theta) < tolerance
    # the sample period made a difference: a sample every step learns something else
    every_step = Simulator(load_params_file(ROOT / "config" / f"{game}.yaml", {"duration": duration})).run()
    assert _relative(graph["players"][0]["critic_weights"], every_step.final_learner.critic[0]) > 1e3 * tolerance


def test_startup_reports_missing_player_then_runs(ros_context, tmp_path):
    """The coordinator reports a player that is not there; the plant holds step 0 until every
    expected subscriber is matched; once the player comes, the run goes to the end."""
    probe = Probe(ros_context)
    short = ["run.duration:=0.05"]
    nodes = []
    try:
        nodes.append(NodeProcess("coordinator", ros_args(params=short), tmp_path, "coordinator"))
        nodes.append(NodeProcess.player(1, tmp_path, params=short))
        # 2 players + this probe (a lockstep coordinator of two players does not take the state)
        nodes.append(NodeProcess("plant", ros_args(params=short + ["expected_subscribers:=3"]), tmp_path, "plant"))
        probe.until(lambda: any(s.state == "waiting" and list(s.missing_players) == [2] for s in probe.status),
                    what="status: waiting, player 2 missing", processes=nodes)
        assert not probe.states, "the plant must hold step 0 until every expected subscriber is matched"
        nodes.append(NodeProcess.player(2, tmp_path, params=short))
        probe.until(lambda: any(s.state == "finished" for s in probe.status), what="status finished", processes=[])
        probe.until(lambda: any(s.step == 50 for s in probe.states), what="the last state, step 50")
        for node in nodes:
            assert node.wait() == 0, node.output()
        assert sorted(s.step for s in probe.states) == list(range(51))
    finally:
        for node in nodes:
            node.stop()
        probe.close()


def _stamp(status) -> float:
    return status.header.stamp.sec + 1e-9 * status.header.stamp.nanosec


def test_lockstep_staleness_names_only_the_player_that_holds_the_game_up(ros_context, tmp_path):
    """Players waiting for the plant are not stale; a player that stops answering is, alone."""
    probe = Probe(ros_context)
    run = ["run.duration:=1.0"]
    nodes = []
    try:
        nodes.append(NodeProcess("coordinator", ros_args(params=run + ["stale_timeout:=0.3"]), tmp_path, "coordinator"))
        nodes += [NodeProcess.player(i, tmp_path, params=run) for i in (1, 2)]
        # No plant yet: everyone is silent for well over stale_timeout, waiting for State 0.
        probe.until(lambda: [s for s in probe.status if s.state == "running"], what="status running", processes=nodes)
        first = _stamp(next(s for s in probe.status if s.state == "running"))
        probe.until(lambda: _stamp(probe.status[-1]) - first > 1.0, what="1 s of status", processes=nodes)
        assert all(not s.stale_players for s in probe.status), "players waiting for the plant reported stale"
        nodes.append(NodeProcess("plant", ros_args(params=run + ["expected_subscribers:=3"]), tmp_path, "plant"))
        probe.until(lambda: any(s.step >= 100 for s in probe.states), what="step 100", processes=nodes)
        # Lockstep nodes hand the step to each other: batch scheduling, no wake-up preemption.
        for node in nodes:
            assert node.scheduling_policies() == {os.SCHED_BATCH}, node.name
        player_2 = nodes[2]
        player_2.process.send_signal(signal.SIGSTOP)
        try:
            probe.until(lambda: 2 in probe.status[-1].stale_players, what="player 2 reported stale")
            assert 1 not in probe.status[-1].stale_players, "player 1 waits for player 2: not stale itself"
        finally:
            player_2.process.send_signal(signal.SIGCONT)
        probe.until(lambda: any(s.state == "finished" for s in probe.status), what="status finished", processes=[])
        for node in nodes:
            assert node.wait() == 0, node.output()
    finally:
        for node in nodes:
            node.stop()
        probe.close()


def _bad_learner(params):
    params["/**/player_1"]["ros__parameters"]["learner"]["eta_c1"] = -1.0


def _bad_model(params):
    params["/**"]["ros__parameters"]["game"]["model"] = "no_such_model"


def _short_q(params):
    params["/**"]["ros__parameters"]["game"]["player_1"]["Q"] = [1.0, 0.0, 0.0]


def _indefinite_q(params):
    params["/**"]["ros__parameters"]["game"]["player_2"]["Q"] = [1.0, 0.0, 0.0, -4.0]


@pytest.mark.parametrize(
    "exe, change, parameter",
    [
        ("player", _bad_learner, "learner.eta_c1"),
        ("plant", _bad_model, "game.model"),
        ("coordinator", _short_q, "game.player_1.Q"),
        ("player", _indefinite_q, "game.player_2.Q"),
    ],
)
def test_bad_parameter_stops_node(ros_domain, tmp_path, exe, change, parameter):
    """A bad value in the params file stops the node at start: exit code 2, one line that
    names the parameter, no traceback."""
    import yaml

    params = yaml.safe_load(CONFIG.read_text())
    change(params)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(params))
    args = ros_args(bad)
    if exe == "player":
        args += ["-r", "__node:=player_1", "-p", "player_index:=1"]
    node = NodeProcess(exe, args, tmp_path, exe)
    code = node.wait()
    output = node.output()
    assert code == 2, output
    assert parameter in output and "Traceback" not in output, output


def test_bad_command_line_parameter_stops_node(ros_domain, tmp_path):
    node = NodeProcess("plant", ros_args(params=["run.time_step:=-0.001"]), tmp_path, "plant")
    assert node.wait() == 2, node.output()
    assert "run.time_step" in node.output()


def _set(context, node, service, parameters):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue

    msgs = []
    for name, value in parameters.items():
        if isinstance(value, str):
            pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
        else:
            pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(value))
        msgs.append(Parameter(name=name, value=pv))
    return call_service(context, node, service, service.srv_type.Request(parameters=msgs))


def test_runtime_gain_change_applied_or_refused(ros_context, tmp_path):
    from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
    from rclpy.node import Node

    player = NodeProcess.player(1, tmp_path)
    client_node = Node("param_client", context=ros_context)
    try:
        base = f"{NAMESPACE}/player_1"
        set_one = client_node.create_client(SetParameters, f"{base}/set_parameters")
        set_all = client_node.create_client(SetParametersAtomically, f"{base}/set_parameters_atomically")
        get = client_node.create_client(GetParameters, f"{base}/get_parameters")
        assert set_one.wait_for_service(timeout_sec=DEADLINE), player.output()
        assert set_all.wait_for_service(timeout_sec=DEADLINE) and get.wait_for_service(timeout_sec=DEADLINE)

        ok = _set(ros_context, client_node, set_one, {"learner.eta_c1": 2.5}).results[0]
        assert ok.successful, ok.reason
        refused = _set(ros_context, client_node, set_one, {"learner.eta_c1": -1.0}).results[0]
        assert not refused.successful and refused.reason
        zero = _set(ros_context, client_node, set_one, {"learner.nu": 0.0}).results[0]
        assert not zero.successful and "nu" in zero.reason
        # all or nothing: one bad gain refuses the whole set
        both = _set(ros_context, client_node, set_all, {"learner.eta_a1": 7.0, "learner.gamma_max": 0.0}).result
        assert not both.successful and "gamma_max" in both.reason
        structural = _set(ros_context, client_node, set_one, {"game.model": "linear", "learner.gamma_initial": 5.0}).results
        assert not any(r.successful for r in structural)

        request = GetParameters.Request(names=["learner.eta_c1", "learner.eta_a1", "learner.nu", "game.model"])
        values = call_service(ros_context, client_node, get, request).values
        assert [values[0].double_value, values[1].double_value, values[2].double_value] == [2.5, 10.0, 0.005]
        assert values[3].string_value == "vamvoudakis_lewis_2011"
        assert player.process.poll() is None, player.output()
    finally:
        client_node.destroy_node()
        assert player.stop() == 0, player.output()
    assert "gains changed" in player.output()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_a_node_cleanly(ros_context, tmp_path, sig):
    """SIGINT and SIGTERM only set a flag; the node leaves its loop, tears down, exits 0."""
    probe = Probe(ros_context)
    node = NodeProcess("coordinator", ros_args(), tmp_path, "coordinator")
    try:
        probe.until(lambda: any(s.state == "waiting" for s in probe.status), what="the coordinator's status",
                    processes=[node])
        assert node.stop(sig) == 0, node.output()
        assert "Traceback" not in node.output() and "Fatal Python error" not in node.output(), node.output()
    finally:
        node.stop()
        probe.close()
