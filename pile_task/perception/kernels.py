"""Compiled inner loops of the facet pipeline and the features (numba, no Python objects).

Each kernel is one pass over the pixels or points where the numpy form made several passes
and full-size temporaries (a 640x480 frame is 300 000 points). The arithmetic is the numpy
form's, in the same order, so the results match it (the tests compare both); the callers
check every argument first, the kernels trust them. Compiled once per machine and cached
next to this file (``cache=True``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["backproject_world", "colour_border", "cylinder_counts", "hull_candidates",
           "label_sums", "plane_inlier_counts", "regrow_labels"]


@njit(cache=True, nogil=True)
def backproject_world(depth, stride, ray_x, ray_y, R, t):  # pragma: no cover - compiled
    """(M, 3) world points of the pixels ``depth[::stride, ::stride] > 0``, row-major.

    ``ray_x[j]``, ``ray_y[i]``: the camera-frame ray of column ``j * stride`` and row
    ``i * stride`` at unit depth. Point = ``z (R [x, y, 1]) + t``.
    """
    H, W = depth.shape
    h = (H + stride - 1) // stride
    w = (W + stride - 1) // stride
    n = 0
    for i in range(h):
        for j in range(w):
            if depth[i * stride, j * stride] > 0:
                n += 1
    out = np.empty((n, 3))
    m = 0
    for i in range(h):
        y = ray_y[i]
        for j in range(w):
            d = depth[i * stride, j * stride]
            if d > 0:
                z = np.float64(d)
                x = ray_x[j]
                for k in range(3):
                    out[m, k] = ((R[k, 0] * x + R[k, 1] * y) + R[k, 2]) * z + t[k]
                m += 1
    return out


@njit(cache=True, nogil=True)
def cylinder_counts(points, normal, offset, basis, origin, cell_m, nrow, ncol,
                    cell_start, cell_cyl, c_uv, lo, hi, r2, band_lo, band_hi):  # pragma: no cover
    """Points inside each vertical cylinder, one pass over the points.

    A point's height is ``normal . p + offset``, its in-plane coordinates ``basis @ p``;
    points outside ``[band_lo, band_hi]`` are skipped at once. The plane is cut into square
    cells ``cell_m`` wide from ``origin`` (``nrow`` x ``ncol``); the cylinders touching
    cell ``c`` are ``cell_cyl[cell_start[c]:cell_start[c + 1]]``. A cylinder counts a point
    within ``sqrt(r2)`` of its axis ``c_uv`` and between its ``lo`` and ``hi`` heights.
    """
    counts = np.zeros(len(c_uv))
    inv = 1.0 / cell_m
    for p in range(points.shape[0]):
        x, y, z = points[p, 0], points[p, 1], points[p, 2]
        hp = ((x * normal[0] + y * normal[1]) + z * normal[2]) + offset
        if not (hp >= band_lo and hp <= band_hi):  # also skips NaN rows
            continue
        u = (x * basis[0, 0] + y * basis[0, 1]) + z * basis[0, 2]
        v = (x * basis[1, 0] + y * basis[1, 1]) + z * basis[1, 2]
        t0 = (u - origin[0]) * inv
        t1 = (v - origin[1]) * inv
        if not (t0 >= 0 and t0 < nrow and t1 >= 0 and t1 < ncol):
            continue
        cell = int(t0) * ncol + int(t1)
        for q in range(cell_start[cell], cell_start[cell + 1]):
            c = cell_cyl[q]
            du = u - c_uv[c, 0]
            dv = v - c_uv[c, 1]
            if du * du + dv * dv <= r2 and hp >= lo[c] and hp <= hi[c]:
                counts[c] += 1.0
    return counts


@njit(cache=True, nogil=True)
def plane_inlier_counts(points_t, normals, offsets, threshold):  # pragma: no cover - compiled
    """For each plane ``k``, the points with ``|normals[k] . p + offsets[k]| < threshold``.

    ``points_t``: (3, M), one row per coordinate, so the inner loop runs over contiguous
    memory (and vectorises).
    """
    K = normals.shape[0]
    M = points_t.shape[1]
    x, y, z = points_t[0], points_t[1], points_t[2]
    counts = np.zeros(K, np.int64)
    for k in range(K):
        a, b, c, d = normals[k, 0], normals[k, 1], normals[k, 2], offsets[k]
        n = 0
        for p in range(M):
            s = ((x[p] * a + y[p] * b) + z[p] * c) + d
            n += abs(s) < threshold
        counts[k] = n
    return counts


@njit(cache=True, nogil=True)
def regrow_labels(lab, rr, cc, P, planes, steps, tol):  # pragma: no cover - compiled
    """Grow the labels of ``lab`` (zero-padded by one pixel, changed in place) into the
    candidate pixels ``(rr, cc)`` (padded coordinates, camera-frame points ``P``).

    Each step looks at the labels as they were at its start: a candidate with a labelled
    8-neighbour compares the largest and the smallest neighbouring label's plane distance
    and joins the closer one if it is within ``tol``. Stops after ``steps`` steps, or when
    a step labels nothing.
    """
    n = len(rr)
    alive = np.ones(n, np.bool_)
    best = np.zeros(n, lab.dtype)
    for _ in range(steps):
        taken = 0
        for i in range(n):
            best[i] = 0
            if not alive[i]:
                continue
            r, c = rr[i], cc[i]
            a = 0
            b = 0
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    if dr == 0 and dc == 0:
                        continue
                    v = lab[r + dr, c + dc]
                    if v > 0:
                        if v > a:
                            a = v
                        if b == 0 or v < b:
                            b = v
            if a == 0:
                continue
            da = abs(((P[i, 0] * planes[a, 0] + P[i, 1] * planes[a, 1]) + P[i, 2] * planes[a, 2])
                     + planes[a, 3])
            db = abs(((P[i, 0] * planes[b, 0] + P[i, 1] * planes[b, 1]) + P[i, 2] * planes[b, 2])
                     + planes[b, 3])
            if min(da, db) < tol:
                best[i] = b if db < da else a
                taken += 1
        if taken == 0:
            break
        for i in range(n):
            if best[i] > 0:
                lab[rr[i], cc[i]] = best[i]
                alive[i] = False
    return lab


@njit(cache=True, nogil=True)
def colour_border(filtered, blocked, levels):  # pragma: no cover - compiled
    """``blocked``, or a colour step of more than ``levels`` in some channel to the right or
    lower neighbour (``filtered`` (h, w, 3) uint8)."""
    h, w = blocked.shape
    C = filtered.shape[2]
    border = blocked.copy()
    for i in range(h):
        for j in range(w):
            if border[i, j]:
                continue
            for k in range(C):
                x = np.int16(filtered[i, j, k])
                if j + 1 < w and abs(x - np.int16(filtered[i, j + 1, k])) > levels:
                    border[i, j] = True
                    break
                if i + 1 < h and abs(x - np.int16(filtered[i + 1, j, k])) > levels:
                    border[i, j] = True
                    break
    return border


@njit(cache=True, nogil=True)
def label_sums(labels, ok, points, normals, n_labels):  # pragma: no cover - compiled
    """Per label: pixel count, sum of points, sum of normals over the ``ok`` pixels, added
    in row-major order (as ``np.bincount`` adds its weights)."""
    h, w = labels.shape
    cnt = np.zeros(n_labels + 1, np.int64)
    c = np.zeros((n_labels + 1, 3))
    n = np.zeros((n_labels + 1, 3))
    for i in range(h):
        for j in range(w):
            lab = labels[i, j]
            if lab > 0 and ok[i, j]:
                cnt[lab] += 1
                for k in range(3):
                    c[lab, k] += points[i, j, k]
                    n[lab, k] += normals[i, j, k]
    return cnt, c, n


@njit(cache=True, nogil=True)
def hull_candidates(points, basis):  # pragma: no cover - compiled
    """The in-plane coordinates ``basis @ p`` (float32) of the points that may be corners
    of their convex hull: every point but those strictly inside the octagon of the extreme
    points in 8 directions (corners of the hull themselves, in counter-clockwise order).
    Usually a tenth of a facet's points are left, and the hull of those is the hull of all.
    """
    N = points.shape[0]
    uv = np.empty((N, 2), np.float32)
    for i in range(N):
        for k in range(2):
            uv[i, k] = np.float32((points[i, 0] * basis[k, 0] + points[i, 1] * basis[k, 1])
                                  + points[i, 2] * basis[k, 2])
    if N < 9:
        return uv
    # directions at 0, 45, ..., 315 degrees (unnormalised: the argmax is the same)
    du = np.array([1.0, 1.0, 0.0, -1.0, -1.0, -1.0, 0.0, 1.0])
    dv = np.array([0.0, 1.0, 1.0, 1.0, 0.0, -1.0, -1.0, -1.0])
    best = np.full(8, -np.inf)
    arg = np.zeros(8, np.int64)
    for i in range(N):
        u, v = np.float64(uv[i, 0]), np.float64(uv[i, 1])
        for k in range(8):
            s = du[k] * u + dv[k] * v
            if s > best[k]:
                best[k] = s
                arg[k] = i
    cu = np.empty(8)
    cv = np.empty(8)
    for k in range(8):
        cu[k] = uv[arg[k], 0]
        cv[k] = uv[arg[k], 1]
    keep = np.ones(N, np.bool_)
    for i in range(N):
        u, v = np.float64(uv[i, 0]), np.float64(uv[i, 1])
        inside = True
        edges = 0
        for k in range(8):
            a = k
            b = (k + 1) % 8
            eu, ev = cu[b] - cu[a], cv[b] - cv[a]
            length = np.sqrt(eu * eu + ev * ev)
            if length == 0.0:
                continue
            edges += 1
            # left of the edge by more than a nanometre: inside for this edge
            if eu * (v - cv[a]) - ev * (u - cu[a]) <= 1e-9 * length:
                inside = False
                break
        keep[i] = not (inside and edges >= 3)
    return uv[keep]
