"""Compliant push, pull and grasp primitives (paper section VI) on the WAM + BarrettHand.

Each primitive starts at a launch pose computed from a facet (palm parallel to the facet,
centred over its COG, fingers along the chosen axis, aperture from the facet's length),
reached by a collision-free plan, then runs a velocity-based operational-space controller
that reacts to the wrist F/T sensor:

- grasp: servo along the palm normal until contact, close the fingers while complying with
  the wrist force (keeping a small pressing force against the support), lift, carry to the
  bin, release;
- push: servo to contact, continue along the palm normal for ``push_distance_m`` or until the
  force passes ``push_force_limit_n``; the palm normal is the facet's, raised to at most
  ``push_max_descent_rad`` below the horizontal (:func:`push_direction`);
- pull: servo to contact, keep pressing along the facet normal while pulling toward the robot
  for ``pull_distance_m`` or until the force is unsafe; the hand first touches the far half of
  the facet (``pull_contact_far_frac``).

Any force above ``hard_force_limit_n`` stops the motion, and the commanded TCP never goes
below ``min_tcp_height_m`` above the table. The arm is driven through ``pd_joint_pos``:
Cartesian velocities become joint targets by damped least squares on the analytic Jacobian.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from pile_task.robot import description as desc
from pile_task.robot.kinematics import FLANGE_TO_TCP_M
from pile_task.types import ACTIONS, Facet, check_action


@dataclass(frozen=True)
class PrimitiveConfig:
    """Parameters of the compliant primitives (SI units)."""

    #: free distance between the pre-shaped fingertips and the facet at the launch pose, m
    standoff_m: float = 0.06
    #: servo speed toward the facet, m/s
    approach_speed_m_s: float = 0.10
    #: wrist force magnitude that counts as contact, N
    contact_force_n: float = 3.0
    #: contact force on any finger link that counts as contact, N
    finger_contact_n: float = 2.0
    #: how far past the facet the approach may go before giving up, m
    approach_overshoot_m: float = 0.06
    #: any wrist force above this stops the motion at once, N
    hard_force_limit_n: float = 90.0
    #: push: distance along the normal after contact, m; force that ends the push, N
    push_distance_m: float = 0.05
    push_force_limit_n: float = 45.0
    push_speed_m_s: float = 0.05
    #: pull: distance toward the robot, m; pressing force kept along the normal, N
    pull_distance_m: float = 0.10
    pull_press_force_n: float = 8.0
    pull_force_limit_n: float = 45.0
    pull_speed_m_s: float = 0.05
    #: pull: where the hand's first contact lands, as a fraction of the facet's half extent
    #: beyond its COG (away from the robot): pulling at the near half tips a block over its
    #: near edge instead of dragging it
    pull_contact_far_frac: float = 0.5
    #: push: the push goes at most this far below the horizontal (a push along the normal of
    #: a tilted facet presses the object into its supports and jams) ...
    push_max_descent_rad: float = math.radians(20.0)
    #: ... unless the facet faces up within this angle, where it has no horizontal direction
    push_flat_facet_rad: float = math.radians(15.0)
    #: admittance gain: TCP speed per newton of force error, (m/s)/N
    comply_gain_m_s_per_n: float = 0.004
    comply_speed_limit_m_s: float = 0.06
    #: grasp: finger closing time, s; pressing force kept against the support, N
    close_time_s: float = 1.0
    grasp_press_force_n: float = 4.0
    hold_time_s: float = 0.3
    lift_height_m: float = 0.22
    lift_speed_m_s: float = 0.15
    #: extra half-aperture beyond the facet's half length, m
    aperture_margin_m: float = 0.035
    #: pre-shape flexion limits for grasps, rad
    preshape_min_rad: float = math.radians(5.0)
    preshape_max_rad: float = math.radians(70.0)
    #: flexion of the fist used for pushes and pulls, rad
    fist_flex_rad: float = math.radians(110.0)
    #: closed finger target, rad
    closed_flex_rad: float = desc.PROXIMAL_LIMIT_RAD
    #: release height of the TCP above the bin rim, m
    bin_release_height_m: float = 0.25
    release_time_s: float = 0.8
    #: retreat along the normal after a push or pull, m
    retreat_m: float = 0.10
    #: never command the TCP lower than this above the table top, m
    min_tcp_height_m: float = 0.005
    #: an object faster than this means the simulation blew up, m/s
    blowup_speed_m_s: float = 6.0

    @property
    def max_approach_m(self) -> float:
        """Longest guarded approach, m: the standoff, the allowed overshoot past the facet,
        and 5 cm for the error of a facet's COG."""
        return self.standoff_m + self.approach_overshoot_m + 0.05


