"""The results store of a batch: one directory that survives crashes and can be resumed.

Layout of ``DIR``::

    config.json                 the resolved batch configuration and every episode's spec, by key
    episodes/<key>.json         one row per finished episode, written atomically as it finishes
    episodes.parquet            all rows, sorted by episode key (consolidated at the end and on read)
    steps/<key>.parquet         per step: time, ego state, chosen candidate, planning time (--steps)
    steps/<key>.npz             the agents and the plans that ``render`` draws (--steps)

Every file is written to a temporary name in its directory and renamed into place, so a killed run
leaves whole files or none; temporary names end in ``.tmp`` and are never read.
"""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_scenarios.errors import DataError
from sumo_scenarios.outdir import check_output_dir

CONFIG_FILE = "config.json"
EPISODES_DIR = "episodes"
RESULTS_FILE = "episodes.parquet"
STEPS_DIR = "steps"
KEY_COLUMNS = ("scenario_id", "planner", "traffic", "seed")
"""The columns that identify an episode; rows are sorted by them."""
RESULTS_ENTRIES = (CONFIG_FILE, EPISODES_DIR, RESULTS_FILE, STEPS_DIR, "table.md", "table.csv", "compare-*",
                   "report", ".*.tmp")
"""What conplan writes into a results directory (glob patterns); `eval` refuses a directory holding
anything else, so that it never mixes its files with a user's."""
ROW_KINDS: dict[str, tuple[type, ...]] = {
    **dict.fromkeys(("key", "scenario_id", "recording_id", "family", "split", "planner", "planner_name",
                     "traffic", "status", "error_type", "error", "checkpoint_sha256"), (str,)),
    "seed": (int,),
    **dict.fromkeys(("collision", "at_fault_collision", "offroad", "stuck", "success", "infeasible", "comfortable",
                     "speeding", "wrong_way", "red_light", "seed_independent"), (bool,)),
    **dict.fromkeys(("progress", "distance_m", "risk_factor", "collisions", "at_fault_collisions", "steps",
                     "planner_time_p50_ms", "planner_time_p95_ms", "infeasible_steps", "red_light_crossings",
                     "overspeed_max_mps", "wrong_way_max_m"), (int, float)),
}
"""The type of each column that tables and resume read (None is a gap, as in error rows); any other
column holds a plain JSON value (text, number, true/false or null)."""
REQUIRED_COLUMNS = ("key", "status", *KEY_COLUMNS)
STATUSES = ("ok", "error")
ATTENTION_TOP_K = 2
"""How many attended agents are kept per plan (render circles the two most attended)."""


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same directory and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _plain(value):
    """A JSON-ready value: numpy scalars as Python ones, NaN as None."""
    if isinstance(value, np.generic):
        value = value.item()
    if value is pd.NA:
        return None
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _arrow_ready(df: pd.DataFrame) -> pd.DataFrame:
    """Columns of bools with gaps (error rows) as pandas' nullable boolean, which Parquet keeps."""
    out = df.copy()
    for col in out.columns:
        values = out[col].dropna()
        if out[col].dtype == object and len(values) and values.map(lambda v: isinstance(v, bool)).all():
            out[col] = out[col].astype("boolean")
    return out


def check_row(row, path: Path) -> dict:
    """``row`` (read from ``path``) if it is an episode row: a JSON object with the identifiers, a known
    status and values of the right types (ROW_KINDS); else a DataError naming the file and the field."""
    if not isinstance(row, dict):
        raise DataError(path, None, "an episode row (a JSON object)", f"a JSON {type(row).__name__}")
    for col in REQUIRED_COLUMNS:
        if row.get(col) is None:
            raise DataError(path, col, f"an episode row with {', '.join(REQUIRED_COLUMNS)}", "missing")
    if row["status"] not in STATUSES:
        raise DataError(path, "status", " or ".join(STATUSES), repr(row["status"]))
    for col, value in row.items():
        kinds = ROW_KINDS.get(col, (str, int, float, bool))
        if value is None or (isinstance(value, kinds) and (bool in kinds or not isinstance(value, bool))):
            continue
        expected = {(str,): "text", (int,): "an integer", (bool,): "true or false", (int, float): "a number"}
        raise DataError(path, col, expected.get(kinds, "a plain value (text, number, true/false or null)"),
                        json.dumps(value)[:80])
    return row


