"""Launch poses of the primitives: where each starts, and the alternatives tried in order."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pile_task.perception.facet_shape import axis_chords
from pile_task.types import Facet, check_action

from .config import DEFAULT_PRIMITIVE_CONFIG, PrimitiveConfig
from .hand import first_contact, preshape_for_aperture


def push_direction(normal: np.ndarray, config: PrimitiveConfig = DEFAULT_PRIMITIVE_CONFIG) -> np.ndarray:
    """Unit push direction (world) for a facet with outward ``normal``.

    Into the facet along its normal, but raised to at most ``push_max_descent_rad`` below
    the horizontal: along the normal of a leaning object the push presses it into its
    supports (the table and whatever it leans on) and jams at the force limit. A facet facing
    up within ``push_flat_facet_rad`` has no horizontal direction and is pushed along its
    normal, as in the paper.
    """
    p = -_unit(np.asarray(normal, float))
    horiz = np.array([p[0], p[1], 0.0])
    hn = float(np.linalg.norm(horiz))
    if hn < math.sin(config.push_flat_facet_rad) or -p[2] <= math.sin(config.push_max_descent_rad):
        return p
    a = config.push_max_descent_rad
    return horiz / hn * math.cos(a) - np.array([0.0, 0.0, math.sin(a)])


@dataclass
class LaunchPose:
    """Where a primitive starts: TCP pose (world), hand pre-shape and motion directions."""

    tcp_world: np.ndarray  # (4, 4)
    flex_rad: float
    spread_rad: float
    approach_dir: np.ndarray  # unit, world: the palm normal, toward the facet
    pull_dir: np.ndarray | None = None  # unit, world, for pull: along the facet, toward the robot
    press_dir: np.ndarray | None = None  # unit, world, for pull: into the facet (-normal)
    #: angle between this pose's palm normal and the primitive's nominal one, rad
    deviation_rad: float = 0.0
    #: grasps: the lowest the fingertip ends go above the table top while closing, m
    #: (:func:`grasp_tip_floor_m`)
    tip_floor_m: float = 0.006
    #: grasps: height of the facet's highest point above the table top, m (None: unknown)
    facet_top_m: float | None = None


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not math.isfinite(n) or n < 1e-9:
        raise ValueError(f"expected a non-zero finite vector, got {v}")
    return v / n


def _check_facet(facet: Facet) -> None:
    for name in ("cog", "normal"):
        v = np.asarray(getattr(facet, name), float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"expected facet.{name} as 3 finite numbers, got {v}")
    axes = np.asarray(facet.axes, float)
    lengths = np.asarray(facet.lengths, float)
    if axes.shape != (2, 3) or lengths.shape != (2,) or not (
            np.all(np.isfinite(axes)) and np.all(np.isfinite(lengths))):
        raise ValueError(f"expected finite facet axes (2, 3) and lengths (2,), got {axes.shape}, {lengths.shape}")



#: A launch pose whose palm normal is further than this from the facet's inward normal would
#: touch the facet edge-on: not a candidate.
MAX_PALM_TO_FACET_RAD = math.radians(75.0)


def _faces(z: np.ndarray, n: np.ndarray) -> bool:
    """Whether a palm normal ``z`` faces a facet of normal ``n`` (MAX_PALM_TO_FACET_RAD)."""
    return float(np.dot(z, -n)) >= math.cos(MAX_PALM_TO_FACET_RAD)


_DOWN = np.array([0.0, 0.0, -1.0])


def facet_top_z_m(facet: Facet) -> float:
    """Height of the facet's highest point, m (its points, or its COG and extent)."""
    pts = np.asarray(facet.points_world, float)
    if pts.ndim == 2 and pts.shape[1] == 3 and len(pts):
        z = pts[:, 2][np.isfinite(pts[:, 2])]
        if z.size:
            return float(z.max())
    axes = np.asarray(facet.axes, float)
    return float(facet.cog[2] + 0.5 * np.sum(np.asarray(facet.lengths, float) * np.abs(axes[:, 2])))


def grasp_tip_floor_m(thickness_m: float, config: PrimitiveConfig = DEFAULT_PRIMITIVE_CONFIG) -> float:
    """How close the closing fingertips come to the table for an object ``thickness_m``
    thick (the facet's top height or its width, the smaller): the 8 mm fingertip pads must
    meet a thin object below its middle, so half its thickness less 6 mm, between
    ``tip_clearance_min_m`` and ``tip_clearance_m`` (a 1.5 cm branch: 2 mm; a 2.4 cm stick:
    6 mm)."""
    return float(np.clip(0.5 * float(thickness_m) - 0.006, config.tip_clearance_min_m, config.tip_clearance_m))


