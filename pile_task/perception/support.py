"""The support surface the objects stand on (step 5 of the facet pipeline): RANSAC planes,
and the choice among them when no plane is given."""

from __future__ import annotations

import numpy as np

__all__ = ["fit_plane_ransac"]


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