def sort_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Rows in episode-key order (scenario, planner, traffic, seed), with a fresh index."""
    if df.empty:
        return df
    return df.sort_values(list(KEY_COLUMNS), kind="stable").reset_index(drop=True)


@dataclass(frozen=True)
class EpisodeSteps:
    """What one episode looked like step by step: the ego, the agents and the plans (S steps, A agents,
    P plans of up to N candidates of T points; K attended agents per plan).

    Candidate arrays are padded with NaN to the largest N and T of the episode; ``n_candidates`` says
    how many of each plan are real. ``attention_ids`` holds '' (and ``attention_weights`` NaN) where a
    plan has fewer attended agents, or no attention at all (rule-based planners). ``signal_states``
    holds the state character of every traffic-light link of the net (``RoadMap.signal_links``) per
    step (no columns for a net without lights, or steps stored before lights were).
    """

    time_s: np.ndarray  # (S,)
    ego_states: np.ndarray  # (S, 4)
    ego_size: np.ndarray  # (2,) length, width
    agent_ids: np.ndarray  # (A,) str
    agent_states: np.ndarray  # (A, S, 4)
    agent_valid: np.ndarray  # (A, S)
    agent_sizes: np.ndarray  # (A, 2)
    plan_steps: np.ndarray  # (P,)
    candidates: np.ndarray = field(repr=False)  # (P, N, T, 4)
    n_candidates: np.ndarray = field(repr=False)  # (P,)
    rewards: np.ndarray = field(repr=False)  # (P, N)
    constraints: np.ndarray = field(repr=False)  # (P, N)
    probabilities: np.ndarray = field(repr=False)  # (P, N)
    chosen: np.ndarray = field(repr=False)  # (P,)
    planning_time_ms: np.ndarray = field(repr=False)  # (P,)
    attention_ids: np.ndarray = field(repr=False)  # (P, K) str
    attention_weights: np.ndarray = field(repr=False)  # (P, K)
    signal_states: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype="U1"), repr=False)  # (S, L)

    @staticmethod
    def from_episode(trace, plans, t0_s: float, plan_times_s) -> EpisodeSteps:
        """From an episode's EpisodeTrace and Plans (``keep_trace=True``) and the planner's call times."""
        steps = trace.ego_states.shape[0]
        n = max((p.candidates.shape[0] for p in plans), default=1)
        t = max((p.candidates.shape[1] for p in plans), default=1)
        count = len(plans)
        candidates = np.full((count, n, t, 4), np.nan, dtype=np.float32)
        scores = {name: np.full((count, n), np.nan) for name in ("rewards", "constraints", "probabilities")}
        att_ids = np.full((count, ATTENTION_TOP_K), "", dtype=object)
        att_w = np.full((count, ATTENTION_TOP_K), np.nan)
        agents = set(trace.agent_ids)
        for i, plan in enumerate(plans):
            m, h = plan.candidates.shape[:2]
            candidates[i, :m, :h] = plan.candidates
            for name, arr in scores.items():
                arr[i, :m] = getattr(plan, name)
            for j, (agent_id, weight) in enumerate(top_attended_agents(plan, agents)):
                att_ids[i, j], att_w[i, j] = agent_id, weight
        return EpisodeSteps(
            time_s=t0_s + trace.dt_s * np.arange(steps),
            ego_states=np.asarray(trace.ego_states, float),
            ego_size=np.asarray(trace.ego_size, float),
            agent_ids=np.asarray(trace.agent_ids, dtype=str).reshape(-1),
            agent_states=np.asarray(trace.agent_states, float),
            agent_valid=np.asarray(trace.agent_valid, bool),
            agent_sizes=np.asarray(trace.agent_sizes, float).reshape(-1, 2),
            plan_steps=np.asarray(trace.plan_steps, dtype=np.int64),
            candidates=candidates,
            n_candidates=np.array([p.candidates.shape[0] for p in plans], dtype=np.int64),
            chosen=np.array([p.chosen for p in plans], dtype=np.int64),
            planning_time_ms=np.asarray(plan_times_s, float) * 1e3,
            attention_ids=att_ids.astype(str),
            attention_weights=att_w,
            signal_states=(np.zeros((steps, 0), dtype="U1") if trace.signal_states is None
                           else np.asarray(trace.signal_states, dtype="U1")),
            **scores,
        )

    def plan_index(self, step: int) -> int | None:
        """The plan in force at ``step``: the latest one made at or before it (None before the first)."""
        i = int(np.searchsorted(self.plan_steps, step, side="right")) - 1
        return i if i >= 0 else None

    def step_table(self) -> pd.DataFrame:
        """One row per step: step, time, ego x/y/heading/speed, chosen index and planning time (-1 and
        NaN at steps without a plan)."""
        steps = len(self.time_s)
        chosen = np.full(steps, -1, dtype=np.int64)
        plan_ms = np.full(steps, np.nan)
        chosen[self.plan_steps] = self.chosen
        plan_ms[self.plan_steps] = self.planning_time_ms
        x, y, heading, speed = self.ego_states.T
        return pd.DataFrame({"step": np.arange(steps), "time_s": self.time_s, "x_m": x, "y_m": y,
                             "heading_rad": heading, "speed_mps": speed, "chosen": chosen,
                             "planning_time_ms": plan_ms})


def top_attended_agents(plan, agent_ids: set[str], k: int = ATTENTION_TOP_K) -> list[tuple[str, float]]:
    """The ``k`` agents (of ``agent_ids``) with the largest attention weight in ``plan``, largest first.

    Map polylines and the ego are not agents here; a plan without attention gives an empty list.
    """
    if plan.attention is None or plan.attention_ids is None:
        return []
    pairs = [(str(i), float(w)) for i, w in zip(plan.attention_ids, np.asarray(plan.attention), strict=True)
             if str(i) in agent_ids]
    return sorted(pairs, key=lambda p: (-p[1], p[0]))[:k]


class ResultsStore:
    """Reads and writes one results directory (see the module docstring for its layout)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.episodes_dir = self.root / EPISODES_DIR
        self.steps_dir = self.root / STEPS_DIR
        self.results_path = self.root / RESULTS_FILE
        self.config_path = self.root / CONFIG_FILE

    def write_config(self, config: dict) -> Path:
        return atomic_write_bytes(self.config_path, json.dumps(config, indent=1, default=_plain).encode())

    def read_config(self) -> dict:
        if not self.config_path.is_file():
            return {}
        try:
            return json.loads(self.config_path.read_text())
        except json.JSONDecodeError as exc:
            raise DataError(self.config_path, None, "valid JSON", str(exc)) from exc

    def write_episode(self, row: dict) -> Path:
        """One finished episode's row, as DIR/episodes/<key>.json."""
        data = json.dumps({k: _plain(v) for k, v in row.items()}, default=_plain).encode()
        return atomic_write_bytes(self.episodes_dir / f"{row['key']}.json", data)

    def episode_files(self) -> list[Path]:
        """The finished episodes' files (temporary files of unfinished writes are not among them)."""
        return sorted(self.episodes_dir.glob("*.json"))

    def episode_rows(self) -> list[dict]:
        """The rows of every finished episode, one per key: a file copied under another name is the same
        row; two files of one key with different rows, or a file that is not an episode row, are a
        DataError naming the file(s)."""
        rows: dict[str, tuple[Path, dict]] = {}
        for path in self.episode_files():
            try:
                row = check_row(json.loads(path.read_text()), path)
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise DataError(path, None, "an episode row as JSON", str(exc)) from exc
            first = rows.setdefault(row["key"], (path, row))
            if first[1] != row:
                raise DataError(path, "key", "one row per episode key (remove one of the two files)",
                                f"key {row['key']!r} also in {first[0].name}, with other values")
        return [row for _, row in rows.values()]

    def finished(self) -> dict[str, dict]:
        """Key -> row of every finished episode (its "status" "ok" or "error")."""
        return {row["key"]: row for row in self.episode_rows()}

    def consolidate(self) -> pd.DataFrame:
        """Gather the episode files into DIR/episodes.parquet (sorted by key) and return the rows."""
        df = sort_rows(pd.DataFrame(self.episode_rows()))
        if not df.empty:
            buf = _arrow_ready(df).to_parquet(index=False)
            atomic_write_bytes(self.results_path, buf)
        return df

    def load(self) -> pd.DataFrame:
        """All rows: from the episode files when there are any (consolidating them), else the Parquet
        index alone (results copied without their episode files)."""
        if self.episode_files():
            return self.consolidate()
        if self.results_path.is_file():
            return self.read_index()
        raise DataError(self.root, None, f"a results directory ({EPISODES_DIR}/ or {RESULTS_FILE}) written by "
                                         "`conplan eval`", "no results")

    def read_index(self) -> pd.DataFrame:
        """The rows of DIR/episodes.parquet, checked: readable, with the identifiers, one row per key."""
        import pyarrow

        try:
            df = pd.read_parquet(self.results_path)
        except (OSError, ValueError, pyarrow.ArrowException) as exc:
            raise DataError(self.results_path, None, "a Parquet file of episode rows written by `conplan eval`",
                            f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from exc
        missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
        if missing:
            raise DataError(self.results_path, missing[0], f"columns {', '.join(REQUIRED_COLUMNS)}", "missing")
        dup = df.drop_duplicates().duplicated("key")
        if dup.any():
            raise DataError(self.results_path, "key", "one row per episode key",
                            f"key {df.drop_duplicates()['key'][dup].iloc[0]!r} twice, with other values")
        return sort_rows(df.drop_duplicates().reset_index(drop=True))

    def prepare_run(self, resume: bool) -> None:
        """Check that a batch may write here, before it runs: a new or empty directory, or with ``resume``
        one of conplan's results; never a file or a folder holding other files. A results directory
        with only the Parquet index gets its episode files back from it first, so that resuming keeps
        every row it does not run again."""
        check_output_dir(self.root, RESULTS_ENTRIES, what="results", replaces=False)
        has_index = self.results_path.is_file()
        files = self.episode_files()
        if not resume and (files or has_index):
            found = f"{len(files)} finished episodes" if files else f"{RESULTS_FILE} without episode files"
            raise DataError(self.root, None, "an empty results directory, or --resume to continue this one", found)
        if resume and has_index and not files:
            for row in self.read_index().to_dict("records"):  # gaps are the columns a row did not have
                plain = {k: _plain(v) for k, v in row.items()}
                self.write_episode(check_row({k: v for k, v in plain.items() if v is not None}, self.results_path))

    def write_steps(self, key: str, steps: EpisodeSteps) -> None:
        """DIR/steps/<key>.parquet (per-step table) and DIR/steps/<key>.npz (agents and plans)."""
        buf = io.BytesIO()
        arrays = {name: getattr(steps, name) for name in EpisodeSteps.__dataclass_fields__}
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(self.steps_dir / f"{key}.npz", buf.getvalue())
        atomic_write_bytes(self.steps_dir / f"{key}.parquet", steps.step_table().to_parquet(index=False))

    def has_steps(self, key: str) -> bool:
        return (self.steps_dir / f"{key}.npz").is_file()

    def read_steps(self, key: str) -> EpisodeSteps:
        path = self.steps_dir / f"{key}.npz"
        if not path.is_file():
            raise DataError(path, None, "the steps of an episode run with --steps", "no such file")
        with np.load(path, allow_pickle=False) as data:
            optional = ("signal_states",)  # steps stored before issue 13
            missing = [n for n in EpisodeSteps.__dataclass_fields__ if n not in data.files and n not in optional]
            if missing:
                raise DataError(path, missing[0], "an array of the episode's steps", "missing")
            return EpisodeSteps(**{n: data[n] for n in EpisodeSteps.__dataclass_fields__ if n in data.files})