def is_wall_grasp(normal: np.ndarray, top_z_m: float | None,
                  config: PrimitiveConfig = DEFAULT_PRIMITIVE_CONFIG) -> bool:
    """Whether a grasp on a facet is taken from above although the facet is steep: a facet
    tilted ``grasp_wall_min_rad`` or more whose top is at most ``grasp_wall_max_top_m``
    above the table (the side of a low object: a side grasp would drive the fingers into
    the table, so the hand straddles the object from above instead)."""
    n = _unit(np.asarray(normal, float))
    # a wall faces sideways: a facet facing down (seen from below) is no wall
    return (top_z_m is not None and float(n[2]) <= math.cos(config.grasp_wall_min_rad)
            and float(np.hypot(n[0], n[1])) >= 0.5 and top_z_m <= config.grasp_wall_max_top_m)


def grasp_palm_normal(normal: np.ndarray, config: PrimitiveConfig = DEFAULT_PRIMITIVE_CONFIG,
                      top_z_m: float | None = None) -> np.ndarray:
    """Nominal palm normal (world, unit) of a grasp on a facet with outward ``normal``.

    The paper's palm parallel to the facet, except:

    - facets facing up within ``grasp_level_max_rad``: the palm is level (straight down). On
      a narrow object the pixel normals of its top facet lean toward the side face below it
      (a 5-pixel normal window is as wide as a 2.5 cm stick's top), and a palm following
      that lean puts one fingertip on the table while the others close over the object's top;
    - the steep side of a low object (:func:`is_wall_grasp`, needs ``top_z_m``): level too.
    """
    n = _unit(np.asarray(normal, float))
    if float(n[2]) >= math.cos(config.grasp_level_max_rad) or is_wall_grasp(n, top_z_m, config):
        return _DOWN.copy()
    return -n


def _nominal_palm_normal(n: np.ndarray, action: str, config: PrimitiveConfig,
                         top_z_m: float | None = None) -> np.ndarray:
    if action == "push":
        return push_direction(n, config)
    if action in ("grasp_p", "grasp_s"):
        return grasp_palm_normal(n, config, top_z_m)
    return -n


def _lean_down(z0: np.ndarray, lean_rad: float) -> np.ndarray:
    """``z0`` turned toward straight down by ``lean_rad`` (no further than down itself)."""
    ang = math.acos(float(np.clip(np.dot(z0, _DOWN), -1.0, 1.0)))
    if lean_rad <= 0.0 or ang < 1e-6 or ang > math.pi - 1e-6:  # (straight up: no unique way down)
        return z0
    t = min(lean_rad, ang)
    # slerp from z0 toward down by t
    return _unit((math.sin(ang - t) * z0 + math.sin(t) * _DOWN) / math.sin(ang))


def _palm_normal(n: np.ndarray, cog: np.ndarray, action: str, robot_base_world: np.ndarray,
                 config: PrimitiveConfig, tilt_rad: float, lean_rad: float = 0.0,
                 top_z_m: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(palm normal z, direction d toward the robot across it), both unit, world: the nominal
    normal leaned ``lean_rad`` toward straight down, then tilted ``tilt_rad`` toward the robot."""
    z0 = _lean_down(_nominal_palm_normal(n, action, config, top_z_m), lean_rad)
    d = np.asarray(robot_base_world, float) - cog
    d[2] = 0.0
    d = d - np.dot(d, z0) * z0  # toward the robot, across the palm's primary normal
    if np.linalg.norm(d) <= 1e-6:  # right above the base: any direction across the palm
        d = np.cross(z0, [0.0, 1.0, 0.0] if abs(z0[1]) < 0.9 else [1.0, 0.0, 0.0])
    d = _unit(d)
    return _unit(z0 * math.cos(tilt_rad) - d * math.sin(tilt_rad)), d


def grasp_centre(facet: Facet, k: int, config: PrimitiveConfig = DEFAULT_PRIMITIVE_CONFIG) -> np.ndarray:
    """Where a grasp closing along ``facet.axes[k]`` is centred: the COG, or, when the COG
    lies off the facet's chord along that axis (the points within
    ``grasp_chord_tolerance_m`` of the axis line all lie to one side of it, as on a ring or
    an arc), the chord's middle. Centred over a ring's hole, the fingers sized for the rim's
    width closed on nothing."""
    cog = np.asarray(facet.cog, float)
    axes = np.asarray(facet.axes, float)
    points = np.asarray(facet.points_world, float).reshape(-1, 3)
    lengths, middles = axis_chords(points, cog, axes, config.grasp_chord_tolerance_m)
    if len(points) < 2 or abs(middles[k]) <= 0.5 * lengths[k]:
        return cog
    return cog + middles[k] * axes[k]


def _closing_axis(axis: np.ndarray, length_m: float, n: np.ndarray, z: np.ndarray, wall: bool,
                  config: PrimitiveConfig) -> tuple[np.ndarray, float]:
    """The palm's x axis (unit, across the palm normal ``z``) for the facet ``axis`` of
    ``length_m``, and the grasp's half aperture before the margin."""
    x = axis - np.dot(axis, z) * z
    half_aperture = 0.5 * length_m * float(np.linalg.norm(x))
    if wall and np.linalg.norm(x) < 0.5:
        # the facet's axis runs up the wall: close across the wall, along its normal (the
        # object's thickness there is unseen: a nominal one)
        x = n - np.dot(n, z) * z
        half_aperture = config.grasp_wall_half_thickness_m
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.cross(z, [1.0, 0.0, 0.0])
    return _unit(x), half_aperture


