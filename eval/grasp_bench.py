"""The grasp bench (``pile grasp-bench``): every object alone on the table, both grasps.

Each trial of an object group (an object kind of a named set, or one mesh of a user folder):

1. reset ``PileClear-v1`` with only that object in play (``objects_in_play``), then drop it
   from 1 cm above its own height with a seeded random orientation at a seeded point inside
   the graspable zone (distance ``r_range_m`` from the base, bearing ``bearing_range_rad``),
   and let it come to rest;
2. capture one RGB-D frame (Kinect noise on by default) and run the real facet pipeline;
3. pick a facet by the **rule** of :func:`choose_bench_facet`: of the facets whose
   ground-truth target is the object (privileged), the one with the most pixels among those
   facing up within 45 degrees, or the largest one when none faces up;
4. run ``grasp_p`` and ``grasp_s`` on that facet, each from the same exact simulator state
   (:func:`pile_task.interaction.snapshot` / ``restore``) and judge it like ``pile eval``:
   success when the object lies in the bin.

Per group it reports the success rate of each grasp, of the better of the two per trial
("at least one of the two grasps worked", the bench's headline figure, docs/primitives.md), and the
failure kinds of :data:`pile_task.types.FAILURE_KINDS` (planning, no contact, slipped on
lift, dropped in transit, hard force limit, ...). Output: ``trials.jsonl`` (one line per
trial, resumable), ``grasp_bench.json`` and ``grasp_bench.md``.

Units (group, trial) depend only on the seed, so the results do not depend on the number of
workers; a finished unit is never run again after an interruption.
"""

from __future__ import annotations

import json
import math
import re
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pile_task.config_checks import check_recorded_settings
from pile_task.constants import CONTACT_OFFSET_M, RIM_HEIGHT_M, ROBOT_MODEL
from pile_task.types import FAILURE_KINDS, GRASPS

from .grasp_bench_summary import bench_markdown, summarize_bench  # noqa: F401  (re-exported)

__all__ = ["GraspBenchArgs", "main", "choose_bench_facet", "object_groups", "summarize_bench",
           "bench_markdown", "render"]

#: A facet "faces up" for the bench's rule when its normal is within this of vertical.
UP_FACET_RAD = math.radians(45.0)


@dataclass
class GraspBenchArgs:
    """Grasp each object alone: success per object kind, grasp and failure reason."""

    #: object set ("paper10", "all", "manmade", "natural") or a folder of meshes
    objects: str = "paper10"
    #: objects of the set (as ``PileClear-v1``'s ``num_objects``): more than the set holds
    #: cycles through its kinds with fresh dimensions, and a group's trials take its objects
    #: in turn (the unseen-kinds tier's: ``--objects unseen --num-objects 10``); default the set
    num_objects: int | None = None
    #: seed of the object set's dimensions and materials
    object_seed: int = 0
    #: trials per object group (kind of a named set, mesh of a folder)
    trials: int = 20
    #: base seed; trial t of group g draws its pose from (seed, g, t)
    seed: int = 0
    #: grasps tried on each trial's facet
    grasps: tuple[str, ...] = GRASPS
    #: Kinect depth noise on the frame the facets come from
    depth_noise: bool = True
    #: distance of the drop point from the robot base, m (inside the graspable zone)
    r_range_m: tuple[float, float] = (0.50, 0.78)
    #: bearing of the drop point, rad (0 = straight out from the robot)
    bearing_range_rad: tuple[float, float] = (-0.35, 0.35)
    #: worker processes
    workers: int = 1
    #: results folder (trials.jsonl, grasp_bench.json, grasp_bench.md)
    out: str = "runs/grasp_bench"
    #: only these groups (names as in the table); default all
    only: tuple[str, ...] = ()
    #: write one video per group and grasp (the first trial) into out/videos
    video: bool = False
    #: primitive parameters to change, as NAME=VALUE (fields of PrimitiveConfig, SI units)
    set: tuple[str, ...] = ()
    #: PhysX position iterations per substep (the env's default 20; fewer are cheaper and
    #: let grasps slip: a study of the solver, not a setting for results)
    solver_iterations: int = 20
    #: PhysX contact offset of every shape, m (the env's default 0.02; a study, as above)
    contact_offset_m: float = CONTACT_OFFSET_M
    #: height of both reach rims, m (the env's default; the objects lie inside the zone)
    rim_height_m: float = RIM_HEIGHT_M


