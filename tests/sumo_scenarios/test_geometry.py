"""Overlap and off-road on boxes placed by hand."""

import numpy as np
import pytest
import shapely

from sumo_scenarios.geometry import (
    box_corners,
    box_polygon,
    boxes_offroad,
    boxes_overlap,
    interior_grid,
    intersects_xy,
    make_boxes,
    outside_distance,
    signed_distance,
)

CAR = (4.0, 2.0)


def box(x, y, heading_deg=0.0, length=4.0, width=2.0):
    return make_boxes(x, y, np.radians(heading_deg), length, width)


def test_touching_boxes_overlap():
    assert boxes_overlap(box(0, 0), box(4.0, 0))  # front bumper on rear bumper
    assert boxes_overlap(box(0, 0), box(0, 2.0))  # side by side, sharing an edge


def test_one_centimetre_apart_does_not():
    assert not boxes_overlap(box(0, 0), box(4.01, 0))
    assert not boxes_overlap(box(0, 0), box(0, 2.01))


def test_rotated_45_degrees_corner_contact():
    # A 2 x 2 square turned 45 degrees reaches sqrt(2) from its centre along x.
    reach = np.sqrt(2.0)
    assert boxes_overlap(box(0, 0), box(2.0 + reach - 0.005, 0, 45, 2, 2))
    assert not boxes_overlap(box(0, 0), box(2.0 + reach + 0.01, 0, 45, 2, 2))


def test_axis_aligned_bounding_boxes_overlap_but_rotated_boxes_do_not():
    # Two long thin boxes crossing diagonally near, but not at, each other's ends.
    a = box(0, 0, 45, 6, 0.5)
    b = box(3.2, -0.5, -45, 6, 0.5)
    assert boxes_overlap(a, b) == box_polygon(a).intersects(box_polygon(b))


def test_vectorised_over_candidates_time_and_agents_matches_pairwise():
    rng = np.random.default_rng(0)
    cands = make_boxes(rng.uniform(-5, 5, (3, 4)), rng.uniform(-5, 5, (3, 4)), rng.uniform(-3, 3, (3, 4)), 4.0, 2.0)
    agents = make_boxes(rng.uniform(-5, 5, (4, 5)), rng.uniform(-5, 5, (4, 5)), rng.uniform(-3, 3, (4, 5)), 4.5, 1.8)
    got = boxes_overlap(cands[:, :, None, :], agents[None])  # (3, 4, 5)
    assert got.shape == (3, 4, 5)
    for n, t, m in np.ndindex(*got.shape):
        assert got[n, t, m] == box_polygon(cands[n, t]).intersects(box_polygon(agents[t, m]))


def test_nan_boxes_never_overlap():
    assert not boxes_overlap(box(0, 0), make_boxes(np.nan, np.nan, 0, 4, 2))


def test_corners_are_where_the_heading_puts_them():
    corners = box_corners(box(0, 0, 90))
    np.testing.assert_allclose(corners[0], [-1.0, 2.0], atol=1e-12)  # front-left of a car facing north


ROAD = shapely.box(-50, -3.5, 50, 3.5)
shapely.prepare(ROAD)


@pytest.mark.parametrize(("out_m", "offroad"), [(0.2, False), (0.4, True)])
def test_corner_outside_the_road(out_m, offroad):
    car = box(0, 3.5 - 1.0 + out_m)  # left edge out_m beyond the road's edge
    assert outside_distance(ROAD, box_corners(car)).max() == pytest.approx(out_m)
    assert bool(boxes_offroad(ROAD, car)) is offroad


def test_no_tolerance_flags_any_corner_past_the_edge_and_none_on_it():
    # The threshold-0 path (the containment test alone) agrees with the distances.
    rng = np.random.default_rng(1)
    cars = make_boxes(rng.uniform(-60, 60, 200), rng.uniform(-6, 6, 200), rng.uniform(-3, 3, 200), 4.0, 2.0)
    expected = (outside_distance(ROAD, box_corners(cars)) > 0.0).any(axis=-1)
    np.testing.assert_array_equal(boxes_offroad(ROAD, cars, 0.0), expected)
    assert 0 < expected.sum() < len(cars)
    assert not boxes_offroad(ROAD, box(0, 2.5), 0.0) and boxes_offroad(ROAD, box(0, 2.51), 0.0)


def test_signed_distance_is_negative_inside():
    d = signed_distance(ROAD, np.array([[0.0, 0.0], [0.0, 4.0]]))
    np.testing.assert_allclose(d, [-3.5, 0.5])


def test_the_hermite_blend_leaves_its_value_and_slope_and_ends_flat_at_zero():
    from sumo_scenarios.geometry import hermite_to_zero

    h, dh, _ = hermite_to_zero(np.array([0.0, 1.0]), 2.0, 0.5)
    np.testing.assert_allclose(h, [2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(dh, [0.5, 0.0], atol=1e-12)


def test_the_interior_grid_gives_shapelys_answer_on_borders_holes_and_far_points():
    # A 20 m square with a 4 m hole, and a thin diagonal strip apart from it.
    square = shapely.Polygon([(0, 0), (20, 0), (20, 20), (0, 20)], holes=[[(8, 8), (12, 8), (12, 12), (8, 12)]])
    strip = shapely.LineString([(30, 0), (60, 25)]).buffer(0.7)
    area = shapely.union(square, strip)
    shapely.prepare(area)
    grid = interior_grid(area)
    assert interior_grid(area) is grid and grid.inside.any()
    # Cells: an inside one, none in the hole, none across the thin strip's border.
    assert grid.certainly_inside(np.array([3.5]), np.array([3.5]))[0]
    assert not grid.certainly_inside(np.array([10.0]), np.array([10.0]))[0]
    lattice = np.arange(-3.0, 64.0, 0.25)
    x, y = (v.ravel() for v in np.meshgrid(lattice, lattice))
    x = np.concatenate([x, [0.0, 20.0, 8.0, 12.0, 1e6]])  # points on the outer border and the hole's
    y = np.concatenate([y, [5.0, 20.0, 10.0, 9.0, 0.0]])
    expected = shapely.intersects_xy(area, x, y)
    assert np.array_equal(intersects_xy(area, x, y), expected)
    assert expected[-5:-1].all() and not expected[-1]
    # Only what the grid calls inside skips the polygon test, and it is inside.
    certain = grid.certainly_inside(x, y)
    assert certain.sum() > 0.3 * expected.sum() and expected[certain].all()
