"""bench graph: the node graph's speed over real DDS, beside the floor it cannot beat.

1. Loopback round trip between two rclpy processes (Float64MultiArray of 8, publish ->
   echo -> receive), median and p99: the cost of one exchange between processes.
2. Lockstep cycle (wall time per control step) for 2, 4 and 8 players: plant, coordinator
   and N player processes on a generated N-player LQ game; the plant reports its wall time
   from State 0 to the last state. Each is printed as a ratio to the round trip.
3. Realtime: the highest control rate (a ladder of rates) at which every player has under
   1 % late steps.
4. The default game as a user runs it (``python -m nash_cl_ros.launch``, recorder on),
   2 s and 6 s of simulated time alternating: the command's wall time, its ``startup_s``
   (command to the first state) and ``shutdown_s`` (last state to the last node's exit), and
   the wall time per simulated second from the difference of the two durations.

Each part runs on its own ROS_DOMAIN_ID with localhost discovery. Numbers, not a test.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from ..graph.supervisor import ChildProcess, installed_executable


def _domain(offset: int) -> str:
    # Away from the test fixtures' 1..100 so a concurrent test run is not disturbed.
    return str(150 + (os.getpid() + offset) % 80)


def round_trip(samples: int) -> tuple[float, float]:
    """Median and p99 round trip in microseconds (spin_once loop, as in the notes)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    env = dict(os.environ, ROS_DOMAIN_ID=_domain(0), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    echo = ChildProcess("echo", [sys.executable, "-m", "nash_cl_ros.bench.echo"], env=env)
    context = Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        node = Node("bench_ping", context=context)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        got = []
        pub = node.create_publisher(Float64MultiArray, "bench_ping", qos)
        node.create_subscription(Float64MultiArray, "bench_pong", got.append, qos)
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 60
        msg = Float64MultiArray(data=[float(i) for i in range(8)])
        while not got:  # until the echo is matched both ways
            if time.monotonic() > deadline:
                raise RuntimeError("the echo process never answered")
            pub.publish(msg)
            executor.spin_once(timeout_sec=0.1)
        times = []
        for i in range(samples + 50):
            got.clear()
            start = time.perf_counter()
            pub.publish(msg)
            while not got:
                executor.spin_once(timeout_sec=1.0)
            if i >= 50:  # warm-up
                times.append(time.perf_counter() - start)
        executor.remove_node(node)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        echo.stop(first=signal.SIGTERM)
    times = np.array(times) * 1e6
    return float(np.median(times)), float(np.percentile(times, 99))


def lq_params(num_players: int, duration: float, mode: str = "lockstep", rate: float | None = None) -> dict:
    """A stable N-player LQ game (n = 2, m_i = 1) in the params-file layout."""
    n = 2
    A = [-1.0, 0.5, 0.0, -2.0]
    game = {"name": f"lq_{num_players}", "model": "linear", "num_players": num_players, "state_dim": n,
            "input_dims": [1] * num_players, "basis_degrees": [2], "A": A}
    nodes = {}
    for j in range(1, num_players + 1):
        b = [0.0, 1.0] if j % 2 else [1.0, 0.0]
        game[f"player_{j}"] = {"Q": [1.0, 0.0, 0.0, 1.0], "R": [1.0 if k == j else 0.5 for k in range(1, num_players + 1)], "B": b}
        nodes[f"/**/player_{j}"] = {"ros__parameters": {"learner": {
            "eta_c1": 1.0, "eta_c2": 1.0, "eta_a1": 5.0, "eta_a2": 0.1, "beta": 1.0, "nu": 0.005,
            "gamma_max": 1000.0, "gamma_initial": 10.0, "critic_initial": [1.0, 0.0, 1.0], "actor_initial": [1.0, 0.0, 1.0],
            "extrapolation": {"kind": "grid", "low": [-1.0, -1.0], "high": [1.0, 1.0], "counts": [3, 3]},
        }}}
    run = {"time_step": 0.001, "duration": duration, "mode": mode, "initial_state": [1.0, -1.0], "record_every": 10}
    if rate:
        run["control_rate"] = rate
    return {"/**": {"ros__parameters": {"game": game, "run": run}}, **nodes}


def run_graph(params_file: Path, num_players: int, domain: str, timeout: float, extra=(), cpu=None) -> dict:
    """Start coordinator, players and plant; wait for them to finish; parse their logs.

    ``cpu``: a dict to fill with each node's CPU samples [(wall time, CPU s)], taken every
    0.1 s while it runs (realtime_run makes the CPU per tick of them)."""
    env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    common = ["--ros-args", "-r", "__ns:=/bench", "--params-file", str(params_file), *extra]
    commands = [("coordinator", [installed_executable("coordinator"), *common])]
    commands += [(f"player_{i}", [installed_executable("player"), *common, "-r", f"__node:=player_{i}", "-p", f"player_index:={i}"])
                 for i in range(1, num_players + 1)]
    commands.append(("plant", [installed_executable("plant"), *common]))  # waits for its default subscribers: players (+ coordinator)
    children = []
    with tempfile.TemporaryDirectory() as tmp:
        try:
            for name, command in commands:
                children.append(ChildProcess(name, command, Path(tmp) / f"{name}.log", env=env))
            deadline = time.monotonic() + timeout
            if cpu is not None:
                while time.monotonic() < deadline and any(child.poll() is None for child in children):
                    now = time.monotonic()
                    for child in children:
                        used = child.cpu_seconds()
                        if used is not None:
                            cpu.setdefault(child.name, []).append((now, used))
                    time.sleep(0.1)  # the sampling period, not a wait for an event
            for child in children:
                if child.wait(max(1.0, deadline - time.monotonic())) is None:
                    break
        finally:
            for child in children:
                child.stop(first=signal.SIGTERM)
        return {child.name: child.output() for child in children}


def lockstep_cycle(num_players: int, steps: int) -> float | None:
    """Wall microseconds per lockstep step, as the plant measured it."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "lq.yaml"
        path.write_text(yaml.safe_dump(lq_params(num_players, steps * 0.001)))
        logs = run_graph(path, num_players, _domain(num_players), timeout=60 + steps * 0.02)
    match = re.search(r"([0-9.]+) us/step", logs["plant"])
    if not match:
        print(f"  lockstep N={num_players}: no result; plant log:\n{logs['plant'][-800:]}", file=sys.stderr)
        return None
    return float(match.group(1))


def realtime_late_fraction(num_players: int, rate: float, seconds: float, cpu_per_tick=None,
                           learning_every: int = 1) -> float | None:
    """Largest fraction of late steps over the players at ``rate`` Hz.

    ``cpu_per_tick``: a dict to fill with each node's CPU microseconds per control tick, over
    the middle of the run (from 0.2 s before the first node's exit back over 0.6 ``seconds``:
    start-up and teardown left out)."""
    cpu = {}
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "lq.yaml"
        path.write_text(yaml.safe_dump(lq_params(num_players, seconds, "realtime", rate)))
        # Diagnostics once per 1/10 s, so the log has the counts near the end.
        logs = run_graph(path, num_players, _domain(100 + int(rate) % 50), timeout=30 + 3 * seconds,
                         extra=["-p", f"run.record_every:={max(1, int(rate / 10 / learning_every))}",
                                "-p", f"run.learning_rate:={rate / learning_every}"], cpu=cpu)
    if cpu_per_tick is not None and cpu:
        end = min(samples[-1][0] for samples in cpu.values()) - 0.2
        start = end - 0.6 * seconds
        for name, samples in cpu.items():
            inside = [(t, c) for t, c in samples if start <= t <= end]
            if len(inside) >= 2 and inside[-1][0] > inside[0][0]:
                (t0, c0), (t1, c1) = inside[0], inside[-1]
                cpu_per_tick[name] = 1e6 * (c1 - c0) / (rate * (t1 - t0))
    # Late where the deadline is: the plant's samples taken before every control of the one
    # before had come.
    match = re.findall(r"late samples (\d+)/(\d+)", logs["plant"])
    if not match:
        return None
    late, total = map(int, match[-1])
    return late / max(total, 1)


def user_run(duration: float, domain: str) -> dict | None:
    """One run of the default game through the launcher: wall s of the command and its JSON."""
    import json

    env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "summary.json"
        command = [sys.executable, "-m", "nash_cl_ros.launch", "--duration", f"{duration:g}", "--quiet",
                   "--json", str(out), "--out", str(Path(tmp) / "run"), "--namespace", "/bench_user",
                   "--timeout", str(60 + 20 * duration)]
        started = time.perf_counter()
        result = subprocess.run(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        wall = time.perf_counter() - started
        if result.returncode != 0 or not out.exists():
            print(f"  run_game --duration {duration:g}: exit code {result.returncode}\n{result.stdout[-800:]}", file=sys.stderr)
            return None
        summary = json.loads(out.read_text())
    return {"wall": wall, "startup_s": summary["startup_s"], "shutdown_s": summary["shutdown_s"]}


def user_runs(pairs: int) -> None:
    print("\nthe default game through run_game (recorder on), as a user starts it; 2 s and 6 s alternating")
    print(f"{'duration':>9} {'wall s':>8} {'startup_s':>10} {'shutdown_s':>11} {'sum':>6} {'load 1 min':>11}")
    walls = {2.0: [], 6.0: []}
    sums = []
    for pair in range(pairs):
        for duration in (2.0, 6.0):
            result = user_run(duration, _domain(200 + pair))
            if result is None:
                continue
            walls[duration].append(result["wall"])
            sums.append(result["startup_s"] + result["shutdown_s"])
            print(f"{duration:>8g}s {result['wall']:>8.2f} {result['startup_s']:>10.2f} {result['shutdown_s']:>11.2f} "
                  f"{sums[-1]:>6.2f} {os.getloadavg()[0]:>11.2f}", flush=True)
    if sums:
        print(f"start-up + shut-down: median {np.median(sums):.2f} s over {len(sums)} runs (target <= 3 s)")
    if walls[2.0] and walls[6.0]:
        per_second = [(long - short) / 4.0 for short, long in zip(walls[2.0], walls[6.0])]
        print(f"lockstep with the recorder: {np.median(per_second):.2f} wall s per simulated s "
              f"((wall of 6 s - wall of 2 s) / 4, each pair: {', '.join(f'{v:.2f}' for v in per_second)}; target < 1.0; "
              f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())})")


LEARNING_EVERY = 10  # the decoupled series: run.learning_rate = control rate / 10


def run(args) -> int:
    quick = getattr(args, "quick", False)
    parts = set(getattr(args, "only", None) or ("round-trip", "lockstep", "realtime", "startup"))
    samples = 300 if quick else 2000
    print("graph benchmark (real rclpy over DDS, localhost; one process per node)")
    median = None
    if parts & {"round-trip", "lockstep"}:
        median, p99 = round_trip(samples)
        print(f"loopback round trip, two rclpy processes: median {median:.0f} us, p99 {p99:.0f} us ({samples} samples)")
    if "lockstep" in parts:
        steps = 500 if quick else 3000
        print(f"\nlockstep cycle ({steps} steps of a generated N-player LQ game, 9 extrapolation points per player)")
        print(f"{'players':>8} {'us/step':>10} {'x round trip':>13} {'steps/s':>9}")
        for n in ((2, 4) if quick else (2, 4, 8)):
            cycle = lockstep_cycle(n, steps)
            if cycle is None:
                continue
            print(f"{n:>8} {cycle:>10.0f} {cycle / median:>13.2f} {1e6 / cycle:>9.0f}", flush=True)
    if "realtime" in parts:
        seconds = 2.0 if quick else 4.0
        print(f"\nrealtime ({seconds:g} s runs): fraction of late steps per control rate, rising until two rates "
              "fail; the highest rate under 1 % late steps; CPU us per control tick of each node at that rate "
              "(clock ticks of /proc, over the middle of the run)")
        ladder = (200, 500, 1000) if quick else (100, 200, 300, 500, 700, 1000, 1500)
        series = [(n, 1) for n in ((2,) if quick else (2, 4, 8))] + [(2, LEARNING_EVERY)]
        for num_players, learning_every in series:
            best, best_cpu, failures, cells, last = None, {}, 0, [], None
            for rate in ladder:
                cpu_per_tick = {}
                late = realtime_late_fraction(num_players, rate, seconds, cpu_per_tick, learning_every)
                cells.append(f"{rate} Hz " + ("no result" if late is None else f"{100 * late:.2f} %"))
                last = (rate, cpu_per_tick)
                if late is not None and late < 0.01:
                    best, best_cpu = rate, cpu_per_tick
                else:
                    failures += 1
                    if failures >= 2:
                        break
            learning = "" if learning_every == 1 else f", learning at 1/{learning_every} of the control rate"
            print(f"{num_players} players{learning}: " + ", ".join(cells), flush=True)
            cpu_text = ", ".join(f"{name} {value:.0f}" for name, value in sorted(best_cpu.items()))
            print(f"  highest rate with < 1 % late steps: {best if best else 'none of those tried'} Hz"
                  + (f"; CPU us per tick there: {cpu_text} (sum {sum(best_cpu.values()):.0f}; "
                     f"{os.cpu_count()} cores give {1e6 * os.cpu_count() / best:.0f} per tick at {best} Hz)" if cpu_text else ""),
                  flush=True)
            if last is not None and last[1] and last[0] != best:
                rate, used = last
                print(f"  at {rate} Hz (late): CPU us per tick sum {sum(used.values()):.0f} of the "
                      f"{1e6 * os.cpu_count() / rate:.0f} that {os.cpu_count()} cores give", flush=True)
    if "qos" in parts:
        realtime_qos(quick)
    if "startup" in parts:
        user_runs(1 if quick else 3)
    return 0


def realtime_qos(quick: bool) -> None:
    """The realtime hot topics reliable (the graph's choice) against best effort, 2 players,
    interleaved run by run at the same rates: late steps and the CPU per tick of every node."""
    seconds = 2.0 if quick else 4.0
    rates = (500, 1000) if quick else (500, 700, 1000)
    repeats = 1 if quick else 2
    print(f"\nrealtime QoS, 2 players ({seconds:g} s runs, {repeats} of each, interleaved): late steps %, CPU us per tick (sum)")
    before = os.environ.get("NASH_CL_REALTIME_RELIABILITY")
    try:
        for rate in rates:
            cells = {}
            for _ in range(repeats):
                for mode in ("reliable", "best_effort"):
                    os.environ["NASH_CL_REALTIME_RELIABILITY"] = mode  # read by every node at import
                    cpu = {}
                    late = realtime_late_fraction(2, rate, seconds, cpu)
                    cells.setdefault(mode, []).append((late, sum(cpu.values()) if cpu else float("nan")))
            text = []
            for mode, runs in cells.items():
                lates = ", ".join("-" if late is None else f"{100 * late:.2f}" for late, _ in runs)
                cpus = ", ".join(f"{c:.0f}" for _, c in runs)
                text.append(f"{mode}: late {lates} %, CPU {cpus} us")
            ratio = np.nanmedian([c for _, c in cells["best_effort"]]) / np.nanmedian([c for _, c in cells["reliable"]])
            print(f"  {rate} Hz  " + "; ".join(text) + f"; CPU best effort / reliable {ratio:.2f} (load {os.getloadavg()[0]:.1f})",
                  flush=True)
    finally:
        if before is None:
            os.environ.pop("NASH_CL_REALTIME_RELIABILITY", None)
        else:
            os.environ["NASH_CL_REALTIME_RELIABILITY"] = before
