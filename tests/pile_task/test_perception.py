"""Facet detection and Table I features on closed-form synthetic depth images."""

from __future__ import annotations

import numpy as np
import pytest

from pile_task.perception import (
    FacetConfig,
    detect_facets,
    facet_features,
    move_match,
    scene_points_from_depth,
    segment_scene,
)
from pile_task.perception.draw import draw_figure3, draw_figure4
from pile_task.perception.synthetic import (
    KINECT_K,
    Box,
    Cylinder,
    Plane,
    render_depth,
    top_down_camera,
)
from pile_task.sensor import apply_kinect_noise
from pile_task.types import FEATURE_NAMES, N_FEATURES, Facet

K = KINECT_K
TABLE = np.array([0.0, 0.0, 1.0, 0.0])
BASE = np.array([0.0, -0.6, 0.0])


def angle_deg(a, b, unsigned=False):
    c = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    if unsigned:
        c = abs(c)
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


def top_facet(facets, z_top):
    """The facet whose COG is nearest to height ``z_top`` and that faces up."""
    cand = [f for f in facets if f.normal[2] > 0.9]
    return min(cand, key=lambda f: abs(f.cog[2] - z_top))


def render(shapes, tilt_deg=0.0, height=1.0):
    T = top_down_camera(height, np.deg2rad(tilt_deg))
    depth, ids, normals = render_depth(shapes, K, T)
    return depth, ids, T


@pytest.mark.parametrize("given_plane", [True, False])
def test_table_only_gives_no_facets(given_plane):
    depth, _, T = render([Plane()], tilt_deg=20)
    facets = detect_facets(depth, K, T, support_plane=TABLE if given_plane else None)
    assert facets == []


@pytest.mark.parametrize("tilt_deg", [0.0, 25.0])
@pytest.mark.parametrize("given_plane", [True, False])
def test_box_top_facet(tilt_deg, given_plane):
    yaw = 0.4
    box = Box((0.05, 0.02, 0.04), (0.12, 0.07, 0.08), yaw)
    depth, ids, T = render([Plane(), box], tilt_deg)
    facets = detect_facets(depth, K, T, support_plane=TABLE if given_plane else None)
    assert 1 <= len(facets) <= 3  # the top, and the sides the camera sees
    f = top_facet(facets, 0.08)
    assert angle_deg(f.normal, [0, 0, 1]) < 2.0
    assert np.linalg.norm(f.cog - [0.05, 0.02, 0.08]) < 0.005
    x_box = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    y_box = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    assert angle_deg(f.axes[0], x_box, unsigned=True) < 3.0
    assert angle_deg(f.axes[1], y_box, unsigned=True) < 3.0
    assert abs(f.lengths[0] - 0.12) < 0.01
    assert abs(f.lengths[1] - 0.07) < 0.01
    # every facet lies on the box, none on the table
    for g in facets:
        assert np.all(ids[g.mask] == 1)
        assert np.allclose(np.linalg.norm(g.axes, axis=1), 1.0)
        assert abs(g.axes[0] @ g.axes[1]) < 1e-9 and abs(g.axes[0] @ g.normal) < 1e-9


def test_visible_side_of_box_is_its_own_facet():
    yaw = 0.3
    box = Box((0.05, 0.0, 0.04), (0.10, 0.06, 0.08), yaw)
    depth, ids, T = render([Plane(), box], tilt_deg=25)
    facets = detect_facets(depth, K, T, support_plane=TABLE)
    n_true = np.array([np.sin(yaw), -np.cos(yaw), 0.0])  # the -y face, toward the camera
    # the camera also sees a sliver of the -x face at a steep angle
    side = [f for f in facets if abs(f.normal[2]) < 0.2 and angle_deg(f.normal, n_true) < 30]
    assert len(side) == 1
    assert np.mean(ids[side[0].mask] == 1) == 1.0
    assert angle_deg(side[0].normal, n_true) < 2.0
    centre = np.array([0.05, 0.0, 0.04]) + 0.03 * n_true
    assert np.linalg.norm(side[0].cog[:2] - centre[:2]) < 0.005
    # the lowest 1 cm is removed with the table, and pixels crowd toward the camera
    assert 0.04 < side[0].cog[2] < 0.055
    assert abs(side[0].lengths[0] - 0.10) < 0.01


