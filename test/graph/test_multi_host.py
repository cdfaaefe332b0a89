"""Players on separate machines: three "hosts" (network namespaces joined by a bridge, real UDP
between them, support/netns.py), host A with the plant, the coordinator and the recorder, B with
player 1, C with player 2. Every node is started with the node scripts (or run_game.sh --nodes on
host A) and the shared run options, discovery by --hosts subnet. Skipped, with the reason, where
namespaces cannot be made. Every process is bounded in time, the namespaces are removed whatever
happens; what the graph did is read back from the recording and run_game's --json.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest

from support.graph_nodes import CONFIG, ROOT
from support.netns import Hosts, wait_exit

SCRIPTS = ROOT / "scripts"
REASON = Hosts.unavailable()
pytestmark = pytest.mark.skipif(REASON is not None, reason=f"multi-host tests need network namespaces: {REASON}")
RUN_LIMIT = 180.0  # s for any one run on a loaded machine
H = 0.001  # the default game's time step


@pytest.fixture
def hosts(ros_domain):
    made = Hosts(["a", "b", "c"])
    try:
        yield made
    finally:
        made.close()


def _env():
    """The tests' environment without their LOCALHOST discovery: --hosts subnet decides."""
    env = dict(os.environ)
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
    env["NASH_CL_TIMELINE"] = "1"
    return env


def _simulated(duration: float, mode="lockstep"):
    from nash_cl_ros.core.config.sections import load_params_file
    from nash_cl_ros.core.runs.simulator import Simulator

    config = load_params_file(CONFIG, {"duration": duration, "mode": mode, "integrator": "euler"})
    return config, Simulator(config).run()


def _recording(directory):
    from nash_cl_ros.recording.load import load_recording

    return load_recording(directory)


def _final(recording, player: int) -> dict:
    diagnostics = recording.diagnostics[player]
    return diagnostics[max(diagnostics)]


def _unbounded(tmp_path):
    """The default game with its divergence bounds out of the way: a cut or killed player's held
    control may let the open-loop unstable plant leave them (core.runs.divergence), and what the
    realtime tests here measure is the graph's behaviour, not the learning."""
    import yaml

    document = yaml.safe_load(CONFIG.read_text())
    document["/**"]["ros__parameters"]["run"].update(state_bound=1e300, weight_bound=1e300)
    path = tmp_path / "two_player_unbounded.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


def _players(hosts, words, tmp_path, env, prefix="player", config=CONFIG):
    return {i: hosts.start("bc"[i - 1], [str(SCRIPTS / "player.sh"), str(i), str(config), *words],
                           tmp_path / f"{prefix}_{i}.log", env) for i in (1, 2)}


def _log(process) -> str:
    return process.log_path.read_text(errors="replace")


