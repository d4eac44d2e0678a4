"""Facet segmentation of one depth image (Katz et al., section IV-A, Figure 3).

Pipeline (every threshold is a named field of :class:`FacetConfig`):

1. depth discontinuities: the largest depth change to any of the 8 neighbours;
2. surface normals: a least-squares plane per pixel neighbourhood (box-filtered moments of
   the back-projected points, smallest eigenvector in closed form), toward the camera;
3. the normals' direction angles as an 8-bit colour image, with discontinuities, missing
   depth and the support surface painted black;
4. mean-shift filtering of that image, then connected regions of continuous colour;
5. the support surface removed (a given plane or a seeded RANSAC plane), small regions
   dropped;
6. per facet: world points, COG, normal, in-plane PCA axes and the length along each axis.

Steps 2-4 run at ``1 / config.scale`` resolution for speed; the labels are brought back to
full resolution and grown into the full-resolution pixels that the coarse grid had to give
up, so facet masks, points and lengths are full resolution.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from pile_task.perception.checks import check_cam2world, check_depth, check_K, check_plane
from pile_task.perception.colour import colour_edges
from pile_task.perception.facet_config import DEFAULT_FACET_CONFIG, FacetConfig  # noqa: F401  (re-exported)
from pile_task.perception.facet_shape import axis_lengths, make_facet  # noqa: F401  (re-exported)
from pile_task.perception.kernels import backproject_world, facet_masks, label_pixels, support_split
from pile_task.perception.regions import (
    any_in_cells,
    colour_regions,
    label_planes,
    regrow,
    residual_regions,
    upsample_labels,
)
from pile_task.perception.support import (  # noqa: F401  (fit_plane_ransac re-exported)
    find_support_plane,
    fit_plane_ransac,
)
from pile_task.perception.surface import (  # noqa: F401  (re-exported: the pipeline's steps)
    backproject,
    cell_points,
    compute_discontinuities,  # noqa: F401  (re-exported)
    discontinuity_sides,
    estimate_normals,
    normals_to_image,
)
from pile_task.types import Facet


@dataclass
class FacetSegmentation:
    """All intermediate images of one run of the pipeline (for figures and debugging).

    Attributes
    ----------
    discontinuity : (H, W) bool
        Depth discontinuities (step 1).
    normals_cam : (h, w, 3) float64
        Unit normals in the camera frame at working resolution, toward the camera (step 2).
    normals_valid : (h, w) bool
    normals_image : (h, w, 3) uint8
        Normal angles as colours, blocked pixels black (step 3).
    filtered_image : (h, w, 3) uint8
        Mean-shift filtered ``normals_image`` (step 4).
    support_plane : (4,) float64
        ``[nx, ny, nz, d]`` of the support in the world frame, ``n`` toward the camera.
    support_mask : (H, W) bool
        Pixels on (or below) the support plane.
    labels : (H, W) int32
        Facet index + 1 of each pixel, 0 where none.
    facets : list of Facet
    """

    discontinuity: np.ndarray
    normals_cam: np.ndarray
    normals_valid: np.ndarray
    normals_image: np.ndarray
    filtered_image: np.ndarray
    support_plane: np.ndarray
    support_mask: np.ndarray
    labels: np.ndarray
    facets: list = field(default_factory=list)


def _ransac_support(depth, K, use, T, config: FacetConfig) -> np.ndarray:
    """The support plane (world frame, normal toward the camera) from a regular subsample of
    the ``use`` pixels: the large RANSAC plane the objects stand on."""
    stride = config.ransac_stride_px
    sub = use[::stride, ::stride]
    if sub.sum() < 3:  # too few near points: fall back to every valid pixel
        sub = depth[::stride, ::stride] > 0
    d = np.where(sub, depth[::stride, ::stride], np.float32(0.0))
    h, w = d.shape
    cand = backproject_world(d, 1, (np.arange(w) * stride - K[0, 2]) / K[0, 0],
                             (np.arange(h) * stride - K[1, 2]) / K[1, 1],
                             np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]))
    if len(cand) < 3:
        raise ValueError(f"expected at least 3 valid depth pixels on the RANSAC grid (every "
                         f"{stride}th pixel per row and column) for a support plane, got {len(cand)} of "
                         f"{int(np.count_nonzero(depth > 0))} valid pixels; pass support_plane, or a smaller "
                         "FacetConfig.ransac_stride_px")
    return find_support_plane(
        cand, T[:3, 3], np.random.default_rng(config.ransac_seed),
        max_planes=config.support_candidates, min_share=config.support_min_share,
        iterations=config.ransac_iterations, threshold_m=config.ransac_threshold_m,
        sample_points=config.ransac_sample_points, clearance_m=config.support_distance_m,
        rise_m=config.support_rise_m, stand_height_m=config.support_stand_height_m)


def _checked_inputs(depth_m, K, cam2world, rgb, config, frame_id) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The depth image, intrinsics and camera pose of :func:`segment_scene`, checked (the
    colour image, the settings and the frame id too); raises ``ValueError`` naming what is
    wrong."""
    depth = check_depth(depth_m)
    K = check_K(K)
    T = check_cam2world(cam2world)
    if rgb is not None and (
        not isinstance(rgb, np.ndarray) or rgb.shape != depth.shape + (3,) or rgb.dtype != np.uint8
    ):
        got = f"shape {rgb.shape} dtype {rgb.dtype}" if isinstance(rgb, np.ndarray) else type(rgb).__name__
        raise ValueError(f"expected rgb as ({depth.shape[0]}, {depth.shape[1]}, 3) uint8, got {got}")
    if not isinstance(config, FacetConfig):  # a FacetConfig checks its fields when made
        raise ValueError(f"expected config a FacetConfig, got {type(config).__name__}")
    if isinstance(frame_id, bool) or not isinstance(frame_id, (int, np.integer)):
        raise ValueError(f"expected frame_id an integer, got {frame_id!r:.40}")  # failed in int() at the first facet
    H, W = depth.shape
    s = config.scale
    if min(H, W) < 3 * s:
        raise ValueError(f"expected a depth image of at least {3 * s}x{3 * s} pixels at scale {s}, "
                         f"got shape {depth.shape}")
    return depth, K, T


