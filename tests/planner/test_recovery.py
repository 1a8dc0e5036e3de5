import math

import numpy as np
import pytest

from planner.recovery import (
    RecoveryConfig,
    draw_perturbation,
    perturb_history,
    perturb_speed_history,
    recovery_future,
    speed_recovery_future,
)
from tests.planner.scenes import constant_history

DT = 0.1


def logged_future(speed=10.0, steps=30):
    """The ego's logged future (T, 4) along +x from (20, -1.6), after constant_history's last state."""
    t = DT * np.arange(1, steps + 1)
    return np.stack([20.0 + speed * t, np.full(steps, -1.6), np.zeros(steps), np.full(steps, speed)], axis=1)


def test_a_bent_history_ends_at_the_perturbed_pose_and_starts_where_it_did():
    hist = constant_history(20.0, -1.6, 0.0, 10.0)
    bent = perturb_history(hist, 1.0, math.radians(10.0))
    np.testing.assert_allclose(bent[-1], [20.0, -0.6, math.radians(10.0), 10.0], atol=1e-12)
    np.testing.assert_allclose(bent[0], hist[0], atol=1e-12)
    assert (np.abs(np.diff(bent[:, 2])) < math.radians(3.0)).all()  # the bend grows smoothly


@pytest.mark.parametrize(("offset", "rotation"), [(1.0, 0.0), (-1.0, 0.0), (0.0, math.radians(10)), (0.5, -0.1)])
def test_the_way_back_starts_at_the_perturbation_and_is_on_the_log_after_return_s(offset, rotation):
    now = np.array([20.0, -1.6, 0.0, 10.0])
    fut = logged_future()
    back = recovery_future(fut, now, offset, rotation, 2.0, DT)
    # Its first step continues from the perturbed pose: offset plus the slope v tan(rotation) dt.
    assert back[0, 1] - (-1.6) == pytest.approx(offset + 10.0 * math.tan(rotation) * DT, abs=0.08)
    np.testing.assert_allclose(back[20:], fut[20:], atol=1e-9)  # from 2 s on, the logged path
    assert np.abs(np.diff(back[:, 2])).max() < 0.1  # headings change smoothly
    np.testing.assert_allclose(back[:, 3], fut[:, 3])  # at the logged speeds


def test_perturbations_are_drawn_within_their_bounds():
    cfg = RecoveryConfig(max_offset_m=0.5, max_rotation_rad=0.1)
    rng = np.random.default_rng(0)
    draws = np.array([draw_perturbation(cfg, rng) for _ in range(200)])
    assert np.abs(draws[:, 0]).max() <= 0.5 and np.abs(draws[:, 1]).max() <= 0.1
    assert np.abs(draws[:, 0]).max() > 0.4
    with pytest.raises(ValueError):
        RecoveryConfig(fraction=1.5)


@pytest.mark.parametrize("change", [-3.0, 2.0])
def test_a_speed_perturbed_car_returns_to_the_logged_speed_along_the_logged_path(change):
    hist = constant_history(20.0, -1.6, 0.0, 10.0)
    fast = perturb_speed_history(hist, change, DT)
    assert fast[-1, 3] == pytest.approx(10.0 + change) and fast[0, 3] == pytest.approx(10.0)
    np.testing.assert_allclose(fast[-1, :3], hist[-1, :3])
    # Positions match the speeds: each step is the mean speed times dt.
    np.testing.assert_allclose(np.diff(fast[:, 0]), 0.5 * (fast[1:, 3] + fast[:-1, 3]) * DT, atol=1e-12)
    back = speed_recovery_future(logged_future(), hist[-1], change, 2.0, DT)
    assert back[0, 3] == pytest.approx(10.0 + change, abs=0.1)
    np.testing.assert_allclose(back[20:, 3], 10.0)
    np.testing.assert_allclose(back[:, 1:3], logged_future()[:, 1:3])  # along the logged path
    np.testing.assert_allclose(np.diff(back[:, 0]), 0.5 * (back[1:, 3] + back[:-1, 3]) * DT, atol=1e-9)


