"""One closed-loop episode: the planner drives the ego in SUMO, the traffic mode drives the rest.

Each step: agents that enter are added as ghosts, ghosts are moved to their logged state (and the ego
to the planner's trajectory), SUMO steps, the vehicles SUMO drives are read back through
subscriptions, ghosts that the release rules allow are handed to SUMO's drivers (reactive and hybrid
traffic), and the planner is asked for a new plan at its replanning period. The episode ends at the
scenario's end once the ego has arrived, or at the end of its time allowance. The metrics and the
hand-over figures are computed from the recorded trace once the episode ends.
"""

from __future__ import annotations

import dataclasses
import random
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import shapely

from bridge.actors import Actors
from bridge.handover import HandoverTrace, handover_figures
from bridge.metrics import EpisodeTrace, arrived, episode_metrics
from bridge.release import release_blocker
from bridge.rule_metrics import RED_STATES
from bridge.session import CAR_FOLLOW_MODEL, STEP_S, SumoOptions, SumoSession
from bridge.signals import Signals, stop_line_s
from bridge.traffic import (
    PARKED_SPEED_MPS,
    desired_speeds_mps,
    nearest_edges,
    placement,
    route_from_lanes,
    traffic_mode,
    vehicle_route,
)
from planner.plan import Plan, Planner
from planner.scene import HORIZON_S, StateHistory, build_scene, route_link_indices, scenario_route
from sumo_scenarios.errors import DataError
from sumo_scenarios.geometry import boxes_overlap, make_boxes
from sumo_scenarios.recording import Recording, Scenario
from sumo_scenarios.sumo_frame import centre_to_front


class EpisodeTimeout(RuntimeError):
    """The episode ran past its wall-clock limit."""


@dataclass(frozen=True)
class EpisodeConfig:
    """How to run one episode. ``replan_period_s`` must be a multiple of ``dt_s``.

    ``car_follow_model`` is SUMO's model of the released drivers (IDM by default, with SUMO's default
    parameters); ``lateral_resolution_m`` turns on SUMO's sublane model at that resolution, so that SUMO's
    drivers see lateral positions inside a lane (None: one vehicle per lane, SUMO's default).
    """

    traffic: str = "replay"
    seed: int = 0
    dt_s: float = STEP_S
    replan_period_s: float = STEP_S
    horizon_s: float = HORIZON_S
    fcd_file: Path | None = None
    keep_trace: bool = False
    time_limit_s: float | None = None
    car_follow_model: str = CAR_FOLLOW_MODEL
    lateral_resolution_m: float | None = None

    def __post_init__(self):
        traffic_mode(self.traffic)
        if self.lateral_resolution_m is not None and not self.lateral_resolution_m > 0:
            raise ValueError(f"lateral_resolution_m must be positive, got {self.lateral_resolution_m}")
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
    handover: dict
    sumo_collision_steps: int
    sumo_version: str
    trace: EpisodeTrace | None = field(default=None, repr=False)
    plans: tuple[Plan, ...] = field(default=(), repr=False)

    def row(self) -> dict:
        """A flat dict: the identifiers, every metric, the hand-over figures and the timings (no trace)."""
        d = {k: v for k, v in asdict(self).items() if k not in ("metrics", "handover", "trace", "plans")}
        return {**d, **self.metrics, **self.handover}

    @property
    def handed_over(self) -> int:
        """Logged vehicles released to SUMO's drivers."""
        return int(self.handover["handed_over"])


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


def _episode_tracks(recording: Recording, scenario: Scenario, dt: float, t0: float):
    """The log from ``t0`` to the end of the scenario's allowance (or of the log, if sooner)."""
    source = recording.root / "log.parquet"
    full = recording.tracks(dt)
    log_end_s = full.t0_s + (full.steps - 1) * dt
    t1 = max(scenario.end_s, min(scenario.end_s + scenario.allowance_s, log_end_s))
    try:
        return full.window(t0, t1)
    except ValueError as exc:
        raise DataError(source, "t", f"the log to cover scenario {scenario.id!r}", str(exc)) from exc


def _expert_states(tracks, ego: int) -> np.ndarray:
    """The ego's log, held at its last logged pose (speed 0) past the end of its track."""
    states = tracks.states[ego].copy()
    last = int(np.flatnonzero(tracks.valid[ego])[-1])
    states[last + 1:, :3] = states[last, :3]
    states[last + 1:, 3] = 0.0
    return states


