"""PNG plots of a sweep: the metric against each varied parameter (diverged runs marked), and
a heat map when two parameters vary."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _numeric(rows, key):
    values = [row.get(key) for row in rows]
    if not values or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
        return None
    return np.array(values, dtype=float)


def _log_axis(values) -> bool:
    finite = values[np.isfinite(values)]
    return finite.size > 1 and finite.min() > 0 and finite.max() / finite.min() > 20


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name)


def plot(rows, keys, metric: str, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    written = []
    metric_values = np.array([np.nan if row.get(metric) is None else float(row[metric]) for row in rows])
    failed = np.array([row["outcome"] != "finished" for row in rows])
    numeric = [(key, _numeric(rows, key)) for key in keys if key != "run.initial_state"]
    numeric = [(key, v) for key, v in numeric if v is not None and len(np.unique(v)) > 1]  # what varies
    positive = np.isfinite(metric_values) & (metric_values > 0)
    for key, values in numeric:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        ok = ~failed & np.isfinite(metric_values)
        ax.scatter(values[ok], metric_values[ok], s=18, color="tab:blue", label="finished")
        if failed.any():
            ax.scatter(values[failed], np.full(failed.sum(), 0.02), s=40, marker="x", color="tab:red",
                       transform=ax.get_xaxis_transform(), label=f"diverged ({failed.sum()})", clip_on=False)
        if _log_axis(values):
            ax.set_xscale("log")
        if positive.sum() > 1 and metric_values[positive].max() / metric_values[positive].min() > 20:
            ax.set_yscale("log")
        ax.set_xlabel(key)
        ax.set_ylabel(metric)
        ax.set_title(f"{metric} against {key} ({len(rows)} runs)")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        fig.tight_layout()
        path = out / f"{_safe(metric)}_vs_{_safe(key)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    if len(numeric) == 2:
        written.append(_heat_map(plt, rows, numeric, metric_values, failed, metric, out))
    return written


def _heat_map(plt, rows, numeric, metric_values, failed, metric, out):
    from matplotlib.colors import LogNorm

    (kx, vx), (ky, vy) = numeric
    fig, ax = plt.subplots(figsize=(6.4, 5.0))
    finite = np.isfinite(metric_values) & ~failed
    use_log = finite.sum() > 1 and metric_values[finite].min() > 0
    norm = LogNorm() if use_log else None
    ux, uy = np.unique(vx), np.unique(vy)
    if len(ux) <= 40 and len(uy) <= 40:  # a grid: the median over the runs of each cell
        grid = np.full((len(uy), len(ux)), np.nan)
        for a, x in enumerate(ux):
            for b, y in enumerate(uy):
                cell = (vx == x) & (vy == y) & finite
                if cell.any():
                    grid[b, a] = np.median(metric_values[cell])
        mesh = ax.pcolormesh(np.arange(len(ux) + 1) - 0.5, np.arange(len(uy) + 1) - 0.5, np.ma.masked_invalid(grid),
                             norm=norm, cmap="viridis", shading="flat")
        for a, x in enumerate(ux):
            for b, y in enumerate(uy):
                cell = (vx == x) & (vy == y)
                if (cell & failed).any():
                    ax.text(a, b, f"x{int((cell & failed).sum())}" if cell.sum() > 1 else "x", ha="center", va="center",
                            color="tab:red", fontsize=11, fontweight="bold")
        ax.set_xticks(range(len(ux)), [f"{v:.3g}" for v in ux], rotation=45 if len(ux) > 8 else 0)
        ax.set_yticks(range(len(uy)), [f"{v:.3g}" for v in uy])
        note = "median per cell; x: diverged"
    else:  # sampled: one point per run
        mesh = ax.scatter(vx[finite], vy[finite], c=metric_values[finite], norm=norm, cmap="viridis", s=22)
        if failed.any():
            ax.scatter(vx[failed], vy[failed], marker="x", color="tab:red", s=40, label="diverged")
            ax.legend(loc="best", fontsize=8)
        if _log_axis(vx):
            ax.set_xscale("log")
        if _log_axis(vy):
            ax.set_yscale("log")
        note = "one point per run; x: diverged"
    fig.colorbar(mesh, ax=ax, label=metric)
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    ax.set_title(f"{metric} over {kx} and {ky} ({note})", fontsize=9)
    fig.tight_layout()
    path = out / f"{_safe(metric)}_heatmap.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
