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
from scipy import ndimage

from pile_task.perception.checks import check_cam2world, check_depth, check_K, check_plane
from pile_task.types import Facet


@dataclass(frozen=True)
class FacetConfig:
    """Parameters of :func:`detect_facets`.

    Attributes
    ----------
    discontinuity_m : float
        A pixel whose depth differs from one of its 8 neighbours by more than this (metres)
        is a depth discontinuity (the paper's 2 cm).
    scale : int
        Normals and mean-shift run on an image ``scale`` times smaller per side (1 = full).
    normal_window_px : int
        Side of the square neighbourhood of the plane fit, in working-resolution pixels
        (odd). At ``scale`` 2 and 1 m, 5 px cover about 2 cm.
    normal_min_fraction : float
        A normal needs at least this fraction of its neighbourhood with valid depth.
    meanshift_spatial_px : int
        Spatial window radius of ``cv2.pyrMeanShiftFiltering`` (working pixels).
    meanshift_colour : float
        Colour window radius of the mean shift, in 8-bit levels (1 level = 180/255 deg).
    colour_edge_levels : int
        Neighbouring pixels of the filtered image whose colours differ by more than this
        (largest channel difference, 8-bit levels) are separated; smaller steps are
        continuous surface, so gently curved facets stay whole.
    support_distance_m : float
        Points closer than this to the support plane, or below it, are support (metres).
    ransac_iterations : int
        Plane hypotheses tried when no support plane is given.
    ransac_threshold_m : float
        Inlier distance of a RANSAC plane hypothesis (metres).
    ransac_sample_points : int
        Points scored per hypothesis (a random subset of the valid points).
    ransac_max_range_m : float
        Only points closer than this to the camera (metres) take part in the RANSAC fit,
        so a far floor or wall cannot win over the table.
    ransac_stride_px : int
        The RANSAC fit sees every ``ransac_stride_px``-th pixel per row and column.
    ransac_seed : int
        Seed of the RANSAC generator (the result is deterministic).
    min_pixels : int
        Facets with fewer full-resolution pixels are dropped.
    sliver_pixels : int
        Colour regions smaller than this (working pixels) are unlabelled before the labels
        grow back, so their larger neighbours absorb them: blurred normals along a crease
        make such slivers.
    regrow_px : int
        Full-resolution pixels by which labels grow back into unlabelled, non-blocked pixels
        (region borders lost at the coarse resolution).
    regrow_plane_m : float
        A pixel regrows into a label only within this distance of the label's plane
        (metres).
    residual_min_pixels : int
        Unlabelled, non-blocked regions (full-resolution pixels) at least this large whose
        border touches facets on at most ``residual_max_contact`` of its length become facets
        of their own: thin curved objects, whose colour regions are all slivers (0 disables).
    residual_max_contact : float
        See ``residual_min_pixels``.
    axis_tolerance_m : float
        A point is "on" an axis when its in-plane distance to the axis line through the COG
        is below this (metres); the axis length is the span of those points.
    planarity_ratio : float
        A facet whose smallest point variance is below this fraction of the middle one is
        planar and takes its PCA normal; otherwise the mean of its pixel normals.
    use_rgb_edges : bool
        Also separate facets along Canny edges of the colour image (off in the paper).
    rgb_canny_low, rgb_canny_high : float
        Canny hysteresis thresholds on the grey image (8-bit levels).
    """

    discontinuity_m: float = 0.02
    scale: int = 2
    normal_window_px: int = 5
    normal_min_fraction: float = 0.5
    meanshift_spatial_px: int = 4
    # Tuned on simulated paper10 piles (6 seeds, Kinect noise): coverage of objects by a pure
    # facet 62 % -> 93 %, under-segmented facets 2 % -> 6 %; curved surfaces (balls, cans)
    # stay whole with the wider colour window and steps.
    meanshift_colour: float = 12.0
    colour_edge_levels: int = 45
    support_distance_m: float = 0.006
    ransac_iterations: int = 200
    ransac_threshold_m: float = 0.01
    ransac_sample_points: int = 3000
    ransac_max_range_m: float = 2.5
    ransac_stride_px: int = 4
    ransac_seed: int = 0
    min_pixels: int = 80
    sliver_pixels: int = 8
    regrow_px: int = 7
    regrow_plane_m: float = 0.008
    residual_min_pixels: int = 150
    residual_max_contact: float = 0.25
    axis_tolerance_m: float = 0.005
    planarity_ratio: float = 0.05
    use_rgb_edges: bool = False
    rgb_canny_low: float = 50.0
    rgb_canny_high: float = 150.0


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


