"""Lanelet2 maps into SUMO nets, with conplan's own code: netconvert reads no lanelet2.

Each vehicle lanelet becomes a one-lane edge whose shape is the lanelet's centre line, and lanelet
ends become nodes. Where lanelets conflict (their areas overlap in the lanelet2 routing graph, or
their centre lines cross) the conflict areas, grown by a margin and merged, are intersections: each
collapses into ONE junction node. A lanelet is cut where it enters and leaves an intersection, its
inside part is no edge, and every path through an intersection becomes a connection whose shape is
the lanelets' centre line there, so that SUMO's internal lanes follow the map. Connections come from
the routing graph (German traffic rules for vehicles); lane widths from the left and right bounds.

A lanelet2 .osm is user input: it is parsed first with defusedxml (no DTD, no entities, so no
"billion laughs") and its references are checked before the lanelet2 C++ loader sees it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import shapely
import shapely.ops

from sumo_scenarios.convert.userxml import parse_user_xml
from sumo_scenarios.errors import DataError

NON_VEHICLE_SUBTYPES = frozenset({"crosswalk", "walkway", "stairs", "rail", "bicycle_lane"})
"""Lanelet subtypes that carry no cars, skipped even where the traffic rules would let one pass."""
NODE_MERGE_RADIUS_M = 0.5
"""Lanelet ends closer than this are one node: consecutive lanelets share their end line exactly,
while neighbouring lanes end a lane width (about 3 m) apart."""
CROSSING_END_MARGIN_M = 0.5
"""A centre-line intersection this close to an end of either lanelet is a shared end (fork, merge),
not a crossing."""
MIN_CONFLICT_AREA_M2 = 0.5
"""Overlaps smaller than this are drawing slack between neighbouring lanelets, not an intersection."""
JUNCTION_MARGIN_M = 1.0
"""How far an intersection reaches beyond its conflict areas; areas closer than twice this merge
into one intersection (the conflicts of one crossing lie within a lane width of each other)."""
MIN_EDGE_LENGTH_M = 1.0
"""A lanelet piece shorter than this between or beside intersections joins the intersection."""
MIN_LANE_WIDTH_M = 2.0
MAX_LANE_WIDTH_M = 6.0
"""Bounds on a lane's width: bounds that pinch to a point at a merge would give a zero-width lane,
and a lanelet spanning a whole plaza is no single lane."""
MAX_INTERNAL_PIECES = 12
"""Most lanelet pieces that one connection may follow through intersections (stops cycles)."""
NETCONVERT_ARGS = ("--no-turnarounds", "true", "--junctions.join", "false", "--geometry.avoid-overlap", "false")
"""Lanelet2 maps model every allowed turn, so netconvert must add none and merge no nodes; and a
two-way lanelet's two edges must both keep its centre line (netconvert would push them apart)."""


@dataclass(frozen=True)
class LaneletGeometry:
    """One vehicle lanelet in the map frame, in the direction it is driven: its centre line (P, 2),
    its area and its routing relations (edge ids of the lanelets it leads to and conflicts with).
    """

    id: str  # the lanelet id, "-id" for a two-way lanelet driven against its bounds' direction
    centre: np.ndarray = field(repr=False)
    polygon: shapely.Geometry = field(repr=False)
    width_m: float
    speed_mps: float
    following: tuple[str, ...]
    conflicting: tuple[str, ...]


@dataclass(frozen=True)
class LaneletMap:
    """The vehicle lanelets of a map, and what the lanelet2 loader reported while reading it."""

    lanelets: tuple[LaneletGeometry, ...]
    load_problems: tuple[str, ...] = ()


@dataclass(frozen=True)
class PlainNet:
    """netconvert plain-XML descriptions (see sumo_scenarios.netbuild.build_plain_net), and the
    intersection areas (one polygon per junction node id)."""

    nodes: tuple[dict, ...]
    edges: tuple[dict, ...]
    connections: tuple[dict, ...]
    junctions: dict[str, shapely.Geometry] = field(repr=False)