def test_lying_cylinder_is_one_facet_along_its_axis():
    yaw = 0.5
    cyl = Cylinder((0.0, 0.0, 0.04), 0.04, 0.2, yaw)
    depth, ids, T = render([Plane(), cyl], tilt_deg=25)
    facets = detect_facets(depth, K, T, support_plane=TABLE)
    assert len(facets) == 1
    f = facets[0]
    assert np.all(ids[f.mask] == 1)
    assert angle_deg(f.axes[0], cyl.axis(), unsigned=True) < 3.0
    assert abs(f.lengths[0] - 0.2) < 0.01
    # across the axis: at most the diameter (2 r = 8 cm); the steep rim, far from the
    # facet's mean plane, is left out
    assert 0.05 < f.lengths[1] < 0.085
    # on the axis line in plan view (the curved facet's COG lies below its surface)
    assert np.linalg.norm(np.cross(f.cog[:2], cyl.axis()[:2])) < 0.02
    assert f.normal[2] > 0.8


@pytest.mark.parametrize("noise", [False, True])
def test_a_thin_dowel_is_a_facet_of_its_own(noise):
    """A 1.5 cm dowel: its normals turn too fast for the colour regions (all slivers); the
    residual regions make it a facet (without them a thin branch in simulation mostly had no
    facet at all)."""
    import dataclasses

    cyl = Cylinder((0.0, 0.0, 0.0075), 0.0075, 0.2, 0.4)
    depth, ids, T = render([Plane(), cyl], tilt_deg=30)
    if noise:
        depth = apply_kinect_noise(depth, K, np.random.default_rng(0))
    facets = detect_facets(depth, K, T, support_plane=TABLE)
    on = [f for f in facets if np.mean(ids[f.mask] == 1) > 0.9]
    assert len(on) >= 1
    assert max(int(np.count_nonzero(f.mask)) for f in on) > 0.5 * np.count_nonzero(ids == 1)
    assert max(f.lengths[0] for f in on) > 0.1
    off = detect_facets(depth, K, T, support_plane=TABLE,
                        config=dataclasses.replace(FacetConfig(), residual_min_pixels=0))
    covered_off = sum(int(np.count_nonzero(f.mask & (ids == 1))) for f in off)
    covered_on = sum(int(np.count_nonzero(f.mask & (ids == 1))) for f in facets)
    assert covered_on > covered_off


def test_two_touching_boxes_of_different_heights():
    low = Box((0.0, 0.0, 0.03), (0.10, 0.08, 0.06))
    high = Box((0.10, 0.01, 0.06), (0.10, 0.06, 0.12))
    depth, ids, T = render([Plane(), low, high], tilt_deg=0)
    facets = detect_facets(depth, K, T, support_plane=TABLE)
    f_low, f_high = top_facet(facets, 0.06), top_facet(facets, 0.12)
    assert f_low is not f_high
    assert np.all(ids[f_low.mask] == 1) and np.all(ids[f_high.mask] == 2)
    for f, (cx, cy, cz), (L, Wd) in [
        (f_low, (0.0, 0.0, 0.06), (0.10, 0.08)),
        (f_high, (0.10, 0.01, 0.12), (0.10, 0.06)),
    ]:
        assert angle_deg(f.normal, [0, 0, 1]) < 2.0
        assert np.linalg.norm(f.cog - [cx, cy, cz]) < 0.005
        assert abs(f.lengths[0] - L) < 0.01 and abs(f.lengths[1] - Wd) < 0.01
    assert angle_deg(f_high.axes[0], [1, 0, 0], unsigned=True) < 3.0


def test_missing_depth_never_inside_a_facet():
    shapes = [Plane(), Box((0.0, 0.0, 0.04), (0.12, 0.08, 0.08), 0.2),
              Cylinder((-0.15, 0.05, 0.03), 0.03, 0.15, 1.0)]
    depth, ids, T = render(shapes, tilt_deg=20)
    rng = np.random.default_rng(3)
    noisy = apply_kinect_noise(depth, K, rng)
    holes = rng.random(depth.shape) < 0.03
    noisy[holes] = 0.0
    noisy[200:210, 300:340] = np.nan
    facets = detect_facets(noisy, K, T, support_plane=TABLE)
    assert len(facets) >= 2
    missing = ~(np.nan_to_num(noisy) > 0)
    for f in facets:
        assert not np.any(f.mask & missing)
        assert np.all(np.isfinite(f.points_world))