@pytest.mark.parametrize("change", [-3.0, 2.0])
def test_with_catch_up_a_speed_perturbed_car_is_back_on_the_logged_positions_after_the_catch_up_time(change):
    hist = constant_history(20.0, -1.6, 0.0, 10.0)
    logged = logged_future()
    keep = speed_recovery_future(logged, hist[-1], change, 2.0, DT)
    back = speed_recovery_future(logged, hist[-1], change, 2.0, DT, catch_up_s=2.0)
    assert back[0, 3] == pytest.approx(10.0 + change, abs=0.15)  # no jump in acceleration at the start
    np.testing.assert_allclose(back[20:, 3], 10.0)
    np.testing.assert_allclose(back[19:, :3], logged[19:, :3], atol=0.02)  # the distance is made up
    # Without it the car stays about change x 1 s (half the return time) behind or ahead of its log.
    assert keep[-1, 0] - logged[-1, 0] == pytest.approx(change * 1.0, rel=0.1)
    assert (back[:, 3] > 10.0).any() if change < 0 else (back[:, 3] < 10.0).any()  # it caught up
    np.testing.assert_allclose(np.diff(back[:, 0]), 0.5 * (back[1:, 3] + back[:-1, 3]) * DT, atol=1e-9)
    peak = np.abs(np.diff(np.concatenate([[10.0 + change], back[:, 3]]))).max() / DT
    assert peak < abs(change) * 3.94 / 2.0 + 0.05  # the polynomial's peak acceleration


@pytest.mark.parametrize("change", [-3.0, 1.5])
def test_with_a_speed_ramp_the_perturbed_car_brakes_or_accelerates_harder_than_its_log_now(change):
    from planner.vectorize import current_controls

    hist = constant_history(20.0, -1.6, 0.0, 10.0)  # the log holds its speed
    smooth = perturb_speed_history(hist, change, DT)
    ramp = perturb_speed_history(hist, change, DT, ramp_s=0.5)
    assert ramp[-1, 3] == pytest.approx(10.0 + change) and ramp[-6, 3] == pytest.approx(10.0)
    np.testing.assert_allclose(ramp[:-6, 3], 10.0)
    np.testing.assert_allclose(np.diff(ramp[-6:, 3]) / DT, change / 0.5)  # change / ramp, over the last 0.5 s
    np.testing.assert_allclose(ramp[-1, :3], hist[-1, :3])
    np.testing.assert_allclose(np.diff(ramp[:, 0]), 0.5 * (ramp[1:, 3] + ramp[:-1, 3]) * DT, atol=1e-12)
    # What the planner reads as the ego's acceleration now: the smooth growth's flattening end leaves
    # about half the change per second (of a 1-s history), the ramp twice it.
    valid = np.ones(len(hist), dtype=bool)
    assert abs(current_controls(smooth, valid, DT)[0]) < 0.6 * abs(change)
    assert current_controls(ramp, valid, DT)[0] == pytest.approx(change / 0.5, rel=1e-6)


@pytest.mark.parametrize("name", ["speed_catch_up_s", "speed_ramp_s"])
def test_catch_up_and_ramp_leave_the_cache_key_of_the_runs_before_them(name):
    from dataclasses import replace

    from planner.dataset import DataConfig, hashed_config

    config = DataConfig()
    assert name not in hashed_config(config)["recovery"]
    on = replace(config, recovery=replace(config.recovery, **{name: 1.0}))
    assert hashed_config(on)["recovery"][name] == 1.0


def test_the_speed_change_is_drawn_only_when_it_is_on():
    off, on = RecoveryConfig(max_speed_change_mps=0.0), RecoveryConfig(max_speed_change_mps=2.0)
    a = [draw_perturbation(off, np.random.default_rng(1)) for _ in range(3)]
    rng = np.random.default_rng(1)
    b = [draw_perturbation(off, rng) for _ in range(2)]
    assert a[0] == b[0] and a[0][2] == 0.0
    assert abs(draw_perturbation(on, np.random.default_rng(1))[2]) <= 2.0
