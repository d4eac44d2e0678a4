"""Self-labelled affordance data from the simulator (``pile label``).

For each seeded pile: frame 1; in a share of the scenes a random disturbance (one object
nudged, as the paper's experimenter disturbed the scene) so that moveMatch has a moved
second frame; frame 2; facets and features of frame 2; then for every facet (up to
``max_facets``, a seeded subset) and each of the four actions: restore the exact state,
execute, record the outcome. The labels are the outcomes:

- push / pull / grasp_p / grasp_s: 1 when that action succeeded from the frame-2 state, 0
  when it failed (execution or planning failure);
- actionable: 1 when the facet lies mostly on one object, i.e. at least ``purity_min``
  (default 0.8) of its pixels belong to its target object in the ground-truth segmentation.

Scenes are spread over worker processes; each scene depends only on its seed (the scene is
rebuilt for every scene and every lookahead), so the dataset does not depend on the number
of workers. The file is written scene by scene (:class:`agents.dataset.DatasetWriter`): an
interrupted run resumes without losing or duplicating scenes.
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from pile_task.config_checks import check_recorded_settings
from pile_task.constants import RIM_HEIGHT_M, ROBOT_MODEL
from pile_task.files import write_atomic
from pile_task.types import ACTIONS, AFFORDANCES


@dataclass
class LabelArgs:
    """Self-label facets in simulation: the affordance dataset for train-svm."""

    out: Path = Path("runs/labels/affordances.jsonl")
    """dataset file (JSON lines); an existing file is resumed"""
    scenes: int = 40
    """number of piles (scene seeds seed, seed+1, ...)"""
    seed: int = 1000
    """first scene seed (the shipped dataset's scenes are 1000-1079; Table III's piles 0-9 are kept apart)"""
    workers: int = 1
    """worker processes (with --backend ray and no --address: CPUs of the local Ray cluster)"""
    backend: str = "process"
    """where scenes run: process (a pool of spawned processes) or ray (pip install -e .[ray])"""
    address: str | None = None
    """address of a running Ray cluster (only with --backend ray); None starts a local one"""
    objects: str = "paper10"
    """object set name (paper10, all, ...) or a folder of meshes"""
    num_objects: int | None = None
    """objects per scene (None: every object of the set)"""
    layout: str = "paper"
    """pile layout: paper, straddle or far (pile_task.layouts.PILE_LAYOUTS)"""
    rim_height_m: float = RIM_HEIGHT_M
    """height of both reach rims, m (as pile eval's)"""
    max_facets: int = 12
    """facets labelled per scene (a seeded subset when there are more)"""
    disturb_share: float = 0.5
    """share of scenes with a disturbance between frame 1 and frame 2"""
    purity_min: float = 0.8
    """actionable = at least this share of the facet's pixels on one object"""
    depth_noise: bool = True
    """perceive with the simulated Kinect's depth noise (as pile eval does)"""
    progress: bool = True
    """show a progress bar"""


#: What a scene's labels depend on, beside its seed: a resumed file must keep them.
_SETTINGS = ("objects", "num_objects", "layout", "rim_height_m", "max_facets", "disturb_share", "purity_min",
             "depth_noise")


def settings_path(out: Path) -> Path:
    """The settings file beside a dataset (``data.jsonl`` -> ``data.settings.json``)."""
    return out.with_name(out.stem + ".settings.json")


def _check_settings(out: Path, settings: dict, has_scenes: bool) -> None:
    """Refuse to append scenes labelled under other settings to ``out`` (they were mixed in
    silently before); a dataset from before the settings file adopts these, with a warning."""
    path = settings_path(out)
    if path.exists():
        from eval.logs import read_json_object

        stored = read_json_object(path, "settings file", "choose another --out")
        check_recorded_settings(f"the dataset {out}", stored, settings, "choose another --out")
        return
    if has_scenes:
        warnings.warn(f"{out} has no settings file ({path.name}): its scenes are taken to be labelled "
                      f"with {settings}", stacklevel=3)
    write_atomic(path, json.dumps(settings, indent=1, sort_keys=True) + "\n")


def _make_session(args: dict):
    from pile_task.interaction import SessionConfig, SimSession

    return SimSession(SessionConfig(objects=args["objects"], num_objects=args["num_objects"],
                                    depth_noise=args["depth_noise"], layout=args["layout"],
                                    rim_height_m=float(args.get("rim_height_m", RIM_HEIGHT_M))))


def _session(args: dict):
    """This worker's session (kept between scenes: every scene and lookahead rebuilds it)."""
    from eval.backends import cached_session

    key = ("train.label", args["objects"], args["num_objects"], args["depth_noise"], args["layout"],
           float(args.get("rim_height_m", RIM_HEIGHT_M)))
    return cached_session(_make_session, args, key)


def _disturb(session, rng: np.random.Generator) -> None:
    """Nudge one object on the table (privileged: the experimenter's hand) and settle."""
    import torch

    u = session.u
    on = [i for i, s in enumerate(u.object_status()) if s == "table"]
    if not on:
        return
    i = int(rng.choice(on))
    a = rng.uniform(0, 2 * np.pi)
    v = 0.5 * np.array([np.cos(a), np.sin(a), 0.0])
    u.objs[i].set_linear_velocity(torch.tensor(v, dtype=torch.float32)[None])
    u.settle()


def facet_geometry(facet) -> dict:
    """Where a facet is and which way it faces (world frame, metres): what Table I's features
    leave out, kept so that a label can be studied against the facet's pose in the cell."""
    return {"cog_m": [float(v) for v in facet.cog], "normal": [float(v) for v in facet.normal],
            "axes": [[float(v) for v in a] for a in facet.axes],
            "lengths_m": [float(v) for v in facet.lengths]}


def label_scene(args: dict, seed: int) -> dict:
    """Label one scene; returns {"seed", "records", "n_tries", "wall_s"}. Runs in a worker."""
    from pile_task.interaction import facet_purity, facet_target

    t0 = time.perf_counter()
    s = _session(args)
    rng = np.random.default_rng([int(seed), 7])
    s.reset(seed)
    s.observe()  # frame 1
    if rng.uniform() < args["disturb_share"]:
        _disturb(s, rng)
    cands = s.observe()  # frame 2: the labelled one
    frame = cands.extra["frame"]
    idx = np.arange(len(cands))
    if len(idx) > args["max_facets"]:
        idx = np.sort(rng.choice(idx, size=args["max_facets"], replace=False))
    records = []
    n_tries = 0
    for i in idx:
        facet = cands.facets[int(i)]
        purity = facet_purity(facet, frame)
        outcomes, labels = {}, {}
        for a in ACTIONS:
            o = s.lookahead(int(i), a)
            n_tries += 1
            outcomes[a] = o.to_dict()
            labels[a] = int(o.success)
        labels["actionable"] = int(purity >= args["purity_min"])
        records.append({
            "scene_seed": int(seed), "facet_index": int(i),
            "features": [float(x) for x in cands.features[int(i)]],
            "labels": {k: labels[k] for k in AFFORDANCES}, "outcomes": outcomes,
            "purity": float(purity), "target": facet_target(facet, frame),
            "in_graspable_zone": bool(cands.in_graspable_zone[int(i)]),
            "geometry": facet_geometry(facet),
        })
    return {"seed": int(seed), "records": records, "n_tries": n_tries,
            "wall_s": time.perf_counter() - t0}


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("pile-task", "mani-skill", "sapien", "numpy"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def _check_args(args: LabelArgs) -> None:
    """Refuse bad settings, an unknown object set, layout or rim height before any work."""
    from eval.backends import check_backend

    if args.scenes < 1:
        raise ValueError(f"expected scenes >= 1, got {args.scenes}")
    if args.workers < 1:
        raise ValueError(f"expected workers >= 1, got {args.workers}")
    check_backend(args.backend, args.address)
    if not 0.0 <= args.purity_min <= 1.0:
        raise ValueError(f"expected purity_min in [0, 1], got {args.purity_min}")
    if not 0.0 <= args.disturb_share <= 1.0:
        raise ValueError(f"expected disturb_share in [0, 1], got {args.disturb_share}")
    if isinstance(args.max_facets, bool) or not isinstance(args.max_facets, int) or args.max_facets < 1:
        raise ValueError(f"expected max_facets >= 1, got {args.max_facets!r}")  # 0 wrote empty scenes
    if isinstance(args.seed, bool) or not 0 <= int(args.seed) <= 2**32 - int(args.scenes):
        raise ValueError(f"expected seed in [0, 2**32 - scenes], got {args.seed}")
    from pile_task.objects import load_object_set

    load_object_set(args.objects, seed=0, num_objects=args.num_objects)  # fail before any work
    from pile_task.layouts import pile_layout

    pile_layout(args.layout)
    from pile_task.config_checks import rim_height

    rim_height("--rim-height-m", args.rim_height_m)


def _scenes_to_label(args: LabelArgs, out: Path, done: set[int]) -> list[int]:
    """The requested seeds not yet in ``out``; a file none of whose scenes is among them, and
    whose seeds do not border them, is refused."""
    wanted = range(args.seed, args.seed + args.scenes)
    adjacent = bool(done) and (args.seed == max(done) + 1 or args.seed + args.scenes == min(done))
    if done and not adjacent and not any(s in done for s in wanted):
        # the same command on a file begun under another first seed would append a second
        # range of scenes to it instead of resuming it (a range next to the file's extends it)
        raise ValueError(f"{out} holds scenes of seeds {min(done)}-{max(done)}, none of them among the "
                         f"requested {args.seed}-{args.seed + args.scenes - 1}: pass --seed {min(done)} to "
                         "resume that file, or choose another --out")
    return [s for s in wanted if s not in done]


def _label_in_seed_order(args: LabelArgs, out: Path, writer, todo: list[int], versions: dict) -> tuple[int, int]:
    """Label the scenes ``todo`` over the workers and write each into ``writer`` in seed
    order, so the file is the same whatever finishes first. Returns the facet-actions tried
    and the facets written."""
    from tqdm import tqdm

    from eval.backends import close_cached_session, run_units

    kw = {k: v for k, v in asdict(args).items() if k not in ("out",)}
    bar = tqdm(total=len(todo), desc="label scenes", disable=not args.progress)
    n_tries = n_facets = 0
    results: dict[int, dict] = {}
    next_i = 0
    try:
        for k, res, err in run_units(label_scene, [(kw, seed) for seed in todo],
                                     workers=args.workers, backend=args.backend,
                                     address=args.address):
            if err is not None:
                raise RuntimeError(f"scene {todo[k]} failed: {err!r}; the scenes before it "
                                   f"are saved in {out}, rerun to resume") from err
            results[res["seed"]] = res
            while next_i < len(todo) and todo[next_i] in results:
                scene = results.pop(todo[next_i])
                for r in scene["records"]:
                    r["versions"] = versions
                writer.write_scene(scene["seed"], scene["records"])
                n_tries += scene["n_tries"]
                n_facets += len(scene["records"])
                bar.update(1)
                next_i += 1
    finally:
        close_cached_session()
    bar.close()
    return n_tries, n_facets


def main(args: LabelArgs) -> dict:
    """Label ``args.scenes`` scenes into ``args.out``, resuming a file begun before.

    Parameters
    ----------
    args : LabelArgs

    Returns
    -------
    dict
        ``out``, ``scenes_labelled``, ``facets``, ``facet_actions``, ``wall_s``,
        ``facet_actions_per_min``, ``workers`` and a ``markdown`` line.

    Raises
    ------
    ValueError
        For bad settings, a file labelled under other settings or holding other seeds.
    RuntimeError
        When a scene failed (the scenes before it are saved).
    """
    from agents.dataset import DatasetWriter

    _check_args(args)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    versions = _versions()
    t0 = time.perf_counter()
    with DatasetWriter(out, versions=versions) as writer:
        _check_settings(out, {**{k: getattr(args, k) for k in _SETTINGS}, "robot_model": ROBOT_MODEL},
                        bool(writer.done_seeds()))
        todo = _scenes_to_label(args, out, writer.done_seeds())
        n_tries, n_facets = _label_in_seed_order(args, out, writer, todo, versions)
    wall = time.perf_counter() - t0
    return {
        "out": str(out), "scenes_labelled": len(todo), "facets": n_facets, "facet_actions": n_tries,
        "wall_s": wall, "facet_actions_per_min": 60.0 * n_tries / wall if wall > 0 else 0.0,
        "workers": args.workers,
        "markdown": (f"labelled {len(todo)} scene(s), {n_facets} facets, {n_tries} facet-actions in "
                     f"{wall:.0f} s ({60.0 * n_tries / max(wall, 1e-9):.1f} facet-actions/min, "
                     f"{args.workers} worker(s)) -> {out}" if todo else
                     f"{out} holds every one of the {args.scenes} scene(s) asked for already: nothing to label"),
    }


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(LabelArgs))["markdown"])
