"""Two cues of the facet pipeline, on synthetic frames with known answers: the support plane
the objects stand on (not merely the largest plane), and colour edges between touching
objects of different colours (texture on one object does not split it)."""

from __future__ import annotations

import numpy as np
import pytest

from pile_task.perception.colour import colour_edges
from pile_task.perception.facets import FacetConfig, segment_scene
from pile_task.perception.support import choose_support_plane, footprint_points, support_plane_candidates
from pile_task.perception.synthetic import (
    KINECT_K,
    ROOM_FLOOR,
    ROOM_OBJECTS,
    ROOM_TABLE,
    ROOM_VIEWS,
    Box,
    Plane,
    look_at_cam2world,
    render_depth,
    table_in_room,
    top_down_camera,
)
from pile_task.sensor import apply_kinect_noise

FLOOR_Z = -0.75


def _table_over_floor():
    """A 0.5 x 0.4 m table top at z = 0 seen obliquely over a floor 0.75 m below, which fills
    most of the frame; on the table two flat lids (1.5 cm, under the 2 cm depth step) and a box."""
    shapes = [Plane((0.0, 0.0, 1.0), -FLOOR_Z), Box((0.0, 0.0, -0.025), (0.5, 0.4, 0.05))]
    shapes += [Box((-0.12, -0.08, 0.0075), (0.12, 0.10, 0.015)),
               Box((0.10, 0.05, 0.0075), (0.14, 0.09, 0.015), 0.4),
               Box((0.0, 0.12, 0.04), (0.08, 0.06, 0.08))]
    T = look_at_cam2world((0.0, -1.0, 0.55), (0.0, 0.6, -0.6), up_world=(0.0, 0.0, 1.0))
    depth, ids, _ = render_depth(shapes, KINECT_K, T)
    return depth, ids, T


def test_support_is_the_table_not_the_larger_floor():
    depth, ids, T = _table_over_floor()
    assert (ids == 0).sum() > 5 * (ids == 1).sum()  # the floor is by far the largest plane
    seg = segment_scene(depth, KINECT_K, T)
    n, d = seg.support_plane[:3], seg.support_plane[3]
    assert n[2] > 0.99 and abs(d) < 0.005  # z = 0: the table top
    for f in seg.facets:
        owners = np.bincount(ids[f.mask] + 1, minlength=6)[1:]
        assert owners[1] < 0.02 * f.mask.sum(), "a facet holds table-top pixels"
        assert owners.max() > 0.95 * f.mask.sum()  # one object per facet
    lids = {int(np.argmax(np.bincount(ids[f.mask] + 1, minlength=6)[1:])) for f in seg.facets}
    assert {2, 3, 4} <= lids  # each lid and the box top is a facet of its own


def test_largest_plane_alone_was_the_fault():
    # the same frame with a single RANSAC plane (the earlier behaviour): the floor wins and
    # the table merges with a lid, which is what the candidates fix
    depth, ids, T = _table_over_floor()
    seg = segment_scene(depth, KINECT_K, T, config=FacetConfig(support_candidates=1))
    assert seg.support_plane[3] == pytest.approx(-FLOOR_Z, abs=0.01)
    merged = [f for f in seg.facets if (ids[f.mask] == 1).sum() > 1000]
    assert merged


def test_choose_support_plane_counts_only_points_standing_off_every_plane():
    rng = np.random.default_rng(0)
    table = np.c_[rng.uniform(-0.5, 0.5, (2000, 2)), np.zeros(2000)]
    wall = np.c_[np.full(800, 0.5), rng.uniform(-0.5, 0.5, 800), rng.uniform(0.0, 0.4, 800)]
    objects = np.c_[rng.uniform(-0.3, 0.3, (600, 2)), rng.uniform(0.02, 0.2, 600)]
    pts = np.vstack([table, wall, objects])
    cands = support_plane_candidates(pts, rng, 3, 0.05, 200, 0.005, 3000)
    assert len(cands) >= 2
    plane = choose_support_plane(pts, np.array([0.0, -1.0, 1.0]), cands, 0.005, 0.03, 0.3)
    assert plane[2] > 0.99 and abs(plane[3]) < 0.005


def test_choose_support_plane_takes_the_highest_parallel_plane_with_objects_on_it():
    rng = np.random.default_rng(1)
    floor = np.c_[rng.uniform(-2, 2, (6000, 2)), np.full(6000, -0.75)]
    legs = np.c_[rng.choice([-0.4, 0.4], (400, 2)), rng.uniform(-0.75, 0.0, 400)]  # on the floor
    table = np.c_[rng.uniform(-0.5, 0.5, (1500, 2)), np.zeros(1500)]
    lid = np.c_[rng.uniform(-0.1, 0.1, (300, 2)) + [0.2, 0.2], np.full(300, 0.25)]  # a box top
    boxes = np.c_[rng.uniform(-0.3, 0.3, (500, 2)), rng.uniform(0.0, 0.25, 500)]  # on the table
    pts = np.vstack([floor, legs, table, lid, boxes])
    planes = [np.array([0.0, 0.0, 1.0, 0.75]), np.array([0.0, 0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0, -0.25])]
    cands = [(p, 0.1) for p in planes]  # the floor the largest, as RANSAC orders them
    camera = np.array([0.0, -1.0, 0.6])
    assert footprint_points(pts, planes[2], 0.005, 0.03, 0.3) == 0  # nothing stands on the lid
    assert footprint_points(pts, planes[0], 0.005, 0.03, 0.3) > 0  # the legs stand on the floor
    plane = choose_support_plane(pts, camera, cands, 0.005, 0.03, 0.3)
    np.testing.assert_allclose(plane, planes[1])
    # objects beside a plane's footprint do not stand on it
    beside = np.vstack([table, boxes[boxes[:, 2] > 0.03] + [1.5, 0.0, 0.0]])
    assert footprint_points(beside, planes[1], 0.005, 0.03, 0.3) == 0


