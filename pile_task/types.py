"""Data types shared by perception, agents, interaction, training and evaluation.

Everything here is plain numpy: no simulator objects, so a real robot can produce the same
records.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: The four parameterised controllers of the paper (section VI).
ACTIONS: tuple[str, ...] = ("grasp_p", "grasp_s", "push", "pull")
GRASPS: tuple[str, ...] = ("grasp_p", "grasp_s")

#: The five affordance classes of Table II, in order.
AFFORDANCES: tuple[str, ...] = ("actionable", "push", "pull", "grasp_p", "grasp_s")

#: Outcome status values of one attempt.
SUCCESS = "success"
EXECUTION_FAILURE = "execution_failure"
PLANNING_FAILURE = "planning_failure"
STATUSES: tuple[str, ...] = (SUCCESS, EXECUTION_FAILURE, PLANNING_FAILURE)

#: Table I feature names, in order: 9 scalar features then 32 freeSpace counts
#: (4 axis ends x 8 cylinders). End order: principal +, principal -, secondary +, secondary -.
AXIS_ENDS: tuple[str, ...] = ("p_pos", "p_neg", "s_pos", "s_neg")
FEATURE_NAMES: tuple[str, ...] = (
    "cloudSize",
    "facetArea",
    "distance",
    "height",
    "length",
    "width",
    "LWratio",
    "surfaceAngle",
    "moveMatch",
) + tuple(f"freeSpace_{end}_{k}" for end in AXIS_ENDS for k in range(8))
N_FEATURES = len(FEATURE_NAMES)
assert N_FEATURES == 41


def check_action(action: str) -> str:
    """Return ``action`` if it is one of :data:`ACTIONS`, else raise ``ValueError``."""
    if not isinstance(action, str) or action not in ACTIONS:  # (an array made `in` ambiguous)
        raise ValueError(f"expected an action in {ACTIONS}, got {action!r}")
    return action


@dataclass
class Facet:
    """One hypothesised object surface found in one RGB-D frame.

    Attributes
    ----------
    mask : (H, W) bool
        Pixels of the facet in the depth image.
    points_world : (N, 3) float
        The facet's 3-D points in the world frame, metres.
    cog : (3,) float
        Centre of gravity (mean of ``points_world``), metres, world frame.
    axes : (2, 3) float
        Principal then secondary axis, unit vectors in the world frame.
    lengths : (2,) float
        Length along each axis, metres.
    normal : (3,) float
        Unit surface normal pointing away from the support surface.
    frame_id : int
        Identifier of the frame it came from (so a facet from another frame is refused).
    """

    mask: np.ndarray
    points_world: np.ndarray
    cog: np.ndarray
    axes: np.ndarray
    lengths: np.ndarray
    normal: np.ndarray
    frame_id: int = 0
    index: int = 0

    @property
    def pixel_count(self) -> int:
        return int(self.mask.sum())


@dataclass
class CandidateSet:
    """What an agent sees of one frame: the facets, their features and the graspable zone.

    Attributes
    ----------
    facets : list of Facet
    features : (N, 41) float
        Table I features of each facet, :data:`FEATURE_NAMES` order.
    in_graspable_zone : (N,) bool
        Whether each facet's COG lies inside the graspable zone (the paper's white line).
    frame_id : int
    """

    facets: list
    features: np.ndarray
    in_graspable_zone: np.ndarray
    frame_id: int = 0
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        is_list = isinstance(self.facets, list)
        bad = next((f for f in self.facets if not isinstance(f, Facet)), None) if is_list else None
        if not isinstance(self.facets, list) or bad is not None:
            got = type(self.facets).__name__ if bad is None else f"a list holding a {type(bad).__name__}"
            raise ValueError(f"expected facets a list of Facet, got {got}")
        self.features = np.asarray(self.features, dtype=np.float64)
        n = len(self.facets)
        if self.features.shape != (n, N_FEATURES):
            raise ValueError(
                f"expected features of shape ({n}, {N_FEATURES}), got {self.features.shape}"
            )
        if not np.isfinite(self.features).all():
            # a NaN height ranked its facet last for the heuristic, first as inf, and failed
            # deep inside scikit-learn for the SVM agents
            r, c = map(int, np.argwhere(~np.isfinite(self.features))[0])
            raise ValueError(f"expected finite features, got {self.features[r, c]} in row {r} "
                             f"({FEATURE_NAMES[c]})")
        zone = np.asarray(self.in_graspable_zone)
        if zone.dtype.kind not in "biu" or (zone.dtype.kind != "b" and not np.isin(zone, (0, 1)).all()):
            raise ValueError(f"expected in_graspable_zone booleans, got {zone.tolist()!r:.80}")
        self.in_graspable_zone = zone.astype(bool)
        if self.in_graspable_zone.shape != (n,):
            raise ValueError(
                f"expected in_graspable_zone of shape ({n},), got {self.in_graspable_zone.shape}"
            )

    def __len__(self) -> int:
        return len(self.facets)

    def pairs(self) -> list[tuple[int, str]]:
        """All (facet index, action) pairs in a fixed order."""
        return [(i, a) for i in range(len(self.facets)) for a in ACTIONS]


@dataclass
class Frame:
    """One RGB-D frame with its calibration, as a real sensor (or the simulator) gives it.

    Attributes
    ----------
    rgb : (H, W, 3) uint8
    depth_m : (H, W) float32
        Depth in metres along the camera z axis; 0 or NaN = missing.
    K : (3, 3) float
        Pinhole intrinsics.
    cam2world : (4, 4) float
        Camera-to-world transform, OpenCV camera axes (x right, y down, z forward).
    support_plane : (4,) float or None
        Plane ``n . x + d = 0`` of the support surface in the world frame, ``n`` unit, up.
    robot_base_world : (3,) float
        Position of the robot base in the world frame, metres.
    object_ids : (H, W) int32 or None
        Ground truth (simulator only): index of the object seen at each pixel, -1 elsewhere.
        For judging and labelling only, never for a policy.
    robot_mask : (H, W) bool or None
        Pixels showing the robot itself: the robot self-filter (a real system renders its
        own model at the measured joint angles; the simulator reads the robot's links from
        the segmentation), with its pedestal and the cell's reach rim, which it knows as
        well. Perception and planning ignore these pixels (the rim is given back to the
        planner as known geometry: ``PileClearEnv.cell_obstacle_points``).
    frame_id : int
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    K: np.ndarray
    cam2world: np.ndarray
    support_plane: np.ndarray | None = None
    robot_base_world: np.ndarray = field(default_factory=lambda: np.zeros(3))
    object_ids: np.ndarray | None = None
    robot_mask: np.ndarray | None = None
    frame_id: int = 0