def test_noisy_box_top_still_accurate():
    box = Box((0.0, 0.05, 0.05), (0.12, 0.08, 0.10), 0.0)
    depth, _, T = render([Plane(), box], tilt_deg=20)
    noisy = apply_kinect_noise(depth, K, np.random.default_rng(0))
    f = top_facet(detect_facets(noisy, K, T), 0.10)
    assert angle_deg(f.normal, [0, 0, 1]) < 2.0
    assert np.linalg.norm(f.cog - [0.0, 0.05, 0.10]) < 0.005
    assert abs(f.lengths[0] - 0.12) < 0.01 and abs(f.lengths[1] - 0.08) < 0.01


def test_detection_is_deterministic_and_keeps_frame_id():
    depth, _, T = render([Plane(), Box((0.0, 0.0, 0.04), (0.1, 0.06, 0.08))], tilt_deg=15)
    a = detect_facets(depth, K, T, frame_id=7)
    b = detect_facets(depth, K, T, frame_id=7)
    assert len(a) == len(b) > 0
    for fa, fb in zip(a, b, strict=True):
        assert np.array_equal(fa.mask, fb.mask) and np.allclose(fa.cog, fb.cog)
        assert fa.frame_id == 7
    assert [f.index for f in a] == list(range(len(a)))


def test_segmentation_intermediates_and_support_plane():
    depth, _, T = render([Plane(), Box((0.0, 0.0, 0.04), (0.1, 0.06, 0.08))], tilt_deg=15)
    seg = segment_scene(depth, K, T)  # RANSAC
    n, d = seg.support_plane[:3], seg.support_plane[3]
    assert angle_deg(n, [0, 0, 1]) < 0.5 and abs(d) < 0.002
    assert seg.support_mask.mean() > 0.8
    h, w = depth.shape[0] // 2, depth.shape[1] // 2
    assert seg.normals_cam.shape == (h, w, 3) and seg.normals_image.dtype == np.uint8
    assert seg.labels.max() == len(seg.facets)


@pytest.mark.parametrize(
    "args, match",
    [
        (dict(depth_m=np.zeros((480, 640, 1), np.float32)), "2-D"),
        (dict(depth_m=np.ones((480, 640), np.uint16)), "float32 or float64"),
        (dict(depth_m=np.zeros((480, 640), np.float32)), "all missing"),
        (dict(depth_m=np.full((480, 640), np.nan, np.float32)), "all missing"),
        (dict(depth_m=np.full((480, 640), 1000.0, np.float32)), "millimetres"),
        (dict(K=np.array([[525, 0, 320], [0, 525, 240], [0, 0, 1]], complex)), "real numeric"),
        (dict(cam2world=np.eye(4, dtype=complex)), "real numeric"),
        (dict(K=np.eye(4)), r"\(3, 3\)"),
        (dict(K=np.array([[525, 0, np.nan], [0, 525, 240], [0, 0, 1.0]])), "finite K"),
        (dict(K=np.array([[1e-300, 0, 320], [0, 1e-300, 240], [0, 0, 1.0]])), "at least 1e-6 px"),
        (dict(cam2world=np.eye(3)), r"\(4, 4\)"),
        (dict(cam2world=np.diag([2.0, 1, 1, 1])), "rigid"),
        (dict(cam2world=np.diag([1.0, 1, -1, 1])), "rigid"),
        (dict(rgb=np.zeros((10, 10, 3), np.uint8)), "rgb"),
        (dict(support_plane=np.array([0.0, 0, 0, 0])), "non-zero normal"),
        (dict(support_plane=np.array([0.0, 0, 1])), r"\(4,\)"),
        (dict(frame_id="x"), "frame_id an integer"),
        (dict(frame_id=None), "frame_id an integer"),
    ],
)
def test_bad_inputs_raise(args, match):
    depth, _, T = render([Plane(), Box((0.0, 0.0, 0.04), (0.1, 0.06, 0.08))])
    kw = dict(depth_m=depth, K=K, cam2world=T) | args
    with pytest.raises(ValueError, match=match):
        detect_facets(**kw)


def test_a_frame_in_millimetres_is_refused_and_the_same_frame_in_metres_is_not():
    depth, _, T = render([Plane(), Box((0.0, 0.0, 0.04), (0.1, 0.06, 0.08))])
    assert len(detect_facets(depth, K, T)) >= 1
    with pytest.raises(ValueError, match="millimetres"):
        detect_facets(depth * 1000.0, K, T)


