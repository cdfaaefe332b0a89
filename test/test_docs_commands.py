"""Every fenced ``bash`` block of README.md and docs/*.md still runs, so the docs cannot drift from
the code.

Each block's commands run in order, as written, from the repository root:
``python -m nash_cl_ros ...`` in-process through ``nash_cl_ros.__main__.main`` (``replay`` and
``bench`` as a process: they start rclpy), ``scripts/*.sh`` as a process on the test's own
ROS_DOMAIN_ID with localhost discovery (a block that starts nodes is marked ``graph``). Every command must exit 0. Paths under ``runs/`` (and the
README picture ``docs/report.png``) are written to a temporary directory shared by all blocks, and a
``run_game.sh`` without ``--out`` records there too.

A comment line ``<!-- docs-test: MODE REASON -->`` just before a block changes how it is checked:
``short`` runs every command with ``--duration 0.5`` added; ``parse`` checks the arguments with the
command's own parser without running it (``python -m nash_cl_ros`` and ``run_game.sh`` in-process,
a node script with ``--help`` added); ``skip`` does not run the block and reports REASON. A block
that another test already runs is ``parse``, its reason naming that test file (which must exist).
"""
from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MODES = ("run", "short", "parse", "skip")
MARKER = re.compile(r"^<!--\s*docs-test:\s*(\S+)\s*(.*?)\s*-->$")
FENCE = re.compile(r"^```(bash|sh|shell)\s*$")
SHORT_DURATION = "0.5"
# Written elsewhere when the docs are checked, so that the committed files stay as they are.
OUTPUT_REWRITES = {"docs/report.png": "report.png"}
# python -m nash_cl_ros commands that start rclpy: run as a process, not inside the test's interpreter.
AS_PROCESS = ("replay", "bench")
# Blocks of a whole game or more, over 10 s on a quiet machine: marked slow.
SLOW_BLOCKS = ("README.md:72", "README.md:113")
# Of those, the ones that start DDS participants (``bench core`` and ``bench sweep`` do not).
STARTS_DDS = (("replay",), ("bench", "graph"), ("bench", "recorder"), ("bench", "messages"))
SUBPROCESS_TIMEOUT_S = 300
# Pages whose blocks are reported as skipped, with the reason.
PAGES_NOT_RUN: dict = {}  # page -> why none of its blocks runs (a marker per block is better)


