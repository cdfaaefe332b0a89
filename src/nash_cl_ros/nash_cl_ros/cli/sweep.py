"""sweep: many learning runs of one params file over gains, seeds and initial states (docs/sweeps.md)."""
from __future__ import annotations

import sys

from ..core.errors import ConfigError
from ..sweep.rows import METRICS


def add_arguments(parser) -> None:
    parser.add_argument("config", help="ROS 2 params file, e.g. config/two_player.yaml")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=V1,V2,...",
                        help="values of one parameter (repeatable; the runs are the product): run.KEY, learner.KEY "
                             "(every player) or player_N.learner.KEY, e.g. --set learner.eta_a1=0.5,1,2,5,10")
    parser.add_argument("--sample", action="append", default=[], metavar="KEY=log:LOW:HIGH",
                        help="a range to draw --samples values from, log- or lin-uniform (repeatable; drawn together)")
    parser.add_argument("--samples", type=int, default=10, metavar="N", help="draws of the --sample ranges (default %(default)s)")
    parser.add_argument("--sample-seed", type=int, default=0, metavar="S", help="seed of the draws and of random initial states")
    parser.add_argument("--seeds", type=int, default=0, metavar="K",
                        help="K seeds per configuration: offsets 0..K-1 added to every extrapolation, noise and excitation seed")
    parser.add_argument("--initial-states", metavar="random:K|random:K:LOW:HIGH|X;X;...",
                        help="x(0) of the runs: K drawn in the extrapolation box (or in [LOW, HIGH]^n), or a list")
    parser.add_argument("--out", default="sweep", metavar="DIR", help="results.csv, summary.txt and the plots (default %(default)s/)")
    parser.add_argument("--metric", choices=sorted(METRICS), help="what ranks the runs and the plots show "
                        "(default critic_error where W* is known, else bellman_rms)")
    parser.add_argument("--error-tolerance", type=float, default=0.02, metavar="REL",
                        help="relative critic error below which a run counts as learned, for critic_below_time (default %(default)g)")
    parser.add_argument("--nash-gap", action="store_true",
                        help="eps-Nash per player of each finished run (expensive: about 4 s of one core per run of the default game, 5x the run itself)")
    parser.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run the batches on this Dask distributed cluster")
    parser.add_argument("--workers", type=int, metavar="W", help="local processes (default: every core; 1: in this process)")
    parser.add_argument("--batch-size", type=int, metavar="B", help="runs per batch (default: about 4 batches per worker, at most 256)")
    parser.add_argument("--no-plots", action="store_true", help="no PNG plots")
    parser.add_argument("--quiet", action="store_true", help="no progress line")


def run(args) -> int:
    from .. import sweep

    if args.samples < 1:
        raise ConfigError("--samples", f"must be a positive integer, got {args.samples}")
    if args.seeds < 0:
        raise ConfigError("--seeds", f"must be a non-negative integer, got {args.seeds}")
    if args.samples != 10 and not args.sample:
        raise ConfigError("--samples", "needs a --sample range to draw from")
    progress = None
    if args.quiet:
        import io

        progress = io.StringIO()
    result = sweep.run(args.config, set=args.set, sample=args.sample, samples=args.samples, sample_seed=args.sample_seed,
                       seeds=args.seeds, initial_states=args.initial_states, out=args.out, metric=args.metric,
                       nash_gap=args.nash_gap, error_tolerance=args.error_tolerance, scheduler=args.scheduler,
                       workers=args.workers, batch_size=args.batch_size, plots=not args.no_plots, progress=progress)
    print(result.summary)
    print(f"results: {result.csv_path}" + (f"; plots: {', '.join(str(p) for p in result.plots)}" if result.plots else ""))
    if result.interrupted:
        print(f"sweep: interrupted: {len(result.rows)} of {result.runs} runs done, kept in {result.csv_path}", file=sys.stderr)
        return 130
    if not any(row["outcome"] == "finished" for row in result.rows):
        counts = {o: sum(row["outcome"] == o for row in result.rows) for o in ("diverged", "refused", "error")}
        print(f"sweep: DIVERGED: none of the {result.runs} runs finished ({counts['diverged']} diverged, "
              f"{counts['refused']} refused, {counts['error']} failed; see {result.csv_path})", file=sys.stderr)
        return 1
    return 0
