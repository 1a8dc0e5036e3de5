"""Metrics on hand-built traces: straight lines at constant speed, so every answer is arithmetic."""

import dataclasses

import numpy as np
import pytest
import shapely

from bridge.metrics import (
    EpisodeTrace,
    collisions,
    episode_metrics,
    is_stuck,
    progress,
    risk_factor,
)

DT = 0.1
ROAD = shapely.box(-1000.0, -5.0, 1000.0, 5.0)  # a straight road 10 m wide along x


def line(x0, speed, steps, y=0.0, heading=0.0):
    t = np.arange(steps) * DT
    return np.column_stack([x0 + speed * t * np.cos(heading), y + speed * t * np.sin(heading),
                            np.full(steps, heading), np.full(steps, speed)])


def trace(ego, expert=None, agents=(), plans=(), on_lane=True):
    steps = len(ego)
    agents = list(agents)
    states = np.stack(agents) if agents else np.zeros((0, steps, 4))
    return EpisodeTrace(
        dt_s=DT, ego_states=ego, ego_size=np.array([4.0, 2.0]),
        expert_states=ego if expert is None else expert,
        agent_ids=tuple(f"a{i}" for i in range(len(agents))), agent_states=states,
        agent_valid=np.ones(states.shape[:2], dtype=bool), agent_sizes=np.tile([4.0, 2.0], (len(agents), 1)),
        ego_on_lane=np.full(steps, on_lane), plan_steps=tuple(k for k, _ in plans),
        plan_candidates=tuple(c for _, c in plans),
    )


def test_following_the_expert_is_full_progress_and_success():
    ego = line(0.0, 10.0, 81)
    m = episode_metrics(trace(ego), ROAD)
    assert m["progress"] == 1.0 and m["success"] and not m["collision"] and not m["offroad"]
    assert m["distance_m"] == pytest.approx(80.0)


def test_half_way_is_half_progress():
    expert = line(0.0, 10.0, 81)
    assert progress(trace(line(0.0, 5.0, 81), expert)) == pytest.approx(0.5)


def test_rear_end_into_a_stopped_car_is_an_at_fault_front_collision():
    ego = line(0.0, 10.0, 41)
    parked = line(30.0, 0.0, 41)  # contact when the centres are 4 m apart: x = 26 m at t = 2.6 s
    hits = collisions(trace(ego, agents=[parked]))
    assert [(c.step, c.at_fault, c.kind) for c in hits] == [(26, True, "stopped")]


def test_being_hit_from_behind_is_not_at_fault():
    ego = line(20.0, 2.0, 41)
    chaser = line(0.0, 10.0, 41)  # closes 8 m/s from 20 m: contact at 16 m gap closed, t = 2.0 s
    hits = collisions(trace(ego, agents=[chaser]))
    assert [(c.step, c.at_fault, c.kind) for c in hits] == [(20, False, "rear-or-side")]


def test_each_agent_counts_once():
    ego = line(0.0, 10.0, 41)
    slow = line(30.0, 1.0, 41)
    assert len(collisions(trace(ego, agents=[slow]))) == 1


def test_offroad_needs_more_than_the_threshold():
    inside_by = lambda y: line(0.0, 10.0, 11, y=y)  # noqa: E731 - the ego's left edge at y + 1
    assert not episode_metrics(trace(inside_by(4.0 + 0.2)), ROAD)["offroad"]  # corner 0.2 m out
    assert episode_metrics(trace(inside_by(4.0 + 0.4)), ROAD)["offroad"]  # corner 0.4 m out


def test_stuck_only_when_the_expert_was_moving():
    stopped = line(0.0, 0.0, 81)
    assert is_stuck(trace(stopped, expert=line(0.0, 10.0, 81)))
    assert not is_stuck(trace(stopped, expert=line(0.0, 0.0, 81)))  # a queue: the expert waited too
    assert not is_stuck(trace(line(0.0, 0.0, 40), expert=line(0.0, 10.0, 40)))  # only 3.9 s


