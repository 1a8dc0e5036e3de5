"""Batches of closed-loop episodes: the episode specs, the worker pools that run them, and the run loop.

A batch is scenarios x planners x traffic modes x seeds. Each episode is an ``EpisodeSpec`` that holds
everything a worker needs (the scenario reference and the cache root, the planner spec, the traffic
mode, the seed), so that its result depends on the spec alone: not on the backend, the worker count or
the order. Worker pools share one interface (``imap`` yielding ``TaskResult`` in completion order):

- ``sequential``: in this process, one episode after the other;
- ``process``: spawned worker processes, one SUMO each; a worker that runs past the hard timeout (the
  episode's time limit plus ``HARD_TIMEOUT_GRACE_S``) or dies is killed and replaced;
- ``ray``: Ray tasks of one CPU each, on a local Ray (``ray.init()``) or an existing cluster.

Finished episodes are written to the results store as they arrive (eval.store), so ``resume`` skips
them after a crash (unless their learned planner's checkpoint file has changed since).
"""

from __future__ import annotations

import json
import re
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, replace
from hashlib import sha256
from pathlib import Path
from typing import Any

import pandas as pd

from bridge.session import CAR_FOLLOW_MODEL, RANDOM_CAR_FOLLOW_MODELS, STEP_S
from bridge.traffic import TRAFFIC_MODES as _TRAFFIC
from eval.cli_args import MAX_SEED
from eval.store import EpisodeSteps, ResultsStore
from sumo_scenarios.errors import DataError, require_file
from sumo_scenarios.provenance import CODE_KEYS, project_versions

TRAFFIC_MODES = tuple(_TRAFFIC)
DEFAULT_TRAFFIC = ("replay", "reactive")
"""The modes a batch runs unless told: the paper's two; ``hybrid`` is asked for by name."""
DEFAULT_TIME_LIMIT_S = 600.0
"""Wall-clock limit of one episode; the bundled scenarios take a second or less."""
HARD_TIMEOUT_GRACE_S = 60.0
"""How long past its time limit a process worker may go (the limit is checked between steps) before it
is taken to be stuck inside SUMO and killed."""
BACKENDS = ("sequential", "process", "ray")
MAX_SEEDS = 10_000
"""Seeds of one range: more episodes than any batch runs, few enough to list."""
_SAFE_KEY_CHARS = re.compile(r"[^A-Za-z0-9._@=+-]")
_PLANNER_SPEC = re.compile(r"^(?P<name>[A-Za-z_][\w.-]*)(?::(?P<ref>[A-Za-z0-9_.+-]+))?(?:\((?P<options>[^()]*)\))?$")
PLANNER_SPEC_HELP = ("NAME, NAME(OPTION=VALUE,...), MODULE:CLASS(OPTION=VALUE,...) or learned:CHECKPOINT_NAME "
                     "(with --checkpoint CHECKPOINT_NAME=PATH); e.g. pdm, idm(target_speed_mps=10), "
                     "my_pkg.planners:MyPlanner(gain=2), learned:full")


# ---------------------------------------------------------------------------------------------- specs

@dataclass(frozen=True)
class PlannerSpec:
    """A planner as the batch names it: ``label`` is what the tables show (``pdm``, ``learned:full``).

    ``name`` is a built-in name, an entry point of ``conplan.planners`` or ``module:Class``
    (eval.planner_lookup); ``import_path`` the folder that module was imported from, so that any
    worker imports it too.
    """

    label: str
    name: str
    options: tuple[tuple[str, Any], ...] = ()
    checkpoint: str | None = None
    checkpoint_sha256: str = ""
    import_path: str = ""

    def make(self):
        """A new planner of this spec."""
        from eval.planner_lookup import make_planner

        extra = {"checkpoint": self.checkpoint} if self.checkpoint else {}
        return make_planner(self.name, {**dict(self.options), **extra}, self.import_path)

    @staticmethod
    def from_dict(d: dict) -> PlannerSpec:
        return PlannerSpec(label=d["label"], name=d["name"], options=tuple((k, v) for k, v in d["options"]),
                           checkpoint=d.get("checkpoint"), checkpoint_sha256=d.get("checkpoint_sha256", ""),
                           import_path=d.get("import_path", ""))