def _conflicts(mode, tracks, k: int, ego_box: np.ndarray, agents: np.ndarray) -> np.ndarray:
    """Which of ``agents`` the hybrid mode releases at step ``k``: near the ego, or whose log over the
    next conflict horizon overlaps the ego's actual box."""
    if mode.conflict_distance_m is None or not len(agents):
        return np.ones(len(agents), dtype=bool)
    half = (tracks.sizes[agents, 0] + ego_box[3]) / 2.0
    near = np.hypot(*(tracks.states[agents, k, :2] - ego_box[:2]).T) - half <= mode.conflict_distance_m
    ahead = range(k, min(k + int(round(mode.conflict_horizon_s / tracks.dt_s)) + 1, tracks.steps))
    boxes = np.stack([tracks.boxes(j)[agents] for j in ahead], axis=1)  # (n, H, 5), NaN where absent
    return near | boxes_overlap(boxes, ego_box).any(axis=1)


def run_episode(recording: Recording, scenario: Scenario, planner: Planner, config: EpisodeConfig) -> EpisodeResult:
    """Run ``scenario`` with ``planner`` driving the ego under ``config``'s traffic mode and seed."""
    wall0 = time.perf_counter()
    _seed_everything(config.seed)
    dt = config.dt_s
    history_steps = int(round(scenario.history_s / dt))
    t0 = scenario.start_s - history_steps * dt
    end_step = int(round((scenario.end_s - t0) / dt))
    replan_steps = int(round(config.replan_period_s / dt))
    source = recording.root / "log.parquet"
    tracks = _episode_tracks(recording, scenario, dt, t0)
    last = tracks.steps - 1
    if scenario.ego_id not in tracks.ids:
        raise DataError(source, "agent_id", f"the ego {scenario.ego_id!r} of scenario {scenario.id!r} in the log")
    ego = tracks.index(scenario.ego_id)
    if not tracks.valid[ego, : end_step + 1].all():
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
    release_step = np.full(n, -1)
    gone = np.zeros(n, dtype=bool)  # released vehicles that SUMO has removed (end of route)
    detoured = np.zeros(n, dtype=bool)  # routed ghosts whose SUMO route a move off it replaced
    seen = np.zeros(n, dtype=bool)
    candidate = np.zeros(n, dtype=bool)  # vehicles SUMO's drivers are to take over
    desired = np.zeros(n)
    log_desired = desired_speeds_mps(recording, ids, dt)
    is_ego = np.arange(n) == ego
    routes = {ego: route_from_lanes(roadmap, scenario.route_lanes)}
    expert_states = _expert_states(tracks, ego)
    expert_xy = expert_states[history_steps: end_step + 1, :2]
    plans: list[Plan] = []
    plan_steps: list[int] = []
    plan_times: list[float] = []
    sumo_collision_steps = 0  # steps at which SUMO's own check saw the ego collide: a cross-check only
    planner.reset(scenario, recording)
    # SUMO's clock runs one step ahead of the log's: what is set before a step shows after it.
    extra = () if config.lateral_resolution_m is None else ("--lateral-resolution", f"{config.lateral_resolution_m:g}")
    own = () if recording.additional_path is None else (recording.additional_path,)
    options = SumoOptions(seed=config.seed, step_s=dt, begin_s=t0, car_follow_model=config.car_follow_model,
                          fcd_file=config.fcd_file, extra_args=extra, additional_files=own)
    vtypes = recording.vtypes()
    route = scenario_route(roadmap, scenario)
    links = roadmap.signal_links
    on_route = route_link_indices([x.from_lane for x in links], [x.via_lane for x in links],
                                  [x.to_lane for x in links], scenario.route_lanes)
    signal_states = np.full((last + 1, len(links)), "O", dtype="U1")
    front_s = np.zeros(last + 1)
    with SumoSession(recording.net_path, options) as session:
        api = session.api
        actors = Actors(api)
        signals = Signals(api, roadmap, recording.signals)
        stops_s = stop_line_s(route, signals.stop_xy[on_route])
        plan, plan_step = None, 0
        for k in range(last + 1):
            if config.time_limit_s is not None and time.perf_counter() - wall0 > config.time_limit_s:
                raise EpisodeTimeout(f"episode {scenario.id} ran past its limit of {config.time_limit_s:.0f} s")
            log_valid = tracks.valid[:, k]
            ego_state = tracks.states[ego, k] if plan is None else plan.trajectory[min(k - plan_step - 1, plan.trajectory.shape[0] - 1)]
            present = log_valid.copy()
            present[ego] = True  # the planner drives the ego past the end of its log
            new = np.flatnonzero(present & ~in_sumo & ~gone)
            for a in new[~seen[new]]:
                desired[a] = log_desired[a]
                if a != ego and mode.drives(tracks.kinds[a]):
                    routes[a] = vehicle_route(recording, ids[a], dt)
                    candidate[a] = bool(routes[a].edges) and desired[a] >= PARKED_SPEED_MPS
            seen[new] = True
            new_states = np.array([ego_state if a == ego else tracks.states[a, k] for a in new]).reshape(-1, 4)
            unrouted = [i for i, a in enumerate(new) if not (a in routes and routes[a].edges)]
            placeholders = dict(zip(unrouted, nearest_edges(roadmap, new_states[unrouted, :2]), strict=True)) if unrouted else {}
            for i, (a, state) in enumerate(zip(new, new_states, strict=True)):
                edges = (placeholders[i],) if i in placeholders else routes[a].edges
                actors.add(ids[a], tracks.kinds[a], *tracks.sizes[a], state[3], list(edges), max(desired[a], state[3]),
                           ego=a == ego, read_back=bool(candidate[a]))
                in_sumo[a] = True
            if ego_state[3] > desired[ego]:  # the planner drives the ego faster than SUMO was told
                desired[ego] = ego_state[3]
                actors.set_max_speed(ids[ego], desired[ego])
            for a in np.flatnonzero(in_sumo & ~released & ~present):
                actors.remove(ids[a])
                in_sumo[a] = False
            ghosts = in_sumo & ~released
            routed = np.flatnonzero(ghosts & (candidate | is_ego))
            replayed = np.flatnonzero(ghosts & ~candidate & ~is_ego)
            routed_states = np.stack([ego_state if a == ego else tracks.states[a, k] for a in routed]) if len(routed) else np.zeros((0, 4))
            where = [placement(routes[a], s, tracks.sizes[a, 0]) for a, s in zip(routed, routed_states, strict=True)]
            actors.move([ids[a] for a in (*replayed, *routed)], np.concatenate([tracks.states[replayed, k], routed_states]),
                        on_route=np.array([False] * len(replayed) + [w == "junction" for w in where], dtype=bool))
            signals.apply_log(t0 + k * dt)
            api.simulationStep()
            signal_states[k], to_switch = signals.read(t0 + k * dt)
            if len(on_route):
                front_s[k] = route.project(np.array(centre_to_front(*ego_state[:3], tracks.sizes[ego, 0])))
            read_ids, read_states = actors.read()
            rows = np.array([index[agent_id] for agent_id in read_ids], dtype=int)
            sim_states = np.zeros((n, 4))
            sim_valid = np.zeros(n, dtype=bool)
            sim_states[rows], sim_valid[rows] = read_states, True
            # Ghosts are where their log (the ego: its plan) puts them; released vehicles where SUMO drove them.
            states[:, k], valid[:, k] = tracks.states[:, k], log_valid
            states[released, k], valid[released, k] = sim_states[released], sim_valid[released]
            states[ego, k], valid[ego, k] = ego_state, True
            sumo_collision_steps += ids[ego] in api.simulation.getCollidingVehiclesIDList()
            for a, w in zip(routed, where, strict=True):
                if w == "off":
                    detoured[a] = True
                elif detoured[a] and sim_valid[a] and actors.restore_route(ids[a], routes[a].edges):
                    detoured[a] = False
            # SUMO removes a vehicle that reaches the end of its route: a released one is gone for good,
            # a ghost whose log goes on (off the end of the net) is added again at the next step.
            vanished = in_sumo & ~sim_valid
            in_sumo[vanished] = False
            gone[vanished & released] = True
            if k >= end_step and (k == last or arrived(expert_xy, ego_state[:2])):
                last = k
                break
            if k < history_steps:
                continue
            _release(api, actors, mode, tracks, k, ego, ego_state, states[:, k], valid[:, k], sim_states,
                     in_sumo & candidate & ~released & sim_valid & log_valid & ~detoured, roadmap, desired,
                     released, release_step, vtypes)
            if (k - history_steps) % replan_steps == 0:
                lo = k - history_steps
                history = StateHistory(ids, tracks.kinds, states[:, lo: k + 1], tracks.sizes, valid[:, lo: k + 1])
                scene = build_scene(history, time_s=t0 + k * dt, scenario=scenario, roadmap=roadmap, dt_s=dt,
                                    signals=signals.near(ego_state[:2], signal_states[k], to_switch))
                tp = time.perf_counter()
                plan = planner.plan(scene)
                plan_times.append(time.perf_counter() - tp)
                desired[ego] = max(float(plan.trajectory[:, 3].max()), ego_state[3])
                actors.set_max_speed(ids[ego], desired[ego])
                plan_step = k
                plans.append(plan)
                plan_steps.append(k)
        sumo_version = session.version
    states, valid = states[:, : last + 1], valid[:, : last + 1]
    others = ~is_ego
    trace = EpisodeTrace(
        dt_s=dt,
        ego_states=states[ego],
        ego_size=tracks.sizes[ego],
        expert_states=expert_states[: last + 1],
        agent_ids=tuple(ids[a] for a in np.flatnonzero(others)),
        agent_states=states[others],
        agent_valid=valid[others],
        agent_sizes=tracks.sizes[others],
        ego_on_lane=_ego_on_lane(states[ego], scenario, recording),
        route_lanes=scenario.route_lanes,
        route_front_s_m=front_s[: last + 1],
        stop_lines_s_m=stops_s,
        stop_lines_red=np.isin(signal_states[: last + 1, on_route], list(RED_STATES)),
        signal_states=signal_states[: last + 1],
        plan_steps=tuple(plan_steps),
        plan_candidates=tuple(p.candidates for p in plans),
        expert_end_step=end_step,
        agent_release_step=release_step[others],
    )
    # The metrics score the planner's part of the episode: from the take-over step on.
    metrics = episode_metrics(_from_step(trace, history_steps), roadmap.drivable_area, roadmap)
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
        handover=handover_figures(_handover_trace(
            trace, tracks, candidate[others] & valid[others, history_steps:].any(axis=1),
            np.array([a in routes and routes[a].ends_net for a in np.flatnonzero(others)], dtype=bool))),
        sumo_collision_steps=int(sumo_collision_steps),
        sumo_version=sumo_version,
        trace=trace if config.keep_trace else None,
        plans=tuple(plans) if config.keep_trace else (),
    )


