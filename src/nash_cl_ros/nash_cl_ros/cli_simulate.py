"""simulate: the monolithic closed-loop simulator on a params file."""
from __future__ import annotations

from .core.config import load_params_file
from .core.simulator import Simulator
from .summary import format_table, summarize, write_json


def add_arguments(parser) -> None:
    parser.add_argument("--config", default="config/two_player.yaml", help="ROS 2 params file (default %(default)s)")
    parser.add_argument("--duration", type=float, help="simulated seconds (default: run.duration)")
    parser.add_argument("--integrator", choices=("euler", "rk4"), help="override run.integrator")
    parser.add_argument("--no-extrapolation", action="store_true", help="baseline: drop every extrapolation point")
    parser.add_argument("--json", metavar="FILE", help="write the summary as JSON")


def run(args) -> int:
    overrides = {}
    if args.duration is not None:
        overrides["duration"] = args.duration
    if args.integrator:
        overrides["integrator"] = args.integrator
    config = load_params_file(args.config, overrides)
    if args.no_extrapolation:
        config = config.without_extrapolation()
    simulator = Simulator(config)
    trajectory = simulator.run()
    summary = summarize(
        config, simulator.game, trajectory.final_learner.critic, trajectory.final_learner.actor,
        trajectory.final_state, trajectory.steps * config.run.time_step, trajectory.steps, trajectory.wall_time_s,
        cx=trajectory.cx[-1], extra={"integrator": config.run.integrator},
    )
    print(format_table(summary))
    if args.json:
        write_json(summary, args.json)
    return 0
