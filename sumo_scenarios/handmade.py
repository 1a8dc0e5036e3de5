"""Road maps built by code, without SUMO: small roads whose answers are obvious (tests, diagnostics).

The straight road: edge ``E0`` along +x from x=0 to x=100 with two lanes (``E0_0`` at y=-1.6,
``E0_1`` at y=+1.6, 3.2 m wide), continued straight by ``E1_0`` (x=100..200) and, from ``E0_0``, a
branch ``B_0`` that turns right to run south along x=110; a crossing over E1 at x=150. The drivable
area is the union of the lanes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import shapely

from sumo_scenarios.roadmap import Lane, RoadMap

LANE_WIDTH_M = 3.2
SPEED_LIMIT_MPS = 13.9
STRAIGHT_ROUTE = ("E0_0", "E1_0")
"""The route along the straight road's right lane, 200 m."""


def _lane(lane_id: str, edge: str, index: int, shape, successors=(), function: str = "") -> Lane:
    return Lane(lane_id, edge, index, np.asarray(shape, dtype=float), LANE_WIDTH_M, SPEED_LIMIT_MPS,
                frozenset({"passenger"}) if function != "crossing" else frozenset({"pedestrian"}), function,
                tuple(successors))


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
    by_id = {ln.id: ln for ln in lanes}
    drivable = [ln for ln in lanes if ln.drivable]
    area = shapely.union_all([ln.polygon() for ln in drivable])
    shapely.prepare(area)
    ids = tuple(ln.id for ln in drivable)
    tree = shapely.STRtree([shapely.LineString(ln.shape) for ln in drivable])
    return RoadMap(Path("handmade.net.xml"), by_id, {}, area, tuple(shapely.bounds(area).tolist()), tree, ids)