def primitive_config_from(overrides: tuple[str, ...]):
    """A :class:`~pile_task.primitives.PrimitiveConfig` with ``NAME=VALUE`` overrides."""
    import dataclasses

    from pile_task.primitives import PrimitiveConfig

    fields = {f.name: f for f in dataclasses.fields(PrimitiveConfig)}
    kw = {}
    for item in overrides:
        name, sep, value = str(item).partition("=")
        if not sep or name not in fields:
            raise ValueError(f"expected NAME=VALUE with NAME a PrimitiveConfig field "
                             f"({', '.join(sorted(fields))}), got {item!r}")
        default = getattr(PrimitiveConfig(), name)
        try:
            kw[name] = (value.lower() in ("1", "true", "yes")) if isinstance(default, bool) else type(default)(value)
        except ValueError:
            raise ValueError(f"expected a {type(default).__name__} for {name}, got {value!r}") from None
    return PrimitiveConfig(**kw)


# ---- groups and the facet rule --------------------------------------------------------------
def _group_name(spec_name: str) -> str:
    # "rock_6" -> "rock"; a folder mesh "mug_0" -> "mug"
    return re.sub(r"_\d+$", "", spec_name)


def object_groups(specs) -> dict[str, list[int]]:
    """Group name -> indices of the set's objects (paper10's two rocks form one group)."""
    groups: dict[str, list[int]] = {}
    for i, s in enumerate(specs):
        groups.setdefault(_group_name(s.name), []).append(i)
    return groups


def choose_bench_facet(facets, frame, target: int):
    """The bench's facet rule (see the module docstring); None when no facet is on the object."""
    from pile_task.interaction import facet_target

    own = [f for f in facets if facet_target(f, frame) == target]
    if not own:
        return None
    up = [f for f in own if float(f.normal[2]) >= math.cos(UP_FACET_RAD)]
    return max(up or own, key=lambda f: int(np.count_nonzero(f.mask)))


