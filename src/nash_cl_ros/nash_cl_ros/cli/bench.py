"""bench core | graph | realtime | recorder | messages | sweep: benchmarks that print numbers (not tests)."""
from __future__ import annotations

import importlib

BENCHMARKS = {
    "core": "nash_cl_ros.bench.core",
    "graph": "nash_cl_ros.bench.graph",
    "realtime": "nash_cl_ros.bench.realtime",
    "recorder": "nash_cl_ros.bench.recorder",
    "messages": "nash_cl_ros.bench.messages",
    "sweep": "nash_cl_ros.bench.sweep",
}


def add_arguments(parser) -> None:
    parser.add_argument("which", choices=sorted(BENCHMARKS), help="what to measure")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (smoke run)")
    parser.add_argument("--only", metavar="PART", action="append",
                        help="graph: run only this part (round-trip, lockstep, realtime, qos, startup; repeatable)")


def run(args) -> int:
    return int(importlib.import_module(BENCHMARKS[args.which]).run(args) or 0)
