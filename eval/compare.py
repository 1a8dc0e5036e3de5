"""Paired comparison of two traffic modes (or two planners) on the same scenarios and seeds.

Episodes are paired by (family, scenario) and the dimension not compared (the planner when comparing
traffic modes, the traffic mode when comparing planners), and each distinct episode is in one pair
only, so that the pairs are independent: where both sides depend on the seed, by seed; where one side
ran once because its result does not depend on the seed (``seed_independent``, eval.batch), its
episode is paired with the mean of the other side's seeds, one pair per scenario. Only pairs where
both sides ran count. For each metric the paired difference b - a is averaged, with a percentile
bootstrap 95% confidence interval over those pairs (BOOTSTRAP_RESAMPLES resamples, fixed seed, so the
interval is reproducible). Rates and progress are in percentage points. Pairs whose success differs
between a and b are listed as flips.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from eval.aggregate import markdown_table, ok_rows
from sumo_scenarios.errors import DataError

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
CONFIDENCE = 0.95
COMPARE_BY = ("traffic", "planner")


@dataclass(frozen=True)
class CompareMetric:
    column: str
    label: str
    scale: float  # 100 for rates and progress (percentage points), 1 otherwise
    unit: str


COMPARE_METRICS = (
    CompareMetric("success", "success", 100.0, "pp"),
    CompareMetric("progress", "progress", 100.0, "pp"),
    CompareMetric("collision", "collision", 100.0, "pp"),
    CompareMetric("at_fault_collision", "at-fault collision", 100.0, "pp"),
    CompareMetric("offroad", "outside road", 100.0, "pp"),
    CompareMetric("stuck", "stuck", 100.0, "pp"),
    CompareMetric("infeasible", "infeasible", 100.0, "pp"),
    CompareMetric("red_light", "red light", 100.0, "pp"),
    CompareMetric("risk_factor", "risk factor", 1.0, ""),
    CompareMetric("distance_m", "distance", 1.0, "m"),
)


@dataclass(frozen=True)
class Comparison:
    """The paired differences (one row per group and metric) and the success flips (one row per pair)."""

    by: str
    a: str
    b: str
    differences: pd.DataFrame
    flips: pd.DataFrame


def _other(by: str) -> str:
    if by not in COMPARE_BY:
        raise ValueError(f"compare by one of {COMPARE_BY}, got {by!r}")
    return "planner" if by == "traffic" else "traffic"


def paired_episodes(rows: pd.DataFrame, by: str, a: str, b: str) -> pd.DataFrame:
    """One row per pair: the pair's identifiers and each metric under a (``<col>_a``) and b (``<col>_b``)."""
    other = _other(by)
    ok = ok_rows(rows)
    present = set(rows[by])
    for value in (a, b):
        if value not in present:
            raise DataError("--a/--b", by, f"a {by} of the results ({', '.join(sorted(map(str, present)))})",
                            repr(value))
    keys = ["family", "scenario_id", other]
    cols = [m.column for m in COMPARE_METRICS]
    ok = ok.reindex(columns=[*keys, "seed", "seed_independent", by, *cols])  # columns missing when none ran
    ok[cols] = ok[cols].astype(float)
    ok["seed_independent"] = ok["seed_independent"].astype(object).eq(True)  # absent in older results
    side_a, side_b = ok[ok[by] == a], ok[ok[by] == b]
    shared = pd.concat([side_a, side_b])
    shared = shared[shared["seed_independent"]][keys].drop_duplicates()
    once = lambda side: side.merge(shared, on=keys, how="inner")  # noqa: E731  groups with a seed-independent side
    by_seed = [side.merge(shared, on=keys, how="left", indicator=True).query("_merge == 'left_only'")
               for side in (side_a, side_b)]
    seeded = by_seed[0][[*keys, "seed", *cols]].merge(by_seed[1][[*keys, "seed", *cols]], on=[*keys, "seed"],
                                                         suffixes=("_a", "_b"))
    means = [once(side).groupby(keys, as_index=False)[cols].mean() for side in (side_a, side_b)]
    averaged = means[0].merge(means[1], on=keys, suffixes=("_a", "_b")).assign(seed="all")
    pairs = pd.concat([seeded.astype({"seed": object}), averaged], ignore_index=True)
    return pairs.sort_values([*keys, "seed"], key=lambda c: c.astype(str)).reset_index(drop=True)


