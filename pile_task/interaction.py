"""Execute one (facet, action) on PileClear-v1 and judge its outcome; snapshots; sessions.

``execute(env, facet, action)`` plans to the launch pose, runs the compliant primitive,
carries grasped objects to the bin, returns to the ``perceive`` pose (after a grasp the arm
waits over the bin instead, out of the camera's view of the table, until the pile is at
rest; ``PrimitiveConfig.park_over_bin``) and judges the outcome from the simulator
(privileged state is read only here, for judging):

- grasp-P / grasp-S: success when the target object lies in the bin;
- push: the target moved at least 2 cm and is still on the table;
- pull: the target came at least 3 cm closer to the robot (horizontally).

The target object of a facet is the object owning most of its pixels in the ground-truth
segmentation. A planning failure (no IK, no collision-free path) leaves the scene untouched.

:class:`SimSession` implements :class:`eval.session.PileSession` on the simulator, with the
privileged ``try_candidate`` lookahead used by the oracle and the labeller.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field

import numpy as np

from pile_task.planning import MotionPlanner, PlannerConfig, PlanResult
from pile_task.primitives import (
    PRIMITIVES,
    ArmDriver,
    MotionLog,
    PhysicsBlowUp,
    PrimitiveConfig,
    launch_pose_candidates,
    retreat,
    stroke_end_pose,
)
from pile_task.types import (
    EXECUTION_FAILURE,
    GRASPS,
    PLANNING_FAILURE,
    SUCCESS,
    CandidateSet,
    Facet,
    Frame,
    Outcome,
    check_action,
)

#: Success thresholds of the design (m).
PUSH_MIN_MOVE_M = 0.02
PULL_MIN_TOWARD_M = 0.03


@dataclass
class Snapshot:
    """Everything needed to put a pile back exactly: episode seed + full sim state."""

    seed: int
    state: dict
    frame_counter: int
    session: dict = field(default_factory=dict)
    #: per object of the env: whether PhysX had put its body to sleep
    sleeping: tuple[bool, ...] = ()


def _object_bodies(u) -> list:
    return [o._bodies[0] for o in getattr(u, "objs", [])]


def snapshot(env) -> Snapshot:
    u = env.unwrapped
    state = {k: (v.clone() if hasattr(v, "clone") else copy.deepcopy(v))
             for k, v in _flatten(u.get_state_dict()).items()}
    return Snapshot(seed=u.episode_seed, state=_unflatten(state), frame_counter=u._frame_counter,
                    sleeping=tuple(bool(b.is_sleeping) for b in _object_bodies(u)))


def restore(env, snap: Snapshot) -> None:
    """Rebuild the scene and load the state: exact (an in-place restore drifts in contact-rich
    scenes because PhysX caches are not part of the state; see maniskill-notes).

    The objects PhysX had put to sleep are put to sleep again: a rebuilt scene wakes every
    body, and an awake can resting on its side (a neutral equilibrium: PhysX has no rolling
    resistance) rolls away from the solver's residual contact impulses (grasp bench, can:
    5.7 cm in the first second after a restore, 0 without one)."""
    u = env.unwrapped
    u.reset(seed=snap.seed, options=dict(reconfigure=True, reset_to_env_states=dict(env_states=snap.state)))
    u._frame_counter = snap.frame_counter
    bodies = _object_bodies(u)
    if len(snap.sleeping) == len(bodies):
        for b, asleep in zip(bodies, snap.sleeping):
            if asleep:
                b.put_to_sleep()


def _flatten(d, prefix=()):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, prefix + (k,)))
        else:
            out[prefix + (k,)] = v
    return out


def _unflatten(flat):
    out: dict = {}
    for keys, v in flat.items():
        d = out
        for k in keys[:-1]:
            d = d.setdefault(k, {})
        d[keys[-1]] = v
    return out


def frame_facets(frame: Frame) -> tuple[list[Facet], np.ndarray]:
    """The facets of a frame as the robot perceives it: its own pixels self-filtered from the
    depth first. Returns (facets, the filtered depth, m)."""
    from pile_task.perception import detect_facets

    depth = frame.depth_m.copy()
    if frame.robot_mask is not None:
        depth[frame.robot_mask] = 0.0  # the robot self-filter
    facets = detect_facets(depth, frame.K, frame.cam2world, rgb=frame.rgb,
                           support_plane=frame.support_plane, frame_id=frame.frame_id)
    return facets, depth


def scene_cloud(env, depth_m: np.ndarray, frame: Frame, stride: int = 2) -> np.ndarray:
    """(M, 3) world points for planning and freeSpace: the depth back-projected (every
    ``stride``-th pixel), and the cell's fixed parts that the self-filter took out of the
    frame (``PileClearEnv.cell_obstacle_points``: the reach rim)."""
    from pile_task.perception import scene_points_from_depth

    points = scene_points_from_depth(depth_m, frame.K, frame.cam2world, stride=stride)
    extra = getattr(env.unwrapped, "cell_obstacle_points", None)
    if callable(extra):
        cell = np.asarray(extra(), float).reshape(-1, 3)
        if len(cell):
            points = np.concatenate([np.asarray(points, float).reshape(-1, 3), cell], axis=0)
    return points


def facet_target(facet: Facet, frame: Frame) -> int:
    """The object owning most of the facet's pixels (ground truth), or -1."""
    if frame.object_ids is None:
        return -1
    ids = frame.object_ids[facet.mask]
    if ids.size == 0:
        return -1
    vals, counts = np.unique(ids, return_counts=True)
    return int(vals[np.argmax(counts)])


