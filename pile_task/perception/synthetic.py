"""Closed-form depth rendering of analytic scenes (planes, boxes, cylinders).

Used by the perception tests and the benchmark: the ground truth of every facet (its centre,
normal, extent) is known exactly, so the pipeline can be checked without a simulator.

All poses are in the world frame (z up); cameras follow OpenCV axes (x right, y down,
z forward). Depth is the camera z coordinate in metres, 0 where a ray hits nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: Kinect v1 default intrinsics at 640x480 (facts sheet): fx = fy = 525, c = (319.5, 239.5).
KINECT_K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Plane:
    """Infinite plane ``normal . x + offset = 0`` (world frame, ``normal`` unit)."""

    normal: tuple = (0.0, 0.0, 1.0)
    offset: float = 0.0


@dataclass(frozen=True)
class Box:
    """Oriented box.

    Attributes
    ----------
    center : (3,) world position of the box centre, metres.
    size : (3,) full edge lengths along the box's own x, y, z axes, metres.
    yaw : rotation about world z, radians (the box's z axis stays vertical).
    """

    center: tuple
    size: tuple
    yaw: float = 0.0

    def rotation(self) -> np.ndarray:
        """(3, 3) rotation of the box's axes into the world frame (``yaw`` about z)."""
        return rot_z(self.yaw)


@dataclass(frozen=True)
class Cylinder:
    """Finite solid cylinder lying with its axis horizontal (rotated by ``yaw`` about z).

    Attributes
    ----------
    center : (3,) world position of the axis midpoint, metres.
    radius : metres.
    length : full length along the axis, metres.
    yaw : angle of the axis from world x about world z, radians.
    """

    center: tuple
    radius: float
    length: float
    yaw: float = 0.0

    def axis(self) -> np.ndarray:
        """(3,) unit direction of the cylinder's axis, horizontal at heading ``yaw``."""
        return np.array([np.cos(self.yaw), np.sin(self.yaw), 0.0])


def rot_z(angle_rad: float) -> np.ndarray:
    """(3, 3) rotation about z by ``angle_rad``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def look_at_cam2world(eye_world, target_world, up_world=(0.0, 1.0, 0.0)) -> np.ndarray:
    """(4, 4) camera-to-world pose of a camera at ``eye_world`` looking at ``target_world``.

    OpenCV axes: camera z toward the target, camera y as close as possible to ``-up_world``
    (image rows grow away from ``up_world``).
    """
    eye = np.asarray(eye_world, dtype=np.float64)
    z = np.asarray(target_world, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    up = np.asarray(up_world, dtype=np.float64)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking along up: pick any perpendicular
        x = np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, eye
    return T


def _rays_world(K: np.ndarray, cam2world: np.ndarray, shape: tuple[int, int]):
    """Ray origin (3,) and directions (H, W, 3) scaled so that camera-z of the ray is 1."""
    H, W = shape
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    d_cam = np.stack(
        [(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1
    )
    return cam2world[:3, 3].copy(), d_cam @ cam2world[:3, :3].T


def _hit_plane(o, d, plane: Plane):
    n = np.asarray(plane.normal, dtype=np.float64)
    denom = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -(o @ n + plane.offset) / denom
    t = np.where((np.abs(denom) > 1e-12) & (t > 0), t, np.inf)
    return t, np.broadcast_to(n, d.shape)


def _hit_box(o, d, box: Box):
    R = box.rotation()
    half = 0.5 * np.asarray(box.size, dtype=np.float64)
    o_b = (o - np.asarray(box.center)) @ R  # into the box frame
    d_b = d @ R
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d_b
        t1 = (-half - o_b) * inv
        t2 = (half - o_b) * inv
    t_near = np.nanmax(np.minimum(t1, t2), axis=-1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (t_near <= t_far) & (t_near > 0)
    t = np.where(hit, t_near, np.inf)
    # the face hit is the slab whose entry time is t_near
    face = np.argmax(np.minimum(t1, t2), axis=-1)
    sign = -np.sign(np.take_along_axis(d_b, face[..., None], axis=-1))[..., 0]
    n_b = np.zeros(d.shape)
    np.put_along_axis(n_b, face[..., None], sign[..., None], axis=-1)
    return t, n_b @ R.T


def _hit_cylinder(o, d, cyl: Cylinder):
    a = cyl.axis()
    c = np.asarray(cyl.center, dtype=np.float64)
    oc = o - c
    d_par = d @ a
    d_perp = d - d_par[..., None] * a
    oc_par = oc @ a
    oc_perp = oc - oc_par * a
    A = np.einsum("...i,...i->...", d_perp, d_perp)
    B = 2.0 * (d_perp @ oc_perp)
    C = oc_perp @ oc_perp - cyl.radius**2
    disc = B * B - 4 * A * C
    with np.errstate(invalid="ignore", divide="ignore"):
        t_side = (-B - np.sqrt(disc)) / (2 * A)
    s = oc_par + t_side * d_par
    side_ok = (disc >= 0) & (t_side > 0) & (np.abs(s) <= 0.5 * cyl.length)
    t = np.where(side_ok, t_side, np.inf)
    p = o + t_side[..., None] * d
    n = p - c - (s[..., None] * a)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    n = np.where(side_ok[..., None], n, 0.0)
    for sgn in (1.0, -1.0):  # end caps
        with np.errstate(divide="ignore", invalid="ignore"):
            t_cap = (sgn * 0.5 * cyl.length - oc_par) / d_par
        q = oc + t_cap[..., None] * d
        q_perp = q - (q @ a)[..., None] * a
        cap_ok = (t_cap > 0) & (np.einsum("...i,...i->...", q_perp, q_perp) <= cyl.radius**2)
        closer = cap_ok & (t_cap < t)
        t = np.where(closer, t_cap, t)
        n = np.where(closer[..., None], sgn * a, n)
    return t, n


def render_depth(
    shapes, K: np.ndarray, cam2world: np.ndarray, shape: tuple[int, int] = (480, 640)
):
    """Ray-cast a list of analytic shapes.

    Parameters
    ----------
    shapes : list of Plane, Box or Cylinder
    K : (3, 3) intrinsics
    cam2world : (4, 4) camera pose, OpenCV axes
    shape : (H, W)

    Returns
    -------
    depth_m : (H, W) float32
        Camera-z depth in metres, 0 where no shape is hit.
    ids : (H, W) int32
        Index into ``shapes`` of the visible shape, -1 where none.
    normals_world : (H, W, 3) float64
        Unit outward surface normal of the visible shape (0 where none).
    """
    o, d = _rays_world(np.asarray(K, float), np.asarray(cam2world, float), shape)
    best = np.full(shape, np.inf)
    ids = np.full(shape, -1, dtype=np.int32)
    normals = np.zeros(shape + (3,))
    for k, s in enumerate(shapes):
        if isinstance(s, Plane):
            t, n = _hit_plane(o, d, s)
        elif isinstance(s, Box):
            t, n = _hit_box(o, d, s)
        elif isinstance(s, Cylinder):
            t, n = _hit_cylinder(o, d, s)
        else:
            raise ValueError(f"expected Plane, Box or Cylinder, got {type(s).__name__}")
        closer = t < best
        best = np.where(closer, t, best)
        ids[closer] = k
        normals[closer] = n[closer]
    # rays have camera-z 1, so the ray parameter is the depth
    depth = np.where(np.isfinite(best), best, 0.0).astype(np.float32)
    return depth, ids, normals


def cluttered_scene(rng: np.random.Generator, n_boxes: int = 12, n_cylinders: int = 6):
    """A table (z = 0) with randomly placed boxes and lying cylinders in a 0.6 m square.

    Returns
    -------
    shapes : list
        ``[Plane, boxes..., cylinders...]``
    """
    shapes: list = [Plane()]
    for _ in range(n_boxes):
        size = rng.uniform([0.04, 0.04, 0.03], [0.15, 0.10, 0.12])
        x, y = rng.uniform(-0.3, 0.3, size=2)
        shapes.append(Box((x, y, size[2] / 2), tuple(size), float(rng.uniform(0, np.pi))))
    for _ in range(n_cylinders):
        r = float(rng.uniform(0.025, 0.05))
        x, y = rng.uniform(-0.3, 0.3, size=2)
        shapes.append(
            Cylinder((x, y, r), r, float(rng.uniform(0.08, 0.2)), float(rng.uniform(0, np.pi)))
        )
    return shapes


#: indices into :func:`table_in_room`'s shapes
ROOM_FLOOR, ROOM_TABLE, ROOM_LEGS, ROOM_OBJECTS = 0, 1, (2, 3, 4, 5), (6, 7, 8)
#: camera positions and targets (world, m) of :func:`table_in_room` from a standing height
ROOM_VIEWS = (((0.0, -1.4, 0.55), (0.0, 0.4, -0.7)), ((0.5, -1.2, 0.7), (0.0, 0.3, -0.6)),
              ((0.8, -0.8, 0.3), (-0.2, 0.4, -0.6)), ((-0.3, -1.0, 0.4), (0.0, 0.5, -0.5)),
              ((0.0, -0.9, 0.9), (0.0, 0.2, -0.4)))


def table_in_room(rng: np.random.Generator, eye_world, target_world, K: np.ndarray = KINECT_K,
                  shape: tuple[int, int] = (480, 640), floor_z_m: float = -0.75,
                  carpet_relief_m: float = 0.006):
    """A table seen obliquely in a room: a 0.9 x 0.6 m top at z = 0 on four legs over a
    carpeted floor at ``floor_z_m``, which fills most of a frame from a standing height; on
    the table two storage boxes (26 and 30 cm tall) and a small box. The carpet has a
    blotchy colour and a pile: a smooth random relief of ``carpet_relief_m`` standard
    deviation along the rays (the depth of a real carpet is not flat). Add the sensor's
    noise to the depth (:func:`pile_task.sensor.apply_kinect_noise`).

    Returns
    -------
    depth_m : (H, W) float32, ideal but for the carpet's relief
    ids : (H, W) int32, the shape seen (``ROOM_FLOOR``, ``ROOM_TABLE``, ``ROOM_LEGS``,
        ``ROOM_OBJECTS``), -1 where none
    rgb : (H, W, 3) uint8
    cam2world : (4, 4)
    normals_world : (H, W, 3)
    """
    shapes = [Plane((0.0, 0.0, 1.0), -float(floor_z_m)), Box((0.0, 0.0, -0.02), (0.9, 0.6, 0.04))]
    leg_m = -float(floor_z_m) - 0.04
    shapes += [Box((x, y, -0.04 - leg_m / 2), (0.04, 0.04, leg_m)) for x in (-0.4, 0.4) for y in (-0.25, 0.25)]
    shapes += [Box((-0.2, 0.05, 0.13), (0.34, 0.26, 0.26)), Box((0.22, 0.0, 0.15), (0.3, 0.3, 0.3), 0.3),
               Box((0.0, -0.2, 0.03), (0.1, 0.08, 0.06))]
    T = look_at_cam2world(eye_world, target_world, up_world=(0.0, 0.0, 1.0))
    depth, ids, normals = render_depth(shapes, K, T, shape)
    floor = ids == ROOM_FLOOR
    relief = _smooth_field(rng, depth.shape, 3.0)
    depth = np.where(floor & (depth > 0), depth + carpet_relief_m * relief, depth).astype(np.float32)
    carpet = np.clip(np.array([120.0, 100.0, 80.0]) + 40 * _smooth_field(rng, depth.shape, 2.0)[..., None], 0, 255)
    rgb = rng.integers(40, 220, (len(shapes), 3)).astype(np.uint8)[np.maximum(ids, 0)]
    rgb = np.where(floor[..., None], carpet.astype(np.uint8), rgb)
    return depth, ids, rgb, T, normals


def _smooth_field(rng: np.random.Generator, shape: tuple[int, int], sigma_px: float) -> np.ndarray:
    """A Gaussian random field of unit standard deviation, correlated over ``sigma_px``."""
    field = cv2.GaussianBlur(rng.standard_normal(shape).astype(np.float32), (0, 0), sigma_px)
    return field / field.std()


def top_down_camera(height_m: float = 1.0, tilt_rad: float = 0.0) -> np.ndarray:
    """(4, 4) pose of a camera ``height_m`` above the origin looking down, tilted about x.

    With ``tilt_rad`` > 0 the camera moves toward -y and looks back at the origin.
    """
    eye = np.array([0.0, -height_m * np.sin(tilt_rad), height_m * np.cos(tilt_rad)])
    return look_at_cam2world(eye, (0.0, 0.0, 0.0), up_world=(0.0, 1.0, 0.0))
