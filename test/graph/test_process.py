"""graph.process, the one node runner: every executable refuses a bad params file the same way,
and several game nodes hosted in one process play the simulator's game, stop together on
Ctrl-C and end together, naming the node, when one fails."""
import re
import signal
import subprocess

import numpy as np
import pytest
import yaml

from support.graph_nodes import CONFIG, DEADLINE, NAMESPACE, Probe, executable

EXECUTABLES = ("plant", "player", "coordinator", "recorder", "replay", "mujoco_robot", "robot_bridge")
FATAL = r"\[FATAL\] \[[0-9.]+\] \[{name}\]: "


@pytest.mark.parametrize("exe", EXECUTABLES)
def test_a_params_file_rcl_cannot_parse_is_one_fatal_line_and_exit_2(ros_domain, tmp_path, exe):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    game: {name: [unclosed\n")  # a YAML syntax error
    result = subprocess.run([executable(exe), "--ros-args", "-r", f"__ns:={NAMESPACE}", "--params-file", str(bad)],
                            capture_output=True, text=True, timeout=DEADLINE)
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    assert result.returncode == 2, lines
    assert len(lines) == 1, lines  # rcl's own "[ERROR] [rcl]: Failed to parse ..." is held back
    assert re.match(FATAL.format(name=exe) + r"bad params file: Couldn't parse params file: '--params-file "
                    + re.escape(str(bad)), lines[0]), lines[0]


def _host(tmp_path, words, *options, config=CONFIG):
    """One host process of the game nodes ``words``; its output in a file."""
    log = open(tmp_path / f"host-{'-'.join(words).replace(':', '')}.log", "wb")
    process = subprocess.Popen([executable("host"), *words, "--namespace", NAMESPACE, *options,
                                "--ros-args", "--params-file", str(config)], stdout=log, stderr=subprocess.STDOUT)
    process.log = log
    return process


def _output(process) -> str:
    process.log.flush()
    return open(process.log.name, errors="replace").read()


def _wait(process, timeout=DEADLINE) -> int:
    try:
        return process.wait(timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        raise AssertionError(f"the host did not exit within {timeout} s:\n{_output(process)}") from None


@pytest.mark.parametrize("split", [
    [["plant", "coordinator", "player:1", "player:2"]],  # the whole game in one process
    [["plant", "coordinator"], ["player:2", "player:1"]],  # two processes of two nodes each
], ids=["one_process", "two_processes"])
def test_hosted_nodes_play_the_simulators_lockstep_game_bit_for_bit(ros_context, tmp_path, split):
    from nash_cl_ros.core.config.sections import load_params_file
    from nash_cl_ros.core.runs.simulator import Simulator

    duration, steps = 0.2, 200
    # The plant waits for the probe's state subscription (--extra-subscribers 1), made once the
    # probe has matched both players' diagnostics: the players may sit in another process,
    # which the probe can discover later than the plant's.
    probe = Probe(ros_context, states=False)
    hosts = [_host(tmp_path, words, "--duration", str(duration), "--extra-subscribers", "1") for words in split]
    try:
        probe.until(lambda: probe.diagnostics_subscription.get_publisher_count() == 2, what="both players' diagnostics")
        probe.take_states()
        probe.until(lambda: all(any(d.final for d in probe.diagnostics.get(i, [])) for i in (1, 2))
                    and any(s.step == steps for s in probe.states), what="both players' final diagnostics")
        for host in hosts:
            assert _wait(host) == 0, _output(host)
    finally:
        for host in hosts:
            if host.poll() is None:
                host.kill()
        probe.close()
    trajectory = Simulator(load_params_file(CONFIG, {"duration": duration, "integrator": "euler"})).run()
    assert trajectory.steps == steps
    last = next(s for s in probe.states if s.step == steps)
    assert np.array_equal(np.asarray(last.x), trajectory.final_state), (list(last.x), trajectory.final_state)
    for i in (1, 2):
        final = next(d for d in probe.diagnostics[i] if d.final)
        assert final.step == steps
        assert np.array_equal(np.asarray(final.critic_weights), trajectory.final_learner.critic[i - 1])
        assert np.array_equal(np.asarray(final.actor_weights), trajectory.final_learner.actor[i - 1])
    output = "".join(_output(host) for host in hosts)
    for name in ("plant", "coordinator", "player_1", "player_2"):  # each its own name in the shared namespace
        assert f"[nash_cl.{name}]: " in output, output


def test_ctrl_c_ends_every_hosted_node_cleanly(ros_context, tmp_path):
    """The plant waits for a subscriber that never comes; SIGINT once every node is up."""
    probe = Probe(ros_context)
    host = _host(tmp_path, ["plant", "coordinator", "player:1", "player:2"], "--extra-subscribers", "5")
    node = probe.node
    try:
        probe.until(lambda: node.count_publishers(f"{NAMESPACE}/state") == 1
                    and node.count_publishers(f"{NAMESPACE}/actor_weights") == 2
                    and node.count_publishers(f"{NAMESPACE}/status") == 1, what="the four hosted nodes")
        host.send_signal(signal.SIGINT)
        code = _wait(host)
        output = _output(host)
        assert code == 0, output
        assert "Traceback" not in output and "ERROR" not in output, output
        probe.until(lambda: node.count_publishers(f"{NAMESPACE}/state") == 0
                    and node.count_publishers(f"{NAMESPACE}/actor_weights") == 0, what="the nodes gone from the graph")
    finally:
        if host.poll() is None:
            host.kill()
        probe.close()


def test_a_refused_player_ends_the_process_with_exit_2_naming_it(ros_domain, tmp_path):
    document = yaml.safe_load(CONFIG.read_text())
    document["/**/player_2"]["ros__parameters"]["learner"]["eta_c1"] = -1.0
    config = tmp_path / "refused.yaml"
    config.write_text(yaml.safe_dump(document))
    host = _host(tmp_path, ["plant", "coordinator", "player:1", "player:2"], config=config)
    assert _wait(host) == 2
    fatal = [line for line in _output(host).splitlines() if "[FATAL]" in line]
    assert len(fatal) == 1, _output(host)
    assert re.match(FATAL.format(name=r"nash_cl\.player_2") + "bad parameter player_2.learner.eta_c1: must be positive",
                    fatal[0]), fatal[0]


def test_a_node_that_gives_up_ends_all_and_the_process_names_it(ros_domain, tmp_path):
    """Player 2 never comes: the first node whose peer wait runs out (exit 3) ends the others."""
    host = _host(tmp_path, ["plant", "coordinator", "player:1"], "--peer-timeout", "1")
    assert _wait(host) == 3, _output(host)
    named = re.findall(r"\[nash_cl\.(\w+)\]: (\w+) ended with exit code 3; the process stops its other 2 node\(s\)",
                       _output(host))
    assert len(named) == 1 and named[0][0] == named[0][1] and named[0][0] in ("plant", "coordinator", "player_1"), \
        _output(host)


def test_a_recorder_that_cannot_make_its_directory_says_so_in_one_line(ros_domain, tmp_path):
    blocked = tmp_path / "a_file"
    blocked.write_text("")  # a file where a parent directory should be
    result = subprocess.run([executable("recorder"), "--out", str(blocked / "run"), "--ros-args", "--params-file",
                             str(CONFIG)], capture_output=True, text=True, timeout=DEADLINE)
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    assert result.returncode == 2 and len(lines) == 1, lines
    assert re.match(FATAL.format(name="recorder") + "recording: output_dir " + re.escape(str(blocked / "run")), lines[0]), \
        lines[0]