def split_top_level(text: str) -> list[str]:
    """``text`` split at the commas that are not inside parentheses, items stripped, empty ones dropped."""
    items, depth, cur = [], 0, []
    for ch in text:
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if ch == "," and depth == 0:
            items.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    items.append("".join(cur))
    return [s.strip() for s in items if s.strip()]


def _option_value(text: str):
    """A JSON literal (number, true/false, null, "string") or else the text itself."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def file_sha256(path: str | Path) -> str:
    digest = sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def parse_planner(text: str, checkpoints: dict[str, str] | None = None) -> PlannerSpec:
    """A PlannerSpec from ``NAME``, ``NAME(OPTION=VALUE,...)``, ``MODULE:CLASS[(...)]`` or
    ``learned:CHECKPOINT_NAME[(...)]``. A module reference is imported here (eval.planner_lookup), so
    that a misspelt one stops the batch before it starts and its folder goes with the spec."""
    from eval.planner_lookup import PlannerNotFound, is_module_reference, resolve_reference

    label = re.sub(r"\s+", "", text)
    m = _PLANNER_SPEC.match(label)
    if not m:
        raise DataError("--planners", None, PLANNER_SPEC_HELP, repr(text))
    import_path = ""
    if m["ref"] is not None and m["name"] != "learned":
        reference = f"{m['name']}:{m['ref']}"
        if not is_module_reference(reference):
            raise DataError("--planners", label, "MODULE:CLASS (a dotted module name and an attribute), "
                            "or :CHECKPOINT_NAME only after 'learned'", repr(reference))
        try:
            _, import_path = resolve_reference(reference)
        except PlannerNotFound as exc:
            raise DataError("--planners", label, "a module:Class that Python can import", str(exc)) from exc
    options: dict[str, Any] = {}
    for item in split_top_level(m["options"] or ""):
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise DataError("--planners", label, "options as OPTION=VALUE", repr(item))
        options[key] = _option_value(value)
    name, ref = m["name"], m["ref"]
    checkpoint = options.pop("checkpoint", None) if name == "learned" else None
    if ref is not None and name != "learned":
        return PlannerSpec(label, f"{name}:{ref}", tuple(sorted(options.items())), import_path=import_path)
    if ref is not None:
        if ref not in (checkpoints or {}):
            raise DataError("--checkpoint", ref, f"--checkpoint {ref}=PATH for planner {label!r}",
                            f"checkpoints given: {sorted(checkpoints or {}) or 'none'}")
        checkpoint = checkpoints[ref]
    if name == "learned" and checkpoint is None:
        raise DataError("--planners", label, "learned:CHECKPOINT_NAME with --checkpoint CHECKPOINT_NAME=PATH")
    digest = ""
    if checkpoint is not None:
        checkpoint = str(require_file(Path(checkpoint).expanduser().resolve(), "planner checkpoint"))
        digest = file_sha256(checkpoint)
    return PlannerSpec(label, name, tuple(sorted(options.items())), checkpoint, digest)


def check_planner(spec: PlannerSpec) -> None:
    """Refuse, before any episode runs, a spec whose planner cannot be made: an unknown name or option,
    something that is not a planner, or a checkpoint that fails its checks (planner.checkpoint).
    Learned planners are not built here: that would set this process's torch threads (planner.learned)."""
    import inspect

    from eval.planner_lookup import PlannerNotFound, resolve_planner

    try:
        resolve_planner(spec.name, spec.import_path)
    except PlannerNotFound as exc:
        raise DataError("--planners", spec.label, "a built-in planner, an entry point or module:Class",
                        str(exc)) from exc
    try:
        if spec.name == "learned":
            from planner.checkpoint import load_checkpoint
            from planner.learned import LearnedPlanner

            inspect.signature(LearnedPlanner).bind(checkpoint=spec.checkpoint, **dict(spec.options))
            load_checkpoint(spec.checkpoint)
        else:
            spec.make()
    except DataError:
        raise
    except Exception as exc:  # a user's planner may fail in any way: one line naming it, before the batch
        raise DataError("--planners", spec.label, "a planner made from these options",
                        f"{type(exc).__name__}: {exc}") from exc


