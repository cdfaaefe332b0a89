"""run_game: start the whole graph, one process per node, as a user would; show progress;
stop everything cleanly; print the same per-player table as ``simulate``.

    python -m nash_cl_ros.launch [CONFIG] [RUN OPTIONS] [--out DIR] [--nodes LIST] [--json FILE]

RUN OPTIONS are those of every node script (graph/run_options.py: --duration, --mode,
--control-rate, --namespace, --hosts local|subnet, --no-record, ...). ``--nodes`` starts only
some nodes here, for a game whose other nodes run on other machines.

``scripts/run_game.sh`` is this after a first-use setup. ROS 2's ``launch`` is not
available as wheels, so this is a plain process supervisor: each node is the installed
executable (``ros2 run nash_cl_ros <exe>`` where the ROS 2 command line exists), started
with ``--ros-args --params-file CONFIG`` in the graph's namespace. The launcher itself is
a small rclpy node that watches ``status``, ``diagnostics`` and ``state``.
"""
from __future__ import annotations

import argparse
import time

from ..graph.run_options import add_run_options
from ..graph.supervisor import process_start_time
from .outcome import outcome
from .plan import make_plan
from .watch import start_and_watch


def add_arguments(parser) -> None:
    parser.add_argument("config", nargs="?", default="config/two_player.yaml", help="ROS 2 params file (default %(default)s)")
    add_run_options(parser, record_default=True)
    parser.add_argument("--out", metavar="DIR", help="recording directory to create (default runs/<UTC timestamp>/)")
    parser.add_argument("--nodes", metavar="LIST",
                        help="start only these nodes here, comma-separated (plant, coordinator, recorder, player_<i>, "
                             "players); the others run elsewhere, started with the node scripts (default: all)")
    parser.add_argument("--json", metavar="FILE", help="write the summary as JSON (the schema of simulate --json)")
    parser.add_argument("--timeout", type=float, help="give up after this many wall seconds (default: none)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument("--one-process", action="store_true",
                        help="the nodes started here (those of --nodes) in one process, each still its own node, all on "
                             "one EventsExecutor; the recorder apart")
    parser.add_argument("--robot", action="store_true",
                        help="play on the simulated robot (mujoco_robot and robot_bridge, configured by the params file's "
                             "sections of those names) in place of the plant: scripts/run_robot.sh")


def run(args) -> int:
    """The whole run: plan it, start and watch it, say what it came to."""
    command_wall = process_start_time()
    marks = {"imported": time.time()}  # wall times of the run's phases (NASH_CL_TIMELINE=1 prints them)
    planned = make_plan(args)
    if isinstance(planned, int):
        return planned
    return outcome(planned, start_and_watch(planned, marks), marks, command_wall)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="run_game.sh", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return run(parser.parse_args(argv))

