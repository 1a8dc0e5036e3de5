"""Road maps built by code, without SUMO: small roads whose answers are obvious (tests, diagnostics).

The straight road: edge ``E0`` along +x from x=0 to x=100 with two lanes (``E0_0`` at y=-1.6,
``E0_1`` at y=+1.6, 3.2 m wide), continued straight by ``E1_0`` (x=100..200) and, from ``E0_0``, a
branch ``B_0`` that turns right to run south along x=110; a crossing over E1 at x=150. The drivable
area is the union of the lanes.

The intersection: four arms (E, N, W, S) of 150 m with two lanes per direction meeting in a 20 m
junction square, internal lanes for every straight and turning movement and a crossing on each arm
(about 100 map polylines within 60 m of an approaching car: a busy scene for the planners).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import shapely

from sumo_scenarios.roadmap import Lane, RoadMap

LANE_WIDTH_M = 3.2
SPEED_LIMIT_MPS = 13.9
STRAIGHT_ROUTE = ("E0_0", "E1_0")
"""The route along the straight road's right lane, 200 m."""
ARM_M = 150.0
JUNCTION_HALF_M = 10.0


def _lane(lane_id: str, edge: str, index: int, shape, successors=(), function: str = "") -> Lane:
    return Lane(lane_id, edge, index, np.asarray(shape, dtype=float), LANE_WIDTH_M, SPEED_LIMIT_MPS,
                frozenset({"passenger"}) if function != "crossing" else frozenset({"pedestrian"}), function,
                tuple(successors))


def _roadmap(name: str, lanes: list[Lane], extra_area=()) -> RoadMap:
    by_id = {ln.id: ln for ln in lanes}
    drivable = [ln for ln in lanes if ln.drivable]
    area = shapely.union_all([ln.polygon() for ln in drivable] + list(extra_area))
    shapely.prepare(area)
    tree = shapely.STRtree([shapely.LineString(ln.shape) for ln in drivable])
    return RoadMap(Path(name), by_id, {}, area, tuple(shapely.bounds(area).tolist()), tree,
                   tuple(ln.id for ln in drivable))


def straight_roadmap() -> RoadMap:
    """The straight road of the module docstring."""
    turn = [(100.0, -1.6)] + [(100.0 + 10.0 * np.sin(a), -11.6 + 10.0 * np.cos(a)) for a in np.linspace(0.2, np.pi / 2, 6)]
    lanes = [
        _lane("E0_0", "E0", 0, [(0.0, -1.6), (100.0, -1.6)], ("E1_0", "B_0")),
        _lane("E0_1", "E0", 1, [(0.0, 1.6), (100.0, 1.6)]),
        _lane("E1_0", "E1", 0, [(100.0, -1.6), (200.0, -1.6)]),
        _lane("B_0", "B", 0, turn + [(110.0, -80.0)]),
        _lane("X_c", ":X", 0, [(150.0, -5.0), (150.0, 5.0)], function="crossing"),
    ]
    return _roadmap("handmade.net.xml", lanes)


def intersection_roadmap() -> RoadMap:
    """The intersection of the module docstring: lanes ``<arm>in_<i>``, ``<arm>out_<i>``, junction
    lanes ``:J_<from><to><i>`` and crossings ``:C<arm>``."""
    dirs = {"E": 0.0, "N": math.pi / 2, "W": math.pi, "S": -math.pi / 2}
    rot = {k: np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]) for k, a in dirs.items()}
    ends: dict[tuple[str, str, int], np.ndarray] = {}
    for arm, r in rot.items():
        for i in range(2):
            off = (i + 0.5) * LANE_WIDTH_M  # incoming on the right-hand side, towards the junction
            ends[(arm, "in", i)] = np.array([[ARM_M, off], [JUNCTION_HALF_M, off]]) @ r.T
            ends[(arm, "out", i)] = np.array([[JUNCTION_HALF_M, -off], [ARM_M, -off]]) @ r.T
    lanes: list[Lane] = []
    for arm in dirs:
        for i in range(2):
            succ = []
            for to in dirs:
                if to == arm:
                    continue
                a, b = ends[(arm, "in", i)][-1], ends[(to, "out", i)][0]
                mid = (a + b) / 2 * 0.5  # bend the turning lanes towards the centre
                lid = f":J_{arm}{to}{i}"
                lanes.append(_lane(lid, ":J", i, [a, mid, b], [f"{to}out_{i}"], function="internal"))
                succ.append(lid)
            lanes.append(_lane(f"{arm}in_{i}", f"{arm}in", i, ends[(arm, "in", i)], succ))
            lanes.append(_lane(f"{arm}out_{i}", f"{arm}out", i, ends[(arm, "out", i)]))
        c = np.array([[JUNCTION_HALF_M + 3.0, -2 * LANE_WIDTH_M], [JUNCTION_HALF_M + 3.0, 2 * LANE_WIDTH_M]]) @ rot[arm].T
        lanes.append(_lane(f":C{arm}", f":C{arm}", 0, c, function="crossing"))
    square = shapely.box(-JUNCTION_HALF_M, -JUNCTION_HALF_M, JUNCTION_HALF_M, JUNCTION_HALF_M)
    return _roadmap("handmade-intersection.net.xml", lanes, [square])