class PhysicsBlowUp(RuntimeError):
    """Non-finite or absurd object states during a primitive."""


# ---- hand geometry -----------------------------------------------------------------------
def fingertip_offset(flex_rad: float) -> tuple[float, float]:
    """(outward reach from the palm centre, depth in front of the palm) of a fingertip, m."""
    th = flex_rad
    distal = min(th / 3.0, desc.DISTAL_LIMIT_RAD)
    phi = th + desc.DISTAL_OFFSET_RAD + distal
    r = desc.KNUCKLE_M + desc.PROXIMAL_M * math.cos(th) + desc.DISTAL_M * math.cos(phi)
    h = (desc.FLEX_AXIS_HEIGHT_M - desc.PALM_HEIGHT_M + desc.PROXIMAL_M * math.sin(th)
         + desc.DISTAL_M * math.sin(phi))
    return r, h


def preshape_for_aperture(half_aperture_m: float, config: PrimitiveConfig = PrimitiveConfig()) -> float:
    """Proximal flexion (rad) whose fingertips sit ``half_aperture_m`` from the palm centre."""
    ths = np.linspace(config.preshape_min_rad, config.preshape_max_rad, 200)
    rs = np.array([fingertip_offset(t)[0] for t in ths])  # decreasing in th
    return float(np.interp(half_aperture_m, rs[::-1], ths[::-1]))


# ---- launch poses ------------------------------------------------------------------------
def hand_contact_points(flex_rad: float) -> np.ndarray:
    """(6, 3) points of the pre-shaped hand in the TCP frame, m: the middle joint and the
    fingertip of F3 (toward +x) and of F1, F2 (toward -x, either side of the centre). With
    the fingers curled into a fist the middle joints are the first to touch a surface."""
    th = float(flex_rad)
    r_mid = desc.KNUCKLE_M + desc.PROXIMAL_M * math.cos(th)
    h_mid = desc.FLEX_AXIS_HEIGHT_M - desc.PALM_HEIGHT_M + desc.PROXIMAL_M * math.sin(th)
    r_tip, h_tip = fingertip_offset(th)
    y = desc.SPREAD_OFFSET_M
    return np.array([[r, 0.0, h] if k == 0 else [-r, (y if k == 1 else -y), h]
                     for r, h in ((r_mid, h_mid), (r_tip, h_tip)) for k in range(3)])


def push_direction(normal: np.ndarray, config: PrimitiveConfig = PrimitiveConfig()) -> np.ndarray:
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


def first_contact(T: np.ndarray, flex_rad: float, point: np.ndarray, normal: np.ndarray
                  ) -> tuple[np.ndarray, float]:
    """Where the hand at TCP pose ``T``, moving along its palm normal, first touches the plane
    through ``point`` with ``normal`` (world, m; the centre of the points that touch within
    2 mm of travel), and the travel to it (m; negative when the hand already reaches through
    the plane)."""
    z = T[:3, 2]
    zn = float(np.dot(z, normal))
    if zn > -1e-6:
        raise ValueError(f"expected the palm normal to point into the plane, got z.n = {zn:.3f}")
    P = T[:3, 3] + hand_contact_points(flex_rad) @ T[:3, :3].T
    s = (P - point) @ normal / -zn
    s_min = float(s.min())
    # points touching together (a palm parallel to the plane): their centre
    first = s <= s_min + 0.002
    return (P[first] + s[first, None] * z).mean(axis=0), s_min