def launch_pose(facet: Facet, action: str, robot_base_world: np.ndarray,
                config: PrimitiveConfig = DEFAULT_PRIMITIVE_CONFIG, tilt_rad: float = 0.0,
                flip: bool = False, lean_rad: float = 0.0) -> LaunchPose:
    """The launch pose of ``action`` on ``facet``: palm parallel to the facet over its COG.

    The palm's x axis (from F1/F2 toward F3, the closing direction at zero spread) lies
    along the principal axis for ``grasp_p`` and pushes/pulls, along the secondary axis for
    ``grasp_s``; the aperture comes from the facet's length along that axis. ``tilt_rad``
    turns the palm normal toward the robot (the hand then reaches over from the robot's
    side; used for pushes and pulls beyond the top-down reach). ``flip`` swaps the sides of
    F3 and F1/F2.

    Departures from "palm parallel, over the COG", each where the paper's definition fails
    in simulation: a push faces :func:`push_direction` (no steeper than
    ``push_max_descent_rad``); a pull is shifted within the facet so that the hand's first
    contact lands on the far half (``pull_contact_far_frac``); a grasp keeps the palm level
    on facets facing up within ``grasp_level_max_rad`` and on the steep side of a low object,
    where it straddles the object from above (:func:`grasp_palm_normal`,
    :func:`is_wall_grasp`); a grasp whose COG lies off the facet along the closing axis (a
    ring's or an arc's COG lies over the hole) is centred on the facet's chord along that
    axis instead (:func:`grasp_centre`). ``lean_rad`` turns the palm normal toward straight down (the
    grasp cone of :func:`launch_pose_candidates`).
    """
    check_action(action)
    _check_facet(facet)
    axes = np.asarray(facet.axes, float)
    lengths = np.asarray(facet.lengths, float)
    n = _unit(np.asarray(facet.normal, float))
    cog = np.asarray(facet.cog, float)
    to_base = np.asarray(robot_base_world, float) - cog
    grasp = action in ("grasp_p", "grasp_s")
    top = facet_top_z_m(facet) if grasp else None
    wall = grasp and is_wall_grasp(n, top, config)
    z, d = _palm_normal(n, cog, action, robot_base_world, config, tilt_rad, lean_rad, top)
    z_nominal = _nominal_palm_normal(n, action, config, top)
    deviation = math.acos(float(np.clip(np.dot(z, z_nominal), -1.0, 1.0)))
    if not wall and not _faces(z, n):
        raise ValueError(f"expected the palm within {math.degrees(MAX_PALM_TO_FACET_RAD):.0f} deg of facing "
                         f"the facet, got {math.degrees(math.acos(float(np.clip(np.dot(z, -n), -1, 1)))):.0f} deg")
    k = 1 if action == "grasp_s" else 0
    x, half_aperture = _closing_axis(axes[k], float(lengths[k]), n, z, wall, config)
    # Of the two hand orientations, prefer F3 on the far side (keeps the wrist's turn small).
    if (np.dot(x, to_base) > 0) != flip:
        x = -x
    y = np.cross(z, x)
    if grasp:
        flex = preshape_for_aperture(half_aperture + config.aperture_margin_m, config)
    else:
        flex = config.fist_flex_rad
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
    if grasp and not wall:
        cog = grasp_centre(facet, k, config)
    T[:3, 3] = cog
    plane_p, plane_n = cog, n
    if wall:
        # over the object behind the wall, the standoff measured from the wall's top
        n_h = _unit(np.array([n[0], n[1], 0.0]))
        T[:3, 3] = cog - n_h * config.grasp_wall_half_thickness_m
        plane_p, plane_n = np.array([cog[0], cog[1], top]), np.array([0.0, 0.0, 1.0])
    # Back off along the palm normal until the hand's first contact is standoff_m away (for a
    # tilted fist that is a knuckle, not the palm centre's line).
    _, travel = first_contact(T, flex, plane_p, plane_n)
    T[:3, 3] -= z * (config.standoff_m - travel)
    if action != "pull":
        floor = grasp_tip_floor_m(min(top, float(lengths[1])), config) if grasp else config.tip_clearance_m
        return LaunchPose(tcp_world=T, flex_rad=flex, spread_rad=0.0, approach_dir=z, deviation_rad=deviation,
                          tip_floor_m=floor, facet_top_m=float(top) if grasp else None)
    half_extent = 0.5 * float(np.sum(lengths * np.abs(axes @ d)))
    target = cog - d * (config.pull_contact_far_frac * half_extent)
    shift = target - first_contact(T, flex, cog, n)[0]
    T[:3, 3] += shift - np.dot(shift, n) * n
    return LaunchPose(tcp_world=T, flex_rad=flex, spread_rad=0.0, approach_dir=z, pull_dir=d, press_dir=-n,
                      deviation_rad=deviation)