# ---------------------------------------------------------------------------- features


def hand_facet(cog=(0.0, 0.0, 0.05), lengths=(0.10, 0.06), n_points=400, frame_id=0):
    """A flat horizontal facet on a regular grid, axes along world x and y."""
    L, W = lengths
    u, v = np.meshgrid(np.linspace(-L / 2, L / 2, 20), np.linspace(-W / 2, W / 2, n_points // 20))
    pts = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], 1) + np.asarray(cog)
    return Facet(
        mask=np.zeros((4, 4), bool),
        points_world=pts,
        cog=np.asarray(cog, float),
        axes=np.array([[1.0, 0, 0], [0, 1.0, 0]]),
        lengths=np.asarray(lengths, float),
        normal=np.array([0, 0, 1.0]),
        frame_id=frame_id,
    )


def test_free_space_counts_hand_computed():
    f = hand_facet()  # ends at x = +-0.05 (p), y = +-0.03 (s), height 0.05
    pts = np.array(
        [
            [0.06, 0.0, 0.05],  # p_pos cylinder 0 (centre x = 0.06)
            [0.063, 0.002, 0.04],  # p_pos 0 again: 3.6 mm off-axis, 1 cm below
            [0.083, 0.002, 0.031],  # p_pos 2: 3.6 mm off, 1.9 cm below
            [0.08, 0.0, 0.0299],  # p_pos 2 centre but 2.01 cm below: outside
            [0.08, 0.0, 0.1005],  # 5.05 cm above: outside
            [0.08, 0.0051, 0.05],  # 5.1 mm off-axis: outside
            [0.13, 0.0, 0.05],  # p_pos 7 (centre x = 0.13)
            [0.14, 0.0, 0.05],  # beyond the last cylinder: outside
            [-0.07, 0.0, 0.06],  # p_neg 1
            [-0.07, 0.0, 0.06],  # p_neg 1 again (duplicates count)
            [0.0, 0.08, 0.099],  # s_pos 4 (centre y = 0.03 + 0.05)
            [0.0, -0.04, 0.04],  # s_neg 0
            [0.0, 0.0, 0.05],  # on the facet itself: no cylinder
        ]
    )
    F = facet_features([f], pts, BASE, TABLE)
    assert F.shape == (1, N_FEATURES)
    expected = np.zeros(32)
    expected[0 * 8 + 0] = 2
    expected[0 * 8 + 2] = 1
    expected[0 * 8 + 7] = 1
    expected[1 * 8 + 1] = 2
    expected[2 * 8 + 4] = 1
    expected[3 * 8 + 0] = 1
    np.testing.assert_array_equal(F[0, 9:], expected)
    names = FEATURE_NAMES
    assert names[9 + 0 * 8 + 2] == "freeSpace_p_pos_2" and names[9 + 2 * 8 + 4] == "freeSpace_s_pos_4"


def test_scalar_features():
    f = hand_facet(cog=(0.1, 0.2, 0.05))
    F = facet_features([f], np.zeros((0, 3)), BASE, TABLE)[0]
    named = dict(zip(FEATURE_NAMES, F, strict=True))
    assert named["cloudSize"] == 400
    assert named["facetArea"] == pytest.approx(0.10 * 0.06, rel=1e-3)
    assert named["distance"] == pytest.approx(np.linalg.norm([0.1, 0.8, 0.05]))
    assert named["height"] == pytest.approx(0.05)
    assert named["length"] == pytest.approx(0.10) and named["width"] == pytest.approx(0.06)
    assert named["LWratio"] == pytest.approx(0.10 / 0.06)
    assert named["surfaceAngle"] == pytest.approx(0.0, abs=1e-6)
    assert named["moveMatch"] == 0.0
    tilted = hand_facet()
    tilted.normal = np.array([0.0, np.sin(0.3), np.cos(0.3)])
    assert facet_features([tilted], np.zeros((0, 3)), BASE, TABLE)[0, 7] == pytest.approx(0.3)