def parse_planners(text: str, checkpoints: dict[str, str] | None = None) -> tuple[PlannerSpec, ...]:
    """Comma-separated planner specs (commas inside an option list stay with it)."""
    specs = tuple(parse_planner(item, checkpoints) for item in split_top_level(text))
    if not specs:
        raise DataError("--planners", None, PLANNER_SPEC_HELP, "nothing")
    return specs


def parse_checkpoints(items: Sequence[str]) -> dict[str, str]:
    """``NAME=PATH`` items as a dict."""
    out = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or not name or not path:
            raise DataError("--checkpoint", None, "NAME=PATH", repr(item))
        out[name] = path
    return out


def parse_seeds(text: str) -> tuple[int, ...]:
    """``0-4`` -> (0, 1, 2, 3, 4); ``0,3,7``; ``1-2,5``: sorted, without duplicates."""
    seeds: set[int] = set()
    for item in split_top_level(text):
        lo, sep, hi = item.partition("-")
        if (not lo.isdigit() or (sep and not hi.isdigit()) or (sep and int(hi) < int(lo))
                or int(hi if sep else lo) > MAX_SEED or (sep and int(hi) - int(lo) >= MAX_SEEDS)):
            raise DataError("--seeds", None, f"seeds from 0 to {MAX_SEED} as N, A-B (A <= B, at most {MAX_SEEDS}) "
                            "or a comma-separated list of them", repr(item))
        seeds.update(range(int(lo), int(hi if sep else lo) + 1))
    if not seeds:
        raise DataError("--seeds", None, "at least one seed", repr(text))
    return tuple(sorted(seeds))


def parse_traffic(text: str) -> tuple[str, ...]:
    modes = tuple(split_top_level(text))
    bad = [m for m in modes if m not in TRAFFIC_MODES]
    if bad or not modes:
        raise DataError("--traffic", None, f"a comma-separated list of {', '.join(TRAFFIC_MODES)}", repr(text))
    return modes