def _support(depth, K, T, valid, ray_x, ray_y, support_plane, config: FacetConfig) -> tuple[np.ndarray, np.ndarray]:
    """Step 5, run first so that the table never joins a facet: the support plane in the world
    frame (``support_plane``, or RANSAC's), its normal toward the camera, and the (H, W) mask
    of the pixels on or below it."""
    R, t = T[:3, :3], T[:3, 3]
    if support_plane is None:
        plane = _ransac_support(depth, K, valid & (depth < config.ransac_max_range_m), T, config)
    else:
        plane = check_plane(support_plane)
    if plane[:3] @ t + plane[3] < 0:  # normal toward the camera side
        plane = -plane
    # height above the plane straight from camera coordinates: n . (R p + t) + d
    m = R.T @ plane[:3]
    support = support_split(depth, ray_x, ray_y, m, float(plane[:3] @ t + plane[3]),
                            float(config.support_distance_m))
    return plane, support


def _blocked(valid, disc, support, rgb, config: FacetConfig) -> np.ndarray:
    """Pixels no facet may hold: missing depth, discontinuities, the support and (with an
    ``rgb`` image and ``config.use_colour_edges``) long colour edges."""
    blocked = ~valid | disc | support
    if rgb is not None and config.use_colour_edges:
        blocked |= colour_edges(rgb, config.colour_edge_delta_e, config.colour_edge_min_px,
                                config.colour_edge_lightness_weight)
    return blocked


