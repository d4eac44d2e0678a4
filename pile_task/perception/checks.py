"""Input checks shared by the sensor model and the perception pipeline.

Each check returns a clean float64/float32 array or raises ``ValueError("expected ..., got
...")`` so a caller learns what was expected and what came.
"""

from __future__ import annotations

import numpy as np


def describe_value(x) -> str:
    """What ``x`` is, for an error message: an array's shape and dtype, else its type's name."""
    if isinstance(x, np.ndarray):
        return f"array of shape {x.shape} and dtype {x.dtype}"
    return f"{type(x).__name__}"


#: The largest median valid depth a frame may have: a Kinect reads 0.5-4.5 m, outdoor
#: stereo and ToF sensors a few tens of metres; a frame in millimetres has a median of hundreds.
MAX_MEDIAN_DEPTH_M = 50.0


def check_depth(depth_m, name: str = "depth_m", allow_all_missing: bool = False) -> np.ndarray:
    """Return ``depth_m`` as (H, W) float32 with missing readings (NaN, inf, <= 0) set to 0.

    Raises
    ------
    ValueError
        Not a 2-D float32/float64 array, or (unless ``allow_all_missing``) no valid pixel.
    """
    if not isinstance(depth_m, np.ndarray) or depth_m.ndim != 2:
        raise ValueError(f"expected {name} as a 2-D (H, W) array in metres, got {describe_value(depth_m)}")
    if depth_m.dtype not in (np.float32, np.float64):
        raise ValueError(f"expected {name} of dtype float32 or float64 (metres), got {depth_m.dtype}")
    if min(depth_m.shape) < 3:
        raise ValueError(f"expected {name} at least 3x3 pixels, got shape {depth_m.shape}")
    d = depth_m.astype(np.float32, copy=True)
    bad = ~(d > 0)  # NaN and <= 0
    bad |= d == np.inf
    d[bad] = 0.0
    if not allow_all_missing and not d.any():
        raise ValueError(f"expected {name} with at least one valid (> 0, finite) pixel, got all missing")
    # a frame in millimetres passed every check above and came out as facets a hundred metres
    # long, or none at all; no depth camera reads its typical pixel beyond tens of metres. A
    # regular subsample tells metres from millimetres as well as every pixel, at a sixteenth of
    # the cost of the median (a sparse frame falls back to every pixel)
    sub = d[::4, ::4]
    valid = sub[sub > 0]
    if valid.size < 64:
        valid = d[d > 0]
    if valid.size and float(np.median(valid)) > MAX_MEDIAN_DEPTH_M:
        raise ValueError(f"expected {name} in metres (a median under {MAX_MEDIAN_DEPTH_M:g} m), got a median "
                         f"of {float(np.median(valid)):.4g}; millimetres? divide by 1000")
    return d


def check_K(K) -> np.ndarray:
    """Return the (3, 3) pinhole intrinsics as float64; finite, positive focal lengths."""
    K = np.asarray(K) if not isinstance(K, np.ndarray) else K
    if K.shape != (3, 3) or not np.issubdtype(K.dtype, np.number) or np.iscomplexobj(K):
        raise ValueError(f"expected K as a (3, 3) real numeric array, got {describe_value(K)}")
    K = K.astype(np.float64)
    if not np.all(np.isfinite(K)):
        raise ValueError(f"expected a finite K, got {K.tolist()}")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ValueError(f"expected positive focal lengths K[0,0], K[1,1], got {K[0, 0]}, {K[1, 1]}")
    # (u - cx) / fx overflows for a focal length like 1e-300 px and failed deep in numpy's
    # eigen-solver; no camera has a focal length under a micro-pixel
    if K[0, 0] < 1e-6 or K[1, 1] < 1e-6:
        raise ValueError(f"expected focal lengths of at least 1e-6 px, got {K[0, 0]}, {K[1, 1]}")
    # the back-projection uses fx, fy, cx, cy only: a skew or another last row would be
    # silently ignored
    if K[2, 0] != 0 or K[2, 1] != 0 or K[2, 2] != 1 or K[1, 0] != 0 or abs(K[0, 1]) > 1e-9 * K[0, 0]:
        raise ValueError(f"expected a pinhole K [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], got {K.tolist()}")
    return K


def check_cam2world(cam2world, tol: float = 1e-5) -> np.ndarray:
    """Return a rigid (4, 4) camera-to-world transform as float64.

    Rigid: finite, orthonormal rotation with determinant +1, last row ``0 0 0 1``.
    """
    T = np.asarray(cam2world) if not isinstance(cam2world, np.ndarray) else cam2world
    if T.shape != (4, 4) or not np.issubdtype(T.dtype, np.number) or np.iscomplexobj(T):
        raise ValueError(f"expected cam2world as a (4, 4) real numeric array, got {describe_value(T)}")
    T = T.astype(np.float64)
    if not np.all(np.isfinite(T)):
        raise ValueError("expected a finite cam2world, got non-finite entries")
    R = T[:3, :3]
    if (
        not np.allclose(T[3], [0, 0, 0, 1], atol=tol)
        or not np.allclose(R.T @ R, np.eye(3), atol=tol)
        or np.linalg.det(R) < 0
    ):
        raise ValueError(
            "expected a rigid cam2world (orthonormal rotation, det +1, last row 0 0 0 1), "
            f"got {np.round(T, 6).tolist()}"
        )
    return T


def check_plane(plane, name: str = "support_plane") -> np.ndarray:
    """Return a plane ``[nx, ny, nz, d]`` (``n . x + d = 0``) as float64 with ``n`` unit."""
    try:
        p = np.asarray(plane, dtype=np.float64) if not isinstance(plane, np.ndarray) else plane
    except (TypeError, ValueError):  # "abc": numpy's "could not convert string to float"
        raise ValueError(f"expected {name} as a finite (4,) [nx, ny, nz, d], got {plane!r:.60}") from None
    if p.shape != (4,) or p.dtype.kind not in "iuf" or not np.all(np.isfinite(p)):
        raise ValueError(f"expected {name} as a finite (4,) [nx, ny, nz, d], got {describe_value(p)}")
    p = p.astype(np.float64)
    norm = np.linalg.norm(p[:3])
    if norm < 1e-9:
        raise ValueError(f"expected {name} with a non-zero normal, got {p.tolist()}")
    return p / norm


def check_points(points, name: str, drop_nonfinite: bool = True) -> np.ndarray:
    """Return an (M, 3) float64 point array with non-finite rows removed (kept when
    ``drop_nonfinite`` is False: for a consumer that skips them itself)."""
    p = np.asarray(points) if not isinstance(points, np.ndarray) else points
    if p.ndim != 2 or p.shape[1] != 3 or not np.issubdtype(p.dtype, np.number):
        raise ValueError(f"expected {name} as an (M, 3) numeric array, got {describe_value(p)}")
    p = p.astype(np.float64, copy=False)
    if not drop_nonfinite or np.isfinite(p).all():
        return p
    return p[np.all(np.isfinite(p), axis=1)]
