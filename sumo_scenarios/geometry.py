"""Oriented boxes, their overlap and their distance outside the drivable area.

One definition of "collides" and "off-road" for the whole project: the training labels, the
closed-loop metrics and the risk factor all call these functions.

A box array has a last axis of 5: ``[x_m, y_m, heading_rad, length_m, width_m]`` with ``x, y`` the
box centre in the map frame and the heading counter-clockwise from +x.
"""

from __future__ import annotations

import numpy as np
import shapely

# Numerical slack of the separating-axis test: boxes that touch (share an edge) count as overlapping,
# boxes a millimetre apart do not.
CONTACT_TOLERANCE_M = 1e-6
OFFROAD_THRESHOLD_M = 0.3

X, Y, HEADING, LENGTH, WIDTH = range(5)


def make_boxes(x, y, heading, length, width) -> np.ndarray:
    """Stack broadcastable arrays into a box array (..., 5)."""
    return np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (x, y, heading, length, width))), axis=-1)


def box_corners(boxes: np.ndarray) -> np.ndarray:
    """Corners (..., 4, 2) of boxes (..., 5), in the order front-left, rear-left, rear-right, front-right."""
    boxes = np.asarray(boxes, dtype=float)
    c, s = np.cos(boxes[..., HEADING]), np.sin(boxes[..., HEADING])
    hl, hw = boxes[..., LENGTH] / 2.0, boxes[..., WIDTH] / 2.0
    signs_l = np.array([1.0, -1.0, -1.0, 1.0])
    signs_w = np.array([1.0, 1.0, -1.0, -1.0])
    dl = hl[..., None] * signs_l
    dw = hw[..., None] * signs_w
    cx = boxes[..., X, None] + dl * c[..., None] - dw * s[..., None]
    cy = boxes[..., Y, None] + dl * s[..., None] + dw * c[..., None]
    return np.stack([cx, cy], axis=-1)


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether boxes ``a`` and ``b`` overlap or touch (separating-axis test), broadcast over leading axes.

    ``a`` of shape (..., 5) and ``b`` of shape (..., 5) broadcast against each other, so that candidates
    (N, T, 1, 5) against agents (1, T, M, 5) give (N, T, M). Invalid agents can be given NaN boxes:
    every comparison with NaN is False, so they never overlap. A circle test first leaves only the
    pairs whose circumscribed circles meet for the separating-axis test.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    # Radii on the boxes as given, broadcast only in the sums: (N, T, 1) and (1, T, M), not (N, T, M) twice.
    reach = np.hypot(a[..., LENGTH], a[..., WIDTH]) / 2.0 + np.hypot(b[..., LENGTH], b[..., WIDTH]) / 2.0
    near = (a[..., X] - b[..., X]) ** 2 + (a[..., Y] - b[..., Y]) ** 2 <= (reach + CONTACT_TOLERANCE_M) ** 2
    out = np.zeros(near.shape, dtype=bool)
    if near.any():
        shape = near.shape + (5,)
        out[near] = _separating_axes_overlap(np.broadcast_to(a, shape)[near], np.broadcast_to(b, shape)[near])
    return out


def _separating_axes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The separating-axis test on boxes (n, 5) paired row by row."""
    ca, sa = np.cos(a[:, HEADING]), np.sin(a[:, HEADING])
    cb, sb = np.cos(b[:, HEADING]), np.sin(b[:, HEADING])
    dx = b[:, X] - a[:, X]
    dy = b[:, Y] - a[:, Y]
    hla, hwa = a[:, LENGTH] / 2.0, a[:, WIDTH] / 2.0
    hlb, hwb = b[:, LENGTH] / 2.0, b[:, WIDTH] / 2.0
    # |cos| and |sin| of the relative heading give every cross projection of the four axes.
    cos_rel = np.abs(ca * cb + sa * sb)
    sin_rel = np.abs(sa * cb - ca * sb)
    tol = CONTACT_TOLERANCE_M
    # Axes of a: its direction (ca, sa) and its normal (-sa, ca).
    sep = np.abs(dx * ca + dy * sa) > hla + hlb * cos_rel + hwb * sin_rel + tol
    sep |= np.abs(-dx * sa + dy * ca) > hwa + hlb * sin_rel + hwb * cos_rel + tol
    # Axes of b.
    sep |= np.abs(dx * cb + dy * sb) > hlb + hla * cos_rel + hwa * sin_rel + tol
    sep |= np.abs(-dx * sb + dy * cb) > hwb + hla * sin_rel + hwa * cos_rel + tol
    return ~sep


def box_polygon(box) -> shapely.Polygon:
    """One box as a shapely polygon (for drawing and for slow reference checks)."""
    return shapely.Polygon(box_corners(np.asarray(box, dtype=float)))


def outside_distance(area, points_xy: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (..., 2) outside ``area``; 0 for points inside or on its border.

    ``area`` is a shapely geometry, ideally prepared (``shapely.prepare``): the containment test runs
    on every point, the slower distance only on the points found outside.
    """
    pts = np.asarray(points_xy, dtype=float)
    flat = pts.reshape(-1, 2)
    out = np.zeros(len(flat))
    inside = shapely.intersects_xy(area, flat[:, 0], flat[:, 1])
    idx = np.flatnonzero(~inside)
    if len(idx):
        out[idx] = shapely.distance(area, shapely.points(flat[idx]))
    return out.reshape(pts.shape[:-1])


def signed_distance(area, points_xy: np.ndarray) -> np.ndarray:
    """Signed distance (m) of points (..., 2) to the border of ``area``: positive outside, negative inside."""
    pts = np.asarray(points_xy, dtype=float)
    flat = pts.reshape(-1, 2)
    outside = outside_distance(area, flat)
    inside_idx = np.flatnonzero(outside == 0.0)
    signed = outside.copy()
    if len(inside_idx):
        signed[inside_idx] = -shapely.distance(area.boundary, shapely.points(flat[inside_idx]))
    return signed.reshape(pts.shape[:-1])


def boxes_offroad(area, boxes: np.ndarray, threshold_m: float = OFFROAD_THRESHOLD_M) -> np.ndarray:
    """Whether any corner of each box (..., 5) lies more than ``threshold_m`` outside ``area``."""
    corners = box_corners(boxes)
    if threshold_m == 0.0:
        # Any distance outside: the containment test alone says it (pdm's check, every plan).
        flat = corners.reshape(-1, 2)
        outside = ~shapely.intersects_xy(area, flat[:, 0], flat[:, 1])
        return outside.reshape(corners.shape[:-1]).any(axis=-1)
    return (outside_distance(area, corners) > threshold_m).any(axis=-1)


def hermite_to_zero(u, value, slope):
    """The cubic that leaves ``value`` with ``slope`` (per unit of u) at u = 0 and reaches 0 with slope
    0 at u = 1, at u in [0, 1]: its value and first and second derivatives in u (lateral blends back
    onto a path). The inputs broadcast."""
    h = value * (2 * u**3 - 3 * u**2 + 1) + slope * (u**3 - 2 * u**2 + u)
    dh = value * (6 * u**2 - 6 * u) + slope * (3 * u**2 - 4 * u + 1)
    ddh = value * (12 * u - 6) + slope * (6 * u - 4)
    return h, dh, ddh


def wrap_angle(angle_rad):
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2.0 * np.pi) - np.pi
