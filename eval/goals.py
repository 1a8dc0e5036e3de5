"""The paper's claims as checks on a results summary (eval.aggregate.summary_table): each goal is met
or not, with the figures that decide it.

Per family, against the ``baseline`` variant and in means over training seeds:

- replay: some constraint variant has a success rate at least ``SUCCESS_MARGIN_PCT`` points above
  the baseline's, a collision rate at most ``COLLISION_RATIO`` times the baseline's, no episode off
  the road, and a lower risk factor;
- reactive: that variant (the one meeting the replay goal, else the constraint variant with the
  highest replay success rate) improves on the baseline in the same direction: success higher,
  collision and outside-road rates not higher, risk factor lower;
- the best learned variant (highest success rate) is at or above ``pdm``'s success rate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import pandas as pd

SUCCESS_MARGIN_PCT = 5.0
COLLISION_RATIO = 0.8
BASELINE = "baseline"
REFERENCE = "pdm"


@dataclass(frozen=True)
class Goal:
    """One claim on one family: whether it holds and the measured figures behind the verdict."""

    family: str
    goal: str
    met: bool
    figures: str


def _means(table: pd.DataFrame, family: str, traffic: str) -> pd.DataFrame:
    t = table[(table["family"] == family) & (table["traffic"] == traffic)]
    return t.set_index("planner")


def _deltas(m: pd.DataFrame, variant: str) -> dict[str, float]:
    v, b = m.loc[variant], m.loc[BASELINE]
    return {
        "success": v["success_pct_mean"] - b["success_pct_mean"],
        "collision": v["collision_pct_mean"], "baseline_collision": b["collision_pct_mean"],
        "offroad": v["outside_road_pct_mean"], "baseline_offroad": b["outside_road_pct_mean"],
        "risk": v["risk_factor_mean"], "baseline_risk": b["risk_factor_mean"],
    }


def meets_replay_goal(d: dict[str, float]) -> bool:
    """Success +5 points, collisions at most 0.8x, no off-road episode, lower risk factor."""
    return bool(d["success"] >= SUCCESS_MARGIN_PCT and d["collision"] <= COLLISION_RATIO * d["baseline_collision"]
                and d["offroad"] == 0.0 and d["risk"] < d["baseline_risk"])


def improves(d: dict[str, float]) -> bool:
    """Success higher, collision and outside-road rates not higher, risk factor lower than the baseline's."""
    return bool(d["success"] > 0.0 and d["collision"] <= d["baseline_collision"]
                and d["offroad"] <= d["baseline_offroad"] and d["risk"] < d["baseline_risk"])


def _describe(variant: str, d: dict[str, float]) -> str:
    return (f"{variant}: success {d['success']:+.1f} pts, collision {d['collision']:.1f}% vs "
            f"{d['baseline_collision']:.1f}%, outside road {d['offroad']:.1f}% vs {d['baseline_offroad']:.1f}%, "
            f"risk {d['risk']:.3f} vs {d['baseline_risk']:.3f}")


def family_goals(table: pd.DataFrame, family: str, constrained: Sequence[str]) -> list[Goal]:
    """The three goals on one family; the constraint variants and the baseline must be in ``table``."""
    replay = _means(table, family, "replay")
    variants = [v for v in constrained if v in replay.index]
    if BASELINE not in replay.index or not variants:
        return [Goal(family, "constraint variants vs baseline", False, "missing baseline or constraint variants")]
    deltas = {v: _deltas(replay, v) for v in variants}
    meeting = [v for v in variants if meets_replay_goal(deltas[v])]
    chosen = meeting[0] if meeting else max(variants, key=lambda v: (deltas[v]["success"], -deltas[v]["collision"]))
    goals = [Goal(family, "replay: a constraint variant +5 pts success, <=0.8x collisions, 0% outside road, "
                  "lower risk", bool(meeting), "; ".join(_describe(v, deltas[v]) for v in variants))]
    reactive = _means(table, family, "reactive")
    if BASELINE in reactive.index and chosen in reactive.index:
        d = _deltas(reactive, chosen)
        goals.append(Goal(family, f"reactive: {chosen} improves on the baseline in the same direction", improves(d),
                          _describe(chosen, d)))
    for traffic, m in (("replay", replay), ("reactive", reactive)):
        learned = [v for v in (BASELINE, *variants) if v in m.index]
        if REFERENCE not in m.index or not learned:
            continue
        best = max(learned, key=lambda v: m.loc[v, "success_pct_mean"])
        ours, ref = m.loc[best, "success_pct_mean"], m.loc[REFERENCE, "success_pct_mean"]
        goals.append(Goal(family, f"{traffic}: best learned variant at or above {REFERENCE}'s success rate",
                          bool(ours >= ref), f"{best} {ours:.1f}% vs {REFERENCE} {ref:.1f}%"))
    return goals


def goals_markdown(goals: Sequence[Goal]) -> str:
    """The goals as a Markdown table."""
    lines = ["| Family | Goal | Met | Measured |", "|---|---|---|---|"]
    lines += [f"| {g.family} | {g.goal} | {'yes' if g.met else '**no**'} | {g.figures} |" for g in goals]
    return "\n".join(lines)