def _release(api, actors: Actors, mode, tracks, k: int, ego: int, ego_state: np.ndarray, now: np.ndarray,
             now_valid: np.ndarray, sim_states: np.ndarray, waiting: np.ndarray, roadmap, desired: np.ndarray,
             released: np.ndarray, release_step: np.ndarray, vtypes: dict[str, str]) -> None:
    """Hand to SUMO's drivers the waiting ghosts that the mode's trigger and the release rules allow,
    each with its own vType where the recording has one for it."""
    agents = np.flatnonzero(waiting)
    if not len(agents):
        return
    ego_box = make_boxes(*ego_state[:3], *tracks.sizes[ego])
    boxes = make_boxes(*now[:, :3].T, *tracks.sizes.T)
    boxes[~now_valid] = np.nan
    boxes[ego] = ego_box
    for a in agents[_conflicts(mode, tracks, k, ego_box, agents)]:
        others = np.delete(boxes, a, axis=0)
        if release_blocker(api, roadmap, tracks.ids[a], tracks.states[a, k], sim_states[a], boxes[a], others, tracks.dt_s):
            continue
        limit = roadmap.lanes[api.vehicle.getLaneID(tracks.ids[a])].speed_limit_mps
        actors.release(tracks.ids[a], tracks.states[a, k, 3], desired[a], max(1.0, desired[a] / limit),
                       vtypes.get(tracks.ids[a]))
        released[a] = True
        release_step[a] = k