# ---- one trial ------------------------------------------------------------------------------
def _check_args(args: GraspBenchArgs) -> None:
    if args.trials < 1:
        raise ValueError(f"expected trials >= 1, got {args.trials}")
    if args.workers < 1:
        raise ValueError(f"expected workers >= 1, got {args.workers}")
    bad = [g for g in args.grasps if g not in GRASPS]
    if bad or not args.grasps:
        raise ValueError(f"expected grasps among {GRASPS}, got {tuple(args.grasps)}")
    lo, hi = args.r_range_m
    if not 0.0 < lo <= hi:
        raise ValueError(f"expected 0 < r_range_m[0] <= r_range_m[1], got {args.r_range_m}")
    if args.num_objects is not None and (isinstance(args.num_objects, bool) or not isinstance(args.num_objects, int)
                                         or args.num_objects < 1):
        raise ValueError(f"expected num_objects a positive integer or None, got {args.num_objects!r}")
    for what, v in (("seed", args.seed), ("object_seed", args.object_seed)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:  # numpy's seeding refuses them late
            raise ValueError(f"expected {what} a non-negative integer, got {v!r}")
    if not 1 <= args.solver_iterations <= 255:
        raise ValueError(f"expected solver_iterations in [1, 255], got {args.solver_iterations}")
    from pile_task.config_checks import contact_offset

    contact_offset("contact_offset_m", args.contact_offset_m)
    from pile_task.config_checks import rim_height

    rim_height("rim_height_m", args.rim_height_m)
    primitive_config_from(args.set)


class BenchRunner:
    """One env and planner; ``run(group, g, obj, trial)`` plays one seeded trial."""

    def __init__(self, args: GraspBenchArgs):
        import gymnasium as gym

        import pile_task  # noqa: F401  (registers PileClear-v1)
        from pile_task.interaction import make_context

        self.args = args
        self.env = gym.make("PileClear-v1", obs_mode="none", objects=args.objects,
                            object_seed=args.object_seed, num_objects=args.num_objects,
                            depth_noise=args.depth_noise,
                            control_mode="pd_joint_pos",
                            solver_position_iterations=args.solver_iterations,
                            contact_offset_m=float(args.contact_offset_m), rim_height_m=float(args.rim_height_m),
                            render_mode="rgb_array" if args.video else None)
        self.recorder = None
        if args.video:
            from mani_skill.utils.wrappers import RecordEpisode

            self.recorder = RecordEpisode(self.env, str(Path(args.out) / "videos"), save_trajectory=False,
                                          save_video=True, video_fps=5, save_on_reset=False,
                                          save_video_trigger=lambda n: n % 4 == 0)
        self.u = self.env.unwrapped
        (self.recorder or self.env).reset(seed=0)
        self.ctx = make_context(self.env, primitive_config=primitive_config_from(args.set))

    def place(self, obj: int, rng: np.random.Generator) -> int:
        """Drop object ``obj`` at a seeded point of the zone with a random orientation and let
        it come to rest; a dowel or ball that rolls out of ``r_range_m`` (by more than 3 cm)
        or off the table is dropped again, up to 8 times. Returns the drops it took."""
        import sapien
        import torch

        u = self.u
        lo, hi = self.args.r_range_m
        for k in range(1, 9):
            r = float(rng.uniform(lo, hi))
            a = float(rng.uniform(*self.args.bearing_range_rad))
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            z = 0.5 * float(np.linalg.norm(u.object_specs[obj].extents_m)) + 0.01
            bx, by = float(u.layout.robot_base_m[0]), float(u.layout.robot_base_m[1])
            u.objs[obj].set_pose(sapien.Pose(p=[bx + r * math.cos(a), by + r * math.sin(a), z],
                                             q=[float(v) for v in q]))
            u.objs[obj].set_linear_velocity(torch.zeros(1, 3))
            u.objs[obj].set_angular_velocity(torch.zeros(1, 3))
            # Round things roll for seconds (PhysX has no rolling resistance; only the
            # angular damping slows a rolling dowel down).
            u.settle(max_s=10.0)
            p = u.object_positions()[obj]
            r_now = float(np.linalg.norm(p[:2] - np.asarray(u.layout.robot_base_m[:2])))
            if u.object_status()[obj] == "table" and lo - 0.03 <= r_now <= hi + 0.03:
                return k
        return k

    def run(self, group: str, g: int, obj: int, trial: int) -> dict:
        """Play trial ``trial`` of object ``obj`` (group ``group``, the ``g``-th): place it,
        perceive, choose the facet, try each grasp from the same state.

        Returns
        -------
        dict
            The trial's ``trials.jsonl`` record: the placement, the facet, and per grasp its
            status, failure kind, peak force and launch deviation.
        """
        from pile_task.interaction import execute, frame_facets, restore, scene_cloud, snapshot

        t0 = time.perf_counter()
        u = self.u
        env_seed = int(np.random.default_rng([self.args.seed, g, trial]).integers(2**31))
        u.reset(seed=env_seed, options=dict(reconfigure=True, objects_in_play=[obj]))
        drops = self.place(obj, np.random.default_rng([self.args.seed, g, trial, 1]))
        start = u.object_positions()[obj].copy()
        rec = dict(group=group, trial=trial, object=obj, object_name=u.object_specs[obj].name,
                   env_seed=env_seed, drops=drops, start_xyz=[round(float(v), 4) for v in start],
                   start_r_m=round(float(np.linalg.norm(start[:2])), 4), on_table=u.object_status()[obj] == "table")
        frame = u.capture_frame()
        facets, depth = frame_facets(frame)
        facet = choose_bench_facet(facets, frame, obj)
        rec["n_facets"] = len(facets)
        rec["grasps"] = {}
        if facet is None or not rec["on_table"]:
            rec["status"] = "no_facet" if rec["on_table"] else "off_table"
            rec["wall_s"] = round(time.perf_counter() - t0, 3)
            return rec
        rec.update(status="ok", facet_normal=[round(float(v), 3) for v in facet.normal],
                   facet_lengths_m=[round(float(v), 4) for v in facet.lengths],
                   facet_cog=[round(float(v), 4) for v in facet.cog],
                   facet_tilt_deg=round(math.degrees(math.acos(min(1.0, max(-1.0, float(facet.normal[2]))))), 1))
        points = scene_cloud(u, depth, frame, stride=2)
        saved = snapshot(self.env)
        for action in self.args.grasps:
            # every grasp from the same rebuilt state (a rebuilt scene has fresh PhysX caches;
            # the first grasp would otherwise run on the warm one)
            restore(self.env, saved)
            film = self.recorder is not None and trial == 0
            env = self.recorder if film else u
            out = execute(env, facet, action, frame, self.ctx, scene_points_world=points)
            if film:
                self.recorder.flush_video(name=f"{group}_{action}")
            rec["grasps"][action] = dict(status=out.status, failure=out.failure, reason=out.reason,
                                         peak_force_n=round(out.peak_force_n, 2),
                                         launch_deviation_deg=round(out.launch_deviation_deg, 1))
        rec["wall_s"] = round(time.perf_counter() - t0, 3)
        return rec

    def close(self) -> None:
        """Close the env (and the video recorder, which flushes its last video)."""
        (self.recorder or self.env).close()


# ---- workers -----------------------------------------------------------------------------
_RUNNER: tuple[str, BenchRunner] | None = None  # (settings, runner) of this process


def _bench_unit(args_json: str, group: str, g: int, obj: int, trial: int) -> dict:
    """One trial, in whichever process :func:`eval.backends.run_units` runs it; each process
    builds its env and planner once and keeps them for later units of the same settings."""
    global _RUNNER
    if _RUNNER is None or _RUNNER[0] != args_json:
        _close_runner()
        _RUNNER = (args_json, BenchRunner(GraspBenchArgs(**json.loads(args_json))))
    return _RUNNER[1].run(group, g, obj, trial)


def _close_runner() -> None:
    global _RUNNER
    if _RUNNER is not None:
        _RUNNER[1].close()
        _RUNNER = None


def _read_done(path: Path) -> list[dict]:
    from eval.logs import read_jsonl, repair_jsonl

    if not path.exists():
        return []
    repair_jsonl(path)
    return list(read_jsonl(path))


def _selected_groups(args: GraspBenchArgs, specs) -> dict[str, list[int]]:
    """The object groups to run: all, or those named by ``--only``."""
    groups = object_groups(specs)
    if args.only:
        unknown = [g for g in args.only if g not in groups]
        if unknown:
            raise ValueError(f"expected groups among {sorted(groups)}, got {unknown}")
        groups = {g: v for g, v in groups.items() if g in args.only}
    return groups


def _bench_config(args: GraspBenchArgs, out: Path) -> dict:
    """The settings that decide results: written to ``config.json`` on a first run, checked
    against it on a resume."""
    cfg = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(args).items()
           if k not in ("workers", "out", "video", "only")}
    cfg["set"] = sorted(cfg["set"])
    cfg["robot_model"] = ROBOT_MODEL
    cfg_path = out / "config.json"
    if cfg_path.exists():
        from eval.logs import read_json_object

        old = read_json_object(cfg_path, "bench config", "use another --out")
        check_recorded_settings(f"the bench run in {out}", old, cfg, "use another --out")
    else:
        cfg_path.write_text(json.dumps(cfg, indent=1, sort_keys=True))
    return cfg