def facet_purity(facet: Facet, frame: Frame) -> float:
    """Share of the facet's pixels on its target object."""
    if frame.object_ids is None:
        return 0.0
    ids = frame.object_ids[facet.mask]
    if ids.size == 0:
        return 0.0
    t = facet_target(facet, frame)
    return float(np.mean(ids == t)) if t >= 0 else 0.0


@dataclass
class ExecutionContext:
    """Per-env helpers reused between actions (the planner is built once)."""

    planner: MotionPlanner
    primitive_config: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    #: the MotionLog (forces vs time, phase marks) of the last executed action, for plots
    last_motion_log: MotionLog | None = None


def make_context(env, planner_config: PlannerConfig = PlannerConfig(),
                 primitive_config: PrimitiveConfig = PrimitiveConfig()) -> ExecutionContext:
    u = env.unwrapped
    robot = u.agent.robot
    planner = MotionPlanner([l.name for l in robot.get_links()],
                            [j.name for j in robot.get_active_joints()],
                            robot.pose.sp.to_transformation_matrix(), planner_config)
    return ExecutionContext(planner=planner, primitive_config=primitive_config)


def _preshape_qpos(q_full: np.ndarray, flex: float, spread: float) -> np.ndarray:
    from pile_task.robot.wam_bhand import hand_qpos

    q = q_full.copy()
    hq = hand_qpos(spread, (flex, flex, flex))
    order = ["bh_j11", "bh_j21", "bh_j12", "bh_j22", "bh_j32", "bh_j13", "bh_j23", "bh_j33"]
    q[7:15] = [hq[n] for n in order]
    return q


def _bin_poses(env, tcp_now: np.ndarray, cfg: PrimitiveConfig) -> list[np.ndarray]:
    """Release poses over the bin, palm down, in the order tried: the current heading of the
    fingers over the bin's centre (least wrist travel), then headings turned by 45, 90 and
    135 degrees either way, then the same over points 8 cm nearer the table and the robot."""
    L = env.unwrapped.layout
    x = tcp_now[:3, 0].copy()
    x[2] = 0.0
    x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
    z = np.array([0.0, 0.0, -1.0])
    top = L.bin_floor_z_m + L.bin_wall_height_m + cfg.bin_release_height_m
    cx, cy = L.bin_center_xy_m
    poses = []
    for dx, dy in ((0.0, 0.0), (0.0, 0.08), (-0.08, 0.0)):
        for turn in (0.0, 45.0, -45.0, 90.0, -90.0, 135.0, -135.0):
            a = np.radians(turn)
            xa = np.array([x[0] * np.cos(a) - x[1] * np.sin(a), x[0] * np.sin(a) + x[1] * np.cos(a), 0.0])
            T = np.eye(4)
            T[:3, 0], T[:3, 1], T[:3, 2] = xa, np.cross(z, xa), z
            T[:3, 3] = [cx + dx, cy + dy, top]
            poses.append(T)
    return poses


