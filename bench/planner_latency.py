"""Latency of the learned planner's plan() and training throughput.

plan(): on a realistic scene (a 4-arm intersection with two lanes per direction, its junction lanes,
crossings and 24 agents: about 100 polylines within 60 m; 50 candidates of 3 s at 10 Hz) with one
torch thread, as in a closed-loop worker. Prints the median and p95 in ms and exits non-zero when
they miss the targets (median <= 5 ms, p95 <= 10 ms).

Training: samples per second of full training steps (forward, labels, loss, backward, Adam) with two
threads, on the tiny family's recording when SUMO's programs are there (``--no-train`` skips it).

    .venv/bin/python bench/planner_latency.py [--checkpoint PATH] [--runs 300] [--no-train]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely
import torch

from planner.checkpoint import planner_payload, save_checkpoint
from planner.dataset import DataConfig
from planner.learned import LearnedPlanner
from planner.model import ConstraintPlanner, ModelConfig
from planner.scene import DT_S, Scene, StateHistory
from planner.vectorize import vectorize
from sumo_scenarios.roadmap import Lane, RoadMap
from sumo_scenarios.route import route_centerline

MEDIAN_TARGET_MS = 5.0
P95_TARGET_MS = 10.0
ARM_M = 150.0
LANE_W = 3.2
JUNCTION_M = 10.0  # half size of the junction square


def _lane(lid, edge, index, shape, succ=(), function="", allowed=("passenger",)):
    return Lane(lid, edge, index, np.asarray(shape, float), LANE_W, 13.9, frozenset(allowed), function, tuple(succ))


def intersection() -> RoadMap:
    """Four arms (W, E, N, S) of two lanes per direction meeting in a junction square, with internal
    lanes for every straight and turning movement and a crossing on each arm."""
    dirs = {"E": 0.0, "N": math.pi / 2, "W": math.pi, "S": -math.pi / 2}
    lanes: list[Lane] = []
    rot = {k: np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) for k, a in dirs.items()}
    ends: dict[tuple[str, str, int], np.ndarray] = {}
    for arm, r in rot.items():
        for i in range(2):
            off = (i + 0.5) * LANE_W
            # Incoming: from the arm's far end towards the junction, on the right-hand side.
            inc = np.array([[ARM_M, off], [JUNCTION_M, off]]) @ r.T
            out = np.array([[JUNCTION_M, -off], [ARM_M, -off]]) @ r.T
            ends[(arm, "in", i)] = inc
            ends[(arm, "out", i)] = out
    for arm in dirs:
        for i in range(2):
            succ = []
            for to in dirs:
                if to == arm:
                    continue
                a, b = ends[(arm, "in", i)][-1], ends[(to, "out", i)][0]
                mid = (a + b) / 2 * 0.5  # bend the turning lanes towards the centre
                lid = f":J_{arm}{to}{i}"
                lanes.append(_lane(lid, ":J", i, [a, mid, b], [f"{to}out_{i}"], function="internal"))
                succ.append(lid)
            lanes.append(_lane(f"{arm}in_{i}", f"{arm}in", i, ends[(arm, "in", i)], succ))
            lanes.append(_lane(f"{arm}out_{i}", f"{arm}out", i, ends[(arm, "out", i)]))
        c = np.array([[JUNCTION_M + 3.0, -2 * LANE_W], [JUNCTION_M + 3.0, 2 * LANE_W]]) @ rot[arm].T
        lanes.append(_lane(f":C{arm}", f":C{arm}", 0, c, function="crossing", allowed=("pedestrian",)))
    by_id = {ln.id: ln for ln in lanes}
    drivable = [ln for ln in lanes if ln.drivable]
    area = shapely.union_all([ln.polygon() for ln in drivable] + [shapely.box(-JUNCTION_M, -JUNCTION_M, JUNCTION_M, JUNCTION_M)])
    shapely.prepare(area)
    tree = shapely.STRtree([shapely.LineString(ln.shape) for ln in drivable])
    return RoadMap(Path("bench-intersection"), by_id, {}, area, tuple(shapely.bounds(area).tolist()), tree,
                   tuple(ln.id for ln in drivable))


def busy_scene(roadmap: RoadMap, n_agents: int = 24, seed: int = 0) -> Scene:
    """The ego approaching the junction from W at 10 m/s, agents on every lane around it."""
    rng = np.random.default_rng(seed)
    h = 11
    t = DT_S * np.arange(h - 1, -1, -1)

    def history(lane: Lane, s_now: float, speed: float) -> np.ndarray:
        p0, p1 = lane.shape[0], lane.shape[-1]
        d = (p1 - p0) / np.linalg.norm(p1 - p0)
        s = s_now - speed * t
        xy = p0 + s[:, None] * d
        return np.column_stack([xy, np.full(h, math.atan2(d[1], d[0])), np.full(h, speed)])

    normal = [ln for ln in roadmap.lanes.values() if ln.function == "" and ln.id != "Win_1"]
    states = [history(normal[i % len(normal)], rng.uniform(5.0, 50.0), rng.uniform(0.0, 12.0)) for i in range(n_agents)]
    ego = history(roadmap.lanes["Win_1"], ARM_M - 25.0, 10.0)
    agents = StateHistory(tuple(f"a{i}" for i in range(n_agents)), ("car",) * n_agents, np.array(states),
                          np.tile([4.5, 1.8], (n_agents, 1)), np.ones((n_agents, h), dtype=bool))
    route = ("Win_1", ":J_WE1", "Eout_1")
    return Scene(0.0, DT_S, "bench", "ego", ego, np.ones(h, dtype=bool), np.array([4.5, 1.8]), agents, roadmap,
                 route, route_centerline(roadmap, route), np.array([ARM_M, -1.5 * LANE_W]))


def plan_latency(checkpoint: Path | None, runs: int) -> tuple[float, float]:
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        if checkpoint is None:
            torch.manual_seed(0)
            model = ConstraintPlanner(ModelConfig())
            checkpoint = save_checkpoint(Path(tmp) / "bench.pt", planner_payload(model, "collision+offroad+stuck", DataConfig()))
        planner = LearnedPlanner(checkpoint)
        scene = busy_scene(intersection())
        sv = vectorize(scene)
        plan = planner.plan(scene)
        print(f"scene: {sv.num_polylines} polylines ({len(sv.vectors)} vectors), {len(sv.targets)} target candidates, "
              f"{len(plan.candidates)} candidates of {plan.candidates.shape[1]} steps")
        for _ in range(20):
            planner.plan(scene)
        times = []
        for _ in range(runs):
            t0 = time.perf_counter()
            planner.plan(scene)
            times.append(time.perf_counter() - t0)
    ms = np.asarray(times) * 1e3
    return float(np.median(ms)), float(np.percentile(ms, 95))


def training_throughput(steps: int = 10, batch_size: int = 32) -> float:
    from planner.dataset import build_dataset
    from planner.losses import LossWeights
    from planner.train import train_step
    from planner.variants import label_kinds
    from sumo_scenarios.tiny import build_tiny

    torch.set_num_threads(2)
    with tempfile.TemporaryDirectory() as tmp:
        rec = build_tiny(Path(tmp))[0]
        ds = build_dataset([(rec, sc) for sc in rec.scenarios], DataConfig())
        torch.manual_seed(0)
        model = ConstraintPlanner(ModelConfig())
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        gen = torch.Generator().manual_seed(0)
        kinds = label_kinds("collision+offroad+stuck")
        batches = [ds.batch([(i * batch_size + j) % len(ds) for j in range(batch_size)]) for i in range(steps + 2)]
        for b in batches[:2]:
            train_step(model, opt, b, kinds, LossWeights(), gen)
        t0 = time.perf_counter()
        for b in batches[2:]:
            train_step(model, opt, b, kinds, LossWeights(), gen)
        return steps * batch_size / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, default=None, help="a trained checkpoint (default: an untrained model)")
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--no-train", action="store_true", help="skip the training throughput")
    args = ap.parse_args()
    median, p95 = plan_latency(args.checkpoint, args.runs)
    ok = median <= MEDIAN_TARGET_MS and p95 <= P95_TARGET_MS
    print(f"plan(): median {median:.2f} ms (target <= {MEDIAN_TARGET_MS}), p95 {p95:.2f} ms "
          f"(target <= {P95_TARGET_MS}), 1 thread: {'ok' if ok else 'MISSED'}")
    if not args.no_train:
        print(f"training: {training_throughput():.0f} samples/s (batch 32, 2 threads)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
