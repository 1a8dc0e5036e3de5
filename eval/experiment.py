"""The paper's experiment as one command: every trained checkpoint of the four variants and the
rule-based planners on the test splits, under replay and reactive traffic, then the table per dataset
(mean ± std over training seeds), the goals, the reactive-versus-replay comparison, the candidates'
constraint value against reward and attention snapshots, written as the generated part of
docs/results.md.

Datasets: ``ind`` (the ind test split), ``trafficjams`` (its generated jam recordings) and
``ngsim-i80`` (the real NGSIM I-80 recording, on which nothing was trained), ``per_dataset``
scenarios of each by the catalog's fixed-seed shuffle.
"""

from __future__ import annotations

import platform
import random
import re
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from eval.aggregate import DETAIL_HEADERS, MAIN_HEADERS, markdown_table, summary_table, table_cells
from eval.batch import (
    BatchConfig,
    PlannerSpec,
    RunOptions,
    default_backend,
    parse_planners,
    run_batch,
)
from eval.compare import compare, comparison_cells
from eval.figures import metric_bars, png_bytes, traffic_scatter
from eval.goals import family_goals, goals_markdown
from eval.store import atomic_write_bytes
from planner.checkpoint import SHIPPED_DIR, shipped_checkpoints
from planner.train import FINISHED_STAMP
from planner.variants import VARIANTS, uses_constraint
from sumo_scenarios.errors import DataError

RULE_PLANNERS = ("expert", "constant-velocity", "idm", "pdm")
DATASETS = ("ind", "trafficjams", "ngsim-i80")
GOAL_DATASETS = ("ind", "trafficjams")
NGSIM_PREFIX = "ngsim-i80"
RUN_NAME = re.compile(r"^(?P<variant>.+)-s(?P<seed>\d+)$")
BEGIN, END = "<!-- BEGIN conplan experiment -->", "<!-- END conplan experiment -->"
CANDIDATE_VARIANT = "collision+offroad+stuck"
COMPARED_METRICS = ("success", "collision", "risk factor")


ABLATION_RUNS = ("runs/train-long", "runs/train-dropout", "runs/train-follow")
"""Folders of seed-0 runs trained otherwise (make train-long, train-dropout, train-follow)."""


@dataclass(frozen=True)
class ExperimentConfig:
    """What the experiment evaluates and where it writes."""

    runs_dir: str = "runs/train"  # <variant>-s<seed>/best.pt; the shipped seed-0 checkpoints when none
    out_dir: str = "runs/experiment"
    doc: str | None = "docs/results.md"  # the page whose generated part is replaced
    per_dataset: int = 20
    workers: int = 2
    figure_scenes: int = 300
    replan_period_s: float = 0.1
    ablation_runs: tuple[str, ...] = ABLATION_RUNS
    ablation_per_dataset: int = 20
    cache: str | None = None


def find_checkpoints_in(runs_dir: str | Path) -> dict[str, Path]:
    """``<variant>-s<seed>`` -> ``runs_dir/<variant>-s<seed>/best.pt``, for every finished run (its
    ``finished`` stamp there: a run still training has a best.pt too); the unfinished ones are named
    on stderr."""
    runs = Path(runs_dir)
    found, unfinished = {}, []
    for path in sorted(runs.glob("*/best.pt")) if runs.is_dir() else []:
        m = RUN_NAME.match(path.parent.name)
        if m and m["variant"] in VARIANTS:
            if (path.parent / FINISHED_STAMP).is_file():
                found[path.parent.name] = path
            else:
                unfinished.append(path.parent.name)
    if unfinished:
        print(f"conplan: {runs_dir}: left out, not finished training: {', '.join(unfinished)}", file=sys.stderr)
    return found


def find_checkpoints(runs_dir: str | Path) -> dict[str, Path]:
    """The runs of ``runs_dir``, else the shipped ``<variant>.pt`` as seed 0."""
    found = find_checkpoints_in(runs_dir) or {f"{v}-s0": path for v, path in shipped_checkpoints().items()}
    if not found:
        raise DataError(runs_dir, "best.pt", f"training runs <variant>-s<seed>/best.pt (make train) or shipped "
                                             f"checkpoints in {SHIPPED_DIR}", "none")
    return found


def dataset_of(family: str, recording_id: str) -> str:
    """The experiment's dataset of an episode: NGSIM's recordings are their own."""
    return NGSIM_PREFIX if recording_id.startswith(NGSIM_PREFIX) else family