def test_lockstep_across_three_hosts_equals_simulate(hosts, tmp_path):
    duration = 1.0
    words = ["--duration", str(duration), "--hosts", "subnet", "--peer-timeout", "120"]
    env = _env()
    out = tmp_path / "bag"
    recorder = hosts.start("a", [str(SCRIPTS / "recorder.sh"), str(CONFIG), "--out", str(out), *words], tmp_path / "recorder.log", env)
    coordinator = hosts.start("a", [str(SCRIPTS / "coordinator.sh"), str(CONFIG), *words], tmp_path / "coordinator.log", env)
    plant = hosts.start("a", [str(SCRIPTS / "plant.sh"), str(CONFIG), *words, "--record"], tmp_path / "plant.log", env)
    players = _players(hosts, words, tmp_path, env)
    for process in (plant, coordinator, *players.values()):
        code, _ = wait_exit(process, RUN_LIMIT)
        assert code == 0, _log(process)
    recorder.send_signal(signal.SIGINT)
    assert wait_exit(recorder, 60)[0] == 0, _log(recorder)
    for process in (plant, *players.values()):
        assert "discovery SUBNET (--hosts subnet)" in _log(process)

    config, reference = _simulated(duration)
    recording = _recording(out)
    steps = config.run.num_steps
    assert max(recording.states) == steps
    np.testing.assert_allclose(recording.states[steps][1], reference.final_state, rtol=0, atol=1e-9)
    for i in (1, 2):
        final = _final(recording, i)
        assert final["final"] and max(recording.diagnostics[i]) == steps
        np.testing.assert_allclose(final["critic"], reference.final_learner.critic[i - 1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(final["actor"], reference.final_learner.actor[i - 1], rtol=0, atol=1e-9)


def _run_game_on_a(hosts, words, tmp_path, env, config=CONFIG):
    """run_game.sh on host A with the plant, coordinator and recorder; returns (process, json path, bag)."""
    summary, bag = tmp_path / "summary.json", tmp_path / "bag"
    process = hosts.start("a", [str(SCRIPTS / "run_game.sh"), str(config), *words, "--nodes", "plant,coordinator,recorder",
                                "--out", str(bag), "--json", str(summary), "--timeout", str(RUN_LIMIT)],
                          tmp_path / "run_game.log", env)
    return process, summary, bag


def _wait_progress(process, predicate, what: str, timeout: float = RUN_LIMIT):
    """Wait until a progress line of run_game's log satisfies ``predicate``; returns the line."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in _log(process).splitlines():
            if predicate(line):
                return line
        if process.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f"run_game never showed {what}; log:\n{_log(process)[-4000:]}")


def _progress_time(line: str):
    match = re.match(r"t = +([0-9.]+) /", line)
    return float(match.group(1)) if match else None


@pytest.mark.slow
def test_lockstep_link_cut_stalls_resumes_and_equals_simulate(hosts, tmp_path):
    duration, cut_s = 2.0, 2.0  # the cut comes at t = 0.3 s: the game only needs to outlast it
    words = ["--duration", str(duration), "--hosts", "subnet"]
    env = _env()
    run_game, summary, bag = _run_game_on_a(hosts, words, tmp_path, env)
    players = _players(hosts, words, tmp_path, env)
    _wait_progress(run_game, lambda line: (_progress_time(line) or 0) >= 0.3, "the game running")
    hosts.cut("c")
    cut_at = time.time()
    time.sleep(cut_s)  # the length of the cut is the scenario, not a wait for something
    healed_at = time.time()
    hosts.heal("c")
    assert wait_exit(run_game, RUN_LIMIT)[0] == 0, _log(run_game)
    for process in players.values():
        assert wait_exit(process, 30)[0] == 0, _log(process)

    config, reference = _simulated(duration)
    result = json.loads(summary.read_text())
    recording = _recording(bag)
    steps = config.run.num_steps
    assert result["steps"] == steps and result["finished"]
    np.testing.assert_allclose(result["x_final"], reference.final_state, rtol=0, atol=1e-9)
    for i in (1, 2):
        row = result["players"][i - 1]
        np.testing.assert_allclose(row["critic_weights"], reference.final_learner.critic[i - 1], rtol=0, atol=1e-9)
        np.testing.assert_allclose(row["actor_weights"], reference.final_learner.actor[i - 1], rtol=0, atol=1e-9)
    # The stall: no state while the link was down (a second's margin at each end), and the
    # coordinator said player 2 was stale then.
    stamps = [_stamp(s) for s in recording.status]
    during = [s for s, t in zip(recording.status, stamps) if cut_at + 1.2 < t < healed_at]
    assert during and all(list(s.stale_players) == [2] for s in during), [(list(s.stale_players), s.step) for s in during]
    assert len({int(s.step) for s in during}) == 1  # stalled
    assert not any(list(s.stale_players) for s, t in zip(recording.status, stamps) if t < cut_at)


def _stamp(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


@pytest.mark.realtime
def test_realtime_link_cut_is_lost_messages_not_a_backlog(hosts, tmp_path):
    duration, rate, cut_s = 4.0, 100.0, 1.0
    words = ["--duration", str(duration), "--mode", "realtime", "--control-rate", str(rate), "--hosts", "subnet"]
    env, config = _env(), _unbounded(tmp_path)
    run_game, summary, bag = _run_game_on_a(hosts, words, tmp_path, env, config)
    players = _players(hosts, words, tmp_path, env, config=config)
    # Realtime: simulated time runs at rate * h of the wall clock (a step per tick).
    _wait_progress(run_game, lambda line: 1.0 * rate * H <= (_progress_time(line) or 0), "a second of the game")
    hosts.cut("c")
    time.sleep(cut_s)  # the scenario's cut
    hosts.heal("c")
    assert wait_exit(run_game, RUN_LIMIT)[0] == 0, _log(run_game)
    for process in players.values():
        assert wait_exit(process, 30)[0] == 0, _log(process)
    result = json.loads(summary.read_text())
    late, lost = result["late_steps"], result["lost_messages"]
    print(f"realtime cut of {cut_s:g} s at {rate:g} Hz: late steps {late}, lost messages {lost}")
    cut_ticks = cut_s * rate
    # Each tick of the cut is late; after the heal the newest state arrives at once, so no
    # more than a few control periods beyond the cut (a backlog made it about 2.5 cut lengths).
    assert late[1] <= cut_ticks + 30 + late[0], (late, lost)
    assert lost[1] >= 0.5 * cut_ticks, (late, lost)  # the states and bundles of the cut, counted
    # The reported weights are player 2's last: its final diagnostics, the ones it logged.
    recording = _recording(bag)
    final = _final(recording, 2)
    assert final["final"]
    np.testing.assert_array_equal(result["players"][1]["critic_weights"], final["critic"])
    steps = int(re.search(r"finished after (\d+) learning steps", _log(players[2])).group(1))
    assert max(recording.diagnostics[2]) == steps == result["learning_steps"][1]


@pytest.mark.slow
@pytest.mark.realtime
def test_realtime_player_killed_and_restarted_rejoins_and_all_exit_promptly(hosts, tmp_path):
    duration, rate = 10.0, 100.0  # time for a restarted player to be matched again on a loaded machine
    words = ["--duration", str(duration), "--mode", "realtime", "--control-rate", str(rate), "--hosts", "subnet"]
    env, config = _env(), _unbounded(tmp_path)
    run_game, summary, bag = _run_game_on_a(hosts, words, tmp_path, env, config)
    players = _players(hosts, words, tmp_path, env, config=config)
    _wait_progress(run_game, lambda line: 1.5 * rate * H <= (_progress_time(line) or 0), "1.5 s of the game")
    os.killpg(players[2].pid, signal.SIGKILL)
    players[2].wait(30)
    restarted = hosts.start("c", [str(SCRIPTS / "player.sh"), "2", str(config), *words], tmp_path / "player_2_again.log", env)
    code, _ = wait_exit(run_game, RUN_LIMIT)
    assert code == 0, _log(run_game)
    exits = {"player_1": wait_exit(players[1], 30), "player_2 (restarted)": wait_exit(restarted, 30)}
    assert all(code == 0 for code, _ in exits.values()), (_log(players[1]), _log(restarted))
    rejoined = re.search(r"rejoining from the checkpoint of step (\d+)", _log(restarted))
    assert rejoined and int(rejoined.group(1)) > 0, _log(restarted)

    recording = _recording(bag)
    finished = min(_stamp(s) for s in recording.status if s.state == "finished")
    # Host A's nodes: their exits in run_game's timeline (seconds from its command).
    timeline = re.search(r"run_game timeline: (.*)", _log(run_game)).group(1)
    marks = dict((name, float(value)) for name, value in re.findall(r"(\S+) ([+-][0-9.]+)", timeline))
    for node in ("plant", "coordinator"):  # seen by run_game, which polls its children every 10 ms
        exits[node] = (0, finished + marks[f"exit:{node}"] - marks["finished_seen"])
    # The recorder is stopped by run_game once the others have exited, and drains first.
    exits["recorder (stopped after the others)"] = (0, finished + marks["all_exited"] - marks["finished_seen"])
    late = {name: round(at - finished, 3) for name, (_, at) in exits.items()}
    print(f"exits after finished (s): {late}")
    assert all(delay <= 2.0 for delay in late.values()), late
    result = json.loads(summary.read_text())
    assert result["finished"] and result["learning_steps"][1] > int(rejoined.group(1))