def _run_todo(args: GraspBenchArgs, units: list, todo: list, done: dict, trials_path: Path) -> None:
    """Run the units of ``todo``, appending each finished record to ``trials.jsonl`` and
    ``done``; then name the first failed unit, if any.

    Raises
    ------
    RuntimeError
        Some units failed; the others are written and a rerun retries the failed ones.
    """
    from tqdm import tqdm

    with open(trials_path, "a") as fh:
        def write(rec):
            done[(rec["group"], rec["trial"])] = rec
            fh.write(json.dumps(rec) + "\n")
            fh.flush()

        bar = tqdm(total=len(units), initial=len(units) - len(todo), desc="grasp bench", unit="trial",
                   disable=None)
        from .backends import run_units

        # Written as they finish (the report orders them by unit); a failed unit is named
        # after the others are written, so one failure does not throw away the finished units.
        args_json = json.dumps({k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(args).items()},
                               sort_keys=True)
        failed = []
        try:
            for i, rec, err in run_units(_bench_unit, [(args_json, *u) for u in todo], workers=args.workers):
                if err is not None:
                    failed.append((todo[i], err))
                    continue
                write(rec)
                bar.update()
        finally:
            _close_runner()
            bar.close()
        if failed:
            (group, _, _, trial), err = failed[0]
            raise RuntimeError(f"{len(failed)} grasp-bench unit(s) failed, the others are in {trials_path} "
                               f"(run again to retry): first {group} trial {trial}: {type(err).__name__}: {err}"
                               ) from err


