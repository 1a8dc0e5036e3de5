"""Rule-based planners on tiny hand-built nets and scenes, and the planner registry."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from planner.plan import Plan
from planner.registry import PLANNERS, make_planner
from planner.rules.constant_velocity import ConstantVelocityPlanner
from planner.rules.expert import ExpertPlanner
from planner.rules.idm import IDM_MIN_GAP_M, IDMPlanner
from planner.rules.pdm import PDMPlanner
from planner.scene import Scene, StateHistory, build_scene
from sumo_scenarios.geometry import boxes_offroad, boxes_overlap, make_boxes
from sumo_scenarios.recording import RecordingMeta, Scenario, write_recording
from sumo_scenarios.roadmap import RoadMap, load_roadmap

DT = 0.1
SPEED_LIMIT = 13.89
EGO_SIZE = np.array([4.5, 1.8])
CAR_SIZE = np.array([4.5, 1.8])


def _netconvert(folder, name: str, nodes: str, edges: str):
    import sumolib

    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.nod.xml").write_text(f"<nodes>{nodes}</nodes>")
    (folder / f"{name}.edg.xml").write_text(f"<edges>{edges}</edges>")
    net = folder / f"{name}.net.xml"
    subprocess.run(
        [sumolib.checkBinary("netconvert"), "--node-files", str(folder / f"{name}.nod.xml"),
         "--edge-files", str(folder / f"{name}.edg.xml"), "-o", str(net),
         "--offset.disable-normalization", "--no-turnarounds", "--no-warnings"],
        check=True, capture_output=True,
    )
    return net


@pytest.fixture(scope="module")
def two_lane(tmp_path_factory):
    """A straight 600 m road east with two lanes 3.5 m wide: E0_0 (right) at y=-5.25, E0_1 at y=-1.75."""
    net = _netconvert(
        tmp_path_factory.mktemp("two_lane"), "road",
        '<node id="A" x="0" y="0"/><node id="B" x="600" y="0"/>',
        f'<edge id="E0" from="A" to="B" numLanes="2" width="3.5" speed="{SPEED_LIMIT}"/>',
    )
    return net, load_roadmap(net)


@pytest.fixture(scope="module")
def one_lane(tmp_path_factory):
    """A straight 300 m road east with one lane 3.2 m wide, centred at y=-1.6."""
    net = _netconvert(
        tmp_path_factory.mktemp("one_lane"), "road",
        '<node id="A" x="0" y="0"/><node id="B" x="300" y="0"/>',
        f'<edge id="E0" from="A" to="B" numLanes="1" width="3.2" speed="{SPEED_LIMIT}"/>',
    )
    return load_roadmap(net)


@pytest.fixture(scope="module")
def corner(tmp_path_factory):
    """A T junction: one lane east to B, then on east (BD) or left turn north (BC)."""
    net = _netconvert(
        tmp_path_factory.mktemp("corner"), "corner",
        '<node id="A" x="0" y="0"/><node id="B" x="100" y="0" type="priority"/>'
        '<node id="C" x="100" y="100"/><node id="D" x="200" y="0"/>',
        f'<edge id="AB" from="A" to="B" numLanes="1" speed="{SPEED_LIMIT}"/>'
        f'<edge id="BC" from="B" to="C" numLanes="1" speed="{SPEED_LIMIT}"/>'
        f'<edge id="BD" from="B" to="D" numLanes="1" speed="{SPEED_LIMIT}"/>',
    )
    return load_roadmap(net)


def _lane_y(roadmap: RoadMap, lane_id: str) -> float:
    return float(roadmap.lanes[lane_id].shape[0, 1])


def _scene(roadmap, route_lanes, ego_state, agents=(), time_s=0.0) -> Scene:
    """The scene of an ego at ``ego_state`` among agents ``(id, state, size)``, with a one-step history."""
    ids = ("ego",) + tuple(a[0] for a in agents)
    states = np.array([ego_state] + [a[1] for a in agents], dtype=float)[:, None, :]
    sizes = np.array([EGO_SIZE] + [a[2] for a in agents], dtype=float)
    history = StateHistory(ids, ("car",) * len(ids), states, sizes, np.ones((len(ids), 1), dtype=bool))
    end = roadmap.lanes[route_lanes[-1]].shape[-1]
    goal = (float(end[0]), float(end[1]))
    scenario = Scenario("s", "r", "ego", 0.0, 30.0, 1.0, goal, 0.0, tuple(route_lanes))
    return build_scene(history, time_s=time_s, scenario=scenario, roadmap=roadmap)


def _drive(planner, roadmap, route_lanes, ego_state, agents, seconds):
    """Closed loop: replan every step, move the ego to the first planned state; the plans and ego states."""
    state = np.asarray(ego_state, dtype=float)
    plans, egos = [], [state]
    for k in range(round(seconds / DT)):
        plan = planner.plan(_scene(roadmap, route_lanes, state, agents, time_s=k * DT))
        plans.append(plan)
        state = plan.trajectory[0]
        egos.append(state)
    return plans, np.array(egos)


def _ego_boxes(states):
    return make_boxes(states[..., 0], states[..., 1], states[..., 2], EGO_SIZE[0], EGO_SIZE[1])


def _car_box(state):
    return make_boxes(state[0], state[1], state[2], CAR_SIZE[0], CAR_SIZE[1])


# ---- registry ----

def test_registry_makes_every_rule_planner_by_name():
    for name in ("expert", "constant-velocity", "idm", "pdm"):
        planner = make_planner(name)
        assert planner.name == name
        assert callable(planner.reset) and callable(planner.plan)
    assert make_planner("pdm", lateral_offsets_m=(0.0,), speed_fractions=(1.0, 0.5)).offsets_m.shape == (2,)
    assert set(PLANNERS) == {"expert", "constant-velocity", "idm", "pdm", "learned"}


def test_registry_rejects_unknown_names_and_options():
    with pytest.raises(ValueError, match="known planners: expert, constant-velocity, idm, pdm, learned"):
        make_planner("autopilot")
    with pytest.raises(ValueError, match="'idm'"):
        make_planner("idm", lookahead=3)
    with pytest.raises(ValueError, match="checkpoint"):
        make_planner("learned")


def test_registry_says_when_the_learned_module_is_missing(monkeypatch):
    import planner

    monkeypatch.setitem(sys.modules, "planner.learned", None)
    monkeypatch.delattr(planner, "learned", raising=False)  # an earlier test may have imported it
    with pytest.raises(ValueError, match="planner.learned is missing"):
        make_planner("learned", checkpoint="model.pt")


# ---- constant velocity ----

@pytest.mark.sumo
def test_constant_velocity_holds_speed_and_heading(two_lane):
    _, roadmap = two_lane
    heading = 0.2
    plan = ConstantVelocityPlanner().plan(_scene(roadmap, ("E0_0",), [10.0, -5.25, heading, 8.0]))
    traj = plan.trajectory
    assert traj.shape == (30, 4) and plan.chosen == 0
    t = DT * np.arange(1, 31)
    np.testing.assert_allclose(traj[:, 0], 10.0 + 8.0 * t * np.cos(heading))
    np.testing.assert_allclose(traj[:, 1], -5.25 + 8.0 * t * np.sin(heading))
    np.testing.assert_allclose(traj[:, 2:], np.broadcast_to([heading, 8.0], (30, 2)))


# ---- expert ----

@pytest.mark.sumo
def test_expert_returns_the_logged_future_then_holds_the_last_pose(tmp_path, two_lane):
    net, roadmap = two_lane
    t = np.round(np.arange(0, 51) * DT, 10)
    x = 5.0 * t + 0.5 * t**2  # accelerating at 1 m/s^2 from 5 m/s, so constant velocity would be wrong
    y = np.full_like(t, -5.25) + 0.01 * t**2
    ego = pd.DataFrame({"frame": np.arange(51), "t": t, "agent_id": "ego", "kind": "car", "x": x, "y": y,
                        "heading": 0.02 * t, "speed": 5.0 + t, "length": 4.5, "width": 1.8})
    other = ego.assign(agent_id="car1", y=-1.75)
    meta = RecordingMeta("r", "test", "hand-built", "generated", 10.0, "road.net.xml", "CC0")
    scenario = Scenario("s", "r", "ego", 1.0, 5.0, 1.0, (float(x[-1]), float(y[-1])), 0.1, ("E0_0",))
    recording = write_recording(tmp_path / "rec", meta, pd.concat([ego, other]), net, [scenario])
    planner = ExpertPlanner()
    planner.reset(scenario, recording)
    logged = ego[["x", "y", "heading", "speed"]].to_numpy()

    def scene_at(k):
        history = StateHistory(("ego", "car1"), ("car", "car"),
                               np.stack([logged[k], logged[k] + [0, 3.5, 0, 0]])[:, None],
                               np.array([EGO_SIZE, CAR_SIZE]), np.ones((2, 1), dtype=bool))
        return build_scene(history, time_s=float(t[k]), scenario=scenario, roadmap=roadmap)

    np.testing.assert_allclose(planner.plan(scene_at(10)).trajectory, logged[11:41], atol=1e-9)
    tail = planner.plan(scene_at(40)).trajectory
    np.testing.assert_allclose(tail[:10], logged[41:51], atol=1e-9)
    np.testing.assert_allclose(tail[10:, :3], np.broadcast_to(logged[-1, :3], (20, 3)), atol=1e-9)
    np.testing.assert_allclose(tail[10:, 3], 0.0)


def test_expert_needs_reset_first():
    with pytest.raises(RuntimeError, match="reset"):
        ExpertPlanner().plan(None)


# ---- idm ----

@pytest.mark.sumo
def test_idm_stops_behind_a_parked_car_and_never_plans_into_it(two_lane):
    _, roadmap = two_lane
    y = _lane_y(roadmap, "E0_0")
    parked = np.array([80.0, y, 0.0, 0.0])
    plans, egos = _drive(IDMPlanner(), roadmap, ("E0_0",), [20.0, y, 0.0, SPEED_LIMIT],
                         [("parked", parked, CAR_SIZE)], seconds=15.0)
    car = _car_box(parked)
    for plan in plans:
        assert not boxes_overlap(_ego_boxes(plan.trajectory), car).any()
    assert not boxes_overlap(_ego_boxes(egos), car).any()
    assert egos[-1, 3] < 0.1
    gap = (parked[0] - CAR_SIZE[0] / 2) - (egos[-1, 0] + EGO_SIZE[0] / 2)
    assert IDM_MIN_GAP_M - 1.0 < gap < IDM_MIN_GAP_M + 3.0
    assert (np.diff(egos[:, 0]) >= -1e-9).all()  # never reverses


@pytest.mark.sumo
def test_idm_keeps_going_at_about_the_limit_on_a_free_road(two_lane):
    _, roadmap = two_lane
    y = _lane_y(roadmap, "E0_0")
    # A car in the next lane is not in the ego's corridor and must not slow it down.
    beside = ("beside", np.array([60.0, _lane_y(roadmap, "E0_1"), 0.0, 0.0]), CAR_SIZE)
    _, egos = _drive(IDMPlanner(), roadmap, ("E0_0",), [10.0, y, 0.0, 10.0], [beside], seconds=15.0)
    assert (np.diff(egos[:, 3]) > -1e-9).all()
    assert egos[:, 3].max() <= SPEED_LIMIT + 1e-6
    assert egos[-1, 3] > SPEED_LIMIT - 1.0
    np.testing.assert_allclose(egos[:, 1], y, atol=0.05)


@pytest.mark.sumo
def test_idm_stops_where_its_route_ends(one_lane):
    roadmap = one_lane
    y = _lane_y(roadmap, "E0_0")
    _, egos = _drive(IDMPlanner(), roadmap, ("E0_0",), [200.0, y, 0.0, 10.0], [], seconds=20.0)
    assert egos[-1, 3] < 0.1  # stopped
    assert egos[:, 0].max() <= 300.0 + EGO_SIZE[0] / 2  # at the end of the road (centre within half a car)


@pytest.mark.sumo
def test_idm_blends_a_lateral_offset_out_over_about_two_seconds(two_lane):
    _, roadmap = two_lane
    y = _lane_y(roadmap, "E0_0")
    traj = IDMPlanner().plan(_scene(roadmap, ("E0_0",), [20.0, y + 1.0, 0.0, 10.0])).trajectory
    offset = traj[:, 1] - y
    assert abs(offset[0] - 1.0) < 0.05  # no jump onto the line
    assert 0.3 < offset[9] < 0.7  # half-way after 1 s
    assert np.abs(offset[19:]).max() < 0.1  # on the line after 2 s
    assert (np.diff(offset[:15]) < 0).all() and offset.min() > -0.05  # steadily, without swinging across


@pytest.mark.sumo
@pytest.mark.parametrize("planner_class", [IDMPlanner, PDMPlanner], ids=["idm", "pdm"])
def test_route_followers_turn_left_at_a_junction_on_the_road(corner, planner_class):
    successors = corner.lanes["AB_0"].successors
    internal = next(lane for lane in successors if corner.lanes[lane].successors == ("BC_0",))
    route = ("AB_0", internal, "BC_0")
    y = _lane_y(corner, "AB_0")
    _, egos = _drive(planner_class(), corner, route, [40.0, y, 0.0, SPEED_LIMIT], [], seconds=15.0)
    assert not boxes_offroad(corner.drivable_area, _ego_boxes(egos)).any()
    assert egos[-1, 1] > 40.0  # well up the northbound edge
    assert abs(egos[-1, 2] - np.pi / 2) < 0.05


# ---- pdm ----

@pytest.mark.sumo
def test_pdm_on_a_free_road_keeps_the_centre_line_at_full_speed(two_lane):
    _, roadmap = two_lane
    y = _lane_y(roadmap, "E0_0")
    plan = PDMPlanner().plan(_scene(roadmap, ("E0_0",), [20.0, y, 0.0, 10.0]))
    assert plan.candidates.shape == (15, 30, 4)
    assert plan.chosen == 0  # offset 0, 100 % of the limit
    # Offset -1 m puts the right-hand corners 0.15 m over the road edge; 0 and +1 m stay on it.
    np.testing.assert_array_equal(plan.constraints, np.repeat([1.0, 0.0, 1.0], 5))
    assert plan.rewards[0] == plan.rewards.max()
    np.testing.assert_allclose(plan.trajectory[:, 1], y, atol=1e-6)
    np.testing.assert_allclose(plan.probabilities.sum(), 1.0)


@pytest.mark.sumo
@pytest.mark.parametrize("car_offset_m", [0.0, -1.2], ids=["blocking-centre", "half-in-lane"])
def test_pdm_passes_or_stops_but_never_hits_a_parked_car_nor_leaves_the_road(two_lane, car_offset_m):
    _, roadmap = two_lane
    y = _lane_y(roadmap, "E0_0")
    parked = np.array([70.0, y + car_offset_m, 0.0, 0.0])
    size = np.array([4.5, 1.6])
    plans, egos = _drive(PDMPlanner(), roadmap, ("E0_0",), [30.0, y, 0.0, 10.0],
                         [("parked", parked, size)], seconds=10.0)
    car = make_boxes(*parked[:3], *size)
    for plan in plans:
        chosen = _ego_boxes(plan.trajectory)
        assert not boxes_overlap(chosen, car).any()
        assert not boxes_offroad(roadmap.drivable_area, chosen).any()
        # The multiplicative part really is the collision and drivable-area check.
        hits = boxes_overlap(_ego_boxes(plan.candidates), car).any(axis=1)
        assert (plan.constraints[hits] == 0).all()
    passed = egos[-1, 0] > parked[0] + 5.0
    stopped = egos[-1, 3] < 0.1 and egos[-1, 0] < parked[0]
    assert passed or stopped


@pytest.mark.sumo
def test_pdm_never_chooses_an_off_road_proposal_when_an_on_road_one_exists(one_lane):
    y = _lane_y(one_lane, "E0_0")
    parked = np.array([55.0, y, 0.0, 0.0])
    planner = PDMPlanner(lateral_offsets_m=(-2.5, 0.0, 2.5))
    plan = planner.plan(_scene(one_lane, ("E0_0",), [20.0, y, 0.0, 10.0], [("parked", parked, CAR_SIZE)]))
    offroad = boxes_offroad(one_lane.drivable_area, _ego_boxes(plan.candidates)).any(axis=1)
    hits = boxes_overlap(_ego_boxes(plan.candidates), _car_box(parked)).any(axis=1)
    assert offroad.any() and (~offroad).any()
    # The off-road proposals swerve past the car and gain more: only the drivable-area check rejects them.
    progress = plan.candidates[:, -1, 0]
    assert progress[offroad].max() > progress[~offroad].max()
    assert not offroad[plan.chosen] and not hits[plan.chosen]
    np.testing.assert_array_equal(plan.constraints, (~offroad & ~hits).astype(float))


def test_plan_contract_for_pdm_probabilities_is_informative_only():
    # A Plan built the way pdm builds it keeps its own chosen index, whatever P says.
    cands = np.zeros((2, 3, 4))
    plan = Plan(cands, np.array([0.2, 0.9]), np.array([1.0, 1.0]), np.array([0.3, 0.7]), 0)
    assert plan.chosen == 0


def test_pdm_comfort_fails_a_proposal_on_any_one_of_its_bounds():
    from planner.rules import pdm
    from planner.rules.rollout_kernel import comfort_flags

    t = 0.1 * np.arange(1, 31)
    def proposal(speed, heading):
        return np.stack([10.0 * t, np.zeros(30), heading, speed], axis=1)
    steady = proposal(np.full(30, 10.0), np.zeros(30))
    braking = proposal(10.0 - 5.0 * t, np.zeros(30))  # 5 m/s^2, over the 4.05 bound
    jerky = proposal(np.where(t < 1.5, 10.0, 10.0 + 0.2 * (t - 1.4) / 0.1), np.zeros(30))  # 0 -> 2 m/s^2 in a step
    turning = proposal(np.full(30, 10.0), 1.0 * t)  # 1 rad/s, over the 0.95 bound
    got = comfort_flags(np.stack([steady, braking, jerky, turning]), 10.0, 0.0, 0.1,
                        pdm.COMFORT_MAX_ACCEL_MPS2, pdm.COMFORT_MAX_DECEL_MPS2, pdm.COMFORT_MAX_JERK_MPS3,
                        pdm.COMFORT_MAX_YAW_RATE_RADPS, pdm.COMFORT_MAX_LAT_ACCEL_MPS2)
    assert got.tolist() == [1.0, 0.0, 0.0, 0.0]


def _numpy_window(route, s):
    """idm.path_window's arrays as numpy computed them before the compiled kernel (the reference)."""
    from planner.rules import idm

    xy = route.interpolate(s)
    heading = np.unwrap(np.arctan2(np.gradient(xy[:, 1]), np.gradient(xy[:, 0])))
    width = max(1, round(idm.CURVATURE_SMOOTHING_M / idm.PATH_SPACING_M))
    curvature = np.convolve(np.gradient(heading, s), np.full(width, 1.0 / width), mode="same")
    limit = route.speed_limit(np.clip(s, 0.0, route.length_m))
    limit[s > route.length_m] = 0.0
    limit = np.minimum(limit, np.sqrt(idm.CURVE_LAT_ACCEL_MPS2 / np.maximum(np.abs(curvature), 1e-9)))
    reach = limit**2 + 2.0 * idm.LIMIT_PREVIEW_DECEL_MPS2 * s
    running_min = np.minimum.accumulate(reach[::-1])[::-1]
    desired = np.sqrt(np.maximum(running_min - 2.0 * idm.LIMIT_PREVIEW_DECEL_MPS2 * s, 0.0))
    return xy, heading, curvature, desired


