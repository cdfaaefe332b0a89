"""bench recorder: what the recorder keeps up with, and what a recording costs on disk.

1. A real graph run of the default game (the launcher, recorder included): the graph's
   publishing rate (messages per wall second while it ran), whether the recorder got every
   message (counts against the steps), bytes recorded per simulated second, and the lockstep
   cycle time with and without the recorder (does recording slow the loop?).
2. Throughput: the recorder alone, fed a pre-computed lockstep run (the graph's messages)
   at a ladder of paced rates; its throughput is the highest rate recorded without loss.
The ratio of the two rates is the recorder's headroom over the graph.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..recording.bag import BagReader

CONFIG = os.path.abspath("config/two_player.yaml")
RATES = (4000, 8000, 16000, 32000, 64000)  # messages/s offered to the recorder


def _recording_stats(path) -> dict:
    """Counts, sizes and the publishing rate while the run ran (from the first to the last
    ``state``: the graph also publishes status before and after)."""
    reader = BagReader(path)
    times, state_times = [], []
    payload = 0
    for message in reader.messages():
        times.append(message.log_time)
        if message.topic.endswith("/state"):
            state_times.append(message.log_time)
        payload += len(message.data)
    lo, hi = (state_times[0], state_times[-1]) if len(state_times) > 1 else (min(times), max(times))
    inside = sum(lo <= t <= hi for t in times)
    span = (hi - lo) / 1e9
    return {"counts": reader.result.counts, "messages": reader.result.messages, "span_s": span,
            "payload_bytes": payload, "file_bytes": reader.path.stat().st_size, "in_span": inside,
            "rate": inside / span if span > 0 else float("nan"),
            "stats": reader.metadata.get("nash_cl_recorder", {})}


def _domain() -> str:
    return os.environ.get("ROS_DOMAIN_ID") or str(1 + os.getpid() % 100)


def graph_run(duration: float, workdir: Path, record: bool = True) -> dict:
    from ..core.config.sections import load_params_file

    config = load_params_file(CONFIG, {"duration": duration})
    steps, N = config.run.num_steps, config.game.num_players
    out = workdir / ("graph" if record else "graph_no_record")
    env = {**os.environ, "ROS_DOMAIN_ID": _domain(), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    summary_file = workdir / f"{out.name}.json"
    proc = subprocess.run([sys.executable, "-m", "nash_cl_ros.launch", CONFIG, "--duration", str(duration),
                           "--out", str(out), "--quiet", "--namespace", f"/bench_rec{os.getpid()}",
                           "--json", str(summary_file)] + ([] if record else ["--no-record"]),
                          capture_output=True, text=True, env=env, timeout=600 + 60 * duration, cwd=workdir)
    if proc.returncode != 0:
        raise RuntimeError(f"graph run failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    summary = json.loads(summary_file.read_text())
    cycle_us = summary["wall_time_s"] / summary["steps"] * 1e6
    if not record:
        return {"cycle_us": cycle_us}
    stats = _recording_stats(out)
    stats.update(steps=steps, duration=duration, cycle_us=cycle_us)
    by_kind = {topic.rsplit("/", 1)[-1]: count for topic, count in stats["counts"].items()}
    expected = {"state": steps + 1, "control": N * steps, "actor_weights": N * (steps + 1)}
    stats["missing"] = {k: v - by_kind.get(k, 0) for k, v in expected.items() if by_kind.get(k, 0) != v}
    return stats


def saturation(steps: int, workdir: Path, rate: float = 0.0, **recorder_params) -> dict:
    """The recorder fed ``steps`` lockstep steps (pre-computed) at ``rate`` messages/s (0: a burst,
    as fast as possible)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.serialization import serialize_message

    from ..core.config.sections import load_params_file
    from .synthetic_run import SyntheticGraph, lockstep_messages

    domain = int(_domain())
    namespace = f"/bench_sat{os.getpid()}"
    config = load_params_file(CONFIG)
    burst = [(topic, serialize_message(msg)) for topic, msg in lockstep_messages(config, steps)]
    out = workdir / ("saturation" + "".join(f"_{v}" for v in (rate, *recorder_params.values())))
    from ..graph.supervisor import ChildProcess, installed_executable

    recorder = ChildProcess(
        "recorder",
        [installed_executable("recorder"), "--ros-args",
         "-r", f"__ns:={namespace}", "-p", f"output_dir:={out}", "-p", f"params_file:={os.path.abspath(CONFIG)}",
         *[a for k, v in recorder_params.items() for a in ("-p", f"{k}:={v}")]],
        workdir / f"{out.name}.log",
        env={**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        node = Node("bench_publisher", namespace=namespace, context=context)
        # A publisher history as long as the burst: what the recorder is slow to take waits
        # in the publisher rather than being overwritten, so the whole burst arrives.
        graph = SyntheticGraph(node, depth=len(burst))
        try:
            graph.wait_for_subscribers()
        except TimeoutError:
            raise RuntimeError(f"the recorder did not subscribe: {(workdir / f'{out.name}.log').read_text()}") from None
        started = time.perf_counter()
        publishers = graph.publishers
        for index, (topic, data) in enumerate(burst):
            if rate > 0 and index % 16 == 0:  # paced in groups of 16: sleeping is coarse
                delay = started + index / rate - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            publishers[topic].publish(data)
        publish_s = time.perf_counter() - started
        graph.wait_for_acks(timeout=120.0)
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        recorder.stop(timeout=120)
    stats = _recording_stats(out)
    stats.update(published=len(burst), publish_rate=len(burst) / publish_s)
    return stats


def run(args) -> int:
    duration = 1.0 if args.quick else 10.0
    phase_s = 1.0 if args.quick else 2.0
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmp:
        work = Path(tmp)
        graph = graph_run(duration, work)
        bare = graph_run(duration, work, record=False)
        ladder = []
        for rate in RATES[1::2] if args.quick else RATES:
            steps = max(1, int(rate * phase_s / 9))  # about 9 messages per step
            result = saturation(steps, work, rate=rate, nice=0)  # its capacity, at full priority
            ladder.append((rate, result))
            if result["messages"] < result["published"]:
                break
    print(f"graph run, default game ({duration:g} s simulated, {graph['steps']} lockstep steps, recorder on):")
    print(f"  graph publishing rate     {graph['rate']:10.0f} messages/s  ({graph['in_span']} messages in the "
          f"{graph['span_s']:.2f} s from state 0 to state {graph['steps']}; {graph['messages']} in all)")
    missing = graph["missing"]
    print(f"  recorded                  {'every message' if not missing else 'MISSING ' + str(missing)}"
          f" (state, control, actor_weights against the steps)")
    print(f"  lockstep cycle            {graph['cycle_us']:10.0f} us/step recorded, {bare['cycle_us']:.0f} us/step "
          f"without the recorder")
    print(f"  bytes per simulated s     {graph['file_bytes'] / duration / 1024:10.1f} KiB/s in the .mcap (zstd), "
          f"{graph['payload_bytes'] / duration / 1024:.1f} KiB/s of CDR payload")
    print(f"  10 s default run          {graph['file_bytes'] / duration * 10 / 2**20:10.2f} MiB")
    print(f"recorder throughput (graph messages offered at a paced rate, {phase_s:g} s each):")
    best = 0
    for rate, result in ladder:
        lost = result["published"] - result["messages"]
        print(f"  offered {result['publish_rate']:8.0f} messages/s: recorded {result['messages']}/{result['published']}"
              + (f", LOST {lost}" if lost else ", none lost"))
        if not lost:
            best = rate
    print(f"  lossless up to            {best:10.0f} messages/s"
          + ("" if ladder[-1][1]["messages"] < ladder[-1][1]["published"] else " (the highest rate tried)"))
    print(f"  headroom over the graph   {best / graph['rate']:10.1f} x")
    return 0