def check_osm(path: str | Path) -> None:
    """Parse a lanelet2 .osm safely and check that every reference in it resolves.

    Raises a DataError naming the file and the element: a DTD or entity (entity bombs), malformed
    XML, a way that references a missing node, a relation member that does not exist, or a lanelet
    without exactly one left and one right bound.
    """
    path = Path(path)
    root = parse_user_xml(path, "lanelet2 map (.osm)", "osm")
    known = {
        "node": {n.get("id") for n in root.iter("node")},
        "way": {w.get("id") for w in root.iter("way")},
        "relation": {r.get("id") for r in root.iter("relation")},
    }
    for way in root.iter("way"):
        for nd in way.iter("nd"):
            if nd.get("ref") not in known["node"]:
                raise DataError(path, f"way {way.get('id')}", "references to nodes in the file",
                                f"missing node {nd.get('ref')}")
    for rel in root.iter("relation"):
        members = rel.findall("member")
        for m in members:
            kind = m.get("type")
            if kind not in known:
                raise DataError(path, f"relation {rel.get('id')}", "members of type node, way or relation",
                                f"type {kind!r}")
            if m.get("ref") not in known[kind]:
                raise DataError(path, f"relation {rel.get('id')}", "members that exist in the file",
                                f"missing {kind} {m.get('ref')}")
        tags = {t.get("k"): t.get("v") for t in rel.iter("tag")}
        if tags.get("type") == "lanelet":
            for role in ("left", "right"):
                n = sum(1 for m in members if m.get("role") == role and m.get("type") == "way")
                if n != 1:
                    raise DataError(path, f"relation {rel.get('id')}", f"exactly one '{role}' way member",
                                    f"{n}")


def load_lanelets(osm_path: str | Path, origin_latlon: tuple[float, float],
                  utm_offset_xy: tuple[float, float] | None = None) -> LaneletMap:
    """The vehicle lanelets of a checked lanelet2 map, projected into the map frame.

    References are checked first (``check_osm``: a broken one is a DataError). What lanelet2 still
    reports while loading (a primitive it could not parse is left out of the map) is kept in
    ``load_problems`` for the conversion report: real maps often carry such flaws away from the roads.

    Without ``utm_offset_xy`` the frame is lanelet2's UTM projection centred on ``origin_latlon``
    (the Lanelet2 convention). With it, coordinates are raw UTM minus that offset: the local frame of
    the levelX datasets, whose recordingMeta gives ``xUtmOrigin, yUtmOrigin``.
    """
    import lanelet2
    from lanelet2.projection import UtmProjector

    osm_path = Path(osm_path)
    check_osm(osm_path)
    origin = lanelet2.io.Origin(float(origin_latlon[0]), float(origin_latlon[1]))
    if utm_offset_xy is None:
        projector, offset = UtmProjector(origin), np.zeros(2)
    else:
        projector, offset = UtmProjector(origin, False, False), np.asarray(utm_offset_xy, dtype=float)
    lmap, problems = lanelet2.io.loadRobust(str(osm_path), projector)
    rules = lanelet2.traffic_rules.create(lanelet2.traffic_rules.Locations.Germany,
                                          lanelet2.traffic_rules.Participants.Vehicle)
    graph = lanelet2.routing.RoutingGraph(lmap, rules)

    def xy(line) -> np.ndarray:
        return np.array([(p.x, p.y) for p in line], dtype=float).reshape(-1, 2) - offset

    vehicle = [ll for ll in lmap.laneletLayer
               if str(ll.attributes["subtype"] if "subtype" in ll.attributes else "") not in NON_VEHICLE_SUBTYPES]
    # A two-way lanelet (one_way=no) is driven in both directions: one edge each, "-id" for the inverse.
    directed = [d for ll in sorted(vehicle, key=lambda v: v.id) for d in (ll, ll.invert()) if rules.canPass(d)]
    keys = {_key(d) for d in directed}
    keys_of_id: dict[int, list[str]] = {}
    for d in directed:
        keys_of_id.setdefault(int(d.id), []).append(_key(d))
    out = []
    for d in directed:
        centre = _dedupe(xy(d.centerline))
        if len(centre) < 2:
            raise DataError(osm_path, f"lanelet {d.id}", "a centre line of positive length", "a point")
        # A two-way lanelet overlaps its own inverse all along: that is a road, not an intersection.
        conflicting = {k for c in graph.conflicting(d) if int(c.id) != int(d.id) for k in keys_of_id.get(int(c.id), ())}
        left, right = xy(d.leftBound), xy(d.rightBound)
        out.append(LaneletGeometry(
            id=_key(d),
            centre=centre,
            polygon=shapely.make_valid(shapely.Polygon(np.concatenate([left, right[::-1]]))),
            width_m=_width(centre, left, right),
            speed_mps=float(rules.speedLimit(d).speedLimitMPS),
            following=tuple(sorted(k for k in map(_key, graph.following(d)) if k in keys)),
            conflicting=tuple(sorted(conflicting)),
        ))
    if not out:
        raise DataError(osm_path, "lanelet", "at least one lanelet that vehicles may use", "none")
    # lanelet2 heads its list with "Errors ocurred while parsing ...:" and prefixes items with "- ".
    items = tuple(p.strip().removeprefix("- ") for p in problems if p.strip() and not p.strip().endswith(":"))
    return LaneletMap(tuple(out), items)


