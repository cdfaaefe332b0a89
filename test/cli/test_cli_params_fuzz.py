"""Damaged params files never give a traceback: a clean run, or one ``error: ...`` line and a
non-zero exit.

Seeded fuzz over every key of the shipped game params files (config/*.yaml with a game):
one key per case is replaced by a string, null, NaN, +inf, -inf, a huge integer, a nested
list or an empty list, or deleted. Each case runs the CLI's entry in-process
(``nash_cl_ros.__main__.main(["simulate", ...])``), so 300+ cases take seconds. The run's
duration is shortened in the file itself (not with --duration, which would hide damage to
run.duration).
"""
import contextlib
import copy
import io
import math
import random
import traceback
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
GAME_FILES = sorted(p for p in (ROOT / "config").glob("*.yaml") if "game:" in p.read_text())
CASES = 400
SEED = 20261215
DAMAGE = ("string", "null", "nan", "inf", "-inf", "huge", "nested", "empty", "delete")
VALUES = {
    "string": "1e3x", "null": None, "nan": math.nan, "inf": math.inf, "-inf": -math.inf,
    "huge": 10 ** 30, "nested": [[1.0, 2.0], [3.0]], "empty": [],
}


def key_paths(tree, prefix=()):
    """Every key of the tree (sections and leaves) as a path of keys."""
    for key, value in tree.items():
        yield prefix + (key,)
        if isinstance(value, dict):
            yield from key_paths(value, prefix + (key,))


def shortened(path: Path, duration: float = 0.01) -> dict:
    document = yaml.safe_load(path.read_text())
    document["/**"]["ros__parameters"]["run"]["duration"] = duration
    return document


def damaged(document: dict, key_path: tuple, kind: str) -> dict:
    out = copy.deepcopy(document)
    parent = out
    for key in key_path[:-1]:
        parent = parent[key]
    if kind == "delete":
        del parent[key_path[-1]]
    else:
        parent[key_path[-1]] = VALUES[kind]
    return out


def all_cases():
    cases = []
    for path in GAME_FILES:
        document = shortened(path)
        for key_path in key_paths(document):
            if len(key_path) < 3:  # the node sections themselves: "/**", "ros__parameters"
                continue
            for kind in DAMAGE:
                cases.append((path.name, key_path, kind))
    return cases


def run_cli(argv) -> tuple[int, str, str]:
    from nash_cl_ros.__main__ import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:  # noqa: BLE001 - a traceback is what this test looks for
            return -1, out.getvalue(), traceback.format_exc()
    return code, out.getvalue(), err.getvalue()


def check(code, stderr) -> str:
    """'' for an accepted outcome, else what was wrong."""
    if code == -1 or "Traceback" in stderr:
        return "traceback: " + stderr.strip().splitlines()[-1]
    lines = [line for line in stderr.splitlines() if line.strip() and not line.startswith("warning: ")]
    if code == 0:
        return "" if not lines else f"exit 0 with stderr {lines}"
    if code == 1 and len(lines) == 1 and lines[0].startswith("simulate: DIVERGED: diverged at t = "):
        return ""  # a run that diverged: an outcome, said in one line (core.runs.divergence)
    if code == 1 and len(lines) == 1 and lines[0].startswith("simulate: NO LEARNING: "):
        return ""  # no weight moved (10 ms: an identifier's first window is not over): an outcome in one line
    if len(lines) != 1 or not lines[0].startswith("error: "):
        return f"exit {code} with stderr {lines}"
    return ""


def test_the_shipped_files_run_cleanly(tmp_path):
    for path in GAME_FILES:
        target = tmp_path / path.name
        # Past the first window of the identifiers (50 ms on the arm), whose first pair starts
        # the learning (before it theta_hat = 0 and every rate is zero); with identify_inputs
        # past the excitation (2 s on the arm), before which the critics wait for the g_i's model.
        document = shortened(path, 0.1)
        if "identify_inputs: true" in path.read_text():
            document = shortened(path, 2.2)
        target.write_text(yaml.safe_dump(document))
        code, _, err = run_cli(["simulate", "--config", str(target)])
        assert code == 0, (path.name, err)


