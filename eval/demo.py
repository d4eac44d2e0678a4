"""``pile demo`` / ``make demo``: one pile-clearing episode with the shipped SVM model.

Prints the trial's Table III row and writes, under ``--out``: the episode video
(ManiSkill's ``RecordEpisode``), a Figure 1 style picture per attempt, the attempt log and
the trial record.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass
class DemoArgs:
    """Arguments of ``pile demo``."""

    agent: str = "svm"
    """any agent name (svm, heuristic, random_grasp, all_random, oracle, rl, svm_online)"""
    seed: int = 0
    objects: str = "paper10"
    num_objects: int | None = None
    layout: str = "paper"
    """pile layout: paper, straddle or far (pile_task.envs.layout.PILE_LAYOUTS)"""
    out: Path = Path("results/demo")
    action_cap: int = 50
    video: bool = True
    """write an mp4 of the episode (CPU rendering: slower)"""
    video_every: int = 6
    """render one video frame every N control steps"""
    model: Path | None = None
    """SVM model (default: the shipped assets/models/svm_default.json)"""


def main(args: DemoArgs) -> dict:
    import agents
    from eval.episode import EpisodeConfig, run_episode
    from eval.logs import JsonlWriter
    from eval.pictures import PictureSession
    from eval.report import table3_markdown
    from pile_task.interaction import SessionConfig, SimSession

    kwargs = {"model_path": args.model} if args.model is not None else {}
    agent = agents.make(args.agent, **kwargs)  # fails early on an unknown agent or no model
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    session = SimSession(SessionConfig(objects=args.objects, num_objects=args.num_objects,
                                       layout=args.layout,
                                       video_dir=str(out / "video") if args.video else None,
                                       video_every=args.video_every))
    pictures = PictureSession(session, out / "steps")
    log_path = out / "attempts.jsonl"
    if log_path.exists():
        log_path.unlink()  # a demo starts afresh
    t0 = time.perf_counter()
    with JsonlWriter(log_path) as log:
        trial = run_episode(pictures, agent, seed=args.seed,
                            config=EpisodeConfig(action_cap=args.action_cap), log=log,
                            trial_meta={"agent": args.agent, "trial": 0})
    session.close()  # flushes the video
    rec = trial.to_dict()
    (out / "trial.json").write_text(json.dumps(rec, indent=2))
    videos = sorted((out / "video").glob("*.mp4")) if args.video else []
    md = table3_markdown([rec])
    md += (f"\n\n{args.agent} on {args.objects} (seed {args.seed}): {rec['objects_in_bin']}/"
           f"{rec['objects_total']} objects in the bin after {rec['actions']} actions "
           f"({time.perf_counter() - t0:.0f} s)\n"
           f"video: {videos[-1] if videos else '(off)'}\nstep pictures: {out / 'steps'} "
           f"({len(pictures.paths)} files)\nattempt log: {log_path}")
    return {"trial": rec, "video": str(videos[-1]) if videos else None, "markdown": md}


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(DemoArgs))["markdown"])