def _key(lanelet) -> str:
    """Edge id of a lanelet driven in one direction: its id, with a leading '-' when inverted."""
    return f"-{lanelet.id}" if lanelet.inverted() else str(lanelet.id)


def _dedupe(xy: np.ndarray) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-6])
    return xy[keep]


def _width(centre: np.ndarray, left: np.ndarray, right: np.ndarray) -> float:
    """Median distance between the bounds, measured from the centre line's points."""
    pts = shapely.points(centre)
    w = shapely.distance(shapely.LineString(left), pts) + shapely.distance(shapely.LineString(right), pts)
    return float(np.clip(np.median(w), MIN_LANE_WIDTH_M, MAX_LANE_WIDTH_M))


class _UnionFind:
    def __init__(self, n: int):
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def union(self, a: int, b: int) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)


def junction_areas(lanelets: list[LaneletGeometry]) -> list[shapely.Geometry]:
    """The intersections of a map: conflict areas and centre-line crossings, grown by
    ``JUNCTION_MARGIN_M`` and merged where they touch; one polygon per intersection."""
    index = {ll.id: i for i, ll in enumerate(lanelets)}
    pairs = sorted({tuple(sorted((i, index[other]))) for i, ll in enumerate(lanelets) for other in ll.conflicting})
    areas = []
    for i, j in pairs:
        overlap = shapely.intersection(lanelets[i].polygon, lanelets[j].polygon)
        if overlap.area >= MIN_CONFLICT_AREA_M2:
            areas.append(overlap)
    lines = [shapely.LineString(ll.centre) for ll in lanelets]
    ends = [shapely.MultiPoint([ll.centre[0], ll.centre[-1]]) for ll in lanelets]
    a_idx, b_idx = shapely.STRtree(lines).query(lines, predicate="intersects")
    for a, b in zip(a_idx.tolist(), b_idx.tolist(), strict=True):
        if a < b and lanelets[a].id.lstrip("-") != lanelets[b].id.lstrip("-"):
            meet = shapely.intersection(lines[a], lines[b])
            away = shapely.difference(meet, shapely.buffer(shapely.union(ends[a], ends[b]), CROSSING_END_MARGIN_M))
            if not away.is_empty:
                areas.append(away)
    if not areas:
        return []
    grown = shapely.union_all([shapely.buffer(a, JUNCTION_MARGIN_M) for a in areas])
    return list(getattr(grown, "geoms", [grown]))


@dataclass
class _Piece:
    """A stretch [s0_m, s1_m] of one lanelet's centre line: an edge, or inside an intersection."""

    lanelet: int
    s0_m: float
    s1_m: float
    junction: int | None  # node handle (first the junction areas' indices), None for an edge piece


