"""Where attempts fail near the reach rims, and where uncleared piles ended, from run logs.

    .venv/bin/python bench/rim_attempts.py --runs runs/learning_fresh140/online \\
        runs/learning_fresh140/fixed-start runs/learning_fresh140/fixed-reference

Reads the attempt logs (``attempts/*.jsonl``) of finished ``pile eval`` / ``pile learn`` run
folders. Each executed attempt falls in a band by its facet's ``distance`` feature (the
horizontal distance of the facet's COG from the robot base, m): ``outer`` within 4.5 cm of
the outer rim's inner face (0.875 m and more), ``beyond`` past the outer rim's outer face
(0.94 m and more: an object knocked over the rim, where the rim stops a pull from bringing it
back), ``inner`` within 6.5 cm of the inner rim's outer face (less than 0.325 m), ``mid``
between. Prints, per action and band, the attempts and
the share that succeeded; and for every uncleared pile the band of its last five attempts
(``beyond`` when they were all at or beyond the outer rim and some beyond it, ``outer``,
``inner``, ``both`` rims in turn, or ``other``). And per action, how many objects its
attempts sent off the table or (logs of cells whose workspace ends at the outer rim) beyond
the workspace: the rise of ``on_floor`` / ``out_of_workspace`` in the counts logged after it.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

#: band edges, m from the base (facet COG)
OUTER_FROM_M = 0.875
BEYOND_FROM_M = 0.94
INNER_BELOW_M = 0.325
#: the ``distance`` feature's column (pile_task.types.FEATURE_NAMES)
DISTANCE = 2


@dataclass
class RimAttemptsArgs:
    """Attempts near the rims, and the uncleared piles' last objects, over finished runs."""

    #: finished run folders (each with attempts/ and trials.jsonl)
    runs: tuple[str, ...] = ()


def band(distance_m: float) -> str:
    """``beyond``, ``outer``, ``inner`` or ``mid`` for a facet this far from the base."""
    if distance_m >= BEYOND_FROM_M:
        return "beyond"
    return "outer" if distance_m >= OUTER_FROM_M else "inner" if distance_m < INNER_BELOW_M else "mid"


def ending(bands: set[str]) -> str:
    """Where a pile whose last five attempts were in ``bands`` ended."""
    if "beyond" in bands and bands <= {"outer", "beyond"}:
        return "beyond"
    if bands >= {"outer", "inner"}:
        return "both"
    return next(iter(bands)) if len(bands) == 1 and bands != {"mid"} else "other"


def main(args: RimAttemptsArgs) -> dict:
    """Count the attempts per action and band, and the bands where uncleared piles ended."""
    from eval.logs import read_jsonl

    if not args.runs:
        raise ValueError("expected at least one run folder (--runs)")
    counts: dict[tuple[str, str], list[int]] = defaultdict(lambda: [0, 0])
    lost: dict[str, list[int]] = defaultdict(lambda: [0, 0, 0])  # attempts, to the floor, beyond
    endings: Counter = Counter()
    for run in map(Path, args.runs):
        if not (run / "trials.jsonl").is_file():
            raise FileNotFoundError(f"{run}: no trials.jsonl (pass a finished run folder)")
        uncleared = {(t["agent"], int(t["trial"])) for t in read_jsonl(run / "trials.jsonl") if not t["cleared"]}
        for log in sorted((run / "attempts").glob("*.jsonl")):
            attempts = [a for a in read_jsonl(log) if a.get("kind") == "attempt"]
            _count_lost(attempts, lost)
            for a in attempts:
                if a["outcome"]["status"] == "planning_failure":
                    continue
                c = counts[(a["action"], band(float(a["features"][DISTANCE])))]
                c[0] += 1
                c[1] += a["outcome"]["status"] == "success"
            if attempts and (attempts[0]["agent"], int(attempts[0]["trial"])) in uncleared:
                endings[ending({band(float(a["features"][DISTANCE])) for a in attempts[-5:]})] += 1
    actions = sorted({k[0] for k in counts})
    bands = ("beyond", "outer", "mid", "inner")
    lines = ["| action | " + " | ".join(f"{b}: attempts, succeeded" for b in bands) + " |",
             "|---|---:|---:|---:|---:|"]
    for act in actions:
        cells = []
        for b in bands:
            n, s = counts.get((act, b), [0, 0])
            cells.append(f"{n}, {100 * s / n:.0f} %" if n else "0")
        lines.append(f"| {act} | " + " | ".join(cells) + " |")
    lines.append("\nUncleared piles by where their last five attempts were: "
                 + ", ".join(f"{k} {v}" for k, v in sorted(endings.items())) if endings
                 else "\nNo uncleared piles.")
    lines += ["", "| action | attempts | objects to the floor | objects beyond the workspace |", "|---|---:|---:|---:|"]
    lines += [f"| {act} | {n} | {f} | {o} |" for act, (n, f, o) in sorted(lost.items())]
    return dict(counts={f"{a}/{b}": v for (a, b), v in counts.items()}, endings=dict(endings),
                lost=dict(lost), markdown="\n".join(lines))


def _count_lost(attempts: list[dict], lost: dict) -> None:
    """Add each attempt's objects sent to the floor and beyond the workspace to ``lost``
    (a pile starts with none lost; logs without ``out_of_workspace`` count none beyond)."""
    floor = out = 0
    for a in attempts:
        c = a.get("counts") or {}
        f, o = int(c.get("on_floor", floor)), int(c.get("out_of_workspace", out))
        row = lost[a["action"]]
        row[0] += 1
        row[1] += max(0, f - floor)
        row[2] += max(0, o - out)
        floor, out = f, o


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(RimAttemptsArgs))["markdown"])
