"""The benchmark's tiers: named sets of piles, each with a test split (evaluation only) and a
train split (labelling, tuning, training), whose seeds never meet.

Each tier is a ``PileClear-v1`` set-up (objects, layout) and a seed range per split; its
banks (``assets/banks/<tier>-<split>.bank.json.gz``, built by ``pile bank build``) hold the
settled piles, so that every machine evaluates the same piles. The action cap is 5 actions
per object.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from pile_task.resources import asset_path

__all__ = ["Tier", "TIERS", "SPLITS", "tier", "ACTIONS_PER_OBJECT", "shipped_bank_path"]

#: The splits of every tier.
SPLITS: tuple[str, ...] = ("test", "train")
#: The action cap of a tier's piles, per object of the pile.
ACTIONS_PER_OBJECT = 5


@dataclass(frozen=True)
class Tier:
    """One tier of the benchmark.

    Attributes
    ----------
    name : str
        Key in :data:`TIERS`.
    env : dict
        ``PileClear-v1`` keyword arguments: ``objects``, ``num_objects``, ``object_seed``,
        ``layout`` and, where the pile needs a larger bin, ``cell``.
    n_objects : int
        Objects in each pile; for a tier of arrangements, the count its action cap is
        reckoned on (``hard``: 3, for piles of 1 or 2 objects: :meth:`objects_in_play`).
    first_seed : dict
        ``{split: first pile seed}``; a split's piles take consecutive seeds from there.
        The ranges of all tiers and splits are disjoint, and apart from every seed used in
        development (below 10 000 000).
    piles : dict
        ``{split: number of piles}`` the shipped banks hold.
    doc : str
        What the tier measures.
    arrangements : tuple of str
        Hand-designed arrangements (files ``assets/banks/hard/<name>.json``) the piles take
        in turn, each jittered by its pile's seed; empty: piles are dropped and settled as
        ``PileClear-v1`` does.
    """

    name: str
    env: dict
    n_objects: int
    first_seed: dict
    piles: dict = field(default_factory=lambda: {"test": 100, "train": 50})
    doc: str = ""
    arrangements: tuple[str, ...] = ()

    def reset_options(self, split: str, seed: int) -> dict:
        """The ``PileClear-v1`` reset options of the pile with ``seed`` in ``split``: the
        arrangement it takes, in turn by seed (none for a dropped pile)."""
        if not self.arrangements:
            return {}
        k = (int(seed) - self.first_seed[check_split(split)]) % len(self.arrangements)
        return {"arrangement": arrangement(self.arrangements[k])}

    def objects_in_play(self) -> str:
        """The objects a pile holds: ``n_objects``, or for a tier of arrangements the range of
        their in-play counts (``"1-2"``)."""
        if not self.arrangements:
            return str(self.n_objects)
        sizes = sorted({len(arrangement(a)["in_play"]) for a in self.arrangements})
        return str(sizes[0]) if len(sizes) == 1 else f"{sizes[0]}-{sizes[-1]}"

    @property
    def action_cap(self) -> int:
        """:data:`ACTIONS_PER_OBJECT` actions per object of the pile."""
        return ACTIONS_PER_OBJECT * self.n_objects

    def seeds(self, split: str, piles: int | None = None, seed: int | None = None) -> list[int]:
        """The pile seeds of ``split``: ``piles`` of them (default the shipped bank's count)
        from ``seed`` (default the split's first seed)."""
        check_split(split)
        n = self.piles[split] if piles is None else int(piles)
        first = self.first_seed[split] if seed is None else int(seed)
        return list(range(first, first + n))


def check_split(split: str) -> str:
    """``split`` when it is one of :data:`SPLITS`."""
    if split not in SPLITS:
        raise ValueError(f"expected a split in {SPLITS}, got {split!r}")
    return split


def _seeds(k: int) -> dict:
    # 10 000 000 + 1 000 000 k: the test split; + 500 000: the train split
    return {"test": 10_000_000 + 1_000_000 * k, "train": 10_500_000 + 1_000_000 * k}


def arrangement(name: str) -> dict:
    """The hand-designed arrangement ``name`` (``assets/banks/hard/<name>.json``): its
    sentence, objects, the target object, the in-play objects and their poses, the jitter."""
    path = asset_path("banks", "hard", f"{name}.json")
    if not path.is_file():
        raise ValueError(f"expected an arrangement among {hard_arrangements()}, got {name!r}")
    return json.loads(path.read_text(encoding="utf-8"))


def hard_arrangements() -> tuple[str, ...]:
    """The names of the shipped hand-designed arrangements, sorted."""
    return tuple(sorted(p.name[:-5] for p in asset_path("banks", "hard").glob("*.json")))


TIERS: dict[str, Tier] = {t.name: t for t in (
    Tier("paper", dict(objects="paper10", num_objects=None, object_seed=0, layout="paper"), 10, _seeds(0),
         doc="The paper's pile: its 10 objects, every one starting inside the graspable zone."),
    Tier("dense-20", dict(objects="all", num_objects=20, object_seed=0, layout="dense", cell="large-bin"), 20,
         _seeds(1),
         doc="20 objects of every kind, a pile straddling the white line: a fifth start beyond it and must be "
             "pulled in; order matters more than on the paper's pile."),
    Tier("dense-30", dict(objects="all", num_objects=30, object_seed=0, layout="dense", cell="large-bin"), 30,
         _seeds(2),
         doc="30 objects, the dense pile at its largest: objects bury each other; the cell's bin is larger."),
    Tier("packed", dict(objects="packed", num_objects=12, object_seed=0, layout="packed"), 12, _seeds(3),
         doc="12 blocks and cans standing upright side by side and touching (GIGA's packed scenes): a grasp "
             "across one needs room its neighbours take, so many grasps need a push or a pull first."),
    Tier("unseen-kinds", dict(objects="unseen", num_objects=10, object_seed=0, layout="paper"), 10, _seeds(4),
         doc="10 objects of kinds never used in labelling or training (rings, books, wedges, cones, dumbbells, "
             "tubes: pile_task.objects.unseen): the paper's promise, unknown objects."),
    Tier("hard", dict(objects="all", num_objects=12, object_seed=0, layout="paper"), 3, _seeds(5),
         piles={"test": 120, "train": 60}, arrangements=hard_arrangements(),
         doc="Hand-designed arrangements (assets/banks/hard/, docs/suite.md) in which the greedy first grasp fails "
             "and a push or a pull first makes the grasp possible, each jittered by its pile's seed (VPG's test "
             "cases)."),
)}


def tier(name: str) -> Tier:
    """The tier called ``name``."""
    try:
        return TIERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"expected a tier in {sorted(TIERS)}, got {name!r}") from None


def shipped_bank_path(name: str, split: str) -> Path:
    """Where the shipped bank of ``name``'s ``split`` lives (in ``pile_task.assets``)."""
    tier(name)
    return asset_path("banks", f"{name}-{check_split(split)}.bank.json.gz")
