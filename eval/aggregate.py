"""The paper's results table from episode rows: per family, planner and traffic mode, each metric
computed per seed and then given as the mean and standard deviation across seeds.

Per seed, over the episodes of that seed that ran (status "ok"):

- progress rate (%): 100 x the mean progress;
- success, collision, outside road, at-fault collision and stuck rates (%): 100 x the share of
  episodes with it;
- MDBC (m): the distance driven in all those episodes over the number of collisions (each agent hit
  counts once per episode); with no collision, the total distance, a lower bound (marked ">=");
- risk factor: the mean of the episodes' risk factors;
- infeasible, red-light, wrong-way, speeding and comfortable rates (%): 100 x the share of episodes
  with it (none for results written before these columns existed).

Across seeds: the mean and the sample standard deviation (ddof 1; none with a single seed). A mean
MDBC is a lower bound when any seed's is. Errors count the episodes with status "error" (all seeds);
latency p50/p95 (ms) are the medians over episodes of each episode's planning-time p50/p95.

The hand-over table (reactive and hybrid traffic) sums the episodes' hand-over figures over the
group (bridge/handover.py): vehicles released, kept replayed, vanished, left the net, overlaps at
release and emergency braking; the release pose error is the group's maximum and the drift at 5 s
the mean over the vehicles it was measured on.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from eval.store import atomic_write_bytes

GROUP_COLUMNS = ("family", "planner", "traffic")


@dataclass(frozen=True)
class TableMetric:
    """One column of the table: its id (a column of seed_metrics), its header and its decimals."""

    id: str
    header: str
    digits: int


PAPER_METRICS = (
    TableMetric("progress_pct", "Progress rate (%)", 1),
    TableMetric("success_pct", "Success rate (%)", 1),
    TableMetric("collision_pct", "Collision rate (%)", 1),
    TableMetric("mdbc_m", "MDBC (m)", 1),
    TableMetric("outside_road_pct", "Outside road (%)", 1),
    TableMetric("risk_factor", "Risk factor", 3),
)
EXTRA_METRICS = (
    TableMetric("at_fault_pct", "At-fault collision rate (%)", 1),
    TableMetric("stuck_pct", "Stuck rate (%)", 1),
    TableMetric("infeasible_pct", "Infeasible (%)", 1),
    TableMetric("red_light_pct", "Red light (%)", 1),
    TableMetric("wrong_way_pct", "Wrong way (%)", 1),
    TableMetric("speeding_pct", "Speeding (%)", 1),
    TableMetric("comfortable_pct", "Comfortable (%)", 1),
)
RULE_COLUMNS = {"infeasible_pct": "infeasible", "red_light_pct": "red_light", "wrong_way_pct": "wrong_way",
                "speeding_pct": "speeding", "comfortable_pct": "comfortable"}
"""Table metrics of columns that results written before issue 13 do not have (then shown as '-')."""
METRICS = PAPER_METRICS + EXTRA_METRICS


def ok_rows(rows: pd.DataFrame) -> pd.DataFrame:
    """The episodes that ran to the end (status "ok")."""
    return rows[rows["status"] == "ok"]


def _share(values: pd.Series) -> float:
    return float(100.0 * values.astype(float).mean())


def seed_metrics(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per (family, planner, traffic, seed): each table metric over that seed's episodes."""
    out = []
    for keys, g in ok_rows(rows).groupby([*GROUP_COLUMNS, "seed"], sort=True):
        distance = float(g["distance_m"].astype(float).sum())
        hits = int(g["collisions"].astype(int).sum())
        out.append(dict(zip((*GROUP_COLUMNS, "seed"), keys, strict=True)) | {
            "episodes": len(g),
            "progress_pct": _share(g["progress"]),
            "success_pct": _share(g["success"]),
            "collision_pct": _share(g["collision"]),
            "mdbc_m": distance / hits if hits else distance,
            "mdbc_lower_bound": hits == 0,
            "outside_road_pct": _share(g["offroad"]),
            "risk_factor": float(g["risk_factor"].astype(float).mean()),
            "at_fault_pct": _share(g["at_fault_collision"]),
            "stuck_pct": _share(g["stuck"]),
            **{m: _share(g[c]) if c in g.columns and g[c].notna().all() else np.nan for m, c in RULE_COLUMNS.items()},
        })
    return pd.DataFrame(out)


