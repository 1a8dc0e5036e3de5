import math

import numpy as np
import pytest

from planner.vectorize import (
    AGENT,
    COS,
    KIND_COLUMN,
    KIND_NAMES,
    LANE_BOUNDARY,
    LANE_CENTRE,
    MAX_SEGMENT_VECTORS,
    NUM_FEATURES,
    ON_ROUTE,
    TIME,
    TYPE_COLUMN,
    VectorizeConfig,
    current_controls,
    map_features,
    states_to_ego_frame,
    states_to_map_frame,
    to_ego_frame,
    trajectory_to_ego_frame,
    vectorize,
)
from tests.planner.scenes import make_scene, straight_roadmap


@pytest.fixture(scope="module")
def roadmap():
    return straight_roadmap()


def test_frames_round_trip_and_ego_at_origin_heading_x():
    pose = np.array([10.0, 5.0, math.pi / 2])
    np.testing.assert_allclose(to_ego_frame(np.array([10.0, 15.0]), pose), [10.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(to_ego_frame(np.array([9.0, 5.0]), pose), [0.0, 1.0], atol=1e-12)
    st = np.array([[3.0, -2.0, 0.4, 7.0]])
    np.testing.assert_allclose(states_to_ego_frame(states_to_map_frame(st, pose), pose), st, atol=1e-12)


def test_ego_is_polyline_zero_and_history_has_ten_vectors(roadmap):
    scene = make_scene(roadmap, ego=(20.0, -1.6, 0.0, 10.0), agents=[("a", "truck", 40.0, 1.6, 0.0, 5.0)])
    sv = vectorize(scene)
    assert sv.vectors.shape[1] == NUM_FEATURES and sv.vectors.dtype == np.float32
    ego = sv.vectors[sv.polyline == 0]
    assert len(ego) == 10
    # The last ego vector ends at the origin of the ego frame, pointing along +x.
    np.testing.assert_allclose(ego[-1, 2:4], [0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(ego[-1, 0:2], [-1.0, 0.0], atol=1e-5)
    assert ego[0, TIME] == pytest.approx(-0.9) and ego[-1, TIME] == 0.0
    assert ego[0, KIND_COLUMN + KIND_NAMES.index("ego")] == 1.0
    truck = sv.vectors[sv.polyline == 1]
    assert sv.polyline_ids[:2] == ("ego", "a")
    assert truck[0, KIND_COLUMN + KIND_NAMES.index("truck")] == 1.0
    np.testing.assert_allclose(truck[-1, 2:4], [20.0, 3.2], atol=1e-4)
    assert sv.polyline_types[1] == AGENT
    assert np.all(np.diff(sv.polyline) >= 0)


def test_rotated_ego_sees_lane_in_its_own_frame(roadmap):
    # Ego driving west on the upper lane: the road ahead is +x in its frame and the lane runs along x.
    scene = make_scene(roadmap, ego=(50.0, 1.6, math.pi, 5.0), route=("E0_1",))
    sv = vectorize(scene)
    centre = np.array([t == LANE_CENTRE for t in sv.polyline_types])
    own = [i for i, pid in enumerate(sv.polyline_ids) if pid.startswith("centre:E0_1#")]
    assert own and centre[own].all()
    v = sv.vectors[np.isin(sv.polyline, own)]
    np.testing.assert_allclose(v[:, 1], 0.0, atol=1e-4)  # the ego's lane is its x axis
    np.testing.assert_allclose(np.abs(v[:, COS]), 1.0, atol=1e-5)
    assert (v[:, ON_ROUTE] == 1.0).all()
    other = [i for i, pid in enumerate(sv.polyline_ids) if pid.startswith("centre:E0_0#")]
    assert (sv.vectors[np.isin(sv.polyline, other), ON_ROUTE] == 0.0).all()


def test_agent_with_one_state_gets_one_zero_length_vector(roadmap):
    scene = make_scene(roadmap, agents=[("new", "car", 30.0, 1.6, 0.0, 0.0)])
    valid = scene.agents.valid.copy()
    valid[0, :-1] = False
    object.__setattr__(scene.agents, "valid", valid)
    sv = vectorize(scene)
    v = sv.vectors[sv.polyline == 1]
    assert len(v) == 1
    np.testing.assert_allclose(v[0, 0:2], v[0, 2:4])


def test_map_segments_are_bounded_cached_and_selected_by_radius(roadmap):
    feats = map_features(roadmap, 2.0, MAX_SEGMENT_VECTORS)
    assert feats is map_features(roadmap, 2.0, MAX_SEGMENT_VECTORS)
    assert feats.count.max() <= MAX_SEGMENT_VECTORS
    assert set(feats.types.tolist()) == {LANE_CENTRE, LANE_BOUNDARY, 3}
    # E0 has two lanes: three boundaries (right of lane 0, between, left of lane 1).
    assert len({pid.split("#")[0] for pid in feats.ids.tolist() if pid.startswith("boundary:E0:")}) == 3
    cfg = VectorizeConfig(map_radius_m=30.0)
    sv = vectorize(make_scene(roadmap, ego=(20.0, -1.6, 0.0, 10.0)), cfg)
    map_rows = np.asarray(sv.polyline_types) != AGENT
    centroid_ok = []
    for p in np.flatnonzero(map_rows):
        v = sv.vectors[sv.polyline == p]
        centroid_ok.append(np.linalg.norm(np.concatenate([v[:, 0:2], v[-1:, 2:4]]).mean(axis=0)) <= 30.0 + 1e-3)
    assert map_rows.any() and all(centroid_ok)
    assert not any(pid.startswith("crossing:") for pid in sv.polyline_ids)  # the crossing is 130 m away
    assert (sv.vectors[np.isin(sv.polyline, np.flatnonzero(map_rows)), TYPE_COLUMN + AGENT] == 0).all()


def test_targets_cover_route_and_branch_within_reach(roadmap):
    cfg = VectorizeConfig()
    scene = make_scene(roadmap, ego=(80.0, -1.6, 0.0, 10.0))
    t = vectorize(scene, cfg).targets
    reach = cfg.reach_m(10.0)
    assert t[:, 0].min() >= -cfg.target_behind_m - 1e-4
    assert np.linalg.norm(t, axis=1).max() <= reach + 1e-3
    on_route = t[np.abs(t[:, 1]) < 1e-3]
    gaps = np.diff(np.sort(on_route[:, 0]))
    assert gaps.max() == pytest.approx(1.0, abs=1e-3)
    assert (t[:, 1] < -10.0).any()  # the branch that turns right (south) is a candidate too
    stopped = vectorize(make_scene(roadmap, ego=(80.0, -1.6, 0.0, 0.0)), cfg).targets
    assert np.linalg.norm(stopped, axis=1).max() <= cfg.reach_m(0.0) + 1e-3
    assert np.linalg.norm(stopped, axis=1).min() < 0.5  # stopping where it is is representable


def test_no_branch_targets_keeps_only_the_route(roadmap):
    scene = make_scene(roadmap, ego=(80.0, -1.6, 0.0, 10.0))
    t = vectorize(scene, VectorizeConfig(branch_length_m=0.0)).targets
    assert np.abs(t[:, 1]).max() < 1e-3  # the route runs straight along the lane; the right turn is gone
    assert len(t) < len(vectorize(scene, VectorizeConfig()).targets)


def test_trajectory_headings_are_wrapped_once_and_stay_continuous():
    pose = np.array([0.0, 0.0, 3.0])
    h = np.array([3.1, 3.2, -3.0])  # map headings that cross +-pi
    states = np.stack([np.zeros(3), np.zeros(3), h, np.ones(3)], axis=1)
    rel = trajectory_to_ego_frame(states, pose)[:, 2]
    np.testing.assert_allclose(rel, [0.1, 0.2, 2 * np.pi - 6.0], atol=1e-12)
    assert abs(states_to_ego_frame(np.array([0.0, 0.0, 3.0 + 2 * np.pi, 1.0]), pose)[2]) < 1e-12


def test_current_controls_come_from_the_last_two_steps():
    hist = np.zeros((11, 4))
    hist[:, 2] = 0.02 * np.arange(11)  # turning at 0.2 rad/s
    hist[:, 3] = 5.0 + 0.1 * np.arange(11)  # accelerating at 1 m/s^2
    accel, yaw_rate = current_controls(hist, np.ones(11, dtype=bool), 0.1)
    assert accel == pytest.approx(1.0) and yaw_rate == pytest.approx(0.2)
    assert current_controls(hist, np.r_[np.ones(9), 0, 1].astype(bool), 0.1) == (0.0, 0.0)


def _with_signals(scene, states: str, switch_s):
    """``scene`` with two lights at x = 100 m: one on the ego's route (E0_0 -> E1_0), one on the
    opposite lane."""
    from dataclasses import replace

    from planner.scene import SignalState

    signals = SignalState(("J", "J"), ("E0_0", "E0_1"), ("", ""), ("E1_0", "E0_1"), states,
                          np.asarray(switch_s, dtype=float), np.array([[100.0, -1.6], [100.0, 1.6]]))
    return replace(scene, signals=signals)


def test_traffic_lights_are_vectors_at_their_stop_lines_with_state_and_time_to_switch(roadmap):
    from planner.vectorize import SIGNAL, SIGNAL_GO, SIGNAL_STOP, SIGNAL_SWITCH

    scene = _with_signals(make_scene(roadmap, ego=(70.0, -1.6, 0.0, 10.0)), "rG", [4.0, np.inf])
    sv = vectorize(scene)
    signal = np.flatnonzero(sv.polyline_types == SIGNAL)
    assert [sv.polyline_ids[i] for i in signal] == ["signal:J:0", "signal:J:1"]
    rows = sv.vectors[np.isin(sv.polyline, signal)]
    assert rows.shape == (2, NUM_FEATURES)
    red, green = rows
    np.testing.assert_allclose(red[[0, 1, 2, 3]], [28.0, 0.0, 30.0, 0.0], atol=1e-5)  # the last 2 m to the stop line
    assert (red[SIGNAL_STOP], red[SIGNAL_GO], red[ON_ROUTE], red[TYPE_COLUMN + SIGNAL]) == (1.0, 0.0, 1.0, 1.0)
    assert red[SIGNAL_SWITCH] == pytest.approx(0.4)
    assert (green[SIGNAL_STOP], green[SIGNAL_GO], green[ON_ROUTE]) == (0.0, 1.0, 0.0)
    assert green[SIGNAL_SWITCH] == pytest.approx(3.0)  # unknown: the cap
    others = sv.vectors[~np.isin(sv.polyline, signal)]
    assert not others[:, [SIGNAL_STOP, SIGNAL_GO, SIGNAL_SWITCH, TYPE_COLUMN + SIGNAL]].any()


def test_without_signal_features_vectors_keep_the_columns_before_signals(roadmap):
    from planner.vectorize import LEGACY_NUM_FEATURES

    scene = _with_signals(make_scene(roadmap, ego=(70.0, -1.6, 0.0, 10.0)), "rr", [4.0, 4.0])
    legacy, full = vectorize(scene, VectorizeConfig(signal_features=False)), vectorize(scene)
    assert legacy.vectors.shape[1] == LEGACY_NUM_FEATURES == 23
    assert full.num_polylines == legacy.num_polylines + 2
    np.testing.assert_array_equal(full.vectors[: len(legacy.vectors), :LEGACY_NUM_FEATURES], legacy.vectors)