def test_move_match():
    prev = [hand_facet((0.0, 0.0, 0.05)), hand_facet((0.3, 0.0, 0.05), (0.2, 0.03))]
    same = [hand_facet((0.0, 0.0, 0.05))]
    moved = [hand_facet((0.03, 0.01, 0.05))]
    other = [hand_facet((-0.4, 0.3, 0.02), (0.03, 0.02), n_points=60)]
    assert move_match(same, None).tolist() == [0.0]
    unmoved = move_match(same, prev)[0]
    re_found = move_match(moved, prev)[0]
    assert unmoved == pytest.approx(0.5)  # perfect match, not disturbed
    assert 0.5 < re_found <= 1.0  # disturbed and re-found: more confidence
    assert move_match(other, prev)[0] == 0.0
    F = facet_features(moved, np.zeros((0, 3)), BASE, TABLE, previous=prev)
    assert F[0, 8] == pytest.approx(re_found)


def test_features_on_a_detected_scene():
    shapes = [Plane(), Box((0.0, 0.0, 0.04), (0.12, 0.08, 0.08)),
              Box((0.2, 0.0, 0.02), (0.06, 0.06, 0.04))]
    depth, _, T = render(shapes, tilt_deg=20)
    facets = detect_facets(depth, K, T, support_plane=TABLE)
    pts = scene_points_from_depth(depth, K, T, stride=1)
    assert pts.shape == (int((depth > 0).sum()), 3)
    F = facet_features(facets, pts, BASE, TABLE)
    assert F.shape == (len(facets), N_FEATURES) and F.dtype == np.float64
    top = facets.index(top_facet(facets, 0.08))
    assert F[top, 1] == pytest.approx(0.12 * 0.08, rel=0.12)
    assert F[top, 3] == pytest.approx(0.08, abs=0.003)
    # the low box sits 14 cm beyond the big box's +x end: its near cylinders are empty
    # (table points are 8 cm below that end, outside the height range)
    assert F[top, 9:9 + 4].sum() == 0
    assert np.all(F[:, 9:] >= 0) and np.all(F[:, 8] == 0)


def test_feature_input_checks():
    f = hand_facet()
    with pytest.raises(ValueError, match="list of Facet"):
        facet_features([object()], np.zeros((0, 3)), BASE, TABLE)
    with pytest.raises(ValueError, match=r"\(M, 3\)"):
        facet_features([f], np.zeros((5, 2)), BASE, TABLE)
    with pytest.raises(ValueError, match="robot_base_world"):
        facet_features([f], np.zeros((0, 3)), np.zeros(2), TABLE)
    with pytest.raises(ValueError, match="support_plane"):
        facet_features([f], np.zeros((0, 3)), BASE, np.zeros(3))
    assert facet_features([], np.zeros((0, 3)), BASE, TABLE).shape == (0, N_FEATURES)
    # non-finite scene points are ignored
    F = facet_features([f], np.array([[np.nan, 0, 0], [0.06, 0, 0.05]]), BASE, TABLE)
    assert F[0, 9] == 1


def test_figures_are_written(tmp_path):
    depth, _, T = render([Plane(), Box((0.0, 0.0, 0.04), (0.1, 0.06, 0.08))], tilt_deg=15)
    facets = detect_facets(depth, K, T)
    rgb = np.full(depth.shape + (3,), 90, np.uint8)
    p3 = draw_figure3(rgb, depth, K, T, facets, tmp_path / "fig3.png")
    p4 = draw_figure4(rgb, facets, K, T, tmp_path / "fig4.png")
    import cv2

    img3, img4 = cv2.imread(str(p3)), cv2.imread(str(p4))
    assert img3.shape == (960, 1280, 3) and img4.shape == (480, 640, 3)
    # the COG circle is pink (BGR 180, 105, 255) near the projected box top centre
    assert np.any(np.all(np.abs(img4.astype(int) - [180, 105, 255]) < 30, axis=-1))
    draw_figure3(None, depth, K, T, facets, tmp_path / "fig3_depth.png")