def _coarse_regions(depth, K, valid, disc, blocked, config: FacetConfig):
    """Steps 2-4 at working resolution: normals (discontinuity pixels left out of the fits),
    the normals as colours with blocked cells black, mean shift, then connected regions of
    continuous colour. Returns the cell points, normals, their validity, the colour image,
    the filtered image and the working-resolution labels."""
    s = config.scale
    blocked_lo = any_in_cells(blocked, s)
    cells = cell_points(depth, K, valid & ~disc, s)  # for the normals and the label planes
    normals_cam, normals_valid = estimate_normals(
        depth, K, config.normal_window_px, s, config.normal_min_fraction, exclude=disc,
        where=~blocked_lo, cells=cells,
    )
    blocked_lo |= ~normals_valid
    img = normals_to_image(normals_cam, normals_valid, blocked_lo)
    filtered = cv2.pyrMeanShiftFiltering(
        img, config.meanshift_spatial_px, config.meanshift_colour, maxLevel=1
    )
    labels_lo = colour_regions(
        filtered, blocked_lo, config.colour_edge_levels, config.sliver_pixels
    )
    return cells, normals_cam, normals_valid, img, filtered, labels_lo


def _full_resolution_labels(labels_lo, cells, normals_cam, normals_valid, depth, ray_x, ray_y, blocked,
                            disc, disc_near, support, valid, config: FacetConfig) -> np.ndarray:
    """The working-resolution labels brought back to full resolution, grown into the pixels
    the coarse grid gave up, and (step 5b) the residual regions of thin curved objects."""
    labels = upsample_labels(labels_lo, depth.shape, config.scale)
    labels[blocked] = 0
    # the rim of a foreground surface is its own: only the far side keeps facets apart
    planes = label_planes(labels_lo, cells[0], normals_cam, normals_valid, int(labels_lo.max()))
    labels = regrow(
        labels, (~blocked | disc_near) & ~support, config.regrow_px, planes, depth, ray_x,
        ray_y, config.regrow_plane_m,
    )
    # 5b. thin curved objects (a branch or a dowel): their normals turn too fast for the
    # colour regions, which break them into slivers and drop them; what stays unlabelled,
    # above the support and mostly apart from every facet becomes a facet of its own
    if config.residual_min_pixels > 0:
        labels = residual_regions(labels, valid & ~disc & ~support, config.residual_min_pixels,
                                  config.residual_max_contact)
    return labels


