"""python -m nash_cl_ros COMMAND ...  (see --help)."""
from __future__ import annotations

import argparse
import importlib
import sys
import warnings

from .core.runs.divergence import DivergedError
from .core.errors import ConfigError

# command -> (module that defines add_arguments(parser) and run(args) -> int, help)
COMMANDS = {
    "simulate": ("nash_cl_ros.cli.simulate", "run the monolithic simulator on a params file"),
    "bench": ("nash_cl_ros.cli.bench", "benchmarks: core, graph, recorder, messages, sweep"),
    "info": ("nash_cl_ros.cli.info", "describe a recorded run (like ros2 bag info)"),
    "replay": ("nash_cl_ros.cli.replay", "republish a recorded run on its original topics"),
    "relearn": ("nash_cl_ros.cli.relearn", "re-run a player's learner on a recording"),
    "report": ("nash_cl_ros.cli.report", "write PNG plots and the summary of a recording"),
    "sweep": ("nash_cl_ros.cli.sweep", "many learning runs over gains, seeds and initial states, locally or on a Dask cluster"),
    "nash-gap": ("nash_cl_ros.cli.nash_gap", "each player's gain from deviating alone (eps-Nash) for learned or given policies"),
    "robot-model": ("nash_cl_ros.cli.robot_model", "a MuJoCo model's linearisation: A and each player's g_i, as params-file YAML"),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m nash_cl_ros", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    modules = {}
    requested = (argv if argv is not None else sys.argv[1:])[:1]
    for name, (module_name, help_text) in COMMANDS.items():
        command = sub.add_parser(name, help=help_text)
        if name in requested:  # import only what runs: most commands need no ROS
            modules[name] = importlib.import_module(module_name)
            modules[name].add_arguments(command)
    args = parser.parse_args(argv)
    with warnings.catch_warnings():  # a RuntimeWarning of the core (no ideal weights, ...) as one line
        warnings.showwarning = _one_line_warning
        return _run(modules[args.command], args, args.command)


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr)


def _run(module, args, command: str) -> int:
    try:
        return int(module.run(args) or 0)
    except DivergedError as exc:  # a run that left its bounds: an outcome, said in one line
        print(f"{command}: DIVERGED: {exc}", file=sys.stderr)
        return 1
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except FloatingPointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
