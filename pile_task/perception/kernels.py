"""Compiled inner loops of the facet pipeline and the features (numba, no Python objects).

Each kernel is one pass over the pixels or points where the numpy form made several passes
and full-size temporaries (a 640x480 frame is 300 000 points). The arithmetic is the numpy
form's, in the same order, so the results match it to the bit (the tests compare both); two
exceptions, where numpy's BLAS products were replaced, differ in the last bits at most:
the RANSAC refit (``plane_inlier_scatter``, used only when no support plane is given) and the
in-plane coordinates of freeSpace and the hull, whose decisions (inside a cylinder, a hull
corner in float32) came out the same on every frame tried. The callers check every argument
first, the kernels trust them. Compiled once per machine and cached next to this file
(``cache=True``); ``pile_task.perception.warm_up`` loads them all.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["backproject_world", "cell_points_2x2", "colour_border", "colour_steps",
           "cylinder_counts", "discontinuity_masks", "facet_masks", "hull_candidates",
           "label_pixels", "label_sums", "neighbourhood_cubic", "neighbourhood_normals",
           "plane_inlier_counts", "plane_inlier_scatter", "regrow_candidates",
           "regrow_labels", "row_mean", "support_split"]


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
                    cell_start, cell_cyl, c_uv, lo, hi, r2):  # pragma: no cover - compiled
    """Points inside each vertical cylinder, one pass over the points.

    A point's in-plane coordinates are ``basis @ p``, its height ``normal . p + offset``.
    The plane is cut into square cells ``cell_m`` wide from ``origin`` (``nrow`` x
    ``ncol``); the cylinders touching cell ``c`` are ``cell_cyl[cell_start[c]:
    cell_start[c + 1]]``. A cylinder counts a point within ``sqrt(r2)`` of its axis
    ``c_uv`` and between its ``lo`` and ``hi`` heights. A point outside the grid, in a cell
    without cylinders or outside the cell's height band is dropped at once; a non-finite
    one never counts.
    """
    counts = np.zeros(len(c_uv))
    inv = 1.0 / cell_m
    ncell = nrow * ncol
    cell_lo = np.full(ncell, np.inf)
    cell_hi = np.full(ncell, -np.inf)
    for cell in range(ncell):
        for q in range(cell_start[cell], cell_start[cell + 1]):
            c = cell_cyl[q]
            cell_lo[cell] = min(cell_lo[cell], lo[c])
            cell_hi[cell] = max(cell_hi[cell], hi[c])
    for p in range(points.shape[0]):
        x, y, z = points[p, 0], points[p, 1], points[p, 2]
        u = (x * basis[0, 0] + y * basis[0, 1]) + z * basis[0, 2]
        v = (x * basis[1, 0] + y * basis[1, 1]) + z * basis[1, 2]
        t0 = (u - origin[0]) * inv
        t1 = (v - origin[1]) * inv
        if not (t0 >= 0 and t0 < nrow and t1 >= 0 and t1 < ncol):
            continue
        cell = int(t0) * ncol + int(t1)
        q0, q1 = cell_start[cell], cell_start[cell + 1]
        if q0 == q1:
            continue
        hp = ((x * normal[0] + y * normal[1]) + z * normal[2]) + offset
        if not (hp >= cell_lo[cell] and hp <= cell_hi[cell]):
            continue
        for q in range(q0, q1):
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


@njit(cache=True, nogil=True)
def label_pixels(labels, n_labels):  # pragma: no cover - compiled
    """Pixels of every label ``1..n_labels``, grouped by label, row-major within each.

    Returns ``start`` (n_labels + 2,) and ``rows``, ``cols``: label ``k``'s pixels are
    ``rows[start[k]:start[k + 1]]``, ``cols[...]`` (as ``np.nonzero(labels == k)``);
    ``start[0] == start[1] == 0`` (label 0 is no facet and not listed).
    """
    H, W = labels.shape
    count = np.zeros(n_labels + 2, np.int64)
    for i in range(H):
        for j in range(W):
            k = labels[i, j]
            if k > 0:
                count[k + 1] += 1
    start = np.cumsum(count)
    fill = start.copy()
    rows = np.empty(start[-1], np.int64)
    cols = np.empty(start[-1], np.int64)
    for i in range(H):
        for j in range(W):
            k = labels[i, j]
            if k > 0:
                rows[fill[k]] = i
                cols[fill[k]] = j
                fill[k] += 1
    return start, rows, cols


@njit(cache=True, nogil=True)
def regrow_candidates(labels, fillable, near, depth, ray_x, ray_y):  # pragma: no cover
    """The unlabelled ``fillable`` pixels ``near`` a label, row-major: their coordinates in
    the image padded by one pixel, and their camera-frame points ``z [ray_x, ray_y, 1]``."""
    H, W = labels.shape
    n = 0
    for i in range(H):
        for j in range(W):
            if fillable[i, j] and near[i, j] and labels[i, j] == 0:
                n += 1
    rr = np.empty(n, np.int64)
    cc = np.empty(n, np.int64)
    P = np.empty((n, 3))
    m = 0
    for i in range(H):
        for j in range(W):
            if fillable[i, j] and near[i, j] and labels[i, j] == 0:
                z = np.float64(depth[i, j])
                rr[m] = i + 1
                cc[m] = j + 1
                P[m, 0] = z * ray_x[j]
                P[m, 1] = z * ray_y[i]
                P[m, 2] = z
                m += 1
    return rr, cc, P


@njit(cache=True, nogil=True)
def colour_steps(lab, lightness_weight, threshold2):  # pragma: no cover - compiled
    """Pixels whose colour differs from the pixels two apart (left/right or up/down) by
    more than ``sqrt(threshold2)``: squared CIE76 distance in float32 on ``lab`` (H, W, 3)
    float32, its lightness scaled by ``lightness_weight``. The one-pixel frame is never an
    edge in the direction it cannot look."""
    H, W = lab.shape[0], lab.shape[1]
    w = np.float32(lightness_weight)
    out = np.zeros((H, W), np.uint8)
    for i in range(H):
        for j in range(W):
            dx2 = np.float32(0.0)
            if 0 < j < W - 1:
                a = lab[i, j + 1, 0] * w - lab[i, j - 1, 0] * w
                b = lab[i, j + 1, 1] - lab[i, j - 1, 1]
                c = lab[i, j + 1, 2] - lab[i, j - 1, 2]
                dx2 = (a * a + b * b) + c * c
            dy2 = np.float32(0.0)
            if 0 < i < H - 1:
                a = lab[i + 1, j, 0] * w - lab[i - 1, j, 0] * w
                b = lab[i + 1, j, 1] - lab[i - 1, j, 1]
                c = lab[i + 1, j, 2] - lab[i - 1, j, 2]
                dy2 = (a * a + b * b) + c * c
            if max(dx2, dy2) > threshold2:
                out[i, j] = 1
    return out


@njit(cache=True, nogil=True)
def plane_inlier_scatter(points_t, plane, threshold):  # pragma: no cover - compiled
    """Count, centroid and scatter matrix (sum of outer products about the centroid) of the
    points ``points_t`` (3, M) within ``threshold`` of ``plane`` [n, d]; two passes."""
    M = points_t.shape[1]
    x, y, z = points_t[0], points_t[1], points_t[2]
    a, b, c, d = plane[0], plane[1], plane[2], plane[3]
    n = 0
    sx = sy = sz = 0.0
    for p in range(M):
        if abs(((x[p] * a + y[p] * b) + z[p] * c) + d) < threshold:
            n += 1
            sx += x[p]
            sy += y[p]
            sz += z[p]
    cen = np.zeros(3)
    S = np.zeros((3, 3))
    if n == 0:
        return n, cen, S
    cen[0], cen[1], cen[2] = sx / n, sy / n, sz / n
    for p in range(M):
        if abs(((x[p] * a + y[p] * b) + z[p] * c) + d) < threshold:
            qx, qy, qz = x[p] - cen[0], y[p] - cen[1], z[p] - cen[2]
            S[0, 0] += qx * qx
            S[0, 1] += qx * qy
            S[0, 2] += qx * qz
            S[1, 1] += qy * qy
            S[1, 2] += qy * qz
            S[2, 2] += qz * qz
    S[1, 0], S[2, 0], S[2, 1] = S[0, 1], S[0, 2], S[1, 2]
    return n, cen, S


@njit(cache=True, nogil=True)
def neighbourhood_cubic(good, n, sx, sy, sz, sxx, syy, szz, sxy, syz, sxz):  # pragma: no cover
    """First half of the smallest eigenvector of each ``good`` pixel's neighbourhood
    covariance (closed form, see ``neighbourhood_normals``), from the box sums of the point
    moments.

    Returns ``cov`` (G, 6) [xx, yy, zz, xy, yz, xz], ``q`` and ``p`` (G,) and the argument
    of the characteristic cubic's arccos, clipped to [-1, 1] (G,). The arccos is left to
    numpy, whose vectorised arccos rounds differently from the scalar one.
    """
    h, w = good.shape
    G = 0
    for i in range(h):
        for j in range(w):
            if good[i, j]:
                G += 1
    cov = np.empty((G, 6))
    qs = np.empty(G)
    ps = np.empty(G)
    arg = np.empty(G)
    g = 0
    for i in range(h):
        for j in range(w):
            if not good[i, j]:
                continue
            inv = 1.0 / n[i, j]
            mx, my, mz = sx[i, j] * inv, sy[i, j] * inv, sz[i, j] * inv
            a = sxx[i, j] * inv - mx * mx
            b = syy[i, j] * inv - my * my
            c = szz[i, j] * inv - mz * mz
            d = sxy[i, j] * inv - mx * my
            e = syz[i, j] * inv - my * mz
            f = sxz[i, j] * inv - mx * mz
            cov[g, 0], cov[g, 1], cov[g, 2], cov[g, 3], cov[g, 4], cov[g, 5] = a, b, c, d, e, f
            q = (a + b + c) / 3.0
            p1 = (d * d + e * e) + f * f
            aq, bq, cq = a - q, b - q, c - q
            p = np.sqrt((((aq * aq + bq * bq) + cq * cq) + 2.0 * p1) / 6.0)
            ip = 1.0 / p if p > 0 else 0.0
            aq, bq, cq, dd, ee, ff = aq * ip, bq * ip, cq * ip, d * ip, e * ip, f * ip
            det_b = (aq * (bq * cq - ee * ee) - dd * (dd * cq - ee * ff)) + ff * (dd * ee - bq * ff)
            qs[g], ps[g] = q, p
            arg[g] = min(max(det_b / 2.0, -1.0), 1.0)
            g += 1
    return cov, qs, ps, arg


@njit(cache=True, nogil=True)
def neighbourhood_normals(good, P, cov, q, p, phi, shift):  # pragma: no cover - compiled
    """Second half: the eigenvalue ``q + 2 p cos(phi + shift)``, the eigenvector as the
    longest cross product of two rows of ``C - lambda I``, turned toward the camera (at the
    origin, ``P`` the cell points). Writes the (h, w, 3) normals and clears ``good`` (in
    place) where the vector is degenerate."""
    h, w = good.shape
    normals = np.zeros((h, w, 3))
    g = 0
    for i in range(h):
        for j in range(w):
            if not good[i, j]:
                continue
            a, b, c, d, e, f = cov[g, 0], cov[g, 1], cov[g, 2], cov[g, 3], cov[g, 4], cov[g, 5]
            lam = q[g] + 2.0 * p[g] * np.cos(phi[g] + shift)
            al, bl, cl = a - lam, b - lam, c - lam
            v0 = (d * e - f * bl, f * d - al * e, al * bl - d * d)
            v1 = (d * cl - f * e, f * f - al * cl, al * e - d * f)
            v2 = (bl * cl - e * e, e * f - d * cl, d * e - bl * f)
            n01 = (v0[0] * v0[0] + v0[1] * v0[1]) + v0[2] * v0[2]
            n02 = (v1[0] * v1[0] + v1[1] * v1[1]) + v1[2] * v1[2]
            n12 = (v2[0] * v2[0] + v2[1] * v2[1]) + v2[2] * v2[2]
            vx, vy, vz, best = v0[0], v0[1], v0[2], n01
            if n02 > n01:
                vx, vy, vz, best = v1[0], v1[1], v1[2], n02
            if n12 > best:
                vx, vy, vz, best = v2[0], v2[1], v2[2], n12
            inv = 1.0 / np.sqrt(best) if best > 0 else 0.0
            vx, vy, vz = vx * inv, vy * inv, vz * inv
            if (vx * P[i, j, 0] + vy * P[i, j, 1]) + vz * P[i, j, 2] > 0:
                vx, vy, vz = vx * -1.0, vy * -1.0, vz * -1.0
            normals[i, j, 0], normals[i, j, 1], normals[i, j, 2] = vx, vy, vz
            good[i, j] = ((vx * vx + vy * vy) + vz * vz) > 0.25
            g += 1
    return normals


@njit(cache=True, nogil=True)
def cell_points_2x2(depth, valid, ray_x, ray_y):  # pragma: no cover - compiled
    """``surface._cell_points`` at scale 2 for float32 depth: the mean valid depth of each
    2x2 cell (summed as OpenCV's INTER_AREA sums an exact factor of 2) on the ray through
    the cell centre. Returns points (h, w, 3) float64 and ok (h, w)."""
    h, w = depth.shape[0] // 2, depth.shape[1] // 2
    P = np.zeros((h, w, 3))
    ok = np.zeros((h, w), np.bool_)
    quarter = np.float32(0.25)
    one, zero = np.float32(1.0), np.float32(0.0)
    for i in range(h):
        for j in range(w):
            r, c = 2 * i, 2 * j
            v00 = one if valid[r, c] else zero
            v01 = one if valid[r, c + 1] else zero
            v10 = one if valid[r + 1, c] else zero
            v11 = one if valid[r + 1, c + 1] else zero
            v = ((v00 + v01) + (v10 + v11)) * quarter
            if not v > 0:
                continue
            z = (((depth[r, c] * v00) + (depth[r, c + 1] * v01))
                 + ((depth[r + 1, c] * v10) + (depth[r + 1, c + 1] * v11))) * quarter
            zc = np.float64(z / v)
            ok[i, j] = True
            P[i, j, 0] = zc * ray_x[j]
            P[i, j, 1] = zc * ray_y[i]
            P[i, j, 2] = zc
    return P, ok


@njit(cache=True, nogil=True)
def support_split(depth, ray_x, ray_y, m, offset, distance):  # pragma: no cover - compiled
    """Height of every pixel above the support plane, from camera coordinates:
    ``depth (m . [ray_x, ray_y, 1]) + offset``; returns the valid pixels below ``distance``
    (the support) as a bool image."""
    H, W = depth.shape
    support = np.zeros((H, W), np.bool_)
    for i in range(H):
        for j in range(W):
            d = depth[i, j]
            if d > 0:
                height = np.float64(d) * ((m[0] * ray_x[j] + m[1] * ray_y[i]) + m[2]) + offset
                support[i, j] = height < distance
    return support


@njit(cache=True, nogil=True)
def facet_masks(labels, keep):  # pragma: no cover - compiled
    """(F, H, W) bool masks of the labels ``keep[0..F-1]``, in one pass over the labels."""
    H, W = labels.shape
    n_labels = 0
    for k in keep:
        n_labels = max(n_labels, k)
    slot = np.full(n_labels + 1, -1, np.int64)
    for f in range(len(keep)):
        slot[keep[f]] = f
    out = np.zeros((len(keep), H, W), np.bool_)
    for i in range(H):
        for j in range(W):
            k = labels[i, j]
            if 0 < k <= n_labels and slot[k] >= 0:
                out[slot[k], i, j] = True
    return out


@njit(cache=True, nogil=True)
def discontinuity_masks(depth, threshold):  # pragma: no cover - compiled
    """Both sides of the depth discontinuities (``surface.discontinuity_sides``) for float32
    ``depth`` (0 = missing) and a float32 ``threshold``: the 3x3 maximum over every in-image
    neighbour (missing = 0 never wins), the minimum over the valid ones; separably, a row
    pass then a column pass, on contiguous rows."""
    H, W = depth.shape
    big = np.float32(1e6)
    hmax = np.empty((H, W), np.float32)
    hmin = np.empty((H, W), np.float32)
    for i in range(H):
        row = depth[i]
        for j in range(W):
            a = row[j]
            mx = a
            mn = a if a > 0 else big
            if j > 0:
                b = row[j - 1]
                mx = max(mx, b)
                mn = min(mn, b if b > 0 else big)
            if j < W - 1:
                b = row[j + 1]
                mx = max(mx, b)
                mn = min(mn, b if b > 0 else big)
            hmax[i, j] = mx
            hmin[i, j] = mn
    near = np.zeros((H, W), np.bool_)
    far = np.zeros((H, W), np.bool_)
    for i in range(H):
        i0, i1 = max(i - 1, 0), min(i + 1, H - 1)
        for j in range(W):
            d = depth[i, j]
            mx = max(max(hmax[i0, j], hmax[i, j]), hmax[i1, j])
            mn = min(min(hmin[i0, j], hmin[i, j]), hmin[i1, j])
            f = (d > 0) & (d - mn > threshold)
            far[i, j] = f
            near[i, j] = (d > 0) & (~f) & (mx - d > threshold)
    return near, far


@njit(cache=True, nogil=True)
def row_mean(points):  # pragma: no cover - compiled
    """Mean of the rows of (N, 3) ``points`` (N > 0), summed in row order as numpy sums
    ``points.mean(axis=0)``."""
    s = np.zeros(3)
    for i in range(points.shape[0]):
        for k in range(3):
            s[k] += points[i, k]
    return s / points.shape[0]