def episode_key(scenario_id: str, planner_label: str, traffic: str, seed: int) -> str:
    """A file-name-safe key of one episode, e.g. ``tiny-cross+v00_WE@1.0__pdm__replay__s0``."""
    parts = (scenario_id.replace("/", "+"), planner_label, traffic)
    return "__".join(_SAFE_KEY_CHARS.sub("-", p) for p in parts) + f"__s{int(seed)}"


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to run: everything a worker on any machine with the same cache layout needs."""

    key: str
    scenario_ref: str  # what sumo_scenarios.catalog.resolve_scenario takes
    scenario_id: str
    recording_id: str
    family: str
    split: str
    planner: PlannerSpec
    traffic: str
    seed: int
    cache: str
    replan_period_s: float = STEP_S
    time_limit_s: float | None = DEFAULT_TIME_LIMIT_S
    keep_steps: bool = False
    car_follow_model: str = CAR_FOLLOW_MODEL
    lateral_resolution_m: float | None = None
    seed_independent: bool = False

    def identifiers(self) -> dict:
        return {"key": self.key, "scenario_id": self.scenario_id, "recording_id": self.recording_id,
                "family": self.family, "split": self.split, "planner": self.planner.label,
                "planner_name": self.planner.name, "traffic": self.traffic, "seed": self.seed,
                "checkpoint_sha256": self.planner.checkpoint_sha256, "seed_independent": self.seed_independent}

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> EpisodeSpec:
        return EpisodeSpec(**{**d, "planner": PlannerSpec.from_dict(d["planner"])})


@dataclass(frozen=True)
class BatchConfig:
    """What a batch evaluates: a scenario selection (sumo_scenarios.catalog) x planners x traffic x seeds."""

    scenarios: str
    planners: tuple[PlannerSpec, ...]
    traffic: tuple[str, ...] = DEFAULT_TRAFFIC
    seeds: tuple[int, ...] = (0,)
    time_limit_s: float | None = DEFAULT_TIME_LIMIT_S
    replan_period_s: float = STEP_S
    keep_steps: bool = False
    cache: str | None = None
    car_follow_model: str = CAR_FOLLOW_MODEL
    lateral_resolution_m: float | None = None

    def __post_init__(self):
        if not self.planners:
            raise ValueError("a batch needs at least one planner")
        bad = [m for m in self.traffic if m not in TRAFFIC_MODES]
        if bad or not self.traffic:
            raise ValueError(f"traffic modes must be among {TRAFFIC_MODES}, got {self.traffic}")
        if not self.seeds:
            raise ValueError("a batch needs at least one seed")
        if self.time_limit_s is not None and self.time_limit_s <= 0:
            raise ValueError(f"time_limit_s must be positive, got {self.time_limit_s}")


def _scenario_ref(recording, scenario, root: Path) -> str:
    """The scenario id when the recording sits in the cache at its standard place, else PATH#ID."""
    standard = root / recording.meta.family / recording.meta.id
    if standard.resolve() == recording.root.resolve():
        return scenario.id
    return f"{recording.root.resolve()}#{scenario.id}"


def seed_matters(planner: PlannerSpec, traffic: str, car_follow_model: str, own_vtypes: bool = False) -> bool:
    """Whether an episode's result depends on its seed: the planner draws random numbers (one of your
    own that does not say ``deterministic = True``), or SUMO's drivers do (reactive or hybrid
    traffic under a car-following model with driver randomness, or on a recording whose vehicles keep
    vTypes of their own, which may dawdle). Logged traffic and the built-in planners do not: such
    episodes are the same under every seed."""
    from eval.planner_lookup import is_deterministic

    if not is_deterministic(planner.name, planner.import_path):
        return True
    return traffic != "replay" and (own_vtypes or car_follow_model in RANDOM_CAR_FOLLOW_MODELS)


def episode_specs(config: BatchConfig) -> list[EpisodeSpec]:
    """Every episode of the batch, sorted by (scenario, planner, traffic, seed). An episode whose
    result does not depend on the seed (seed_matters) is run once, under the first seed."""
    from sumo_scenarios.catalog import cache_dir, select_scenarios

    root = (Path(config.cache) if config.cache is not None else cache_dir()).expanduser().resolve()
    pairs = select_scenarios(config.scenarios, cache=root)
    seeded = {(rec.root, i, traffic): seed_matters(p, traffic, config.car_follow_model, bool(rec.vtypes()))
              for rec in {rec.root: rec for rec, _ in pairs}.values()
              for i, p in enumerate(config.planners) for traffic in config.traffic}
    specs = [
        EpisodeSpec(key=episode_key(sc.id, p.label, traffic, seed), scenario_ref=_scenario_ref(rec, sc, root),
                    scenario_id=sc.id, recording_id=rec.meta.id, family=rec.meta.family, split=sc.split,
                    planner=p, traffic=traffic, seed=seed, cache=str(root),
                    replan_period_s=config.replan_period_s, time_limit_s=config.time_limit_s,
                    keep_steps=config.keep_steps, car_follow_model=config.car_follow_model,
                    lateral_resolution_m=config.lateral_resolution_m, seed_independent=not seeded[rec.root, i, traffic])
        for rec, sc in pairs for i, p in enumerate(config.planners) for traffic in config.traffic
        for seed in (config.seeds if seeded[rec.root, i, traffic] else config.seeds[:1])
    ]
    keys: dict[str, EpisodeSpec] = {}
    for s in specs:
        if s.key in keys and keys[s.key] != s:
            raise DataError("--planners", None, "planner labels that stay distinct as file names",
                            f"{keys[s.key].planner.label!r} and {s.planner.label!r} both give key {s.key!r}")
        keys[s.key] = s
    return sorted(keys.values(), key=lambda s: (s.scenario_id, s.planner.label, s.traffic, s.seed))


