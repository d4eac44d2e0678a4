"""Speed-up of worker processes: the same ``pile eval`` run with 1 and with N workers.

    .venv/bin/python bench/bench_workers.py --agents heuristic,svm --trials 4 --action-cap 10

Each configuration runs as its own ``pile eval`` process (a fresh folder under ``--out``), so
start-up costs count as a user meets them. Prints the wall time of each, the speed-up over
the first, and whether the trials are the same (wall times aside). ``--code DIR`` runs the
package found in DIR instead of this checkout (to time an older commit side by side:
``git worktree add /tmp/old <commit>``).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass
class WorkersBenchArgs:
    """Worker speed-up benchmark."""

    agents: str = "heuristic,svm"
    trials: int = 4
    seed: int = 500
    action_cap: int = 10
    objects: str = "paper10"
    #: worker counts to time, comma-separated; the first is the baseline
    workers: str = "1,2"
    #: extra ``pile eval`` flags, e.g. "--backend ray"
    extra: str = ""
    #: folder of the package to run (default: this checkout)
    code: Path | None = None
    out: Path = Path("results/bench_workers")


def _trials(path: Path) -> list[dict]:
    rows = [json.loads(x) for x in path.read_text().splitlines() if x.strip()]
    strip = lambda d: {k: v for k, v in d.items() if "wall" not in k}  # noqa: E731
    return sorted((strip(r) for r in rows), key=lambda r: (r["agent"], r["trial"]))


def main(args: WorkersBenchArgs) -> dict:
    code = Path(args.code or Path(__file__).resolve().parents[1]).resolve()
    env = dict(os.environ, PYTHONPATH=str(code))
    rows = []
    for w in [int(x) for x in args.workers.split(",")]:
        out = Path(args.out).resolve() / f"workers{w}"
        shutil.rmtree(out, ignore_errors=True)
        cmd = [sys.executable, "-m", "eval.evaluate", "--agents", args.agents,
               "--trials", str(args.trials), "--seed", str(args.seed), "--objects", args.objects,
               "--action-cap", str(args.action_cap), "--stall-limit", "None",
               "--workers", str(w), "--out", str(out), "--no-progress", *args.extra.split()]
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=code, env=env, check=True, stdout=subprocess.DEVNULL)
        rows.append({"workers": w, "wall_s": time.perf_counter() - t0,
                     "trials": _trials(out / "trials.jsonl")})
    base = rows[0]
    lines = [f"pile eval --agents {args.agents} --trials {args.trials} --action-cap {args.action_cap} "
             f"({code})", "", "| workers | wall (s) | speed-up | same trials as first |",
             "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['workers']} | {r['wall_s']:.1f} | {base['wall_s'] / r['wall_s']:.2f}x | "
                     f"{r['trials'] == base['trials']} |")
    return {"rows": [{k: v for k, v in r.items() if k != "trials"} for r in rows],
            "markdown": "\n".join(lines)}


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(WorkersBenchArgs))["markdown"])
