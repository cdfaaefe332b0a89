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