def test_features_refuse_facets_with_bad_geometry():
    from dataclasses import replace

    from pile_task.perception import match_facets

    depth, _, T = render([Plane(), Box((0.0, 0.0, 0.04), (0.1, 0.06, 0.08))])
    f = detect_facets(depth, K, T)[0]
    for bad in (replace(f, cog=np.array([np.nan, 0.0, 0.0])), replace(f, cog=np.zeros(2)),
                replace(f, lengths=np.zeros(3))):
        with pytest.raises(ValueError, match="expected facet 0 with a finite"):
            facet_features([bad], np.zeros((0, 3)), BASE, TABLE)
    # a zero normal gave a surface angle of 90 degrees, negative lengths negative areas
    for bad, match in ((replace(f, normal=np.zeros(3)), "unit normal, got one of length 0"),
                       (replace(f, normal=2 * f.normal), "unit normal"),
                       (replace(f, lengths=-f.lengths), "lengths >= 0")):
        with pytest.raises(ValueError, match=f"expected facet 0 with a {match}" if "unit" in match
                           else f"expected facet 0 with {match}"):
            facet_features([bad], np.zeros((0, 3)), BASE, TABLE)
    with pytest.raises(ValueError, match="expected config a FeatureConfig, got NoneType"):
        facet_features([f], np.zeros((0, 3)), BASE, TABLE, config=None)
    # all-NaN points crashed inside OpenCV; one NaN row or (M, 2) points passed silently
    nan_row = f.points_world.copy()
    nan_row[0] = np.nan
    for bad, what in ((np.full_like(f.points_world, np.nan), "non-finite"), (nan_row, "non-finite"),
                      (f.points_world[:, :2], "shape"), (np.zeros((0, 3)), "shape")):
        with pytest.raises(ValueError, match=f"finite points_world of shape .* got {what}"):
            facet_features([replace(f, points_world=bad)], np.zeros((0, 3)), BASE, TABLE)
    for stride in (1.5, 0, True):  # 1.5 was cut to 1
        with pytest.raises(ValueError, match="stride an integer"):
            scene_points_from_depth(depth, K, T, stride=stride)
    with pytest.raises(ValueError, match="expected a list of Facet"):
        match_facets([1, 2], [3])


def test_a_support_plane_given_upside_down_gives_the_same_features():
    depth, _, T = render([Plane(), Box((0.0, 0.0, 0.04), (0.1, 0.06, 0.08))])
    facets = detect_facets(depth, K, T)
    pts = np.zeros((0, 3))
    np.testing.assert_array_equal(facet_features(facets, pts, BASE, -TABLE),
                                  facet_features(facets, pts, BASE, TABLE))


def test_surface_functions_refuse_raw_depth():
    from pile_task.perception import compute_discontinuities, estimate_normals

    d = np.ones((30, 30), np.float32)
    d[11:21, 11:21] = np.nan  # a raw frame's holes: check_depth makes them 0 first
    with pytest.raises(ValueError, match="expected depth_m with 0 for missing readings"):
        estimate_normals(d, K)
    with pytest.raises(ValueError, match="expected depth_m as an"):
        compute_discontinuities(np.ones(10, np.float32))
    with pytest.raises(ValueError, match=r"expected K as a \(3, 3\)"):
        estimate_normals(np.ones((30, 30), np.float32), np.eye(2))


def test_figures_refuse_paths_without_an_image_suffix_and_lists_of_other_things(tmp_path):

    depth, _, T = render([Plane(), Box((0.0, 0.0, 0.04), (0.1, 0.06, 0.08))])
    facets = detect_facets(depth, K, T)
    rgb = np.full(depth.shape + (3,), 90, np.uint8)
    with pytest.raises(ValueError, match="expected an image path ending in .png"):
        draw_figure3(rgb, depth, K, T, facets, tmp_path / "fig3")  # raised inside OpenCV
    with pytest.raises(ValueError, match="got one holding a int"):
        draw_figure4(rgb, [1], K, T, tmp_path / "fig4.png")  # an AttributeError
    with pytest.raises(ValueError, match="got dict"):
        draw_figure4(rgb, {}, K, T, tmp_path / "fig4.png")
    assert not list(tmp_path.iterdir())


def test_the_units_check_reads_a_subsample_and_a_sparse_frame_whole():
    from pile_task.perception.checks import check_depth

    d = np.full((480, 640), 1.2, np.float32)
    d[::4, ::4] = 0.0  # the subsample sees nothing: every pixel is read instead
    assert check_depth(d).shape == (480, 640)
    d[1::4, 1::4] = 1200.0  # millimetres off the subsample's grid, on a sixteenth of the pixels
    assert check_depth(d)[1, 1] == 1200.0  # the median of every pixel is still in metres
    mm = np.full((480, 640), 0.0, np.float32)
    mm[5, 7] = mm[9, 9] = 900.0  # two valid readings, off the grid, in millimetres
    with pytest.raises(ValueError, match="millimetres"):
        check_depth(mm)
    inf = np.full((8, 8), np.inf, np.float32)
    inf[0, 0] = 1.0
    out = check_depth(inf)
    assert out[0, 0] == 1.0 and not out[1:].any()  # +inf is missing, as NaN and <= 0
