"""The support surface the objects stand on (step 5 of the facet pipeline): RANSAC planes,
and the choice among them when no plane is given."""

from __future__ import annotations

import cv2
import numpy as np

from pile_task.config_checks import finite_number, integer_at_least
from pile_task.perception.kernels import plane_inlier_counts, plane_inlier_scatter

__all__ = ["fit_plane_ransac", "support_plane_candidates", "footprint_points", "choose_support_plane",
           "find_support_plane"]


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
    # checked, not converted: the fit runs in the points' own precision
    if not isinstance(points, np.ndarray) or points.ndim != 2 or points.shape[1:] != (3,) or points.dtype.kind != "f":
        got = f"shape {points.shape} dtype {points.dtype}" if isinstance(points, np.ndarray) else type(points).__name__
        raise ValueError(f"expected points as an (M, 3) float array, got {got}")
    if not np.isfinite(points).all():  # a NaN row would score as no one's inlier, unseen
        raise ValueError("expected finite points for a plane fit, got NaN or inf rows")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"expected rng a numpy Generator (np.random.default_rng(seed)), got {type(rng).__name__}")
    integer_at_least("iterations", iterations, 1)
    integer_at_least("sample_points", sample_points, 3)
    if finite_number("threshold_m (m)", threshold_m) <= 0:
        raise ValueError(f"expected threshold_m > 0 m, got {threshold_m!r}")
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
    # (one pass over the sample, no (sample, iterations) temporary)
    counts = plane_inlier_counts(np.ascontiguousarray(score_pts.T, dtype=np.float64),
                                 np.ascontiguousarray(n), np.ascontiguousarray(d), float(threshold_m))
    best = int(np.argmax(counts))
    plane = np.append(n[best], d[best])
    # refine twice: least squares on the inliers of the current plane (compiled passes over
    # the points, one coordinate per row)
    pts_t = np.ascontiguousarray(points.T, dtype=np.float64)
    for _ in range(2):
        n_in, c, scatter = plane_inlier_scatter(pts_t, plane, float(threshold_m))
        if n_in < 3:
            break
        _, v = np.linalg.eigh(scatter)
        plane = np.append(v[:, 0], -v[:, 0] @ c)
    n_in = plane_inlier_counts(pts_t, plane[None, :3].copy(), plane[3:].copy(), float(threshold_m))[0]
    return plane, float(n_in) / M