#: A launch pose whose palm normal is further than this from the facet's inward normal would
#: touch the facet edge-on: not a candidate.
MAX_PALM_TO_FACET_RAD = math.radians(75.0)


def _faces(z: np.ndarray, n: np.ndarray) -> bool:
    """Whether a palm normal ``z`` faces a facet of normal ``n`` (MAX_PALM_TO_FACET_RAD)."""
    return float(np.dot(z, -n)) >= math.cos(MAX_PALM_TO_FACET_RAD)


def _palm_normal(n: np.ndarray, cog: np.ndarray, action: str, robot_base_world: np.ndarray,
                 config: PrimitiveConfig, tilt_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """(palm normal z, direction d toward the robot across it), both unit, world."""
    z0 = push_direction(n, config) if action == "push" else -n
    d = np.asarray(robot_base_world, float) - cog
    d[2] = 0.0
    d = d - np.dot(d, z0) * z0  # toward the robot, across the palm's primary normal
    d = _unit(d) if np.linalg.norm(d) > 1e-6 else _unit(np.cross(z0, [0.0, 1.0, 0.0]) + 1e-9)
    return _unit(z0 * math.cos(tilt_rad) - d * math.sin(tilt_rad)), d


def launch_pose(facet: Facet, action: str, robot_base_world: np.ndarray,
                config: PrimitiveConfig = PrimitiveConfig(), tilt_rad: float = 0.0,
                flip: bool = False) -> LaunchPose:
    """The launch pose of ``action`` on ``facet``: palm parallel to the facet over its COG.

    The palm's x axis (from F1/F2 toward F3, the closing direction at zero spread) lies
    along the principal axis for ``grasp_p`` and pushes/pulls, along the secondary axis for
    ``grasp_s``; the aperture comes from the facet's length along that axis. ``tilt_rad``
    turns the palm normal toward the robot (the hand then reaches over from the robot's
    side; used for pushes and pulls beyond the top-down reach). ``flip`` swaps the sides of
    F3 and F1/F2.

    Two departures from "palm parallel, over the COG", both where the paper's definition
    fails in simulation: a push faces :func:`push_direction` (no steeper than
    ``push_max_descent_rad``), and a pull is shifted within the facet so that the hand's
    first contact lands on the far half (``pull_contact_far_frac``).
    """
    check_action(action)
    _check_facet(facet)
    axes = np.asarray(facet.axes, float)
    lengths = np.asarray(facet.lengths, float)
    n = _unit(np.asarray(facet.normal, float))
    cog = np.asarray(facet.cog, float)
    to_base = np.asarray(robot_base_world, float) - cog
    z, d = _palm_normal(n, cog, action, robot_base_world, config, tilt_rad)
    if not _faces(z, n):
        raise ValueError(f"expected the palm within {math.degrees(MAX_PALM_TO_FACET_RAD):.0f} deg of facing "
                         f"the facet, got {math.degrees(math.acos(float(np.clip(np.dot(z, -n), -1, 1)))):.0f} deg")
    k = 1 if action == "grasp_s" else 0
    x = axes[k] - np.dot(axes[k], z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0]) if abs(z[1]) < 0.9 else np.cross(z, [1.0, 0.0, 0.0])
    x = _unit(x)
    # Of the two hand orientations, prefer F3 on the far side (keeps the wrist's turn small).
    if (np.dot(x, to_base) > 0) != flip:
        x = -x
    y = np.cross(z, x)
    if action in ("grasp_p", "grasp_s"):
        flex = preshape_for_aperture(0.5 * float(lengths[k]) + config.aperture_margin_m, config)
    else:
        flex = config.fist_flex_rad
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, y, z
    T[:3, 3] = cog
    # Back off along the palm normal until the hand's first contact is standoff_m away (for a
    # tilted fist that is a knuckle, not the palm centre's line).
    _, travel = first_contact(T, flex, cog, n)
    T[:3, 3] -= z * (config.standoff_m - travel)
    if action != "pull":
        return LaunchPose(tcp_world=T, flex_rad=flex, spread_rad=0.0, approach_dir=z)
    half_extent = 0.5 * float(np.sum(lengths * np.abs(axes @ d)))
    target = cog - d * (config.pull_contact_far_frac * half_extent)
    shift = target - first_contact(T, flex, cog, n)[0]
    T[:3, 3] += shift - np.dot(shift, n) * n
    return LaunchPose(tcp_world=T, flex_rad=flex, spread_rad=0.0, approach_dir=z, pull_dir=d, press_dir=-n)


