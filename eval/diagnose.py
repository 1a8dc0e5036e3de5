"""``conplan diagnose``: the measurements that tell whether a learned checkpoint can drive, one table.

Each figure is one failure that issue 10 found in checkpoints whose open-loop losses looked fine
(docs/planner.md explains them and gives the bounds a driving checkpoint meets):

- first-step bias: the chosen plan's first yaw rate and acceleration on logged scenes where the
  expert drives straight at a steady speed (a planner that starts every plan with a swerve leaves
  the road when only the first 0.1 s of each plan is executed), and the motion head's own first
  yaw rate towards the logged endpoint (teacher forcing): equal to the chosen plan's when the bias
  is the motion head's, not the scoring's; and the gain of the first yaw rate on the ego's current
  yaw rate (an input: the controls start from it), from which the yaw rate that a replanning ego
  settles into, bias / (1 - gain): each executed first step becomes the next plan's current yaw
  rate, so a bias of 0.01 rad/s at a gain of 0.75 is a steady turn of 0.04 rad/s;
- control change: the chosen plans' mean step-to-step yaw-rate change against the expert's;
- recovery: the ego put 10 degrees askew or 1 m aside (planner.recovery bends its history); the
  chosen plan's heading error and lateral offset from the logged path after 3 s; and the same
  errors where the planner drives from there for 3 s, replanning every step and moving along the
  first step of each plan as the bridge moves it (a plan that ends on the lane but puts off its
  turn keeps the error in closed loop: the off-road drifts on NGSIM I-80, issue 10). Beside them
  the floor, the same errors with no perturbation (on recorded traffic the humans hold their own
  line in the lane, which a planner keeping to the lane centre does not copy), and the residual,
  the perturbed plan's (or drive's) errors from the unperturbed one: what the perturbation leaves;
  and the floor drive's mean signed offset (left positive): a drift to one side in every scene is
  a handed bias of the checkpoint, not the humans' own lines;
- turn follow-through: where the expert turns, the heading change of the first plan over 3 s and
  of 3 s of driving (a plan every 0.1 s, as in the recovery drives), each as a share of the
  expert's: a planner whose every new plan restarts its turn from the yaw rate the car has now puts
  the turn off, drives wide and leaves the road although each plan turns enough;
- departure: at standstill where the log departs, the share of chosen plans that move 1 m, and the
  share of 3 s drives (as in the recovery drives) that do: a plan that creeps off from rest moves
  the car by almost nothing in its first 0.1 s, and the next plan starts from rest again (the
  drives move the ego as the planner hands it over: through the learned planner's speed tracker);
- reward top: the share of scenes where argmax r is the candidate nearest the log (min ADE);
- endpoint gap: how far the motion candidates end from targets the vehicle can reach in the horizon;
- constraint AUROC: how well 1 - c ranks violators (collision, off-road, stuck) first, on logged
  states and on the states a closed-loop replay episode of the checkpoint visits; there also the
  share of chosen plans that collide or leave the road against the replayed futures, and of those
  the share where another candidate would not have (a scoring failure rather than a missing
  candidate);
- stopped car: a car standing 12 m ahead on a straight road: does the chosen plan stop before it?
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

STRAIGHT_RAD = 0.02
"""A logged future whose heading changes less than this, with the ego's yaw rate below it, is straight."""
STEADY_MPS2 = 0.3
TURN_RAD = 0.3
"""A logged future whose heading changes by more than this in 3 s is a turn."""
YAW_GAIN_PROBE_RADPS = 0.05
"""The current yaw rate added to measure the first step's gain on it (a slow lane change's)."""
RECOVERY_ROTATION_RAD = math.radians(10.0)
RECOVERY_OFFSET_M = 1.0
RECOVERY_MIN_SPEED_MPS = 3.0
DEPARTURE_MOVE_M = 1.0
STOPPED_CAR_AHEAD_M = 12.0
STOPPED_CAR_SPEEDS_MPS = (3.0, 5.0)
"""Ego speeds at which the stopped car 12 m ahead is approached: both can stop in the gap (7.5 m
between the boxes) at the bicycle's firm braking."""
DEFAULT_SCENARIOS = "ind:test:30,trafficjams:test:30"
DEFAULT_CLOSED_LOOP = "ind:test:6,trafficjams:test:4"