def support_plane_candidates(points: np.ndarray, rng: np.random.Generator, max_planes: int,
                             min_share: float, iterations: int, threshold_m: float,
                             sample_points: int) -> list[tuple[np.ndarray, float]]:
    """Up to ``max_planes`` large planes, one RANSAC fit after another on what the earlier
    planes left, each holding at least ``min_share`` of all the points.

    Returns
    -------
    list of (plane (4,), share of all points within ``threshold_m``), largest first
    """
    out: list[tuple[np.ndarray, float]] = []
    rest = points
    M = len(points)
    for _ in range(int(max_planes)):
        if len(rest) < max(3, min_share * M):
            break
        plane, _ = fit_plane_ransac(rest, rng, iterations, threshold_m, sample_points)
        on = np.abs(rest @ plane[:3] + plane[3]) < threshold_m
        share = float(on.sum()) / M
        if share < min_share:
            break
        out.append((plane, share))
        rest = rest[~on]
    return out


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) two unit vectors spanning the plane of unit ``normal``."""
    seed = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = np.cross(normal, seed)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(normal, u)])


def footprint_points(points: np.ndarray, plane: np.ndarray, threshold_m: float, rise_m: float,
                     stand_height_m: float) -> int:
    """How many points stand on ``plane`` (normal toward the camera): between ``rise_m`` and
    ``stand_height_m`` above it and over its footprint, the convex hull of its own points
    (within ``threshold_m``) grown by ``rise_m``. Points lower than ``rise_m`` are left out:
    a far floor's depth noise reaches a centimetre or more off the plane, an object rises
    above it. The footprint keeps out what is merely in front of a plane: the table before
    a box side lies beside that side, the boxes on a table lie over the table."""
    h = points @ plane[:3] + plane[3]
    own = np.abs(h) < threshold_m
    up = (h >= rise_m) & (h <= stand_height_m)
    if own.sum() < 3 or not up.any():
        return 0
    basis = _plane_basis(plane[:3] / np.linalg.norm(plane[:3]))
    hull = cv2.convexHull((points[own] @ basis.T).astype(np.float32)).reshape(-1, 2).astype(np.float64)
    if len(hull) < 3:
        return 0
    edges = np.roll(hull, -1, axis=0) - hull
    if np.sum(hull[:, 0] * np.roll(hull[:, 1], -1) - np.roll(hull[:, 0], -1) * hull[:, 1]) < 0:
        hull, edges = hull[::-1], -edges[::-1]  # counter-clockwise: the inside on the left
    uv = points[up] @ basis.T
    cross = (edges[None, :, 0] * (uv[:, None, 1] - hull[None, :, 1])
             - edges[None, :, 1] * (uv[:, None, 0] - hull[None, :, 0]))
    inside = (cross / np.linalg.norm(edges, axis=1) >= -rise_m).all(axis=1)
    return int(np.count_nonzero(inside))


def choose_support_plane(points: np.ndarray, camera_world: np.ndarray,
                         candidates: list[tuple[np.ndarray, float]], threshold_m: float,
                         rise_m: float, stand_height_m: float, parallel_deg: float = 10.0) -> np.ndarray:
    """The candidate plane the objects stand on, not merely the largest.

    The largest candidate gives the horizontal (a tabletop frame is mostly floor or table):
    of the candidates parallel to it, the highest (nearest the camera) with objects standing
    on it (:func:`footprint_points`, at least 0.5 % of the points) is the support. Seen
    obliquely over a floor, the floor holds more points than the table, and the table its
    legs, but the objects stand on the table; a box lid parallel to the table has nothing
    on it. Only when none of that family has objects on it, the candidate with the most
    points standing on it is taken (a largest plane that is a wall).

    Returns the chosen plane with its normal toward the camera.
    """
    if not candidates:
        raise ValueError("expected at least one support plane candidate, got none")
    planes = []
    for plane, _share in candidates:
        plane = plane / np.linalg.norm(plane[:3])
        planes.append(-plane if plane[:3] @ camera_world + plane[3] < 0 else plane)
    standing = [footprint_points(points, p, threshold_m, rise_m, stand_height_m) for p in planes]
    enough = max(1, int(0.005 * len(points)))
    cos_tol = np.cos(np.deg2rad(parallel_deg))
    family = [i for i, p in enumerate(planes) if p[:3] @ planes[0][:3] >= cos_tol and standing[i] >= enough]
    if family:  # the highest: the camera nearest above it
        return planes[min(family, key=lambda i: planes[i][:3] @ camera_world + planes[i][3])]
    return planes[int(np.argmax(standing))]


def find_support_plane(points: np.ndarray, camera_world: np.ndarray, rng: np.random.Generator, *,
                       max_planes: int, min_share: float, iterations: int, threshold_m: float,
                       sample_points: int, clearance_m: float, rise_m: float, stand_height_m: float,
                       settled_share: float = 0.8) -> np.ndarray:
    """The plane the objects stand on (normal toward the camera).

    The largest RANSAC plane is kept at once when at least ``settled_share`` of the points
    above it stand on it (within ``stand_height_m``): nothing then suggests another support,
    and no further planes are fitted. Otherwise up to ``max_planes`` candidates
    (:func:`support_plane_candidates`) are compared by :func:`choose_support_plane`.
    """
    first, frac = fit_plane_ransac(points, rng, iterations, threshold_m, sample_points)
    if first[:3] @ camera_world + first[3] < 0:
        first = -first
    h = points @ first[:3] + first[3]
    above = h > clearance_m
    if not above.any() or np.count_nonzero(above & (h < stand_height_m)) >= settled_share * np.count_nonzero(above):
        return first
    rest = points[np.abs(h) >= threshold_m]
    more = support_plane_candidates(rest, rng, max_planes - 1, min_share * len(points) / max(len(rest), 1),
                                    iterations, threshold_m, sample_points) if max_planes > 1 else []
    candidates = [(first, frac)] + [(p, share * len(rest) / len(points)) for p, share in more]
    candidates = [c for c in candidates if c[1] >= min_share] or [(first, frac)]
    return choose_support_plane(points, camera_world, candidates, threshold_m, rise_m, stand_height_m)