def _dataset_ids(dataset: str, n: int, cache: str | Path | None) -> list[str]:
    """The first ``n`` test scenarios of ``dataset`` in the catalog's fixed-seed shuffle."""
    from sumo_scenarios.catalog import SUBSET_SEED, select_scenarios

    family = "trafficjams" if dataset == NGSIM_PREFIX else dataset
    ids = sorted(sc.id for rec, sc in select_scenarios(f"{family}:test", cache)
                 if dataset_of(rec.meta.family, rec.meta.id) == dataset)
    random.Random(SUBSET_SEED).shuffle(ids)
    return ids[:n]


def experiment_selection(per_dataset: int, cache: str | Path | None = None) -> list[str]:
    """Scenario ids: ``per_dataset`` test scenarios of each dataset, by a fixed-seed shuffle."""
    return sorted(i for d in DATASETS for i in _dataset_ids(d, per_dataset, cache))


def paper_rows(rows: pd.DataFrame) -> pd.DataFrame:
    """Episode rows regrouped for the paper's table: family is the dataset, a learned planner
    ``learned:<variant>-s<k>`` becomes planner ``<variant>`` with seed ``k`` (the training seed)."""
    rows = rows.copy()
    rows["family"] = [dataset_of(f, r) for f, r in zip(rows["family"], rows["recording_id"], strict=True)]
    labels = rows["planner"].astype(str)
    for i, label in labels.items():
        m = RUN_NAME.match(label.removeprefix("learned:")) if label.startswith("learned:") else None
        if m:
            rows.at[i, "planner"] = m["variant"]
            rows.at[i, "seed"] = int(m["seed"])
    return rows


def experiment_planners(checkpoints: dict[str, Path]) -> tuple[PlannerSpec, ...]:
    """The rule-based planners and ``learned:<run>`` for every checkpoint."""
    text = ",".join([*RULE_PLANNERS, *(f"learned:{name}" for name in checkpoints)])
    return parse_planners(text, {name: str(path) for name, path in checkpoints.items()})


def run_episodes(config: ExperimentConfig, checkpoints: dict[str, Path]) -> tuple[pd.DataFrame, float]:
    """Every episode of the experiment (resumed from ``out_dir/episodes`` when there), and the wall time."""
    batch = BatchConfig(scenarios=",".join(experiment_selection(config.per_dataset, config.cache)),
                        planners=experiment_planners(checkpoints), replan_period_s=config.replan_period_s,
                        cache=config.cache)
    t0 = time.perf_counter()
    rows = run_batch(batch, Path(config.out_dir) / "episodes", _run_options(config))
    return rows, time.perf_counter() - t0


def _run_options(config: ExperimentConfig) -> RunOptions:
    """Every batch of the experiment resumes what its results directory holds."""
    return RunOptions(backend=default_backend(config.workers), workers=config.workers, resume=True, progress=False)


# --------------------------------------------------------------------------------------- ablations

ABLATION_VARIANTS = ("baseline", "collision+offroad+stuck")
ABLATION_CANDIDATES = 10
ABLATION_REPLAN_S = (1.0,)
ABLATION_METRICS = (("success", "Success (%)"), ("collision", "Collision (%)"), ("offroad", "Outside road (%)"),
                    ("stuck", "Stuck (%)"))