@dataclass(frozen=True)
class Bounds:
    """The figures a checkpoint must meet to be shipped (issue 10)."""

    first_yaw_rate_radps: float = 0.02
    recovery_heading_deg: float = 2.0
    recovery_offset_m: float = 0.3
    departure_rate: float = 0.8
    endpoint_gap_m: float = 1.0


def _first_controls(traj: np.ndarray, now: np.ndarray, dt_s: float) -> tuple[float, float]:
    """First-step yaw rate and acceleration of a trajectory (T, 4) from state ``now`` (4,)."""
    from sumo_scenarios.geometry import wrap_angle

    return float(wrap_angle(traj[0, 2] - now[2])) / dt_s, float(traj[0, 3] - now[3]) / dt_s


def _yaw_rate_change(traj: np.ndarray, now: np.ndarray, dt_s: float) -> float:
    """Mean |step-to-step change| of the yaw rate along a trajectory (T, 4) from ``now``."""
    headings = np.unwrap(np.concatenate([[now[2]], traj[:, 2]]))
    return float(np.abs(np.diff(np.diff(headings) / dt_s)).mean())


def _heading_change(traj: np.ndarray, now: np.ndarray) -> float:
    """Heading change (rad, left positive) from state ``now`` to the end of a trajectory (T, 4)."""
    return float(np.unwrap(np.concatenate([[now[2]], traj[:, 2]]))[-1] - now[2])


def _path_errors(traj_end: np.ndarray, path: np.ndarray) -> tuple[float, float]:
    """Heading error (deg) and lateral offset (m) of a state (4,) from a logged path (T, 4), both
    positive to the left."""
    from sumo_scenarios.geometry import wrap_angle

    i = int(np.argmin(np.linalg.norm(path[:, :2] - traj_end[:2], axis=1)))
    h = path[i, 2]
    d = traj_end[:2] - path[i, :2]
    return math.degrees(float(wrap_angle(traj_end[2] - h))), -d[0] * math.sin(h) + d[1] * math.cos(h)


def _add_errors(acc: dict[str, list[float]], key: str, end: np.ndarray, path: np.ndarray) -> None:
    """Append the |heading error|, the |lateral offset| and the signed offset of ``end`` from
    ``path`` under ``key``."""
    heading, lateral = _path_errors(end, path)
    acc[f"{key}_heading"].append(abs(heading))
    acc[f"{key}_offset"].append(abs(lateral))
    acc[f"{key}_signed_offset"].append(lateral)


def _reachable(target_x: np.ndarray, speed_mps: float, horizon_s: float, limits) -> np.ndarray:
    """Whether targets at ``target_x`` m ahead (ego frame) are within the distances the bicycle can
    cover in the horizon: between its full brake and its full acceleration (speed cap included)."""
    v, t = speed_mps, horizon_s
    stop_t = v / limits.max_decel_mps2
    near = v * v / (2 * limits.max_decel_mps2) if stop_t <= t else v * t - 0.5 * limits.max_decel_mps2 * t * t
    far = min(v * t + 0.5 * limits.max_accel_mps2 * t * t, limits.max_speed_mps * t)
    return (target_x >= near) & (target_x <= far)


def _probed_first_yaw(model, sv, now: np.ndarray, logged_end) -> float:
    """The chosen plan's first yaw rate in scene ``sv`` with the ego's current yaw rate raised by
    ``YAW_GAIN_PROBE_RADPS`` (the history vectors unchanged)."""
    import torch

    from planner.dataset import collate_inputs
    from planner.scene import DT_S

    probed = replace(sv, ego_yaw_rate_radps=sv.ego_yaw_rate_radps + YAW_GAIN_PROBE_RADPS)
    with torch.inference_mode():
        out = model(collate_inputs([probed]), gt_target=logged_end)
    return _first_controls(_candidates(out, sv)[2], now, DT_S)[0]


