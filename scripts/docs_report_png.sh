#!/usr/bin/env bash
# Draw the README's picture of what `report` draws, from a fresh recorded run of the default game:
#   scripts/docs_report_png.sh [OUT.png] [RUN OPTIONS]     (default docs/report.png)
# It runs scripts/run_game.sh config/two_player.yaml (recorded, 10 s simulated unless --duration),
# then `python -m nash_cl_ros report` on the recording, and puts the report's PNGs (weights, state,
# controls, Bellman errors, c_x) side by side into OUT.png.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in -h|--help) sed -n 2,5p "$0" | sed 's/^# \{0,1\}//'; exit 0 ;; esac
OUT=docs/report.png
if [ $# -gt 0 ] && [ "${1#-}" = "$1" ]; then OUT="$1"; shift; fi
case "$OUT" in /*) ;; *) OUT="$PWD/$OUT" ;; esac
cd "$ROOT"
set +u; . scripts/env.sh; set -u
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
scripts/run_game.sh config/two_player.yaml --out "$WORK/run" --quiet "$@" > "$WORK/run_game.txt"
python -m nash_cl_ros report "$WORK/run" --out "$WORK/report" > "$WORK/report.txt"
python - "$WORK/report" "$OUT" <<'PY'
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg
import matplotlib.pyplot as plt

report, out = Path(sys.argv[1]), Path(sys.argv[2])
# The weights panel is as tall as two of the others: one column for it, two for the rest.
layout = [("weights", (slice(0, 2), 0)), ("state", (0, 1)), ("controls", (1, 1)),
          ("bellman_errors", (0, 2)), ("cx", (1, 2))]
# report draws 9-inch-wide panels, 3.5 in tall (the weights: 3.2 in per player).
fig = plt.figure(figsize=(27, 7.2))
grid = fig.add_gridspec(2, 3, wspace=0.0, hspace=0.0)
for name, (rows, col) in layout:
    ax = fig.add_subplot(grid[rows, col])
    ax.imshow(mpimg.imread(report / f"{name}.png"))
    ax.set_axis_off()
fig.subplots_adjust(left=0.005, right=0.995, top=0.995, bottom=0.005)
out.parent.mkdir(parents=True, exist_ok=True)
fig.savefig(out, dpi=64)
print(f"docs_report_png: wrote {out}")
PY