def _facets_of(labels, depth, ray_x, ray_y, T, normals_cam, normals_valid, config: FacetConfig,
               frame_id: int) -> tuple[list[Facet], np.ndarray]:
    """Step 6, in full resolution: a Facet per label of at least ``config.min_pixels`` pixels,
    and the labels renumbered to those facets (0 = none)."""
    s = config.scale
    R, t = T[:3, :3], T[:3, 3]
    normals_world_lo = normals_cam @ R.T
    cam_center = t
    facets: list[Facet] = []
    start, rows, cols = label_pixels(labels, int(labels.max()))
    count = np.diff(start)[1:]  # pixels of labels 1..n
    keep = np.flatnonzero((count > 0) & (count >= config.min_pixels)) + 1
    masks = facet_masks(labels, keep)
    remap = np.zeros(len(start) - 1, np.int32)  # label -> facet number (1-based), 0 = none
    remap[keep] = np.arange(1, len(keep) + 1, dtype=np.int32)
    out_labels = remap[labels]
    # the world points of every labelled pixel at once, then one slice per facet
    z_all = depth[rows, cols].astype(np.float64)
    pts_all = np.stack([z_all * ray_x[cols], z_all * ray_y[rows], z_all], axis=1) @ R.T + t
    for lab, mask in zip(keep, masks, strict=True):
        rr, cc = rows[start[lab]:start[lab + 1]], cols[start[lab]:start[lab + 1]]
        pts = pts_all[start[lab]:start[lab + 1]]
        r_lo = np.minimum(rr // s, normals_cam.shape[0] - 1)
        c_lo = np.minimum(cc // s, normals_cam.shape[1] - 1)
        nv = normals_valid[r_lo, c_lo]
        nrm = normals_world_lo[r_lo[nv], c_lo[nv]]
        facets.append(make_facet(pts, nrm, mask, config, frame_id, len(facets), cam_center))
    return facets, out_labels


def segment_scene(
    depth_m: np.ndarray,
    K: np.ndarray,
    cam2world: np.ndarray,
    rgb: np.ndarray | None = None,
    support_plane: np.ndarray | None = None,
    config: FacetConfig = DEFAULT_FACET_CONFIG,
    frame_id: int = 0,
) -> FacetSegmentation:
    """Run the facet pipeline and keep every intermediate image.

    Same arguments as :func:`detect_facets`; returns a :class:`FacetSegmentation`.
    """
    depth, K, T = _checked_inputs(depth_m, K, cam2world, rgb, config, frame_id)
    H, W = depth.shape
    valid = depth > 0

    # 1. depth discontinuities; the near (foreground) side may rejoin its facet later
    disc_near, disc_far = discontinuity_sides(depth, config.discontinuity_m)
    disc = disc_near | disc_far

    # 5 (first, so the table never joins a facet). Support plane in the world frame.
    ray_x = (np.arange(W) - K[0, 2]) / K[0, 0]
    ray_y = (np.arange(H) - K[1, 2]) / K[1, 1]
    plane, support = _support(depth, K, T, valid, ray_x, ray_y, support_plane, config)
    blocked = _blocked(valid, disc, support, rgb, config)

    # 2-4. normals, their colours, mean shift and colour regions at working resolution
    cells, normals_cam, normals_valid, img, filtered, labels_lo = _coarse_regions(
        depth, K, valid, disc, blocked, config)
    labels = _full_resolution_labels(labels_lo, cells, normals_cam, normals_valid, depth, ray_x, ray_y,
                                     blocked, disc, disc_near, support, valid, config)

    # 6. per facet, in full resolution
    facets, out_labels = _facets_of(labels, depth, ray_x, ray_y, T, normals_cam, normals_valid, config,
                                    frame_id)
    return FacetSegmentation(
        discontinuity=disc,
        normals_cam=normals_cam,
        normals_valid=normals_valid,
        normals_image=img,
        filtered_image=filtered,
        support_plane=plane,
        support_mask=support,
        labels=out_labels,
        facets=facets,
    )


def detect_facets(
    depth_m: np.ndarray,
    K: np.ndarray,
    cam2world: np.ndarray,
    rgb: np.ndarray | None = None,
    support_plane: np.ndarray | None = None,
    config: FacetConfig = DEFAULT_FACET_CONFIG,
    frame_id: int = 0,
) -> list[Facet]:
    """Segment a depth image into facets (hypothesised object surfaces).

    Parameters
    ----------
    depth_m : (H, W) float32 or float64
        Depth along the camera z axis, metres; 0 or NaN = missing.
    K : (3, 3) float
        Pinhole intrinsics, finite.
    cam2world : (4, 4) float
        Rigid camera-to-world transform, OpenCV camera axes.
    rgb : (H, W, 3) uint8 or None
        Colour image; its long colour edges separate facets (``config.use_colour_edges``).
    support_plane : (4,) float or None
        ``[nx, ny, nz, d]`` of the support surface (world frame, ``n . x + d = 0``). None:
        found by RANSAC (seeded by ``config.ransac_seed``).
    config : FacetConfig
    frame_id : int
        Stored in every facet.

    Returns
    -------
    list of Facet
        Ordered by label (row-major first pixel); ``[]`` when only the support is seen.
        Facets never contain missing depth, discontinuities or support pixels.

    Raises
    ------
    ValueError
        Wrong shapes or dtypes, non-finite K, non-rigid cam2world, all-missing depth.
    """
    return segment_scene(depth_m, K, cam2world, rgb, support_plane, config, frame_id).facets