def _held(u, target: int, drv: ArmDriver, before: np.ndarray) -> bool:
    """Whether the grasp target came up with the hand: at least 5 cm above where it lay and
    within 20 cm of the TCP (privileged state, for the failure kind only)."""
    if target < 0:
        return False
    p = u.object_positions()[target]
    near = float(np.linalg.norm(p - drv.tcp_measured()[:3, 3])) < 0.20
    return bool(near and p[2] > before[target][2] + 0.05)


def _shake_free(drv: ArmDriver, cfg: PrimitiveConfig) -> bool:
    """After the release: while the wrist still feels a load (an object wedged in the gap
    between F1 and F2 stays with the open hand), spread F1/F2 apart and back, at most twice.
    Sensed, not privileged: the F/T reading and the finger contacts. Returns whether it had
    to spread."""
    spread = False
    for _ in range(2):
        w = drv.step()
        fingers = drv.agent.finger_contact_forces()
        if float(np.linalg.norm(w[:3])) < cfg.release_load_n and max(fingers.values()) < cfg.release_load_n:
            break
        spread = True
        drv.set_hand(0.0, spread=cfg.release_spread_rad, duration_s=0.5)
        for _ in range(6):
            drv.step()
        drv.set_hand(0.0, spread=0.0, duration_s=0.5)
    return spread


def _surely_empty(u, target: int, drv: ArmDriver, before: np.ndarray, cfg: PrimitiveConfig) -> bool:
    """After the lift: the hand surely holds nothing (target below 1 cm above where it lay,
    no finger contact, no wrist load)."""
    # read off the last control step: no step of its own, so the run is the same either way
    rose = float(u.object_positions()[target][2] - before[target][2]) if target >= 0 else 0.0
    fingers = drv.agent.finger_contact_forces()
    load = drv.log.force_n[-1] if drv.log.force_n else 0.0
    return rose < 0.01 and max(fingers.values()) < cfg.finger_contact_n and load < cfg.release_load_n


def _judge_grasp_failure(u, target, before, base, prim, drv, outcome) -> Outcome:
    after = u.object_positions()
    kw = dict(peak_force_n=drv.log.peak_force_n, sim_steps=drv.log.steps)
    if target >= 0:
        d0 = float(np.linalg.norm(before[target][:2] - base[:2]))
        d1 = float(np.linalg.norm(after[target][:2] - base[:2]))
        kw.update(displacement_m=float(np.linalg.norm(after[target] - before[target])),
                  toward_robot_m=d0 - d1)
    why = ("hard_force_limit" if prim.aborted_by_force else "no_target" if target < 0
           else "slipped_on_lift" if prim.contact else "no_contact")
    return outcome(EXECUTION_FAILURE, f"not in the bin: {why.replace('_', ' ')} ({prim.reason}; "
                   "decided after the lift)", failure=why, **kw)


def _wait_at_rest(drv: ArmDriver, u, cfg: PrimitiveConfig) -> None:
    """Hold the arm still until every object is slower than ``cfg.rest_speed_m_s`` on two
    control steps running, at most ``cfg.park_settle_max_s``."""
    calm = 0
    for _ in range(max(1, int(round(cfg.park_settle_max_s / drv.dt)))):
        drv.step()
        calm = calm + 1 if float(u.object_speeds().max(initial=0.0)) < cfg.rest_speed_m_s else 0
        if calm >= 2:
            break