@dataclass(frozen=True)
class Block:
    page: Path
    line: int  # of the opening fence, 1-based
    mode: str
    reason: str
    commands: tuple  # each an argv list

    @property
    def name(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def _commands(lines: list[str]) -> tuple:
    """The commands of a block's lines: comments dropped, backslash continuations joined."""
    commands, pending = [], ""
    for line in lines:
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        argv = shlex.split(pending + line, comments=True)
        pending = ""
        if argv:
            commands.append(tuple(argv))
    return tuple(commands)


def extract_blocks(page: Path) -> list[Block]:
    lines = page.read_text().splitlines()
    blocks, i = [], 0
    while i < len(lines):
        if FENCE.match(lines[i].strip()):
            start = i
            previous = next((lines[j].strip() for j in range(i - 1, -1, -1) if lines[j].strip()), "")
            marker = MARKER.match(previous)
            mode, reason = (marker.group(1), marker.group(2)) if marker else ("run", "")
            not_run = PAGES_NOT_RUN.get(str(page.relative_to(ROOT)))
            if not_run:
                mode, reason = "skip", not_run
            body = []
            i += 1
            while i < len(lines) and lines[i].strip() != "```":
                body.append(lines[i])
                i += 1
            blocks.append(Block(page, start + 1, mode, reason, _commands(body)))
        i += 1
    return blocks


BLOCKS = [block for page in PAGES for block in extract_blocks(page)]


def starts_dds(block: Block) -> bool:
    """Whether checking the block starts ROS 2 nodes: a script run as a process (not for --help)
    or a ``python -m nash_cl_ros`` command of STARTS_DDS; parsed and skipped blocks start none."""
    if block.mode not in ("run", "short"):
        return False
    for argv in block.commands:
        if argv[:3] == ("python", "-m", "nash_cl_ros") and any(argv[3:3 + len(c)] == c for c in STARTS_DDS):
            return True
        if argv[0].startswith("scripts/") and argv[0].endswith(".sh") and "--help" not in argv:
            return True
    return False


def test_the_docs_have_commands_and_every_marker_is_well_formed():
    assert len(BLOCKS) >= 15, [b.name for b in BLOCKS]
    for block in BLOCKS:
        assert block.mode in MODES, f"{block.name}: docs-test mode {block.mode!r}, expected one of {MODES}"
        assert block.commands, f"{block.name}: a bash block without a command"
        if block.mode in ("skip", "parse", "short"):
            assert block.reason, f"{block.name}: docs-test {block.mode} needs a reason"
    for page in PAGES:  # a marker that is not right before a block would silently do nothing
        lines = [line.strip() for line in page.read_text().splitlines() if line.strip()]
        for k, line in enumerate(lines):
            if line.startswith("<!-- docs-test"):
                assert MARKER.match(line) and k + 1 < len(lines) and FENCE.match(lines[k + 1]), \
                    f"{page.name}: a docs-test marker not followed by a bash block: {line}"


def test_the_slow_blocks_are_blocks():
    """SLOW_BLOCKS names blocks by their line: an edit above one moves it."""
    names = {block.name for block in BLOCKS}
    assert set(SLOW_BLOCKS) <= names, sorted(set(SLOW_BLOCKS) - names)


def test_the_tests_a_reason_names_exist():
    """A block parsed because another test runs its command names that test: a renamed or removed
    test file would leave the command unchecked."""
    for block in BLOCKS:
        for named in re.findall(r"test/[\w/]+\.py", block.reason):
            assert (ROOT / named).is_file(), f"{block.name}: the reason names {named}, which does not exist"


def run_by_a_named_test(block: Block, argv: tuple) -> bool:
    """Whether a test file the block's reason names runs this command: it spells the script's
    name (``"run_game.sh"``) or the command's words (``"bench", "messages"``) as its arguments."""
    if argv[0].startswith("scripts/"):
        words = f'"{Path(argv[0]).name}"'
    elif argv[:3] == ("python", "-m", "nash_cl_ros"):
        words = ", ".join(f'"{w}"' for w in argv[3:5] if not w.startswith("-"))
    else:
        return False
    named = [ROOT / n for n in re.findall(r"test/[\w/]+\.py", block.reason)]
    return any(path.is_file() and words in path.read_text() for path in named)


def test_most_commands_really_run():
    """Here (run, short) or, for a parsed block, in a test its reason names."""
    ran = sum(len(b.commands) for b in BLOCKS if b.mode in ("run", "short"))
    ran += sum(run_by_a_named_test(b, argv) for b in BLOCKS if b.mode == "parse" for argv in b.commands)
    total = sum(len(b.commands) for b in BLOCKS)
    assert ran >= 0.6 * total, f"only {ran} of {total} documented commands are run"


def test_no_two_blocks_record_into_the_same_directory():
    outs = [argv[k + 1] for b in BLOCKS if b.mode in ("run", "short") for argv in b.commands
            for k, arg in enumerate(argv[:-1]) if arg == "--out"]
    assert len(outs) == len(set(outs)), outs


@pytest.fixture(scope="session")
def scratch(tmp_path_factory):
    """The blocks' runs/ (made here: with -m "not graph" the block that records first is not run)."""
    directory = tmp_path_factory.mktemp("docs_commands")
    (directory / "runs").mkdir()
    return directory


def _rewrite(arg: str, scratch: Path) -> str:
    if arg in OUTPUT_REWRITES:
        return str(scratch / OUTPUT_REWRITES[arg])
    if arg.startswith("runs/"):
        return str(scratch / arg)
    return arg


def _run_in_process(function, argv: list) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        try:
            code = function(argv)
        except SystemExit as exc:  # argparse: --help (0) or a bad argument (2)
            code = exc.code if isinstance(exc.code, int) else 1
    return int(code or 0), out.getvalue()


def _run_process(argv: list) -> tuple[int, str]:
    result = subprocess.run(argv, cwd=ROOT, env=dict(os.environ), capture_output=True, text=True,
                            timeout=SUBPROCESS_TIMEOUT_S, stdin=subprocess.DEVNULL)
    return result.returncode, result.stdout + result.stderr


def _parse_only(argv: list, monkeypatch) -> tuple[int, str]:
    """The command's own argument parser, nothing run."""
    if argv[:3] == ["python", "-m", "nash_cl_ros"]:
        from nash_cl_ros import __main__ as cli

        monkeypatch.setattr(cli, "_run", lambda *arguments: 0)
        return _run_in_process(cli.main, argv[3:])
    if argv[0] == "scripts/run_game.sh":
        from nash_cl_ros.launch import run_game

        monkeypatch.setattr(run_game, "run", lambda args: 0)
        return _run_in_process(run_game.main, argv[1:])
    if argv[0].startswith("scripts/") and argv[0].endswith(".sh"):
        code, output = _run_process(["bash", *argv, "--help"])
        if code == 0 and "usage:" not in output.lower():
            return 1, "no usage text:\n" + output
        return code, output
    raise AssertionError(f"cannot parse {shlex.join(argv)}: mark the block skip with a reason")


def _run(argv: list, scratch: Path, serial: int) -> tuple[int, str]:
    if argv[:3] == ["python", "-m", "nash_cl_ros"]:
        if len(argv) > 3 and argv[3] in AS_PROCESS:
            return _run_process([sys.executable, *argv[1:]])
        from nash_cl_ros.__main__ import main

        return _run_in_process(main, argv[3:])
    if argv[0].startswith("scripts/") and argv[0].endswith(".sh"):
        if argv[0] == "scripts/run_game.sh" and "--out" not in argv and "--help" not in argv:
            argv = [*argv, "--out", str(scratch / "runs" / f"default_{serial}")]
        return _run_process(["bash", *argv])
    raise AssertionError(f"{shlex.join(argv)}: not a project command; mark the block skip with a reason")


def runs_realtime(block: Block) -> bool:
    """A block that runs a realtime graph: its run keeps wall-clock deadlines, so it goes with the
    realtime tests, which have the machine to themselves (scripts/test.sh)."""
    return block.mode != "parse" and any(
        a == "--mode" and b == "realtime" for command in block.commands for a, b in zip(command, command[1:]))


@pytest.mark.parametrize("block", [pytest.param(b, id=b.name, marks=[pytest.mark.graph] * starts_dds(b) + [pytest.mark.slow] * (b.name in SLOW_BLOCKS)
                                                + [pytest.mark.realtime] * runs_realtime(b))
                                   for b in BLOCKS])
def test_documented_commands_run(block, scratch, monkeypatch, request):
    if block.mode == "skip":
        pytest.skip(f"{block.name}: {block.reason}")
    if starts_dds(block):
        request.getfixturevalue("ros_domain")  # the nodes on a domain of their own
    monkeypatch.chdir(ROOT)
    for serial, written in enumerate(block.commands):
        argv = [_rewrite(arg, scratch) for arg in written]
        if block.mode == "short":
            argv += ["--duration", SHORT_DURATION]
        if block.mode == "parse":
            code, output = _parse_only(argv, monkeypatch)
        else:
            code, output = _run(argv, scratch, block.line * 100 + serial)
        assert code == 0, f"{block.name}: `{shlex.join(written)}` exited {code}:\n{output[-3000:]}"
