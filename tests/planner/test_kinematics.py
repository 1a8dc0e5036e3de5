import math

import numpy as np
import pytest
import torch

from planner.kinematics import (
    BicycleLimits,
    bound_controls,
    rollout,
    rollout_np,
    rollout_with_controls,
    smooth_controls,
    step_floats,
    step_np,
)

DT = 0.1
LIMITS = BicycleLimits()


def test_straight_constant_speed_advances_v_t():
    out = rollout_np(np.array([1.0, 2.0, 0.0, 8.0]), np.zeros(30), np.zeros(30), DT)
    assert out.shape == (30, 4)
    np.testing.assert_allclose(out[:, 0], 1.0 + 8.0 * DT * np.arange(1, 31))
    np.testing.assert_allclose(out[:, 1], 2.0)
    np.testing.assert_allclose(out[:, 3], 8.0)


def test_constant_turn_stays_on_circle_of_radius_v_over_w():
    v, w, h0 = 5.0, 0.5, 0.3
    out = rollout_np(np.array([0.0, 0.0, h0, v]), np.zeros(60), np.full(60, w), DT)
    radius = v / w
    centre = np.array([-radius * math.sin(h0), radius * math.cos(h0)])
    dist = np.linalg.norm(out[:, :2] - centre, axis=1)
    # The midpoint rule puts the points on a circle 1e-4 larger (see the module docstring).
    np.testing.assert_allclose(dist, radius, atol=5e-3)
    np.testing.assert_allclose(out[:, 2], h0 + w * DT * np.arange(1, 61))


def test_brake_to_stop_after_two_seconds_and_ten_metres_then_stays():
    out = rollout_np(np.array([0.0, 0.0, 0.0, 10.0]), np.full(40, -5.0), np.zeros(40), DT)
    assert (out[:, 3] >= 0).all()
    assert out[19, 3] == pytest.approx(0.0, abs=1e-9)  # t = 2.0 s
    assert out[18, 3] > 0
    np.testing.assert_allclose(out[19:, 0], 10.0, atol=1e-9)
    np.testing.assert_allclose(out[19:, 3], 0.0, atol=1e-9)


def test_huge_inputs_are_bounded():
    t = 30
    out = rollout_np(np.array([0.0, 0.0, 0.0, 5.0]), np.full(t, 1e6), np.full(t, 1e6), DT)
    speed = np.concatenate([[5.0], out[:, 3]])
    assert np.all(np.diff(speed) <= LIMITS.max_accel_mps2 * DT + 1e-9)
    assert out[:, 3].max() <= LIMITS.max_speed_mps
    yaw = np.diff(np.concatenate([[0.0], out[:, 2]])) / DT
    v_mid = 0.5 * (speed[1:] + speed[:-1])
    kinematic = v_mid * math.tan(LIMITS.max_steer_rad) / LIMITS.wheelbase_m
    feasible = np.minimum(LIMITS.max_yaw_rate_radps, kinematic)
    assert np.all(yaw <= feasible + 1e-9)
    assert yaw.max() == pytest.approx(LIMITS.max_yaw_rate_radps)
    braking = rollout_np(np.array([0.0, 0.0, 0.0, 29.0]), np.full(t, -1e6), np.full(t, -1e6), DT)
    assert braking[0, 3] == pytest.approx(29.0 - LIMITS.max_decel_mps2 * DT)
    assert (braking[:, 3] >= 0).all()


def test_standing_car_cannot_turn_in_place():
    out = rollout_np(np.array([3.0, 4.0, 1.0, 0.0]), np.zeros(10), np.full(10, 0.5), DT)
    np.testing.assert_allclose(out[-1], [3.0, 4.0, 1.0, 0.0])


def test_batched_shapes_broadcast():
    state0 = torch.zeros(2, 3, 4)
    state0[..., 3] = 5.0
    accel = torch.zeros(3, 30)
    yaw = torch.zeros(1, 1, 30)
    out = rollout(state0, accel, yaw, DT)
    assert out.shape == (2, 3, 30, 4)


def test_step_np_matches_rollout_without_smoothing():
    s0 = np.array([0.0, 0.0, 0.2, 6.0])
    accel, yaw = np.array([1.0, -2.0]), np.array([0.3, -0.1])
    ref = rollout_np(s0, accel, yaw, DT, smoothing_tau_s=0.0)
    s1 = step_np(s0, accel[0], yaw[0], DT)
    s2 = step_np(s1, accel[1], yaw[1], DT)
    np.testing.assert_allclose(np.stack([s1, s2]), ref)


def test_smoothing_damps_a_step_but_reaches_it_within_0_3_s():
    u = torch.cat([torch.zeros(10), torch.ones(20)]).double()
    f = smooth_controls(u, DT)
    assert 0.3 < f[10] < 0.9
    assert f[12] >= 0.95  # 0.3 s after the step
    constant = torch.full((30,), 2.0, dtype=torch.float64)
    torch.testing.assert_close(smooth_controls(constant, DT), constant)
    assert torch.equal(smooth_controls(u, DT, 0.0), u)


def test_smoothing_matches_its_recurrence():
    rng = np.random.default_rng(0)
    u = rng.normal(size=25)
    alpha = 1.0 - math.exp(-DT / 0.2)
    ref, prev = [], u[0]
    for value in u:
        prev = prev + alpha * (value - prev)
        ref.append(prev)
    np.testing.assert_allclose(smooth_controls(torch.from_numpy(u), DT, 0.2).numpy(), ref)


