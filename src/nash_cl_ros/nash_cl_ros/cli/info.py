"""info RUN: what a recording holds, like ``ros2 bag info`` plus the run's own metadata."""
from __future__ import annotations

import datetime
import sys

from ..recording.bag import BagError, BagReader


def add_arguments(parser) -> None:
    parser.add_argument("run", help="recording: a bag directory (runs/<timestamp>/) or its .mcap file")


def _time(ns: int) -> str:
    stamp = datetime.datetime.fromtimestamp(ns / 1e9, datetime.timezone.utc)
    return f"{stamp.strftime('%b %d %Y %H:%M:%S')}.{ns % 10**9:09d} UTC ({ns // 10**9}.{ns % 10**9:09d})"


def _size(num_bytes: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if num_bytes < 1024 or unit == "GiB":
            return f"{num_bytes:.1f} {unit}" if unit != "B" else f"{num_bytes} B"
        num_bytes /= 1024


def describe(reader: BagReader) -> str:
    """The info text of a recording (reads the whole file, tolerating truncation)."""
    first = last = None
    for message in reader.messages():
        first = message.log_time if first is None else min(first, message.log_time)
        last = message.log_time if last is None else max(last, message.log_time)
    result = reader.result
    types = reader.topic_types()
    distro = (reader.bag_metadata or {}).get("ros_distro") or reader.metadata.get("rosbag2", {}).get("ROS_DISTRO", "")
    lines = [
        f"Files:             {reader.path}",
        f"Bag size:          {_size(reader.path.stat().st_size)}",
        "Storage id:        mcap",
        f"ROS Distro:        {distro or '—'}",
        f"Complete:          {'yes' if result.complete else 'no (cut off; see warning)'}",
    ]
    if first is not None:
        lines += [
            f"Duration:          {(last - first) / 1e9:.9f}s",
            f"Start:             {_time(first)}",
            f"End:               {_time(last)}",
        ]
    lines.append(f"Messages:          {result.messages}")
    topics = sorted(types)
    for index, topic in enumerate(topics):
        label = "Topic information: " if index == 0 else " " * 19
        lines.append(f"{label}Topic: {topic} | Type: {types[topic]} | Count: {result.counts.get(topic, 0)} | "
                     f"Serialization Format: cdr")
    run = reader.metadata.get("nash_cl")
    if run:
        lines += [
            f"Recorded by:       nash_cl_ros {run.get('version', '?')} on {run.get('host', '?')}, namespace {run.get('namespace', '?')}",
            f"Run started:       {run.get('start_time', '?')}",
            f"Params file:       {run.get('params_file') or '—'} ({len(run.get('params', ''))} characters stored)",
        ]
    stats = reader.metadata.get("nash_cl_recorder")
    if stats:
        lines.append(f"Recorder:          received {stats.get('received')}, wrote {stats.get('written')}")
    return "\n".join(lines)


def identifier_lines(path) -> list[str]:
    """Each identifying player's last theta_hat against the plant's theta, where the recording says."""
    import numpy as np

    from ..core.errors import ConfigError
    from ..core.results.summary import true_drift_parameters
    from ..recording.load import load_recording

    rec = load_recording(path)
    try:
        theta = true_drift_parameters(rec.config().game.build())
    except (ConfigError, BagError):
        theta = None
    lines = []
    for player in sorted(rec.diagnostics):
        diags = rec.diagnostics[player]
        last = diags[max(diags)]
        if not last["theta_hat"].size:
            continue
        error = (f"|theta^ - theta| = {np.abs(last['theta_hat'] - theta).max():.3e}"
                 if theta is not None and theta.size == last["theta_hat"].size else "theta unknown")
        label = "Identifier:        " if not lines else " " * 19
        lines.append(f"{label}player {player} at step {max(diags)}: {error}, stack lambda_min {last['identifier_lambda_min']:.3e}, "
                     f"rank {last['identifier_rank']}, {'identified' if last['identifier_identified'] else 'NOT identified'}")
    return lines


def run(args) -> int:
    reader = BagReader(args.run)
    text = describe(reader)
    print(text)
    for line in identifier_lines(args.run):
        print(line)
    if reader.result.warning:
        print(f"warning: {reader.result.warning}", file=sys.stderr)
    return 0
