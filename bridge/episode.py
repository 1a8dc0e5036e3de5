"""One closed-loop episode: the planner drives the ego in SUMO, the traffic mode drives the rest.

Each step: agents that enter are added as ghosts, ghosts are moved to their logged state (and the ego
to the planner's trajectory), SUMO steps, every vehicle is read back through subscriptions, vehicles
are released to SUMO's drivers under reactive traffic, and the planner is asked for a new plan at its
replanning period. The metrics are computed from the recorded trace once the episode ends.
"""

from __future__ import annotations

import random
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import shapely

from bridge.actors import Actors
from bridge.metrics import EpisodeTrace, episode_metrics
from bridge.session import STEP_S, SumoOptions, SumoSession
from bridge.traffic import nearest_edge, route_edges, traffic_mode
from planner.plan import Plan, Planner
from planner.scene import HORIZON_S, StateHistory, build_scene
from sumo_scenarios.errors import DataError
from sumo_scenarios.recording import Recording, Scenario


class EpisodeTimeout(RuntimeError):
    """The episode ran past its wall-clock limit."""


@dataclass(frozen=True)
class EpisodeConfig:
    """How to run one episode. ``replan_period_s`` must be a multiple of ``dt_s``."""

    traffic: str = "replay"
    seed: int = 0
    dt_s: float = STEP_S
    replan_period_s: float = STEP_S
    horizon_s: float = HORIZON_S
    fcd_file: Path | None = None
    keep_trace: bool = False
    time_limit_s: float | None = None

    def __post_init__(self):
        traffic_mode(self.traffic)
        ratio = self.replan_period_s / self.dt_s
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(f"replan_period_s {self.replan_period_s} must be a positive multiple of dt_s {self.dt_s}")


@dataclass(frozen=True)
class EpisodeResult:
    """One row of results: identifiers, metrics, timings, versions (and the trace when kept)."""

    scenario_id: str
    recording_id: str
    family: str
    planner: str
    traffic: str
    seed: int
    metrics: dict
    steps: int
    planner_time_p50_ms: float
    planner_time_p95_ms: float
    wall_time_s: float
    sim_time_s: float
    handed_over: int
    sumo_collision_steps: int
    sumo_version: str
    trace: EpisodeTrace | None = field(default=None, repr=False)
    plans: tuple[Plan, ...] = field(default=(), repr=False)

    def row(self) -> dict:
        """A flat dict: the identifiers, every metric and the timings (no trace)."""
        d = {k: v for k, v in asdict(self).items() if k not in ("metrics", "trace", "plans")}
        return {**d, **self.metrics}


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % 2**32)
    if "torch" in sys.modules:
        sys.modules["torch"].manual_seed(seed)


def _ego_on_lane(ego_states: np.ndarray, scenario: Scenario, recording: Recording) -> np.ndarray:
    """Whether the ego's centre lies on one of its route lanes, per step (for lateral at-fault hits)."""
    lanes = [recording.roadmap.lanes[lane] for lane in scenario.route_lanes]
    area = shapely.union_all([lane.polygon() for lane in lanes])
    return shapely.contains_xy(area, ego_states[:, 0], ego_states[:, 1])


