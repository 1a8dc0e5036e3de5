"""How far behind its log the ego falls after take-over, where the log brakes (issue 10, thirteenth
round: braking compounds over replans), and how each episode fails.

For every episode of a planner (its label, or the start of it) in an eval directory run with ``--steps``: the ego's speed minus the
log's 1 and 2 s after the first plan, over the episodes whose log slows by more than 1 m/s between
1 and 2 s after it; and the count of failures by kind (collision, off-road, stuck, none of those
flags: short of the goal).

    python docs/results/r14/lag.py runs/val-cu learned:cu
"""

import sys

import numpy as np
import pandas as pd

from eval.store import ResultsStore
from sumo_scenarios.catalog import resolve_scenario


def main(root: str, label: str) -> None:
    store = ResultsStore(root)
    episodes = pd.read_parquet(f"{root}/episodes.parquet")
    episodes = episodes[episodes.planner.str.startswith(label)]
    rows = []
    for r in episodes.itertuples():
        steps = store.read_steps(r.key)
        recording, scenario = resolve_scenario(r.scenario_id)
        tracks = recording.tracks(0.1)
        ego = tracks.index(scenario.ego_id)
        k0 = int(steps.plan_steps[0])
        j0 = int(round((steps.time_s[k0] - tracks.t0_s) / 0.1))
        row = {"scenario": r.scenario_id, "success": bool(r.success)}
        for lag_s in (1, 2):
            k, j = k0 + 10 * lag_s, j0 + 10 * lag_s
            if k < len(steps.ego_states) and j < tracks.steps and tracks.valid[ego, j]:
                row[f"log_v{lag_s}"] = tracks.states[ego, j, 3]
                row[f"dv{lag_s}"] = steps.ego_states[k, 3] - tracks.states[ego, j, 3]
        row["kind"] = ("collision" if r.collision else "offroad" if r.offroad else "stuck" if r.stuck
                       else "short" if not r.success else "success")
        rows.append(row)
    t = pd.DataFrame(rows)
    braking = t[(t.log_v1 - t.log_v2) > 1.0]
    print(f"{label}: {len(t)} episodes; outcomes {t.kind.value_counts().to_dict()}")
    print(f"log brakes by > 1 m/s between 1 and 2 s after take-over: {len(braking)} episodes; ego minus log speed "
          f"at 1 s {np.nanmean(braking.dv1):+.2f} m/s, at 2 s {np.nanmean(braking.dv2):+.2f} m/s; "
          f"over all: {np.nanmean(t.dv1):+.2f} / {np.nanmean(t.dv2):+.2f} m/s")


if __name__ == "__main__":
    main(*sys.argv[1:3])
