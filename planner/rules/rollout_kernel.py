"""The closed-loop IDM rollout of ``idm.follow_paths`` as one compiled loop (numba).

The rollout is sequential over the T steps (each step's control depends on where the last one put
the car), so numpy can only vectorise within a step, and with a handful of proposals its per-call
overhead (about 70 array operations per step) was the whole cost of a plan: 3-10 ms. Compiled, the
same formulas, in the same order, cost microseconds. What each line computes is documented in
``planner.rules.idm`` (controllers) and ``planner.kinematics`` (the bicycle step); this module only
spells them out per proposal. pdm's scoring loops live here too (its at-fault collision and
time-to-collision test, its comfort test): on 15 proposals of 30 steps numpy's per-call overhead was most of
their cost. Compiled once and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from planner.kinematics import BicycleLimits
from sumo_scenarios.geometry import hermite_to_zero

_hermite = njit(cache=True)(hermite_to_zero)
"""The lateral blend's cubic, compiled from the same source for one point at a time."""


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
def _boxes_overlap(ax, ay, ah, al, aw, bx, by, bh, bl, bw, tol) -> bool:
    """``sumo_scenarios.geometry._separating_axes_overlap`` of one pair of boxes, the same
    comparisons in the same order (the canonical, vectorised test stays there)."""
    ca, sa = math.cos(ah), math.sin(ah)
    cb, sb = math.cos(bh), math.sin(bh)
    dx, dy = bx - ax, by - ay
    hla, hwa, hlb, hwb = al / 2.0, aw / 2.0, bl / 2.0, bw / 2.0
    cos_rel = abs(ca * cb + sa * sb)
    sin_rel = abs(sa * cb - ca * sb)
    if abs(dx * ca + dy * sa) > hla + hlb * cos_rel + hwb * sin_rel + tol:
        return False
    if abs(-dx * sa + dy * ca) > hwa + hlb * sin_rel + hwb * cos_rel + tol:
        return False
    if abs(dx * cb + dy * sb) > hlb + hla * cos_rel + hwa * sin_rel + tol:
        return False
    return abs(-dx * sb + dy * cb) <= hwb + hla * sin_rel + hwa * cos_rel + tol


@njit(cache=True)
def at_fault_hits(states, shift_steps, dt_s, agent_future, agent_sizes, ego_size, tol, stopped_speed):
    """(J, N, T) whether ego state ``states[n, t]`` (N, T, 4), moved on at constant velocity
    ``shift_steps[j]`` steps, touches an agent at step ``t + shift_steps[j]`` of its future
    (A, T + K, 4) in a contact the ego causes (``pdm._at_fault_contacts``: not while standing, not
    with an agent whose centre is behind the ego's rear). A circle test first; NaN agents never touch."""
    n_j, n_n, n_t, n_a = len(shift_steps), states.shape[0], states.shape[1], agent_future.shape[0]
    ego_l, ego_w = ego_size[0], ego_size[1]
    ego_diag = math.hypot(ego_l, ego_w)
    reach2 = np.empty(n_a)
    for a in range(n_a):
        reach2[a] = ((ego_diag + math.hypot(agent_sizes[a, 0], agent_sizes[a, 1])) / 2.0) ** 2
    out = np.zeros((n_j, n_n, n_t), dtype=np.bool_)
    for j in range(n_j):
        k = shift_steps[j]
        for n in range(n_n):
            for t in range(n_t):
                ex, ey, h, v = states[n, t, 0], states[n, t, 1], states[n, t, 2], states[n, t, 3]
                if v <= stopped_speed:
                    continue
                if k > 0:
                    dist = v * float(k) * dt_s
                    ex, ey = ex + dist * math.cos(h), ey + dist * math.sin(h)
                ch, sh = math.cos(h), math.sin(h)
                for a in range(n_a):
                    bx, by = agent_future[a, t + k, 0], agent_future[a, t + k, 1]
                    dx, dy = bx - ex, by - ey
                    if not dx**2 + dy**2 <= reach2[a]:
                        continue
                    if dx * ch + dy * sh <= -ego_l / 2.0:
                        continue
                    if _boxes_overlap(ex, ey, h, ego_l, ego_w, bx, by, agent_future[a, t + k, 2],
                                      agent_sizes[a, 0], agent_sizes[a, 1], tol):
                        out[j, n, t] = True
                        break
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


@njit(cache=True)
def _central_gradient(f, s):
    """``np.gradient(f, s)`` (edge order 1): the uniform formula where every spacing is equal, as numpy
    decides, the non-uniform one otherwise."""
    p = len(f)
    out = np.empty(p)
    uniform = True
    for i in range(1, p - 1):
        uniform &= (s[i + 1] - s[i]) == (s[1] - s[0])
    if uniform:
        dx = s[1] - s[0]
        for i in range(1, p - 1):
            out[i] = (f[i + 1] - f[i - 1]) / (2.0 * dx)
    else:
        for i in range(1, p - 1):
            dx1, dx2 = s[i] - s[i - 1], s[i + 1] - s[i]
            a = -dx2 / (dx1 * (dx1 + dx2))
            b = (dx2 - dx1) / (dx1 * dx2)
            c = dx1 / (dx2 * (dx1 + dx2))
            out[i] = a * f[i - 1] + b * f[i] + c * f[i + 1]
    out[0] = (f[1] - f[0]) / (s[1] - s[0])
    out[p - 1] = (f[p - 1] - f[p - 2]) / (s[p - 1] - s[p - 2])
    return out


