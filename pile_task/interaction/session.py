"""Sessions: :class:`SimSession` implements :class:`eval.session.PileSession` on the
simulator (observe a frame into candidates, execute one of them), with the privileged
``try_candidate`` lookahead used by the oracle and the labeller."""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from pile_task.config_checks import check_bool, finite_number, integer_at_least
from pile_task.constants import CONTACT_OFFSET_M, RIM_HEIGHT_M
from pile_task.planning import PlannerConfig
from pile_task.primitives import PrimitiveConfig
from pile_task.types import PLANNING_FAILURE, CandidateSet, Facet, Frame, Outcome, check_action

from .execution import execute, make_context
from .frames import frame_facets, scene_cloud
from .state import restore, snapshot


def in_workspace(cog_m: np.ndarray, layout, margin_m: float = 0.0) -> bool:
    """Whether a facet's COG (world, m) lies over the table top and, in a cell whose workspace
    ends at the outer rim (``layout.workspace_radius_m``), within it, both grown by
    ``margin_m``: the robot knows its table and its workspace; the bin, its own mount and
    what was knocked out of its reach are not to be manipulated."""
    x0, x1, y0, y1 = layout.table_xy_m
    cx, cy = float(cog_m[0]), float(cog_m[1])
    on_top = x0 - margin_m <= cx <= x1 + margin_m and y0 - margin_m <= cy <= y1 + margin_m
    return on_top and not bool(layout.out_of_workspace(cog_m, margin_m))


@dataclass
class SessionConfig:
    """How a :class:`SimSession` builds its env and perceives."""

    objects: str = "paper10"
    num_objects: int | None = None
    object_seed: int = 0
    depth_noise: bool = True
    #: pile layout name (``pile_task.layouts.PILE_LAYOUTS``)
    layout: str = "paper"
    #: back-projection stride for the scene cloud (freeSpace and planning obstacles), px
    cloud_stride: int = 2
    #: facets whose COG is outside the workspace (:func:`in_workspace`: the table top and,
    #: in the dense cells, the outer rim; grown by this margin) are not candidates: the bin,
    #: the robot's mount and objects knocked out of reach are not to be manipulated (the
    #: robot's own pixels never reach the facets: the self-filter zeroes their depth)
    workspace_margin_m: float = 0.0
    video_dir: str | None = None
    #: PhysX position iterations per substep (``PileClear-v1``'s ``solver_position_iterations``;
    #: fewer are cheaper, but grasps slip)
    solver_position_iterations: int = 20
    #: PhysX contact offset of every shape, m (``PileClear-v1``'s ``contact_offset_m``)
    contact_offset_m: float = CONTACT_OFFSET_M
    #: height of both reach rims, m (``PileClear-v1``'s ``rim_height_m``)
    rim_height_m: float = RIM_HEIGHT_M
    #: render one video frame every this many control steps (CPU rendering is slow)
    video_every: int = 4
    primitive_config: PrimitiveConfig = field(default_factory=PrimitiveConfig)
    planner_config: PlannerConfig = field(default_factory=PlannerConfig)
    #: the facet pipeline's settings (a ``pile_task.perception.FacetConfig``; None: its
    #: defaults; ``pile perception-eval --no-colour-edges`` changes one). Not imported here:
    #: the perception package loads numba, which a command that only builds settings skips.
    facet_config: object | None = None
    #: a pile bank (path, or a loaded :class:`~pile_task.banks.PileBank`): ``reset(seed)``
    #: restores the bank's pile of that seed instead of dropping one, and the env takes the
    #: bank's objects, layout and cell (the fields above for them are left at their defaults)
    bank: object | None = None

    def __post_init__(self):
        # (the env checks its own options: objects, layout, the PhysX settings)
        for name in ("cloud_stride", "video_every"):
            integer_at_least(f"SessionConfig.{name}", getattr(self, name), 1)
        if finite_number("SessionConfig.workspace_margin_m", self.workspace_margin_m) < 0:
            raise ValueError(f"expected SessionConfig.workspace_margin_m >= 0 m, got {self.workspace_margin_m!r}")
        check_bool(self, ("depth_noise",))
        for name, cls in (("primitive_config", PrimitiveConfig), ("planner_config", PlannerConfig)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"expected SessionConfig.{name} a {cls.__name__}, got {getattr(self, name)!r}")
        if self.facet_config is not None:
            from pile_task.perception.facet_config import FacetConfig

            if not isinstance(self.facet_config, FacetConfig):
                raise ValueError(f"expected SessionConfig.facet_config a FacetConfig or None, "
                                 f"got {self.facet_config!r}")