@pytest.mark.slow
def test_damaged_params_files_give_one_error_line_never_a_traceback(tmp_path):
    cases = all_cases()
    assert len(cases) >= CASES
    chosen = random.Random(SEED).sample(cases, CASES)
    failures, outcomes = [], {"ran": 0, "refused": 0}
    documents = {p.name: shortened(p) for p in GAME_FILES}
    for index, (name, key_path, kind) in enumerate(chosen):
        target = tmp_path / f"case_{index}.yaml"
        target.write_text(yaml.safe_dump(damaged(documents[name], key_path, kind)))
        code, _, err = run_cli(["simulate", "--config", str(target)])
        problem = check(code, err)
        if problem:
            failures.append(f"{name} {'.'.join(map(str, key_path[2:]))} <- {kind}: {problem}")
        else:
            outcomes["ran" if code == 0 else "refused"] += 1
    print(f"{CASES} cases: {outcomes}")
    assert not failures, f"{len(failures)} of {CASES} cases:\n" + "\n".join(failures)


NODE_CASES = [  # (node, key path under the file's sections, damage): one per kind of failure
    ("plant", ("/**", "ros__parameters", "run", "time_step"), "nested"),  # refused by rcl's YAML parser
    ("plant", ("/**", "ros__parameters", "game", "state_dim"), "null"),
    ("plant", ("/**", "ros__parameters", "game", "input_dims"), "huge"),
    ("plant", ("/**", "ros__parameters", "run", "duration"), "delete"),
    ("player", ("/**/player_1", "ros__parameters", "learner", "eta_c1"), "string"),
]


@pytest.mark.parametrize("node,key_path,kind", NODE_CASES, ids=lambda v: v if isinstance(v, str) else ".".join(v[2:]))
def test_a_node_refuses_a_damaged_file_with_exit_2_and_one_fatal_line(tmp_path, node, key_path, kind, ros_domain):
    import os
    import subprocess

    from ament_index_python.packages import get_package_prefix

    def executable(name):
        return os.path.join(get_package_prefix("nash_cl_ros"), "lib", "nash_cl_ros", name)

    document = shortened(ROOT / "config" / "two_player.yaml")
    target = tmp_path / "damaged.yaml"
    target.write_text(yaml.safe_dump(damaged(document, key_path, kind)))
    args = [executable(node), "--ros-args", "-r", "__ns:=/nash_cl_fuzz", "--params-file", str(target)]
    if node == "player":
        args += ["-r", "__node:=player_1", "-p", "player_index:=1"]
    result = subprocess.run(args, capture_output=True, text=True, timeout=120)
    lines = [line for line in (result.stdout + result.stderr).splitlines() if line.strip()]
    assert result.returncode == 2, lines
    assert len(lines) == 1 and lines[0].startswith("[FATAL]") and "Traceback" not in lines[0], lines


def test_a_game_without_a_reference_runs_with_a_one_line_warning(tmp_path):
    """An unstable mode no input reaches: no feedback-Nash reference, so no ideal weights."""
    document = shortened(ROOT / "config" / "three_player_lq.yaml")
    game = document["/**"]["ros__parameters"]["game"]
    game["A"] = [1.0, 0, 0, 0, -1.0, 0, 0, 0, -1.0]
    game["player_1"]["B"] = [0.0, 1.0, 0.0]
    target = tmp_path / "uncontrollable.yaml"
    target.write_text(yaml.safe_dump(document))
    code, out, err = run_cli(["simulate", "--config", str(target)])
    assert code == 0, err
    # (the shortened run may also say that it had not settled: a line of its own)
    lines = [line for line in err.splitlines() if line.strip() and "had not settled" not in line]
    assert len(lines) == 1 and lines[0].startswith("warning: no ideal weights for three_player_lq: game.A:"), lines