def _forward_to_log(model, scene, logged_end: np.ndarray, data_config):
    """``scene`` vectorised, the logged endpoint ``logged_end`` (map frame) in its ego frame as a (1, 2)
    tensor, and the model's output with that endpoint as the teacher target (as in training)."""
    import torch

    from planner.dataset import collate_inputs
    from planner.vectorize import to_ego_frame, vectorize

    sv = vectorize(scene, data_config.vectorize)
    end = torch.as_tensor(to_ego_frame(logged_end[None, :2], sv.ego_pose), dtype=torch.float32)
    with torch.inference_mode():
        out = model(collate_inputs([sv]), gt_target=end)
    return sv, end, out


def _teacher_end(model, scene, logged_end: np.ndarray, data_config) -> np.ndarray:
    """The last state (map frame) of the motion head's trajectory to the logged endpoint (teacher
    forcing, as in training) from ``scene``: where the motion head, not the scoring, ends up."""
    from planner.vectorize import states_to_map_frame

    sv, _, out = _forward_to_log(model, scene, logged_end, data_config)
    return states_to_map_frame(out.teacher_trajectory[0, -1:].double().numpy(), sv.ego_pose)[0]


def _candidates(out, sv) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Of a one-scene model output for scene ``sv``: the unmasked candidates (N,), their trajectories
    in the map frame (K, T, 4) and the chosen one (T, 4), argmax P."""
    from planner.vectorize import states_to_map_frame

    keep = out.candidate_mask[0].numpy()
    traj = states_to_map_frame(out.trajectories[0].double().numpy()[keep], sv.ego_pose)
    return keep, traj, traj[int(np.argmax(out.probabilities[0].numpy()[keep]))]


def _drive(planner, ls, ego_history: np.ndarray, scenario, recording) -> np.ndarray:
    """The ego's states (horizon, 4) as it drives the logged step's horizon from ``ego_history``
    (H, 4): each step a plan on the logged agents with the ego's own past, and a move to the first
    state of what the planner hands over (``Plan.trajectory``), as the bridge moves it."""
    from planner.scene import build_scene, history_from_tracks

    past = np.array(ego_history, dtype=float, copy=True)
    driven = []
    for k in range(ls.horizon_steps):
        logged = history_from_tracks(ls.tracks, ls.step + k, len(past))
        states = logged.states.copy()
        states[ls.ego] = past
        valid = logged.valid.copy()
        valid[ls.ego] = True
        history = replace(logged, states=states, valid=valid)
        plan = planner.plan(build_scene(history, time_s=ls.time_s + k * ls.tracks.dt_s, scenario=scenario,
                                        roadmap=recording.roadmap))
        past = np.concatenate([past[1:], plan.trajectory[:1]])
        driven.append(past[-1])
    return np.array(driven)


def logged_figures(planner, pairs: Sequence, data_config, recovery: bool = True) -> dict[str, float]:
    """Every figure measured on logged scenes (all but the closed-loop AUROC); ``recovery=False``
    leaves out the perturbed plans and the 3 s drives (most of the time; their figures are nan)."""

    from planner.dataset import future_boxes, logged_steps
    from planner.labels import LabelKinds, constraint_labels
    from planner.recovery import perturb_history
    from planner.scene import DT_S, StateHistory, build_scene
    from planner.train import auroc

    cfg = replace(data_config, recovery=replace(data_config.recovery, fraction=0.0))
    acc: dict[str, list[float]] = {k: [] for k in (
        "first_yaw", "yaw_gain", "teacher_yaw", "first_accel", "plan_change", "expert_change", "departs", "reward_top", "gap", "c",
        "violating", "departs_driven", "turn_expert", "turn_planned", "turn_driven", *(f"{w}_{e}" for w in ("rec", "rec_teacher", "loop", "rec_floor", "loop_floor", "rec_resid", "loop_resid")
                       for e in ("heading", "offset", "signed_offset")))}
    limits = planner.model.config.limits
    horizon_s = cfg.vectorize.horizon_s
    for rec, sc in pairs:
        for ls in logged_steps(rec, sc, cfg):
            e = ls.ego
            now = ls.tracks.states[e, ls.step]
            future = ls.tracks.states[e, ls.future]
            scene = build_scene(ls.history, time_s=ls.time_s, scenario=sc, roadmap=rec.roadmap)
            sv, logged_end, out = _forward_to_log(planner.model, scene, future[-1], cfg)
            keep, traj, chosen = _candidates(out, sv)
            rewards = out.rewards[0].numpy()[keep]
            ade = np.linalg.norm(traj[..., :2] - future[None, :, :2], axis=-1).mean(-1)
            acc["reward_top"].append(float(int(np.argmax(rewards)) == int(np.argmin(ade))))
            # Endpoint gap for reachable targets (the motion candidates, ego frame).
            m = out.controls.shape[1]
            sel = out.selected_mask[0].numpy()
            pts = out.target_points[0].numpy()[sel]
            ends = out.trajectories[0, :m, -1, :2].numpy()[sel]
            ok = _reachable(pts[:, 0], float(now[3]), horizon_s, limits) & (pts[:, 0] > 0)
            acc["gap"] += np.linalg.norm(ends - pts, axis=1)[ok].tolist()
            # Constraint values against every violation kind.
            v = constraint_labels(traj, future, now[:2], ls.tracks.sizes[e], future_boxes(ls, cfg.agent_future_radius_m),
                                  rec.roadmap.drivable_area, LabelKinds())
            acc["c"] += out.constraints[0].numpy()[keep].tolist()
            acc["violating"] += v.any.astype(float).tolist()
            ego_yaw_rate = abs(sv.ego_yaw_rate_radps)
            expert_turn = _heading_change(future, now)
            turn = abs(expert_turn)
            steady = abs(future[-1, 3] - now[3]) / horizon_s < STEADY_MPS2
            if turn < STRAIGHT_RAD and ego_yaw_rate < STRAIGHT_RAD and steady and now[3] > 1.0:
                yaw, accel = _first_controls(chosen, now, DT_S)
                acc["first_yaw"].append(yaw)
                acc["yaw_gain"].append((_probed_first_yaw(planner.model, sv, now, logged_end) - yaw) / YAW_GAIN_PROBE_RADPS)
                acc["teacher_yaw"].append(float(out.teacher_trajectory[0, 0, 2]) / DT_S)
                acc["first_accel"].append(accel)
                acc["plan_change"].append(_yaw_rate_change(chosen, now, DT_S))
                acc["expert_change"].append(_yaw_rate_change(future, now, DT_S))
                if recovery and now[3] >= RECOVERY_MIN_SPEED_MPS:
                    plan0 = planner.plan(scene).trajectory
                    drive0 = _drive(planner, ls, ls.history.states[e], sc, rec)
                    _add_errors(acc, "rec_floor", plan0[-1], future)
                    _add_errors(acc, "loop_floor", drive0[-1], future)
                    for offset, rotation in ((0.0, RECOVERY_ROTATION_RAD), (0.0, -RECOVERY_ROTATION_RAD),
                                             (RECOVERY_OFFSET_M, 0.0), (-RECOVERY_OFFSET_M, 0.0)):
                        states = ls.history.states.copy()
                        states[e] = perturb_history(states[e], offset, rotation)
                        bent = StateHistory(ls.history.ids, ls.history.kinds, states, ls.history.sizes, ls.history.valid)
                        bent_scene = build_scene(bent, time_s=ls.time_s, scenario=sc, roadmap=rec.roadmap)
                        plan = planner.plan(bent_scene)
                        _add_errors(acc, "rec", plan.trajectory[-1], future)
                        _add_errors(acc, "rec_teacher", _teacher_end(planner.model, bent_scene, future[-1], cfg), future)
                        _add_errors(acc, "rec_resid", plan.trajectory[-1], plan0)
                        drive = _drive(planner, ls, states[e], sc, rec)
                        _add_errors(acc, "loop", drive[-1], future)
                        _add_errors(acc, "loop_resid", drive[-1], drive0)
            if recovery and turn > TURN_RAD and now[3] >= RECOVERY_MIN_SPEED_MPS:
                side = math.copysign(1.0, expert_turn)
                plan0 = planner.plan(scene).trajectory
                drive0 = _drive(planner, ls, ls.history.states[e], sc, rec)
                acc["turn_expert"].append(turn)
                acc["turn_planned"].append(side * _heading_change(plan0, now))
                acc["turn_driven"].append(side * _heading_change(drive0, now))
            moved_log = np.linalg.norm(future[-1, :2] - now[:2])
            if now[3] < 0.5 and moved_log >= DEPARTURE_MOVE_M:
                acc["departs"].append(float(np.linalg.norm(chosen[-1, :2] - now[:2]) >= DEPARTURE_MOVE_M))
                if recovery:
                    drive = _drive(planner, ls, ls.history.states[e], sc, rec)
                    acc["departs_driven"].append(float(np.linalg.norm(drive[-1, :2] - now[:2]) >= DEPARTURE_MOVE_M))

    def mean(k, f=lambda x: x):
        return float(np.mean(f(np.asarray(acc[k])))) if acc[k] else float("nan")

    expert_change = mean("expert_change")
    gain = mean("yaw_gain")
    return {
        "straight_scenes": float(len(acc["first_yaw"])),
        "first_yaw_rate_bias_radps": mean("first_yaw"),
        "first_yaw_rate_abs_radps": mean("first_yaw", np.abs),
        "teacher_first_yaw_rate_bias_radps": mean("teacher_yaw"),
        "first_yaw_rate_gain": gain,
        "first_yaw_rate_fixed_point_radps": mean("first_yaw") / (1.0 - gain) if gain < 1 else float("nan"),
        "first_accel_bias_mps2": mean("first_accel"),
        "yaw_rate_change_radps": mean("plan_change"),
        "expert_yaw_rate_change_radps": expert_change,
        "yaw_rate_change_ratio": mean("plan_change") / expert_change if expert_change > 0 else float("nan"),
        "recovery_plans": float(len(acc["rec_heading"])),
        "recovery_heading_deg": mean("rec_heading"),
        "recovery_offset_m": mean("rec_offset"),
        "recovery_teacher_heading_deg": mean("rec_teacher_heading"),
        "recovery_teacher_offset_m": mean("rec_teacher_offset"),
        "closed_loop_recovery_heading_deg": mean("loop_heading"),
        "closed_loop_recovery_offset_m": mean("loop_offset"),
        "recovery_floor_heading_deg": mean("rec_floor_heading"),
        "recovery_floor_offset_m": mean("rec_floor_offset"),
        "recovery_residual_heading_deg": mean("rec_resid_heading"),
        "recovery_residual_offset_m": mean("rec_resid_offset"),
        "closed_loop_recovery_floor_offset_m": mean("loop_floor_offset"),
        "closed_loop_recovery_floor_signed_offset_m": mean("loop_floor_signed_offset"),
        "closed_loop_recovery_residual_heading_deg": mean("loop_resid_heading"),
        "closed_loop_recovery_residual_offset_m": mean("loop_resid_offset"),
        "turn_scenes": float(len(acc["turn_expert"])),
        "turn_planned_share": mean("turn_planned") / mean("turn_expert") if acc["turn_expert"] else float("nan"),
        "turn_driven_share": mean("turn_driven") / mean("turn_expert") if acc["turn_expert"] else float("nan"),
        "departure_scenes": float(len(acc["departs"])),
        "departure_rate": mean("departs"),
        "closed_loop_departure_rate": mean("departs_driven"),
        "reward_top_is_nearest": mean("reward_top"),
        "endpoint_gap_m": mean("gap"),
        "constraint_auroc_logged": auroc(1.0 - np.asarray(acc["c"]), np.asarray(acc["violating"], dtype=np.int64)),
    }


def stopped_car_figures(planner) -> dict[str, float]:
    """The chosen plan with a car standing 12 m ahead on a straight two-lane road, at each of
    ``STOPPED_CAR_SPEEDS_MPS``: the share of speeds whose plan never touches the car, and its
    smallest gap (m) to the car's box along the plan."""
    from planner.synthetic import EGO_SIZE, make_scene
    from sumo_scenarios.geometry import boxes_overlap
    from sumo_scenarios.handmade import straight_roadmap

    road = straight_roadmap()
    ego_x, y = 40.0, -1.6
    car = np.array([ego_x + STOPPED_CAR_AHEAD_M, y, 0.0, *EGO_SIZE])
    stops, gaps = [], []
    for speed in STOPPED_CAR_SPEEDS_MPS:
        scene = make_scene(road, ego=(ego_x, y, 0.0, speed), agents=[("stopped", "car", car[0], y, 0.0, 0.0)])
        traj = planner.plan(scene).trajectory
        ego_boxes = np.concatenate([traj[:, :3], np.tile(EGO_SIZE, (len(traj), 1))], axis=1)
        stops.append(float(not boxes_overlap(ego_boxes, car[None]).any()))
        gaps.append(float((car[0] - car[3] / 2) - (traj[:, 0].max() + EGO_SIZE[0] / 2)))
    return {"stopped_car_stops": float(np.mean(stops)), "stopped_car_min_gap_m": float(np.min(gaps))}


