"""Oriented boxes, their overlap and their distance outside the drivable area.

One definition of "collides" and "off-road" for the whole project: the training labels, the
closed-loop metrics and the risk factor all call these functions.

A box array has a last axis of 5: ``[x_m, y_m, heading_rad, length_m, width_m]`` with ``x, y`` the
box centre in the map frame and the heading counter-clockwise from +x.
"""

from __future__ import annotations

from dataclasses import dataclass, field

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


INTERIOR_CELL_M = 1.0
INTERIOR_MAX_CELLS = 1_000_000
"""The interior grid's cells: 1 m, coarser where a map's bounding box would need more cells."""
_INTERIOR_GRIDS: dict[int, tuple[object, InteriorGrid]] = {}
_INTERIOR_CACHE = 32


@dataclass(frozen=True)
class InteriorGrid:
    """The cells of a square grid over an area's bounding box that lie wholly inside the area.

    A cell that no piece of the area's border enters lies wholly inside or wholly outside, and its
    centre tells which. A point in an inside cell is inside for sure, with no polygon test: on a
    road map nearly every ego corner is, and the exact test is left to the few near the border.
    """

    x0_m: float
    y0_m: float
    cell_m: float
    inside: np.ndarray = field(repr=False)  # (nx, ny) bool

    @staticmethod
    def of(area) -> InteriorGrid:
        xmin, ymin, xmax, ymax = shapely.bounds(area)
        cell = max(INTERIOR_CELL_M, float(np.sqrt((xmax - xmin) * (ymax - ymin) / INTERIOR_MAX_CELLS)))
        nx, ny = int((xmax - xmin) // cell) + 1, int((ymax - ymin) // cell) + 1
        # The border, cut into pieces shorter than half a cell: each piece's bounding box (with a
        # margin for rounding) meets at most 2 x 2 cells, and every cell it meets is marked.
        parts = shapely.get_parts(shapely.segmentize(shapely.boundary(area), cell / 2.0))
        xy, part = shapely.get_coordinates(parts, return_index=True)
        same = part[1:] == part[:-1]
        a, b = xy[:-1][same], xy[1:][same]
        border = np.zeros((nx, ny), dtype=bool)
        eps = 1e-6
        lo = np.floor((np.minimum(a, b) - eps - [xmin, ymin]) / cell).astype(int)
        hi = np.floor((np.maximum(a, b) + eps - [xmin, ymin]) / cell).astype(int)
        for ix in (lo[:, 0], hi[:, 0]):
            for iy in (lo[:, 1], hi[:, 1]):
                ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
                border[ix[ok], iy[ok]] = True
        cx, cy = np.meshgrid(xmin + (np.arange(nx) + 0.5) * cell, ymin + (np.arange(ny) + 0.5) * cell, indexing="ij")
        inside = ~border & shapely.intersects_xy(area, cx, cy)
        return InteriorGrid(float(xmin), float(ymin), cell, inside)

    def certainly_inside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Whether each point lies in an inside cell (False says nothing)."""
        fx = (x - self.x0_m) / self.cell_m
        fy = (y - self.y0_m) / self.cell_m
        nx, ny = self.inside.shape
        ok = (fx >= 0) & (fx < nx) & (fy >= 0) & (fy < ny)
        # Truncation is the floor for the non-negative indices that count.
        cell = np.where(ok, fx, 0.0).astype(np.intp) * ny + np.where(ok, fy, 0.0).astype(np.intp)
        return self.inside.ravel()[cell] & ok


def interior_grid(area) -> InteriorGrid:
    """The InteriorGrid of ``area``, built on first use and kept while the area is in use (by identity)."""
    key = id(area)
    hit = _INTERIOR_GRIDS.get(key)
    if hit is not None and hit[0] is area:
        return hit[1]
    grid = InteriorGrid.of(area)
    if len(_INTERIOR_GRIDS) >= _INTERIOR_CACHE:
        _INTERIOR_GRIDS.pop(next(iter(_INTERIOR_GRIDS)))
    _INTERIOR_GRIDS[key] = (area, grid)
    return grid


def intersects_xy(area, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``shapely.intersects_xy(area, x, y)`` (inside or on the border), the same answer, with the
    polygon test only for the points outside the area's interior grid cells."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    out = interior_grid(area).certainly_inside(x, y)
    rest = np.flatnonzero(~out.ravel())
    if len(rest):
        out.ravel()[rest] = shapely.intersects_xy(area, x.ravel()[rest], y.ravel()[rest])
    return out


def outside_distance(area, points_xy: np.ndarray) -> np.ndarray:
    """Distance (m) of each point (..., 2) outside ``area``; 0 for points inside or on its border.

    ``area`` is a shapely geometry, ideally prepared (``shapely.prepare``): the containment test runs
    on every point, the slower distance only on the points found outside.
    """
    pts = np.asarray(points_xy, dtype=float)
    flat = pts.reshape(-1, 2)
    out = np.zeros(len(flat))
    inside = intersects_xy(area, flat[:, 0], flat[:, 1])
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
        outside = ~intersects_xy(area, flat[:, 0], flat[:, 1])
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
