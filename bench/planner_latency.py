"""Latency of the planners' plan() (training throughput: bench/training_throughput.py).

plan(): on a realistic scene (``sumo_scenarios.handmade.intersection_roadmap``, a 4-arm
intersection with two lanes per direction, its junction lanes, crossings, and
``planner.synthetic.busy_scene``'s 24 agents: about 110 polylines within 60 m; 50 candidates of 3 s
at 10 Hz) with one torch thread, as in a closed-loop worker; ``idm`` and ``pdm`` on the same scene.
Prints the median and p95 in ms and exits non-zero when they miss issue 11's targets (learned:
median <= 1 ms, p95 <= 2 ms; idm and pdm: median <= 1 ms).

    .venv/bin/python bench/planner_latency.py [--checkpoint PATH] [--runs 300]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from planner.checkpoint import planner_payload, save_checkpoint
from planner.dataset import DataConfig
from planner.learned import LearnedPlanner
from planner.model import ConstraintPlanner, ModelConfig
from planner.registry import make_planner
from planner.synthetic import busy_scene
from planner.vectorize import vectorize
from sumo_scenarios.handmade import intersection_roadmap

LEARNED_P50_TARGET_MS = 1.0
LEARNED_P95_TARGET_MS = 2.0
RULES_P50_TARGET_MS = 1.0


def latency_ms(plan, scene, runs: int) -> tuple[float, float]:
    """Median and p95 (ms) of ``plan(scene)`` over ``runs`` calls after 20 warm-up calls."""
    for _ in range(20):
        plan(scene)
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        plan(scene)
        times.append(time.perf_counter() - t0)
    ms = np.asarray(times) * 1e3
    return float(np.median(ms)), float(np.percentile(ms, 95))


def plan_latency(checkpoint: Path | None, runs: int) -> tuple[float, float]:
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        if checkpoint is None:
            torch.manual_seed(0)
            model = ConstraintPlanner(ModelConfig())
            checkpoint = save_checkpoint(Path(tmp) / "bench.pt", planner_payload(model, "collision+offroad+stuck", DataConfig()))
        planner = LearnedPlanner(checkpoint)
        scene = busy_scene(intersection_roadmap())
        sv = vectorize(scene, planner.data_config.vectorize)
        plan = planner.plan(scene)
        print(f"scene: {sv.num_polylines} polylines ({len(sv.vectors)} vectors), {len(sv.targets)} target candidates, "
              f"{len(sv.stops)} stop candidates, {len(plan.candidates)} candidates of {plan.candidates.shape[1]} steps")
        return latency_ms(planner.plan, scene, runs)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, default=None, help="a trained checkpoint (default: an untrained model)")
    ap.add_argument("--runs", type=int, default=300)
    args = ap.parse_args()
    median, p95 = plan_latency(args.checkpoint, args.runs)
    ok = median <= LEARNED_P50_TARGET_MS and p95 <= LEARNED_P95_TARGET_MS
    print(f"learned plan(): median {median:.2f} ms (target <= {LEARNED_P50_TARGET_MS}), p95 {p95:.2f} ms "
          f"(target <= {LEARNED_P95_TARGET_MS}), 1 thread: {'ok' if ok else 'MISSED'}")
    for name in ("idm", "pdm"):
        median, p95 = latency_ms(make_planner(name).plan, busy_scene(intersection_roadmap()), args.runs)
        met = median <= RULES_P50_TARGET_MS
        ok &= met
        print(f"{name} plan(): median {median:.2f} ms (target <= {RULES_P50_TARGET_MS}), p95 {p95:.2f} ms: "
              f"{'ok' if met else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