def _cut(k: int, line: shapely.LineString, areas: list[shapely.Geometry], tree: shapely.STRtree,
         joins: _UnionFind, open_start: bool, open_end: bool) -> list[_Piece]:
    """The pieces of lanelet ``k``'s centre line, in driving order, alternating edge and junction.

    A lanelet end that nothing leads to or from (``open_start``, ``open_end``) stays an edge even
    inside an intersection, so that a dead end, or a lanelet driven only from within, keeps its lane.
    """
    inside = []
    for j in tree.query(line, predicate="intersects").tolist():
        part = shapely.intersection(line, areas[j])
        for seg in getattr(part, "geoms", [part]):
            if seg.geom_type == "LineString" and seg.length > 0:
                s = sorted(line.project(shapely.Point(c)) for c in (seg.coords[0], seg.coords[-1]))
                inside.append([s[0], s[1], j])
    inside.sort()
    length = line.length
    merged: list[list] = []
    for s0, s1, j in inside:
        # Absorb a short edge stretch before the first intersection or between two intersections.
        if merged and s0 - merged[-1][1] < MIN_EDGE_LENGTH_M:
            joins.union(merged[-1][2], j)
            merged[-1][1] = max(merged[-1][1], s1)
        else:
            merged.append([0.0 if not merged and s0 < MIN_EDGE_LENGTH_M else s0, s1, j])
    if merged and length - merged[-1][1] < MIN_EDGE_LENGTH_M:
        merged[-1][1] = length
    if open_start and open_end and len(merged) == 1 and merged[0][:2] == [0.0, length]:
        return [_Piece(k, 0.0, length, None)]
    pieces, s = [], 0.0
    for s0, s1, j in merged:
        if s0 > s:
            pieces.append(_Piece(k, s, s0, None))
        pieces.append(_Piece(k, s0, s1, j))
        s = s1
    if s < length:
        pieces.append(_Piece(k, s, length, None))
    if open_start and pieces[0].junction is not None:
        j, s1 = pieces[0].junction, pieces[0].s1_m
        pieces[:1] = [_Piece(k, 0.0, s1, None), _Piece(k, s1, s1, j)]
    if open_end and pieces[-1].junction is not None:
        j, s0 = pieces[-1].junction, pieces[-1].s0_m
        pieces[-1:] = [_Piece(k, s0, s0, j), _Piece(k, s0, length, None)]
    return pieces


def plain_net(lanelets: list[LaneletGeometry]) -> PlainNet:
    """Nodes, edges and connections of the SUMO net for a list of vehicle lanelets."""
    index = {ll.id: i for i, ll in enumerate(lanelets)}
    n = len(lanelets)
    areas = junction_areas(lanelets)
    n_areas = len(areas)
    # Node handles: 0 .. A-1 the junction areas, then A + 2 k the start and A + 2 k + 1 the end of lanelet k.
    handles = _UnionFind(n_areas + 2 * n)
    lines = [shapely.LineString(ll.centre) for ll in lanelets]
    area_tree = shapely.STRtree(areas)
    led_to = {f for ll in lanelets for f in ll.following}
    pieces = [_cut(k, lines[k], areas, area_tree, handles, ll.id not in led_to, not ll.following)
              for k, ll in enumerate(lanelets)]
    points = np.concatenate([[ll.centre[0], ll.centre[-1]] for ll in lanelets]).reshape(-1, 2)
    s_idx, t_idx = shapely.STRtree(shapely.points(points)).query(
        shapely.points(points), predicate="dwithin", distance=NODE_MERGE_RADIUS_M)
    for s, t in zip(s_idx.tolist(), t_idx.tolist(), strict=True):
        handles.union(n_areas + s, n_areas + t)
    for k, ps in enumerate(pieces):
        if ps[0].junction is not None:
            handles.union(n_areas + 2 * k, ps[0].junction)
        if ps[-1].junction is not None:
            handles.union(n_areas + 2 * k + 1, ps[-1].junction)

    def ends(k: int, i: int) -> tuple[int, int]:
        ps = pieces[k]
        start = n_areas + 2 * k if i == 0 else ps[i - 1].junction
        end = n_areas + 2 * k + 1 if i == len(ps) - 1 else ps[i + 1].junction
        return handles.find(start), handles.find(end)

    # A piece that starts and ends at the same node lies within that junction.
    for k, ps in enumerate(pieces):
        for i, p in enumerate(ps):
            if p.junction is None:
                a, b = ends(k, i)
                if a == b:
                    p.junction = a
    used = sorted({h for k, ps in enumerate(pieces) for i, p in enumerate(ps) if p.junction is None
                   for h in ends(k, i)})
    members_of: dict[int, list[int]] = {}
    for m in range(n_areas + 2 * n):
        members_of.setdefault(handles.find(m), []).append(m)
    node_id, nodes, junctions = {}, [], {}
    for h in used:
        members = members_of[h]
        own_areas = [areas[m] for m in members if m < n_areas]
        if own_areas:
            node_id[h] = f"j{len(junctions)}"
            junctions[node_id[h]] = shapely.union_all(own_areas)
            centre = junctions[node_id[h]].centroid
            x, y = centre.x, centre.y
        else:
            node_id[h] = f"n{len(nodes) - len(junctions)}"
            x, y = points[[m - n_areas for m in members]].mean(axis=0)
        nodes.append({"id": node_id[h], "x": round(float(x), 3), "y": round(float(y), 3)})

    def edge_id(k: int, i: int) -> str:
        n_edges = sum(p.junction is None for p in pieces[k])
        if n_edges == 1:
            return lanelets[k].id
        return f"{lanelets[k].id}#{sum(p.junction is None for p in pieces[k][:i])}"

    def shape(p: _Piece) -> np.ndarray:
        sub = shapely.ops.substring(lines[p.lanelet], p.s0_m, p.s1_m)
        return np.asarray(sub.coords, dtype=float).reshape(-1, 2)

    edges, connections = [], []
    for k, ll in enumerate(lanelets):
        for i, p in enumerate(pieces[k]):
            if p.junction is not None:
                continue
            a, b = ends(k, i)
            edges.append({
                "id": edge_id(k, i),
                "from": node_id[a],
                "to": node_id[b],
                "numLanes": 1,
                "speed": round(ll.speed_mps, 3),
                "width": round(ll.width_m, 3),
                "spreadType": "center",  # the shape is the lane's centre line, not its right border
                "shape": [tuple(q) for q in shape(p).round(3)],
            })
            seen: set[tuple[int, int]] = set()
            for (tk, ti), via in _paths_out(lanelets, index, pieces, k, i):
                if (tk, ti) in seen:
                    continue  # SUMO has one connection per lane pair; keep the shortest path
                seen.add((tk, ti))
                con = {"from": edge_id(k, i), "to": edge_id(tk, ti), "fromLane": 0, "toLane": 0}
                if sum(v.s1_m - v.s0_m for v in via) > 0:
                    con["shape"] = [tuple(q) for q in _dedupe(np.concatenate([shape(v) for v in via])).round(3)]
                connections.append(con)
    return PlainNet(tuple(nodes), tuple(edges), tuple(connections), junctions)


