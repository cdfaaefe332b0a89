"""bench realtime: the game graphs in real time against the floor of a loop of the same shape.

For the plant graph (the default game) and the robot graph (config/robot_two_link_arm.yaml on
the simulated MuJoCo arm, run_robot's plan), at 200, 500 and 1000 Hz, in separate processes
and in one process (``--one-process``; the recorder is left out of both): the late fraction
where the deadline is (the plant's or bridge's count), the share of the asked rate the plant or
robot kept (a saturated process takes fewer ticks: fewer samples, not late ones), lost messages, the learning lag, and
the CPU per tick of every process (/proc/<pid>/stat over the middle of the run), as one table
beside the floor loop's (bench.floor_loop: the same rate, three processes or one) and the
graph's CPU per tick as a multiple of it. Then the recorded lockstep run of the default game
in one process (and in separate processes): wall seconds per simulated second.

Each run is the launcher as a user starts it (``python -m nash_cl_ros.launch``), on a domain
of its own, reading its ``--json``.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from . import floor_loop
from ..graph.supervisor import cpu_seconds

RATES = (200, 500, 1000)
ROBOT_CONFIG = "config/robot_two_link_arm.yaml"
DOMAIN_BASE = 160  # the domains of these runs: DOMAIN_BASE + a run's number (mod 60)
SAMPLE_PERIOD_S = 0.1  # CPU sampling of the node processes


def _root() -> Path:
    """The workspace (config/ beside it); the current directory when run from it."""
    here = Path.cwd()
    return here if (here / "config").is_dir() else Path(__file__).resolve().parents[5]


def _children(pid: int) -> list:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(p) for p in f.read().split()]
    except OSError:
        return []


def _node_name(pid: int) -> str | None:
    """The node (or host) a process runs, from its command line."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            words = [w.decode(errors="replace") for w in f.read().split(b"\0") if w]
    except OSError:
        return None
    if "nash_cl_ros.launch.host" in words:
        return "host"
    for word in words:
        if word.startswith("__node:="):
            return word.split(":=", 1)[1]
    for word in words[:3]:
        base = os.path.basename(word)
        if base in ("plant", "coordinator", "recorder", "robot_bridge", "mujoco_robot", "player"):
            return base
    return None


def _descendants(pid: int) -> list:
    found, todo = [], [pid]
    while todo:
        for child in _children(todo.pop()):
            found.append(child)
            todo.append(child)
    return found


def launch(args: list, seconds: float, run_number: int, timeout: float) -> tuple[dict | None, dict]:
    """One run of the launcher with ``args``; (its --json, {node: [(wall, CPU s), ...]})."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_BASE + run_number % 60), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cpu: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "summary.json"
        command = [sys.executable, "-m", "nash_cl_ros.launch", *args, "--quiet", "--json", str(out)]
        process = subprocess.Popen(command, cwd=_root(), env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                   text=True)
        deadline = time.monotonic() + timeout
        names = {}
        while process.poll() is None and time.monotonic() < deadline:
            now = time.monotonic()
            for pid in _descendants(process.pid):
                if names.get(pid) is None:  # (a process just forked still has the launcher's command line)
                    names[pid] = _node_name(pid)
                used = cpu_seconds(pid) if names[pid] else None
                if used is not None:
                    cpu.setdefault(names[pid], []).append((now, used))
            time.sleep(SAMPLE_PERIOD_S)  # the sampling period, not a wait for an event
        if process.poll() is None:
            process.terminate()
        output = process.communicate(timeout=30)[0]
        try:
            summary = json.loads(out.read_text())
        except (OSError, ValueError):
            print(f"  no result from {' '.join(args)}:\n{output[-1500:]}", file=sys.stderr)
            summary = None
    return summary, cpu


def cpu_per_tick(cpu: dict, seconds: float, tick_rate: float) -> dict:
    """Each process's CPU microseconds per tick over the middle of a run of ``seconds``: from 0.2 s
    before the first process's last sample back over 0.6 ``seconds`` (start-up and teardown out)."""
    cpu = {name: samples for name, samples in cpu.items() if name != "recorder" and len(samples) >= 2}
    if not cpu or tick_rate <= 0:
        return {}
    end = min(samples[-1][0] for samples in cpu.values()) - 0.2
    start = end - 0.6 * seconds
    result = {}
    for name, samples in cpu.items():
        inside = [(t, c) for t, c in samples if start <= t <= end]
        if len(inside) >= 2 and inside[-1][0] > inside[0][0]:
            (t0, c0), (t1, c1) = inside[0], inside[-1]
            result[name] = 1e6 * (c1 - c0) / (tick_rate * (t1 - t0))
    return result


