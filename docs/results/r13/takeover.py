"""At each episode's first plan (the ego still on its log): 3-s travel of the chosen plan, of the longest
candidate and of the candidate nearest the log, against the log's own.

    python docs/results/r13/takeover.py runs/val-ana learned-cos
"""

import sys

import numpy as np
import pandas as pd

from eval.store import ResultsStore
from sumo_scenarios.catalog import resolve_scenario


def travel(xy: np.ndarray, start: np.ndarray) -> float:
    return float(np.linalg.norm(xy[-1] - start))


def main(root: str, label: str) -> None:
    store = ResultsStore(root)
    episodes = pd.read_parquet(f"{root}/episodes.parquet")
    rows = []
    for r in episodes[episodes.planner.str.startswith("learned")].itertuples():
        steps = store.read_steps(f"{r.scenario_id.replace('/', '+')}__{label}__{r.traffic}__s{r.seed}")
        recording, scenario = resolve_scenario(r.scenario_id)
        tracks = recording.tracks(0.1)
        ego = tracks.index(scenario.ego_id)
        k0 = steps.plan_steps[0]
        j = int(round((steps.time_s[k0] - tracks.t0_s) / 0.1))
        log = tracks.states[ego, j + 1: j + 31, :2]
        start = steps.ego_states[k0, :2]
        cand = steps.candidates[0, : steps.n_candidates[0]]
        dist = np.array([travel(c[:, :2], start) for c in cand])
        nearest = int(np.argmin(((cand[:, : len(log), :2] - log[None]) ** 2).sum((-1, -2))))
        rows.append({"scenario": r.scenario_id, "success": bool(r.success), "v0": steps.ego_states[k0, 3],
                     "log": travel(log, start), "chosen": dist[steps.chosen[0]], "longest": dist.max(),
                     "nearest": dist[nearest], "chosen_is_nearest": steps.chosen[0] == nearest})
    t = pd.DataFrame(rows)
    print(t.round(2).to_string(index=False))
    print(f"chosen/log median {(t.chosen / t.log).median():.2f}, nearest/log {(t.nearest / t.log).median():.2f}, "
          f"longest/log {(t.longest / t.log).median():.2f}, chosen is nearest {t.chosen_is_nearest.mean():.2f}")
    moving = t[t.log > 5]
    print(f"log > 5 m: n {len(moving)}, chosen shorter than log by > 20%: {int((moving.chosen < 0.8 * moving.log).sum())}, "
          f"longest shorter than log by > 10%: {int((moving.longest < 0.9 * moving.log).sum())}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