def closed_loop_auroc(checkpoint: Path, scenarios: str, cache: str | None) -> dict[str, float]:
    """AUROC of 1 - c for collision or off-road on the states that replay episodes of the checkpoint
    visit, split by whether the ego is on the road when it plans; episodes and plans counted."""
    from bridge.episode import EpisodeConfig, run_episode
    from planner.labels import collides, offroad
    from planner.learned import LearnedPlanner
    from planner.train import auroc
    from sumo_scenarios.catalog import select_scenarios
    from sumo_scenarios.geometry import boxes_offroad

    c_on, y_on, c_off, y_off = [], [], [], []
    chosen_bad, safe_left = [], []
    pairs = select_scenarios(scenarios, cache)
    for rec, sc in pairs:
        planner = LearnedPlanner(checkpoint)
        result = run_episode(rec, sc, planner, EpisodeConfig(traffic="replay", keep_trace=True))
        tr = result.trace
        area = rec.roadmap.drivable_area
        for step, plan in zip(tr.plan_steps, result.plans, strict=True):
            t = plan.candidates.shape[1]
            if step + t >= len(tr.ego_states):
                continue
            st = tr.agent_states[:, step + 1: step + 1 + t]
            boxes = np.concatenate([st[..., :3], np.broadcast_to(tr.agent_sizes[:, None], st.shape[:-1] + (2,))], axis=-1)
            boxes[~tr.agent_valid[:, step + 1: step + 1 + t]] = np.nan
            bad = collides(plan.candidates, tr.ego_size, boxes) | offroad(plan.candidates, tr.ego_size, area)
            chosen_bad.append(bool(bad[plan.chosen]))
            if bad[plan.chosen]:
                safe_left.append(bool((~bad).any()))
            on_road = not boxes_offroad(area, np.concatenate([tr.ego_states[step, :3], tr.ego_size])[None])[0]
            (c_on if on_road else c_off).extend(plan.constraints.tolist())
            (y_on if on_road else y_off).extend(bad.astype(int).tolist())
    return {
        "closed_loop_episodes": float(len(pairs)),
        "constraint_auroc_closed_loop_on_road": auroc(1.0 - np.asarray(c_on), np.asarray(y_on, dtype=np.int64)),
        "constraint_auroc_closed_loop_off_road": auroc(1.0 - np.asarray(c_off), np.asarray(y_off, dtype=np.int64)),
        "closed_loop_plans_off_road_share": float(len(y_off) / max(len(y_on) + len(y_off), 1)),
        "closed_loop_chosen_bad_share": float(np.mean(chosen_bad)) if chosen_bad else float("nan"),
        "closed_loop_safe_alternative_share": float(np.mean(safe_left)) if safe_left else float("nan"),
    }