def stroke_end_pose(lp: LaunchPose, action: str, config: PrimitiveConfig = PrimitiveConfig()) -> np.ndarray:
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


def launch_pose_candidates(facet: Facet, action: str, robot_base_world: np.ndarray,
                           config: PrimitiveConfig = PrimitiveConfig()) -> list[LaunchPose]:
    """Launch poses to try in order: both hand orientations; for pushes and pulls also the
    palm tilted toward the robot (reaching over from the robot's side), as long as the palm
    still faces the facet (``MAX_PALM_TO_FACET_RAD``)."""
    check_action(action)
    _check_facet(facet)
    n = _unit(np.asarray(facet.normal, float))
    cog = np.asarray(facet.cog, float)
    tilts = MOVE_TILTS_RAD if action in ("push", "pull") else (0.0,)
    tilts = [t for t in tilts if _faces(_palm_normal(n, cog, action, robot_base_world, config, t)[0], n)]
    return [launch_pose(facet, action, robot_base_world, config, tilt_rad=t, flip=f)
            for t in tilts for f in (False, True)]


# ---- kinematics helpers ------------------------------------------------------------------
def tcp_pose_and_jacobian(q: np.ndarray, base_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World TCP pose (4, 4) and geometric Jacobian (6, 7) (linear rows first)."""
    frames = desc.wam_forward_kinematics(q)
    T0 = base_world.copy()
    T0[:3, 3] = base_world[:3, 3] + base_world[:3, 2] * desc.SHOULDER_HEIGHT_M
    Ts = [T0] + [T0 @ F for F in frames]
    T_tcp = Ts[-1].copy()
    T_tcp[:3, 3] += T_tcp[:3, 2] * FLANGE_TO_TCP_M
    p = T_tcp[:3, 3]
    J = np.zeros((6, 7))
    for i in range(7):
        zi, pi = Ts[i][:3, 2], Ts[i][:3, 3]
        J[:3, i] = np.cross(zi, p - pi)
        J[3:, i] = zi
    return T_tcp, J


def rotation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Axis-angle vector (world) rotating R onto R_des."""
    Re = R_des @ R.T
    c = max(-1.0, min(1.0, (np.trace(Re) - 1) / 2))
    ang = math.acos(c)
    if ang < 1e-9:
        return np.zeros(3)
    axis = np.array([Re[2, 1] - Re[1, 2], Re[0, 2] - Re[2, 0], Re[1, 0] - Re[0, 1]])
    s = np.linalg.norm(axis)
    if s < 1e-9:
        return np.zeros(3)
    return axis / s * ang


@dataclass
class MotionLog:
    """What one primitive did: forces over time and phase marks, for plots and judging."""

    t_s: list = field(default_factory=list)
    force_n: list = field(default_factory=list)  # |F| of the wrist sensor
    phases: list = field(default_factory=list)  # (t_s, name)
    contact_t_s: float | None = None
    peak_force_n: float = 0.0
    steps: int = 0


class ArmDriver:
    """Steps the env in ``pd_joint_pos`` with commanded arm and hand targets.

    Keeps the commanded joint configuration (the controller's reference), the hand command,
    the F/T history and a blow-up watch. ``env`` is the (possibly wrapped) gymnasium env: a
    ``RecordEpisode`` wrapper around it records every step.
    """

    def __init__(self, env, config: PrimitiveConfig = PrimitiveConfig()):
        self.env = env
        self.u = env.unwrapped
        self.agent = self.u.agent
        self.config = config
        self.dt = 1.0 / self.u.control_freq
        q = self.agent.robot.get_qpos()[0].numpy().astype(np.float64)
        self.q_cmd = q[:7].copy()
        self.spread = float(q[7])
        self.flex = np.array([q[9], q[10], q[11]], dtype=float)
        self.base_world = self.agent.robot.pose.sp.to_transformation_matrix()
        self.log = MotionLog()
        self._t = 0.0

    # ---- low level ----------------------------------------------------------------------
    def qpos_full(self) -> np.ndarray:
        return self.agent.robot.get_qpos()[0].numpy().astype(np.float64)

    def planning_qpos(self) -> np.ndarray:
        """Full qpos with the arm at its command and the hand at its pre-shape targets."""
        q = self.qpos_full()
        q[:7] = self.q_cmd
        return q

    def action(self) -> np.ndarray:
        hand = self.agent.hand_action(self.spread, tuple(self.flex))
        return np.concatenate([self.q_cmd, hand]).astype(np.float32)

    def step(self) -> np.ndarray:
        """One control step; returns the wrist wrench (6,) after it."""
        self.env.step(self.action())
        self.log.steps += 1
        self._t += self.dt
        w = self.agent.wrist_wrench()
        f = float(np.linalg.norm(w[:3]))
        self.log.t_s.append(self._t)
        self.log.force_n.append(f)
        self.log.peak_force_n = max(self.log.peak_force_n, f)
        speeds = self.u.object_speeds()
        if not np.all(np.isfinite(speeds)) or speeds.max() > self.config.blowup_speed_m_s:
            raise PhysicsBlowUp(f"object speed {float(np.nanmax(speeds)):.1f} m/s")
        return w

    def mark(self, phase: str) -> None:
        self.log.phases.append((self._t, phase))

    def tcp_cmd(self) -> np.ndarray:
        return tcp_pose_and_jacobian(self.q_cmd, self.base_world)[0]

    def tcp_measured(self) -> np.ndarray:
        return self.agent.tcp_pose_matrix()

    def wrist_force_world(self, wrench: np.ndarray) -> np.ndarray:
        """The force of a sensor-frame wrench (6,) in world axes (3,), N."""
        R = self.agent.ft_link.pose.sp.to_transformation_matrix()[:3, :3]
        return R @ np.asarray(wrench[:3], float)

    # ---- motions ------------------------------------------------------------------------
    def follow(self, positions: np.ndarray) -> None:
        """Play a planned arm trajectory (one row per control step), then settle briefly."""
        for q in np.asarray(positions):
            self.q_cmd = np.asarray(q, float).copy()
            self.step()
        for _ in range(3):
            self.step()

    def move_joints(self, q_goal: np.ndarray, speed_rad_s: float = 1.0) -> None:
        """Straight joint-space interpolation (used where no obstacle can be in the way)."""
        q0 = self.q_cmd.copy()
        n = max(2, int(math.ceil(np.max(np.abs(q_goal - q0)) / (speed_rad_s * self.dt))))
        for s in np.linspace(0, 1, n + 1)[1:]:
            self.q_cmd = q0 + s * (q_goal - q0)
            self.step()

    def set_hand(self, flex: float | np.ndarray, spread: float | None = None, duration_s: float = 0.5) -> None:
        """Move the fingers to ``flex`` (rad, one or three values) over ``duration_s``."""
        f0 = self.flex.copy()
        f1 = np.broadcast_to(np.asarray(flex, float), (3,)).copy()
        s0 = self.spread
        s1 = s0 if spread is None else float(spread)
        n = max(1, int(round(duration_s / self.dt)))
        for i in range(1, n + 1):
            a = i / n
            self.flex = f0 + a * (f1 - f0)
            self.spread = s0 + a * (s1 - s0)
            self.step()

    def cartesian_step(self, v_world: np.ndarray, R_des: np.ndarray | None = None) -> np.ndarray:
        """Advance the commanded TCP by ``v_world * dt`` (orientation held at ``R_des``)."""
        T, J = tcp_pose_and_jacobian(self.q_cmd, self.base_world)
        v = np.asarray(v_world, float).copy()
        # Never command the TCP into the table.
        z_next = T[2, 3] + v[2] * self.dt
        z_min = self.config.min_tcp_height_m
        if z_next < z_min:
            v[2] = (z_min - T[2, 3]) / self.dt
        w = np.zeros(3) if R_des is None else 2.0 * rotation_error(R_des, T[:3, :3])
        twist = np.concatenate([v, w])
        lam = 0.02
        dq = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(6), twist) * self.dt
        lo = np.array([a for a, _ in desc.WAM_LIMITS])
        hi = np.array([b for _, b in desc.WAM_LIMITS])
        self.q_cmd = np.clip(self.q_cmd + dq, lo, hi)
        return self.step()

    def in_contact(self, wrench: np.ndarray) -> bool:
        if float(np.linalg.norm(wrench[:3])) > self.config.contact_force_n:
            return True
        fingers = self.agent.finger_contact_forces()
        return max(fingers.values()) > self.config.finger_contact_n


