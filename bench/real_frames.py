"""The facet pipeline on real RGB-D frames, with a chosen configuration: what it finds and how
long it takes. No ground truth comes with such frames; what it prints is for reading beside
the overlays it writes.

    .venv/bin/python bench/real_frames.py --frames ../shared/reference/real-rgbd --out runs/real_frames

A frames folder holds ``NNNNNN-depth.png`` (uint16, millimetres, 0 = no reading),
``NNNNNN-color.png`` (8-bit, as OpenCV reads it) and ``camera_params.json`` (``fx``, ``fy``,
``x_offset``, ``y_offset``). No camera pose is given: identity cam2world, the support plane
found by RANSAC. ``--before`` runs the pipeline as it was before the support-plane choice
and the colour cue (the largest RANSAC plane, depth only), to compare.

Per frame: the facets, the share of the near pixels taken as support, the support plane's
distance from the camera, the facets holding more than one colour (a large spread of hue
inside one facet: touching objects of different colours merged), and the time.

``--room`` adds the rendered frames of a table in a room (``table_in_room``: seen obliquely
over a carpet with a pile, Kinect noise), whose answer is known: which surface was taken for
the support, and the facets on the carpet, the table and its legs (there should be none).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from eval.rgbd import load_frames
from pile_task.perception.facets import FacetConfig, segment_scene
from pile_task.perception.synthetic import (
    KINECT_K,
    ROOM_FLOOR,
    ROOM_LEGS,
    ROOM_OBJECTS,
    ROOM_TABLE,
    ROOM_VIEWS,
    table_in_room,
)
from pile_task.sensor import apply_kinect_noise

#: the pipeline before the support-plane choice and the colour cue
BEFORE = dict(support_candidates=1, use_colour_edges=False)


@dataclass
class RealFramesArgs:
    """Facets on a folder of real RGB-D frames."""

    frames: Path = Path("../shared/reference/real-rgbd")
    #: folder for the overlays (one PNG per frame); none when unset
    out: Path | None = None
    #: run the pipeline as before the support-plane choice and the colour cue
    before: bool = False
    #: also the rendered frames of a table in a room (one per view in ``ROOM_VIEWS``)
    room: bool = False


def _mixed_colour(rgb: np.ndarray, mask: np.ndarray) -> bool:
    """Whether a facet holds two clearly different colours: its two strongest hue bins (20
    degrees wide, over its saturated pixels) each hold at least 15 % of them and lie more
    than 40 degrees apart."""
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    sat = mask & (hsv[..., 1] > 90) & (hsv[..., 2] > 50)
    if sat.sum() < 200:
        return False
    hue_deg = hsv[..., 0][sat].astype(int) * 2
    hist = np.bincount(hue_deg // 20, minlength=18)[:18] / len(hue_deg)
    first, second = np.argsort(hist)[::-1][:2]
    if hist[second] < 0.15:
        return False
    gap = abs(int(first) - int(second)) * 20
    return min(gap, 360 - gap) > 40


def overlay(rgb: np.ndarray, seg) -> np.ndarray:
    """The facets in colours over the image (support tinted blue), numbered at their first
    pixel."""
    img = rgb.astype(np.float32)
    img[seg.support_mask] = 0.6 * img[seg.support_mask] + 0.4 * np.array([40, 80, 255])
    rng = np.random.default_rng(0)
    for f in seg.facets:
        c = rng.uniform(60, 255, 3)
        img[f.mask] = 0.45 * img[f.mask] + 0.55 * c
    img = img.clip(0, 255).astype(np.uint8)
    for i, f in enumerate(seg.facets):
        rr, cc = np.nonzero(f.mask)
        k = len(rr) // 2
        cv2.putText(img, str(i), (int(cc[k]), int(rr[k])), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (0, 0, 0), 1, cv2.LINE_AA)
    return img


def room_rows(cfg: FacetConfig, out: Path | None, tag: str) -> list[dict]:
    """The pipeline on each rendered table-in-a-room view (seed = view index, no pose given):
    the surface taken for support and the facets that lie on support surfaces."""
    rows = []
    for view, (eye, target) in enumerate(ROOM_VIEWS):
        rng = np.random.default_rng(view)
        depth, ids, rgb, T, normals = table_in_room(rng, eye, target)
        depth = apply_kinect_noise(depth, KINECT_K, rng, normals_cam=normals @ T[:3, :3])
        t0 = time.perf_counter()
        seg = segment_scene(depth, KINECT_K, np.eye(4), rgb=rgb, config=cfg)
        dt = time.perf_counter() - t0
        plane = np.linalg.inv(T).T @ seg.support_plane
        plane /= np.linalg.norm(plane[:3])
        upright = plane[2] > 0.99
        support = ("table" if upright and abs(plane[3]) < 0.01 else
                   "floor" if upright and abs(plane[3] - 0.75) < 0.01 else "other")
        owners = [int(np.bincount(ids[f.mask] + 1, minlength=10)[1:].argmax()) for f in seg.facets]
        rows.append(dict(view=view, facets=len(seg.facets), support=support,
                         carpet=owners.count(ROOM_FLOOR), table=owners.count(ROOM_TABLE),
                         legs=sum(o in ROOM_LEGS for o in owners),
                         objects_found=len(set(owners) & set(ROOM_OBJECTS)), ms=1000 * dt))
        if out:
            cv2.imwrite(str(out / f"room{view}-{tag}.png"), cv2.cvtColor(overlay(rgb, seg), cv2.COLOR_RGB2BGR))
    return rows


def _room_markdown(rows: list[dict]) -> list[str]:
    lines = ["", "table in a room (rendered, Kinect noise, no pose given)", "",
             "| view | facets | support | facets on the carpet | on the table | on the legs | "
             f"boxes with a facet (of {len(ROOM_OBJECTS)}) | ms |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['view']} | {r['facets']} | {r['support']} | {r['carpet']} | {r['table']} | "
                     f"{r['legs']} | {r['objects_found']} | {r['ms']:.0f} |")
    return lines


def main(args: RealFramesArgs) -> dict:
    """Run the facet pipeline on every frame of the folder; returns the rows and a Markdown table."""
    cfg = replace(FacetConfig(), **BEFORE) if args.before else FacetConfig()
    rows = []
    out = Path(args.out) if args.out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    frames = list(load_frames(args.frames))
    if frames:  # warm-up, not timed: the first call loads (or compiles) the compiled kernels
        segment_scene(frames[0][1], frames[0][3], np.eye(4), rgb=frames[0][2], config=cfg)
    for name, depth, rgb, K in frames:
        t0 = time.perf_counter()
        seg = segment_scene(depth, K, np.eye(4), rgb=rgb, config=cfg)
        dt = time.perf_counter() - t0
        near = (depth > 0) & (depth < cfg.ransac_max_range_m)
        mixed = sum(_mixed_colour(rgb, f.mask) for f in seg.facets)
        rows.append(dict(frame=name, facets=len(seg.facets),
                         support_share=float(seg.support_mask[near].mean()),
                         support_distance_m=float(abs(seg.support_plane[3])),
                         mixed_colour_facets=int(mixed), ms=1000 * dt))
        if out:
            cv2.imwrite(str(out / f"{name}-{'before' if args.before else 'after'}.png"),
                        cv2.cvtColor(overlay(rgb, seg), cv2.COLOR_RGB2BGR))
    lines = [f"real frames in {args.frames} ({'before' if args.before else 'after'}: "
             f"{'largest RANSAC plane, depth only' if args.before else 'support the objects stand on, colour edges'})",
             "", "| frame | facets | support share of near pixels | support distance (m) | "
             "facets holding two colours | ms |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['frame']} | {r['facets']} | {r['support_share']:.2f} | "
                     f"{r['support_distance_m']:.2f} | {r['mixed_colour_facets']} | {r['ms']:.0f} |")
    room = room_rows(cfg, out, "before" if args.before else "after") if args.room else []
    if room:
        lines += _room_markdown(room)
    return {"rows": rows, "room": room, "markdown": "\n".join(lines)}


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(RealFramesArgs))["markdown"])