# ----------------------------------------------------------------------------------- one episode

@dataclass(frozen=True)
class EpisodeOutcome:
    """What a worker sends back: the episode's row, and its steps when the spec keeps them."""

    row: dict
    steps: EpisodeSteps | None = None


class _TimedPlanner:
    """Wraps a planner to time every ``plan`` call (the per-step planning times of the steps store)."""

    def __init__(self, planner, name: str):
        self.inner = planner
        self.name = name
        self.times_s: list[float] = []

    def reset(self, scenario, recording) -> None:
        self.inner.reset(scenario, recording)

    def plan(self, scene):
        t0 = time.perf_counter()
        try:
            return self.inner.plan(scene)
        finally:
            self.times_s.append(time.perf_counter() - t0)


def error_row(spec: EpisodeSpec, error_type: str, message: str) -> dict:
    """The row of an episode that raised, ran out of time or lost its worker."""
    return {**spec.identifiers(), "status": "error", "error_type": error_type, "error": message}


def run_spec(spec: EpisodeSpec) -> EpisodeOutcome:
    """Run one episode; any exception becomes an error row (status "error", its type and message)."""
    try:
        return _run_spec(spec)
    except Exception as exc:  # an episode's failure is a result, the batch goes on
        return EpisodeOutcome(error_row(spec, type(exc).__name__, str(exc) or repr(exc)))


def _run_spec(spec: EpisodeSpec) -> EpisodeOutcome:
    from bridge.episode import EpisodeConfig, run_episode
    from sumo_scenarios.catalog import resolve_scenario

    recording, scenario = resolve_scenario(spec.scenario_ref, cache=spec.cache)
    inner = spec.planner.make()
    planner = _TimedPlanner(inner, spec.planner.label)
    config = EpisodeConfig(traffic=spec.traffic, seed=spec.seed, replan_period_s=spec.replan_period_s,
                           keep_trace=spec.keep_steps, time_limit_s=spec.time_limit_s,
                           car_follow_model=spec.car_follow_model, lateral_resolution_m=spec.lateral_resolution_m)
    result = run_episode(recording, scenario, planner, config)
    row = {**spec.identifiers(), "status": "ok", "error_type": "", "error": "",
           "variant": str(getattr(inner, "variant", "")), **result.row()}
    row["planner"] = spec.planner.label
    steps = None
    if spec.keep_steps:
        t0_s = scenario.start_s - round(scenario.history_s / config.dt_s) * config.dt_s
        steps = EpisodeSteps.from_episode(result.trace, result.plans, t0_s, planner.times_s)
    return EpisodeOutcome(row, steps)


# -------------------------------------------------------------------------------------- executors

@dataclass(frozen=True)
class TaskResult:
    """The outcome of one task: its index in the submitted items and its value, or why it has none."""

    index: int
    value: Any = None
    error_type: str = ""
    error: str = ""

    @property
    def ok(self) -> bool:
        return not self.error_type