def test_smoothing_started_at_the_current_control_follows_the_recurrence_from_it():
    u = torch.tensor([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]], dtype=torch.float64)
    initial = torch.tensor([0.0, 2.0], dtype=torch.float64)
    alpha = 1.0 - math.exp(-DT / 0.1)
    got = smooth_controls(u, DT, 0.1, initial)
    for row in range(2):
        prev = float(initial[row])
        for k in range(3):
            prev += alpha * (float(u[row, k]) - prev)
            assert got[row, k].item() == pytest.approx(prev)


def test_rollout_reports_the_controls_it_applied():
    state0 = torch.tensor([0.0, 0.0, 0.0, 1.0], dtype=torch.float64)
    accel = torch.full((5,), -3.0, dtype=torch.float64)
    states, applied = rollout_with_controls(state0, accel, torch.full((5,), 0.1, dtype=torch.float64), DT,
                                            smoothing_tau_s=0.0)
    # 1 m/s braked at 3 m/s^2 stops within the fourth step: the applied deceleration then ends.
    np.testing.assert_allclose(applied[:, 0].numpy(), [-3.0, -3.0, -3.0, -1.0, 0.0], atol=1e-12)
    torch.testing.assert_close(states, rollout(state0, accel, torch.full((5,), 0.1, dtype=torch.float64), DT,
                                               smoothing_tau_s=0.0))


def test_gradients_flow_to_controls():
    accel = torch.full((2, 30), 0.5, dtype=torch.float64, requires_grad=True)
    yaw = torch.full((2, 30), 0.1, dtype=torch.float64, requires_grad=True)
    state0 = torch.tensor([0.0, 0.0, 0.0, 8.0], dtype=torch.float64)
    out = rollout(state0, accel, yaw, DT)
    out[..., -1, :2].sum().backward()
    assert accel.grad is not None and torch.isfinite(accel.grad).all() and accel.grad.abs().sum() > 0
    assert yaw.grad is not None and torch.isfinite(yaw.grad).all() and yaw.grad.abs().sum() > 0


def test_bound_controls_squashes_smoothly_into_limits():
    raw = torch.tensor([-1e4, -1.0, 0.0, 0.01, 1e4], dtype=torch.float64, requires_grad=True)
    accel, yaw = bound_controls(raw, raw)
    assert accel.min() >= -LIMITS.max_decel_mps2 and accel.max() <= LIMITS.max_accel_mps2
    a = accel.detach().numpy()
    assert a[0] == pytest.approx(-LIMITS.max_decel_mps2) and a[-1] == pytest.approx(LIMITS.max_accel_mps2)
    assert a[3] == pytest.approx(0.01, rel=1e-3)  # slope 1 near zero
    assert yaw.abs().max() <= LIMITS.max_yaw_rate_radps
    (accel.sum() + yaw.sum()).backward()
    assert torch.isfinite(raw.grad).all() and raw.grad[2] > 0
    speeds = torch.tensor([0.0, 1.0, 2.0, 4.0, 20.0], dtype=torch.float64)
    _, slow = bound_controls(raw.detach(), torch.full((5,), 10.0, dtype=torch.float64), speeds, LIMITS)
    expected = np.minimum(LIMITS.max_yaw_rate_radps, speeds.numpy() * LIMITS.yaw_rate_per_speed)
    np.testing.assert_allclose(slow.numpy(), expected, atol=1e-6)


def test_limits_check_themselves():
    with pytest.raises(ValueError, match="wheelbase_m"):
        BicycleLimits(wheelbase_m=0.0)


def test_rollout_equals_repeated_steps():
    from planner.kinematics import step

    gen = torch.Generator().manual_seed(0)
    state0 = torch.tensor([[0.0, 0.0, 0.3, 5.0], [1.0, -2.0, -1.0, 0.5]], dtype=torch.float64)
    accel = torch.randn(2, 30, generator=gen, dtype=torch.float64) * 4.0
    yaw = torch.randn(2, 30, generator=gen, dtype=torch.float64)
    got = rollout(state0, accel, yaw, 0.1, smoothing_tau_s=0.0)
    state, expected = state0, []
    for k in range(30):
        state = step(state, accel[:, k], yaw[:, k], 0.1)
        expected.append(state)
    torch.testing.assert_close(got, torch.stack(expected, dim=-2), atol=1e-9, rtol=0)


def test_the_filter_built_while_planning_serves_training_too():
    from planner.kinematics import smooth_controls

    with torch.inference_mode():  # a plan builds (and caches) the filter first
        planned = smooth_controls(torch.ones(2, 17), 0.1, 0.3)
    controls = torch.ones(2, 17, requires_grad=True)
    smooth_controls(controls, 0.1, 0.3).sum().backward()
    assert controls.grad is not None
    torch.testing.assert_close(planned, torch.ones(2, 17))  # a constant passes the filter unchanged


def test_step_on_floats_is_step_on_arrays():
    # Inside the limits, past the acceleration limit, into standstill, and past the steering bound.
    for state, accel, yaw_rate in (([1.0, 2.0, 0.3, 5.0], 1.2, 0.4), ([0.0, 0.0, -3.0, 2.0], 9.0, -2.0),
                                   ([0.0, 0.0, 0.0, 0.2], -6.0, 1.0), ([5.0, -1.0, 3.1, 1.0], 0.0, 0.9)):
        np.testing.assert_allclose(step_floats(state, accel, yaw_rate, 0.1),
                                   step_np(np.array(state), accel, yaw_rate, 0.1), rtol=1e-12, atol=1e-12)