def _go(drv: ArmDriver, ctx: ExecutionContext, goal_q: np.ndarray | None = None,
        goal_T: np.ndarray | list[np.ndarray] | None = None, obstacles: np.ndarray | None = None) -> str:
    """Planned move to a joint goal or to the first reachable of one or more pose goals; falls
    back to a straight joint move when no path is found. Returns "planned", "direct" or
    "unreachable"."""
    q_plan = drv.planning_qpos()
    keep = drv.tcp_cmd()[:3, 3]
    ctx.planner.set_obstacles(obstacles, keep_out_center=keep, keep_out_radius_m=0.25)
    if goal_T is not None:
        goals = [goal_T] if isinstance(goal_T, np.ndarray) and goal_T.ndim == 2 else list(goal_T)
        res = None
        for T in goals:
            res = ctx.planner.plan_to_pose(T, q_plan)
            if res.ok:
                break
        if res is None or not res.ok:
            for T in goals:
                q_goal, _ = ctx.planner.ik(T, q_plan, use_obstacles=False)
                if q_goal is not None:
                    drv.move_joints(q_goal[:7])
                    return "direct"
            return "unreachable"
    else:
        full_goal = q_plan.copy()
        full_goal[:7] = goal_q
        res = ctx.planner.plan_to_qpos(full_goal, q_plan)
        if not res.ok:
            drv.move_joints(np.asarray(goal_q, float))
            return "direct"
    drv.follow(res.positions)
    return "planned"