# ---------------------------------------------------------------------------- geometry


def backproject(depth_m: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Camera-frame points of every pixel.

    Parameters
    ----------
    depth_m : (H, W) float, metres (0 = missing; those points come out at the origin)
    K : (3, 3)

    Returns
    -------
    points_cam : (H, W, 3) float64
    """
    H, W = depth_m.shape
    z = depth_m.astype(np.float64)
    x = (np.arange(W) - K[0, 2]) / K[0, 0]
    y = (np.arange(H) - K[1, 2]) / K[1, 1]
    return np.stack([z * x[None, :], z * y[:, None], z], axis=-1)


def compute_discontinuities(depth_m: np.ndarray, threshold_m: float = 0.02) -> np.ndarray:
    """Pixels whose depth differs from one of their 8 neighbours by more than ``threshold_m``.

    Max and min filters over the 3x3 neighbourhood (``cv2.dilate`` / ``cv2.erode``); missing
    neighbours (depth 0) are ignored, missing pixels are never discontinuities.

    Parameters
    ----------
    depth_m : (H, W) float32, metres, 0 = missing
    threshold_m : float

    Returns
    -------
    (H, W) bool
    """
    near, far = discontinuity_sides(depth_m, threshold_m)
    return near | far


def discontinuity_sides(depth_m: np.ndarray, threshold_m: float = 0.02):
    """Both sides of the depth discontinuities, told apart.

    Returns
    -------
    near : (H, W) bool
        Discontinuity pixels with no much-closer neighbour: the rim of a foreground surface.
    far : (H, W) bool
        Pixels with a neighbour closer by more than ``threshold_m``: the background side.
    """
    d = depth_m.astype(np.float32, copy=False)
    valid = d > 0
    kernel = np.ones((3, 3), np.uint8)
    d_max = cv2.dilate(d, kernel)  # missing = 0 never wins a max
    d_min = cv2.erode(np.where(valid, d, np.float32(1e6)), kernel)
    far = valid & (d - d_min > threshold_m)
    near = valid & ~far & (d_max - d > threshold_m)
    return near, far


def _smallest_eigenvectors(a, b, c, d, e, f):
    """Unit eigenvector of the smallest eigenvalue of many symmetric 3x3 matrices.

    The matrices are ``[[a, d, f], [d, b, e], [f, e, c]]`` given entry by entry (arrays of
    one shape). Closed form: the eigenvalue by the trigonometric solution of the
    characteristic cubic, the eigenvector as the longest cross product of two rows of
    ``C - lambda I``. Elementwise arithmetic only, so it costs a few passes over the image.

    Returns
    -------
    (..., 3) float64, zero where degenerate
    """
    q = (a + b + c) / 3.0
    p1 = d * d + e * e + f * f
    aq, bq, cq = a - q, b - q, c - q
    p = np.sqrt((aq * aq + bq * bq + cq * cq + 2.0 * p1) / 6.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ip = np.where(p > 0, 1.0 / p, 0.0)
    aq, bq, cq, dd, ee, ff = aq * ip, bq * ip, cq * ip, d * ip, e * ip, f * ip
    det_b = aq * (bq * cq - ee * ee) - dd * (dd * cq - ee * ff) + ff * (dd * ee - bq * ff)
    phi = np.arccos(np.clip(det_b / 2.0, -1.0, 1.0)) / 3.0
    lam = q + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
    al, bl, cl = a - lam, b - lam, c - lam
    # cross products of the row pairs (0, 1), (0, 2), (1, 2)
    v01 = (d * e - f * bl, f * d - al * e, al * bl - d * d)
    v02 = (d * cl - f * e, f * f - al * cl, al * e - d * f)
    v12 = (bl * cl - e * e, e * f - d * cl, d * e - bl * f)
    n01 = v01[0] ** 2 + v01[1] ** 2 + v01[2] ** 2
    n02 = v02[0] ** 2 + v02[1] ** 2 + v02[2] ** 2
    n12 = v12[0] ** 2 + v12[1] ** 2 + v12[2] ** 2
    use02 = n02 > n01
    best = np.where(use02, n02, n01)
    use12 = n12 > best
    best = np.where(use12, n12, best)
    v = np.stack(
        [np.where(use12, v12[k], np.where(use02, v02[k], v01[k])) for k in range(3)], axis=-1
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(best > 0, 1.0 / np.sqrt(best), 0.0)
    return v * inv[..., None]


def _cell_points(depth_m: np.ndarray, K: np.ndarray, valid: np.ndarray, scale: int):
    """Camera-frame points of the ``scale`` x ``scale`` cells: mean valid depth on the
    ray through the cell centre (cheaper than averaging full-resolution points, and the
    same to well under a millimetre for a cell of 2 px).

    Returns
    -------
    points : (h, w, 3) float64, zero where the cell has no valid pixel
    ok : (h, w) bool
    """
    H, W = depth_m.shape
    h, w = H // scale, W // scale
    v = valid[: h * scale, : w * scale].astype(np.float32)
    z = depth_m[: h * scale, : w * scale] * v
    if scale > 1:  # INTER_AREA over an exact integer factor is the cell mean
        v = cv2.resize(v, (w, h), interpolation=cv2.INTER_AREA)
        z = cv2.resize(z, (w, h), interpolation=cv2.INTER_AREA)
    ok = v > 0
    zc = np.where(ok, z / np.where(ok, v, 1.0), 0.0).astype(np.float64)
    off = 0.5 * (scale - 1)  # centre of the cell in full-resolution pixels
    xr = (np.arange(w) * scale + off - K[0, 2]) / K[0, 0]
    yr = (np.arange(h) * scale + off - K[1, 2]) / K[1, 1]
    return np.stack([zc * xr[None, :], zc * yr[:, None], zc], axis=-1), ok


def estimate_normals(
    depth_m: np.ndarray,
    K: np.ndarray,
    window_px: int = 5,
    scale: int = 2,
    min_fraction: float = 0.5,
    exclude: np.ndarray | None = None,
    where: np.ndarray | None = None,
):
    """Per-pixel least-squares plane normals, camera frame, oriented toward the camera.

    The plane through each neighbourhood minimises the squared point-to-plane distances;
    its normal is the smallest eigenvector of the neighbourhood covariance, whose terms are
    box filters of the point moments (one pass over the image, no per-pixel loop).

    Parameters
    ----------
    depth_m : (H, W) float32, metres, 0 = missing
    K : (3, 3)
    window_px : int
        Side of the neighbourhood in working pixels (odd).
    scale : int
        Working resolution is ``(H // scale, W // scale)``; depth is averaged per cell.
    min_fraction : float
        Minimum fraction of valid cells in the neighbourhood.
    exclude : (H, W) bool or None
        Full-resolution pixels left out of every fit (e.g. depth discontinuities, so a fit
        does not straddle an edge).
    where : (h, w) bool or None
        Only these working-resolution pixels get a normal (the rest are invalid); None: all.

    Returns
    -------
    normals_cam : (h, w, 3) float64
        Unit normals, zero where invalid.
    valid : (h, w) bool
    """
    valid = depth_m > 0
    if exclude is not None:
        valid = valid & ~exclude
    P, ok = _cell_points(depth_m, K, valid, scale)
    w8 = ok.astype(np.float64)
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    box = (window_px, window_px)

    def S(a):  # neighbourhood sum (the points are already 0 outside ``ok``)
        return cv2.boxFilter(a, -1, box, normalize=False, borderType=cv2.BORDER_CONSTANT)

    n = S(w8)
    good = ok & (n >= max(3.0, min_fraction * window_px * window_px))
    if where is not None:
        good &= where
    sx, sy, sz = S(x)[good], S(y)[good], S(z)[good]
    sxx, sxy, sxz = S(x * x)[good], S(x * y)[good], S(x * z)[good]
    syy, syz, szz = S(y * y)[good], S(y * z)[good], S(z * z)[good]
    inv = 1.0 / n[good]
    mx, my, mz = sx * inv, sy * inv, sz * inv
    # covariance = E[p p^T] - E[p] E[p]^T
    nrm = _smallest_eigenvectors(
        sxx * inv - mx * mx,
        syy * inv - my * my,
        szz * inv - mz * mz,
        sxy * inv - mx * my,
        syz * inv - my * mz,
        sxz * inv - mx * mz,
    )
    # toward the camera (at the origin): n . p < 0
    flip = np.einsum("ij,ij->i", nrm, P[good]) > 0
    nrm[flip] *= -1.0
    normals = np.zeros(P.shape)
    normals[good] = nrm
    good[good] = np.einsum("ij,ij->i", nrm, nrm) > 0.25
    return normals, good


def normals_to_image(
    normals_cam: np.ndarray, valid: np.ndarray, blocked: np.ndarray | None = None
) -> np.ndarray:
    """Colour image of the normals' direction angles (the paper's "three Euler angles").

    Channel k is the angle between the normal and camera axis k, 0..pi mapped to 0..255.
    Invalid and ``blocked`` pixels are black (no valid normal maps to black: a normal that
    faces the camera has an angle of at least pi/2 to the z axis).

    Parameters
    ----------
    normals_cam : (h, w, 3) unit normals
    valid : (h, w) bool
    blocked : (h, w) bool or None

    Returns
    -------
    (h, w, 3) uint8
    """
    ang = np.arccos(np.clip(normals_cam, -1.0, 1.0))
    img = np.round(ang * (255.0 / np.pi)).astype(np.uint8)
    off = ~valid if blocked is None else (~valid | blocked)
    img[off] = 0
    return img


# ------------------------------------------------------------------------ support plane


def fit_plane_ransac(
    points: np.ndarray,
    rng: np.random.Generator,
    iterations: int = 200,
    threshold_m: float = 0.01,
    sample_points: int = 3000,
):
    """Dominant plane of a point set by RANSAC, refined by least squares on its inliers.

    Parameters
    ----------
    points : (M, 3) float, M >= 3
    rng : numpy Generator (the only source of randomness)
    iterations, threshold_m, sample_points : see :class:`FacetConfig`

    Returns
    -------
    plane : (4,) float64
        ``[nx, ny, nz, d]`` with ``n`` unit (sign arbitrary; orient it at the call site).
    inlier_fraction : float
        Fraction of ``points`` within ``threshold_m`` of the refined plane.
    """
    M = len(points)
    if M < 3:
        raise ValueError(f"expected at least 3 points for a plane fit, got {M}")
    score_pts = points[rng.choice(M, size=min(M, sample_points), replace=False)]
    tri = points[rng.integers(0, M, size=(iterations, 3))]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    keep = norm > 1e-12
    n = n[keep] / norm[keep, None]
    d = -np.einsum("ij,ij->i", n, tri[keep, 0])
    if len(n) == 0:
        raise ValueError("expected points spanning a plane, got collinear points")
    counts = (np.abs(score_pts @ n.T + d) < threshold_m).sum(axis=0)
    best = int(np.argmax(counts))
    plane = np.append(n[best], d[best])
    # refine twice: least squares on the inliers of the current plane
    for _ in range(2):
        inl = points[np.abs(points @ plane[:3] + plane[3]) < threshold_m]
        if len(inl) < 3:
            break
        c = inl.mean(axis=0)
        q = inl - c
        _, v = np.linalg.eigh(q.T @ q)
        plane = np.append(v[:, 0], -v[:, 0] @ c)
    frac = float(np.mean(np.abs(points @ plane[:3] + plane[3]) < threshold_m))
    return plane, frac


# ------------------------------------------------------------------------------ facets


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~20 us per call; this ~2)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _orient_axes(normal: np.ndarray, points: np.ndarray, cog: np.ndarray):
    """Principal and secondary axes by PCA of the points within the facet's tangent plane.

    Signs are fixed so results repeat: the principal axis has a non-negative world x
    component (y if x is ~0) and (principal, secondary, normal) is right-handed.
    """
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _cross(normal, helper)
    e1 /= np.sqrt(e1 @ e1)
    e2 = _cross(normal, e1)
    q = points - cog
    a, b = q @ e1, q @ e2
    cov = np.array([[a @ a, a @ b], [a @ b, b @ b]])
    w, v = np.linalg.eigh(cov)
    p = v[0, 1] * e1 + v[1, 1] * e2  # largest eigenvalue last
    if p[0] < -1e-9 or (abs(p[0]) <= 1e-9 and p[1] < 0):
        p = -p
    return p, _cross(normal, p)


def axis_lengths(points: np.ndarray, cog: np.ndarray, axes: np.ndarray, tolerance_m: float):
    """Length of a facet along each axis: the span of the points on (or close to) the axis.

    A point is on axis k when its distance to the line ``cog + t axes[k]``, measured along
    the other axis (within the tangent plane, so the depth of a curved facet does not
    count), is below ``tolerance_m``. If fewer than two points qualify (a thin or
    non-convex facet) the band widens to the closest points plus ``tolerance_m``.

    Parameters
    ----------
    points : (N, 3)
    cog : (3,)
    axes : (2, 3) unit principal, secondary
    tolerance_m : float

    Returns
    -------
    lengths : (2,) float64, metres
    """
    q = points - cog
    proj = q @ axes.T  # (N, 2)
    lengths = np.zeros(2)
    for k in range(2):
        off = np.abs(proj[:, 1 - k])
        near = off < tolerance_m
        if near.sum() < 2:
            near = off < off.min() + tolerance_m
        t = proj[near, k]
        lengths[k] = float(t.max() - t.min()) if len(t) > 1 else 0.0
    return lengths


def _make_facet(points_world, normals_world, mask, config, frame_id, index, cam_center):
    cog = points_world.mean(axis=0)
    q = points_world - cog
    w, v = np.linalg.eigh(q.T @ q)
    normal = v[:, 0]
    mean_normal = normals_world.mean(axis=0) if len(normals_world) else np.zeros(3)
    # a clearly planar facet: the PCA normal (immune to blurred normals at its creases);
    # a curved one: the mean pixel normal, its average facing direction
    if w[0] > config.planarity_ratio * w[1] and np.linalg.norm(mean_normal) > 1e-6:
        normal = mean_normal / np.linalg.norm(mean_normal)
    if normal @ (cam_center - cog) < 0:
        normal = -normal
    p, s = _orient_axes(normal, points_world, cog)
    axes = np.stack([p, s])
    lengths = axis_lengths(points_world, cog, axes, config.axis_tolerance_m)
    return Facet(
        mask=mask,
        points_world=points_world,
        cog=cog,
        axes=axes,
        lengths=lengths,
        normal=normal,
        frame_id=int(frame_id),
        index=index,
    )


def _any_in_cells(mask: np.ndarray, scale: int) -> np.ndarray:
    """(h, w) bool: True where any full-resolution pixel of the cell is True."""
    if scale == 1:
        return mask.copy()
    H, W = mask.shape
    h, w = H // scale, W // scale
    m = mask[: h * scale, : w * scale].astype(np.uint8) * np.uint8(255)
    # INTER_AREA over an exact factor is the cell mean; any 255 in it makes it > 0
    return cv2.resize(m, (w, h), interpolation=cv2.INTER_AREA) > 0


def _regions(
    filtered: np.ndarray, blocked: np.ndarray, edge_levels: int, min_area: int
) -> np.ndarray:
    """4-connected regions of continuous colour that avoid ``blocked`` pixels.

    A pixel is a border when its colour differs from its right or lower neighbour by more
    than ``edge_levels`` in some channel; borders are one pixel thick and are regrown later.
    Regions under ``min_area`` pixels (slivers along creases) are unlabelled so that their
    neighbours can grow into them.
    """
    f = filtered.astype(np.int16)
    border = blocked.copy()
    dh = np.abs(f[:, 1:] - f[:, :-1]).max(axis=-1) > edge_levels
    dv = np.abs(f[1:] - f[:-1]).max(axis=-1) > edge_levels
    border[:, :-1] |= dh
    border[:-1] |= dv
    _, labels, stats, _ = cv2.connectedComponentsWithStats(
        (~border).astype(np.uint8), connectivity=4, ltype=cv2.CV_32S
    )
    small = stats[:, cv2.CC_STAT_AREA] < min_area
    small[0] = True  # background label
    labels[small[labels]] = 0
    return labels


def _residual_regions(labels: np.ndarray, free: np.ndarray, min_pixels: int, max_contact: float) -> np.ndarray:
    """Add the 8-connected unlabelled ``free`` regions of at least ``min_pixels`` whose
    one-pixel ring touches existing labels on at most ``max_contact`` of its length (a
    crease between two facets touches them all along: not a new facet)."""
    rest = (labels == 0) & free
    n, comp, stats, _ = cv2.connectedComponentsWithStats(rest.astype(np.uint8), connectivity=8,
                                                         ltype=cv2.CV_32S)
    out = labels.copy()
    nxt = int(labels.max()) + 1
    kernel = np.ones((3, 3), np.uint8)
    H, W = labels.shape
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < min_pixels:
            continue
        x, y, w, h = (int(stats[k, i]) for i in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP,
                                                 cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
        y0, y1, x0, x1 = max(0, y - 1), min(H, y + h + 1), max(0, x - 1), min(W, x + w + 1)
        mine = comp[y0:y1, x0:x1] == k
        ring = (cv2.dilate(mine.astype(np.uint8), kernel) > 0) & ~mine
        if not ring.any() or float(np.mean(labels[y0:y1, x0:x1][ring] > 0)) > max_contact:
            continue
        out[y0:y1, x0:x1][mine] = nxt
        nxt += 1
    return out


def _upsample_labels(labels: np.ndarray, shape: tuple[int, int], scale: int) -> np.ndarray:
    if scale == 1:
        return labels.copy()
    H, W = shape
    rows = np.minimum(np.arange(H) // scale, labels.shape[0] - 1)
    cols = np.minimum(np.arange(W) // scale, labels.shape[1] - 1)
    return labels[rows[:, None], cols[None, :]]


def _label_planes(labels_lo, points_lo, normals_lo, normals_valid, n_labels):
    """Plane ``[n, d]`` of every label from its working-resolution points and normals.

    Returns
    -------
    (n_labels + 1, 4) float64; row 0 (no label) is zero.
    """
    ok = (labels_lo > 0) & normals_valid
    lab = labels_lo[ok]
    cnt = np.maximum(np.bincount(lab, minlength=n_labels + 1), 1)
    c = np.stack([np.bincount(lab, points_lo[ok][:, k], n_labels + 1) for k in range(3)], 1)
    c = c.astype(np.float64)
    n = np.stack([np.bincount(lab, normals_lo[ok][:, k], n_labels + 1) for k in range(3)], 1)
    n = n.astype(np.float64)
    c /= cnt[:, None]
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    planes = np.hstack([n, -np.einsum("ij,ij->i", n, c)[:, None]])
    planes[0] = 0.0
    return planes


def _regrow(labels, fillable, steps, planes, depth, ray_x, ray_y, tol_m):
    """Grow labels by up to ``steps`` pixels into unlabelled ``fillable`` pixels.

    A pixel joins a neighbouring label only if its 3-D point is within ``tol_m`` of that
    label's plane (``planes``, camera frame), and of two candidates (a crease between two
    faces) the closer one, so a face does not spill over its crease onto the next face.
    Works on the list of candidate pixels (those within ``steps`` of a label), not the image.
    """
    H, W = labels.shape
    size = 2 * steps + 1
    near = cv2.dilate((labels > 0).astype(np.uint8), np.ones((size, size), np.uint8)) > 0
    rr, cc = np.nonzero(fillable & (labels == 0) & near)
    if len(rr) == 0:
        return labels
    z = depth[rr, cc].astype(np.float64)
    P = np.stack([z * ray_x[cc], z * ray_y[rr], z], axis=1)
    lab = np.pad(labels, 1)  # zero border: no bounds checks below
    r1, c1 = rr + 1, cc + 1
    offsets = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc]
    big = np.iinfo(np.int32).max
    for _ in range(steps):
        nb = np.stack([lab[r1 + dr, c1 + dc] for dr, dc in offsets])
        a = nb.max(axis=0)
        b = np.where(nb > 0, nb, big).min(axis=0)
        todo = (a > 0) & (lab[r1, c1] == 0)
        if not todo.any():
            break
        b = np.where(b == big, a, b)
        da = np.abs(np.einsum("ij,ij->i", P, planes[a, :3]) + planes[a, 3])
        db = np.abs(np.einsum("ij,ij->i", P, planes[b, :3]) + planes[b, 3])
        best = np.where(db < da, b, a)
        take = todo & (np.minimum(da, db) < tol_m)
        if not take.any():
            break
        lab[r1[take], c1[take]] = best[take]
    return lab[1:-1, 1:-1]


def _stride_K(K: np.ndarray, stride: int) -> np.ndarray:
    """Intrinsics of the image ``img[::stride, ::stride]``."""
    Ks = K.copy()
    Ks[:2] /= stride
    return Ks


def _ransac_support(depth, K, use, T, config: FacetConfig) -> np.ndarray:
    """RANSAC support plane (world frame) from a regular subsample of the ``use`` pixels."""
    stride = config.ransac_stride_px
    sub = use[::stride, ::stride]
    if sub.sum() < 3:  # too few near points: fall back to every valid pixel
        sub = depth[::stride, ::stride] > 0
    pts = backproject(depth[::stride, ::stride], _stride_K(K, stride))
    cand = pts[sub] @ T[:3, :3].T + T[:3, 3]
    if len(cand) < 3:
        raise ValueError(f"expected at least 3 valid depth pixels for a plane, got {len(cand)}")
    plane, _ = fit_plane_ransac(
        cand,
        np.random.default_rng(config.ransac_seed),
        config.ransac_iterations,
        config.ransac_threshold_m,
        config.ransac_sample_points,
    )
    return plane


def segment_scene(
    depth_m: np.ndarray,
    K: np.ndarray,
    cam2world: np.ndarray,
    rgb: np.ndarray | None = None,
    support_plane: np.ndarray | None = None,
    config: FacetConfig = FacetConfig(),
    frame_id: int = 0,
) -> FacetSegmentation:
    """Run the facet pipeline and keep every intermediate image.

    Same arguments as :func:`detect_facets`; returns a :class:`FacetSegmentation`.
    """
    depth = check_depth(depth_m)
    K = check_K(K)
    T = check_cam2world(cam2world)
    if rgb is not None and (
        not isinstance(rgb, np.ndarray) or rgb.shape != depth.shape + (3,) or rgb.dtype != np.uint8
    ):
        got = f"shape {rgb.shape} dtype {rgb.dtype}" if isinstance(rgb, np.ndarray) else type(rgb).__name__
        raise ValueError(f"expected rgb as ({depth.shape[0]}, {depth.shape[1]}, 3) uint8, got {got}")
    if config.scale < 1 or config.normal_window_px < 3 or config.normal_window_px % 2 == 0:
        raise ValueError(
            f"expected scale >= 1 and an odd normal_window_px >= 3, got {config.scale}, "
            f"{config.normal_window_px}"
        )
    H, W = depth.shape
    s = config.scale
    valid = depth > 0
    R, t = T[:3, :3], T[:3, 3]

    # 1. depth discontinuities; the near (foreground) side may rejoin its facet later
    disc_near, disc_far = discontinuity_sides(depth, config.discontinuity_m)
    disc = disc_near | disc_far

    # 5 (first, so the table never joins a facet). Support plane in the world frame.
    ray_x = (np.arange(W) - K[0, 2]) / K[0, 0]
    ray_y = (np.arange(H) - K[1, 2]) / K[1, 1]
    if support_plane is None:
        plane = _ransac_support(depth, K, valid & (depth < config.ransac_max_range_m), T, config)
    else:
        plane = check_plane(support_plane)
    if plane[:3] @ t + plane[3] < 0:  # normal toward the camera side
        plane = -plane
    # height above the plane straight from camera coordinates: n . (R p + t) + d
    m = R.T @ plane[:3]
    height = depth * (m[0] * ray_x[None, :] + m[1] * ray_y[:, None] + m[2]) + (
        plane[:3] @ t + plane[3]
    )
    support = valid & (height < config.support_distance_m)

    blocked = ~valid | disc | support
    if rgb is not None and config.use_rgb_edges:
        grey = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        blocked |= cv2.Canny(grey, config.rgb_canny_low, config.rgb_canny_high) > 0

    # 2. normals (discontinuity pixels left out of the fits)
    blocked_lo = _any_in_cells(blocked, s)
    normals_cam, normals_valid = estimate_normals(
        depth, K, config.normal_window_px, s, config.normal_min_fraction, exclude=disc,
        where=~blocked_lo,
    )
    # 3. normals as colours, blocked cells black
    blocked_lo |= ~normals_valid
    img = normals_to_image(normals_cam, normals_valid, blocked_lo)
    # 4. mean shift, then connected regions of continuous colour
    filtered = cv2.pyrMeanShiftFiltering(
        img, config.meanshift_spatial_px, config.meanshift_colour, maxLevel=1
    )
    labels_lo = _regions(
        filtered, blocked_lo, config.colour_edge_levels, config.sliver_pixels
    )

    labels = _upsample_labels(labels_lo, (H, W), s)
    labels[blocked] = 0
    # the rim of a foreground surface is its own: only the far side keeps facets apart
    points_lo, _ = _cell_points(depth, K, valid & ~disc, s)
    planes = _label_planes(labels_lo, points_lo, normals_cam, normals_valid, int(labels_lo.max()))
    labels = _regrow(
        labels, (~blocked | disc_near) & ~support, config.regrow_px, planes, depth, ray_x,
        ray_y, config.regrow_plane_m,
    )

    # 5b. thin curved objects (a 1.5 cm branch or dowel): their normals turn too fast for the
    # colour regions, which break them into slivers and drop them; what stays unlabelled,
    # above the support and mostly apart from every facet becomes a facet of its own
    if config.residual_min_pixels > 0:
        labels = _residual_regions(labels, valid & ~disc & ~support, config.residual_min_pixels,
                                   config.residual_max_contact)

    # 6. per facet, in full resolution
    normals_world_lo = normals_cam @ R.T
    cam_center = t
    facets: list[Facet] = []
    out_labels = np.zeros((H, W), np.int32)
    slices = ndimage.find_objects(labels)
    for lab, sl in enumerate(slices, start=1):
        if sl is None:
            continue
        sub = labels[sl] == lab
        if sub.sum() < config.min_pixels:
            continue
        rr, cc = np.nonzero(sub)
        rr += sl[0].start
        cc += sl[1].start
        z = depth[rr, cc].astype(np.float64)
        pts = np.stack([z * ray_x[cc], z * ray_y[rr], z], axis=1) @ R.T + t
        r_lo = np.minimum(rr // s, normals_cam.shape[0] - 1)
        c_lo = np.minimum(cc // s, normals_cam.shape[1] - 1)
        nv = normals_valid[r_lo, c_lo]
        nrm = normals_world_lo[r_lo[nv], c_lo[nv]]
        mask = np.zeros((H, W), bool)
        mask[rr, cc] = True
        facet = _make_facet(pts, nrm, mask, config, frame_id, len(facets), cam_center)
        facets.append(facet)
        out_labels[rr, cc] = len(facets)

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
    config: FacetConfig = FacetConfig(),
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
        Colour image; only used when ``config.use_rgb_edges``.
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