class SimSession:
    """A :class:`eval.session.PileSession` on ``PileClear-v1``.

    ``observe`` renders a frame, self-filters the robot, detects facets on the table top and
    computes their Table I features (moveMatch against the previous frame's facets);
    ``execute`` runs one (facet, action) of the last observation. ``try_candidate`` is the
    privileged lookahead (exact snapshot, execute, exact restore) for the oracle and the
    labeller.

    Parameters
    ----------
    config : SessionConfig, optional
        How to build the env and perceive (None: the defaults).
    env : gymnasium env, optional
        A ``PileClear-v1`` env to drive instead of building one; the session then does not
        record video.
    """

    def __init__(self, config: SessionConfig | None = None, env=None):
        import gymnasium as gym

        import pile_task  # noqa: F401  (registers the env)

        config = SessionConfig() if config is None else config
        self.config = config
        own = env is None
        if own:
            where = {} if config.bank is None else {"bank": config.bank}
            env = gym.make("PileClear-v1", obs_mode="none", objects=config.objects,
                           num_objects=config.num_objects, object_seed=config.object_seed,
                           depth_noise=config.depth_noise, layout=config.layout,
                           solver_position_iterations=config.solver_position_iterations,
                           contact_offset_m=config.contact_offset_m, rim_height_m=config.rim_height_m,
                           render_mode="rgb_array" if config.video_dir else None, **where)
        try:
            if own and config.video_dir:
                from mani_skill.utils.wrappers import RecordEpisode

                k = max(1, int(config.video_every))
                env = RecordEpisode(env, config.video_dir, save_trajectory=False, save_video=True,
                                    video_fps=max(1, env.unwrapped.control_freq // k),
                                    save_video_trigger=lambda n: n % k == 0)
            self.ctx = make_context(env, config.planner_config, config.primitive_config)
        except BaseException:
            if own:  # an env this session built is not left open behind the error
                env.close()
            raise
        self.env = env
        self.u = env.unwrapped
        self._candidates: CandidateSet | None = None
        self._frame: Frame | None = None
        self._points: np.ndarray | None = None
        self._previous: list | None = None
        #: whether the scene was rebuilt from the current state since it last changed (see
        #: :meth:`lookahead`)
        self._rebuilt = False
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
        """Build the pile of ``seed`` (an integer in [0, 2**32)) in a rebuilt scene, or with a
        bank restore its pile of that seed; forgets the last observation."""
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= seed < 2**32:
            raise ValueError(f"expected a pile seed, an integer in [0, 2**32), got {seed!r}")
        self._flush_video()
        # Rebuild the scene every episode: PhysX caches then never carry over from an earlier
        # episode, so a seed gives the same run whatever ran before it in this process.
        options = dict(reconfigure=True)
        bank = getattr(self.u, "bank", None)
        if bank is not None:
            options["bank_index"] = bank.pile_of_seed(int(seed)).index
        self.env.reset(seed=int(seed), options=options)
        self._candidates = self._frame = self._points = None
        self._previous = None
        self._rebuilt = False

    def observe(self) -> CandidateSet:
        """Render a Kinect frame, detect its facets in the workspace (:func:`in_workspace`,
        grown by ``config.workspace_margin_m``) and compute their Table I features (moveMatch against
        the previous observation's facets).

        Returns
        -------
        CandidateSet
            The facets (indexed from 0), their (N, 41) features, whether each COG lies in the
            graspable zone, and the frame under ``extra["frame"]``.
        """
        from pile_task.perception import facet_features

        t0 = time.perf_counter()
        self._rebuilt = False  # (whatever changed the scene since, a new frame follows it)
        frame = self.u.capture_frame()
        t1 = time.perf_counter()
        facets, depth = frame_facets(frame, self.config.facet_config)
        keep = [f for f in facets if in_workspace(f.cog, self.u.layout, self.config.workspace_margin_m)]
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
            raise RuntimeError("execute() needs a current observation: call observe() first, and again "
                               "after every executed attempt (the scene has changed)")
        n = len(self._candidates)
        if (isinstance(facet_index, (bool, np.bool_)) or not isinstance(facet_index, (int, np.integer))
                or not 0 <= facet_index < n):  # (True was facet 1)
            raise ValueError(f"expected a facet index in [0, {n}), got {facet_index!r}")
        return self._candidates.facets[int(facet_index)]

    def execute(self, facet_index: int, action: str) -> Outcome:
        """Run and judge ``action`` on facet ``facet_index`` of the last observation
        (:func:`pile_task.interaction.execute`). After an executed attempt (anything but a
        planning failure) the scene has changed: observe again before the next one.

        Raises
        ------
        ValueError
            An unknown action or a facet index outside the last observation.
        RuntimeError
            No current observation.
        """
        check_action(action)
        facet = self._facet(facet_index)
        t0 = time.perf_counter()
        out = execute(self.env, facet, action, self._frame, self.ctx, scene_points_world=self._points)
        self.timings["execute"].append(time.perf_counter() - t0)
        if out.status != PLANNING_FAILURE:
            # executed: the scene changed, so the facets of the last frame are stale (moveMatch
            # still compares the next frame's facets with them)
            self._candidates = None
            self._rebuilt = False
        return out

    def pile_fingerprint(self) -> str:
        """Fingerprint of the settled pile (:meth:`PileClearEnv.pile_fingerprint`)."""
        return self.u.pile_fingerprint()

    def frame_fingerprint(self) -> str | None:
        """Fingerprint of the last perceived depth frame (mm), None before the first."""
        from pile_task.types import depth_fingerprint

        return None if self._frame is None else depth_fingerprint(self._frame.depth_m)

    def counts(self) -> dict:
        """Objects in play by place: ``in_bin``, ``on_table``, ``on_floor``,
        ``out_of_workspace`` (beyond the cell's workspace) and ``total``."""
        c = self.u.counts()
        return {k: int(c[k]) for k in ("in_bin", "on_table", "on_floor", "out_of_workspace", "total")}

    def close(self) -> None:
        """Write out the recorded video, if any, and close the env."""
        try:
            self._flush_video()
        finally:
            self.env.close()

    # ---- privileged ---------------------------------------------------------------------
    def try_candidate(self, facet_index: int, action: str) -> bool:
        """Would ``execute(facet_index, action)`` succeed now? Runs it, then restores exactly."""
        return self.lookahead(facet_index, action).success

    def lookahead(self, facet_index: int, action: str) -> Outcome:
        """Run ``(facet_index, action)`` from an exact copy of the current state, judge it,
        put the state back; the next :meth:`execute` of the same pair gives this outcome.

        A rebuilt scene and the live one it was taken of hold the same state but not the same
        PhysX caches (contact manifolds, the robot's sleep), and an attempt can end quite
        otherwise in each (docs/reliability.md). Every lookahead therefore starts from a scene
        rebuilt from the state, as the execute after it does (the lookahead's restore rebuilt
        it): the first lookahead after a change rebuilds the scene before it tries."""
        facet = self._facet(facet_index)
        check_action(action)
        snap = snapshot(self.env)
        if not self._rebuilt:
            restore(self.env, snap)
            self._rebuilt = True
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
    ``contact_offset_m``, ``rim_height_m``, ``bank``, ``video``, and for the videos
    ``video_dir``, which ``pile eval`` sets per unit, else ``out``/videos)."""
    video_dir = None
    if getattr(args, "video", False):
        from pathlib import Path

        video_dir = str(getattr(args, "video_dir", None) or Path(args.out) / "videos")
    return SimSession(SessionConfig(objects=str(args.objects), num_objects=args.num_objects,
                                    layout=str(getattr(args, "layout", "paper")),
                                    contact_offset_m=float(getattr(args, "contact_offset_m", CONTACT_OFFSET_M)),
                                    rim_height_m=float(getattr(args, "rim_height_m", RIM_HEIGHT_M)),
                                    video_dir=video_dir, bank=_bank_path(args)))


def _bank_path(args) -> str | None:
    bank = getattr(args, "bank", None)
    return None if bank is None else str(bank)