def stroke_end_pose(lp: LaunchPose, action: str, config: PrimitiveConfig = DEFAULT_PRIMITIVE_CONFIG) -> np.ndarray:
    """TCP pose (4, 4) at the end of a push's or pull's nominal stroke from ``lp``: a launch
    pose at the edge of the workspace leaves the arm no room to push or pull from there."""
    check_action(action)
    T = lp.tcp_world.copy()
    if action == "push":
        T[:3, 3] += lp.approach_dir * (config.standoff_m + config.push_distance_m)
    elif action == "pull":
        T[:3, 3] += lp.approach_dir * config.standoff_m + lp.pull_dir * config.pull_distance_m
    return T


#: Palm tilts (rad) tried in order for pushes and pulls when the palm-parallel pose fails.
MOVE_TILTS_RAD = (0.0, math.radians(25.0), math.radians(40.0), math.radians(55.0))


#: Grasp palm deviations (lean toward straight down, tilt toward the robot), rad: tried in
#: order of the resulting deviation when the nominal pose has no IK solution or collides; the
#: nominal pose at the edge of the workspace is often out of reach where a palm leaning
#: toward the robot is not.
GRASP_LEANS_RAD = (0.0, math.radians(15.0), math.radians(30.0))
GRASP_TILTS_RAD = (0.0, math.radians(15.0), math.radians(30.0))


def _grasp_deviations(n, cog, action, robot_base_world, config, top_z_m=None) -> list[tuple[float, float]]:
    """(lean, tilt) pairs of the grasp cone, sorted by deviation, duplicates dropped."""
    z0 = _nominal_palm_normal(n, action, config, top_z_m)
    wall = is_wall_grasp(n, top_z_m, config)
    seen, out = [], []
    for lean in GRASP_LEANS_RAD:
        for tilt in GRASP_TILTS_RAD:
            z = _palm_normal(n, cog, action, robot_base_world, config, tilt, lean, top_z_m)[0]
            dev = math.acos(float(np.clip(np.dot(z, z0), -1.0, 1.0)))
            if dev > config.grasp_cone_rad + 1e-6 or not (wall or _faces(z, n)):
                continue
            if any(float(np.dot(z, zs)) > math.cos(math.radians(3.0)) for zs in seen):
                continue
            seen.append(z)
            out.append((dev, lean, tilt))
    out.sort(key=lambda t: t[0])
    return [(lean, tilt) for _, lean, tilt in out]


def launch_pose_candidates(facet: Facet, action: str, robot_base_world: np.ndarray,
                           config: PrimitiveConfig = DEFAULT_PRIMITIVE_CONFIG) -> list[LaunchPose]:
    """Launch poses to try in order, each in both hand orientations.

    Pushes and pulls: the palm tilted toward the robot (reaching over from the robot's side)
    by ``MOVE_TILTS_RAD``. Grasps: the nominal palm normal (:func:`grasp_palm_normal`), then
    normals leaned toward straight down and/or toward the robot within ``grasp_cone_rad``,
    by increasing deviation. Every candidate still faces the facet (``MAX_PALM_TO_FACET_RAD``).
    """
    check_action(action)
    _check_facet(facet)
    n = _unit(np.asarray(facet.normal, float))
    cog = np.asarray(facet.cog, float)
    if action in ("push", "pull"):
        pairs = [(0.0, t) for t in MOVE_TILTS_RAD
                 if _faces(_palm_normal(n, cog, action, robot_base_world, config, t)[0], n)]
    else:
        pairs = _grasp_deviations(n, cog, action, robot_base_world, config, facet_top_z_m(facet))
    return [launch_pose(facet, action, robot_base_world, config, tilt_rad=t, flip=f, lean_rad=lean)
            for lean, t in pairs for f in (False, True)]
