"""Training throughput against the model's own cost (issue 11): is everything outside the network
small?

In one run, on the same batches of the bundled training split (``ind`` and ``trafficjams``; the tiny
family when they are not built), one torch thread:

- model only: forward, loss, backward and Adam on batches collated beforehand, with constraint
  labels computed beforehand (the network's compute floor);
- full step: what ``conplan train`` does per batch: collate the samples, forward, label the
  candidates against the logged futures, loss, backward, Adam.

Prints samples/s of both, their ratio, a breakdown of the full step, what one sample costs the model,
and the per-epoch time of the bundled training split; exits non-zero when the full step is below
``TARGET_RATIO`` of the model-only throughput. ``--configs`` also measures the model-only cost of
the vectorisation choices that set a scene's size (``CONFIGS``) on a few scenarios of each family.

    .venv/bin/python bench/training_throughput.py [--steps 12] [--batch-size 128] [--samples-cache DIR] [--configs]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from planner.dataset import DataConfig, PlannerDataset, build_dataset
from planner.losses import LossWeights, total_loss
from planner.model import ConstraintPlanner, ModelConfig
from planner.train import label_batch
from planner.variants import label_kinds
from sumo_scenarios.errors import DataError

TARGET_RATIO = 0.8
VARIANT = "collision+offroad+stuck"
CONFIGS = {
    "default (60 m, 2 m spacing, 40 m segments)": {},
    "map radius 40 m": {"map_radius_m": 40.0},
    "vector spacing 4 m": {"vector_spacing_m": 4.0},
    "segments of 10 vectors": {"max_segment_vectors": 10},
    "at most 64 map polylines": {"max_map_polylines": 64},
}
"""VectorizeConfig choices that set how many vectors and polylines a scene has."""


def training_data(cache: Path) -> tuple[PlannerDataset, str]:
    """The bundled training split's samples (cached in ``cache``), or the tiny family's."""
    from sumo_scenarios.catalog import select_scenarios

    try:
        pairs = select_scenarios("ind:train,trafficjams:train")
        name = "ind + trafficjams train split"
    except DataError:
        from sumo_scenarios.tiny import build_tiny

        rec = build_tiny(Path(tempfile.mkdtemp()))[0]
        pairs, name = [(rec, sc) for sc in rec.scenarios], "tiny family (the bundled families are not built)"
    return build_dataset(pairs, DataConfig(), cache), name


class Trainer:
    """An untrained model and its optimiser; ``step`` times one training step's parts."""

    def __init__(self):
        torch.manual_seed(0)
        self.model = ConstraintPlanner(ModelConfig())
        self.model.train()
        self.opt = torch.optim.Adam(self.model.parameters(), lr=1e-3)
        self.kinds, self.weights = label_kinds(VARIANT), LossWeights()

    def labels(self, batch) -> torch.Tensor:
        with torch.no_grad():
            return label_batch(self.model(batch.inputs, gt_target=batch.gt[:, -1, :2]), batch, self.kinds)[0]

    def step(self, batch, labels: torch.Tensor | None = None) -> dict[str, float]:
        """One training step, labelling the candidates inside (as training does) when ``labels`` is
        None. Seconds per part."""
        t0 = time.perf_counter()
        out = self.model(batch.inputs, gt_target=batch.gt[:, -1, :2])
        t1 = time.perf_counter()
        if labels is None:
            labels = label_batch(out, batch, self.kinds)[0]
        t2 = time.perf_counter()
        loss = total_loss(out, batch.inputs, batch.gt, labels, self.weights, balanced_constraint=True)[0]
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return {"forward": t1 - t0, "labels": t2 - t1, "loss, backward, Adam": time.perf_counter() - t2}


def model_only_rate(ds: PlannerDataset, steps: int, batch_size: int) -> float:
    """Samples/s of forward, loss, backward and Adam on pre-collated batches with fixed labels."""
    trainer = Trainer()
    rng = np.random.default_rng(0)
    batches = [ds.batch(rng.integers(0, len(ds), batch_size).tolist()) for _ in range(steps + 1)]
    labels = [trainer.labels(b) for b in batches]
    trainer.step(batches[0], labels[0])  # warm-up
    elapsed = sum(sum(trainer.step(b, y).values()) for b, y in zip(batches[1:], labels[1:], strict=True))
    return steps * batch_size / elapsed


def config_table(steps: int, batch_size: int) -> None:
    """Model-only cost and scene size of each of ``CONFIGS`` on 6 training scenarios per family."""
    from sumo_scenarios.catalog import select_scenarios

    pairs = select_scenarios("ind:train:6,trafficjams:train:6")
    print("\n| vectorisation | vectors per sample | polylines per sample | model only (samples/s) | ratio |")
    print("| --- | --- | --- | --- | --- |")
    base = None
    for name, change in CONFIGS.items():
        config = DataConfig(vectorize=replace(DataConfig().vectorize, **change))
        ds = build_dataset(pairs, config)
        rate = model_only_rate(ds, steps, batch_size)
        base = base or rate
        vectors = np.diff(ds.a["vector_offsets"]).mean()
        print(f"| {name} | {vectors:.0f} | {ds.a['polyline_counts'].mean():.0f} | {rate:.0f} | {rate / base:.2f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=12, help="timed batches per measurement")
    ap.add_argument("--batch-size", type=int, default=128)
    ap.add_argument("--samples-cache", type=Path, default=Path("runs/bench/samples"))
    ap.add_argument("--configs", action="store_true", help="also the model's cost under other vectorisations")
    args = ap.parse_args()
    torch.set_num_threads(1)
    ds, name = training_data(args.samples_cache)
    rng = np.random.default_rng(0)
    indices = [rng.integers(0, len(ds), args.batch_size).tolist() for _ in range(args.steps + 2)]
    trainer = Trainer()
    batches = [ds.batch(i) for i in indices]
    fixed = [trainer.labels(b) for b in batches]
    # Interleaved rounds so that a change of machine load hits both alike.
    model_s, full_s = 0.0, 0.0
    parts: dict[str, float] = {}
    for k, (idx, b, labels) in enumerate(zip(indices, batches, fixed, strict=True)):
        t0 = time.perf_counter()
        trainer.step(b, labels)
        t1 = time.perf_counter()
        collated = ds.batch(idx)
        t2 = time.perf_counter()
        got = trainer.step(collated)
        t3 = time.perf_counter()
        if k >= 2:  # warm-up
            model_s += t1 - t0
            full_s += t3 - t1
            for key, v in {"collate": t2 - t1, **got}.items():
                parts[key] = parts.get(key, 0.0) + v
    n = args.steps * args.batch_size
    model_rate, full_rate = n / model_s, n / full_s
    ratio = full_rate / model_rate
    print(f"data: {name}, {len(ds)} samples; batch {args.batch_size}, {args.steps} timed batches, 1 thread")
    print(f"model only: {model_rate:.0f} samples/s ({1e3 / model_rate:.2f} ms per sample: forward, loss, backward, Adam)")
    print(f"full step:  {full_rate:.0f} samples/s")
    for key, v in parts.items():
        print(f"  {key:22s} {1e3 * v / args.steps:7.1f} ms per batch ({100 * v / full_s:4.1f} %)")
    print(f"one epoch of the split: {len(ds) / full_rate / 60:.1f} min at the full step's rate")
    ok = ratio >= TARGET_RATIO
    print(f"full step / model only = {ratio:.2f} (target >= {TARGET_RATIO}): {'ok' if ok else 'MISSED'}")
    if args.configs:
        config_table(args.steps, args.batch_size)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
