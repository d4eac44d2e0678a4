"""The paper's action list from per-(facet, action) scores (section V)."""

from __future__ import annotations

import numpy as np

from pile_task.types import ACTIONS, GRASPS

from .base import ACTION_ORDER, Pair

__all__ = ["paper_ranking"]


def paper_ranking(
    scores: np.ndarray, actionable: np.ndarray, n_grasps: int = 3, n_moves: int = 3
) -> list[Pair]:
    """The paper's action list from per-(facet, action) scores (section V).

    Among facets classified actionable: the ``n_grasps`` best grasps (``grasp_p`` and
    ``grasp_s`` pooled), then the ``n_moves`` best pushes or pulls (pooled), then all their
    remaining pairs by score. Pairs of facets classified not actionable come last, also
    by score.

    Parameters
    ----------
    scores : (N, 4) float
        Decision value of each facet for each action, :data:`~pile_task.types.ACTIONS`
        column order.
    actionable : (N,) bool
        Whether each facet is classified actionable (actionable decision >= 0).
    n_grasps, n_moves : int
        Sizes of the grasp and push/pull heads of the list (3 and 3 in the paper).

    Returns
    -------
    list of (int, str)
        All ``4 N`` pairs. Ties in score are broken by facet index, then by action order
        of :data:`~pile_task.types.ACTIONS`, so the result is deterministic.
    """
    scores = np.asarray(scores, dtype=np.float64)
    actionable = np.asarray(actionable, dtype=bool)
    if scores.ndim != 2 or scores.shape[1] != len(ACTIONS):
        raise ValueError(f"expected scores of shape (N, {len(ACTIONS)}), got {scores.shape}")
    if actionable.shape != (scores.shape[0],):
        raise ValueError(
            f"expected actionable of shape ({scores.shape[0]},), got {actionable.shape}"
        )
    if not np.isfinite(scores).all():
        raise ValueError("expected finite scores, got NaN or infinity")

    def by_score(pairs: list[Pair]) -> list[Pair]:
        return sorted(
            pairs, key=lambda p: (-scores[p[0], ACTION_ORDER[p[1]]], p[0], ACTION_ORDER[p[1]])
        )

    n = scores.shape[0]
    good = [(i, a) for i in range(n) if actionable[i] for a in ACTIONS]
    bad = [(i, a) for i in range(n) if not actionable[i] for a in ACTIONS]
    grasps = by_score([p for p in good if p[1] in GRASPS])[:n_grasps]
    moves = by_score([p for p in good if p[1] not in GRASPS])[:n_moves]
    head = set(grasps) | set(moves)
    rest = by_score([p for p in good if p not in head])
    return grasps + moves + rest + by_score(bad)
