"""Training of one planner variant: one flat loop (nanoGPT style), validation every epoch, the best
checkpoint kept, resumable and deterministic under a seed.

Per batch (the paper's Algorithm 1 inside TNT's training): forward the batch (teacher-forced motion
for the ground-truth target, the top-M targets' trajectories for scoring), label the generated
candidates against the log (planner.labels), and take one Adam step on the weighted loss.

Validation score (lower is better, used to keep ``best.pt``): the ADE of the selected trajectory in
metres plus ``VIOLATION_PENALTY_M`` times the share of scenes whose selected trajectory collides,
leaves the map or is stuck, so that a variant is not rewarded for imitating closely into a collision.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from planner.checkpoint import load_checkpoint, planner_payload, save_checkpoint
from planner.dataset import Batch, DataConfig, PlannerDataset, build_dataset
from planner.labels import (
    LABEL_SCHEMES,
    STUCK_DISTANCE_M,
    LabelKinds,
    Violations,
    constraint_labels,
)
from planner.losses import LossWeights, positive_target, total_loss, trained_weights
from planner.model import ConstraintPlanner, ModelConfig, ModelInput, ModelOutput
from planner.onpolicy import OnPolicyConfig, collect
from planner.variants import DEFAULT_VARIANT, label_kinds, uses_constraint
from planner.vectorize import COS, SIN, SPEED, X0, Y1, states_to_map_frame
from sumo_scenarios.errors import DataError
from sumo_scenarios.recording import Recording, Scenario
from sumo_scenarios.roadmap import load_roadmap

VIOLATION_PENALTY_M = 5.0
"""What a violating choice costs in the validation score: as much as being 5 m off on average."""
TARGET_HIT_M = 2.0
"""A target within 2 m of the ground-truth endpoint is a hit (Argoverse's miss threshold)."""
VALIDATION_BATCH = 64
FINISHED_STAMP = "finished"
"""The file a run directory holds once its training is done (make train's target, the experiment's test)."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run. Paper: 70 epochs, batch 128; TNT/VectorNet: Adam, lr 1e-3, step decay by 0.3
    (VectorNet every 5 of 25 epochs; over the paper's 70 epochs every 20, so that the last 30 epochs
    still learn at 1e-4 and 3e-5)."""

    out_dir: str
    variant: str = DEFAULT_VARIANT
    seed: int = 0
    epochs: int = 70
    batch_size: int = 128
    learning_rate: float = 1e-3
    lr_decay: float = 0.3
    lr_decay_every_epochs: int = 20
    threads: int = 2
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossWeights = field(default_factory=LossWeights)
    data: DataConfig = field(default_factory=DataConfig)
    ego_history_dropout: float = 0.0  # share of training scenes whose ego history is dropped (ChauffeurNet)
    labels: str = "all"  # planner.labels.LABEL_SCHEMES: "all" (issue 10) or "paper"
    oversample: bool = True  # rare manoeuvres drawn more often (sample_weights)
    onpolicy: OnPolicyConfig = field(default_factory=OnPolicyConfig)  # c taught on its own drives (planner.onpolicy)
    closed_loop_every_epochs: int = 2  # with a closed-loop validator: how often it runs
    cache_dir: str | None = None  # vectorised samples; None: <out_dir>/samples
    resume: str | None = None  # a checkpoint (last.pt) to continue from
    progress: bool = True

    def __post_init__(self):
        label_kinds(self.variant)
        if (self.epochs < 1 or self.batch_size < 1 or self.threads < 1 or not self.learning_rate > 0
                or self.lr_decay_every_epochs < 1 or not 0.0 <= self.ego_history_dropout < 1.0
                or self.labels not in LABEL_SCHEMES or self.closed_loop_every_epochs < 1):
            raise ValueError(f"bad TrainConfig: {self}")


# ------------------------------------------------------------------------------------- labels

def label_batch(out: ModelOutput, batch: Batch, kinds: LabelKinds,
                scheme: str = "all") -> tuple[torch.Tensor, list[Violations]]:
    """Constraint labels (B, N) of the candidates (-1 at masked slots) and each scene's violations
    (over its unmasked candidates, in order), computed on the map-frame candidates against the
    logged futures."""
    traj = out.trajectories.detach().cpu().numpy()
    gt = batch.gt.numpy()
    keep = out.candidate_mask.cpu().numpy()
    labels = np.full(keep.shape, -1, dtype=np.int64)
    found = []
    areas = {path: load_roadmap(path).drivable_area for path in set(batch.net_paths)}
    for b in range(len(keep)):
        idx = np.flatnonzero(keep[b])
        pose = batch.ego_pose[b]
        area = areas[batch.net_paths[b]]
        v = constraint_labels(states_to_map_frame(traj[b, idx], pose), states_to_map_frame(gt[b], pose), pose[:2],
                              batch.ego_size[b], batch.agent_boxes[b], area, kinds, scheme)
        labels[b, idx] = v.labels
        found.append(v)
    return torch.from_numpy(labels), found


DEPARTURE_SPEED_MPS = 0.5
TURN_RAD = 0.35
DEPARTURE_WEIGHT = 4.0
TURN_WEIGHT = 2.0
"""Departures from standstill were 3 % of the training samples and turns few; drawn this many times
as often, they weigh in training as a planner needs them in closed loop."""


def sample_weights(ds: PlannerDataset) -> np.ndarray:
    """(n,) how often each sample is drawn: a departure (the ego below ``DEPARTURE_SPEED_MPS`` and its
    log moving at least 1 m) ``DEPARTURE_WEIGHT``, a turn (heading change over the horizon above
    ``TURN_RAD``) ``TURN_WEIGHT``, the rest 1."""
    gt = ds.a["gt"]
    moved = np.linalg.norm(gt[:, -1, :2], axis=-1)
    departure = (ds.a["ego_speed"] < DEPARTURE_SPEED_MPS) & (moved >= STUCK_DISTANCE_M)
    turn = np.abs(gt[:, -1, 2]) > TURN_RAD
    return np.where(departure, DEPARTURE_WEIGHT, np.where(turn, TURN_WEIGHT, 1.0))


def drop_ego_history(inp: ModelInput, rate: float, generator: torch.Generator) -> ModelInput:
    """ChauffeurNet's past-motion dropout: in a random ``rate`` of the scenes the ego's history vectors
    become zero-length at its current pose (heading along x, its current speed), so that the planner
    cannot learn to continue its own past motion (the copycat loop of closed-loop imitation)."""
    if rate <= 0.0:
        return inp
    p_max = inp.polyline_mask.shape[1]
    slot = inp.polyline_slot[inp.polyline]
    scene = torch.div(slot, p_max, rounding_mode="floor")
    drop = torch.rand(inp.batch_size, generator=generator) < rate
    sel = (slot % p_max == 0) & drop[scene]
    vectors = inp.vectors.clone()
    vectors[sel, X0:Y1 + 1] = 0.0
    vectors[sel, COS] = 1.0
    vectors[sel, SIN] = 0.0
    vectors[sel, SPEED] = inp.ego_speed[scene[sel]]
    return replace(inp, vectors=vectors)


def train_step(model: ConstraintPlanner, opt: torch.optim.Optimizer, batch: Batch, kinds: LabelKinds,
               weights: LossWeights, mask_generator: torch.Generator, ego_history_dropout: float = 0.0,
               scheme: str = "all", imitation: bool = True) -> dict[str, float]:
    """One step of Algorithm 1: forward, label the generated candidates, one optimiser step.
    Returns the loss and each of its terms. ``imitation=False`` (on-policy samples, which no expert
    drove) trains the constraint stream and node completion only."""
    model.train()
    inputs = drop_ego_history(batch.inputs, ego_history_dropout, mask_generator)
    batch = replace(batch, inputs=inputs)
    gt_target = batch.gt[:, -1, :2] if imitation else None
    out = model(batch.inputs, gt_target=gt_target, node_mask=model.node_mask(batch.inputs, mask_generator))
    labels = label_batch(out, batch, kinds, scheme)[0] if model.use_constraint else None
    loss, parts = total_loss(out, batch.inputs, batch.gt, labels, weights, balanced_constraint=scheme == "all",
                             imitation=imitation, logged=batch.logged)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    return {"loss": float(loss.detach()), **parts}


# ------------------------------------------------------------------------------------ metrics

def auroc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve of binary ``labels`` by ``scores`` (ties share ranks); NaN when one
    class is missing."""
    pos, neg = int(labels.sum()), int((1 - labels).sum())
    if pos == 0 or neg == 0:
        return float("nan")
    order = np.argsort(scores, kind="stable")
    ranks = np.empty(len(scores))
    ranks[order] = np.arange(1, len(scores) + 1)
    s_sorted = scores[order]
    # Average the ranks of tied scores.
    _, start, counts = np.unique(s_sorted, return_index=True, return_counts=True)
    for st, c in zip(start, counts, strict=True):
        if c > 1:
            ranks[order[st: st + c]] = st + (c + 1) / 2.0
    return float((ranks[labels == 1].sum() - pos * (pos + 1) / 2.0) / (pos * neg))


def evaluate(model: ConstraintPlanner, ds: PlannerDataset, kinds: LabelKinds, scheme: str = "all") -> dict[str, float]:
    """Validation metrics: ADE/FDE of the selected trajectory, minADE/minFDE over the candidates,
    target hit rates, how often argmax r is the candidate nearest the log, the motion candidates'
    endpoint-to-target gap, the selected trajectory's violation rate, constraint AUROC and accuracy
    on the labelled candidates, and the validation score."""
    model.eval()
    sums: dict[str, float] = {}
    c_all, y_all = [], []
    n = 0
    with torch.no_grad():
        for lo in range(0, len(ds), VALIDATION_BATCH):
            batch = ds.batch(range(lo, min(lo + VALIDATION_BATCH, len(ds))))
            out = model(batch.inputs)
            labels, viol = label_batch(out, batch, kinds, scheme)
            gt = batch.gt[..., :2]
            keep = out.candidate_mask
            err = torch.linalg.norm(out.trajectories[..., :2] - gt[:, None], dim=-1)  # (B, N, T)
            ade = err.mean(-1).masked_fill(~keep, float("inf"))
            fde = err[..., -1].masked_fill(~keep, float("inf"))
            chosen = out.probabilities.argmax(dim=1)
            reward_top = out.rewards.masked_fill(~keep, -math.inf).argmax(dim=1)
            rows = torch.arange(len(chosen))
            sel_targets = torch.gather(batch.inputs.targets + out.target_offsets, 1,
                                       out.selected[..., None].expand(-1, -1, 2))
            tdist = torch.linalg.norm(sel_targets - gt[:, -1][:, None], dim=-1).masked_fill(~out.selected_mask, math.inf)
            m = out.controls.shape[1]
            reach = torch.linalg.norm(out.trajectories[:, :m, -1, :2] - out.target_points, dim=-1)
            # Position of the chosen candidate among the scene's unmasked ones (the violations' order).
            rank = (keep.cumsum(dim=1) - 1)[rows, chosen].tolist()
            violated = np.array([v.any[r] for v, r in zip(viol, rank, strict=True)])
            pos = positive_target(batch.inputs.targets, batch.inputs.target_mask, gt[:, -1])
            part = {
                "ade_m": ade[rows, chosen].sum(), "fde_m": fde[rows, chosen].sum(),
                "min_ade_m": ade.min(dim=1).values.sum(), "min_fde_m": fde.min(dim=1).values.sum(),
                "target_hit_top1": (tdist[:, 0] <= TARGET_HIT_M).float().sum(),
                "target_hit_m": (tdist.min(dim=1).values <= TARGET_HIT_M).float().sum(),
                "target_candidate_top1": (out.target_logits.argmax(dim=1) == pos).float().sum(),
                "reward_top_is_nearest": (reward_top == ade.argmin(dim=1)).float().sum(),
                "endpoint_target_gap_m": ((reach * out.selected_mask).sum(1) / out.selected_mask.sum(1).clamp(min=1)).sum(),
                "selected_violation_rate": float(violated.sum()),
            }
            for k, v in part.items():
                sums[k] = sums.get(k, 0.0) + float(v)
            n += len(chosen)
            labelled = labels >= 0
            c_all.append(out.constraints[labelled].numpy())
            y_all.append(labels[labelled].numpy())
    metrics = {k: v / max(n, 1) for k, v in sums.items()}
    c = np.concatenate(c_all) if c_all else np.zeros(0)
    y = np.concatenate(y_all) if y_all else np.zeros(0)
    metrics["constraint_auroc"] = auroc(c, y) if model.use_constraint else float("nan")
    metrics["constraint_accuracy"] = float(((c >= 0.5) == (y == 1)).mean()) if model.use_constraint and len(y) else float("nan")
    metrics["labelled_candidates"] = float(len(y))
    metrics["score"] = metrics["ade_m"] + VIOLATION_PENALTY_M * metrics["selected_violation_rate"]
    return metrics


# ----------------------------------------------------------------------------------- training

def _write_rows(path: Path, rows: list[dict]) -> None:
    """metrics.csv, rewritten whole: the closed-loop columns appear only on the epochs that drive."""
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fields, restval="")
        writer.writeheader()
        writer.writerows(rows)


class _Logs:
    """CSV (always) and TensorBoard (when the ``tensorboard`` package is installed) epoch logs."""

    def __init__(self, out_dir: Path, resume_epoch: int | None):
        """``resume_epoch``: the epoch a resumed run starts at; the rows of the epochs before it are kept."""
        self.csv_path = out_dir / "metrics.csv"
        self.rows: list[dict] = []
        if resume_epoch is not None and self.csv_path.is_file():
            with open(self.csv_path, newline="") as f:
                self.rows = [r for r in csv.DictReader(f) if int(r["epoch"]) < resume_epoch]
        elif self.csv_path.exists():
            self.csv_path.unlink()
        try:  # torch's writer needs the optional `tensorboard` package
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            self.tb = None
        else:
            self.tb = SummaryWriter(str(out_dir / "tensorboard"))

    def write(self, epoch: int, row: dict[str, float]) -> None:
        row = {"epoch": epoch, **row}
        self.rows.append(row)
        _write_rows(self.csv_path, self.rows)
        if self.tb is not None:
            for k, v in row.items():
                if k != "epoch" and isinstance(v, float) and math.isfinite(v):
                    self.tb.add_scalar(k.replace("train_", "train/").replace("val_", "val/"), v, epoch)
            self.tb.flush()

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def onpolicy_path(out_dir: Path, epoch: int) -> Path:
    """Where the on-policy samples collected after the 1-based ``epoch`` are kept (a resumed run reloads them)."""
    return out_dir / f"onpolicy-e{epoch:02d}.npz"


def save_onpolicy(out_dir: Path, epoch: int, ds: PlannerDataset) -> None:
    """Write a collection atomically (flat arrays, no pickles), so that a killed run leaves none half-written."""
    path = onpolicy_path(out_dir, epoch)
    tmp = path.with_name(f"{path.stem}.partial.npz")
    np.savez(tmp, **ds.a)
    tmp.replace(path)


def load_onpolicy(out_dir: Path, epoch: int) -> PlannerDataset | None:
    """The collection after ``epoch``, None when it found no sample (so nothing was written)."""
    path = onpolicy_path(out_dir, epoch)
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as f:
        return PlannerDataset({k: f[k] for k in f.files})


def onpolicy_batches(pool: Sequence[PlannerDataset], logged_batches: int, share: float, batch_size: int,
                     generator: torch.Generator) -> list[tuple[PlannerDataset, list[int], bool]]:
    """``share`` x ``logged_batches`` batches drawn uniformly (with replacement) from every sample of
    the collections in ``pool``, each batch from one collection."""
    sizes = torch.tensor([len(ds) for ds in pool], dtype=torch.float64)
    count = round(share * logged_batches) if len(pool) else 0
    out = []
    for _ in range(count):
        k = int(torch.multinomial(sizes, 1, generator=generator))
        idx = torch.randint(len(pool[k]), (min(batch_size, len(pool[k])),), generator=generator)
        out.append((pool[k], idx.tolist(), False))
    return out


def interleave(main: list, extra: list) -> list:
    """``extra`` spread evenly between the items of ``main`` (order kept within each)."""
    out, placed = [], 0
    for i, item in enumerate(main):
        out.append(item)
        due = (i + 1) * len(extra) // len(main) if main else len(extra)
        out += extra[placed:due]
        placed = max(placed, due)
    return out + extra[placed:]


ClosedLoopValidator = Callable[[Path], dict[str, float]]
"""Runs closed-loop episodes with a checkpoint and returns their figures, ``score`` (higher is better)
among them. The evaluation layer provides it (planner does not import the bridge)."""


def _check_same_loss(path: str, saved: dict, loss: LossWeights) -> None:
    """A resumed run trains on with the loss it began with (``trained_weights`` of its record): a
    weight that differs is an error naming the term."""
    began = asdict(trained_weights(saved))
    for name, value in asdict(loss).items():
        before = began[name]
        if before != float(value):
            raise DataError(path, f"train_config.loss.{name}", f"{value:g} (this run's weight; resume with "
                            f"--loss-weight {name}={before:g}, or start a new run)", f"{before:g}")


def train(config: TrainConfig, train_data: Sequence[tuple[Recording, Scenario]],
          val_data: Sequence[tuple[Recording, Scenario]] = (),
          closed_loop: ClosedLoopValidator | None = None) -> Path:
    """Train ``config.variant`` on the scenarios of ``train_data``, validate on ``val_data`` (on the
    training samples when empty) and return the path of the best checkpoint.

    ``best_open_loop.pt`` is the best epoch by the open-loop validation score. With ``closed_loop``,
    every ``closed_loop_every_epochs`` epochs (and after the last) the epoch's checkpoint also
    drives, and ``best.pt`` is the best by closed-loop score: open-loop losses did not tell which
    checkpoints drive (issue 10); each epoch that drove is also kept as ``epoch-NN.pt`` (1-based),
    so that another selection rule can be applied without training again. Without it, ``best.pt``
    is the open-loop best. ``finished`` (FINISHED_STAMP) is written once every epoch is done: a
    partial run has a best.pt too, and a resumed run removes the stamp until it is done again."""
    from tqdm import tqdm

    out_dir = Path(config.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / FINISHED_STAMP).unlink(missing_ok=True)
    previous_threads = torch.get_num_threads()
    previous_deterministic = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(config.threads)
    torch.use_deterministic_algorithms(True)
    logs = None
    try:
        torch.manual_seed(config.seed)
        np.random.seed(config.seed)
        cache = Path(config.cache_dir) if config.cache_dir else out_dir / "samples"
        train_ds = build_dataset(train_data, config.data, cache)
        val_ds = build_dataset(val_data, config.data, cache) if val_data else train_ds
        kinds = label_kinds(config.variant)
        # The network's input width follows the vectorisation (signal columns or not).
        model_config = replace(config.model, num_features=config.data.vectorize.num_features)
        model = ConstraintPlanner(model_config, use_constraint=uses_constraint(config.variant))
        opt = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
        start_epoch, best_score, best_closed = 0, math.inf, -math.inf
        if config.resume:
            ck = load_checkpoint(config.resume)
            if ck["data_hash"] != train_ds.hash or ck["variant"] != config.variant:
                raise DataError(config.resume, "data_hash", f"a checkpoint of variant {config.variant} on data "
                                f"{train_ds.hash}", f"variant {ck['variant']} on data {ck['data_hash']}")
            _check_same_loss(config.resume, ck["train_config"].get("loss", {}), config.loss)
            model.load_state_dict(ck["model_state"])
            opt.load_state_dict(ck["optimizer_state"])
            start_epoch, best_score = int(ck["epoch"]) + 1, float(ck["best_score"])
            best_closed = float(ck.get("best_closed_loop_score", -math.inf))
        logs = _Logs(out_dir, resume_epoch=start_epoch if config.resume else None)
        best_path, open_path = out_dir / "best.pt", out_dir / "best_open_loop.pt"
        n = len(train_ds)
        weights = torch.from_numpy(sample_weights(train_ds) if config.oversample else np.ones(n))
        onpolicy = config.onpolicy if model.use_constraint else OnPolicyConfig()
        pool, resumed_counts = [], {}
        for e in sorted(onpolicy.epochs):
            got = load_onpolicy(out_dir, e) if e <= start_epoch else None
            if got is None and e == start_epoch and config.resume:
                # Resumed from the end of a collecting epoch with no collection here (a run trained
                # without on-policy samples, or one that found none): collect with its weights now.
                got, resumed_counts = collect(model, train_data, config.data, kinds, onpolicy, f"e{e:02d}")
                if got is not None:
                    save_onpolicy(out_dir, e, got)
            if got is not None:
                pool.append(got)
        for epoch in range(start_epoch, config.epochs):
            lr = config.learning_rate * config.lr_decay ** (epoch // config.lr_decay_every_epochs)
            for group in opt.param_groups:
                group["lr"] = lr
            # Order and masks depend only on (seed, epoch): a resumed run repeats them exactly.
            order = torch.multinomial(weights, n, replacement=config.oversample,
                                      generator=torch.Generator().manual_seed(config.seed * 100_003 + epoch))
            mask_gen = torch.Generator().manual_seed(config.seed * 100_019 + epoch)
            sums: dict[str, float] = {}
            extra = onpolicy_batches(pool, len(range(0, n, config.batch_size)), onpolicy.share, config.batch_size,
                                     torch.Generator().manual_seed(config.seed * 100_043 + epoch))
            steps = interleave([(train_ds, order[lo: lo + config.batch_size].tolist(), True)
                                for lo in range(0, n, config.batch_size)], extra)
            seen = {True: 0, False: 0}
            t0 = time.perf_counter()
            for ds, idx, imitation in tqdm(steps, desc=f"epoch {epoch + 1}/{config.epochs}", disable=not config.progress,
                                           leave=False):
                batch = ds.batch(idx)
                prefix = "" if imitation else "onpolicy_"
                for k, v in train_step(model, opt, batch, kinds, config.loss, mask_gen, config.ego_history_dropout,
                                       config.labels, imitation).items():
                    sums[prefix + k] = sums.get(prefix + k, 0.0) + v * len(idx)
                seen[imitation] += len(idx)
            row = {f"train_{k}": v / seen[not k.startswith("onpolicy_")] for k, v in sums.items()}
            row.update({f"onpolicy_{k}": v for k, v in resumed_counts.items()})
            resumed_counts = {}
            row["train_samples_per_s"] = (seen[True] + seen[False]) / max(time.perf_counter() - t0, 1e-9)
            row["lr"] = lr
            metrics = evaluate(model, val_ds, kinds, config.labels)
            row.update({f"val_{k}": v for k, v in metrics.items()})
            if onpolicy.collects_after(epoch):
                got, counts = collect(model, train_data, config.data, kinds, onpolicy, f"e{epoch + 1:02d}")
                row.update({f"onpolicy_{k}": v for k, v in counts.items()})
                if got is not None:
                    save_onpolicy(out_dir, epoch + 1, got)
                    pool.append(got)
            improved = metrics["score"] < best_score
            best_score = min(best_score, metrics["score"])
            state = planner_payload(model, config.variant, config.data, train_config=asdict(config),
                                    data_hash=train_ds.hash, optimizer_state=opt.state_dict(), epoch=epoch,
                                    metrics=row, best_score=best_score, best_closed_loop_score=best_closed)
            if improved:
                save_checkpoint(open_path, state)
                if closed_loop is None:
                    save_checkpoint(best_path, state)
            drives = (epoch + 1) % config.closed_loop_every_epochs == 0 or epoch + 1 == config.epochs
            if closed_loop is not None and drives:
                epoch_path = out_dir / f"epoch-{epoch + 1:02d}.pt"
                save_checkpoint(epoch_path, state)
                figures = closed_loop(epoch_path)
                row.update({f"closed_loop_{k}": float(v) for k, v in figures.items()})
                state = {**state, "metrics": row}
                if figures["score"] > best_closed:
                    best_closed = float(figures["score"])
                    state["best_closed_loop_score"] = best_closed
                    save_checkpoint(best_path, state)
                save_checkpoint(epoch_path, state)
            logs.write(epoch, row)
            # Last: a run stopped before this point (in a closed-loop validation, say) redoes the epoch.
            save_checkpoint(out_dir / "last.pt", state)
        (out_dir / FINISHED_STAMP).write_text(f"epochs {config.epochs}\n")
        return best_path
    finally:
        if logs is not None:
            logs.close()
        torch.set_num_threads(previous_threads)
        torch.use_deterministic_algorithms(previous_deterministic)


def revalidate(out_dir: Path, closed_loop: ClosedLoopValidator) -> Path:
    """Drive every kept epoch checkpoint (``epoch-*.pt``) of a run again and choose its ``best.pt``
    anew; the path of the new best. For a change to how the planner drives, not to what it learns
    (issue 10's speed tracker): the run need not be trained again. The epoch files, metrics.csv and
    the best closed-loop score that a resumed run compares with (last.pt) take the new figures."""
    out_dir = Path(out_dir)
    paths = sorted(out_dir.glob("epoch-*.pt"))
    if not paths:
        raise DataError(out_dir, "epoch-*.pt", "the epoch checkpoints of a run trained with closed-loop validation")
    rows, best_state = {}, None
    for path in paths:
        state = load_checkpoint(path)
        figures = closed_loop(path)
        row = {k: v for k, v in state["metrics"].items() if not k.startswith("closed_loop_")}
        row.update({f"closed_loop_{k}": float(v) for k, v in figures.items()})
        state = {**state, "metrics": row}
        save_checkpoint(path, state)
        rows[int(state["epoch"])] = row
        if best_state is None or figures["score"] > best_state["best_closed_loop_score"]:
            best_state = {**state, "best_closed_loop_score": float(figures["score"])}
    best_path = out_dir / "best.pt"
    save_checkpoint(best_path, best_state)
    last = out_dir / "last.pt"
    if last.is_file():
        save_checkpoint(last, {**load_checkpoint(last), "best_closed_loop_score": best_state["best_closed_loop_score"]})
    csv_path = out_dir / "metrics.csv"
    if csv_path.is_file():
        with open(csv_path, newline="") as f:
            logged = list(csv.DictReader(f))
        for r in logged:
            if int(r["epoch"]) in rows:
                r.update({k: v for k, v in rows[int(r["epoch"])].items() if k.startswith("closed_loop_")})
        _write_rows(csv_path, logged)
    return best_path


def train_from_cli(variant: str, seed: int, data: str, epochs: int, out_dir: str | Path,
                   closed_loop: ClosedLoopValidator | None = None, data_config: DataConfig | None = None,
                   **overrides) -> Path:
    """``conplan train``: train on the train split of the comma-separated ``data`` families of the
    scenario cache and validate on their val split. ``data_config`` and ``overrides`` set other
    TrainConfig fields, and ``scenario_cache`` the cache to read scenarios from."""
    from sumo_scenarios.catalog import select_scenarios

    scenario_cache = overrides.pop("scenario_cache", None)
    families = [f.strip() for f in data.split(",") if f.strip()]
    if not families:
        raise DataError(None, "data", "comma-separated scenario families", repr(data))
    train_pairs = select_scenarios(",".join(f"{f}:train" for f in families), scenario_cache)
    val_pairs: list[tuple[Recording, Scenario]] = []
    for fam in families:
        try:
            val_pairs += select_scenarios(f"{fam}:val", scenario_cache)
        except DataError:  # a family without a val split validates on nothing of its own
            continue
    if data_config is not None:
        overrides["data"] = data_config
    config = TrainConfig(out_dir=str(out_dir), variant=variant, seed=seed, epochs=epochs, **overrides)
    return train(config, train_pairs, val_pairs, closed_loop)
