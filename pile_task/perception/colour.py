"""Colour edges: a discontinuity cue from the RGB image, so that touching objects of
different colours split where depth and normals run on smoothly (a bottle against a toy).

Edges are where the colour changes by more than a threshold (CIE76 difference in Lab, with
the lightness weighted down so shading and soft shadows on one surface count less than a
change of hue) between pixels two apart, on a median-filtered image; only long edges are
kept, so print and texture on one object (short strokes) do not shatter its facet.
"""

from __future__ import annotations

import cv2
import numpy as np

from pile_task.perception.kernels import colour_steps

__all__ = ["colour_edges"]


def colour_edges(rgb: np.ndarray, delta_e: float = 20.0, min_pixels: int = 60,
                 lightness_weight: float = 0.5, median_px: int = 5) -> np.ndarray:
    """Long colour edges of an image.

    Parameters
    ----------
    rgb : (H, W, 3) uint8
    delta_e : float
        Colour difference (Lab units, lightness weighted by ``lightness_weight``) between
        pixels two apart, across rows or columns, above which a pixel is on an edge.
    min_pixels : int
        Connected edges (8-connected) with fewer pixels are dropped: texture, not outlines.
    lightness_weight : float
        Weight of the lightness difference, in [0, 1].
    median_px : int
        Aperture of the median filter before the comparison (odd; 1 = none).

    Returns
    -------
    (H, W) bool
    """
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        got = f"shape {rgb.shape} dtype {rgb.dtype}" if isinstance(rgb, np.ndarray) else type(rgb).__name__
        raise ValueError(f"expected rgb as (H, W, 3) uint8, got {got}")
    if delta_e <= 0 or not 0.0 <= lightness_weight <= 1.0 or median_px < 1 or median_px % 2 == 0:
        raise ValueError(f"expected delta_e > 0, lightness_weight in [0, 1] and an odd median_px, "
                         f"got {delta_e}, {lightness_weight}, {median_px}")
    img = cv2.medianBlur(rgb, int(median_px)) if median_px > 1 else rgb
    # one float32 image, not two: the cast and the scaling in one pass (the same values)
    lab = cv2.cvtColor(np.multiply(img, np.float32(1.0 / 255.0), dtype=np.float32), cv2.COLOR_RGB2Lab)
    # the differences two pixels apart, both directions, in one compiled pass (float32)
    edges = colour_steps(lab, np.float32(lightness_weight), np.float32(delta_e) ** 2)
    if min_pixels > 1 and edges.any():
        n, comp, stats, _ = cv2.connectedComponentsWithStats(edges, connectivity=8, ltype=cv2.CV_32S)
        keep = stats[:, cv2.CC_STAT_AREA] >= int(min_pixels)
        keep[0] = False
        return keep[comp]
    return edges.astype(bool)