def run_episode(recording: Recording, scenario: Scenario, planner: Planner, config: EpisodeConfig) -> EpisodeResult:
    """Run ``scenario`` with ``planner`` driving the ego under ``config``'s traffic mode and seed."""
    wall0 = time.perf_counter()
    _seed_everything(config.seed)
    dt = config.dt_s
    history_steps = int(round(scenario.history_s / dt))
    t0 = scenario.start_s - history_steps * dt
    last = int(round((scenario.end_s - t0) / dt))
    replan_steps = int(round(config.replan_period_s / dt))
    source = recording.root / "log.parquet"
    try:
        tracks = recording.tracks(dt).window(t0, scenario.end_s)
    except ValueError as exc:
        raise DataError(source, "t", f"the log to cover scenario {scenario.id!r}", str(exc)) from exc
    if scenario.ego_id not in tracks.ids:
        raise DataError(source, "agent_id", f"the ego {scenario.ego_id!r} of scenario {scenario.id!r} in the log")
    ego = tracks.index(scenario.ego_id)
    if not tracks.valid[ego].all():
        raise DataError(source, "t", f"the ego {scenario.ego_id!r} logged over the whole episode [{t0:.1f}, {scenario.end_s:.1f}] s")
    roadmap = recording.roadmap
    mode = traffic_mode(config.traffic)
    ids = tracks.ids
    index = {agent_id: a for a, agent_id in enumerate(ids)}
    n = len(ids)
    states = np.zeros((n, last + 1, 4))
    valid = np.zeros((n, last + 1), dtype=bool)
    in_sumo = np.zeros(n, dtype=bool)
    released = np.zeros(n, dtype=bool)
    gone = np.zeros(n, dtype=bool)  # released vehicles that SUMO has removed (end of route)
    drives = np.array([mode.drives(kind) for kind in tracks.kinds]) & (np.arange(n) != ego)
    routes: dict[int, tuple[str, ...]] = {}
    plans: list[Plan] = []
    plan_steps: list[int] = []
    plan_times: list[float] = []
    sumo_collision_steps = 0  # steps at which SUMO's own check saw the ego collide: a cross-check only
    planner.reset(scenario, recording)
    # SUMO's clock runs one step ahead of the log's: what is set before a step shows after it.
    options = SumoOptions(seed=config.seed, step_s=dt, begin_s=t0, fcd_file=config.fcd_file)
    with SumoSession(recording.net_path, options) as session:
        api = session.api
        actors = Actors(api)
        plan, plan_step = None, 0
        for k in range(last + 1):
            if config.time_limit_s is not None and time.perf_counter() - wall0 > config.time_limit_s:
                raise EpisodeTimeout(f"episode {scenario.id} ran past its limit of {config.time_limit_s:.0f} s")
            log_valid = tracks.valid[:, k]
            for a in np.flatnonzero(log_valid & ~in_sumo & ~gone):
                if drives[a] and a not in routes:
                    routes[a] = route_edges(roadmap, tracks, a)
                    drives[a] = bool(routes[a])
                route = routes[a] if drives[a] else (nearest_edge(roadmap, tracks.kinds[a], tracks.states[a, k]),)
                actors.add(ids[a], tracks.kinds[a], *tracks.sizes[a], tracks.states[a, k, 3], list(route))
                in_sumo[a] = True
            for a in np.flatnonzero(in_sumo & ~released & ~log_valid):
                actors.remove(ids[a])
                in_sumo[a] = False
            ghosts = in_sumo & ~released
            ghosts[ego] = False
            replayed = np.flatnonzero(ghosts & ~drives)
            waiting = np.flatnonzero(ghosts & drives)  # vehicles that SUMO will drive, held on their route
            actors.move([ids[a] for a in replayed], tracks.states[replayed, k])
            actors.move([ids[a] for a in waiting], tracks.states[waiting, k], on_route=True)
            ego_state = tracks.states[ego, k] if plan is None else plan.trajectory[min(k - plan_step - 1, plan.trajectory.shape[0] - 1)]
            actors.move([ids[ego]], ego_state[None])
            api.simulationStep()
            read_ids, read_states = actors.read()
            rows = [index[agent_id] for agent_id in read_ids]
            states[rows, k] = read_states
            valid[rows, k] = True
            sumo_collision_steps += ids[ego] in api.simulation.getCollidingVehiclesIDList()
            # SUMO removes a vehicle that reaches the end of its route: a released one is gone for good,
            # a ghost whose log goes on (off the end of the net) is added again at the next step.
            vanished = in_sumo & ~valid[:, k]
            in_sumo[vanished] = False
            gone[vanished & released] = True
            if vanished[ego]:  # the ego drove off the end of the net: it is where it was put
                states[ego, k] = ego_state
                valid[ego, k] = True
            if k < history_steps:
                continue
            for a in np.flatnonzero(in_sumo & drives & ~released & valid[:, k]):
                actors.release(ids[a], states[a, k, 3])
                released[a] = True
            if k < last and (k - history_steps) % replan_steps == 0:
                lo = k - history_steps
                history = StateHistory(ids, tracks.kinds, states[:, lo: k + 1], tracks.sizes, valid[:, lo: k + 1])
                scene = build_scene(history, time_s=t0 + k * dt, scenario=scenario, roadmap=roadmap, dt_s=dt)
                tp = time.perf_counter()
                plan = planner.plan(scene)
                plan_times.append(time.perf_counter() - tp)
                plan_step = k
                plans.append(plan)
                plan_steps.append(k)
        sumo_version = session.version
    others = np.arange(n) != ego
    trace = EpisodeTrace(
        dt_s=dt,
        ego_states=states[ego],
        ego_size=tracks.sizes[ego],
        expert_states=tracks.states[ego],
        agent_ids=tuple(ids[a] for a in np.flatnonzero(others)),
        agent_states=states[others],
        agent_valid=valid[others],
        agent_sizes=tracks.sizes[others],
        ego_on_lane=_ego_on_lane(states[ego], scenario, recording),
        plan_steps=tuple(plan_steps),
        plan_candidates=tuple(p.candidates for p in plans),
    )
    # The metrics score the planner's part of the episode: from the take-over step on.
    metrics = episode_metrics(_from_step(trace, history_steps), roadmap.drivable_area)
    times_ms = np.array(plan_times) * 1e3 if plan_times else np.zeros(1)
    return EpisodeResult(
        scenario_id=scenario.id,
        recording_id=recording.meta.id,
        family=recording.meta.family,
        planner=getattr(planner, "name", type(planner).__name__),
        traffic=config.traffic,
        seed=config.seed,
        metrics=metrics,
        steps=last - history_steps,
        planner_time_p50_ms=float(np.percentile(times_ms, 50)),
        planner_time_p95_ms=float(np.percentile(times_ms, 95)),
        wall_time_s=time.perf_counter() - wall0,
        sim_time_s=(last - history_steps) * dt,
        handed_over=int(released.sum()),
        sumo_collision_steps=int(sumo_collision_steps),
        sumo_version=sumo_version,
        trace=trace if config.keep_trace else None,
        plans=tuple(plans) if config.keep_trace else (),
    )


def _from_step(trace: EpisodeTrace, start: int) -> EpisodeTrace:
    """The trace from step ``start`` on, with plan steps re-indexed."""
    return EpisodeTrace(
        dt_s=trace.dt_s,
        ego_states=trace.ego_states[start:],
        ego_size=trace.ego_size,
        expert_states=trace.expert_states[start:],
        agent_ids=trace.agent_ids,
        agent_states=trace.agent_states[:, start:],
        agent_valid=trace.agent_valid[:, start:],
        agent_sizes=trace.agent_sizes,
        ego_on_lane=trace.ego_on_lane[start:],
        plan_steps=tuple(k - start for k in trace.plan_steps),
        plan_candidates=trace.plan_candidates,
    )
