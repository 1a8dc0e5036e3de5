"""At each episode's first plan (the ego still on its log): 3-s travel of the chosen plan, of the longest
candidate and of the candidate nearest the log, against the log's own."""
import sys
import numpy as np, pandas as pd
from eval.store import ResultsStore
from sumo_scenarios.catalog import resolve_scenario
root, label = sys.argv[1], sys.argv[2]
st = ResultsStore(root)
d = pd.read_parquet(f"{root}/episodes.parquet")
rows = []
for r in d[d.planner_name.str.startswith("learned") if "planner_name" in d else d.planner.str.startswith("learned")].itertuples():
    key = f"{r.scenario_id.replace('/', '+')}__{label}__{r.traffic}__s{r.seed}"
    s = st.read_steps(key)
    rec, sc = resolve_scenario(r.scenario_id)
    tr = rec.tracks(0.1); e = tr.index(sc.ego_id)
    k0 = s.plan_steps[0]
    t_abs = s.time_s[k0]
    j = int(round((t_abs - tr.t0_s) / 0.1))
    log = tr.states[e, j + 1: j + 31, :2]
    cand = s.candidates[0, : s.n_candidates[0]]
    travel = lambda xy: np.linalg.norm(xy[-1] - s.ego_states[k0, :2])
    dist = np.array([travel(c[:, :2]) for c in cand])
    D = ((cand[:, : len(log), :2] - log[None]) ** 2).sum((-1, -2))
    rows.append(dict(scenario=r.scenario_id, success=bool(r.success), v0=s.ego_states[k0, 3], log=travel(log), chosen=dist[s.chosen[0]],
                     longest=dist.max(), nearest=dist[np.argmin(D)], chosen_is_nearest=s.chosen[0] == np.argmin(D)))
t = pd.DataFrame(rows)
pd.set_option("display.width", 200)
print(t.round(2).to_string(index=False))
print("chosen/log median %.2f, nearest/log %.2f, longest/log %.2f, chosen is nearest %.2f" % (
    (t.chosen / t.log).median(), (t.nearest / t.log).median(), (t.longest / t.log).median(), t.chosen_is_nearest.mean()))
moving = t[t.log > 5]
print("log > 5 m: n %d, chosen shorter than log by > 20%%: %d, longest shorter than log by > 10%%: %d" % (
    len(moving), int((moving.chosen < 0.8 * moving.log).sum()), int((moving.longest < 0.9 * moving.log).sum())))
