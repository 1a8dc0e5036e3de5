"""`conplan eval` (a batch of episodes), `table`, `compare`, `report` and `render` on its results."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bridge.session import CAR_FOLLOW_MODEL, CAR_FOLLOW_MODELS
from eval import cli_args


def _cmd_eval(args: argparse.Namespace) -> int:
    from eval.aggregate import write_table
    from eval.batch import (
        DEFAULT_TIME_LIMIT_S,
        BatchConfig,
        RunOptions,
        default_backend,
        parse_checkpoints,
        parse_planners,
        parse_seeds,
        parse_traffic,
        run_batch,
    )
    from sumo_scenarios.errors import DataError

    time_limit_s = DEFAULT_TIME_LIMIT_S if args.time_limit is None else args.time_limit
    backend = args.backend or default_backend(args.workers)
    if backend == "ray":
        import importlib.util

        if importlib.util.find_spec("ray") is None:
            raise DataError("--backend", None, "Ray installed for the ray backend (pip install 'conplan[distributed]')",
                            "no module ray")
    config = BatchConfig(
        scenarios=args.scenarios,
        planners=parse_planners(args.planners, parse_checkpoints(args.checkpoint)),
        traffic=parse_traffic(args.traffic),
        seeds=parse_seeds(args.seeds),
        time_limit_s=time_limit_s if time_limit_s > 0 else None,
        replan_period_s=args.replan_period,
        car_follow_model=args.car_follow_model,
        lateral_resolution_m=args.lateral_resolution,
        keep_steps=args.steps,
        cache=str(args.cache) if args.cache is not None else None,
    )
    options = RunOptions(backend=backend, workers=args.workers, ray_address=args.ray_address, resume=args.resume,
                         retry_errors=args.retry_errors)
    rows = run_batch(config, args.out, options)
    text, _ = write_table(rows, args.out)
    print(text)
    errors = int((rows["status"] != "ok").sum())
    print(f"{len(rows)} episodes ({errors} errors) in {args.out}/episodes.parquet; "
          f"tables in {args.out}/table.md and table.csv")
    if len(rows) and errors == len(rows):
        first = rows.iloc[0]
        print(f"conplan: error: every episode failed; the first, {first['key']}: {first['error_type']}: "
              f"{first['error']}", file=sys.stderr)
        return cli_args.EXIT_FAILED
    return 0


def _cmd_table(args: argparse.Namespace) -> int:
    from eval.aggregate import write_table
    from eval.store import ResultsStore

    text, _ = write_table(ResultsStore(args.dir).load(), args.dir)
    print(text)
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from eval.compare import compare, comparison_markdown
    from eval.store import ResultsStore, atomic_write_bytes

    c = compare(ResultsStore(args.dir).load(), by=args.by, a=args.a, b=args.b)
    text = comparison_markdown(c)
    print(text)
    stem = args.dir / f"compare-{args.by}-{args.b}-vs-{args.a}"
    atomic_write_bytes(stem.with_suffix(".md"), text.encode())
    atomic_write_bytes(stem.with_suffix(".csv"), c.differences.to_csv(index=False).encode())
    atomic_write_bytes(Path(f"{stem}-flips.csv"), c.flips.to_csv(index=False).encode())
    print(f"written: {stem}.md, {stem}.csv, {stem}-flips.csv")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from eval.report import DEFAULT_SNAPSHOTS, write_report

    snapshots = DEFAULT_SNAPSHOTS if args.snapshots is None else args.snapshots
    html_path, md_path = write_report(args.dir, args.out, snapshots=snapshots)
    print(f"report: {html_path}\n        {md_path}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    import imageio.v3 as iio

    from eval.render import (
        DEFAULT_EVERY,
        DEFAULT_FPS,
        EpisodeCanvas,
        load_episode,
        parse_episode_ref,
        render_frames,
        snapshot_step,
        write_gif,
    )

    results_dir, key = parse_episode_ref(args.episode)
    episode = load_episode(results_dir, key)
    if episode.rerun:
        print(f"{key}: no stored steps (run `conplan eval` with --steps to keep them); re-ran it from its spec")
    if args.out.suffix.lower() == ".png":
        step = args.step if args.step is not None else snapshot_step(episode.steps)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(args.out, EpisodeCanvas(episode.steps, episode.roadmap, episode.title).frame(step))
        print(f"frame {step} written to {args.out}")
        return 0
    frames = render_frames(episode, every=DEFAULT_EVERY if args.every is None else args.every)
    write_gif(frames, args.out, fps=DEFAULT_FPS if args.fps is None else args.fps)
    print(f"{len(frames)} frames written to {args.out}")
    return 0


BACKENDS = ("sequential", "process", "ray")
COMPARE_BY = ("traffic", "planner")
"""The choices of eval.batch.BACKENDS and eval.compare.COMPARE_BY, spelt out so that `conplan --help`
imports nothing heavy (a test keeps them equal)."""


def register(sub) -> None:
    ev = sub.add_parser("eval", help="run a batch: scenarios x planners x traffic modes x seeds")
    ev.add_argument("--scenarios", required=True, help="selection: FAMILY[:SPLIT][:N], scenario ids, comma-separated")
    ev.add_argument("--planners", default="pdm", help="comma-separated planner specs: NAME, NAME(OPTION=VALUE,...), "
                    "MODULE:CLASS(OPTION=VALUE,...) (your own), an entry point of conplan.planners, or "
                    "learned:CHECKPOINT_NAME with --checkpoint CHECKPOINT_NAME=PATH")
    ev.add_argument("--traffic", default="replay,reactive", help="replay, reactive, hybrid (comma-separated)")
    ev.add_argument("--seeds", default="0", help="e.g. 0-4 or 0,3,7")
    ev.add_argument("--workers", type=cli_args.at_least(1), default=1, help="parallel episodes (process or ray backend)")
    ev.add_argument("--backend", choices=BACKENDS, default=None,
                    help="default: sequential with one worker, process with more")
    ev.add_argument("--ray-address", default=None, help="an existing Ray cluster (e.g. auto); default: a local Ray")
    ev.add_argument("--out", type=cli_args.output_dir, required=True, help="results directory")
    ev.add_argument("--resume", action="store_true", help="continue DIR, skipping the episodes it holds")
    ev.add_argument("--retry-errors", action="store_true", help="with --resume: run error rows again")
    ev.add_argument("--time-limit", type=cli_args.time_limit, default=None,
                    help="wall-clock seconds per episode (default 600, 0: none); past it the episode is an error row")
    ev.add_argument("--checkpoint", action="append", default=[], metavar="NAME=PATH",
                    help="checkpoint of planner learned:NAME (repeatable)")
    ev.add_argument("--replan-period", type=cli_args.replan_period, default=0.1,
                    help="seconds between plans (multiple of 0.1)")
    ev.add_argument("--car-follow-model", choices=CAR_FOLLOW_MODELS, default=CAR_FOLLOW_MODEL,
                    help=f"SUMO's model of the released drivers (default {CAR_FOLLOW_MODEL})")
    ev.add_argument("--lateral-resolution", type=cli_args.positive, default=None,
                    help="metres: SUMO's sublane model, so that its drivers see lateral positions in a lane")
    ev.add_argument("--steps", action="store_true", help="also store per-step records and plans (for render)")
    ev.set_defaults(func=_cmd_eval)

    table = sub.add_parser("table", help="the results table of DIR (writes DIR/table.md and DIR/table.csv)")
    table.add_argument("dir", type=Path)
    table.set_defaults(func=_cmd_table)

    cmp_ = sub.add_parser("compare", help="paired differences b - a of two traffic modes or two planners")
    cmp_.add_argument("dir", type=Path)
    cmp_.add_argument("--by", choices=COMPARE_BY, default="traffic")
    cmp_.add_argument("--a", default="replay", help="the reference (a traffic mode or planner label)")
    cmp_.add_argument("--b", default="reactive", help="compared with a: differences are b - a")
    cmp_.set_defaults(func=_cmd_compare)

    rep = sub.add_parser("report", help="HTML and Markdown report of DIR (tables, figures, snapshots)")
    rep.add_argument("dir", type=Path)
    rep.add_argument("--out", type=cli_args.output_dir, default=None, help="report directory (default DIR/report)")
    rep.add_argument("--snapshots", type=cli_args.at_least(0), default=None, help="episode pictures (default 4, 0: none)")
    rep.set_defaults(func=_cmd_report)

    ren = sub.add_parser("render", help="draw an episode as a GIF (or one frame as PNG)")
    ren.add_argument("--episode", required=True, help="DIR:KEY (KEY from the column 'key' of the results)")
    ren.add_argument("--out", type=cli_args.output_file(".gif", ".png"), required=True,
                     help="FILE.gif, or FILE.png for one frame")
    ren.add_argument("--every", type=cli_args.at_least(1), default=None, help="draw every k-th step (default 2)")
    ren.add_argument("--fps", type=cli_args.positive, default=None, help="frames per second of the GIF (default 10)")
    ren.add_argument("--step", type=cli_args.at_least(0), default=None,
                     help="with a .png: the step to draw (default: a snapshot)")
    ren.set_defaults(func=_cmd_render)