def diagnose(checkpoint: Path, scenarios: str = DEFAULT_SCENARIOS, closed_loop: str = DEFAULT_CLOSED_LOOP,
             cache: str | None = None, recovery: bool = True) -> dict[str, float]:
    """Every figure of the module docstring for one checkpoint (``recovery``: see logged_figures)."""
    from planner.learned import LearnedPlanner
    from sumo_scenarios.catalog import select_scenarios

    planner = LearnedPlanner(checkpoint)
    figures = logged_figures(planner, select_scenarios(scenarios, cache), planner.data_config, recovery)
    figures.update(stopped_car_figures(planner))
    if closed_loop != "none":
        figures.update(closed_loop_auroc(checkpoint, closed_loop, cache))
    return figures


def verdicts(figures: dict[str, float], bounds: Bounds = Bounds()) -> dict[str, bool]:
    """Which of issue 10's bounds a checkpoint's figures meet."""
    return {
        f"|first yaw-rate bias| <= {bounds.first_yaw_rate_radps} rad/s":
            abs(figures["first_yaw_rate_bias_radps"]) <= bounds.first_yaw_rate_radps,
        f"recovery heading <= {bounds.recovery_heading_deg} deg":
            figures["recovery_heading_deg"] <= bounds.recovery_heading_deg,
        f"recovery offset <= {bounds.recovery_offset_m} m": figures["recovery_offset_m"] <= bounds.recovery_offset_m,
        f"recovery residual heading <= {bounds.recovery_heading_deg} deg":
            figures["recovery_residual_heading_deg"] <= bounds.recovery_heading_deg,
        f"recovery residual offset <= {bounds.recovery_offset_m} m":
            figures["recovery_residual_offset_m"] <= bounds.recovery_offset_m,
        f"departure >= {bounds.departure_rate:.0%}": figures["departure_rate"] >= bounds.departure_rate,
        f"endpoint gap <= {bounds.endpoint_gap_m} m": figures["endpoint_gap_m"] <= bounds.endpoint_gap_m,
        "stops before the stopped car": figures["stopped_car_stops"] == 1.0,
    }


def diagnosis_table(results: dict[str, dict[str, float]]) -> str:
    """A Markdown table: one row per figure, one column per checkpoint, then the verdicts."""
    names = list(results)
    keys = list(next(iter(results.values())))
    lines = ["| figure | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for k in keys:
        lines.append(f"| {k} | " + " | ".join(f"{results[n][k]:.3f}" for n in names) + " |")
    for verdict in verdicts(next(iter(results.values()))):
        label = verdict.replace("|", "\\|")  # |bias| must not split the Markdown row
        lines.append(f"| {label} | " + " | ".join("yes" if verdicts(results[n])[verdict] else "**no**"
                                                   for n in names) + " |")
    return "\n".join(lines)


def write_json(results: dict[str, dict[str, float]], path: Path) -> None:
    path.write_text(json.dumps({n: {"figures": f, "verdicts": verdicts(f)} for n, f in results.items()},
                               indent=2, sort_keys=True) + "\n")