def test_risk_factor_counts_candidates_that_hit_what_the_agents_did():
    ego = line(0.0, 0.0, 31)
    agent = line(10.0, 0.0, 31)  # a car parked 10 m ahead
    go = line(0.0, 10.0, 31)[1:]  # drives through it
    stay = line(0.0, 0.0, 31)[1:]
    swerve = line(0.0, 10.0, 31, y=4.0)[1:]  # passes beside it
    cands = np.stack([go, stay, swerve, go])
    t = trace(ego, agents=[agent], plans=[(0, cands)])
    assert risk_factor(t) == pytest.approx(0.5)


def test_arriving_within_the_allowance_is_success_and_progress_is_taken_at_the_expert_end():
    # The expert drives 80 m in 8 s (80 steps) and stops; the ego at 8 m/s has 95 % of the path (76 m)
    # at step 95, inside an allowance that runs to step 120.
    expert = line(0.0, 10.0, 121)
    expert[81:, :2], expert[81:, 3] = expert[80, :2], 0.0
    ego = line(0.0, 8.0, 121)
    t = dataclasses.replace(trace(ego, expert), expert_end_step=80)
    m = episode_metrics(t, ROAD)
    assert m["progress"] == pytest.approx(0.8)  # 64 m of 80 at the expert's end
    assert m["success"] and m["arrival_step"] == 95


def test_not_arriving_within_the_allowance_is_no_success():
    expert = line(0.0, 10.0, 101)
    expert[81:, :2], expert[81:, 3] = expert[80, :2], 0.0
    ego = line(0.0, 5.0, 101)  # 50 m by the end of the allowance
    m = episode_metrics(dataclasses.replace(trace(ego, expert), expert_end_step=80), ROAD)
    assert not m["success"] and m["arrival_step"] == -1


def test_arriving_off_road_is_no_success():
    ego = line(0.0, 10.0, 50, y=4.5)  # a corner 0.4 m past the road's edge all the way
    m = episode_metrics(trace(ego, line(0.0, 10.0, 50)), ROAD)
    assert m["offroad"] and m["arrival_step"] >= 0  # it arrived, off the road
    assert not m["success"]


def test_a_plan_that_teleports_to_the_goal_is_infeasible_and_not_a_success():
    expert = line(0.0, 10.0, 112)  # 111 m in 11.1 s
    ego = expert.copy()
    ego[1:, :2], ego[1:, 3] = expert[-1, :2], 0.0  # 111 m in the first step, then standing at the goal
    m = episode_metrics(trace(ego, expert), ROAD)
    assert m["infeasible"] and m["infeasible_steps"] >= 1 and m["max_accel_mps2"] > 1000
    assert m["progress"] == 1.0 and m["arrival_step"] == 1 and m["stuck"]
    assert not m["success"]
    moving_on = expert.copy()
    moving_on[1:, 0] += 20.0  # jumps 20 m ahead, then drives on at the expert's speed: not stuck
    m = episode_metrics(trace(moving_on, expert), ROAD)
    assert m["infeasible"] and not m["stuck"] and not m["collision"] and m["arrival_step"] >= 0
    assert not m["success"]  # arrived, but by a move no car can make


def test_crossing_a_stop_line_on_red_makes_an_episode_unsuccessful():
    ego = line(0.0, 10.0, 81)
    front = ego[:, 0] + 2.0  # the ego box is 4 m long
    red = np.zeros((81, 1), dtype=bool)
    clean = dataclasses.replace(trace(ego), route_front_s_m=front, stop_lines_s_m=np.array([40.0]), stop_lines_red=red)
    assert episode_metrics(clean, ROAD)["success"] and not episode_metrics(clean, ROAD)["red_light"]
    red[30:45] = True  # red while the front passes 40 m (step 38)
    m = episode_metrics(dataclasses.replace(clean, stop_lines_red=red), ROAD)
    assert m["red_light"] and m["red_light_crossings"] == 1 and m["first_red_light_step"] == 38
    assert not m["success"] and not m["collision"] and m["progress"] == 1.0
