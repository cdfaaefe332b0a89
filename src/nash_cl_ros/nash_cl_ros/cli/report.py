"""report RUN: PNG plots into RUN/report/ and the summary table of a recording."""
from __future__ import annotations

import sys
from pathlib import Path

from ..recording.load import load_recording
from ..recording import report
from ..recording.bag import BagError, find_mcap
from ..core.runs.divergence import DivergedError
from ..core.errors import ConfigError
from ..core.results.summary import format_table, write_json


def add_arguments(parser) -> None:
    parser.add_argument("run", help="recording: a bag directory or its .mcap file")
    parser.add_argument("--out", help="directory for the PNGs (default RUN/report/)")


def run(args) -> int:
    rec = load_recording(args.run)
    if rec.warning:
        print(f"warning: {rec.warning}", file=sys.stderr)
    config = game = ideal = None
    try:
        config = rec.config()
        game = config.game.build()
        from ..core.analysis.references import ideal_weights

        ideal = ideal_weights(config.game, game)
    except (BagError, ConfigError) as exc:
        # Plots need no game; the ideal weights and basis names do.
        print(f"warning: no game for this recording ({exc}); plotting without ideal weights", file=sys.stderr)
        config = game = ideal = None
    out = Path(args.out) if args.out else find_mcap(args.run).parent / "report"
    paths = report.write_plots(rec, out, config, game, ideal)
    summary = report.summary(rec, config, game)
    write_json(summary, out / "summary.json")
    if rec.diverged is not None:  # the plots show how; the numbers are no result
        print(f"report: {len(paths)} plots in {out}/", file=sys.stderr)
        raise DivergedError(rec.diverged)
    print(format_table(summary))
    if config is not None:
        _print_nash_gap(config, game, summary, out)
    state = "complete" if rec.complete else "cut off"
    print(f"{rec.message_count} messages ({state}); {len(paths)} plots in {out}/: " + ", ".join(p.name for p in paths))
    return 0


def _print_nash_gap(config, game, summary, out) -> None:
    """The eps-Nash table of the last recorded actor weights (a quick look; nash-gap for more)."""
    from . import nash_gap

    try:
        weights = [p["actor_weights"] for p in summary["players"]]
        gap = nash_gap.gap_of(config, game, nash_gap.checked_weights(weights, game), settings=nash_gap.QUICK)
    except ConfigError as exc:
        print(f"warning: no nash gap for this recording ({exc})", file=sys.stderr)
        return
    write_json(nash_gap.to_json(gap), out / "nash_gap.json")
    print(nash_gap.format_table(gap))