def _header(args: GraspBenchArgs) -> str:
    """The report's first line: the bench's settings, and the solver settings off their defaults."""
    n = "" if args.num_objects is None else f", {args.num_objects} objects"
    header = (f"Grasp bench: objects {args.objects} (object seed {args.object_seed}{n}), {args.trials} "
              f"trial{'s' if args.trials != 1 else ''} per "
              f"object, seed {args.seed}, depth noise {'on' if args.depth_noise else 'off'}, drop distance "
              f"{args.r_range_m[0]:.2f}-{args.r_range_m[1]:.2f} m")
    if args.solver_iterations != 20:
        header += f", PhysX position iterations {args.solver_iterations} (the env's default: 20)"
    if args.contact_offset_m != CONTACT_OFFSET_M:
        header += f", PhysX contact offset {1e3 * args.contact_offset_m:g} mm (the env's default: 20 mm)"
    return header


def main(args: GraspBenchArgs) -> dict:
    """Run (or resume) the bench.

    Parameters
    ----------
    args : GraspBenchArgs
        The bench's settings.

    Returns
    -------
    dict
        ``summary`` ({group: ...}, :func:`summarize_bench`), ``markdown``, ``records`` (one per
        unit, in unit order), ``paths`` (trials, json, markdown), ``wall_s`` and
        ``failure_kinds``.

    Raises
    ------
    ValueError
        Bad arguments, an unknown group, or a folder holding a run with other settings,
        before any unit runs.
    FileNotFoundError
        An object folder that does not exist.
    RuntimeError
        Some units failed; the others are saved.
    """
    from pile_task.objects import load_object_set

    _check_args(args)
    t0 = time.perf_counter()
    specs = load_object_set(str(args.objects), seed=args.object_seed,  # errors early on bad input
                            num_objects=args.num_objects)
    groups = _selected_groups(args, specs)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = _bench_config(args, out)
    names = list(object_groups(specs))
    units = [(name, names.index(name), idx[t % len(idx)], t)
             for name, idx in groups.items() for t in range(args.trials)]
    trials_path = out / "trials.jsonl"
    done = {(r["group"], r["trial"]): r for r in _read_done(trials_path)}
    todo = [u for u in units if (u[0], u[3]) not in done]
    _run_todo(args, units, todo, done, trials_path)
    records = [done[(u[0], u[3])] for u in units]
    summary = summarize_bench(records, tuple(args.grasps))
    md = bench_markdown(summary, tuple(args.grasps))
    header = _header(args)
    (out / "grasp_bench.md").write_text(header + "\n\n" + md + "\n")
    (out / "grasp_bench.json").write_text(json.dumps(dict(config=cfg, summary=summary), indent=1))
    return dict(summary=summary, markdown=header + "\n\n" + md, records=records,
                paths=dict(trials=str(trials_path), json=str(out / "grasp_bench.json"),
                           markdown=str(out / "grasp_bench.md")),
                wall_s=time.perf_counter() - t0, failure_kinds=FAILURE_KINDS)


def render(result: dict) -> str:
    """The bench's report as the command prints it: the markdown, the wall time and where it is."""
    return result["markdown"] + f"\n\n({result['wall_s']:.0f} s; {result['paths']['markdown']})"


if __name__ == "__main__":
    import tyro

    print(render(main(tyro.cli(GraspBenchArgs))))