@dataclass
class PrimitiveResult:
    """How a primitive ended (not yet judged against the objective)."""

    executed: bool
    reason: str = ""
    contact: bool = False
    travelled_m: float = 0.0
    aborted_by_force: bool = False


def _pressing_force(w: np.ndarray) -> float:
    # The sensor's z is the palm normal; the world pushing the hand back reads negative Fz.
    return float(-w[2])


def guarded_approach(drv: ArmDriver, lp: LaunchPose, max_travel_m: float) -> tuple[bool, float, np.ndarray]:
    """Servo along the palm normal until contact; returns (contact, travelled, last wrench)."""
    cfg = drv.config
    R = lp.tcp_world[:3, :3]
    travelled = 0.0
    w = np.zeros(6)
    while travelled < max_travel_m:
        w = drv.cartesian_step(lp.approach_dir * cfg.approach_speed_m_s, R)
        travelled += cfg.approach_speed_m_s * drv.dt
        if float(np.linalg.norm(w[:3])) > cfg.hard_force_limit_n:
            return True, travelled, w
        if drv.in_contact(w):
            drv.log.contact_t_s = drv._t
            return True, travelled, w
    return False, travelled, w


def run_grasp(drv: ArmDriver, lp: LaunchPose) -> PrimitiveResult:
    """Approach, close while complying, hold, lift. (Carrying to the bin is separate.)"""
    cfg = drv.config
    R = lp.tcp_world[:3, :3]
    drv.mark("approach")
    contact, travelled, _ = guarded_approach(
        drv, lp, cfg.max_approach_m)
    drv.mark("close")
    n = max(1, int(round(cfg.close_time_s / drv.dt)))
    f0 = drv.flex.copy()
    for i in range(1, n + int(round(cfg.hold_time_s / drv.dt)) + 1):
        a = min(1.0, i / n)
        drv.flex = f0 + a * (cfg.closed_flex_rad - f0)
        w = drv.step() if i == 1 else w  # noqa: F821 (first step reads the sensor)
        p = _pressing_force(w)
        # Admittance along the palm normal: keep a light press on the support.
        v = cfg.comply_gain_m_s_per_n * (cfg.grasp_press_force_n - p)
        v = float(np.clip(v, -cfg.comply_speed_limit_m_s, cfg.comply_speed_limit_m_s * 0.3))
        if not contact:
            v = min(v, 0.0)
        drv.flex = f0 + a * (cfg.closed_flex_rad - f0)
        w = drv.cartesian_step(lp.approach_dir * v, R)
        if float(np.linalg.norm(w[:3])) > cfg.hard_force_limit_n:
            return PrimitiveResult(True, "hard force limit while closing", contact, travelled, True)
    drv.mark("lift")
    lifted = 0.0
    while lifted < cfg.lift_height_m:
        drv.cartesian_step(np.array([0.0, 0.0, cfg.lift_speed_m_s]), R)
        lifted += cfg.lift_speed_m_s * drv.dt
    return PrimitiveResult(True, "closed and lifted" if contact else "closed and lifted without contact",
                           contact, travelled)


