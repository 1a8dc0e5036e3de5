"""The closed-loop IDM rollout of ``idm.follow_paths`` as one compiled loop (numba).

The rollout is sequential over the T steps (each step's control depends on where the last one put
the car), so numpy can only vectorise within a step, and with a handful of proposals its per-call
overhead (about 70 array operations per step) was the whole cost of a plan: 3-10 ms. Compiled, the
same formulas, in the same order, cost microseconds. What each line computes is documented in
``planner.rules.idm`` (controllers) and ``planner.kinematics`` (the bicycle step); this module only
spells them out per proposal. pdm's scoring loops live here too (the circle broad phase of its
collision test, its comfort test): on 15 proposals of 30 steps numpy's per-call overhead was most of
their cost. Compiled once and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from planner.kinematics import BicycleLimits


def limits_array(limits: BicycleLimits) -> np.ndarray:
    """The bicycle limits the kernel reads: max decel, max accel, max speed, max yaw rate, yaw rate per speed."""
    return np.array([limits.max_decel_mps2, limits.max_accel_mps2, limits.max_speed_mps,
                     limits.max_yaw_rate_radps, limits.yaw_rate_per_speed])


@njit(cache=True)
def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _idm_interaction(v: float, gap: float, leader_speed: float, min_gap: float, headway: float,
                     sqrt_ab2: float, gap_floor: float) -> float:
    closing = v * (v - leader_speed) / sqrt_ab2
    desired_gap = min_gap + max(0.0, v * headway + closing)
    return (desired_gap / max(gap, gap_floor)) ** 2


@njit(cache=True)
def _project_point(px: float, py: float, lo: int, hi: int, s_m, xy, seg_dir, seg_len) -> tuple[float, float]:
    """Arc length and signed offset of a point on its nearest of the segments ``lo..hi`` (clipped to
    the window; the first of equally near ones)."""
    n_seg = len(s_m) - 1
    best, best_s, best_d = np.inf, 0.0, 0.0
    for j in range(lo, hi + 1):
        i = min(max(j, 0), n_seg - 1)
        rx, ry = px - xy[i, 0], py - xy[i, 1]
        dx, dy = seg_dir[i, 0], seg_dir[i, 1]
        along_raw = rx * dx + ry * dy
        along = min(max(along_raw, 0.0), seg_len[i])
        across = dx * ry - dy * rx
        dist2 = across**2 + (along_raw - along) ** 2
        if dist2 < best:
            best, best_s, best_d = dist2, s_m[i] + along, across
    return best_s, best_d


@njit(cache=True)
def _near_range(near_s: float, half: int, s0: float, spacing: float) -> tuple[int, int]:
    centre = int(np.rint((near_s - s0) / spacing))
    return centre - half, centre + half


@njit(cache=True)
def project_points(points, near_s, half, s_m, xy, seg_dir, seg_len, spacing):
    """``PathWindow.project`` of points (M, 2): on every segment when ``half`` < 0, else within
    ``half`` segments of ``near_s`` (M,)."""
    m = points.shape[0]
    s_out, d_out = np.empty(m), np.empty(m)
    for q in range(m):
        if half < 0:
            lo, hi = 0, len(s_m) - 2
        else:
            lo, hi = _near_range(near_s[q], half, s_m[0], spacing)
        s_out[q], d_out[q] = _project_point(points[q, 0], points[q, 1], lo, hi, s_m, xy, seg_dir, seg_len)
    return s_out, d_out


@njit(cache=True)
def follow_kernel(table, s_m, xy, seg_dir, seg_len, spacing, state0, s0, d0, followed, rear, leader_speed,
                  stop_s, ego_length, steps, dt, limits, idm, control, project_half):
    """States (N, T, 4) and arc lengths (N, T + 1) of N proposals (see ``idm.follow_paths``).

    ``idm``: a_max, min gap, headway, 2 sqrt(a b), gap floor, exponent, min desired speed;
    ``control``: tracking time, tracking minimum distance.
    """
    n, n_lead = state0.shape[0], rear.shape[0]
    a_max, min_gap, headway, sqrt_ab2, gap_floor, exponent, v0_min = (
        idm[0], idm[1], idm[2], idm[3], idm[4], idm[5], idm[6])
    max_decel, max_accel, max_speed, max_yaw, yaw_per_speed = limits[0], limits[1], limits[2], limits[3], limits[4]
    p_last = len(s_m) - 2
    states = np.empty((n, steps, 4))
    s_trace = np.empty((n, steps + 1))
    for p in range(n):
        x, y, h, v = state0[p, 0], state0[p, 1], state0[p, 2], state0[p, 3]
        s, d = s0[p], d0[p]
        s_trace[p, 0] = s
        for k in range(steps):
            pos = (s - s_m[0]) / spacing
            i0 = min(max(int(pos), 0), p_last)
            frac = min(max(pos - i0, 0.0), 1.0)
            ref = table[p, i0, 0] * (1.0 - frac) + table[p, i0 + 1, 0] * frac
            ref_heading = table[p, i0, 1] * (1.0 - frac) + table[p, i0 + 1, 1] * frac
            kappa = table[p, i0, 2] * (1.0 - frac) + table[p, i0 + 1, 2] * frac
            desired = table[p, i0, 3] * (1.0 - frac) + table[p, i0 + 1, 3] * frac
            dist = max(control[0] * v, control[1])
            approach = -math.atan((d - ref) / dist)
            yaw_rate = v * (kappa + 4.0 * (approach - _wrap(h - ref_heading)) / dist)
            front = s + ego_length / 2.0
            interaction = 0.0
            for j in range(n_lead):
                if followed[p, j]:
                    gap = rear[j] + leader_speed[j] * (k * dt) - front
                    interaction = max(interaction, _idm_interaction(v, gap, leader_speed[j], min_gap, headway,
                                                                    sqrt_ab2, gap_floor))
            if math.isfinite(stop_s[p]):
                interaction = max(interaction, _idm_interaction(v, stop_s[p] - front, 0.0, min_gap, headway,
                                                                sqrt_ab2, gap_floor))
            v0 = max(desired, v0_min)
            accel = a_max * (1.0 - (v / v0) ** exponent - interaction)
            # The bicycle step (planner.kinematics.step).
            a = min(max(accel, -max_decel), max_accel)
            v_next = min(max(v + a * dt, 0.0), max_speed)
            v_mid = 0.5 * (v + v_next)
            bound = min(max(abs(v_mid) * yaw_per_speed, 0.0), max_yaw)
            w = max(min(yaw_rate, bound), -bound)
            chord = h + 0.5 * w * dt
            step_m = v_mid * dt
            x, y, h, v = x + step_m * math.cos(chord), y + step_m * math.sin(chord), h + w * dt, v_next
            states[p, k, 0], states[p, k, 1], states[p, k, 2], states[p, k, 3] = x, y, h, v
            lo, hi = _near_range(s, project_half, s_m[0], spacing)
            s, d = _project_point(x, y, lo, hi, s_m, xy, seg_dir, seg_len)
            s_trace[p, k + 1] = s
    return states, s_trace


@njit(cache=True)
def circle_pairs(ego, agent_boxes, ego_diag):
    """(j, n, t, a) of the ego states (J, N, T, 4) and agent boxes (J, T, A, 5) whose circumscribed
    circles meet (``pdm._at_fault_contacts``' broad phase; NaN boxes never do)."""
    n_j, n_n, n_t = ego.shape[0], ego.shape[1], ego.shape[2]
    n_a = agent_boxes.shape[2]
    reach2 = np.empty((n_j, n_t, n_a))
    for j in range(n_j):
        for t in range(n_t):
            for a in range(n_a):
                r = (ego_diag + math.hypot(agent_boxes[j, t, a, 3], agent_boxes[j, t, a, 4])) / 2.0
                reach2[j, t, a] = r**2
    count = 0
    for pass_ in range(2):
        if pass_ == 1:
            out = np.empty((4, count), dtype=np.int64)
            count = 0
        for j in range(n_j):
            for n in range(n_n):
                for t in range(n_t):
                    ex, ey = ego[j, n, t, 0], ego[j, n, t, 1]
                    for a in range(n_a):
                        dx, dy = agent_boxes[j, t, a, 0] - ex, agent_boxes[j, t, a, 1] - ey
                        if dx**2 + dy**2 <= reach2[j, t, a]:
                            if pass_ == 1:
                                out[0, count], out[1, count], out[2, count], out[3, count] = j, n, t, a
                            count += 1
    return out


@njit(cache=True)
def comfort_flags(states, speed0, heading0, dt_s, max_accel, max_decel, max_jerk, max_yaw_rate, max_lat_accel):
    """Whether each proposal (N, T, 4) from speed ``speed0`` and heading ``heading0`` keeps its
    accelerations, jerk, yaw rate and lateral acceleration within the bounds at every step
    (``pdm.score_proposals``' comfort term: the same differences, divided by ``dt_s``, in the same order)."""
    n, steps = states.shape[0], states.shape[1]
    out = np.empty(n)
    for p in range(n):
        ok = True
        speed, heading, accel = speed0, heading0, 0.0
        for t in range(steps):
            v, h = states[p, t, 3], states[p, t, 2]
            a = (v - speed) / dt_s
            w = (h - heading) / dt_s
            ok &= a <= max_accel and a >= -max_decel and abs(w) <= max_yaw_rate and abs(v * w) <= max_lat_accel
            if t > 0:
                ok &= abs((a - accel) / dt_s) <= max_jerk
            speed, heading, accel = v, h, a
        out[p] = 1.0 if ok else 0.0
    return out
