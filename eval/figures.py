"""Figures of a results table, as image arrays (H x W x 3, uint8): bar charts with error bars and the
reactive-versus-replay scatter. Drawn with matplotlib's Agg canvas, without pyplot's global state."""

from __future__ import annotations

import io

import numpy as np
import pandas as pd

from eval.aggregate import METRICS, ok_rows

BAR_METRICS = ("success_pct", "collision_pct", "progress_pct", "outside_road_pct", "risk_factor")
DPI = 100
TRAFFIC_COLOURS = {"replay": "#4c72b0", "reactive": "#dd8452"}


def new_figure(width_in: float, height_in: float):
    """A matplotlib Figure on an Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width_in, height_in), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def figure_to_array(fig) -> np.ndarray:
    """The figure rendered as an RGB array (H, W, 3) of uint8."""
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def png_bytes(image: np.ndarray) -> bytes:
    """An image array encoded as PNG."""
    import imageio.v3 as iio

    buf = io.BytesIO()
    iio.imwrite(buf, image, extension=".png")
    return buf.getvalue()


def _header(metric_id: str) -> str:
    return next(m.header for m in METRICS if m.id == metric_id)


def metric_bars(table: pd.DataFrame, family: str, metrics: tuple[str, ...] = BAR_METRICS) -> np.ndarray:
    """One panel per metric: a bar per planner and traffic mode (the mean over seeds), error bars one
    standard deviation across seeds (none with a single seed)."""
    t = table[table["family"] == family]
    planners = sorted(t["planner"].unique())
    modes = [m for m in TRAFFIC_COLOURS if m in set(t["traffic"])]
    fig = new_figure(3.2 * len(metrics), 3.4)
    width = 0.8 / max(len(modes), 1)
    x = np.arange(len(planners))
    for i, metric in enumerate(metrics):
        ax = fig.add_subplot(1, len(metrics), i + 1)
        for j, mode in enumerate(modes):
            sel = t[t["traffic"] == mode].set_index("planner").reindex(planners)
            mean = sel[f"{metric}_mean"].to_numpy(float)
            std = np.nan_to_num(sel[f"{metric}_std"].to_numpy(float))
            ax.bar(x + (j - (len(modes) - 1) / 2) * width, np.nan_to_num(mean), width, yerr=std, capsize=3,
                   color=TRAFFIC_COLOURS[mode], label=mode)
        ax.set_ylim(bottom=0.0, top=max(ax.get_ylim()[1], 1.0))  # every metric is >= 0; all-zero panels too
        ax.set_xticks(x, planners, rotation=30, ha="right", fontsize=8)
        ax.set_title(_header(metric), fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        if i == 0:
            ax.legend(fontsize=8)
    fig.suptitle(f"{family}: mean ± std over seeds", fontsize=10)
    fig.tight_layout()
    return figure_to_array(fig)


def traffic_scatter(rows: pd.DataFrame, metric: str = "progress", a: str = "replay",
                    b: str = "reactive") -> np.ndarray:
    """Per scenario and planner, ``metric`` (mean over seeds) under traffic ``a`` (x) against ``b`` (y);
    points off the diagonal are scenarios the traffic mode changes."""
    ok = ok_rows(rows)
    means = ok.assign(value=ok[metric].astype(float)).groupby(["planner", "scenario_id", "traffic"])["value"].mean()
    wide = means.unstack("traffic")
    fig = new_figure(4.6, 4.4)
    ax = fig.add_subplot(1, 1, 1)
    if a in wide and b in wide:
        wide = wide.dropna(subset=[a, b])
        for planner, g in wide.groupby(level="planner"):
            ax.scatter(g[a], g[b], s=22, alpha=0.75, label=str(planner))
        ax.legend(fontsize=8)
    lo = float(np.nanmin(wide.to_numpy(float), initial=0.0))
    hi = float(np.nanmax(wide.to_numpy(float), initial=1.0))
    ax.plot([lo, hi], [lo, hi], color="grey", lw=1, ls="--")
    ax.set_xlabel(f"{metric} under {a}")
    ax.set_ylabel(f"{metric} under {b}")
    ax.set_title(f"{metric} per scenario: {b} vs {a}", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return figure_to_array(fig)