@pytest.mark.parametrize("view", [0, 1, 2])
def test_support_is_the_table_in_a_room_not_the_carpet_below(view):
    rng = np.random.default_rng(view)
    depth, ids, rgb, T, normals = table_in_room(rng, *ROOM_VIEWS[view])
    depth = apply_kinect_noise(depth, KINECT_K, rng, normals_cam=normals @ T[:3, :3])
    assert (ids == ROOM_FLOOR).mean() > 0.5  # mostly carpet
    seg = segment_scene(depth, KINECT_K, np.eye(4), rgb=rgb)  # no pose known, as in a real frame
    plane = np.linalg.inv(T).T @ seg.support_plane  # into the world frame
    plane /= np.linalg.norm(plane[:3])
    assert plane[2] > 0.99 and abs(plane[3]) < 0.01  # z = 0: the table top
    owners = [np.bincount(ids[f.mask] + 1, minlength=10)[1:].argmax() for f in seg.facets]
    assert set(owners) <= set(ROOM_OBJECTS)  # no facet of carpet, table or legs: they are support
    assert set(ROOM_OBJECTS) <= set(owners)  # each box has a facet
    # the largest plane alone takes the carpet for the support: its relief becomes facets
    seg = segment_scene(depth, KINECT_K, np.eye(4), rgb=rgb, config=FacetConfig(support_candidates=1))
    owners = [np.bincount(ids[f.mask] + 1, minlength=10)[1:].argmax() for f in seg.facets]
    assert owners.count(ROOM_TABLE) >= 1 and owners.count(ROOM_FLOOR) >= 3


def _touching_boxes(textured: bool):
    """Two boxes of one height touching side by side (no depth step, the same normal), red
    and green; a third, blue box whose top carries fine print (short dark strokes)."""
    shapes = [Plane(), Box((-0.05, 0.0, 0.04), (0.1, 0.12, 0.08)),
              Box((0.05, 0.0, 0.04), (0.1, 0.12, 0.08)), Box((0.0, 0.2, 0.04), (0.14, 0.1, 0.08))]
    T = top_down_camera(0.9, np.deg2rad(20))
    depth, ids, _ = render_depth(shapes, KINECT_K, T)
    palette = np.array([[150, 140, 120], [200, 40, 40], [40, 170, 60], [40, 60, 200]], np.uint8)
    rgb = palette[np.maximum(ids, 0)]
    if textured:
        yy, xx = np.mgrid[: depth.shape[0], : depth.shape[1]]
        strokes = (ids == 3) & (yy % 9 < 2) & (xx % 14 < 6)  # rows of short dashes: print
        rgb[strokes] = [20, 20, 30]
    return depth, ids, rgb, T


def test_colour_edges_split_touching_objects_of_different_colours():
    depth, ids, rgb, T = _touching_boxes(textured=True)
    depth_only = segment_scene(depth, KINECT_K, T, support_plane=np.array([0, 0, 1.0, 0]))
    both = [f for f in depth_only.facets if (ids[f.mask] == 1).sum() > 300 and (ids[f.mask] == 2).sum() > 300]
    assert both, "without colour the two box tops should be one facet (else the test is moot)"
    seg = segment_scene(depth, KINECT_K, T, rgb=rgb, support_plane=np.array([0, 0, 1.0, 0]))
    for f in seg.facets:
        owners = np.bincount(ids[f.mask] + 1, minlength=5)[1:]
        assert owners.max() > 0.95 * f.mask.sum(), f"a facet spans objects: {owners}"
    def largest(facets):
        out = {}
        for f in facets:
            k = int(np.argmax(np.bincount(ids[f.mask] + 1, minlength=5)[1:]))
            out[k] = max(out.get(k, 0), int(f.mask.sum()))
        return out

    tops, ref = largest(seg.facets), largest(depth_only.facets)
    assert {1, 2, 3} <= set(tops)
    # the printed top stays whole: as large as without colour, less the print's outline
    assert tops[3] > 0.9 * ref[3]


def test_colour_edges_keep_long_outlines_and_drop_print():
    _, ids, rgb, _ = _touching_boxes(textured=True)
    e = colour_edges(rgb)
    between = (ids == 1) | (ids == 2)
    cols = np.flatnonzero(between.any(axis=0))
    assert e[between].sum() > 0.5 * between.any(axis=1).sum()  # the seam between red and green
    inner = (ids == 3)
    inner_core = inner & np.roll(inner, 5, 0) & np.roll(inner, -5, 0) & np.roll(inner, 5, 1) & np.roll(inner, -5, 1)
    assert e[inner_core].mean() < 0.02  # the dashes are not edges
    assert len(cols) > 0


@pytest.mark.parametrize("bad", [np.zeros((4, 4), np.uint8), np.zeros((4, 4, 3), np.float32), "rgb"])
def test_colour_edges_reject_bad_images(bad):
    with pytest.raises(ValueError, match="expected rgb"):
        colour_edges(bad)
