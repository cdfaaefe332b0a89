"""info RUN: what a recording holds, like ``ros2 bag info`` plus the run's own metadata."""
from __future__ import annotations

import datetime
import sys

from ..recording.bag import BagReader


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


def run(args) -> int:
    reader = BagReader(args.run)
    text = describe(reader)
    print(text)
    if reader.result.warning:
        print(f"warning: {reader.result.warning}", file=sys.stderr)
    return 0