class SequentialExecutor:
    """Runs the tasks in this process, in order. Time limits are the tasks' own (soft) ones."""

    def __enter__(self) -> SequentialExecutor:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def imap(self, fn: Callable, items: Sequence, timeout_s: float | None = None) -> Iterator[TaskResult]:
        for i, item in enumerate(items):
            try:
                yield TaskResult(i, fn(item))
            except Exception as exc:
                yield TaskResult(i, None, type(exc).__name__, str(exc))


_READY = "ready"


def _worker_loop(conn) -> None:
    """A process worker: run (index, fn, item) tasks from the pipe until it closes or sends None.

    It ignores SIGINT (a Ctrl-C reaches the whole process group: the parent decides, and kills busy
    workers) and leaves quietly when the parent has gone (a closed pipe)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()
    try:
        conn.send(_READY)
        while (task := conn.recv()) is not None:
            index, fn, item = task
            try:
                out = (index, fn(item), "", "")
            except Exception as exc:
                out = (index, None, type(exc).__name__, str(exc))
            conn.send(out)
    except (EOFError, OSError):  # BrokenPipeError included
        return


def _die_with_parent() -> None:
    """On Linux, have the kernel kill this worker when the batch process dies (kill -9 included), so
    that no worker of a killed batch runs its episode on to the end."""
    import ctypes
    import signal

    try:
        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux
        pass


class _Worker:
    def __init__(self, ctx):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_loop, args=(child,), daemon=True)
        self.process.start()
        child.close()
        self.ready = False
        self.task: tuple[int, float] | None = None  # (index, start time) of the task it runs

    def kill(self) -> None:
        self.process.kill()
        self.process.join()
        self.conn.close()


class ProcessExecutor:
    """Spawned worker processes (one SUMO each, never threads), with a hard per-task timeout.

    A worker whose task runs past ``timeout_s`` is killed and replaced and the task fails with
    ``EpisodeTimeout``; a worker that dies (a crash inside SUMO) fails its task with ``WorkerDied``.
    """

    def __init__(self, workers: int):
        if workers < 1:
            raise ValueError(f"workers must be at least 1, got {workers}")
        self.workers = workers
        self._pool: list[_Worker] = []

    def __enter__(self) -> ProcessExecutor:
        import multiprocessing

        self._ctx = multiprocessing.get_context("spawn")
        self._pool = [_Worker(self._ctx) for _ in range(self.workers)]
        return self

    def __exit__(self, *exc) -> None:
        idle = [w for w in self._pool if w.task is None and w.process.is_alive()]
        for w in idle:
            try:
                w.conn.send(None)
            except OSError:
                pass
        for w in self._pool:
            if w in idle:
                w.process.join(timeout=5)
            if w.process.is_alive():  # busy when the caller stopped early: its result is not wanted
                w.kill()
        self._pool = []

    def wait_ready(self, timeout_s: float = 120.0) -> None:
        """Block until every worker has started (benchmarks time the episodes, not the start-up)."""
        from multiprocessing.connection import wait

        deadline = time.monotonic() + timeout_s
        while not all(w.ready for w in self._pool):
            waiting = {w.conn: w for w in self._pool if not w.ready}
            ready = wait(list(waiting), timeout=max(0.0, deadline - time.monotonic()))
            if not ready:
                raise TimeoutError(f"worker processes not started after {timeout_s:.0f} s")
            for conn in ready:
                try:
                    msg = conn.recv()
                except EOFError:
                    raise RuntimeError("a worker process failed to start") from None
                waiting[conn].ready = msg == _READY

    def _replace(self, worker: _Worker) -> None:
        worker.kill()
        self._pool[self._pool.index(worker)] = _Worker(self._ctx)

    def imap(self, fn: Callable, items: Sequence, timeout_s: float | None = None) -> Iterator[TaskResult]:
        from multiprocessing.connection import wait

        queue = deque(enumerate(items))
        while queue or any(w.task is not None for w in self._pool):
            for w in self._pool:
                if w.ready and w.task is None and queue:
                    index, item = queue.popleft()
                    w.conn.send((index, fn, item))
                    w.task = (index, time.monotonic())
            now = time.monotonic()
            deadlines = [w.task[1] + timeout_s - now for w in self._pool if w.task is not None and timeout_s]
            waiting = {w.conn: w for w in self._pool} | {w.process.sentinel: w for w in self._pool}
            ready = wait(list(waiting), timeout=max(0.0, min(deadlines)) if deadlines else None)
            for w in {waiting[obj] for obj in ready}:
                try:
                    msg = w.conn.recv() if w.conn.poll() else None
                except (EOFError, OSError):
                    msg = None
                if msg == _READY:
                    w.ready = True
                elif msg is not None:
                    w.task = None
                    yield TaskResult(*msg)
                elif not w.process.is_alive():
                    task, code = w.task, w.process.exitcode
                    if not w.ready:  # it never started: a new one would not either
                        raise RuntimeError(f"a worker process failed to start (exit code {code}); a script "
                                           "that starts workers needs an `if __name__ == '__main__':` guard")
                    self._replace(w)
                    if task is not None:
                        yield TaskResult(task[0], None, "WorkerDied", f"the worker process exited with code {code}")
            now = time.monotonic()
            for w in list(self._pool):
                if w.task is not None and timeout_s and now - w.task[1] > timeout_s:
                    index = w.task[0]
                    self._replace(w)
                    yield TaskResult(index, None, "EpisodeTimeout",
                                     f"killed after {timeout_s:.0f} s without a result (hard timeout)")


class RayExecutor:
    """Ray tasks of one CPU each, on a local Ray (``address`` None: ``ray.init`` with ``workers`` CPUs)
    or an existing cluster (``address``, e.g. ``auto`` or ``ray://HEAD:10001``; its workers need conplan
    installed and the scenario cache at the same path). Time limits are the episodes' own."""

    def __init__(self, workers: int, address: str | None = None):
        self.workers = workers
        self.address = address
        self._started = False

    def __enter__(self) -> RayExecutor:
        try:
            import ray
        except ModuleNotFoundError as exc:
            raise SystemExit("the ray backend needs Ray: pip install 'conplan[distributed]'") from exc

        if not ray.is_initialized():
            if self.address:
                ray.init(address=self.address, logging_level="warning")
            else:
                ray.init(num_cpus=self.workers, include_dashboard=False, logging_level="warning")
            self._started = True
        return self

    def __exit__(self, *exc) -> None:
        if self._started:
            import ray

            ray.shutdown()
            self._started = False

    def imap(self, fn: Callable, items: Sequence, timeout_s: float | None = None) -> Iterator[TaskResult]:
        import ray
        from ray.exceptions import RayError, RayTaskError

        remote = ray.remote(num_cpus=1, max_retries=0)(fn)
        pending = {remote.remote(item): i for i, item in enumerate(items)}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                index = pending.pop(ref)
                try:
                    yield TaskResult(index, ray.get(ref))
                except RayTaskError as exc:
                    cause = exc.cause if isinstance(exc.cause, BaseException) else exc
                    yield TaskResult(index, None, type(cause).__name__, str(cause))
                except RayError as exc:
                    yield TaskResult(index, None, type(exc).__name__, str(exc))


