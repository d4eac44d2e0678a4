"""The shape of one facet (step 6 of the facet pipeline): COG, normal, in-plane PCA axes and
the length along each axis."""

from __future__ import annotations

import numpy as np

from pile_task.perception.kernels import row_mean
from pile_task.types import Facet

__all__ = ["axis_chords", "axis_lengths", "make_facet"]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors, without ``np.cross``'s per-call overhead."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _orient_axes(normal: np.ndarray, q: np.ndarray):
    """Principal and secondary axes by PCA of the points within the facet's tangent plane.

    ``q``: the points relative to their COG. Signs are fixed so results repeat: the
    principal axis has a non-negative world x component (y if x is ~0) and (principal,
    secondary, normal) is right-handed.
    """
    helper = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _cross(normal, helper)
    e1 /= np.sqrt(e1 @ e1)
    e2 = _cross(normal, e1)
    a, b = q @ e1, q @ e2
    cov = np.array([[a @ a, a @ b], [a @ b, b @ b]])
    w, v = np.linalg.eigh(cov)
    p = v[0, 1] * e1 + v[1, 1] * e2  # largest eigenvalue last
    if p[0] < -1e-9 or (abs(p[0]) <= 1e-9 and p[1] < 0):
        p = -p
    return p, _cross(normal, p)


def axis_lengths(points: np.ndarray, cog: np.ndarray, axes: np.ndarray, tolerance_m: float,
                 q: np.ndarray | None = None):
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
    q : (N, 3) or None
        ``points - cog``, when the caller has it.

    Returns
    -------
    lengths : (2,) float64, metres
    """
    return axis_chords(points, cog, axes, tolerance_m, q)[0]


def axis_chords(points: np.ndarray, cog: np.ndarray, axes: np.ndarray, tolerance_m: float,
                q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The chords of :func:`axis_lengths`: per axis, the span of the points on it and where
    the span's middle lies along the axis from the COG.

    On a convex facet the middle is within a few millimetres of the COG. On a ring, an arc
    or a C the COG lies over the hole and the points on an axis may all lie to one side of
    it: the middle then says where the material along that axis is.

    Returns
    -------
    lengths : (2,) float64, metres
    middles : (2,) float64, metres along ``axes[k]`` from ``cog``
    """
    if q is None:
        q = points - cog
    proj = q @ axes.T  # (N, 2)
    lengths, middles = np.zeros(2), np.zeros(2)
    if len(proj) < 2:
        return lengths, middles
    for k in range(2):
        off = np.abs(proj[:, 1 - k])
        near = off < tolerance_m
        if near.sum() < 2:
            near = off < off.min() + tolerance_m
        t = proj[near, k]
        if len(t) > 1:
            lengths[k] = float(t.max() - t.min())
            middles[k] = 0.5 * float(t.max() + t.min())
    return lengths, middles


def make_facet(points_world, normals_world, mask, config, frame_id, index, cam_center):
    """The :class:`Facet` of one region: its COG, normal, in-plane axes and lengths.

    The normal is the PCA normal of the points, or for a facet that is not clearly planar
    (``config.planarity_ratio``) the mean of its pixel normals, turned toward the camera.

    Parameters
    ----------
    points_world : (N, 3) float64
        The region's points, world frame, m.
    normals_world : (M, 3) float64
        The unit normals of its pixels that have one, world frame.
    mask : (H, W) bool
        The region's pixels.
    config : FacetConfig
        ``planarity_ratio`` and ``axis_tolerance_m`` are read.
    frame_id, index : int
        Stored in the facet.
    cam_center : (3,) float
        The camera's position, world frame, m.
    """
    cog = row_mean(np.ascontiguousarray(points_world, dtype=np.float64))
    q = points_world - cog
    w, v = np.linalg.eigh(q.T @ q)
    normal = v[:, 0]
    mean_normal = (row_mean(np.ascontiguousarray(normals_world, dtype=np.float64))
                   if len(normals_world) else np.zeros(3))
    # a clearly planar facet: the PCA normal (immune to blurred normals at its creases);
    # a curved one: the mean pixel normal, its average facing direction
    if w[0] > config.planarity_ratio * w[1] and np.linalg.norm(mean_normal) > 1e-6:
        normal = mean_normal / np.linalg.norm(mean_normal)
    if normal @ (cam_center - cog) < 0:
        normal = -normal
    p, s = _orient_axes(normal, q)
    axes = np.stack([p, s])
    lengths = axis_lengths(points_world, cog, axes, config.axis_tolerance_m, q)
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
