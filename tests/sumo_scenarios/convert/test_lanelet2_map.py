import numpy as np
import pytest
import shapely

from sumo_scenarios.convert.lanelet2_map import (
    LaneletGeometry,
    build_lanelet2_net,
    check_osm,
    load_lanelets,
    plain_net,
)
from sumo_scenarios.convert.quality import centreline_agreement
from sumo_scenarios.errors import DataError
from tests.sumo_scenarios.convert.files import LANELET2_EXAMPLE_MAP, LANELET2_EXAMPLE_ORIGIN

EXAMPLE_MAP, EXAMPLE_ORIGIN = LANELET2_EXAMPLE_MAP, LANELET2_EXAMPLE_ORIGIN
needs_example = pytest.mark.skipif(not EXAMPLE_MAP.is_file(), reason="the Lanelet2 example map is not here")


def lanelet(lid: str, points, following=(), conflicting=(), width=3.0) -> LaneletGeometry:
    centre = np.asarray(points, dtype=float)
    area = shapely.buffer(shapely.LineString(centre), width / 2, cap_style="flat")
    return LaneletGeometry(lid, centre, area, width, 13.9, tuple(following), tuple(conflicting))


def crossing(reach: float = 3.0) -> list[LaneletGeometry]:
    """Two roads crossing at the origin: west->east (a_in, a_x, a_out) and south->north (b_*).
    The intersection lanelets a_x and b_x (from -reach to +reach) conflict; a_out is continued by
    a_far (a plain node). Their 3 m x 3 m overlap grown by the 1 m margin reaches 2.5 m out."""
    r = reach
    return [
        lanelet("a_in", [(-50, 0), (-r, 0)], ["a_x"]),
        lanelet("a_x", [(-r, 0), (0, 0), (r, 0)], ["a_out"], ["b_x"]),
        lanelet("a_out", [(r, 0), (50, 0)], ["a_far"]),
        lanelet("a_far", [(50, 0), (90, 0)]),
        lanelet("b_in", [(0, -50), (0, -r)], ["b_x"]),
        lanelet("b_x", [(0, -r), (0, 0), (0, r)], ["b_out"], ["a_x"]),
        lanelet("b_out", [(0, r), (0, 50)]),
    ]


def test_an_intersection_collapses_into_one_junction_with_shaped_connections():
    net = plain_net(crossing())
    edges = {e["id"]: e for e in net.edges}
    assert set(edges) == {"a_in", "a_out", "a_far", "b_in", "b_out"}  # a_x, b_x are inside the junction
    assert len(net.junctions) == 1
    (junction,) = net.junctions
    for eid in ("a_in", "b_in"):
        assert edges[eid]["to"] == junction
    for eid in ("a_out", "b_out"):
        assert edges[eid]["from"] == junction
    # a_out -> a_far meet at a plain node, not at the junction.
    assert edges["a_out"]["to"] == edges["a_far"]["from"] != junction
    cons = {(c["from"], c["to"]): c for c in net.connections}
    assert set(cons) == {("a_in", "a_out"), ("b_in", "b_out"), ("a_out", "a_far")}
    # The connection through the junction follows a_x's centre line from a_in's end to a_out's start.
    shape = np.asarray(cons[("a_in", "a_out")]["shape"])
    assert shape[0].tolist() == [-3.0, 0.0] and shape[-1].tolist() == [3.0, 0.0]
    assert np.abs(shape[:, 1]).max() < 1e-9
    assert "shape" not in cons[("a_out", "a_far")]


def test_a_lanelet_running_through_an_intersection_is_cut_at_its_border():
    net = plain_net(crossing(reach=8.0))
    edges = {e["id"]: e for e in net.edges}
    (junction,) = net.junctions
    # a_x reaches 8 m beyond the centre, the intersection 2.5 m: 5.5 m before and after stay edges.
    assert edges["a_x#0"]["to"] == junction and edges["a_x#1"]["from"] == junction
    assert edges["a_x#0"]["shape"][-1] == pytest.approx((-2.5, 0.0), abs=0.01)
    assert edges["a_x#1"]["shape"][0] == pytest.approx((2.5, 0.0), abs=0.01)
    cons = {(c["from"], c["to"]) for c in net.connections}
    assert {("a_in", "a_x#0"), ("a_x#0", "a_x#1"), ("a_x#1", "a_out")} <= cons


@pytest.mark.sumo
def test_the_crossing_converts_with_netconvert(tmp_path):
    from sumo_scenarios.netbuild import build_plain_net
    from sumo_scenarios.roadmap import load_roadmap

    net = plain_net(crossing())
    out = build_plain_net(list(net.nodes), list(net.edges), tmp_path / "x.net.xml", list(net.connections))
    rm = load_roadmap(out)
    agreement = centreline_agreement(rm, [ll.centre for ll in crossing()])
    assert agreement == 1.0


