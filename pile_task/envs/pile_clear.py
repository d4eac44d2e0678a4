"""PileClear-v1: a Barrett WAM with a BarrettHand clears a pile of unknown objects into a bin."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.registration import register_env
from mani_skill.utils.structs.types import SceneConfig, SimConfig

from pile_task.config_checks import contact_offset, finite_number, integer_at_least, rim_height
from pile_task.constants import CONTACT_OFFSET_M, ENV_ID, MAX_EPISODE_STEPS
from pile_task.envs.cell import CellBuilding
from pile_task.envs.kinect import KinectFrames
from pile_task.envs.pile_building import PileBuilding, PileExplodedError, pile_exploded  # noqa: F401  (re-exported)
from pile_task.envs.render import default_render_backend, draw_last, skip_brdf_lut
from pile_task.layouts import KINECT_K, KINECT_SIZE, CellLayout, PileLayout, cell_layout, pile_layout
from pile_task.objects import build_actor, load_object_set
from pile_task.robot.kinematics import graspable_radii_cached
from pile_task.robot.wam_bhand import WamBHand  # noqa: F401  (registers the agent)
from pile_task.sim_handles import rigid_body, sapien_object
from pile_task.types import objects_lost, pose_fingerprint

#: Angular damping of the objects (1/s), standing in for rolling resistance.
ANGULAR_DAMPING = 1.0

#: PhysX TGS position iterations per substep. They are most of the physics cost, but they
#: hold the grasps: with fewer, grasps slip, thin plates and sticks most of all (the grasp
#: bench at 20 and 10 iterations: docs/experiments/grasp-bench.md).
SOLVER_POSITION_ITERATIONS = 20



def _drop_light_spec(env_id: str) -> None:
    """Remove the light spec of ``env_id`` that :mod:`pile_task.registration` registered, so
    that ManiSkill registers the real one without gymnasium's warning about an override."""
    import gymnasium as gym

    spec = gym.registry.get(env_id)
    # by its entry point's string: this module sits below pile_task.registration
    if spec is not None and str(spec.entry_point).startswith("pile_task.registration:"):
        del gym.registry[env_id]


_drop_light_spec(ENV_ID)


def _check_camera(camera_eye, camera_target) -> None:
    """Refuse a camera eye or target that is not 3 finite numbers, or an eye below the table."""
    for name, v in (("camera_eye", camera_eye), ("camera_target", camera_target)):
        try:
            ok = v is None or (np.shape(v) == (3,) and bool(np.all(np.isfinite(np.asarray(v, float)))))
        except (TypeError, ValueError):  # not numbers
            ok = False
        if not ok:
            raise ValueError(f"expected {name} as 3 finite numbers (m), got {v!r}")
    if camera_eye is not None and float(camera_eye[2]) <= 0.0:
        raise ValueError(f"expected camera_eye above the table top (z > 0 m), got {camera_eye!r}")


def _cell(camera_eye, camera_target, rim_height_m, inner_rim_height_m, name: str = "standard") -> CellLayout:
    """The named cell with the camera and rim heights asked for (None: the defaults), checked."""
    cell = cell_layout(name)
    outer = cell.reach_rim_height_m if rim_height_m is None else rim_height("rim_height_m", rim_height_m)
    inner = (outer if rim_height_m is not None else cell.reach_rim_inner_height_m) if inner_rim_height_m is None \
        else rim_height("inner_rim_height_m", inner_rim_height_m)
    layout = dataclasses.replace(
        cell, camera_eye_m=tuple(camera_eye) if camera_eye is not None else cell.camera_eye_m,
        camera_target_m=tuple(camera_target) if camera_target is not None else cell.camera_target_m,
        reach_rim_height_m=outer, reach_rim_inner_height_m=inner,
    )
    view = np.subtract(layout.camera_target_m, layout.camera_eye_m)
    if np.linalg.norm(view) < 0.3:
        raise ValueError("expected the camera eye at least 0.3 m from its target")
    if np.linalg.norm(view[:2]) < 1e-3 * np.linalg.norm(view):
        # look_at's "up" is +z: straight down it gives no left axis and a pose that is
        # not a rotation (the back-projected table came out 0.75 m low)
        raise ValueError(f"expected a camera that does not look straight down (a horizontal offset between "
                         f"eye and target), got eye {layout.camera_eye_m} and target {layout.camera_target_m}")
    return layout


