"""Median time per frame of detect_facets + facet_features on a synthetic cluttered frame.

One core: ``OMP/OPENBLAS/MKL_NUM_THREADS=1`` and ``cv2.setNumThreads(1)``. The frame is a
640x480 Kinect-like view (1 m, 25 deg tilt) of 14 boxes and 8 lying cylinders on a table,
with the Kinect v1 noise model applied (its own time printed apart). Usage::

    .venv/bin/python bench/bench_perception.py [--frames 20] [--given-plane]
    .venv/bin/python bench/bench_perception.py --sim-piles 6 [--frames 20] [--suite dense-30]

``--sim-piles N`` times the robot's own path instead: the first frames of N simulated piles
(``paper10``, seeds 0.., Kinect noise; rendered once, before the timing), perceived as the
session perceives them: RGB for the colour edges, the support plane given, the scene cloud at
stride 2; with ``--suite TIER`` the first N piles of the tier's train bank (its objects,
layout and cell) instead of paper10 seeds. The compiled kernels are loaded (or compiled, once
per checkout) by the first, uncounted frame.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from pile_task.perception import detect_facets, facet_features, scene_points_from_depth  # noqa: E402
from pile_task.perception.synthetic import (  # noqa: E402
    KINECT_K,
    cluttered_scene,
    render_depth,
    top_down_camera,
)
from pile_task.sensor import apply_kinect_noise  # noqa: E402


def main() -> None:
    """Print the median times per frame on the synthetic frame (or the simulated piles)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--given-plane", action="store_true",
                    help="pass the table plane instead of fitting it by RANSAC")
    ap.add_argument("--stride", type=int, default=1,
                    help="back-projection stride of the scene cloud for freeSpace (the robot's "
                         "session uses 2)")
    ap.add_argument("--sim-piles", type=int, default=0,
                    help="time the robot's path on the first frames of this many simulated piles")
    ap.add_argument("--suite", default=None,
                    help="with --sim-piles: the first piles of this tier's train bank")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    if args.sim_piles > 0:
        return sim_path(args.sim_piles, args.frames, args.suite)
    K, T = KINECT_K, top_down_camera(1.0, np.deg2rad(25))
    shapes = cluttered_scene(np.random.default_rng(0), n_boxes=14, n_cylinders=8)
    ideal, _, _ = render_depth(shapes, K, T)
    t_noise = []
    for i in range(args.frames + 1):  # the sensor model, timed apart (the first run uncounted)
        t0 = time.perf_counter()
        depth = apply_kinect_noise(ideal, K, np.random.default_rng(0))
        if i:
            t_noise.append(time.perf_counter() - t0)
    table = np.array([0.0, 0.0, 1.0, 0.0])
    base = np.array([0.0, -0.6, 0.0])
    plane = table if args.given_plane else None
    t_det, t_feat, t_cpu, n_facets = [], [], [], 0
    for i in range(args.frames + 1):  # the first run warms caches and is not counted
        c0 = time.process_time()
        t0 = time.perf_counter()
        facets = detect_facets(depth, K, T, support_plane=plane, frame_id=i)
        t1 = time.perf_counter()
        pts = scene_points_from_depth(depth, K, T, stride=args.stride)
        F = facet_features(facets, pts, base, table)
        t2 = time.perf_counter()
        c1 = time.process_time()
        if i:
            t_det.append(t1 - t0)
            t_feat.append(t2 - t1)
            t_cpu.append(c1 - c0)
        n_facets = len(F)
    total = np.add(t_det, t_feat)
    print(f"frame 640x480, {len(shapes) - 1} objects, {n_facets} facets, "
          f"support plane {'given' if args.given_plane else 'RANSAC'}, cloud stride {args.stride}, "
          f"{args.frames} frames")
    print(f"detect_facets   median {1e3 * np.median(t_det):6.1f} ms")
    print(f"features+points median {1e3 * np.median(t_feat):6.1f} ms")
    print(f"total           median {1e3 * np.median(total):6.1f} ms/frame "
          f"(min {1e3 * total.min():.1f})")
    # CPU time of this process: close to the wall time on an idle machine, and not
    # inflated when other processes compete for the cores
    print(f"total CPU time  median {1e3 * np.median(t_cpu):6.1f} ms/frame")
    print(f"Kinect noise    median {1e3 * np.median(t_noise):6.1f} ms/frame (rendering's side, not in the total)")


def _sim_session(piles: int, suite: str | None):
    """The session and the pile seeds: paper10 seeds 0.., or the tier's first train piles."""
    from pile_task.interaction import SessionConfig, SimSession

    if suite is None:
        return SimSession(SessionConfig(objects="paper10", depth_noise=True)), list(range(piles))
    from pile_task.banks import load_bank
    from pile_task.banks.tiers import shipped_bank_path

    path = shipped_bank_path(suite, "train")
    bank = load_bank(path)
    env = bank.env
    sess = SimSession(SessionConfig(objects=env["objects"], num_objects=env["num_objects"], layout=env["layout"],
                                    depth_noise=True, bank=str(path)))
    return sess, bank.seeds()[:piles]


def sim_path(piles: int, frames: int, suite: str | None = None) -> None:
    """Median time per frame of the session's perception on simulated first frames."""
    from pile_task.runtime import freeze_long_lived_objects

    sess, seeds = _sim_session(piles, suite)
    freeze_long_lived_objects()  # as the package's runs do
    shots = []
    for seed in seeds:
        sess.reset(seed)
        f = sess.observe().extra["frame"]
        depth = f.depth_m.copy()
        if f.robot_mask is not None:
            depth[f.robot_mask] = 0.0  # the robot self-filter, as frame_facets does
        shots.append((depth, f.rgb, f.K, f.cam2world, f.support_plane,
                      np.asarray(sess.u.layout.robot_base_m, float)))
    sess.close()
    times, n_facets = [], []
    for i in range(frames + 1):  # the first frame warms caches and is not counted
        depth, rgb, K, T, plane, base = shots[i % len(shots)]
        t0 = time.perf_counter()
        facets = detect_facets(depth, K, T, rgb=rgb, support_plane=plane, frame_id=i)
        F = facet_features(facets, scene_points_from_depth(depth, K, T, stride=2), base, plane)
        if i:
            times.append(time.perf_counter() - t0)
            n_facets.append(len(F))
    print(f"robot's path: {piles} simulated first frames ({suite or 'paper10'}, Kinect noise), RGB, plane "
          f"given, cloud stride 2, {frames} frames, {np.mean(n_facets):.1f} facets a frame")
    print(f"total           median {1e3 * np.median(times):6.1f} ms/frame "
          f"(min {1e3 * np.min(times):.1f})")


if __name__ == "__main__":
    main()