def make_executor(backend: str, workers: int = 1, ray_address: str | None = None):
    """The worker pool of a backend name: sequential, process or ray."""
    if backend == "sequential":
        return SequentialExecutor()
    if backend == "process":
        return ProcessExecutor(workers)
    if backend == "ray":
        return RayExecutor(workers, ray_address)
    raise ValueError(f"unknown backend {backend!r}; known: {', '.join(BACKENDS)}")


# -------------------------------------------------------------------------------------- the batch

@dataclass(frozen=True)
class RunOptions:
    """How a batch runs (not what it computes: results do not depend on these)."""

    backend: str = "sequential"
    workers: int = 1
    ray_address: str | None = None
    resume: bool = False
    retry_errors: bool = False
    progress: bool = True

    def __post_init__(self):
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r}; known: {', '.join(BACKENDS)}")
        if self.workers < 1:
            raise ValueError(f"workers must be at least 1, got {self.workers}")


def _check_resumable(store: ResultsStore, config: BatchConfig, finished: dict) -> None:
    if not finished:
        return
    batch = store.read_config().get("batch", {})
    # Each changes every result: the old and new rows would not compare.
    for name, what in (("replan_period_s", "replan period"), ("car_follow_model", "car-following model"),
                       ("lateral_resolution_m", "lateral resolution")):
        before, now = batch.get(name, getattr(BatchConfig, name)), getattr(config, name)
        if before != now:
            raise DataError(store.config_path, f"batch.{name}", f"the same {what} to resume", f"{before} before, {now} now")


