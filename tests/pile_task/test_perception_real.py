"""The facet pipeline on real RGB-D frames (shared reference data; skipped when absent).

The frames have no camera pose: identity cam2world, and RANSAC finds the table. Set
PILE_SAVE_FIGURES=<dir> to write Figure 3 and Figure 4 overlays there.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from pile_task.perception import detect_facets, facet_features, scene_points_from_depth
from pile_task.perception.draw import draw_figure3, draw_figure4
from pile_task.perception.facets import FacetConfig, fit_plane_ransac, segment_scene
from pile_task.types import N_FEATURES

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "reference" / "real-rgbd"
FRAMES = sorted(p.name[:6] for p in REAL.glob("*-depth.png")) if REAL.is_dir() else []

pytestmark = [
    pytest.mark.shared_data,
    pytest.mark.skipif(not FRAMES, reason=f"real RGB-D frames not found at {REAL}"),
]


def load(frame: str):
    params = json.loads((REAL / "camera_params.json").read_text())
    K = np.array([[params["fx"], 0, params["x_offset"]], [0, params["fy"], params["y_offset"]],
                  [0, 0, 1.0]])
    depth = cv2.imread(str(REAL / f"{frame}-depth.png"), cv2.IMREAD_UNCHANGED)
    bgr = cv2.imread(str(REAL / f"{frame}-color.png"), cv2.IMREAD_COLOR)
    return depth.astype(np.float32) / 1000.0, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), K


@pytest.mark.parametrize("frame", FRAMES)
def test_real_frame(frame):
    depth, rgb, K = load(frame)
    T = np.eye(4)
    seg = segment_scene(depth, K, T, rgb=rgb)
    plane = seg.support_plane
    # a dominant plane: the table holds a large share of the near pixels
    near = (depth > 0) & (depth < FacetConfig().ransac_max_range_m)
    assert seg.support_mask[near].mean() > 0.3
    assert plane[:3] @ [0, 0, 0] + plane[3] > 0.3  # camera well above it
    facets = seg.facets
    assert 3 <= len(facets) <= 80
    for f in facets:
        assert np.all(depth[f.mask] > 0)
        height = f.points_world @ plane[:3] + plane[3]
        assert np.median(height) > 0.005  # on the objects, above the table
        assert np.isfinite(f.cog).all() and np.all(f.lengths >= 0)
    F = facet_features(facets, scene_points_from_depth(depth, K, T, stride=2),
                       np.array([0.0, 0.5, 0.5]), plane)
    assert F.shape == (len(facets), N_FEATURES) and np.isfinite(F).all()
    # the same answer from the public entry point (seeded RANSAC)
    assert len(detect_facets(depth, K, T, rgb=rgb)) == len(facets)
    out = os.environ.get("PILE_SAVE_FIGURES")
    if out:
        draw_figure3(rgb, depth, K, T, facets, Path(out) / f"{frame}-figure3.png")
        draw_figure4(rgb, facets, K, T, Path(out) / f"{frame}-figure4.png")


def test_ransac_plane_is_stable_across_seeds():
    depth, _, K = load(FRAMES[0])
    v = (depth > 0) & (depth < 2.5)
    z = depth[::4, ::4][v[::4, ::4]]
    rr, cc = np.nonzero(v[::4, ::4])
    pts = np.stack([(cc * 4 - K[0, 2]) / K[0, 0] * z, (rr * 4 - K[1, 2]) / K[1, 1] * z, z], 1)
    planes = []
    for seed in range(3):
        p, frac = fit_plane_ransac(pts, np.random.default_rng(seed))
        assert frac > 0.3
        planes.append(p * np.sign(p[3]))
    for p in planes[1:]:
        assert np.degrees(np.arccos(min(1.0, abs(p[:3] @ planes[0][:3])))) < 2.0
        assert abs(p[3] - planes[0][3]) < 0.01
