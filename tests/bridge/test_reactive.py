"""Reactive traffic on hand-built logs: routes that go on, releases SUMO can hold, an ego SUMO's
junctions see, and drivers at their own speed (issue 14)."""

import numpy as np
import pytest

from bridge.actors import Actors
from bridge.episode import EpisodeConfig, run_episode
from bridge.session import SumoOptions, SumoSession
from planner.rules.expert import ExpertPlanner
from tests.bridge.handmade import make_recording, straight_track

pytestmark = pytest.mark.sumo

EAST, WEST, SOUTH = 0.0, np.pi, -np.pi / 2


@pytest.fixture
def junction_recording(tmp_path, tiny_net, eastbound_lane_y):
    """Vehicles that cross the tiny junction, one of them logged from inside it, one slow one whose
    log goes on to the end of the net (12 s episode, logs of 16 s)."""
    y_inner = eastbound_lane_y + 3.2  # the eastbound lane next to the median
    rows = straight_track("ego", -100.0, eastbound_lane_y, 8.0, 16.0)
    rows += straight_track("cross", 60.0, -eastbound_lane_y, 10.0, 12.0, heading_rad=WEST)  # E -> W
    rows += straight_track("inside", -5.0, y_inner, 8.0, 14.0)  # logged from inside the junction
    rows += straight_track("slow", 40.0, eastbound_lane_y, 4.0, 16.0)  # to x = 104 m on a 120 m arm
    return make_recording(tmp_path / "rec", tiny_net, rows, end_s=12.0)


def test_released_vehicles_crossing_a_junction_stay_on_their_logs(junction_recording):
    scenario = junction_recording.scenarios[0]
    result = run_episode(junction_recording, scenario, ExpertPlanner(), EpisodeConfig(traffic="reactive"))
    h = result.handover
    assert h["handed_over"] == 3
    assert h["vanished"] == 0  # nothing is removed while its log goes on
    assert h["release_pose_error_max_m"] < 0.5
    assert h["release_overlaps"] == 0
    assert h["emergency_brakes"] == 0
    assert not result.metrics["collision"]


def test_a_vehicle_logged_inside_a_junction_is_released_after_it(junction_recording):
    scenario = junction_recording.scenarios[0]
    result = run_episode(junction_recording, scenario, ExpertPlanner(),
                         EpisodeConfig(traffic="reactive", keep_trace=True))
    trace = result.trace
    inside = trace.agent_ids.index("inside")
    step = trace.agent_release_step[inside]
    assert step > int(round(scenario.history_s / trace.dt_s))  # kept replayed while in the junction
    front_x = trace.agent_states[inside, step, 0] + trace.agent_sizes[inside, 0] / 2.0
    assert front_x > junction_recording.roadmap.lanes["C2E_1"].shape[0, 0]  # released on the edge after it


def test_a_released_vehicle_keeps_its_logged_speed_on_a_faster_lane(tmp_path, tiny_net, eastbound_lane_y):
    # Alone on the main road (limit 13.89 m/s), logged at a constant 8 m/s.
    rows = straight_track("ego", -100.0, -eastbound_lane_y, 8.0, 10.0, heading_rad=WEST)
    rows += straight_track("car", -100.0, eastbound_lane_y, 8.0, 10.0)
    rec = make_recording(tmp_path / "rec", tiny_net, rows, end_s=8.0)
    result = run_episode(rec, rec.scenarios[0], ExpertPlanner(), EpisodeConfig(traffic="reactive", keep_trace=True))
    car = result.trace.agent_ids.index("car")
    speeds = result.trace.agent_states[car, result.trace.agent_valid[car], 3]
    assert result.handed_over == 1
    np.testing.assert_allclose(speeds, 8.0, atol=0.05)


def test_a_follower_closer_than_the_minimum_gap_stays_replayed(tmp_path, tiny_net, southbound_lane_x):
    # 6 m centre to centre: a 1.5 m gap, under IDM's 2.5 m minimum; the log holds it there.
    rows = straight_track("ego", southbound_lane_x, 100.0, 8.0, 10.0, heading_rad=SOUTH)
    rows += straight_track("close", southbound_lane_x, 106.0, 8.0, 10.0, heading_rad=SOUTH)
    rec = make_recording(tmp_path / "rec", tiny_net, rows, end_s=8.0)
    result = run_episode(rec, rec.scenarios[0], ExpertPlanner(), EpisodeConfig(traffic="reactive"))
    assert result.handed_over == 0 and result.handover["kept_replayed"] == 1
    assert result.handover["emergency_brakes"] == 0


# ---------------------------------------------------------------- the major/minor junction case

MINOR_OFFSETS_S = np.round(np.arange(-7.0, -3.9999, 0.15), 2)  # 21 arrival timings, around where the order flips
SPEED_MPS = 8.0
HISTORY_S = 0.9  # the episode's 1 s of history: steps 0..9, released after the tenth
EGO_X0_M = -100.0  # the ego reaches the junction's centre 12.5 s into the log


def _minor_y0(offset_s: float) -> float:
    """Start of the minor-road car: logged at the junction's centre ``offset_s`` after the ego."""
    return -EGO_X0_M + SPEED_MPS * offset_s


