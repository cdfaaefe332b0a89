"""scripts/run_robot.sh end to end in lockstep (robot, bridge, players, coordinator, recorder as
processes, the real MuJoCo, real DDS) computes robot.mujoco_game's run bit for bit, relearn
reproduces the recording and info reads it; the same nodes in one process (--one-process) give
the same run and the same recording. A short run (0.1 s of simulated time); the 10 s run's
numbers are in docs/robots.md, and test_mujoco_game holds them."""
import json
import subprocess
from pathlib import Path

import numpy as np

from support.cli import run_cli

ROOT = Path(__file__).resolve().parents[2]


def _run(tmp_path, name, *options):
    out, summary = tmp_path / name, tmp_path / f"{name}.json"
    proc = subprocess.run([str(ROOT / "scripts" / "run_robot.sh"), "--duration", "0.1", "--out", str(out),
                           "--json", str(summary), "--quiet", "--timeout", "300", *options],
                          capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, json.loads(summary.read_text()), proc.stdout


def test_lockstep_on_the_robot_twice_identical_and_tools(ros_domain, tmp_path):
    from nash_cl_ros.recording.load import load_recording

    first, a, table = _run(tmp_path, "a")
    assert "two_link_arm" in table and "theta^" in table
    assert a["steps"] == 100
    assert all(len(pa["theta_hat"]) == 16 for pa in a["players"])
    # The graph computes what robot.mujoco_game computes in one process (test_mujoco_game's runs).
    from nash_cl_ros.core.config.sections import load_params_file
    from nash_cl_ros.robot.mujoco_game import play_lockstep
    from nash_cl_ros.robot.mujoco_sim import RobotSettings

    config = load_params_file(str(ROOT / "config" / "robot_two_link_arm.yaml"))
    inline = play_lockstep(config, RobotSettings.from_values({
        "model_file": str(ROOT / "config" / "models" / "two_link_arm.xml"), "joints": ["shoulder", "elbow"],
        "initial_positions": list(config.run.initial_state[:2])}), 100, command_limit=5.0)
    assert inline.states[-1].tolist() == a["x_final"]
    for i, pa in enumerate(a["players"]):
        assert inline.critic[i].tolist() == pa["critic_weights"] and inline.theta_hat[i].tolist() == pa["theta_hat"]
    # The robot, the bridge, the players and the coordinator in one process (the recorder apart):
    # a second run, the same bit for bit.
    second, b, _ = _run(tmp_path, "b", "--one-process")
    assert b["steps"] == 100 and b["x_final"] == a["x_final"]
    for pa, pb in zip(a["players"], b["players"]):
        assert pa["critic_weights"] == pb["critic_weights"] and pa["actor_weights"] == pb["actor_weights"]
        assert pa["theta_hat"] == pb["theta_hat"]
    ra, rb = load_recording(first), load_recording(second)
    assert sorted(ra.states) == sorted(rb.states) == list(range(101))
    assert all(np.array_equal(ra.states[k][1], rb.states[k][1]) for k in ra.states)
    _assert_the_robots_own_topics_recorded(first)
    # report and nash-gap take minutes on a policy this far from Nash (numerical best responses);
    # test_mujoco_game runs the nash gap of a learned policy, docs/robots.md the tools on a 10 s run.
    for command in (["relearn", "--player", "1", str(first)], ["relearn", "--player", "2", str(first)], ["info", str(first)]):
        code, stdout, stderr = run_cli(*command)
        assert code == 0, (command, stdout + stderr)
        if command[0] == "relearn":
            assert "reproduced exactly" in stdout, stdout


def test_a_50hz_robot_through_the_bridge_is_the_in_process_robot_game(ros_domain, tmp_path):
    """The shipped arm with its model's timestep 20 ms and run.sample_period 0.02 (a 1 ms learning
    step): the robot steps once a command, the bridge passes a sample every 20 ms and the players
    take 20 Euler steps a sample; the graph is robot.mujoco_game's run bit for bit, and --json
    counts the learning's steps (20 a sample) and the samples."""
    import yaml

    from nash_cl_ros.core.config.sections import load_params_file
    from nash_cl_ros.robot.mujoco_game import play_lockstep
    from nash_cl_ros.robot.mujoco_sim import RobotSettings

    model = tmp_path / "two_link_arm_50hz.xml"
    model.write_text((ROOT / "config" / "models" / "two_link_arm.xml").read_text().replace('timestep="0.001"', 'timestep="0.02"'))
    document = yaml.safe_load((ROOT / "config" / "robot_two_link_arm.yaml").read_text())
    document["/**"]["ros__parameters"]["run"]["sample_period"] = 0.02  # the example's identifiers: 3-sample pairs
    document["/**/mujoco_robot"]["ros__parameters"]["model_file"] = str(model)
    params = tmp_path / "robot_two_link_arm_50hz.yaml"
    params.write_text(yaml.safe_dump(document, sort_keys=False))
    summary = tmp_path / "a.json"
    proc = subprocess.run([str(ROOT / "scripts" / "run_robot.sh"), str(params), "--duration", "0.4", "--no-record",
                           "--json", str(summary), "--quiet", "--timeout", "300"], capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    a = json.loads(summary.read_text())
    assert (a["steps"], a["samples"], a["learning_steps"]) == (400, 20, [400, 400]) and a["t_final"] == 0.4
    config = load_params_file(str(params))
    inline = play_lockstep(config, RobotSettings.from_values({
        "model_file": str(model), "joints": ["shoulder", "elbow"],
        "initial_positions": list(config.run.initial_state[:2])}), 20, command_limit=5.0)
    assert inline.states[-1].tolist() == a["x_final"]
    for i, pa in enumerate(a["players"]):
        assert inline.critic[i].tolist() == pa["critic_weights"] and inline.actor[i].tolist() == pa["actor_weights"]
        assert inline.theta_hat[i].tolist() == pa["theta_hat"]
        assert np.abs(inline.critic[i] - np.asarray(config.players[i].critic_initial)).max() > 1e-6  # it learned


def _assert_the_robots_own_topics_recorded(bag_dir):
    """The robot's /joint_states and its command topic beside the graph's, decoded by Foxglove's
    own MCAP libraries (mcap, mcap_ros2) from the schemas in the file."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = Path(bag_dir).glob("*.mcap")
    seen = {}
    with open(path, "rb") as handle:
        for schema, channel, message, decoded in make_reader(handle, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/joint_states", "/effort_controller/commands"]):
            seen.setdefault(channel.topic, []).append(decoded)
    assert len(seen.get("/joint_states", [])) >= 100, {k: len(v) for k, v in seen.items()}
    assert list(seen["/joint_states"][-1].name) == ["shoulder", "elbow"]
    assert len(seen.get("/effort_controller/commands", [])) >= 100
    assert len(seen["/effort_controller/commands"][-1].data) == 2