@needs_example
@pytest.mark.sumo
def test_example_map_converts_and_its_lanes_follow_the_lanelets(tmp_path):
    from sumo_scenarios.roadmap import load_roadmap

    net, lmap = build_lanelet2_net(EXAMPLE_MAP, tmp_path / "example.net.xml", origin_latlon=EXAMPLE_ORIGIN)
    lanelets, problems = lmap.lanelets, lmap.load_problems
    assert problems == ()
    roadmap = load_roadmap(net)  # netconvert accepted it and the net is in the map frame
    share = centreline_agreement(roadmap, [ll.centre for ll in lanelets])
    print(f"lanelet centre-line points within 0.5 m of a SUMO lane heading the same way: {share:.1%}")
    assert share >= 0.9
    ids = {ll.id for ll in lanelets}
    # Two-way lanelets give one edge per direction, the inverse with its centre line reversed.
    two_way = [i for i in ids if i.startswith("-")]
    assert two_way
    by_id = {ll.id: ll for ll in lanelets}
    assert np.allclose(by_id[two_way[0]].centre[::-1], by_id[two_way[0][1:]].centre)


@needs_example
def test_only_vehicle_lanelets_are_read():
    import lanelet2

    lanelets = load_lanelets(EXAMPLE_MAP, EXAMPLE_ORIGIN).lanelets
    ids = {int(ll.id.lstrip("-")) for ll in lanelets}
    lmap = lanelet2.io.load(str(EXAMPLE_MAP), lanelet2.projection.UtmProjector(lanelet2.io.Origin(*EXAMPLE_ORIGIN)))
    subtype = {ll.id: ll.attributes["subtype"] for ll in lmap.laneletLayer if "subtype" in ll.attributes}
    assert {subtype[i] for i in ids} <= {"road", "highway"}
    assert any(s == "crosswalk" for s in subtype.values())


@needs_example
def test_levelx_frame_is_utm_minus_the_given_origin():
    import lanelet2

    projector = lanelet2.projection.UtmProjector(lanelet2.io.Origin(*EXAMPLE_ORIGIN), False, False)
    utm = projector.forward(lanelet2.core.GPSPoint(*EXAMPLE_ORIGIN, 0.0))
    default = load_lanelets(EXAMPLE_MAP, EXAMPLE_ORIGIN).lanelets
    shifted = load_lanelets(EXAMPLE_MAP, EXAMPLE_ORIGIN, utm_offset_xy=(utm.x, utm.y)).lanelets
    assert np.abs(default[0].centre - shifted[0].centre).max() < 1e-3
    moved = load_lanelets(EXAMPLE_MAP, EXAMPLE_ORIGIN, utm_offset_xy=(utm.x - 100.0, utm.y)).lanelets
    assert np.allclose(moved[0].centre[:, 0] - default[0].centre[:, 0], 100.0, atol=1e-3)


OSM_HEAD = '<?xml version="1.0"?>\n<osm version="0.6">\n'
NODES = '<node id="1" lat="49.0" lon="8.4"/><node id="2" lat="49.0001" lon="8.4"/>\n'


@pytest.mark.parametrize("body, words", [
    ('<way id="5"><nd ref="1"/><nd ref="3"/></way>', ["way 5", "missing node 3"]),
    ('<way id="5"><nd ref="1"/><nd ref="2"/></way><relation id="7"><member type="way" ref="5" role="left"/>'
     '<member type="way" ref="5" role="right"/><member type="node" ref="9" role="x"/>'
     '<tag k="type" v="lanelet"/></relation>', ["relation 7", "missing node 9"]),
    ('<way id="5"><nd ref="1"/><nd ref="2"/></way><relation id="7"><member type="way" ref="5" role="left"/>'
     '<tag k="type" v="lanelet"/></relation>', ["relation 7", "'right' way member"]),
])
def test_broken_references_name_the_file_and_the_element(tmp_path, body, words):
    path = tmp_path / "broken.osm"
    path.write_text(OSM_HEAD + NODES + body + "</osm>")
    with pytest.raises(DataError) as err:
        check_osm(path)
    for word in [str(path), *words]:
        assert word in str(err.value)


def test_entity_declarations_are_refused_before_lanelet2_sees_the_file(tmp_path):
    path = tmp_path / "bomb.osm"
    path.write_text('<?xml version="1.0"?><!DOCTYPE osm [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;">]>'
                    '<osm version="0.6"><node id="1" lat="49" lon="8.4"><tag k="n" v="&b;"/></node></osm>')
    with pytest.raises(DataError, match="DTD"):
        load_lanelets(path, EXAMPLE_ORIGIN)


def test_not_an_osm_file(tmp_path):
    path = tmp_path / "other.osm"
    path.write_text("<net/>")
    with pytest.raises(DataError, match="<osm> root"):
        check_osm(path)


@needs_example
def test_what_lanelet2_still_reports_is_kept_not_fatal(tmp_path):
    text = EXAMPLE_MAP.read_text()
    # A regulatory-element member that is a way: the references resolve, lanelet2 skips the member.
    path = tmp_path / "flawed.osm"
    path.write_text(text.replace("<member type='way' ref='44584' role='right' />",
                                 "<member type='way' ref='44584' role='right' />"
                                 "<member type='way' ref='44584' role='regulatory_element' />", 1))
    lmap = load_lanelets(path, EXAMPLE_ORIGIN)
    assert lmap.load_problems and "42440" in lmap.load_problems[0]
    assert len(lmap.lanelets) == len(load_lanelets(EXAMPLE_MAP, EXAMPLE_ORIGIN).lanelets)