def summary_table(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per (family, planner, traffic): ``<metric>_mean`` and ``<metric>_std`` over seeds, the
    MDBC lower-bound flag, episode/seed/error counts and the latency columns."""
    per_seed = seed_metrics(rows)
    by_group = dict(iter(per_seed.groupby(list(GROUP_COLUMNS), sort=True))) if len(per_seed) else {}
    out = []
    for keys, g in rows.groupby(list(GROUP_COLUMNS), sort=True):
        row = dict(zip(GROUP_COLUMNS, keys, strict=True))
        ok = ok_rows(g)
        s = by_group.get(keys, pd.DataFrame(columns=["mdbc_lower_bound", *(m.id for m in METRICS)]))
        row |= {"episodes": len(ok), "seeds": int(g["seed"].nunique()), "errors": int((g["status"] != "ok").sum())}
        for m in METRICS:
            values = s[m.id].to_numpy(float)
            values = values[~np.isnan(values)]
            row[f"{m.id}_mean"] = float(values.mean()) if len(values) else np.nan
            row[f"{m.id}_std"] = float(values.std(ddof=1)) if len(values) > 1 else np.nan
        row["mdbc_lower_bound"] = bool(s["mdbc_lower_bound"].any()) if len(s) else False
        row["latency_p50_ms"] = float(ok["planner_time_p50_ms"].median()) if len(ok) else np.nan
        row["latency_p95_ms"] = float(ok["planner_time_p95_ms"].median()) if len(ok) else np.nan
        row |= _handover_columns(ok)
        out.append(row)
    return pd.DataFrame(out)


HANDOVER_COUNTS = (
    ("handed_over", "Released"),
    ("kept_replayed", "Kept replayed"),
    ("vanished", "Vanished"),
    ("left_net", "Left the net"),
    ("release_overlaps", "Overlaps at release"),
    ("emergency_brakes", "Emergency braking"),
)
"""Hand-over figures summed over a group's episodes: (column, header)."""


def _handover_columns(ok: pd.DataFrame) -> dict:
    """The group's hand-over figures; NaN where its rows have none (results from before issue 14)."""
    if "release_pose_error_max_m" not in ok.columns or not len(ok):
        return {c: np.nan for c, _ in HANDOVER_COUNTS} | {"release_pose_error_max_m": np.nan, "drift_5s_m": np.nan}
    n = ok["drift_5s_n"].astype(float)
    drift = ok["drift_5s_m"].astype(float).fillna(0.0)
    return {c: float(ok[c].astype(float).sum()) for c, _ in HANDOVER_COUNTS} | {
        "release_pose_error_max_m": float(ok["release_pose_error_max_m"].astype(float).max()),
        "drift_5s_m": float((drift * n).sum() / n.sum()) if n.sum() else np.nan,
    }


def _mean_std(row: pd.Series, metric: TableMetric) -> str:
    mean, std = row[f"{metric.id}_mean"], row[f"{metric.id}_std"]
    if pd.isna(mean):
        return "-"
    text = f"{mean:.{metric.digits}f}"
    if metric.id == "mdbc_m" and row["mdbc_lower_bound"]:
        text = ">=" + text
    return text if pd.isna(std) else f"{text} ± {std:.{metric.digits}f}"


def _ms(value) -> str:
    return "-" if pd.isna(value) else f"{value:.1f}"


MAIN_HEADERS = ("Dataset", "Planner", "Traffic", *(m.header for m in PAPER_METRICS))
DETAIL_HEADERS = ("Dataset", "Planner", "Traffic", "Episodes", "Seeds", *(m.header for m in EXTRA_METRICS),
                  "Errors", "Latency p50 (ms)", "Latency p95 (ms)")


def table_cells(table: pd.DataFrame) -> tuple[list[list[str]], list[list[str]]]:
    """The text cells of the two tables (paper layout; details), in MAIN_HEADERS / DETAIL_HEADERS order."""
    main, detail = [], []
    for _, row in table.iterrows():
        ident = [str(row["family"]), str(row["planner"]), str(row["traffic"])]
        main.append(ident + [_mean_std(row, m) for m in PAPER_METRICS])
        detail.append(ident + [str(row["episodes"]), str(row["seeds"])] + [_mean_std(row, m) for m in EXTRA_METRICS]
                      + [str(row["errors"]), _ms(row["latency_p50_ms"]), _ms(row["latency_p95_ms"])])
    return main, detail


HANDOVER_HEADERS = ("Dataset", "Planner", "Traffic", *(h for _, h in HANDOVER_COUNTS),
                    "Max release pose error (m)", "Drift at 5 s (m)")


def handover_cells(table: pd.DataFrame) -> list[list[str]]:
    """The text cells of the hand-over table (HANDOVER_HEADERS order), for the groups not under replay."""
    def num(value, digits: int) -> str:
        return "-" if pd.isna(value) else f"{value:.{digits}f}"

    return [[str(row["family"]), str(row["planner"]), str(row["traffic"])]
            + [num(row[c], 0) for c, _ in HANDOVER_COUNTS]
            + [num(row["release_pose_error_max_m"], 2), num(row["drift_5s_m"], 1)]
            for _, row in table.iterrows() if row["traffic"] != "replay"]


def markdown_table(headers, cells) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join(["---"] * len(headers)) + "|"]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in cells]
    return "\n".join(lines)


def table_markdown(table: pd.DataFrame) -> str:
    """Both tables as Markdown, with a line saying how they were computed."""
    main, detail = table_cells(table)
    return "\n\n".join([
        "## Closed-loop performance",
        "Each metric computed per seed, then mean ± sample standard deviation across seeds (the seed "
        "count is in the second table); MDBC '>=' marks a lower bound (no collision in some seed).",
        markdown_table(MAIN_HEADERS, main),
        "## Safety details and cost",
        markdown_table(DETAIL_HEADERS, detail),
        "## Hand-over to SUMO's drivers",
        "Summed over each group's episodes (docs/metrics.md); the pose error is the largest, the drift "
        "the mean over the vehicles released at least 5 s before the end.",
        markdown_table(HANDOVER_HEADERS, handover_cells(table)),
    ]) + "\n"


TABLE_MD = "table.md"
TABLE_CSV = "table.csv"


def write_table(rows: pd.DataFrame, out_dir: str | Path) -> tuple[str, pd.DataFrame]:
    """DIR/table.md (both tables) and DIR/table.csv (every number of the summary); returns the Markdown
    and the summary."""
    table = summary_table(rows)
    text = table_markdown(table)
    atomic_write_bytes(Path(out_dir) / TABLE_MD, text.encode())
    atomic_write_bytes(Path(out_dir) / TABLE_CSV, table.to_csv(index=False).encode())
    return text, table
