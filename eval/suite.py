"""``pile bank build|verify`` and ``pile suite list``: the benchmark's banks of settled piles.

``pile bank build --tier NAME --split test|train`` settles the tier's piles (by default the
seeds and count of its shipped bank), records them, restores each into a fresh env and
checks it (bit-exact start, at rest), and writes the bank. A pile that does not restore at
rest is replaced by the split's next unused seed (the report names the seeds replaced; more
than a tenth of the piles is refused). Chunks of seeds run on the workers (a pile depends
only on its seed), the driver writes the file.
``pile bank verify FILE`` restores every pile of a bank, here, and checks its fingerprints.
``pile suite list`` lists the tiers, their splits, sizes and the checksums of their banks.
Run a tier with ``pile eval --suite NAME [--split test]``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

from tyro.conf import Positional

from pile_task.banks.tiers import TIERS, check_split, shipped_bank_path, tier
from pile_task.files import file_sha256

from .backends import run_units

__all__ = ["BankArgs", "SuiteArgs", "bank_main", "suite_main", "check_seeds_in_split"]


@dataclass
class BankArgs:
    """Build a tier's bank of settled piles (``build``), or restore and check a bank (``verify``)."""

    action: Positional[Literal["build", "verify"]]
    """build: settle, record and check the piles of a tier's split; verify: restore a bank's piles"""
    file: Positional[Path | None] = None
    """verify: the bank file (default: the shipped bank of --tier and --split)"""
    tier: str | None = None
    """the tier (pile suite list names them)"""
    split: str = "test"
    """test (evaluation only) or train (labelling, tuning, training)"""
    piles: int | None = None
    """build: piles (default: the shipped bank's count)"""
    seed: int | None = None
    """build: the first pile seed (default the split's; it must lie in the split's own range)"""
    out: Path | None = None
    """build: the bank file (default runs/banks/TIER-SPLIT.bank.json.gz)"""
    workers: int = 1
    """worker processes (chunks of seeds each)"""
    backend: str = "process"
    """process (a pool of spawned processes) or ray"""
    progress: bool = True
    """show progress bars"""


@dataclass
class SuiteArgs:
    """List the benchmark's tiers: their splits, pile counts and bank checksums."""

    action: Positional[Literal["list"]] = "list"
    """list: the tiers and their banks"""


#: Each tier's splits own this many consecutive seeds from their first one.
SEED_RANGE = 500_000


def check_seeds_in_split(name: str, split: str, seeds: list[int]) -> None:
    """Refuse seeds outside ``name``'s ``split`` range: evaluation and training seeds never meet."""
    first = tier(name).first_seed[check_split(split)]
    outside = [s for s in seeds if not first <= s < first + SEED_RANGE]
    if outside:
        raise ValueError(f"expected the seeds of {name}/{split} in [{first}, {first + SEED_RANGE}), got "
                         f"{outside[0]} (evaluation and training seeds never meet)")


def _record_chunk(env_kwargs: dict, seeds: list[int], start: int, options: list[dict]):
    from pile_task.banks.build import record_piles

    return record_piles(env_kwargs, seeds, start, options=options)


def _verify_chunk(bank, indices: list[int]):
    from pile_task.banks.build import verify_bank

    return verify_bank(bank, indices)


