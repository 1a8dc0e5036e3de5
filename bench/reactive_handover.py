"""Reactive against replayed traffic with the expert ego: collision rates and hand-over figures.

With the expert ego (it follows its own log) SUMO's drivers have little to react to, so reactive
traffic should add few collisions and keep the released vehicles near their logs. Per dataset row
(``ind``, ``trafficjams`` without NGSIM, ``ngsim-i80``) this runs N test scenarios under both modes
and prints the collision rates and the hand-over figures of bridge/handover.py, among them the
along-path drift of released vehicles 5 s after their release.

    python bench/reactive_handover.py [--n 20] [--datasets ind,trafficjams,ngsim-i80] [--modes replay,reactive]
        [--car-follow-model IDM] [--csv out.csv]
"""

from __future__ import annotations

import argparse
import random
import time

import numpy as np
import pandas as pd

from bridge.episode import EpisodeConfig, run_episode
from bridge.handover import HandoverTrace, handover_figures
from bridge.session import CAR_FOLLOW_MODEL
from planner.rules.expert import ExpertPlanner
from sumo_scenarios.catalog import select_scenarios
from sumo_scenarios.geometry import make_boxes
from sumo_scenarios.log import VEHICLE_KINDS

DATASETS = {"ind": ("ind:test", ""), "trafficjams": ("trafficjams:test", "jam"),
            "ngsim-i80": ("trafficjams:test", "ngsim-i80")}


def scenarios_of(dataset: str, n: int):
    """N test scenarios of a dataset row, drawn by a fixed-seed shuffle."""
    selection, prefix = DATASETS[dataset]
    pairs = [(r, s) for r, s in select_scenarios(selection) if s.recording_id.startswith(prefix)]
    random.Random(0).shuffle(pairs)
    return pairs[:n]


def _old_release_steps(result, tracks, history_steps: int, roadmap) -> np.ndarray:
    """The release steps of the code before issue 14, which released every vehicle whose windowed
    track map-matched at the first step after the history (bridge.traffic.route_edges of that code)."""
    from bridge.traffic import route_edges

    trace = result.trace
    out = np.full(len(trace.agent_ids), -1)
    if result.traffic != "reactive":
        return out
    for i, agent_id in enumerate(trace.agent_ids):
        a = tracks.index(agent_id)
        present = np.flatnonzero(trace.agent_valid[i, history_steps:])
        if tracks.kinds[a] in VEHICLE_KINDS and len(present) and route_edges(roadmap, tracks, a):
            out[i] = history_steps + present[0]
    return out


def figures(recording, scenario, result) -> dict:
    """The hand-over figures of one episode: the result's own, or for the code before issue 14
    (no ``handover`` in its results) computed from its trace and its log."""
    if hasattr(result, "handover"):
        return result.handover
    trace = result.trace
    steps = trace.ego_states.shape[0]
    t0 = scenario.start_s - scenario.history_s
    tracks = recording.tracks(trace.dt_s).window(t0, t0 + (steps - 1) * trace.dt_s)
    history_steps = int(round(scenario.history_s / trace.dt_s))
    rows = [tracks.index(a) for a in trace.agent_ids]
    release = _old_release_steps(result, tracks, history_steps, recording.roadmap)
    ego_boxes = make_boxes(*trace.ego_states[:, :3].T, *trace.ego_size)
    expert_boxes = make_boxes(*trace.expert_states[:, :3].T, *trace.ego_size)
    h = HandoverTrace(trace.dt_s, trace.agent_states, trace.agent_valid, tracks.states[rows], tracks.valid[rows],
                      trace.agent_sizes, release, release >= 0, np.zeros(len(release), dtype=bool), ego_boxes,
                      expert_boxes)
    return {**handover_figures(h), "handed_over": int((release >= 0).sum())}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=20)
    p.add_argument("--datasets", default=",".join(DATASETS))
    p.add_argument("--modes", default="replay,reactive")
    p.add_argument("--car-follow-model", default=None,
                   help=f"SUMO's model of the released drivers (default: the bridge's, {CAR_FOLLOW_MODEL})")
    p.add_argument("--csv", default=None)
    args = p.parse_args()
    model = {} if args.car_follow_model is None else {"car_follow_model": args.car_follow_model}
    rows = []
    for dataset in args.datasets.split(","):
        for recording, scenario in scenarios_of(dataset, args.n):
            for mode in args.modes.split(","):
                t = time.perf_counter()
                config = EpisodeConfig(traffic=mode, keep_trace=True, **model)
                result = run_episode(recording, scenario, ExpertPlanner(), config)
                rows.append({"dataset": dataset, "scenario": scenario.id, "traffic": mode,
                             "collision": result.metrics["collision"], "success": result.metrics["success"],
                             **figures(recording, scenario, result), "wall_s": time.perf_counter() - t})
    df = pd.DataFrame(rows)
    if args.csv:
        df.to_csv(args.csv, index=False)
    summary = df.groupby(["dataset", "traffic"], sort=False).agg(
        episodes=("scenario", "size"), collision_pct=("collision", lambda c: 100 * c.mean()),
        success_pct=("success", lambda c: 100 * c.mean()), handed_over=("handed_over", "sum"),
        kept_replayed=("kept_replayed", "sum"), vanished=("vanished", "sum"), left_net=("left_net", "sum"),
        pose_err_max_m=("release_pose_error_max_m", "max"), overlaps=("release_overlaps", "sum"),
        emergency=("emergency_brakes", "sum"),
        drift_5s_m=("drift_5s_m", lambda d: np.nansum(d * df.loc[d.index, "drift_5s_n"])
                    / max(df.loc[d.index, "drift_5s_n"].sum(), 1)),
        drift_n=("drift_5s_n", "sum"), wall_s=("wall_s", "sum"))
    print(summary.round(2).to_string())


if __name__ == "__main__":
    main()
