"""The road map read from a SUMO netfile: lanes with internal junction lanes, boundaries, junctions,
crossings, the links that traffic lights control, and the drivable area as one prepared shapely
geometry. Built once per net and cached.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely

from sumo_scenarios.errors import DataError, require_file

DRIVING_CLASS = "passenger"
"""The vehicle class whose lanes make up the drivable area (the ego is a car)."""


@dataclass(frozen=True)
class Lane:
    """One SUMO lane. ``shape`` is its centre line (P, 2) in the map frame."""

    id: str
    edge_id: str
    index: int
    shape: np.ndarray = field(repr=False)
    width_m: float
    speed_limit_mps: float
    allowed: frozenset[str] = field(repr=False)
    function: str  # "" for a normal lane, "internal", "crossing" or "walkingarea"
    successors: tuple[str, ...]

    @property
    def internal(self) -> bool:
        return self.function == "internal"

    @property
    def drivable(self) -> bool:
        return self.function in ("", "internal") and DRIVING_CLASS in self.allowed

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(np.diff(self.shape, axis=0), axis=1).sum())

    def boundaries(self) -> tuple[np.ndarray, np.ndarray]:
        """Left and right boundary polylines (P, 2), offset by half the width from the centre line."""
        line = shapely.LineString(self.shape)
        half = self.width_m / 2.0
        left = shapely.offset_curve(line, half, join_style="mitre", mitre_limit=2.0)
        right = shapely.offset_curve(line, -half, join_style="mitre", mitre_limit=2.0)
        return _line_coords(left), _line_coords(right)

    def polygon(self) -> shapely.Geometry:
        return shapely.buffer(shapely.LineString(self.shape), self.width_m / 2.0, cap_style="flat", join_style="mitre", mitre_limit=2.0)


@dataclass(frozen=True)
class SignalLink:
    """One connection through a junction that a traffic light controls: from the end of ``from_lane``
    (its stop line) through ``via_lane`` (the junction lane, '' when the net has none) onto
    ``to_lane``; its state is character ``link_index`` of the state of light ``tls_id``."""

    tls_id: str
    link_index: int
    from_lane: str
    via_lane: str
    to_lane: str


def _line_coords(geom) -> np.ndarray:
    if geom.geom_type == "MultiLineString":
        geom = max(geom.geoms, key=lambda g: g.length)
    return np.asarray(geom.coords, dtype=float)[:, :2]


@dataclass(frozen=True, eq=False)
class RoadMap:
    """Everything conplan reads from a netfile. ``drivable_area`` is prepared for fast point tests.

    Compared and hashed by identity: one RoadMap per net file version (``load_roadmap`` caches).
    """

    net_path: Path
    lanes: dict[str, Lane] = field(repr=False)
    junction_polygons: dict[str, shapely.Geometry] = field(repr=False)
    drivable_area: shapely.Geometry = field(repr=False)
    bounds: tuple[float, float, float, float]
    _lane_tree: shapely.STRtree = field(repr=False)
    _lane_ids: tuple[str, ...] = field(repr=False)
    signal_links: tuple[SignalLink, ...] = field(default=(), repr=False)
    """Every link a traffic light controls, ordered by light and link index."""

    @property
    def crossings(self) -> list[Lane]:
        return [lane for lane in self.lanes.values() if lane.function == "crossing"]

    def drivable_lanes(self) -> list[Lane]:
        return [lane for lane in self.lanes.values() if lane.drivable]

    def lanes_near(self, x: float, y: float, radius_m: float) -> list[Lane]:
        """Drivable lanes whose centre line comes within ``radius_m`` of (x, y)."""
        return self.lanes_near_points(np.array([[x, y]], dtype=float), radius_m)[0]

    def lanes_near_points(self, xy: np.ndarray, radius_m: float) -> list[list[Lane]]:
        """``lanes_near`` of each point (m, 2), in one query of the lane tree."""
        points, idx = self._lane_tree.query(shapely.points(np.asarray(xy, dtype=float)), predicate="dwithin",
                                            distance=radius_m)
        out: list[list[Lane]] = [[] for _ in range(len(xy))]
        for p, i in sorted(zip(points.tolist(), idx.tolist(), strict=True)):
            out[p].append(self.lanes[self._lane_ids[i]])
        return out


def _load(net_path: Path) -> RoadMap:
    import sumolib  # heavy and only needed here

    try:
        net = sumolib.net.readNet(str(net_path), withInternal=True, withPedestrianConnections=True)
    except Exception as exc:
        raise DataError(net_path, None, "a SUMO netfile (.net.xml)", f"{type(exc).__name__}: {exc}") from exc
    lanes: dict[str, Lane] = {}
    signals: list[SignalLink] = []
    for edge in net.getEdges(withInternal=True):
        function = edge.getFunction()
        for lane in edge.getLanes():
            shape = np.asarray(lane.getShape(), dtype=float)[:, :2]
            if len(shape) < 2:
                continue
            succ = []
            for con in lane.getOutgoing():
                via = con.getViaLaneID()
                succ.append(via if via else con.getToLane().getID())
                if con.getTLSID() and con.getTLLinkIndex() >= 0:
                    signals.append(SignalLink(con.getTLSID(), int(con.getTLLinkIndex()), lane.getID(), via or "",
                                              con.getToLane().getID()))
            allowed = frozenset(lane.getPermissions())
            lanes[lane.getID()] = Lane(
                id=lane.getID(),
                edge_id=edge.getID(),
                index=lane.getIndex(),
                shape=shape,
                width_m=float(lane.getWidth()),
                speed_limit_mps=float(lane.getSpeed()),
                allowed=allowed,
                function=function,
                successors=tuple(dict.fromkeys(succ)),
            )
    if not lanes:
        raise DataError(net_path, "lane", "at least one lane in the net", "none")
    junctions = {}
    for node in net.getNodes():
        shape = node.getShape()
        if shape and len(shape) >= 3:
            poly = shapely.make_valid(shapely.Polygon([p[:2] for p in shape]))
            if not poly.is_empty and poly.area > 0:
                junctions[node.getID()] = poly
    drivable = [lane for lane in lanes.values() if lane.drivable]
    pieces = [lane.polygon() for lane in drivable]
    pieces += [j for nid, j in junctions.items() if net.getNode(nid).getType() not in ("dead_end",)]
    area = shapely.union_all([shapely.make_valid(p) for p in pieces]) if pieces else shapely.Polygon()
    shapely.prepare(area)
    ids = tuple(lane.id for lane in drivable)
    tree = shapely.STRtree([shapely.LineString(lanes[i].shape) for i in ids])
    xmin, ymin, xmax, ymax = shapely.bounds(area).tolist() if not area.is_empty else (0.0, 0.0, 0.0, 0.0)
    links = tuple(sorted(dict.fromkeys(signals), key=lambda k: (k.tls_id, k.link_index, k.from_lane, k.to_lane)))
    return RoadMap(net_path, lanes, junctions, area, (xmin, ymin, xmax, ymax), tree, ids, links)


@functools.lru_cache(maxsize=16)
def _cached(resolved: str, mtime_ns: int) -> RoadMap:
    return _load(Path(resolved))


def load_roadmap(net_path: str | Path) -> RoadMap:
    """Read (once per file version) the RoadMap of a SUMO netfile."""
    path = require_file(net_path, "SUMO net (.net.xml)")
    return _cached(str(path.resolve()), path.stat().st_mtime_ns)
