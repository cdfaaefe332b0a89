"""replay RUN: republish a recording on its original topics (runs the replay node in-process)."""
from __future__ import annotations


def add_arguments(parser) -> None:
    parser.add_argument("run", help="recording: a bag directory or its .mcap file")
    parser.add_argument("--rate", type=float, default=1.0,
                        help="time scale of the recorded timing (default 1; 0 = as fast as possible)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="replay only these topics (absolute, or relative such as state)")
    parser.add_argument("--loop", action="store_true", help="start again at the end, until Ctrl-C")
    parser.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="start once N subscriptions are matched on every replayed topic")


def run(args) -> int:
    from rclpy.parameter import Parameter

    from ..recording.replay_node import ReplayNode, run_until_signal

    overrides = [
        Parameter("bag", value=str(args.run)),
        Parameter("rate", value=float(args.rate)),
        Parameter("loop", value=bool(args.loop)),
        Parameter("wait_for_subscribers", value=int(args.wait_for_subscribers)),
    ]
    if args.topics:
        overrides.append(Parameter("topics", value=list(args.topics)))
    return run_until_signal(lambda: ReplayNode(parameter_overrides=overrides))