@pytest.mark.parametrize("s_from", [-12.3, 0.0, 17.71])
def test_path_window_matches_the_numpy_formulas(s_from):
    from planner.rules.idm import path_window
    from sumo_scenarios.route import Polyline

    # A straight, a tight loop past +-pi (the heading must unwrap) and two speed limits.
    arc = np.linspace(0.0, 1.8 * np.pi, 40)
    loop = np.stack([30.0 + 8.0 * np.sin(arc), 8.0 - 8.0 * np.cos(arc)], axis=1)
    xy = np.concatenate([np.stack([np.linspace(0.0, 29.0, 30), np.zeros(30)], axis=1), loop])
    route = Polyline.from_points(xy, np.where(np.arange(len(xy)) < 30, 13.9, 8.3))
    window = path_window(route, s_from, s_from + 80.0)
    for got, want in zip((window.xy, window.heading_rad, window.curvature_1pm, window.desired_speed_mps),
                         _numpy_window(route, window.s_m), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    assert np.ptp(window.heading_rad) > np.pi  # unwrapped past +-pi
    assert window.desired_speed_mps[-1] == 0.0 or window.s_m[-1] <= route.length_m


def test_pdm_at_fault_hits_match_the_broadcast_box_test():
    # The compiled contact test against sumo_scenarios.geometry's vectorised one over every
    # (shift, proposal, step, agent), on random crowded scenes with standing egos and agents behind.
    from planner.rules import pdm
    from planner.rules.constant_velocity import constant_velocity_states
    from planner.rules.rollout_kernel import at_fault_hits
    from sumo_scenarios.geometry import CONTACT_TOLERANCE_M

    rng = np.random.default_rng(0)
    shifts = np.array([0, 3, 6, 9])
    touched = 0
    for _ in range(40):
        n, t, a = rng.integers(1, 6), 30, rng.integers(0, 12)
        states = np.concatenate([rng.uniform(-15, 15, (n, t, 2)), rng.uniform(-np.pi, np.pi, (n, t, 1)),
                                 rng.choice([0.0, 0.03, 4.0, 9.0], (n, t, 1))], axis=-1)
        agents = np.concatenate([rng.uniform(-20, 20, (a, 2)), rng.uniform(-np.pi, np.pi, (a, 1)),
                                 rng.uniform(0, 8, (a, 1))], axis=-1)
        sizes = rng.uniform([3.0, 1.5], [12.0, 2.6], (a, 2))
        future = constant_velocity_states(agents, t + shifts.max(), DT)
        got = at_fault_hits(states, shifts, DT, future, sizes, EGO_SIZE, CONTACT_TOLERANCE_M, pdm.STOPPED_SPEED_MPS)
        dist = states[..., 3] * shifts[:, None, None] * DT  # (J, N, T)
        ego = np.repeat(states[None], len(shifts), axis=0)
        ego[..., 0] += dist * np.cos(states[..., 2])
        ego[..., 1] += dist * np.sin(states[..., 2])
        ego_boxes = np.concatenate([ego[..., :3], np.broadcast_to(EGO_SIZE, ego.shape[:-1] + (2,))], axis=-1)
        windows = np.stack([future[:, k:k + t] for k in shifts])  # (J, A, T, 4)
        agent_boxes = np.concatenate([windows[..., :3], np.broadcast_to(sizes[None, :, None], windows.shape[:-1] + (2,))],
                                     axis=-1).transpose(0, 2, 1, 3)  # (J, T, A, 5)
        overlap = boxes_overlap(ego_boxes[:, :, :, None], agent_boxes[:, None])  # (J, N, T, A)
        offset = agent_boxes[:, None, ..., :2] - ego[..., None, :2]
        behind = (offset[..., 0] * np.cos(ego[..., 2, None]) + offset[..., 1] * np.sin(ego[..., 2, None])
                  <= -EGO_SIZE[0] / 2.0)
        standing = (ego[..., 3] <= pdm.STOPPED_SPEED_MPS)[..., None]
        want = (overlap & ~behind & ~standing).any(axis=-1)
        np.testing.assert_array_equal(got, want)
        touched += want.sum()
    assert touched > 100  # the scenes do collide