def run_push(drv: ArmDriver, lp: LaunchPose) -> PrimitiveResult:
    cfg = drv.config
    R = lp.tcp_world[:3, :3]
    drv.mark("approach")
    contact, travelled, _ = guarded_approach(drv, lp, cfg.max_approach_m)
    if not contact:
        return PrimitiveResult(True, "no contact along the normal", False, travelled)
    drv.mark("push")
    pushed = 0.0
    while pushed < cfg.push_distance_m:
        w = drv.cartesian_step(lp.approach_dir * cfg.push_speed_m_s, R)
        pushed += cfg.push_speed_m_s * drv.dt
        if float(np.linalg.norm(w[:3])) > min(cfg.push_force_limit_n, cfg.hard_force_limit_n):
            return PrimitiveResult(True, f"force limit after {pushed:.3f} m", True, pushed, True)
    return PrimitiveResult(True, "pushed", True, pushed)


def run_pull(drv: ArmDriver, lp: LaunchPose) -> PrimitiveResult:
    cfg = drv.config
    R = lp.tcp_world[:3, :3]
    drv.mark("approach")
    contact, travelled, w = guarded_approach(drv, lp, cfg.max_approach_m)
    if not contact:
        return PrimitiveResult(True, "no contact along the normal", False, travelled)
    drv.mark("pull")
    pulled = 0.0
    while pulled < cfg.pull_distance_m:
        # Press along the facet's normal (not the tilted palm's): a press with a component
        # away from the robot works against the pull.
        p = -float(np.dot(drv.wrist_force_world(w), lp.press_dir))
        v_n = float(np.clip(cfg.comply_gain_m_s_per_n * (cfg.pull_press_force_n - p),
                            -cfg.comply_speed_limit_m_s, cfg.comply_speed_limit_m_s))
        v = lp.pull_dir * cfg.pull_speed_m_s + lp.press_dir * v_n
        w = drv.cartesian_step(v, R)
        pulled += cfg.pull_speed_m_s * drv.dt
        if float(np.linalg.norm(w[:3])) > min(cfg.pull_force_limit_n, cfg.hard_force_limit_n):
            return PrimitiveResult(True, f"force limit after {pulled:.3f} m", True, pulled, True)
    return PrimitiveResult(True, "pulled", True, pulled)


def retreat(drv: ArmDriver, lp: LaunchPose, distance_m: float) -> None:
    """Back off along the palm normal (or straight up when that would go down)."""
    d = -lp.approach_dir
    if d[2] < 0.3:
        d = np.array([0.0, 0.0, 1.0])
    moved = 0.0
    speed = 0.15
    while moved < distance_m:
        drv.cartesian_step(d * speed, None)
        moved += speed * drv.dt


PRIMITIVES = {"grasp_p": run_grasp, "grasp_s": run_grasp, "push": run_push, "pull": run_pull}
assert set(PRIMITIVES) == set(ACTIONS)
