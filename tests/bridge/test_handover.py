"""Hand-over figures on hand-built agent arrays: straight lines, so every answer is arithmetic."""

import numpy as np

from bridge.handover import HandoverTrace, handover_figures

DT = 0.1
SIZE = np.array([4.0, 2.0])


def moving(x0: float, speed: float, steps: int, y: float = 0.0) -> np.ndarray:
    t = np.arange(steps) * DT
    return np.column_stack([x0 + speed * t, np.full(steps, y), np.zeros(steps), np.full(steps, speed)])


def handover(sim: list, log: list, release: list, sim_valid=None, ends_net=None, steps: int = 80) -> HandoverTrace:
    sim, log = np.stack(sim), np.stack(log)
    n = len(sim)
    far = make_far(steps)
    return HandoverTrace(
        dt_s=DT, sim_states=sim, sim_valid=np.ones((n, steps), bool) if sim_valid is None else sim_valid,
        log_states=log, log_valid=np.ones((n, steps), bool), sizes=np.tile(SIZE, (n, 1)),
        release_step=np.array(release), candidates=np.ones(n, bool),
        route_ends_net=np.zeros(n, bool) if ends_net is None else np.array(ends_net),
        ego_boxes=far, expert_boxes=far)


def make_far(steps: int) -> np.ndarray:
    """The ego, 1 km away from everything."""
    return np.tile([0.0, 1000.0, 0.0, *SIZE], (steps, 1))


def test_a_vehicle_that_drives_ahead_of_its_log_drifts_by_the_difference():
    # Released at step 10; SUMO drives 12 m/s where the log drove 10: 10 m ahead 5 s later.
    log = moving(0.0, 10.0, 80)
    sim = log.copy()
    sim[10:] = moving(log[10, 0], 12.0, 70)
    f = handover_figures(handover([sim], [log], [10]))
    assert f["handed_over"] == 1 and f["kept_replayed"] == 0
    assert abs(f["drift_5s_m"] - 10.0) < 1e-6 and f["drift_5s_n"] == 1
    assert f["emergency_brakes"] == 0 and f["vanished"] == 0


def test_a_vehicle_removed_while_its_log_goes_on_vanished_unless_at_the_end_of_the_net():
    log = moving(0.0, 10.0, 80)
    valid = np.ones((1, 80), bool)
    valid[0, 50:] = False
    assert handover_figures(handover([log], [log], [10], sim_valid=valid))["vanished"] == 1
    f = handover_figures(handover([log], [log], [10], sim_valid=valid, ends_net=[True]))
    assert f["vanished"] == 0 and f["left_net"] == 1


def test_a_snap_at_release_is_a_pose_error_and_an_overlap_with_a_neighbour():
    # Two cars 2.5 m apart across lanes (no overlap in the log); SUMO puts the released one 2 m over.
    log_a, log_b = moving(0.0, 10.0, 80), moving(0.0, 10.0, 80, y=2.5)
    sim_a = log_a.copy()
    sim_a[10:, 1] = 2.0
    f = handover_figures(handover([sim_a, log_b], [log_a, log_b], [10, -1]))
    assert abs(f["release_pose_error_max_m"] - 2.0) < 1e-9
    assert f["release_overlaps"] == 1 and f["kept_replayed"] == 1


def test_braking_harder_than_the_limit_after_release_is_emergency_braking():
    log = moving(0.0, 10.0, 80)
    sim = log.copy()
    sim[21:, 3] = 9.0  # -10 m/s² for one step
    assert handover_figures(handover([sim], [log], [10]))["emergency_brakes"] == 1
