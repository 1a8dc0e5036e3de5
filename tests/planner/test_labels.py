import numpy as np

from planner.labels import BEST, SAFE, UNLABELLED, VIOLATING, LabelKinds, constraint_labels
from planner.variants import VARIANTS, label_kinds, uses_constraint
from tests.planner.scenes import EGO_SIZE, straight_roadmap

T = 30
DT = 0.1
START = np.array([20.0, -1.6])


def straight(speed: float, y: float = -1.6, x0: float = 20.0) -> np.ndarray:
    """A trajectory (T, 4) along +x at constant speed from (x0, -1.6) = START, drifting linearly to ``y``."""
    t = DT * np.arange(1, T + 1)
    ys = -1.6 + (y + 1.6) * t / t[-1]
    return np.stack([x0 + speed * t, ys, np.zeros(T), np.full(T, speed)], axis=1)


def parked_car(x: float, y: float = -1.6) -> np.ndarray:
    box = np.array([x, y, 0.0, 4.5, 1.8])
    return np.tile(box, (1, T, 1))  # (A=1, T, 5)


AREA = straight_roadmap().drivable_area


ALL_KINDS = LabelKinds()


def label(cands, expert, agents, kinds=ALL_KINDS):
    return constraint_labels(np.asarray(cands), expert, START, EGO_SIZE, agents, AREA, kinds)


def test_through_a_parked_car_is_zero_and_best_is_one():
    expert = straight(5.0)  # the expert slows behind the parked car at x=50
    cands = [straight(12.0), straight(5.2), straight(3.0)]
    v = label(cands, expert, parked_car(50.0))
    assert v.collision.tolist() == [True, False, False]
    assert v.best == 1
    assert v.labels.tolist() == [VIOLATING, BEST, UNLABELLED]


def test_leaving_the_road_is_zero():
    expert = straight(8.0)
    # Upper road edge at y=3.2; a candidate drifting to y=8 has corners far outside.
    cands = [straight(8.0), straight(8.0, y=8.0), straight(8.0, y=1.6)]
    v = label(cands, expert, np.zeros((0, T, 5)))
    assert v.offroad.tolist() == [False, True, False]
    assert v.labels.tolist() == [BEST, VIOLATING, UNLABELLED]


def test_the_best_candidate_that_violates_is_zero_not_one():
    expert = straight(12.0)  # the log passes a car that is not there in the candidates' world
    v = label([straight(12.0), straight(4.0)], expert, parked_car(50.0))
    assert v.best == 0 and v.labels.tolist() == [VIOLATING, UNLABELLED]


def test_stuck_needs_a_moving_expert_and_a_safe_moving_alternative():
    stopped = straight(0.2)  # 0.6 m over the horizon: stationary
    moving = straight(6.0)
    v = label([stopped, moving, straight(6.5)], straight(6.0), np.zeros((0, T, 5)))
    assert v.stuck.tolist() == [True, False, False]
    assert v.labels.tolist() == [VIOLATING, BEST, UNLABELLED]
    # Waiting in a jam: the expert does not move, so standing still is no violation.
    v = label([stopped, moving], straight(0.1), np.zeros((0, T, 5)))
    assert not v.stuck.any() and v.labels.tolist() == [BEST, UNLABELLED]
    # Every moving candidate collides: stopping is the only safe choice, not stuck.
    v = label([stopped, moving], straight(6.0), parked_car(30.0))
    assert not v.stuck.any() and v.labels.tolist() == [UNLABELLED, VIOLATING]


def test_variants_choose_the_active_kinds():
    expert = straight(5.0)
    cands = [straight(12.0), straight(5.0), straight(0.1), straight(5.0, y=9.0)]
    agents = parked_car(50.0)
    assert label(cands, expert, agents, label_kinds("baseline")).labels.tolist() == [UNLABELLED] * 4
    assert label(cands, expert, agents, label_kinds("collision")).labels.tolist() == [0, 1, -1, -1]
    assert label(cands, expert, agents, label_kinds("collision+offroad")).labels.tolist() == [0, 1, -1, 0]
    assert label(cands, expert, agents, label_kinds("collision+offroad+stuck")).labels.tolist() == [0, 1, 0, 0]
    assert not uses_constraint("baseline") and all(uses_constraint(v) for v in VARIANTS if v != "baseline")


def test_absent_agents_never_collide():
    agents = parked_car(50.0)
    agents[:, :] = np.nan
    v = label([straight(12.0)], straight(12.0), agents)
    assert not v.collision.any()


def test_the_all_scheme_labels_every_safe_candidate_one():
    expert = straight(5.0)
    cands = [straight(12.0), straight(5.2), straight(3.0)]
    v = constraint_labels(np.asarray(cands), expert, START, EGO_SIZE, parked_car(50.0), AREA, ALL_KINDS, "all")
    assert v.labels.tolist() == [VIOLATING, SAFE, SAFE]
    baseline = constraint_labels(np.asarray(cands), expert, START, EGO_SIZE, parked_car(50.0), AREA,
                                 label_kinds("baseline"), "all")
    assert (baseline.labels == UNLABELLED).all()
