"""graph/run_options.py and graph/dds.py's discovery: the words a node script and run_game share."""
import re
import subprocess

import pytest

from nash_cl_ros.graph import dds
from nash_cl_ros.graph.run_options import RunOptions, parse_node_argv

from support.graph_nodes import CONFIG, ROOT, executable


def _params(argv):
    """{name: value} of the -p arguments, in order (a later one wins, as in rcl)."""
    found = {}
    for flag, value in zip(argv, argv[1:]):
        if flag == "-p":
            name, _, text = value.partition(":=")
            found[name] = text
    return found


def test_options_become_ros_arguments_after_the_params_file():
    argv, options = parse_node_argv(
        ["plant", "--ros-args", "--params-file", "game.yaml", "--", "--duration", "2", "--mode", "realtime",
         "--control-rate", "100", "--record", "--extra-subscribers", "2", "--peer-timeout", "7"], "plant")
    assert argv[:2] == ["plant", "--ros-args"] and argv[-1] == "--"
    assert argv.index("--params-file") < argv.index("run.duration:=2.0")
    assert _params(argv) == {"run.duration": "2.0", "run.mode": "realtime", "run.control_rate": "100.0",
                             "peer_timeout": "7.0", "record": "true", "extra_subscribers": "2"}
    assert options.run_overrides() == {"duration": 2.0, "mode": "realtime", "control_rate": 100.0}


def test_each_node_gets_only_the_parameters_it_declares():
    words = ["--duration", "2", "--record", "--extra-subscribers", "1", "--peer-timeout", "5"]
    assert set(_params(parse_node_argv(["x", *words], "player")[0])) == {"run.duration", "peer_timeout"}
    assert set(_params(parse_node_argv(["x", *words], "recorder")[0])) == {"run.duration"}
    # The bridge and the simulated robot read run.mode (and the robot run.initial_state).
    assert set(_params(parse_node_argv(["x", *words], "robot_bridge")[0])) == {"run.duration"}
    assert set(_params(parse_node_argv(["x", *words], "mujoco_robot")[0])) == {"run.duration"}


def test_a_sample_period_reaches_every_node_that_samples_or_learns():
    words = ["--sample-period", "0.02"]
    for executable_name in ("plant", "player", "coordinator", "recorder", "robot_bridge", "mujoco_robot"):
        assert _params(parse_node_argv(["x", *words], executable_name)[0]) == {"run.sample_period": "0.02"}
    assert parse_node_argv(["x", *words], "plant")[1].run_overrides() == {"sample_period": 0.02}


def test_bare_ros_arguments_are_kept_in_order_and_win_over_the_params_file():
    argv, _ = parse_node_argv(["player", "--ros-args", "--params-file", "f.yaml", "--", "-r", "__node:=player_2",
                               "-p", "player_index:=2", "--duration", "3"], "player")
    ros = argv[2:-1]
    assert ros.index("--params-file") < ros.index("__node:=player_2") < ros.index("run.duration:=3.0")


def test_namespace_option_comes_first_and_a_remap_alone_is_kept():
    argv, options = parse_node_argv(["plant", "--namespace", "game_b/", "-r", "__ns:=/other"], "plant")
    assert argv[2:4] == ["-r", "__ns:=/game_b"]  # rcl takes the first matching remap
    assert options.resolved_namespace() == "/game_b"
    argv, options = parse_node_argv(["plant", "-r", "__ns:=/other"], "plant")
    assert "__ns:=/game_b" not in argv and options.resolved_namespace() == "/other"
    assert parse_node_argv(["plant"], "plant")[1].resolved_namespace() == "/nash_cl"


def test_to_argv_round_trips():
    options = RunOptions(duration=2.0, mode="realtime", namespace="/g", hosts="subnet", record=False, peer_timeout=9.0,
                         extra_subscribers=1)
    again = parse_node_argv(["plant", *options.to_argv()], "plant")[1]
    for name in ("duration", "mode", "namespace", "hosts", "record", "peer_timeout", "extra_subscribers"):
        assert getattr(again, name) == getattr(options, name), name


@pytest.mark.parametrize("words, wrong", [
    (["--duration", "-1"], "--duration"),
    (["--duration", "soon"], "--duration"),
    (["--hosts", "internet"], "--hosts"),
    (["--mode", "fast"], "--mode"),
])
def test_a_bad_option_is_refused_by_name(words, wrong, capsys):
    with pytest.raises(SystemExit) as exit_info:
        parse_node_argv(["plant", *words], "plant")
    assert exit_info.value.code == 2
    assert wrong in capsys.readouterr().err


def test_hosts_sets_the_discovery_range_unless_the_user_did():
    environ = {}
    assert dds.use_discovery("local", environ).startswith("discovery LOCALHOST (--hosts local), ROS_DOMAIN_ID 0")
    assert environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    environ = {"ROS_DOMAIN_ID": "7"}
    assert dds.use_discovery("subnet", environ) == "discovery SUBNET (--hosts subnet), ROS_DOMAIN_ID 7"
    environ = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": "10.0.0.2"}
    text = dds.use_discovery("local", environ)
    assert environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"  # the user's variable wins
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE wins over --hosts local" in text and "ROS_STATIC_PEERS 10.0.0.2" in text
    assert "--hosts subnet" in dds.discovery_hint({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})


def test_a_node_alone_says_what_it_waits_for_and_gives_up(ros_domain, tmp_path):
    """A lockstep plant with no players (who take the state: the two players and, with
    --record, the recorder; not the coordinator): a warning naming the subscribers it waits for and the
    discovery it uses, then exit 3 at --peer-timeout with the same words."""
    result = subprocess.run(
        [executable("plant"), "--ros-args", "-r", "__ns:=/lonely", "--params-file", str(CONFIG),
         "-p", "peer_report_period:=0.5", "--", "--peer-timeout", "2", "--record"],
        capture_output=True, text=True, timeout=60)
    out = result.stdout + result.stderr
    assert result.returncode == 3, out
    assert re.search(r"WARN.*waiting \d+ s for 3 subscribers of /lonely/state, 0 matched "
                     r"\(not seen: player_1, player_2, recorder\)", out), out
    assert "discovery LOCALHOST, ROS_DOMAIN_ID" in out and "--hosts subnet" in out, out
    assert "gave up after 2 s (peer_timeout) waiting for 3 subscribers of /lonely/state" in out, out


def test_a_player_alone_names_the_plant_and_the_coordinator(ros_domain):
    result = subprocess.run(
        [str(ROOT / "scripts" / "player.sh"), "1", str(CONFIG), "--peer-timeout", "2", "--namespace", "/alone",
         "-p", "peer_report_period:=0.5"],
        capture_output=True, text=True, timeout=60)
    out = result.stdout + result.stderr
    assert result.returncode == 3, out
    assert re.search(r"WARN.*player_1\]: waiting [0-9] s for the first state", out), out  # after 0.5 s, not 5
    assert "the first state on /alone/state" in out and "the first actor weights bundle on /alone/actor_weights_bundle" in out