def execute(env, facet: Facet, action: str, frame: Frame, ctx: ExecutionContext | None = None,
            scene_points_world: np.ndarray | None = None, stop_when_decided: bool = False) -> Outcome:
    """Plan, run and judge one (facet, action) on a ``PileClear-v1`` env.

    ``stop_when_decided`` (for lookaheads, whose scene is restored afterwards): a grasp whose
    target has not risen 1 cm after the 22 cm lift, with nothing touching the fingers and no
    load on the wrist, has failed whatever follows; the carry to the bin, the release and the
    return are then skipped and the failure is judged there.

    Parameters
    ----------
    env : gymnasium env (``PileClear-v1``, ``pd_joint_pos``), possibly wrapped
    facet : Facet of ``frame``
    action : one of ``ACTIONS``
    frame : the frame the facet came from (its ground truth judges the outcome)
    ctx : reusable planner and primitive settings (built on first use when None)
    scene_points_world : (M, 3) obstacles for planning; default: back-projected ``frame``
    """
    t0 = time.perf_counter()
    check_action(action)
    if not isinstance(facet, Facet):
        raise ValueError(f"expected a Facet, got {type(facet).__name__}")
    if facet.frame_id != frame.frame_id:
        raise ValueError(f"facet is from frame {facet.frame_id}, not from the given frame {frame.frame_id}")
    u = env.unwrapped
    ctx = ctx or make_context(env)
    cfg = ctx.primitive_config
    if scene_points_world is None:
        scene_points_world = scene_cloud(u, frame.depth_m, frame, stride=2)
    target = facet_target(facet, frame)
    base = np.asarray(u.layout.robot_base_m, float)
    poses = launch_pose_candidates(facet, action, base, cfg)  # ValueError on a NaN facet

    deviation_deg = 0.0

    def outcome(status, reason, **kw):
        kw.setdefault("target", target)
        kw.setdefault("launch_deviation_deg", deviation_deg)
        kw.setdefault("objects_in_bin", u.counts()["in_bin"])
        return Outcome(status=status, action=action, reason=reason,
                       wall_s=time.perf_counter() - t0, **kw)

    drv = ArmDriver(env, cfg)
    ctx.last_motion_log = drv.log
    ctx.planner.set_obstacles(scene_points_world)
    reasons = []
    # IK solutions nearest the perceive configuration, wherever the arm waits (over the bin
    # after a grasp): launch configurations do not depend on where the last action ended
    perceive_q = drv.planning_qpos()
    perceive_q[:7] = u.agent.keyframes["perceive"].qpos[:7]
    for lp in poses:
        q_start = _preshape_qpos(drv.planning_qpos(), lp.flex_rad, lp.spread_rad)
        q_launch, why = ctx.planner.ik(lp.tcp_world, q_start,
                                       reference_qpos=_preshape_qpos(perceive_q, lp.flex_rad, lp.spread_rad))
        # A push or pull launched at the edge of the workspace has no room for its stroke:
        # check that before planning a path there.
        if (q_launch is not None and action in ("push", "pull")
                and ctx.planner.ik(stroke_end_pose(lp, action, cfg), q_launch, use_obstacles=False)[0] is None):
            q_launch, why = None, f"the {action} stroke leaves the workspace"
        plan = (ctx.planner.plan_to_qpos(q_launch, q_start) if q_launch is not None
                else PlanResult(False, reason=why))
        if plan.ok:
            break
        reasons.append(plan.reason)
    else:
        return outcome(PLANNING_FAILURE, f"{len(poses)} launch poses: " + "; ".join(sorted(set(reasons))),
                       failure="planning")

    deviation_deg = float(np.degrees(lp.deviation_rad))
    before = u.object_positions()
    before_status = u.object_status()
    saved = snapshot(env)
    try:
        drv.set_hand(lp.flex_rad, lp.spread_rad, duration_s=0.4)
        drv.follow(plan.positions)
        prim = PRIMITIVES[action](drv, lp)
        if action in GRASPS:
            lifted = _held(u, target, drv, before)
            if stop_when_decided and not lifted and _surely_empty(u, target, drv, before, cfg):
                return _judge_grasp_failure(u, target, before, base, prim, drv, outcome)
            to_bin = _go(drv, ctx, goal_T=_bin_poses(env, drv.tcp_cmd(), cfg), obstacles=scene_points_world)
            carried = _held(u, target, drv, before)
            drv.mark("release")
            drv.set_hand(0.0, duration_s=cfg.release_time_s)
            for _ in range(10):
                drv.step()
            _shake_free(drv, cfg)
            parked = cfg.park_over_bin and to_bin != "unreachable"
        else:
            retreat(drv, lp, cfg.retreat_m)
            parked = False
        if parked:
            drv.mark("park")
            _wait_at_rest(drv, u, cfg)
        else:
            drv.mark("return")
            _go(drv, ctx, goal_q=u.agent.keyframes["perceive"].qpos[:7], obstacles=None)
            drv.set_hand(0.0, duration_s=0.2)
            for _ in range(6):
                drv.step()
    except PhysicsBlowUp as e:
        restore(env, saved)
        return outcome(EXECUTION_FAILURE, f"physics blow-up ({e}); pile restored", failure="blow_up",
                       peak_force_n=drv.log.peak_force_n, sim_steps=drv.log.steps)
    after = u.object_positions()
    status = u.object_status()
    kw = dict(peak_force_n=drv.log.peak_force_n, sim_steps=drv.log.steps)
    if target >= 0:
        disp = float(np.linalg.norm(after[target] - before[target]))
        d0 = float(np.linalg.norm(before[target][:2] - base[:2]))
        d1 = float(np.linalg.norm(after[target][:2] - base[:2]))
        kw.update(displacement_m=disp, toward_robot_m=d0 - d1)
    else:
        disp, d0, d1 = 0.0, 0.0, 0.0
    if action in GRASPS:
        if target >= 0:
            ok = status[target] == "bin" and before_status[target] != "bin"
        else:
            ok = status.count("bin") > before_status.count("bin")
        if ok:
            return outcome(SUCCESS, "object in the bin", **kw)
        if prim.aborted_by_force:
            why = "hard_force_limit"
        elif target < 0:
            why = "no_target"
        elif not lifted:
            why = "slipped_on_lift" if prim.contact else "no_contact"
        elif not carried:
            why = "dropped_in_transit"
        elif to_bin == "unreachable":
            why = "bin_unreachable"
        else:
            why = "missed_bin"
        return outcome(EXECUTION_FAILURE, f"not in the bin: {why.replace('_', ' ')} ({prim.reason})",
                       failure=why, **kw)
    if target < 0:
        return outcome(EXECUTION_FAILURE, "facet lies on no object", failure="no_target", **kw)
    fail_kind = ("hard_force_limit" if prim.aborted_by_force
                 else "no_contact" if not prim.contact else "too_little_motion")
    if action == "push":
        if status[target] != "table" and disp >= PUSH_MIN_MOVE_M:
            fail_kind = "pushed_off_table"
        ok = disp >= PUSH_MIN_MOVE_M and status[target] == "table"
        return outcome(SUCCESS if ok else EXECUTION_FAILURE,
                       f"moved {disp * 100:.1f} cm ({prim.reason})", failure="" if ok else fail_kind, **kw)
    ok = (d0 - d1) >= PULL_MIN_TOWARD_M
    return outcome(SUCCESS if ok else EXECUTION_FAILURE,
                   f"{(d0 - d1) * 100:.1f} cm toward the robot ({prim.reason})",
                   failure="" if ok else fail_kind, **kw)