def realtime_row(graph: str, rate: float, one_process: bool, seconds: float, run_number: int) -> dict:
    args = ([ROBOT_CONFIG, "--robot"] if graph == "robot" else ["config/two_player.yaml"])
    args += ["--mode", "realtime", "--control-rate", f"{rate:g}", "--duration", f"{seconds:g}", "--no-record"]
    if one_process:
        args.append("--one-process")
    summary, cpu = launch(args, seconds, run_number, timeout=60 + 3 * seconds)
    row = {"graph": graph, "rate": rate, "processes": "one" if one_process else "separate"}
    if summary is None or "late_samples" not in summary:
        return row
    late = summary["late_samples"]
    tick_rate = late["samples"] / seconds  # the ticks the plant or robot side really took
    per_node = cpu_per_tick(cpu, seconds, tick_rate)
    row.update(late=late["fraction"], samples=late["samples"], kept=summary["sample_rate"]["kept"],
               lost=sum(summary["lost_messages"]),
               lag=max(summary["learning_lag"]), latency_p99=max(x["p99"] for x in summary["latency"]),
               cpu=per_node, cpu_total=sum(per_node.values()))
    return row


def lockstep_wall(one_process: bool, duration: float, run_number: int) -> float | None:
    """Wall s per simulated s of a recorded lockstep run of the default game."""
    with tempfile.TemporaryDirectory() as tmp:
        args = ["config/two_player.yaml", "--duration", f"{duration:g}", "--out", str(Path(tmp) / "run")]
        if one_process:
            args.append("--one-process")
        summary, _ = launch(args, duration, run_number, timeout=120 + 5 * duration)
    if summary is None or not summary.get("t_final"):
        return None
    return summary["wall_time_s"] / summary["t_final"]


def _loadavg() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}, {os.cpu_count()} cores"


def run(args) -> int:
    quick = getattr(args, "quick", False)
    rates = (200,) if quick else RATES
    seconds = 2.0 if quick else 5.0
    print(f"realtime benchmark: the game graphs against the floor loop ({seconds:g} s runs, recorder left out); "
          f"{_loadavg()} at the start")
    print(f"{'graph':<6} {'processes':<9} {'Hz':>5} {'late %':>7} {'kept %':>7} {'lost':>5} {'lag s':>6} {'p99 ms':>7} "
          f"{'CPU us/tick':>11} {'floor':>6} {'x floor':>7}  per process (us/tick)")
    floors = {}
    number = 0
    for graph in ("plant", "robot"):
        for one_process in (False, True):
            for rate in rates:
                number += 1
                row = realtime_row(graph, rate, one_process, seconds, number)
                key = (rate, 1 if one_process else 3)
                if key not in floors:
                    floors[key] = floor_loop.measure(rate, seconds, key[1])["cpu_us_per_tick"]
                floor = floors[key]
                if "late" not in row:
                    print(f"{graph:<6} {row['processes']:<9} {rate:>5} no result", flush=True)
                    continue
                per_node = ", ".join(f"{name} {value:.0f}" for name, value in sorted(row["cpu"].items()))
                kept = "—" if row["kept"] is None else f"{100 * row['kept']:.1f}"
                print(f"{graph:<6} {row['processes']:<9} {rate:>5} {100 * row['late']:>7.2f} {kept:>7} {row['lost']:>5} "
                      f"{row['lag']:>6.3f} {1e3 * row['latency_p99']:>7.2f} {row['cpu_total']:>11.0f} {floor:>6.0f} "
                      f"{row['cpu_total'] / floor if floor else float('nan'):>7.2f}  {per_node}", flush=True)
    duration = 2.0 if quick else 10.0
    print(f"\nrecorded lockstep run of the default game, {duration:g} simulated s; {_loadavg()}")
    for one_process in (True, False):
        number += 1
        wall = lockstep_wall(one_process, duration, number)
        where = "one process (recorder apart)" if one_process else "separate processes"
        print(f"  {where}: " + ("no result" if wall is None else f"{wall:.2f} wall s per simulated s"), flush=True)
    return 0
