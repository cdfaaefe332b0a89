"""What a node says about its params file, as the README states it: a bad value is one
[FATAL] line in the stated format and exit code 2; a key no node uses is named in a warning."""
import re

import yaml

from support.graph_nodes import CONFIG, NodeProcess, Probe, ros_args


def test_a_bad_parameter_is_one_fatal_line_in_the_stated_format(ros_domain, tmp_path):
    params = yaml.safe_load(CONFIG.read_text())
    params["/**/player_1"]["ros__parameters"]["learner"]["eta_c1"] = -1.0
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(params))
    node = NodeProcess.player(1, tmp_path, config=bad)
    assert node.wait() == 2, node.output()
    lines = [line for line in node.output().splitlines() if line.strip()]
    # ROS's console format puts a timestamp between the severity and the logger name.
    pattern = r"\[FATAL\] \[[0-9.]+\] \[nash_cl\.player_1\]: (.*)"
    fatal = [line for line in lines if "[FATAL]" in line]
    assert len(fatal) == 1 and "Traceback" not in node.output(), node.output()
    match = re.fullmatch(pattern, fatal[0])
    assert match, fatal[0]
    assert match.group(1) == "bad parameter player_1.learner.eta_c1: must be positive, got -1.0", fatal[0]
    assert lines == fatal, f"more than the one line:\n{node.output()}"


def test_a_params_file_key_no_node_uses_is_named_in_a_warning(ros_context, tmp_path):
    params = yaml.safe_load(CONFIG.read_text())
    params["/**/coordinator"] = {"ros__parameters": {"stale_timout": 2.0}}  # a typo of stale_timeout
    typo = tmp_path / "typo.yaml"
    typo.write_text(yaml.safe_dump(params))
    probe = Probe(ros_context)
    node = NodeProcess("coordinator", ros_args(typo), tmp_path, "coordinator")
    try:
        probe.until(lambda: probe.status, what="the coordinator's status", processes=[node])
    finally:
        code = node.stop()
        probe.close()
    assert code == 0, node.output()
    warnings = [line for line in node.output().splitlines() if "[WARN]" in line]
    assert any("parameter 'stale_timout' from the params file is not used by this node" in line for line in warnings), node.output()
    assert not any("stale_timeout" in line or "run." in line or "game." in line for line in warnings), warnings


def _dotted(tree, prefix=""):
    for key, value in tree.items():
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            yield from _dotted(value, name)
        else:
            yield name


def test_a_player_declares_every_schema_key_with_the_schema_type_and_meaning(ros_context):
    """In-process: every key of the file and every key with a default is a declared ROS
    parameter, typed, described and ranged as the schema says."""
    from rcl_interfaces.msg import ParameterType
    from rclpy.node import Node

    from nash_cl_ros.core.config.schema import REQUIRED
    from nash_cl_ros.graph.params import RUNTIME_GAINS, _schema_keys, declare_game_config

    config = CONFIG.parent / "two_player_unknown_drift.yaml"
    document = yaml.safe_load(config.read_text())
    given = set(_dotted(document["/**"]["ros__parameters"])) | set(_dotted(document["/**/player_1"]["ros__parameters"]))
    node = Node("player_1", context=ros_context, cli_args=["--ros-args", "--params-file", str(config)])
    try:
        declare_game_config(node, 0)
        keys = [item for group in ("game", "run", "learner") for item in _schema_keys(group, 2)]
        expected = {full for full, key in keys if full in given or key.default not in (REQUIRED, None, ())}
        assert expected <= given | {full for full, _ in keys}
        assert {"learner.identifier.excitation.mode", "run.step_check", "learner.extrapolation.seed"} <= expected
        kinds = {"number": ParameterType.PARAMETER_DOUBLE, "numbers": ParameterType.PARAMETER_DOUBLE_ARRAY,
                 "integer": ParameterType.PARAMETER_INTEGER, "integers": ParameterType.PARAMETER_INTEGER_ARRAY,
                 "flag": ParameterType.PARAMETER_BOOL, "text": ParameterType.PARAMETER_STRING,
                 "choice": ParameterType.PARAMETER_STRING}
        for full, key in keys:
            if full not in expected:
                assert not node.has_parameter(full), full
                continue
            assert node.has_parameter(full), f"{full} is not declared"
            assert node.get_parameter(full).type_.value == kinds[key.kind], full
            descriptor = node.describe_parameter(full)
            assert descriptor.description == key.meaning and descriptor.read_only == (not key.live), full
            if key.kind == "number" and key.low is not None:
                assert descriptor.floating_point_range[0].from_value == key.low, full
        assert list(node.get_parameter("run.initial_state").value) == [1.0, 1.0]
        assert node.get_parameter("learner.identifier.stack_size").value == 30  # the schema's default
        assert set(RUNTIME_GAINS) == {"eta_c1", "eta_c2", "eta_a1", "eta_a2", "beta", "nu", "gamma_max"}
    finally:
        node.destroy_node()


def _mixed_list_file(tmp_path):
    text = CONFIG.read_text().replace("initial_state: [1.0, 1.0]", "initial_state: [1, -0.5]")
    assert "[1, -0.5]" in text
    path = tmp_path / "config.yaml"
    path.write_text(text)
    return path


def test_a_node_started_by_hand_on_a_mixed_list_says_in_one_line_how_to_write_it(ros_domain, tmp_path):
    node = NodeProcess("plant", ros_args(_mixed_list_file(tmp_path)), tmp_path, "plant")
    assert node.wait() == 2, node.output()
    lines = [line for line in node.output().splitlines() if line.strip()]
    assert len(lines) == 1, node.output()
    assert re.fullmatch(r"\[FATAL\] \[[0-9.]+\] \[plant\]: bad params file \S+config\.yaml: run\.initial_state: a list "
                        r"mixing integers and decimals; write every value with a decimal point, e\.g\. \[1\.0, -0\.5\]",
                        lines[0]), lines[0]


def test_run_game_hands_its_nodes_and_its_recording_the_normalised_copy(ros_domain, tmp_path):
    import subprocess

    from support.graph_nodes import ROOT
    from nash_cl_ros.recording.load import load_recording

    out = tmp_path / "run"
    result = subprocess.run(
        ["bash", str(ROOT / "scripts" / "run_game.sh"), str(_mixed_list_file(tmp_path)), "--duration", "0.05",
         "--out", str(out), "--timeout", "150"],
        cwd=tmp_path, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "critic" in result.stdout
    recording = load_recording(out)
    stored = yaml.safe_load(recording.params_text)
    assert stored["/**"]["ros__parameters"]["run"]["initial_state"] == [1.0, -0.5]
    assert all(type(v) is float for v in stored["/**"]["ros__parameters"]["run"]["initial_state"])
    assert recording.run_info["params_file"].endswith("params.yaml")
    assert recording.config().run.initial_state == (1.0, -0.5)
