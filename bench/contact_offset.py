"""Two `pile eval` runs that differ only in the PhysX contact offset, side by side.

    pile eval --agents heuristic,svm --trials 20 --seed 6000 --stall-limit None \\
        --contact-offset-m 0.02 --workers 2 --out /tmp/co_0.02
    pile eval ... --contact-offset-m 0.01 --out /tmp/co_0.01
    .venv/bin/python bench/contact_offset.py --runs /tmp/co_0.02 /tmp/co_0.01

``pile compare`` refuses to pair runs made with other physics (the same seed settles into
another pile under another contact offset). This study pairs them by seed anyway, on
purpose: the drops start the same, the piles differ, so the test asks whether the offset
changes what the agents achieve, not how one pile responds. Prints per-agent intervals, the
paired differences per agent (offset A - offset B) and each run's wall time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass
class StudyArgs:
    """Contact-offset study over finished runs."""

    #: two finished `pile eval` folders (same agents, seeds and settings but the offset)
    runs: tuple[str, str] = ("/tmp/co_0.02", "/tmp/co_0.01")


def main(args: StudyArgs) -> dict:
    from eval.logs import read_json_object, read_jsonl
    from eval.paired import agent_intervals, paired_markdown, paired_table

    if len(args.runs) != 2:
        raise ValueError(f"expected two run folders, got {len(args.runs)}")
    configs, trials = [], []
    for run in args.runs:
        cfg = read_json_object(Path(run) / "config.json", "run config", "pass a finished pile eval folder")
        configs.append(cfg)
        trials.append(list(read_jsonl(Path(run) / "trials.jsonl")))
    from pile_task.registration import CONTACT_OFFSET_M

    # (a config from before the setting ran at the default)
    configs = [{"contact_offset_m": CONTACT_OFFSET_M, **c} for c in configs]
    differ = {k for k in set(configs[0]) | set(configs[1])
              if configs[0].get(k) != configs[1].get(k)} - {"contact_offset_m"}
    if differ:
        raise ValueError(f"expected runs that differ only in contact_offset_m, they also differ in {sorted(differ)}")
    caps = {int(c.get("action_cap", 50)) for c in configs}
    cap = caps.pop()
    offsets = [float(c["contact_offset_m"]) for c in configs]
    tagged = [{**t, "agent": f"{t['agent']}@{1e3 * co:g}mm"} for co, ts in zip(offsets, trials) for t in ts]
    agents = sorted({t["agent"] for ts in trials for t in ts})
    pairs = [(f"{a}@{1e3 * offsets[0]:g}mm", f"{a}@{1e3 * offsets[1]:g}mm") for a in agents]
    intervals = agent_intervals(tagged, cap)
    rows = paired_table(tagged, cap, pairs=pairs)
    walls = [sum(float(t.get("wall_s", 0.0)) for t in ts) for ts in trials]
    return dict(intervals=intervals, paired=rows, markdown=paired_markdown(rows, intervals), offsets=offsets,
                unit_wall_s=walls)


if __name__ == "__main__":
    import tyro

    res = main(tyro.cli(StudyArgs))
    print(res["markdown"])
    for co, w in zip(res["offsets"], res["unit_wall_s"]):
        print(f"contact offset {1e3 * co:g} mm: {w:.0f} s summed over the units")