def run_ablations(config: ExperimentConfig, checkpoints: dict[str, Path], main_rows: pd.DataFrame) -> str:
    """Seed 0 of the baseline and the full constraint variant under replay traffic on the first
    ``ablation_per_dataset`` scenarios of ind and trafficjams: fewer candidates, a longer replanning
    period and the runs of ``ablation_runs`` (trained longer, or with ego-history dropout), each
    against the main setting; a Markdown table."""
    runs = {f"{v}-s0": checkpoints[f"{v}-s0"] for v in ABLATION_VARIANTS if f"{v}-s0" in checkpoints}
    if not runs:
        return "No seed-0 run of the baseline or the constraint variant: no ablation."
    ids = [i for d in GOAL_DATASETS for i in _dataset_ids(d, config.ablation_per_dataset, config.cache)]
    scenarios = ",".join(ids)
    out = Path(config.out_dir)
    opts = _run_options(config)
    few = ",".join(f"learned:{n}(num_targets={ABLATION_CANDIDATES})" for n in runs)
    main = "/".join(sorted({_training(p) for p in runs.values()}))
    settings = [(f"main: M = 50, replan {config.replan_period_s} s, {main}", main_rows[
        main_rows["scenario_id"].isin(ids) & (main_rows["traffic"] == "replay")
        & main_rows["planner"].isin([f"learned:{n}" for n in runs])])]
    batches = [(f"M = {ABLATION_CANDIDATES} candidates", few, config.replan_period_s, runs, "candidates")]
    batches += [(f"replan every {period} s", ",".join(f"learned:{n}" for n in runs), period, runs, f"replan-{period}")
                for period in ABLATION_REPLAN_S]
    skipped = []
    for runs_dir in config.ablation_runs:
        other = {n: p for n, p in find_checkpoints_in(runs_dir).items() if n in runs}
        for name, path in list(other.items()):
            if differ := training_differences(runs[name], path, ABLATED_FIELDS):
                skipped.append(f"`{Path(runs_dir).name}/{name}` (also {', '.join(differ)})")
                del other[name]
        if other:
            label = "trained " + "/".join(sorted({_training(p) for p in other.values()}))
            batches.append((label, ",".join(f"learned:{n}" for n in other), config.replan_period_s, other,
                            Path(runs_dir).name))
    for label, planners, period, ckpts, name in batches:
        batch = BatchConfig(scenarios=scenarios, planners=parse_planners(planners, {n: str(p) for n, p in ckpts.items()}),
                            traffic=("replay",), replan_period_s=period, cache=config.cache)
        settings.append((label, run_batch(batch, out / f"ablation-{name}", opts)))
    table = []
    for label, rows in settings:
        paper = paper_rows(rows[rows["planner"].str.startswith("learned:")].assign(
            planner=lambda d: d["planner"].str.replace(r"\(.*\)$", "", regex=True)))
        ok = paper[paper["status"] == "ok"]
        for (family, variant), g in ok.groupby(["family", "planner"], sort=True):
            table.append([label, variant, family, str(len(g))]
                         + [f"{100.0 * g[c].astype(float).mean():.1f}" for c, _ in ABLATION_METRICS])
    headers = ["Setting", "Variant (seed 0)", "Dataset", "Episodes", *(h for _, h in ABLATION_METRICS)]
    note = ("\n\nLeft out, trained otherwise than the main run in more than the ablated setting (train it again "
            "with the main runs' code): " + "; ".join(skipped) + ".") if skipped else ""
    return markdown_table(headers, table) + note


RUN_FIELDS = ("out_dir", "cache_dir", "resume", "progress", "threads", "seed", "variant")
"""train_config entries that name a run or how it ran, not what it learned."""
ABLATED_FIELDS = ("epochs", "ego_history_dropout", "labels", "data.recovery.max_speed_change_mps",
                  "data.vectorize.follow_candidate", "loss.first_yaw")
"""The entries in which an ablation run may differ from the main runs (``_training`` names them)."""