def _chunks(items: list, n: int) -> list[list]:
    size = max(1, -(-len(items) // max(1, n)))
    return [items[k:k + size] for k in range(0, len(items), size)]


def _run(fn, units: list[tuple], args: BankArgs, what: str) -> list:
    """Run the units on the backend; the results in unit order, or the first error raised."""
    from tqdm.auto import tqdm

    results: dict[int, object] = {}
    with tqdm(total=len(units), desc=what, disable=not args.progress) as bar:
        for k, result, err in run_units(fn, units, workers=int(args.workers), backend=args.backend):
            if err is not None:
                raise RuntimeError(f"{what}: chunk {k} failed: {type(err).__name__}: {err}") from err
            results[k] = result
            bar.update(1)
    return [results[k] for k in range(len(units))]


def _verify_all(bank, args: BankArgs, indices: list[int] | None = None) -> list:
    """The piles ``indices`` (default all) of ``bank`` restored and checked, in chunks on the
    workers."""
    todo = list(range(len(bank))) if indices is None else list(indices)
    chunks = _chunks(todo, 4 * int(args.workers))
    return [c for part in _run(_verify_chunk, [(bank, c) for c in chunks], args, "restore") for c in part]


def _in_play_range(bank) -> str:
    sizes = sorted({len(p.in_play) for p in bank.piles})
    return str(sizes[0]) if len(sizes) == 1 else f"{sizes[0]}-{sizes[-1]}"


#: Rounds of replacing the piles that do not restore at rest with the split's next seeds (at
#: most a tenth of the piles are replaced).
REPLACEMENT_ROUNDS = 3


def _record(t, args: BankArgs, seeds: list[int]) -> tuple[list[dict], list]:
    """Settle and record the piles of ``seeds`` on the workers: the object records, the piles."""
    chunks = _chunks(seeds, 4 * int(args.workers))
    starts = [sum(len(c) for c in chunks[:k]) for k in range(len(chunks))]
    units = [(t.env, c, s, [t.reset_options(args.split, seed) for seed in c])
             for c, s in zip(chunks, starts, strict=True)]
    parts = _run(_record_chunk, units, args, "settle")
    return parts[0][0], [p for _, ps in parts for p in ps]


def _settled_bank(t, args: BankArgs, seeds: list[int]) -> tuple:
    """The bank of ``seeds``' piles, each restored and checked; a pile that does not restore at
    rest (an object PhysX had put to sleep still rolling) is replaced by the split's next unused
    seed, for at most :data:`REPLACEMENT_ROUNDS` rounds. Returns the bank, the checks and the
    seeds replaced."""
    from pile_task.banks.build import assemble_bank, fill_frames

    objects, piles = _record(t, args, seeds)
    bank = assemble_bank(t.name, args.split, t.env, t.action_cap, objects, piles)
    checks = {c.index: c for c in _verify_all(bank, args)}
    skipped: list[int] = []
    for round_ in range(REPLACEMENT_ROUNDS + 1):
        bad = {c.index for c in fill_frames(bank, list(checks.values()))}
        if not bad:
            return bank, list(checks.values()), skipped
        if round_ == REPLACEMENT_ROUNDS or len(skipped) + len(bad) > max(1, len(seeds) // 10):
            break  # more than a tenth of the piles restless: the tier, not a pile, is wrong
        skipped += [bank.piles[i].seed for i in sorted(bad)]
        nxt = max(seeds + skipped + [p.seed for p in bank.piles]) + 1
        new_seeds = list(range(nxt, nxt + len(bad)))
        check_seeds_in_split(t.name, args.split, new_seeds)
        kept = [p for p in bank.piles if p.index not in bad]
        kept_checks = [checks[p.index] for p in kept]
        _, extra = _record(t, args, new_seeds)
        bank.piles = [replace(p, index=k) for k, p in enumerate(kept + extra)]
        checks = {k: replace(c, index=k) for k, c in enumerate(kept_checks)}
        checks.update({c.index: c for c in _verify_all(bank, args, list(range(len(kept), len(bank))))})
    raise RuntimeError(f"{len(bad)} of {len(bank)} piles of {t.name}/{args.split} do not restore as recorded or are "
                       f"not at rest after {len(skipped)} replaced: "
                       f"{[(c.index, c.exact, round(c.max_motion_m, 4)) for c in checks.values() if not c.ok][:5]}")


def _build(args: BankArgs) -> dict:
    from pile_task.banks import save_bank

    t = tier(args.tier)
    seeds = t.seeds(args.split, args.piles, args.seed)
    check_seeds_in_split(t.name, args.split, seeds)
    out = Path(args.out) if args.out is not None else Path("runs/banks") / f"{t.name}-{args.split}.bank.json.gz"
    t0 = time.perf_counter()
    bank, checks, skipped = _settled_bank(t, args, seeds)
    save_bank(bank, out)
    wall = time.perf_counter() - t0
    motion = max(c.max_motion_m for c in checks)
    got = bank.seeds()
    md = (f"bank {t.name}/{args.split}: {len(bank)} piles (seeds {got[0]}-{got[-1]}"
          f"{', not ' + ', '.join(map(str, skipped)) + ' (not at rest once restored)' if skipped else ''}), "
          f"{_in_play_range(bank)} objects in play, "
          f"action cap {t.action_cap} -> {out} (SHA-256 {file_sha256(out)}); every pile restores bit for bit, "
          f"largest motion in {1.0:g} s at rest {1000 * motion:.3f} mm; {wall:.0f} s")
    return {"out": str(out), "piles": len(bank), "skipped_seeds": skipped, "wall_s": wall, "max_motion_m": motion,
            "markdown": md}


def _verify(args: BankArgs) -> dict:
    from pile_task.banks import check_bank_matches, load_bank

    path = Path(args.file) if args.file is not None else shipped_bank_path(args.tier, args.split)
    bank = load_bank(path)
    check_bank_matches(bank, str(path))
    checks = _verify_all(bank, args)
    bad = [c for c in checks if not c.ok]
    counts = {k: sum(1 for c in checks if getattr(c, k) is True) for k in ("exact", "pile", "frame")}
    motion = max(c.max_motion_m for c in checks)
    md = (f"bank {path} ({bank.tier}/{bank.split}, {len(bank)} piles): exact start {counts['exact']}/{len(bank)}, "
          f"pile fingerprint {counts['pile']}/{len(bank)}, first frame {counts['frame']}/{len(bank)}, largest "
          f"motion at rest {1000 * motion:.3f} mm")
    if bad:
        raise RuntimeError(md + f"; {len(bad)} piles differ here: {[c.index for c in bad[:10]]}")
    return {"piles": len(bank), **counts, "max_motion_m": motion, "markdown": md}


def bank_main(args: BankArgs) -> dict:
    """``pile bank build`` / ``pile bank verify`` (module docstring)."""
    if args.action == "build":
        if args.tier is None:
            raise ValueError(f"expected --tier, one of {sorted(TIERS)}, got none")
        check_split(args.split)
        return _build(args)
    if args.file is None and args.tier is None:
        raise ValueError("expected a bank FILE to verify, or --tier (and --split) for its shipped bank")
    return _verify(args)


def suite_main(args: SuiteArgs) -> dict:
    """``pile suite list``: the tiers, their splits' seeds and sizes, and their shipped banks."""
    rows = ["| tier | objects | action cap | split | first seed | piles | shipped bank (SHA-256) | what it measures |",
            "|---|---:|---:|---|---:|---:|---|---|"]
    for t in TIERS.values():
        for split in ("test", "train"):
            path = shipped_bank_path(t.name, split)
            sha = file_sha256(path)
            rows.append(f"| {t.name} | {t.objects_in_play()} | {t.action_cap} | {split} | {t.first_seed[split]} | "
                        f"{t.piles[split]} | {path.name + ' ' + sha[:16] if sha else 'not built'} | "
                        f"{t.doc if split == 'test' else ''} |")
    return {"tiers": sorted(TIERS), "markdown": "\n".join(rows) + "\n"}
