"""Regions of the facet pipeline (steps 4-5b): connected regions of continuous colour in
the mean-shift image, labels brought back to full resolution and regrown along their
planes, and leftover regions of thin curved objects."""

from __future__ import annotations

import cv2
import numpy as np

from pile_task.perception.kernels import colour_border, label_sums, regrow_candidates, regrow_labels

__all__ = ["any_in_cells", "colour_regions", "residual_regions", "upsample_labels",
           "label_planes", "regrow"]


def any_in_cells(mask: np.ndarray, scale: int) -> np.ndarray:
    """(h, w) bool: True where any full-resolution pixel of the cell is True."""
    if scale == 1:
        return mask.copy()
    H, W = mask.shape
    h, w = H // scale, W // scale
    m = mask[: h * scale, : w * scale].astype(np.uint8) * np.uint8(255)
    # INTER_AREA over an exact factor is the cell mean; any 255 in it makes it > 0
    return cv2.resize(m, (w, h), interpolation=cv2.INTER_AREA) > 0


def colour_regions(
    filtered: np.ndarray, blocked: np.ndarray, edge_levels: int, min_area: int
) -> np.ndarray:
    """4-connected regions of continuous colour that avoid ``blocked`` pixels.

    A pixel is a border when its colour differs from its right or lower neighbour by more
    than ``edge_levels`` in some channel; borders are one pixel thick and are regrown later.
    Regions under ``min_area`` pixels (slivers along creases) are unlabelled so that their
    neighbours can grow into them.
    """
    border = colour_border(np.ascontiguousarray(filtered), np.ascontiguousarray(blocked, dtype=bool),
                           int(edge_levels))
    _, labels, stats, _ = cv2.connectedComponentsWithStats(
        (~border).astype(np.uint8), connectivity=4, ltype=cv2.CV_32S
    )
    small = stats[:, cv2.CC_STAT_AREA] < min_area
    small[0] = True  # background label
    labels[small[labels]] = 0
    return labels


def residual_regions(labels: np.ndarray, free: np.ndarray, min_pixels: int,
                     max_contact_fraction: float) -> np.ndarray:
    """Add the 8-connected unlabelled ``free`` regions of at least ``min_pixels`` whose
    one-pixel ring touches existing labels on at most ``max_contact_fraction`` of its length (a
    crease between two facets touches them all along: not a new facet)."""
    rest = (labels == 0) & free
    n, comp, stats, _ = cv2.connectedComponentsWithStats(rest.astype(np.uint8), connectivity=8,
                                                         ltype=cv2.CV_32S)
    out = labels.copy()
    nxt = int(labels.max()) + 1
    kernel = np.ones((3, 3), np.uint8)
    H, W = labels.shape
    # thousands of specks: keep the loop over the large components only
    for k in np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= min_pixels) + 1:
        x, y, w, h = (int(stats[k, i]) for i in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP,
                                                 cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
        y0, y1, x0, x1 = max(0, y - 1), min(H, y + h + 1), max(0, x - 1), min(W, x + w + 1)
        mine = comp[y0:y1, x0:x1] == k
        ring = (cv2.dilate(mine.astype(np.uint8), kernel) > 0) & ~mine
        if not ring.any() or float(np.mean(labels[y0:y1, x0:x1][ring] > 0)) > max_contact_fraction:
            continue
        out[y0:y1, x0:x1][mine] = nxt
        nxt += 1
    return out


def upsample_labels(labels: np.ndarray, shape: tuple[int, int], scale: int) -> np.ndarray:
    """Working-resolution ``labels`` (h, w) brought to full resolution ``shape`` (H, W): each
    pixel takes the label of the ``scale`` x ``scale`` cell it lies in (the last row or column
    of cells for pixels past the grid)."""
    if scale == 1:
        return labels.copy()
    H, W = shape
    h, w = labels.shape
    if (H, W) == (h * scale, w * scale):  # the usual exact factor: a block copy per cell
        return np.repeat(np.repeat(labels, scale, axis=0), scale, axis=1)
    rows = np.minimum(np.arange(H) // scale, labels.shape[0] - 1)
    cols = np.minimum(np.arange(W) // scale, labels.shape[1] - 1)
    return labels[rows[:, None], cols[None, :]]


def label_planes(labels_lo, points_lo, normals_lo, normals_valid, n_labels):
    """Plane ``[n, d]`` of every label from its working-resolution points and normals.

    Returns
    -------
    (n_labels + 1, 4) float64; row 0 (no label) is zero.
    """
    cnt, c, n = label_sums(np.ascontiguousarray(labels_lo), np.ascontiguousarray(normals_valid),
                           np.ascontiguousarray(points_lo, dtype=np.float64),
                           np.ascontiguousarray(normals_lo, dtype=np.float64), int(n_labels))
    cnt = np.maximum(cnt, 1)
    c /= cnt[:, None]
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    planes = np.hstack([n, -np.einsum("ij,ij->i", n, c)[:, None]])
    planes[0] = 0.0
    return planes


def regrow(labels, fillable, steps, planes, depth, ray_x, ray_y, tol_m):
    """Grow labels by up to ``steps`` pixels into unlabelled ``fillable`` pixels.

    A pixel joins a neighbouring label only if its 3-D point is within ``tol_m`` of that
    label's plane (``planes``, camera frame), and of two candidates (a crease between two
    faces) the closer one, so a face does not spill over its crease onto the next face.
    Works on the list of candidate pixels (those within ``steps`` of a label), not the image.
    """
    H, W = labels.shape
    size = 2 * steps + 1
    near = cv2.dilate((labels > 0).astype(np.uint8), np.ones((size, size), np.uint8)) > 0
    rr, cc, P = regrow_candidates(np.ascontiguousarray(labels), np.ascontiguousarray(fillable),
                                  near, np.ascontiguousarray(depth), np.asarray(ray_x, np.float64),
                                  np.asarray(ray_y, np.float64))
    if len(rr) == 0:
        return labels
    lab = np.zeros((H + 2, W + 2), labels.dtype)  # zero border: no bounds checks in the kernel
    lab[1:-1, 1:-1] = labels
    lab = regrow_labels(lab, rr, cc, P, np.ascontiguousarray(planes, dtype=np.float64),
                        int(steps), float(tol_m))
    return lab[1:-1, 1:-1]
