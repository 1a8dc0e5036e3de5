"""The report of a results directory: the tables, bar charts with error bars per planner, the
reactive-versus-replay scatter and paired comparison, episode snapshots and the errors.

One list of blocks (headings, paragraphs, tables, images) is written twice: as a self-contained HTML
file (images embedded as base64 PNG) and as Markdown with the images as PNG files beside it.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from eval.aggregate import (
    DETAIL_HEADERS,
    MAIN_HEADERS,
    markdown_table,
    summary_table,
    table_cells,
    write_table,
)
from eval.compare import compare, comparison_cells
from eval.figures import metric_bars, png_bytes, traffic_scatter
from eval.store import ResultsStore, atomic_write_bytes
from sumo_scenarios.outdir import check_output_dir

REPORT_DIR = "report"
REPORT_FILES = ("report.html", "report.md", "figures", ".*.tmp")
"""What a report directory holds; `report` refuses one that holds anything else."""
DEFAULT_SNAPSHOTS = 4
ERROR_TEXT_CHARS = 300
"""Error messages are cut to this length in the report (the full text is in the results)."""
STYLE = """body{font-family:sans-serif;margin:24px;max-width:1400px;color:#222}
table{border-collapse:collapse;margin:8px 0 20px}th,td{border:1px solid #bbb;padding:4px 8px;font-size:13px}
th{background:#eee}td{text-align:right}td:nth-child(-n+3){text-align:left}img{max-width:100%;margin:6px 0}
figure{display:inline-block;margin:6px 12px 6px 0}figcaption{font-size:12px;color:#555}"""


@dataclass(frozen=True)
class Block:
    """One piece of the report: kind is heading, text, table or image."""

    kind: str
    text: str = ""
    headers: Sequence[str] = ()
    cells: Sequence[Sequence[str]] = ()
    image: np.ndarray | None = None
    name: str = ""


def _snapshot_rows(rows: pd.DataFrame, count: int) -> pd.DataFrame:
    """Up to ``count`` episodes worth a picture: per planner its first collision (else its first episode),
    then the other collisions, then the rest in key order."""
    ok = rows[rows["status"] == "ok"]
    if ok.empty:
        return ok
    collided = ok[ok["collision"].astype(bool)]
    first = []
    for planner in sorted(ok["planner"].unique()):
        pool = collided if (collided["planner"] == planner).any() else ok
        first.append(pool[pool["planner"] == planner].iloc[:1])
    return pd.concat([*first, collided, ok]).drop_duplicates("key").iloc[:max(count, 0)]


def _snapshot_blocks(results_dir: Path, rows: pd.DataFrame, count: int) -> list[Block]:
    from eval.render import EpisodeCanvas, load_episode, snapshot_step

    blocks = []
    for _, row in _snapshot_rows(rows, count).iterrows():
        episode = load_episode(results_dir, row["key"])
        step = snapshot_step(episode.steps, int(row["first_collision_step"]))
        image = EpisodeCanvas(episode.steps, episode.roadmap, episode.title).frame(step)
        what = "first collision" if row["collision"] else "midway"
        source = "re-run from its spec" if episode.rerun else "stored steps"
        blocks.append(Block("image", f"{row['key']} ({what}; {source})", image=image, name=f"snapshot-{len(blocks)}"))
    return blocks


def report_blocks(results_dir: str | Path, snapshots: int = DEFAULT_SNAPSHOTS) -> list[Block]:
    """The report's content, from the results in ``results_dir``."""
    results_dir = Path(results_dir)
    store = ResultsStore(results_dir)
    rows = store.load()
    config = store.read_config()
    table = summary_table(rows)
    main, detail = table_cells(table)
    batch = config.get("batch", {})
    versions = config.get("versions", {})
    ok = int((rows["status"] == "ok").sum())
    blocks = [
        Block("heading", f"conplan evaluation: {results_dir.name}"),
        Block("text", f"Scenarios {batch.get('scenarios', '?')}; planners "
                      f"{', '.join(sorted(rows['planner'].unique()))}; traffic {', '.join(sorted(rows['traffic'].unique()))}; "
                      f"seeds {', '.join(map(str, sorted(rows['seed'].unique())))}. {len(rows)} episodes, {ok} ran, "
                      f"{len(rows) - ok} errors. conplan {versions.get('conplan_version', '?')}, "
                      f"git {versions.get('git_hash', '')[:12] or 'unknown'}, "
                      f"{', '.join(sorted(set(rows.get('sumo_version', pd.Series()).dropna()) - {''})) or 'SUMO ?'}."),
        Block("heading", "Closed-loop performance"),
        Block("text", "Each metric computed per seed, then mean ± sample standard deviation across seeds; "
                      "MDBC '>=' is a lower bound (no collision in some seed)."),
        Block("table", headers=MAIN_HEADERS, cells=main),
        Block("heading", "Safety details and cost"),
        Block("table", headers=DETAIL_HEADERS, cells=detail),
        Block("heading", "Metrics per planner"),
    ]
    blocks += [Block("image", f"{family}: bars are means over seeds, error bars one standard deviation",
                     image=metric_bars(table, family), name=f"bars-{i}")
               for i, family in enumerate(sorted(table["family"].unique()))]
    modes = set(rows.loc[rows["status"] == "ok", "traffic"])
    if {"replay", "reactive"} <= modes:
        c = compare(rows, by="traffic", a="replay", b="reactive")
        headers, cells = comparison_cells(c)
        blocks += [
            Block("heading", "Reactive traffic versus log replay"),
            Block("image", "progress per scenario (mean over seeds): replay (x) against reactive (y)",
                  image=traffic_scatter(rows, "progress"), name="scatter-progress"),
            Block("image", "risk factor per scenario (mean over seeds): replay (x) against reactive (y)",
                  image=traffic_scatter(rows, "risk_factor"), name="scatter-risk"),
            Block("text", "Paired by scenario and seed: difference reactive - replay with a bootstrap 95% CI; "
                          "rates and progress in percentage points (pp)."),
            Block("table", headers=headers, cells=cells),
            Block("text", f"{len(c.flips)} scenario/seed pairs flip between success and failure."),
        ]
        if len(c.flips):
            blocks.append(Block("table", headers=("Dataset", "Scenario", "Planner", "Seed", "replay", "reactive"),
                                cells=[[str(r["family"]), str(r["scenario_id"]), str(r["planner"]), str(r["seed"]),
                                        r["a"], r["b"]] for _, r in c.flips.iterrows()]))
    snaps = _snapshot_blocks(results_dir, rows, snapshots)
    if snaps:
        blocks += [Block("heading", "Episode snapshots"),
                   Block("text", "Red: the ego; blue: the other agents; candidates coloured by constraint value "
                                 "c (red 0, green 1); black: the chosen trajectory; purple circles: the two agents "
                                 "the learned planner attended to most (larger is more attention)."), *snaps]
    errors = rows[rows["status"] != "ok"]
    if len(errors):
        blocks += [Block("heading", f"Errors ({len(errors)})"),
                   Block("table", headers=("Episode", "Type", "Message"),
                         cells=[[str(r["key"]), str(r["error_type"]), str(r["error"])[:ERROR_TEXT_CHARS]]
                                for _, r in errors.iterrows()])]
    return blocks


def to_html(blocks: Sequence[Block], title: str) -> str:
    """The blocks as one self-contained HTML page."""
    e = html.escape
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{e(title)}</title>"
             f"<style>{STYLE}</style></head><body>"]
    first = True
    for b in blocks:
        if b.kind == "heading":
            parts.append(f"<h1>{e(b.text)}</h1>" if first else f"<h2>{e(b.text)}</h2>")
            first = False
        elif b.kind == "text":
            parts.append(f"<p>{e(b.text)}</p>")
        elif b.kind == "table":
            head = "".join(f"<th>{e(h)}</th>" for h in b.headers)
            body = "".join("<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>" for row in b.cells)
            parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif b.kind == "image":
            data = base64.b64encode(png_bytes(b.image)).decode()
            parts.append(f"<figure><img alt='{e(b.name)}' src='data:image/png;base64,{data}'>"
                         f"<figcaption>{e(b.text)}</figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


def to_markdown(blocks: Sequence[Block], figures_dir: Path) -> str:
    """The blocks as Markdown; images are written as PNG files into ``figures_dir`` and linked."""
    parts = []
    first = True
    for b in blocks:
        if b.kind == "heading":
            parts.append(("# " if first else "## ") + b.text)
            first = False
        elif b.kind == "text":
            parts.append(b.text)
        elif b.kind == "table":
            parts.append(markdown_table(b.headers, b.cells))
        elif b.kind == "image":
            path = atomic_write_bytes(figures_dir / f"{b.name}.png", png_bytes(b.image))
            parts.append(f"![{b.text}]({figures_dir.name}/{path.name})")
    return "\n\n".join(parts) + "\n"


def write_report(results_dir: str | Path, out_dir: str | Path | None = None,
                 snapshots: int = DEFAULT_SNAPSHOTS) -> tuple[Path, Path]:
    """DIR/report/report.html (self-contained) and DIR/report/report.md (+ figures/); returns both paths."""
    results_dir = Path(results_dir)
    out = Path(out_dir) if out_dir is not None else results_dir / REPORT_DIR
    check_output_dir(out, REPORT_FILES, what="report", replaces=False)
    blocks = report_blocks(results_dir, snapshots)
    title = blocks[0].text
    html_path = atomic_write_bytes(out / "report.html", to_html(blocks, title).encode())
    md_path = atomic_write_bytes(out / "report.md", to_markdown(blocks, out / "figures").encode())
    return html_path, md_path


def run_demo(selection: str, planners: str | Sequence[str], out_dir: str | Path, cache: str | Path | None = None,
             workers: int = 2, checkpoints: dict[str, str] | None = None) -> Path:
    """Evaluate ``planners`` on ``selection`` under replay and reactive traffic (seed 0), print the table
    and write the report; returns the HTML report's path. Episodes already in ``out_dir`` are kept
    (the batch resumes) unless other code or another checkpoint ran them, so a second call with the
    same code only writes the report again."""
    from eval.batch import BatchConfig, RunOptions, default_backend, parse_planners, run_batch

    text = planners if isinstance(planners, str) else ",".join(planners)
    config = BatchConfig(scenarios=selection, planners=parse_planners(text, checkpoints or {}),
                         cache=str(cache) if cache is not None else None)
    rows = run_batch(config, out_dir, RunOptions(backend=default_backend(workers), workers=workers, resume=True))
    table_text, _ = write_table(rows, out_dir)
    print(table_text)
    html_path, _ = write_report(out_dir)
    print(f"report: {html_path}")
    return html_path