def _paths_out(lanelets, index, pieces, k: int, i: int) -> list[tuple[tuple[int, int], list[_Piece]]]:
    """(edge piece reached, junction pieces passed) for each way on from piece ``i`` of lanelet ``k``,
    fewest pieces first."""

    def after(k: int, i: int) -> list[tuple[int, int]]:
        if i + 1 < len(pieces[k]):
            return [(k, i + 1)]
        return [(index[f], 0) for f in lanelets[k].following]

    found = []
    frontier = [(nxt, []) for nxt in after(k, i)]
    while frontier:
        grown = []
        for (nk, ni), via in frontier:
            p = pieces[nk][ni]
            if p.junction is None:
                found.append(((nk, ni), via))
            elif p not in via and len(via) < MAX_INTERNAL_PIECES:
                grown += [(nxt, via + [p]) for nxt in after(nk, ni)]
        frontier = grown
    return found


def build_lanelet2_net(osm_path: str | Path, out_net: str | Path, *, origin_latlon: tuple[float, float],
                       utm_offset_xy: tuple[float, float] | None = None) -> tuple[Path, LaneletMap]:
    """Convert a lanelet2 .osm into a SUMO net; also return the lanelets it was built from."""
    from sumo_scenarios.netbuild import build_plain_net

    lmap = load_lanelets(osm_path, origin_latlon, utm_offset_xy)
    net = plain_net(list(lmap.lanelets))
    out = build_plain_net(list(net.nodes), list(net.edges), out_net, list(net.connections),
                          extra_args=NETCONVERT_ARGS)
    return out, lmap


def lanelet2_to_net(osm_path: str | Path, out_net: str | Path, *, origin_latlon: tuple[float, float],
                    utm_offset_xy: tuple[float, float] | None = None) -> Path:
    """Convert a lanelet2 .osm map into a SUMO net in the map frame (see ``load_lanelets``)."""
    return build_lanelet2_net(osm_path, out_net, origin_latlon=origin_latlon, utm_offset_xy=utm_offset_xy)[0]
