"""Steps a second of the RL training env, ``PileClearDecision-v0`` in ``pile train-rl``'s vector
env, with 1 and 2 workers: what an RL run's simulator budget buys.

    .venv/bin/python bench/bench_decision_env.py --workers 1 2 --steps 24
    .venv/bin/python bench/bench_decision_env.py --workers 2 --backend ray     # the envs in Ray actors

Each configuration builds ``train.rl_envs.vec_env`` as ``pile train-rl --mode sim`` does
(one simulator session per env, in spawned processes when more than one; training pile seeds
from ``--train-seed``), resets it (not timed) and then takes ``--steps`` vector steps, each env
choosing its ranker's row (row 0, always valid) or, with ``--random``, a random valid row. The
figure is env steps (decisions: attempts, planning failures included) per second of wall time,
episode resets inside the timed steps included, as training sees them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np


@dataclass
class DecisionEnvBenchArgs:
    """Decision-env throughput."""

    #: worker counts to time, in this order
    workers: list[int] = field(default_factory=lambda: [1, 2])
    #: vector steps timed per configuration
    steps: int = 24
    #: a random valid row instead of the ranker's first
    random: bool = False
    #: object set and objects per pile of the training piles (``pile train-rl``'s fields)
    objects: str = "paper10"
    num_objects: int | None = None
    layout: str = "paper"
    #: first training pile seed (``pile train-rl --train-seed``)
    train_seed: int | None = None
    #: seed of the random rows
    seed: int = 0
    #: where the envs run, as pile train-rl --backend: process or ray (a local cluster)
    backend: str = "process"


def _rows(masks: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    """Row 0 for every env, or a random valid row of each env's mask."""
    if rng is None:
        return np.zeros(len(masks), dtype=np.int64)
    return np.array([rng.choice(np.flatnonzero(m)) for m in masks], dtype=np.int64)


def time_workers(args: DecisionEnvBenchArgs, n: int) -> dict:
    """Build the vector env of ``n`` workers, reset it, time ``args.steps`` vector steps."""
    from train.rl import TrainRLArgs
    from train.rl_envs import make_sim_env, vec_env

    train = replace(TrainRLArgs(), workers=int(n), objects=args.objects, num_objects=args.num_objects,
                    layout=args.layout, backend=args.backend)
    if args.train_seed is not None:
        train = replace(train, train_seed=int(args.train_seed))
    t0 = time.perf_counter()
    env = vec_env(train, make_sim_env)
    env.reset()
    built = time.perf_counter() - t0
    rng = np.random.default_rng(args.seed) if args.random else None
    done = 0
    try:
        t0 = time.perf_counter()
        for _ in range(int(args.steps)):
            masks = np.stack(env.env_method("action_masks"))
            _, _, dones, _ = env.step(_rows(masks, rng))
            done += int(np.sum(dones))
        wall = time.perf_counter() - t0
    finally:
        env.close()
    steps = int(args.steps) * int(n)
    return dict(workers=int(n), env_steps=steps, wall_s=wall, steps_per_s=steps / wall, episodes_ended=done,
                build_and_reset_s=built)


def main(args: DecisionEnvBenchArgs) -> dict:
    """Time every worker count; returns the rows and a Markdown table."""
    if int(args.steps) < 1 or not args.workers or min(args.workers) < 1:
        raise ValueError(f"expected --steps >= 1 and worker counts >= 1, got {args.steps}, {args.workers}")
    from eval.backends import check_backend

    check_backend(args.backend)
    rows = [time_workers(args, n) for n in args.workers]
    lines = [f"PileClearDecision-v0 in pile train-rl's vector env ({args.backend}, {args.objects}, "
             f"{'random valid rows' if args.random else 'the ranker first row'}, {args.steps} vector steps)", "",
             "| workers | env steps | wall (s) | env steps a second | episodes ended | build + reset (s) |",
             "|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['workers']} | {r['env_steps']} | {r['wall_s']:.1f} | {r['steps_per_s']:.2f} | "
                     f"{r['episodes_ended']} | {r['build_and_reset_s']:.1f} |")
    return {"rows": rows, "markdown": "\n".join(lines)}


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(DecisionEnvBenchArgs))["markdown"])