@njit(cache=True)
def window_profile(s, xy, route_s, route_limit, smoothing_width, curve_accel, preview_decel):
    """``idm.path_window``'s arrays at arc lengths ``s`` (P,) with the route's points there ``xy``
    (P, 2), from the route's arc lengths and speed limits: unwrapped heading, smoothed curvature and
    desired speed (P,), the same formulas in the same order (numpy's gradient, unwrap and 'same'
    convolution spelt out)."""
    p, n = len(s), len(route_s)
    heading = np.empty(p)
    for i in range(p):
        lo, hi = max(i - 1, 0), min(i + 1, p - 1)
        scale = 1.0 if hi - lo == 1 else 2.0
        heading[i] = math.atan2((xy[hi, 1] - xy[lo, 1]) / scale, (xy[hi, 0] - xy[lo, 0]) / scale)
    correction = 0.0
    raw_prev = heading[0]
    for i in range(1, p):
        raw = heading[i]
        dd = raw - raw_prev
        ddmod = (dd + math.pi) % (2.0 * math.pi) - math.pi
        if ddmod == -math.pi and dd > 0:
            ddmod = math.pi
        if abs(dd) >= math.pi:
            correction += ddmod - dd
        heading[i] = raw + correction
        raw_prev = raw
    rate = _central_gradient(heading, s)
    curvature = np.zeros(p)
    first = smoothing_width // 2
    for i in range(p):
        total = 0.0
        for m in range(i - first, i - first + smoothing_width):
            if 0 <= m < p:
                total += rate[m] * (1.0 / smoothing_width)
        curvature[i] = total
    length = route_s[n - 1]
    two_b = 2.0 * preview_decel
    reach = np.empty(p)
    for i in range(p):
        idx = min(max(np.searchsorted(route_s, min(max(s[i], 0.0), length), side="right") - 1, 0), n - 1)
        limit = 0.0 if s[i] > length else route_limit[idx]
        limit = min(limit, math.sqrt(curve_accel / max(abs(curvature[i]), 1e-9)))
        reach[i] = limit * limit + two_b * s[i]
    desired = np.empty(p)
    running = np.inf
    for i in range(p - 1, -1, -1):
        running = min(running, reach[i])
        desired[i] = math.sqrt(max(running - two_b * s[i], 0.0))
    return heading, curvature, desired


@njit(cache=True)
def reference_table(s_m, heading, curvature, desired, s0, blend_m, tangent, d0, offsets, fractions):
    """``idm._reference_table`` (N, P, 4) on a window's arc lengths, heading, curvature and desired
    speed (P,): per proposal and point the reference offset, heading, curvature and desired speed,
    the blend from the ego's offset ``d0`` with Hermite ``tangent`` over ``blend_m`` of driving."""
    n, p = len(offsets), len(s_m)
    out = np.empty((n, p, 4))
    for q in range(n):
        shift = d0 - offsets[q]
        for i in range(p):
            u = min(max((s_m[i] - s0) / blend_m, 0.0), 1.0)
            blend, d_blend, dd_blend = _hermite(u, shift, tangent)
            out[q, i, 0] = offsets[q] + blend
            out[q, i, 1] = heading[i] + math.atan(d_blend / blend_m)
            bend = dd_blend / blend_m**2 if s_m[i] - s0 < blend_m else 0.0
            out[q, i, 2] = curvature[i] + bend
            out[q, i, 3] = fractions[q] * desired[i]
    return out


@njit(cache=True)
def obstacle_frame(boxes, corners, speeds, s_m, xy, seg_dir, seg_len, heading):
    """``idm.path_obstacles`` of boxes (A, 5) with their corners (A, 4, 2) and speeds (A,) on a
    window: arc length of the centre and of the rearmost corner, lateral extent of the corners, and
    the speed along the path (oncoming agents at 0), each (A,)."""
    n_a, last = boxes.shape[0], len(s_m) - 2
    s_centre, s_rear, d_min, d_max, along = np.empty(n_a), np.empty(n_a), np.empty(n_a), np.empty(n_a), np.empty(n_a)
    for a in range(n_a):
        s_centre[a] = _project_point(boxes[a, 0], boxes[a, 1], 0, last, s_m, xy, seg_dir, seg_len)[0]
        s_rear[a], d_min[a], d_max[a] = np.inf, np.inf, -np.inf
        for c in range(4):
            s, d = _project_point(corners[a, c, 0], corners[a, c, 1], 0, last, s_m, xy, seg_dir, seg_len)
            s_rear[a], d_min[a], d_max[a] = min(s_rear[a], s), min(d_min[a], d), max(d_max[a], d)
        path_heading = np.interp(s_centre[a], s_m, heading)
        along[a] = max(speeds[a] * math.cos(_wrap(boxes[a, 2] - path_heading)), 0.0)
    return s_centre, s_rear, d_min, d_max, along