@register_env(ENV_ID, max_episode_steps=MAX_EPISODE_STEPS)
class PileClearEnv(CellBuilding, PileBuilding, KinectFrames, BaseEnv):
    """**Task:** clear a pile of unknown objects from the table into the bin beside it, with a
    Barrett WAM arm and a BarrettHand, seeing the scene through a Kinect-like RGB-D camera.

    **Randomisations:** each reset drops the chosen objects (default: the ``paper10`` set,
    the same 10 objects every episode, as in the paper) one by one, in a random order and
    random orientation, over a random point of the pile region, and lets each settle before
    the next falls, so that they overlap and occlude each other. Where the pile lies, and
    which settled positions are dropped again, is the pile layout
    (:data:`pile_task.layouts.PILE_LAYOUTS`; default ``"paper"``: the pile reaches the
    white line but every object starts inside the graspable zone, and the reach rim, a low
    wall 0.92 m from the base, keeps what is knocked away within a pull's reach, and the
    inner rim, 0.26 m from it, what rolls toward the robot within a grasp's). The object
    set itself is drawn once from ``object_seed``; the pile from the episode seed. Same
    seed, same pile.
    Kinect depth noise (``pile_task.sensor``) is seeded per episode and frame.

    **Success:** every object lies in the bin. **Fail:** an object fell to the floor, or (a
    cell with ``workspace_radius_m``, the dense tiers') lies on the table beyond the outer
    rim, where no primitive reaches: it has left the workspace for good.

    Options (constructor keyword arguments): ``objects`` ("paper10", "manmade", "natural",
    "all", or a folder of meshes), ``num_objects``, ``object_seed``, ``depth_noise``,
    ``camera_eye`` / ``camera_target`` (metres, world frame), ``layout`` (a pile layout
    name: "paper", "straddle", "far"), ``solver_position_iterations`` (PhysX TGS position
    iterations per substep, default 20: fewer are cheaper but let grasps slip, see
    :data:`SOLVER_POSITION_ITERATIONS`), ``contact_offset_m`` (PhysX contact offset of every
    shape, default 0.02 m, :data:`CONTACT_OFFSET_M`), ``rim_height_m`` (both reach rims'
    height, m; None: :data:`~pile_task.constants.RIM_HEIGHT_M`) and ``inner_rim_height_m``
    (the inner rim's alone, over ``rim_height_m``), ``cell`` (a named cell,
    :data:`pile_task.layouts.CELLS`: "standard", or "large-bin" for 20-30 objects), ``bank``
    and ``bank_index`` (start from a bank's settled pile, :mod:`pile_task.banks`, without
    settling again; the bank sets the objects, layout and cell). Reset options:
    ``objects_in_play`` (drop only these object indices), ``bank_index`` (another pile of the
    bank) and ``arrangement`` (a hand-designed arrangement,
    :func:`pile_task.banks.tiers.arrangement`, placed and settled instead of a dropped pile).

    The graspable zone (the paper's white line): the annulus around the robot base where a
    palm-down grasp is kinematically possible, from the fingertips at the table up to a
    0.25 m lift (:func:`pile_task.robot.kinematics.graspable_radii`). Beyond its outer
    radius the robot can only push or pull. See :meth:`in_graspable_zone`.
    """

    SUPPORTED_ROBOTS = ["wam_bhand"]
    SUPPORTED_OBS_MODES = ("none", "state", "state_dict", "rgbd", "rgb", "depth",
                           "pointcloud", "sensor_data", "rgb+depth+segmentation")
    agent: WamBHand

    def __init__(self, *args, robot_uids="wam_bhand", objects: str = "paper10",
                 num_objects: int | None = None, object_seed: int = 0, depth_noise: bool = True,
                 camera_eye: tuple[float, float, float] | None = None,
                 camera_target: tuple[float, float, float] | None = None,
                 settle_max_s: float = 2.0, layout: str = "paper",
                 solver_position_iterations: int = SOLVER_POSITION_ITERATIONS,
                 contact_offset_m: float = CONTACT_OFFSET_M, rim_height_m: float | None = None,
                 inner_rim_height_m: float | None = None, cell: str = "standard", bank=None, bank_index: int = 0,
                 **kwargs):
        self.bank, self.bank_index = None, 0
        if bank is not None:  # the bank says which objects, layout and cell its piles need
            objects, num_objects, object_seed, layout, cell = self._adopt_bank(
                bank, bank_index, dict(objects=objects, num_objects=num_objects, object_seed=object_seed,
                                       layout=layout, cell=cell, contact_offset_m=contact_offset_m,
                                       rim_height_m=rim_height_m))
        self.cell_name = str(cell)
        if num_objects is not None and (not isinstance(num_objects, (int, np.integer)) or num_objects < 1):
            raise ValueError(f"expected num_objects to be a positive int or None, got {num_objects!r}")
        if not isinstance(objects, (str, Path)):
            raise ValueError(f"expected objects to be a set name or a folder path, got {objects!r}")
        _check_camera(camera_eye, camera_target)
        if finite_number("settle_max_s (s)", settle_max_s) <= 0:
            raise ValueError(f"expected settle_max_s > 0 s, got {settle_max_s!r}")
        # read by _default_sim_config, during BaseEnv.__init__
        self.solver_position_iterations = integer_at_least(
            "solver_position_iterations", solver_position_iterations, 1)
        if self.solver_position_iterations > 255:  # PhysX's own limit
            raise ValueError(f"expected solver_position_iterations <= 255, got {solver_position_iterations!r}")
        self.contact_offset_m = contact_offset("contact_offset_m", contact_offset_m)
        self.layout = _cell(camera_eye, camera_target, rim_height_m, inner_rim_height_m, self.cell_name)
        # Load (and validate) the object set before the scene exists: bad input fails early.
        self.object_specs = load_object_set(str(objects), seed=object_seed, num_objects=num_objects)
        if self.bank is not None:
            from pile_task.banks.record import check_objects_match

            check_objects_match(self.bank.objects, self.object_specs, "PileClear-v1(bank=...)")
        self.objects_option = str(objects)
        self.object_seed = int(object_seed)  # (load_object_set checked it)
        if not isinstance(depth_noise, (bool, np.bool_)):  # bool("false") is True
            raise ValueError(f"expected depth_noise True or False, got {depth_noise!r}")
        self.depth_noise = bool(depth_noise)
        self.settle_max_s = float(settle_max_s)
        self.grasp_r_min_m, self.grasp_r_max_m = graspable_radii_cached()
        self.pile_layout: PileLayout = pile_layout(layout)
        self.pile_layout.band_radii_m(self.grasp_r_max_m)  # checks the band is non-empty
        self.pile_center_xy = np.array([self.grasp_r_max_m + self.pile_layout.center_from_line_m, 0.0])
        self._in_play = list(range(len(self.object_specs)))
        self._beyond_line_set: set[int] = set()
        #: objects that started the episode beyond the line (None before the first reset)
        self.start_beyond_line: int | None = None
        #: drops after the first one of each object, and objects laid down by the fallback,
        #: in the last reset
        self.pile_redrops = 0
        self.pile_fallbacks = 0
        self._frame_counter = 0
        kwargs.setdefault("sim_backend", "physx_cpu")
        # Render on the CPU where there is no CUDA device, instead of asking for sapien_cuda
        # and getting ManiSkill's fallback warning on every env build.
        kwargs.setdefault("render_backend", default_render_backend())
        # Rebuild the scene at every reset: a plain reset keeps PhysX caches (contacts, solver
        # warm starts) from the previous episode, and the same seed would give a different
        # pile depending on what ran before.
        kwargs.setdefault("reconfiguration_freq", 1)
        super().__init__(*args, robot_uids=robot_uids, **kwargs)

    # ---- configuration hooks ------------------------------------------------------------
    @property
    def _default_sim_config(self):
        # dt = 1/100 s and 20 TGS position iterations hold grasps (maniskill-notes).
        return SimConfig(sim_freq=100, control_freq=20,
                         scene_config=SceneConfig(solver_position_iterations=self.solver_position_iterations,
                                                  solver_velocity_iterations=1,
                                                  contact_offset=self.contact_offset_m,
                                                  enable_enhanced_determinism=True))

    @property
    def _default_sensor_configs(self):
        w, h = KINECT_SIZE
        pose = sapien_utils.look_at(list(self.layout.camera_eye_m), list(self.layout.camera_target_m))
        return [CameraConfig("kinect", pose=pose, width=w, height=h, intrinsic=KINECT_K,
                             near=0.1, far=5.0)]

    @property
    def _default_human_render_camera_configs(self):
        pose = sapien_utils.look_at([1.3, 1.1, 1.2], [0.45, -0.1, 0.0])
        return CameraConfig("render_camera", pose=pose, width=640, height=480, fov=1.0,
                            near=0.05, far=10.0)

    def _load_agent(self, options: dict):
        super()._load_agent(options, sapien.Pose(p=list(self.layout.robot_base_m)))

    def _load_scene(self, options: dict):
        self._build_cell()
        self.objs = [build_actor(self.scene, spec, name=f"obj{i}_{spec.name}")
                     for i, spec in enumerate(self.object_specs)]
        for o in self.objs:
            # PhysX has no rolling resistance: without damping, cans and balls roll forever.
            rigid_body(o).angular_damping = ANGULAR_DAMPING

    # ---- episode ------------------------------------------------------------------------
    @property
    def episode_seed(self) -> int:
        return int(self._episode_seed[0])

    def _park_pose(self, i: int) -> sapien.Pose:
        # Objects not yet dropped wait on the floor far from the cell.
        return sapien.Pose(p=[-3.0 - 0.4 * (i % 5), -2.0 + 0.4 * (i // 5), -self.layout.table_height_m + 0.15])

    def _after_reconfigure(self, options: dict):
        super()._after_reconfigure(options)
        # Every rebuild makes new camera components; a worker's first frame would otherwise
        # wait seconds for a BRDF table that shades nothing here (envs/render.py).
        skip_brdf_lut(self.scene, [*self._sensors.values(), *self._human_render_cameras.values()])
        draw_last(self.scene, self.ground)  # the same frames, rendered faster (envs/render.py)

    def _adopt_bank(self, bank, index, requested: dict) -> tuple:
        """Load ``bank`` (a path or a :class:`~pile_task.banks.PileBank`), refuse one of another
        cell, package version or set-up than asked for, and return the objects, object count,
        object seed and layout its piles were built with."""
        from pile_task.banks import PileBank, check_bank_matches, load_bank

        self.bank = bank if isinstance(bank, PileBank) else load_bank(bank)
        where = str(bank) if not isinstance(bank, PileBank) else f"{bank.tier}/{bank.split}"
        check_bank_matches(self.bank, where)
        env = self.bank.env
        defaults = dict(objects="paper10", num_objects=None, object_seed=0, layout="paper", cell="standard",
                        contact_offset_m=CONTACT_OFFSET_M, rim_height_m=None)
        bank_values = dict(env, cell=env.get("cell", "standard"), contact_offset_m=self.bank.cell["contact_offset_m"],
                           rim_height_m=self.bank.cell["rim_height_m"])
        clash = {k: (v, bank_values.get(k)) for k, v in requested.items()
                 if v != defaults[k] and v != bank_values.get(k)}
        if clash:
            raise ValueError(f"expected PileClear-v1's settings to be the bank's or left at their defaults, got "
                             f"{clash} (asked, the bank's)")
        self.bank_index = self._check_bank_index(index)
        return env["objects"], env["num_objects"], int(env["object_seed"]), env["layout"], bank_values["cell"]

    def _check_bank_index(self, index) -> int:
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= int(index) < len(self.bank):
            raise ValueError(f"expected bank_index an integer in [0, {len(self.bank)}), got {index!r}")
        return int(index)

    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        if self.bank is not None:
            from pile_task.banks.record import restore_pile

            self._frame_counter = 0
            self.settle_steps = self.pile_redrops = self.pile_fallbacks = 0
            index = options.get("bank_index", self.bank_index) if options else self.bank_index
            restore_pile(self, self.bank.piles[self._check_bank_index(index)])
            return
        rng = np.random.default_rng(self.episode_seed)
        self._frame_counter = 0
        qpos = self.agent.keyframes["perceive"].qpos
        self.agent.reset(torch.as_tensor(qpos, dtype=torch.float32)[None])
        self.agent.robot.set_joint_drive_targets(torch.as_tensor(qpos, dtype=torch.float32)[None],
                                                 joints=self.agent.robot.get_active_joints())
        for i, obj in enumerate(self.objs):
            obj.set_pose(self._park_pose(i))
            obj.set_linear_velocity(torch.zeros(1, 3))
            obj.set_angular_velocity(torch.zeros(1, 3))
        if options and options.get("arrangement") is not None:
            self._arrange(options["arrangement"], rng)
            return
        order = list(rng.permutation(len(self.objs)))
        # options["objects_in_play"]: drop only these objects (e.g. one object alone for the
        # grasp bench); the others stay parked off the cell.
        in_play = options.get("objects_in_play") if options else None
        if in_play is not None:
            ok = (not isinstance(in_play, (str, bytes)) and hasattr(in_play, "__iter__")
                  and all(isinstance(i, (int, np.integer)) and not isinstance(i, bool) for i in in_play))
            ids = [int(i) for i in in_play] if ok else []
            if not ids or any(not 0 <= i < len(self.objs) for i in ids):
                raise ValueError(f"expected objects_in_play as object indices in [0, {len(self.objs)}), "
                                 f"got {in_play!r}")
            order = [i for i in order if i in set(ids)]
        self._build_pile(order, rng)

    # ---- state queries (privileged: judging and labelling only) --------------------------
    def object_positions(self) -> np.ndarray:
        """(n, 3) world positions of the objects' frames."""
        # The SAPIEN entities directly: ManiSkill's batched Pose costs more than the physics.
        return np.array([sapien_object(o).pose.p for o in self.objs], dtype=np.float64)

    def pile_fingerprint(self) -> str:
        """16 hex digits of a SHA-256 of the objects' poses, positions rounded to 0.1 mm and
        unit quaternions (sign fixed) to 1e-4: two machines that settled the same pile give
        the same digits; a pile that settled otherwise (another CPU's float path) does not."""
        return pose_fingerprint(np.array([np.concatenate([sapien_object(o).pose.p, sapien_object(o).pose.q])
                                          for o in self.objs], dtype=np.float64))

    def object_speeds(self) -> np.ndarray:
        """(n,) linear speeds of the objects, m/s."""
        v = np.array([rigid_body(o).linear_velocity for o in self.objs], dtype=np.float64)
        return np.linalg.norm(v, axis=1)

    def object_status(self) -> list[str]:
        """Per object: "bin", "table", "floor", "out" (on the table beyond the cell's
        ``workspace_radius_m``: left the workspace), "other" (held, or on the robot) or
        "parked" (left out of play by the reset option ``objects_in_play``)."""
        p = self.object_positions()
        L = self.layout
        in_play = set(self._in_play)
        out = []
        for i, pi in enumerate(p):
            if i not in in_play:
                out.append("parked")
            elif L.in_bin(pi):
                out.append("bin")
            elif L.on_floor(pi):
                out.append("floor")
            elif L.on_table(pi):
                out.append("out" if L.out_of_workspace(pi) else "table")
            else:
                out.append("other")
        return out

    def counts(self) -> dict[str, int]:
        """Objects in play by place (parked ones count nowhere, not even in ``total``);
        ``out_of_workspace``: on the table beyond the cell's workspace (not ``on_table``)."""
        s = self.object_status()
        return dict(in_bin=s.count("bin"), on_table=s.count("table"), on_floor=s.count("floor"),
                    out_of_workspace=s.count("out"), other=s.count("other"), total=len(s) - s.count("parked"))

    def object_distances_m(self) -> np.ndarray:
        """(n,) horizontal distances of the objects' frames from the robot base, m."""
        p = self.object_positions()
        return np.linalg.norm(p[:, :2] - np.asarray(self.layout.robot_base_m[:2]), axis=1)

    def objects_beyond_line(self) -> int:
        """How many in-play objects lie on the table with their centre beyond the white line
        (``grasp_r_max_m``): they must be pulled in before they can be grasped."""
        status = self.object_status()
        d = self.object_distances_m()
        return sum(1 for i in self._in_play if status[i] == "table" and d[i] > self.grasp_r_max_m)

    def in_graspable_zone(self, points_world: np.ndarray) -> np.ndarray:
        """Whether points (..., 3) lie inside the graspable zone (horizontal distance test)."""
        p = np.asarray(points_world, dtype=float)
        if p.shape[-1] != 3:
            raise ValueError(f"expected points of shape (..., 3), got {p.shape}")
        d = np.linalg.norm(p[..., :2] - np.asarray(self.layout.robot_base_m[:2]), axis=-1)
        return (d >= self.grasp_r_min_m) & (d <= self.grasp_r_max_m)

    # ---- bookkeeping that a state load leaves alone (snapshots) -------------------------
    @property
    def objects_in_play(self) -> list[int]:
        """Indices of the objects in play this episode (the others are parked off the cell)."""
        return list(self._in_play)

    def episode_bookkeeping(self) -> dict[str, Any]:
        """What the episode keeps beside the simulator state, which a state load does not touch.

        Returns
        -------
        dict
            ``frame_counter`` (frames rendered this episode, int), ``in_play`` (the objects in
            play, a list of indices), ``beyond_line`` (the set of objects the reset placed
            beyond the white line) and ``start_beyond_line`` (their count on the table after
            the reset, None before the first reset). The lists and sets are the env's own.
        """
        return dict(frame_counter=self._frame_counter, in_play=self._in_play,
                    beyond_line=self._beyond_line_set, start_beyond_line=self.start_beyond_line)

    def set_frame_counter(self, frame_counter: int) -> None:
        """Set the count of frames rendered this episode (it seeds the next frame's depth noise
        and is its ``frame_id``), as a snapshot recorded it."""
        self._frame_counter = frame_counter

    def set_objects_in_play(self, in_play, beyond_line, start_beyond_line: int | None) -> None:
        """Set the objects in play, those placed beyond the white line and their starting count,
        as a snapshot recorded them (see :meth:`episode_bookkeeping`).

        Parameters
        ----------
        in_play : iterable of int
            Object indices in play.
        beyond_line : iterable of int
            Object indices the reset placed beyond the line.
        start_beyond_line : int or None
            How many objects started the episode on the table beyond the line.
        """
        self._in_play = list(in_play)
        self._beyond_line_set = set(beyond_line)
        self.start_beyond_line = start_beyond_line

    # ---- stepping -------------------------------------------------------------------------
    def step_physics(self, action: np.ndarray) -> None:
        """One control step of ``pd_joint_pos`` as ``BaseEnv._step_action`` runs it for one CPU
        env, with the drive targets set straight on the PhysX joints
        (:meth:`WamBHand.set_joint_targets`): the physics substeps and the env's hooks, without
        what ``env.step`` adds around them (evaluation, observation, reward).

        Parameters
        ----------
        action : (11,) array
            7 arm joint targets and the 4 hand commands (rad), unnormalised.
        """
        self.agent.set_joint_targets(action)
        self._before_control_step()
        for _ in range(self._sim_steps_per_control):
            self.agent.before_simulation_step()
            self._before_simulation_step()
            self.scene.step()
            self._after_simulation_step()
        self._after_control_step()
        self._elapsed_steps += 1

    def evaluate(self) -> dict[str, Any]:
        """ManiSkill's per-step evaluation: ``success`` (every object in play is in the bin and
        the simulation did not blow up), ``fail`` (an object on the floor or beyond the
        workspace, or a blow-up),
        ``exploded`` and the counts ``objects_in_bin``, ``objects_on_table``,
        ``objects_on_floor``, ``objects_out_of_workspace``, each a (1,) tensor."""
        c = self.counts()
        # A simulation that blew up fails the episode instead of stepping on unnoticed.
        p = self.object_positions()
        exploded = pile_exploded(p)
        return dict(
            success=torch.tensor([c["in_bin"] == c["total"] and not exploded]),
            fail=torch.tensor([objects_lost(c) > 0 or exploded]),
            exploded=torch.tensor([exploded]),
            objects_in_bin=torch.tensor([c["in_bin"]]),
            objects_on_table=torch.tensor([c["on_table"]]),
            objects_on_floor=torch.tensor([c["on_floor"]]),
            objects_out_of_workspace=torch.tensor([c["out_of_workspace"]]),
        )

    def _step_action(self, action):
        # gymnasium users pass lists and tuples; ManiSkill took only arrays, tensors and
        # dicts and raised a bare TypeError(<class 'list'>) for anything else
        if isinstance(action, (list, tuple)):
            try:
                action = np.asarray(action, dtype=np.float32)
            except (TypeError, ValueError):
                raise ValueError(f"expected an action as a numeric array of shape "
                                 f"{self.single_action_space.shape}, got a {type(action).__name__} "
                                 "that is not one") from None
        elif action is not None and not isinstance(action, (np.ndarray, torch.Tensor, dict)):
            raise ValueError(f"expected an action as a numeric array of shape {self.single_action_space.shape}, "
                             f"got {type(action).__name__}")
        return super()._step_action(action)

    def _get_obs_extra(self, info: dict):
        obs = dict(tcp_pose=self.agent.tcp.pose.raw_pose)
        if self.obs_mode_struct.use_state:
            obs["object_poses"] = torch.cat([o.pose.raw_pose for o in self.objs], dim=-1)
        return obs

    def compute_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        """The objects in the bin over all the env's objects (parked ones too), in [0, 1]
        (``info`` from :meth:`evaluate`)."""
        return info["objects_in_bin"].float() / len(self.objs)

    def compute_normalized_dense_reward(self, obs: Any, action: torch.Tensor, info: dict):
        """The dense reward, already in [0, 1]."""
        return self.compute_dense_reward(obs, action, info)