def _minor_went_second(ego_x: np.ndarray, minor_y: np.ndarray, ego_lane_y: float, minor_lane_x: float) -> bool:
    """Whether the minor-road car reached the ego's lane after the ego had passed the minor road
    (centres, per step; a car that never gets there went second)."""
    ego_at = np.flatnonzero(ego_x >= minor_lane_x)
    minor_at = np.flatnonzero(minor_y <= ego_lane_y)
    return not len(minor_at) or (len(ego_at) > 0 and minor_at[0] > ego_at[0])


def _sumo_driven_ego_goes_first(net, offset_s: float, ego_lane_y: float, minor_lane_x: float) -> bool:
    """The same encounter with the ego a SUMO vehicle that slows for no one, and the minor-road car
    replayed for the history and then released as the bridge does: does the minor car go second?"""
    history = straight_track("minor", minor_lane_x, _minor_y0(offset_s), SPEED_MPS, HISTORY_S, heading_rad=SOUTH)
    with SumoSession(net, SumoOptions()) as session:
        api = session.api
        actors = Actors(api)
        api.route.add("major", ["W2C", "C2E"])
        api.vehicle.add("ego", "major", depart="now", departSpeed=f"{SPEED_MPS}", departLane="0",
                        departPos=f"{EGO_X0_M + 2.25 + 120.0:.2f}")
        api.vehicle.setMaxSpeed("ego", SPEED_MPS)
        api.vehicle.setSpeedMode("ego", 0)
        actors.add("minor", "car", 4.5, 1.8, SPEED_MPS, ["N2C", "C2S"], SPEED_MPS)
        ego_x, minor_y = [], []
        for k in range(200):
            if k < len(history):
                row = history[k]
                actors.move(["minor"], np.array([[row["x"], row["y"], row["heading"], row["speed"]]]))
            api.simulationStep()
            if k == len(history) - 1:
                actors.release("minor", SPEED_MPS, SPEED_MPS, 1.0)
            if {"ego", "minor"} - set(api.vehicle.getIDList()):
                break
            ego_x.append(api.vehicle.getPosition("ego")[0] - 2.25)  # front bumper to centre
            minor_y.append(api.vehicle.getPosition("minor")[1] + 2.25)
        return _minor_went_second(np.array(ego_x), np.array(minor_y), ego_lane_y, minor_lane_x)


def test_the_minor_road_car_yields_to_the_ghost_ego_as_to_a_sumo_driven_one(
        tmp_path, tiny_net, eastbound_lane_y, southbound_lane_x):
    collisions, differ, second = [], [], 0
    for i, offset in enumerate(MINOR_OFFSETS_S):
        rows = straight_track("ego", EGO_X0_M, eastbound_lane_y, SPEED_MPS, 20.0)
        rows += straight_track("minor", southbound_lane_x, _minor_y0(offset), SPEED_MPS, 20.0, heading_rad=SOUTH)
        rec = make_recording(tmp_path / f"rec{i}", tiny_net, rows, end_s=16.0)
        result = run_episode(rec, rec.scenarios[0], ExpertPlanner(), EpisodeConfig(traffic="reactive", keep_trace=True))
        trace = result.trace
        minor = trace.agent_ids.index("minor")
        went_second = _minor_went_second(trace.ego_states[:, 0], trace.agent_states[minor, trace.agent_valid[minor], 1],
                                         eastbound_lane_y, southbound_lane_x)
        reference = _sumo_driven_ego_goes_first(tiny_net, offset, eastbound_lane_y, southbound_lane_x)
        second += reference
        if result.metrics["collision"]:
            collisions.append(float(offset))
        if went_second != reference:
            differ.append(float(offset))
    assert 0 < second < len(MINOR_OFFSETS_S)  # the timings include both orders
    assert collisions == []
    assert differ == []


def test_hybrid_traffic_releases_only_the_vehicles_that_come_near_the_ego(tmp_path, tiny_net, eastbound_lane_y):
    # "near" drives 15 m ahead of the ego on the next lane; "far" comes the other way from 210 m and
    # is still 50 m off when the logs end (10 s), beyond the 20 m conflict distance.
    rows = straight_track("ego", -100.0, eastbound_lane_y, 8.0, 10.0)
    rows += straight_track("near", -85.0, eastbound_lane_y + 3.2, 8.0, 10.0)
    rows += straight_track("far", 110.0, -eastbound_lane_y, 8.0, 10.0, heading_rad=WEST)
    rec = make_recording(tmp_path / "rec", tiny_net, rows, end_s=8.0)
    hybrid = run_episode(rec, rec.scenarios[0], ExpertPlanner(), EpisodeConfig(traffic="hybrid", keep_trace=True))
    release = dict(zip(hybrid.trace.agent_ids, hybrid.trace.agent_release_step, strict=True))
    assert release["near"] == int(round(rec.scenarios[0].history_s / 0.1)) and release["far"] == -1
    assert hybrid.handover["kept_replayed"] == 1
    far = hybrid.trace.agent_ids.index("far")
    reactive = run_episode(rec, rec.scenarios[0], ExpertPlanner(), EpisodeConfig(traffic="reactive"))
    assert reactive.handed_over == 2
    logged = np.array([[r["x"], r["y"]] for r in rows if r["agent_id"] == "far"])
    steps = hybrid.trace.agent_states.shape[1]
    np.testing.assert_allclose(hybrid.trace.agent_states[far, :, :2], logged[:steps])  # replayed: its log