def _other_checkpoint(before: dict | None, spec: EpisodeSpec) -> bool:
    """Whether a finished episode ran another checkpoint file than ``spec`` names (it is run again)."""
    return before is not None and before.get("planner", {}).get("checkpoint_sha256") != spec.planner.checkpoint_sha256


def _other_code(row: dict, versions: dict[str, str]) -> bool:
    """Whether a finished episode ran under another conplan version or other sources than this run's
    (it is run again: the planners or the metrics may have changed, and its row would not compare)."""
    return any(row.get(name, "") != versions[name] for name in CODE_KEYS)


def default_backend(workers: int) -> str:
    """The backend of a local run: worker processes when there is more than one worker."""
    return "process" if workers > 1 else "sequential"


def run_batch(config: BatchConfig, out_dir: str | Path, options: RunOptions = RunOptions()) -> pd.DataFrame:
    """Run every episode of ``config`` not yet finished in ``out_dir`` and return all rows, sorted.

    Rows are written as episodes finish and consolidated into DIR/episodes.parquet at the end (also
    after an interruption). An episode that fails becomes an error row; the others go on.
    """
    from tqdm import tqdm

    store = ResultsStore(out_dir)
    store.prepare_run(options.resume)
    for planner in config.planners:
        check_planner(planner)
    specs = episode_specs(config)
    finished = store.finished()
    _check_resumable(store, config, finished)
    previous = store.read_config().get("episodes", {}) if options.resume else {}
    versions = project_versions()
    todo = [s for s in specs if s.key not in finished or _other_checkpoint(previous.get(s.key), s)
            or _other_code(finished[s.key], versions)
            or (options.retry_errors and finished[s.key]["status"] == "error")]
    store.write_config({
        "batch": {**asdict(config), "planners": [asdict(p) for p in config.planners]},
        "run": asdict(options),
        "versions": versions,
        "episodes": previous | {s.key: s.to_dict() for s in specs},
    })
    timeout_s = config.time_limit_s + HARD_TIMEOUT_GRACE_S if config.time_limit_s else None
    errors = 0
    try:
        with make_executor(options.backend, options.workers, options.ray_address) as pool, \
                tqdm(total=len(todo), unit="episode", desc="episodes", disable=not options.progress) as bar:
            for res in pool.imap(run_spec, todo, timeout_s):
                spec = todo[res.index]
                if res.ok:
                    outcome: EpisodeOutcome = res.value
                    row = outcome.row
                    if outcome.steps is not None:
                        store.write_steps(spec.key, outcome.steps)
                else:
                    row = error_row(spec, res.error_type, res.error)
                errors += row["status"] != "ok"
                store.write_episode({**row, **versions})
                bar.update(1)
                bar.set_postfix(errors=errors)
    finally:
        rows = store.consolidate()
    return rows


def rerun_spec(spec: EpisodeSpec) -> EpisodeOutcome:
    """The episode of ``spec`` again, keeping its steps (for rendering an episode stored without them)."""
    return run_spec(replace(spec, keep_steps=True))