def _flat(config: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for key, value in config.items():
        out.update(_flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
    return out


def training_differences(a: Path, b: Path, allowed: Sequence[str] = ()) -> list[str]:
    """The train_config entries in which checkpoints ``a`` and ``b`` were trained differently,
    beside ``RUN_FIELDS`` and ``allowed``; an entry one of them lacks (older code) counts, but a
    loss term it lacks weighed 0 (``trained_weights``), and the on-policy settings count only where
    either trained on policy."""
    from planner.checkpoint import load_checkpoint
    from planner.losses import trained_weights

    def learned(path: Path) -> dict[str, object]:
        tc = dict(load_checkpoint(path).get("train_config", {}))
        return _flat({**tc, "loss": asdict(trained_weights(tc.get("loss", {})))})

    ca, cb = learned(a), learned(b)
    on_policy = bool(ca.get("onpolicy.epochs")) or bool(cb.get("onpolicy.epochs"))
    skip = set(RUN_FIELDS) | set(allowed)
    missing = object()
    return sorted(k for k in set(ca) | set(cb)
                  if k not in skip and (on_policy or not k.startswith("onpolicy."))
                  and ca.get(k, missing) != cb.get(k, missing))


def _training(checkpoint: Path) -> str:
    """How a run was trained, where the ablations differ: its epochs, ego-history dropout, label
    scheme, speed perturbations, the route-following candidate and the first-yaw loss weight."""
    from planner.checkpoint import load_checkpoint
    from planner.losses import trained_weights

    tc = load_checkpoint(checkpoint)["train_config"]
    dropout = float(tc.get("ego_history_dropout", 0.0))
    data = tc.get("data", {})
    speed = float(data.get("recovery", {}).get("max_speed_change_mps", 0.0))
    return (f"{tc['epochs']} epochs" + (f", ego-history dropout {dropout:g}" if dropout else "")
            + (f", {tc['labels']} labels" if tc.get("labels", "paper") != "all" else "")
            + (f", speed perturbations +-{speed:g} m/s" if speed else "")
            + (", with the follow candidate" if data.get("vectorize", {}).get("follow_candidate") else "")
            + f", first-yaw weight {trained_weights(tc.get('loss', {})).first_yaw:g}")


# --------------------------------------------------------------------------------------- open loop

def candidate_figures(config: ExperimentConfig, checkpoints: dict[str, Path], img_dir: Path) -> list[str]:
    """The constraint-vs-reward figure and the open-loop violation table of every seed-0 variant, and
    the attention snapshot of baseline against the constrained variant; Markdown lines."""
    from eval.candidates import constraint_reward_figure, score_candidates
    from planner.dataset import build_dataset
    from planner.learned import LearnedPlanner
    from sumo_scenarios.catalog import select_scenarios

    seed0 = {RUN_NAME.match(n)["variant"]: p for n, p in checkpoints.items() if RUN_NAME.match(n)["seed"] == "0"}
    if not seed0:
        return ["No seed-0 checkpoint: no open-loop figures."]
    pairs = select_scenarios(",".join(experiment_selection(config.per_dataset, config.cache)), config.cache)
    planners = {v: LearnedPlanner(p) for v, p in seed0.items()}
    dataset = build_dataset(pairs, next(iter(planners.values())).data_config, Path(config.out_dir) / "samples")
    idx = np.unique(np.linspace(0, len(dataset) - 1, min(config.figure_scenes, len(dataset))).astype(int)).tolist()
    lines = [f"Open loop on {len(idx)} logged test scenes (evenly spaced over the samples of the evaluated "
             "scenarios), every candidate labelled against the log for collision, out-of-map and stuck, "
             "whatever the variant was trained on.", "",
             "| Variant (seed 0) | Candidates violating (%) | Top-reward candidate violates (%) | "
             "Chosen candidate violates (%) | AUROC of 1 - c for violation |", "|---|---|---|---|---|"]
    scores = {}
    for v, planner in planners.items():
        scores[v] = score_candidates(planner, dataset, idx)
        s = scores[v].summary()
        auc = f"{s['constraint_auroc']:.3f}" if uses_constraint(v) else "- (c = 1)"
        lines.append(f"| {v} | {s['violating_candidates_pct']:.1f} | {s['reward_top_violates_pct']:.1f} | "
                     f"{s['chosen_violates_pct']:.1f} | {auc} |")
    constrained = [v for v in scores if uses_constraint(v)]
    shown = CANDIDATE_VARIANT if CANDIDATE_VARIANT in scores else (constrained[0] if constrained else None)
    if shown is not None:
        name = "constraint_vs_reward.png"
        atomic_write_bytes(img_dir / name, png_bytes(constraint_reward_figure(scores[shown], f"{shown}, seed 0")))
        lines += ["", f"![constraint value against reward]({_rel(img_dir / name, config)})"]
        if "baseline" in planners:
            lines += ["", _attention_snapshot(pairs, planners["baseline"], planners[shown], shown, img_dir, config)]
    return lines


def _attention_snapshot(pairs, baseline, constrained, label: str, img_dir: Path, config: ExperimentConfig) -> str:
    """Baseline and constrained on one ind and one trafficjams scene (eval.candidates.find_snapshot)."""
    from eval.candidates import attention_figure, find_snapshot

    snaps = [s for family in ("ind", "trafficjams")
             if (s := find_snapshot([(r, sc) for r, sc in pairs if r.meta.family == family
                                     and not r.meta.id.startswith(NGSIM_PREFIX)], baseline, constrained))]
    if not snaps:
        return "No scene for an attention snapshot."
    name = "attention_baseline_vs_constrained.png"
    atomic_write_bytes(img_dir / name, png_bytes(attention_figure(snaps, ("baseline, seed 0", f"{label}, seed 0"))))
    return (f"Attention snapshots, rows ind and trafficjams: the first evaluated scene (1, 3 or 5 s into each "
            f"scenario) where the baseline's chosen trajectory violates against the log and {label}'s does not "
            "(else the scene with most agents). Agents are shaded by the ego's attention; the two most attended "
            f"are circled.\n\n![attention snapshot, baseline against {label}]({_rel(img_dir / name, config)})")


def _rel(path: Path, config: ExperimentConfig) -> str:
    """An image path relative to the page that shows it."""
    base = Path(config.doc).parent if config.doc else Path(config.out_dir)
    return Path(path).resolve().relative_to(base.resolve()).as_posix()


# ------------------------------------------------------------------------------------------ writing

def results_markdown(rows: pd.DataFrame, config: ExperimentConfig, checkpoints: dict[str, Path], wall_s: float,
                     img_dir: Path, open_loop: Sequence[str], ablations: str) -> str:
    """The generated part of docs/results.md."""
    import os

    from planner.checkpoint import file_hash

    paper = paper_rows(rows)
    table = summary_table(paper)
    ok = int((rows["status"] == "ok").sum())
    versions = sorted(set(rows["git_hash"].astype(str)) - {""})
    parts = [
        f"Generated by `{command_line(config)}` on {time.strftime('%Y-%m-%d')}: {platform.machine()} with {os.cpu_count()} "
        f"cores, Python {platform.python_version()}, git {', '.join(v[:12] for v in versions) or 'unknown'}. "
        f"{len(rows)} episodes ({len(rows) - ok} errors), {rows['wall_time_s'].astype(float).sum() / 60:.0f} min of "
        f"episode time summed over the workers; this run of the command took {wall_s / 60:.1f} min (episodes "
        "already in its results directory are not run again).",
        "",
        "Checkpoints: " + ", ".join(f"`{n}` ({file_hash(p)})" for n, p in checkpoints.items()) + ".",
        "",
        "### Training runs",
        "",
        "Each checkpoint is its run's `best.pt`: the best epoch in closed loop on the validation scenarios "
        "(success - 0.5 x (at-fault collision + off-road + stuck) rates) where the run validated in closed "
        "loop, else the best by the open-loop score (ADE of the chosen trajectory plus 5 m times the share of "
        "validation scenes whose chosen trajectory collides, leaves the map or is stuck), which is also the "
        "open-loop best epoch column; validation figures are those of the kept epoch; samples/s depend on "
        "what else ran on the machine.",
        "",
        training_markdown(checkpoints),
        "",
        "### Goals",
        "",
        goals_markdown([g for f in GOAL_DATASETS for g in family_goals(table, f, [v for v in VARIANTS if v != "baseline"])]),
        "",
        "### Closed-loop performance",
        "",
        "Per dataset and traffic mode; learned variants: mean ± sample standard deviation over training seeds; "
        "rule-based planners: one run. MDBC '>=' is a lower bound (no collision in some seed).",
        "",
    ]
    main, detail = table_cells(table)
    parts += [markdown_table(MAIN_HEADERS, main), "", "### Safety details and cost", "",
              markdown_table(DETAIL_HEADERS, detail), "", "### Per dataset", ""]
    for family in (d for d in DATASETS if d in set(table["family"])):
        name = f"bars_{family}.png"
        atomic_write_bytes(img_dir / name, png_bytes(metric_bars(table, family)))
        parts += [f"![{family}]({_rel(img_dir / name, config)})", ""]
    if {"replay", "reactive"} <= set(paper.loc[paper["status"] == "ok", "traffic"]):
        c = compare(paper, by="traffic", a="replay", b="reactive")
        headers, cells = comparison_cells(c)
        shown = {*VARIANTS, "pdm"}
        cells = [row for row in cells if row[1] in shown and row[2].split(" (")[0] in COMPARED_METRICS]
        learned = paper[paper["planner"].isin(shown)]
        atomic_write_bytes(img_dir / "reactive_vs_replay.png", png_bytes(traffic_scatter(learned, "progress")))
        parts += ["### Reactive traffic against log replay", "",
                  "Paired by scenario and seed (training seed for the learned variants); difference reactive - "
                  "replay with a percentile bootstrap 95% CI; rates in percentage points.", "",
                  markdown_table(headers, cells), "",
                  f"{len(c.flips)} scenario/seed pairs flip between success and failure.", "",
                  f"![progress, reactive against replay]({_rel(img_dir / 'reactive_vs_replay.png', config)})", ""]
    parts += ["### Candidates: constraint value against reward", "", *open_loop, ""]
    parts += ["### Ablations", "", f"Replay traffic, the first {config.ablation_per_dataset} evaluated scenarios of "
              "ind and trafficjams; one thing changed at a time against the main setting.", "", ablations, ""]
    return "\n".join(parts)


def command_line(config: ExperimentConfig) -> str:
    """The `conplan experiment` command that gives ``config``."""
    parts = [f"conplan experiment --runs {config.runs_dir} --out {config.out_dir}",
             f"--doc {config.doc}" if config.doc else "--no-doc", f"--per-dataset {config.per_dataset}",
             f"--workers {config.workers}", f"--figure-scenes {config.figure_scenes}",
             f"--replan-period {config.replan_period_s}",
             "--ablation-runs " + (" ".join(config.ablation_runs) or "''"),
             f"--ablation-per-dataset {config.ablation_per_dataset}"]
    return " ".join(parts)


def training_markdown(checkpoints: dict[str, Path]) -> str:
    """One row per checkpoint: its epoch and the validation metrics it was kept for, in closed loop
    (when the run validated so) and open loop, and the epoch the open-loop score would have kept
    (its ``best_open_loop.pt`` beside it)."""
    from planner.checkpoint import load_checkpoint

    def num(metrics: dict, key: str, digits: int) -> str:
        value = metrics.get(key)
        return "-" if value is None or value != value else f"{value:.{digits}f}"

    cells = []
    for name, path in checkpoints.items():
        ck = load_checkpoint(path)
        m = ck.get("metrics", {})
        epochs = ck.get("train_config", {}).get("epochs", "?")
        open_loop = Path(path).with_name("best_open_loop.pt")
        open_epoch = f"{int(load_checkpoint(open_loop).get('epoch', -1)) + 1}" if open_loop.is_file() else "-"
        cells.append([name, f"{int(ck.get('epoch', -1)) + 1} of {epochs}", open_epoch,
                      num(m, "closed_loop_success", 2), num(m, "closed_loop_score", 2), num(m, "train_loss", 3),
                      num(m, "val_ade_m", 2), num(m, "val_min_ade_m", 2), num(m, "val_selected_violation_rate", 3),
                      num(m, "val_constraint_auroc", 3), num(m, "train_samples_per_s", 0)])
    headers = ["Run", "Best epoch", "Open-loop best epoch", "Val closed-loop success", "Val closed-loop score",
               "Train loss", "Val ADE (m)", "Val minADE (m)", "Val chosen violates", "Val constraint AUROC",
               "Train samples/s"]
    first = next(iter(checkpoints.values()), None)
    differ = [f"`{name}` ({', '.join(d)})" for name, path in checkpoints.items()
              if (d := training_differences(first, path))]
    note = (f"\n\nTrained otherwise than `{next(iter(checkpoints))}` (beside variant and seed), so the seeds of a "
            "variant do not all measure one method: " + "; ".join(differ) + ".") if differ else ""
    return markdown_table(headers, cells) + note


def write_doc(doc: Path, generated: str) -> None:
    """Replace the part of ``doc`` between the BEGIN and END markers (appended when absent)."""
    text = doc.read_text() if doc.is_file() else "# Results\n"
    block = f"{BEGIN}\n{generated}\n{END}"
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + block + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    atomic_write_bytes(doc, text.encode())


def run_experiment(config: ExperimentConfig) -> Path:
    """Run (or resume) the experiment and write its Markdown into the generated part of
    ``config.doc`` (``out_dir/results.md`` when there is no doc); returns the page written."""
    checkpoints = find_checkpoints(config.runs_dir)
    out = Path(config.out_dir)
    rows, wall_s = run_episodes(config, checkpoints)
    img_dir = (Path(config.doc).parent / "img" / "results") if config.doc else out / "img"
    img_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    open_loop = candidate_figures(config, checkpoints, img_dir)
    ablations = run_ablations(config, checkpoints, rows)
    text = results_markdown(rows, config, checkpoints, wall_s + time.perf_counter() - t0, img_dir, open_loop, ablations)
    atomic_write_bytes(out / "experiment.json", pd.Series(asdict(config)).to_json(indent=1).encode())
    if not config.doc:
        return atomic_write_bytes(out / "results.md", text.encode())
    write_doc(Path(config.doc), text)
    return Path(config.doc)