# ---- sessions -------------------------------------------------------------------------------
@dataclass
class SessionConfig:
    """How a :class:`SimSession` builds its env and perceives."""

    objects: str = "paper10"
    num_objects: int | None = None
    object_seed: int = 0
    depth_noise: bool = True
    #: pile layout name (``pile_task.envs.layout.PILE_LAYOUTS``)
    layout: str = "paper"
    #: back-projection stride for the scene cloud (freeSpace and planning obstacles), px
    cloud_stride: int = 2
    #: facets whose COG is outside the table top (grown by this margin) are not candidates:
    #: the robot knows its table; the bin and its own mount are not to be manipulated
    workspace_margin_m: float = 0.0
    #: facets with more than this share of pixels on the robot are dropped
    max_robot_share: float = 0.3
    video_dir: str | None = None
    #: render one video frame every this many control steps (CPU rendering is slow)
    video_every: int = 4
    primitive_config: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    planner_config: PlannerConfig = field(default_factory=PlannerConfig)


class SimSession:
    """A :class:`eval.session.PileSession` on ``PileClear-v1``.

    ``observe`` renders a frame, self-filters the robot, detects facets on the table top and
    computes their Table I features (moveMatch against the previous frame's facets);
    ``execute`` runs one (facet, action) of the last observation. ``try_candidate`` is the
    privileged lookahead (exact snapshot, execute, exact restore) for the oracle and the
    labeller.
    """

    def __init__(self, config: SessionConfig = SessionConfig(), env=None):
        import gymnasium as gym

        import pile_task  # noqa: F401  (registers the env)

        self.config = config
        if env is None:
            env = gym.make("PileClear-v1", obs_mode="none", objects=config.objects,
                           num_objects=config.num_objects, object_seed=config.object_seed,
                           depth_noise=config.depth_noise, layout=config.layout,
                           render_mode="rgb_array" if config.video_dir else None)
            if config.video_dir:
                from mani_skill.utils.wrappers import RecordEpisode

                k = max(1, int(config.video_every))
                env = RecordEpisode(env, config.video_dir, save_trajectory=False, save_video=True,
                                    video_fps=max(1, env.unwrapped.control_freq // k),
                                    save_video_trigger=lambda n: n % k == 0)
        self.env = env
        self.u = env.unwrapped
        self.ctx = make_context(env, config.planner_config, config.primitive_config)
        self._candidates: CandidateSet | None = None
        self._frame: Frame | None = None
        self._points: np.ndarray | None = None
        self._previous: list | None = None
        self.timings: dict[str, list[float]] = {"render": [], "perceive": [], "execute": []}

    # ---- PileSession ------------------------------------------------------------------------
    def _flush_video(self) -> None:
        # RecordEpisode only flushes on reset/close when its frame trigger happens to fire on
        # that step; flush whatever was recorded ourselves.
        rec = self.env
        while rec is not None and not hasattr(rec, "flush_video"):
            rec = getattr(rec, "env", None)
        if rec is not None and getattr(rec, "render_images", None):
            rec.flush_video()

    def reset(self, seed: int) -> None:
        self._flush_video()
        # Rebuild the scene every episode: PhysX caches then never carry over from an earlier
        # episode, so a seed gives the same run whatever ran before it in this process.
        self.env.reset(seed=int(seed), options=dict(reconfigure=True))
        self._candidates = self._frame = self._points = None
        self._previous = None

    def observe(self) -> CandidateSet:
        from pile_task.perception import facet_features

        t0 = time.perf_counter()
        frame = self.u.capture_frame()
        t1 = time.perf_counter()
        facets, depth = frame_facets(frame)
        x0, x1, y0, y1 = self.u.layout.table_xy_m
        m = self.config.workspace_margin_m
        keep = []
        for f in facets:
            cx, cy = float(f.cog[0]), float(f.cog[1])
            if not (x0 - m <= cx <= x1 + m and y0 - m <= cy <= y1 + m):
                continue
            keep.append(f)
        for i, f in enumerate(keep):
            f.index = i
        points = scene_cloud(self.u, depth, frame, stride=self.config.cloud_stride)
        base = np.asarray(self.u.layout.robot_base_m, float)
        if keep:
            feats = facet_features(keep, points, base, frame.support_plane, previous=self._previous)
            zone = self.u.in_graspable_zone(np.stack([f.cog for f in keep]))
        else:
            feats = np.zeros((0, 41))
            zone = np.zeros(0, dtype=bool)
        t2 = time.perf_counter()
        self.timings["render"].append(t1 - t0)
        self.timings["perceive"].append(t2 - t1)
        self._frame, self._points, self._previous = frame, points, keep
        self._candidates = CandidateSet(facets=keep, features=feats, in_graspable_zone=zone,
                                        frame_id=frame.frame_id, extra={"frame": frame})
        return self._candidates

    def _facet(self, facet_index: int) -> Facet:
        if self._candidates is None:
            raise RuntimeError("observe() must be called before execute()")
        n = len(self._candidates)
        if not isinstance(facet_index, (int, np.integer)) or not 0 <= facet_index < n:
            raise ValueError(f"expected a facet index in [0, {n}), got {facet_index!r}")
        return self._candidates.facets[int(facet_index)]

    def execute(self, facet_index: int, action: str) -> Outcome:
        check_action(action)
        facet = self._facet(facet_index)
        t0 = time.perf_counter()
        out = execute(self.env, facet, action, self._frame, self.ctx, scene_points_world=self._points)
        self.timings["execute"].append(time.perf_counter() - t0)
        return out

    def pile_fingerprint(self) -> str:
        """Fingerprint of the settled pile (:meth:`PileClearEnv.pile_fingerprint`)."""
        return self.u.pile_fingerprint()

    def frame_fingerprint(self) -> str | None:
        """Fingerprint of the last perceived depth frame (mm), None before the first."""
        from pile_task.types import depth_fingerprint

        return None if self._frame is None else depth_fingerprint(self._frame.depth_m)

    def counts(self) -> dict:
        c = self.u.counts()
        return {k: int(c[k]) for k in ("in_bin", "on_table", "on_floor", "total")}

    def close(self) -> None:
        self._flush_video()
        self.env.close()

    # ---- privileged ---------------------------------------------------------------------
    def try_candidate(self, facet_index: int, action: str) -> bool:
        """Would ``execute(facet_index, action)`` succeed now? Runs it, then restores exactly."""
        return self.lookahead(facet_index, action).success

    def lookahead(self, facet_index: int, action: str) -> Outcome:
        facet = self._facet(facet_index)
        check_action(action)
        snap = snapshot(self.env)
        out = None
        try:
            # Step the bare env so a video recorder does not film the lookahead.
            out = execute(self.u, facet, action, self._frame, self.ctx, scene_points_world=self._points,
                          stop_when_decided=True)
            return out
        finally:
            # A planning failure never touched the scene: no rebuild needed.
            if out is None or out.status != PLANNING_FAILURE:
                restore(self.env, snap)


def make_session(args) -> SimSession:
    """Session factory for ``eval.evaluate`` (reads ``objects``, ``num_objects``, ``layout``,
    ``video``, ``out``)."""
    video_dir = None
    if getattr(args, "video", False):
        from pathlib import Path

        video_dir = str(Path(args.out) / "videos")
    return SimSession(SessionConfig(objects=str(args.objects), num_objects=args.num_objects,
                                    layout=str(getattr(args, "layout", "paper")),
                                    video_dir=video_dir))