def _handover_trace(trace: EpisodeTrace, tracks, candidates: np.ndarray, route_ends_net: np.ndarray) -> HandoverTrace:
    """The other agents of a trace beside their log, for the hand-over figures (from the take-over on)."""
    steps = trace.ego_states.shape[0]
    rows = [tracks.index(a) for a in trace.agent_ids]
    return HandoverTrace(
        dt_s=trace.dt_s,
        sim_states=trace.agent_states,
        sim_valid=trace.agent_valid,
        log_states=tracks.states[rows, :steps],
        log_valid=tracks.valid[rows, :steps],
        sizes=trace.agent_sizes,
        release_step=trace.agent_release_step,
        candidates=candidates,
        route_ends_net=route_ends_net,
        ego_boxes=make_boxes(*trace.ego_states[:, :3].T, *trace.ego_size),
        expert_boxes=make_boxes(*trace.expert_states[:, :3].T, *trace.ego_size),
    )


def _from_step(trace: EpisodeTrace, start: int) -> EpisodeTrace:
    """The trace from step ``start`` on, with step indices re-indexed."""
    release = trace.agent_release_step
    return dataclasses.replace(
        trace,
        route_front_s_m=None if trace.route_front_s_m is None else trace.route_front_s_m[start:],
        stop_lines_red=None if trace.stop_lines_red is None else trace.stop_lines_red[start:],
        signal_states=None if trace.signal_states is None else trace.signal_states[start:],
        ego_states=trace.ego_states[start:],
        expert_states=trace.expert_states[start:],
        agent_states=trace.agent_states[:, start:],
        agent_valid=trace.agent_valid[:, start:],
        ego_on_lane=trace.ego_on_lane[start:],
        plan_steps=tuple(k - start for k in trace.plan_steps),
        expert_end_step=None if trace.expert_end_step is None else trace.expert_end_step - start,
        agent_release_step=None if release is None else np.where(release >= 0, release - start, -1),
    )