#: Failure kinds of an :class:`Outcome` (``failure``): no plan; the hand closed without
#: touching anything; the object did not come up with the hand; it fell out between the lift
#: and the release; the hard force limit stopped the motion; the simulation blew up; no
#: release pose over the bin could be reached (released where the hand was); the object
#: landed elsewhere than the bin after the release; a push/pull that did not move its target
#: far enough; a push that moved it off the table; a facet that lies on no object.
FAILURE_KINDS: tuple[str, ...] = ("planning", "no_contact", "slipped_on_lift", "dropped_in_transit",
                                  "hard_force_limit", "blow_up", "bin_unreachable", "missed_bin",
                                  "too_little_motion", "pushed_off_table", "no_target")


@dataclass
class Outcome:
    """The judged result of one attempted (facet, action).

    ``status`` is one of :data:`STATUSES`. ``target`` is the index of the object owning most
    of the facet's pixels (ground truth, for judging only), or -1.
    """

    status: str
    action: str
    reason: str = ""
    target: int = -1
    displacement_m: float = 0.0
    toward_robot_m: float = 0.0
    peak_force_n: float = 0.0
    sim_steps: int = 0
    wall_s: float = 0.0
    objects_in_bin: int = 0
    #: why a failed action failed, one of FAILURE_KINDS ("" for a success)
    failure: str = ""
    #: how far the launch pose's palm normal leans from the primitive's nominal one, degrees
    launch_deviation_deg: float = 0.0

    @property
    def success(self) -> bool:
        return self.status == SUCCESS

    def to_dict(self) -> dict:
        """The outcome as a JSON-ready dict of plain Python values (one key per field)."""
        return {
            "status": self.status,
            "action": self.action,
            "reason": self.reason,
            "target": int(self.target),
            "displacement_m": float(self.displacement_m),
            "toward_robot_m": float(self.toward_robot_m),
            "peak_force_n": float(self.peak_force_n),
            "sim_steps": int(self.sim_steps),
            "wall_s": float(self.wall_s),
            "objects_in_bin": int(self.objects_in_bin),
            "failure": str(self.failure),
            "launch_deviation_deg": float(self.launch_deviation_deg),
        }


def objects_lost(counts) -> int:
    """Objects of a counts mapping (``PileClear-v1.counts()``, a session's, a logged one) that
    left the workspace: on the floor or beyond the cell's workspace (counts without
    ``out_of_workspace``, from sessions or logs that have none, count none there)."""
    return int(counts["on_floor"]) + int(counts.get("out_of_workspace", 0))


def pose_fingerprint(poses: np.ndarray) -> str:
    """16 hex digits of a SHA-256 of (n, 7) poses ``[x, y, z, qw, qx, qy, qz]``: positions
    rounded to 0.1 mm, quaternions (sign fixed: first nonzero component positive) to 1e-4."""
    import hashlib

    P = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
    q = P[:, 3:].copy()
    first = np.array([row[np.flatnonzero(np.abs(row) > 1e-9)[0]] if np.any(np.abs(row) > 1e-9)
                      else 1.0 for row in q])
    q *= np.sign(first)[:, None]
    r = np.concatenate([np.round(P[:, :3] * 1e4), np.round(q * 1e4)], axis=1).astype(np.int64)
    return hashlib.sha256(r.tobytes()).hexdigest()[:16]


def depth_fingerprint(depth_m: np.ndarray) -> str:
    """16 hex digits of a SHA-256 of a depth image rounded to whole millimetres."""
    import hashlib

    d = np.asarray(depth_m, dtype=np.float64)
    mm = np.where(np.isfinite(d), np.round(d * 1000.0), -1).astype(np.int32)
    return hashlib.sha256(np.ascontiguousarray(mm).tobytes() + str(mm.shape).encode()).hexdigest()[:16]