def bootstrap_ci(values: np.ndarray, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED,
                 confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (NaN, NaN when empty)."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, values.size, size=(resamples, values.size))].mean(axis=1)
    tail = 100.0 * (1.0 - confidence) / 2.0
    lo, hi = np.percentile(means, [tail, 100.0 - tail])
    return float(lo), float(hi)


def compare(rows: pd.DataFrame, by: str = "traffic", a: str = "replay", b: str = "reactive") -> Comparison:
    """Paired differences b - a per (family, the other dimension) and metric, with bootstrap CIs."""
    other = _other(by)
    pairs = paired_episodes(rows, by, a, b)
    diffs = []
    for (family, other_value), g in pairs.groupby(["family", other], sort=True):
        for m in COMPARE_METRICS:
            va = g[f"{m.column}_a"].astype(float).to_numpy() * m.scale
            vb = g[f"{m.column}_b"].astype(float).to_numpy() * m.scale
            lo, hi = bootstrap_ci(vb - va)
            diffs.append({"family": family, other: other_value, "metric": m.label, "unit": m.unit,
                          "pairs": len(g), "mean_a": va.mean(), "mean_b": vb.mean(),
                          "diff": (vb - va).mean(), "ci_low": lo, "ci_high": hi})
    flipped = pairs[pairs["success_a"] != pairs["success_b"]]
    flips = pd.DataFrame({
        "family": flipped["family"], "scenario_id": flipped["scenario_id"], other: flipped[other],
        "seed": flipped["seed"], "a": flipped["success_a"].map(_success_text),
        "b": flipped["success_b"].map(_success_text),
    }).reset_index(drop=True)
    return Comparison(by, a, b, pd.DataFrame(diffs), flips)


def _success_text(share: float) -> str:
    """'success', 'failure', or the share of successful seeds of an averaged side."""
    return "success" if share == 1.0 else "failure" if share == 0.0 else f"{100 * share:.0f}% success"


def _num(value: float) -> str:
    return "-" if pd.isna(value) else f"{value:+.2f}" if abs(value) < 1000 else f"{value:+.0f}"


def comparison_cells(c: Comparison) -> tuple[list[str], list[list[str]]]:
    """Headers and text cells of the differences table."""
    other = _other(c.by)
    headers = ["Dataset", other.capitalize(), "Metric", "Pairs", f"{c.a} (mean)", f"{c.b} (mean)",
               f"{c.b} - {c.a}", "95% CI"]
    cells = [[str(r["family"]), str(r[other]), f"{r['metric']} ({r['unit']})" if r["unit"] else r["metric"],
              str(r["pairs"]), f"{r['mean_a']:.2f}", f"{r['mean_b']:.2f}", _num(r["diff"]),
              f"[{_num(r['ci_low'])}, {_num(r['ci_high'])}]"] for _, r in c.differences.iterrows()]
    return headers, cells


def _pair_count(c: Comparison) -> int:
    """The independent pairs behind the differences (each group's count, once per group)."""
    if c.differences.empty:
        return 0
    other = _other(c.by)
    return int(c.differences.drop_duplicates(["family", other])["pairs"].sum())


def comparison_markdown(c: Comparison) -> str:
    """The differences and the flips as Markdown."""
    headers, cells = comparison_cells(c)
    parts = [f"## {c.b} vs {c.a} (by {c.by})",
             f"Paired by scenario and seed, each episode in one pair ({_pair_count(c)} independent pairs; "
             "an episode that does not depend on the seed ran once and is paired with the mean of the other "
             f"side's seeds); difference {c.b} - {c.a}, percentile bootstrap "
             f"{int(CONFIDENCE * 100)}% CI over pairs ({BOOTSTRAP_RESAMPLES} resamples, seed {BOOTSTRAP_SEED}); "
             "rates and progress in percentage points (pp).",
             markdown_table(headers, cells) if cells else "(no pairs: no scenario ran under both)",
             f"### Success flips ({len(c.flips)})"]
    if len(c.flips):
        other = _other(c.by)
        parts.append(markdown_table(["Dataset", "Scenario", other.capitalize(), "Seed", c.a, c.b],
                                    [[str(r["family"]), str(r["scenario_id"]), str(r[other]), str(r["seed"]),
                                      r["a"], r["b"]] for _, r in c.flips.iterrows()]))
    else:
        parts.append("No scenario flips between success and failure.")
    return "\n\n".join(parts) + "\n"
