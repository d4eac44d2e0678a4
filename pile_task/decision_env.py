"""A decision-level gymnasium env over a pile session: each step is one attempt.

``PileDecisionEnv`` (registered as ``PileClearDecision-v0`` by :mod:`agents`, whose default
builds it with the shipped SVM agent as its ranker). The observation is a fixed-size table
of K candidate (facet, action) pairs, the top K of the *ranker*'s ranking, each row holding
the facet's scaled 41 features, the action one-hot, the ranker's score and rank, and
whether the facet is inside the graspable zone, followed by a validity mask. The action
picks a row; :meth:`PileDecisionEnv.action_masks` gives the valid rows (sb3-contrib's
``MaskablePPO`` reads it). Reward: +1 per object newly in the bin, -``action_cost`` per
attempt, -``drop_penalty`` per object newly on the floor or beyond the workspace, and
-``invalid_penalty`` for picking an empty row (the first valid row is tried instead). The
episode ends when the table is clear (terminated) or at ``action_cap`` (truncated).

The ranker is a parameter, so this ground-floor module needs nothing from the agents built
above it. Any object with ``rank(candidates) -> [(facet_index, action), ...]`` will do; the
env also calls its ``reset(seed)`` at every reset and ``observe(candidates, facet_index,
action, outcome)`` after every attempt when it has them (a ranker that remembers failed
pairs, as the SVM agent does, then puts them at the bottom of the table), reads the
per-facet score of each action from ``last_scores`` (``{action: (N,) scores}``; else the
score is ``1 - rank / n``) and scales features with ``scale_features(features)`` (else a
scale-free signed log).

A planning failure leaves the scene as it was: the same table is offered again with the
failed row masked out.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pile_task.config_checks import finite_number, integer_at_least
from pile_task.types import ACTIONS, N_FEATURES, PLANNING_FAILURE, CandidateSet, objects_lost

__all__ = ["ROW_DIM", "OBS_BOUND", "ACTION_COST", "DROP_PENALTY", "PileDecisionEnv", "DecisionTables",
           "squash_features", "ranked_rows", "scaled_features", "candidate_table", "flat_observation"]

#: Columns of one candidate row.
ROW_DIM = N_FEATURES + len(ACTIONS) + 3
#: Every observation entry lies in [-OBS_BOUND, OBS_BOUND] (scaled features, clipped scores).
OBS_BOUND = 5.0
#: The reward terms' defaults (module docstring): per attempt, per object newly on the floor.
ACTION_COST, DROP_PENALTY = 0.05, 0.5


def squash_features(features: np.ndarray) -> np.ndarray:
    """Scale-free fallback when no scaler is known: signed log1p, clipped to [-5, 5]."""
    f = np.asarray(features, float)
    return np.clip(np.sign(f) * np.log1p(np.abs(f) * 100.0) / 3.0, -5.0, 5.0)


def scaled_features(ranker: Any, features: np.ndarray) -> np.ndarray:
    """The ranker's ``scale_features`` of ``features`` when it has one, else
    :func:`squash_features`."""
    scale = getattr(ranker, "scale_features", None)
    return np.asarray(scale(features) if callable(scale) else squash_features(features), float)


def ranked_rows(cands: CandidateSet, ranker: Any) -> list[tuple[int, str, float]]:
    """``(facet_index, action, score)`` in the ranker's order (see the module docstring)."""
    if len(cands) == 0:
        return []
    pairs = list(ranker.rank(cands))
    scores = getattr(ranker, "last_scores", None)
    n = len(pairs)
    rows = []
    for k, (i, a) in enumerate(pairs):
        if isinstance(scores, dict) and a in scores:
            s = float(np.asarray(scores[a])[int(i)])
        else:
            s = 1.0 - k / max(n, 1)
        rows.append((int(i), str(a), s))
    return rows


def candidate_table(cands: CandidateSet, ranked: Sequence[tuple[int, str, float]], scaled: np.ndarray,
                    k: int, excluded: set | None = None) -> tuple[np.ndarray, np.ndarray, list]:
    """(K, ROW_DIM) table, (K,) validity mask, and the (facet, action) of each valid row.

    ``ranked``: :func:`ranked_rows`; ``scaled``: (N, 41) :func:`scaled_features`;
    ``excluded``: pairs left out (planning failures of this frame).
    """
    excluded = excluded or set()
    rows = [r for r in ranked if (r[0], r[1]) not in excluded][:k]
    table = np.zeros((k, ROW_DIM), dtype=np.float32)
    mask = np.zeros(k, dtype=np.float32)
    pairs = []
    for row, (i, a, s) in enumerate(rows):
        table[row, :N_FEATURES] = np.clip(scaled[i], -OBS_BOUND, OBS_BOUND)
        table[row, N_FEATURES + ACTIONS.index(a)] = 1.0
        table[row, N_FEATURES + 4] = float(np.clip(s, -5, 5))
        table[row, N_FEATURES + 5] = row / max(k - 1, 1)
        table[row, N_FEATURES + 6] = float(cands.in_graspable_zone[i])
        mask[row] = 1.0
        pairs.append((i, a))
    return table, mask, pairs


def flat_observation(table: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The observation vector: the (K, ROW_DIM) candidate table row by row, then the (K,)
    validity mask, as float32 (K * ROW_DIM + K,)."""
    return np.concatenate([table.reshape(-1), mask]).astype(np.float32)


class DecisionTables:
    """The observations :class:`PileDecisionEnv` would show, beside an episode another agent
    plays: for a logged run, the decision-level transitions of the same attempts.

    Call :meth:`reset` at the episode's start, :meth:`view` before every attempt (the table of
    the ranker's first ``k`` rows of that frame, the pairs tried on it already left out, as the
    env leaves out planning failures) and :meth:`observe` after it (the ranker remembers what
    failed, as in the env).
    """

    def __init__(self, ranker: Any, k: int = 8) -> None:
        if ranker is None or not callable(getattr(ranker, "rank", None)):
            raise ValueError(f"expected a ranker with rank(candidates), got {type(ranker).__name__}")
        self.ranker = ranker
        self.k = integer_at_least("k", k, 1)
        self._cands: CandidateSet | None = None

    def reset(self, seed: int) -> None:
        """A new episode on the pile ``seed`` (the ranker's memory is reset with it)."""
        if callable(getattr(self.ranker, "reset", None)):
            self.ranker.reset(int(seed))
        self._cands = None

    def view(self, cands: CandidateSet, tried: set, fresh: bool = False) -> tuple[np.ndarray, list]:
        """The flat observation of ``cands`` (ranked once per frame: when it is another
        candidate set than the last, or ``fresh``) without the ``tried`` pairs, and the
        (facet_index, action) of its valid rows."""
        if fresh or cands is not self._cands:
            self._cands = cands
            self._ranked = ranked_rows(cands, self.ranker)
            self._scaled = (scaled_features(self.ranker, cands.features) if len(cands)
                            else np.zeros((0, N_FEATURES)))
        table, mask, pairs = candidate_table(cands, self._ranked, self._scaled, self.k, tried)
        return flat_observation(table, mask), pairs

    def observe(self, cands: CandidateSet, facet_index: int, action: str, outcome: Any) -> None:
        """Tell the ranker the attempt's outcome."""
        if callable(getattr(self.ranker, "observe", None)):
            self.ranker.observe(cands, facet_index, action, outcome)


class PileDecisionEnv(gym.Env):
    """See the module docstring.

    Parameters
    ----------
    ranker
        Orders the candidates (required; ``agents.make("svm")`` is the registered default).
    session
        Any :class:`eval.session.PileSession`; default a simulator session built from
        ``session_config``.
    k : int
        Rows of the table.
    seed_range : (int, int), optional
        Pile seeds drawn at a reset without a seed: uniform in ``[low, high)``. Training
        draws from a range disjoint from every evaluation seed. Default: any 31-bit seed.
    action_cap, action_cost, drop_penalty, invalid_penalty
        Episode limit and reward terms (module docstring).
    """

    metadata = {"render_modes": []}

    def __init__(self, ranker=None, session=None, session_config=None, k: int = 8,
                 action_cap: int = 50, action_cost: float = ACTION_COST, drop_penalty: float = DROP_PENALTY,
                 invalid_penalty: float = 0.1, seed_range: tuple[int, int] | None = None):
        if ranker is None or not callable(getattr(ranker, "rank", None)):
            raise ValueError("expected a ranker with rank(candidates), got "
                             f"{type(ranker).__name__}: gym.make('PileClearDecision-v0') after "
                             "`import agents` builds one, or pass ranker=agents.make('svm')")
        for name, v in (("k", k), ("action_cap", action_cap)):
            integer_at_least(name, v, 1)
        for name, v in (("action_cost", action_cost), ("drop_penalty", drop_penalty),
                        ("invalid_penalty", invalid_penalty)):
            finite_number(name, v)
        if seed_range is not None:
            # integers only (2.7 was truncated to 2), and seeds numpy can seed a pile with
            ok = (np.shape(seed_range) == (2,) and all(isinstance(v, (int, np.integer)) and not isinstance(v, bool)
                                                       for v in seed_range))
            lo, hi = (int(v) for v in seed_range) if ok else (0, 0)
            if not ok or not 0 <= lo < hi <= 2**32:
                raise ValueError(f"expected seed_range (low, high), integers with 0 <= low < high <= 2**32, "
                                 f"got {seed_range!r}")
            seed_range = (lo, hi)
        self.seed_range = seed_range
        self.ranker = ranker
        self._tables = DecisionTables(ranker, k)
        if session is None:
            from pile_task.interaction import SessionConfig, SimSession

            session = SimSession(session_config or SessionConfig())
        self.session = session
        #: wall time (s) of the last step's attempt; kept out of ``info`` (not seed-determined)
        self.last_wall_s: float | None = None
        self.k = int(k)
        self.action_cap = int(action_cap)
        self.action_cost = float(action_cost)
        self.drop_penalty = float(drop_penalty)
        self.invalid_penalty = float(invalid_penalty)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(self.k * ROW_DIM + self.k,),
                                            dtype=np.float32)
        self.action_space = spaces.Discrete(self.k)
        self._pairs: list = []
        self._excluded: set = set()
        self._mask = np.zeros(self.k, bool)  # no candidate before the first reset
        self._ended = True  # until the first reset

    def _observe(self, fresh: bool) -> np.ndarray:
        if fresh:
            self._cands = self.session.observe()
            self._excluded = set()
        obs, self._pairs = self._tables.view(self._cands, self._excluded, fresh=fresh)
        self._mask = obs[self.k * ROW_DIM:]
        return obs

    @property
    def row_pairs(self) -> list[tuple[int, str]]:
        """The (facet_index, action) of each valid row of the current table, row order (a
        copy: for experts that look ahead on the session, e.g. :mod:`train.rl_imitation`)."""
        return list(self._pairs)

    def action_masks(self) -> np.ndarray:
        """(K,) bool: the rows that hold a candidate (all True when none does: the next step
        then ends the episode whatever is chosen)."""
        m = np.asarray(self._mask, bool)
        return m if m.any() else np.ones_like(m)

    def reset(self, *, seed=None, options=None):
        """Start an episode on the pile of ``seed`` (None: drawn from ``seed_range``, or any
        31-bit seed); the ranker is reset with the same seed.

        Returns
        -------
        obs : (K * ROW_DIM + K,) float32
            The first candidate table and its mask.
        info : dict
            ``counts`` (objects by place) and ``n_candidates`` (valid rows).
        """
        super().reset(seed=seed)
        if seed is None:
            if self.seed_range is None:
                seed = int(self.np_random.integers(2**31 - 1))
            else:
                seed = int(self.np_random.integers(*self.seed_range))
        self.pile_seed = int(seed)
        self.session.reset(int(seed))
        self._tables.reset(int(seed))
        self._actions = 0
        self._ended = False
        self._counts = self.session.counts()
        obs = self._observe(True)
        return obs, {"counts": dict(self._counts), "n_candidates": len(self._pairs)}

    def step(self, action):
        """Attempt the candidate of row ``action`` (an empty row: the first valid one, with
        ``invalid_penalty``).

        Returns
        -------
        obs, reward, terminated, truncated, info
            As gymnasium's ``step``; ``terminated`` when the table is clear, ``truncated`` at
            ``action_cap`` or when no candidate is left; ``info`` holds ``counts``, the
            attempt's ``outcome`` (a dict, without its wall time: :attr:`last_wall_s`),
            ``facet_index`` and ``action``.

        Raises
        ------
        ValueError
            An action that is not an integer in [0, K).
        RuntimeError
            A step after the episode ended, or before the first reset.
        """
        arr = np.asarray(action)
        # Discrete(k) holds integers: 1.7 or -0.5 truncated to a row is no action of it.
        if (arr.size != 1 or not np.issubdtype(arr.dtype, np.number) or not np.isfinite(arr).all()
                or arr.reshape(-1)[0] != np.floor(arr.reshape(-1)[0])):
            raise ValueError(f"expected an integer action in [0, {self.k}), got {action!r}")
        a = int(arr.reshape(-1)[0])
        if not 0 <= a < self.k:
            raise ValueError(f"expected an integer action in [0, {self.k}), got {action!r}")
        if self._ended:
            raise RuntimeError("the episode has ended (or never began): call reset() first")
        reward = 0.0
        if not self._pairs:  # nothing to try: the episode cannot go on
            self._ended = True
            return self._observe(False), 0.0, False, True, {
                "counts": dict(self._counts), "outcome": None, "facet_index": None, "action": None}
        if a >= len(self._pairs):
            reward -= self.invalid_penalty
            a = 0
        facet_index, act = self._pairs[a]
        outcome = self.session.execute(facet_index, act)
        self._tables.observe(self._cands, facet_index, act, outcome)
        self._actions += 1
        counts = self.session.counts()
        reward += (counts["in_bin"] - self._counts["in_bin"]) - self.action_cost
        reward -= self.drop_penalty * (objects_lost(counts) - objects_lost(self._counts))
        self._counts = counts
        terminated = counts["on_table"] == 0
        truncated = self._actions >= self.action_cap
        if outcome.status == PLANNING_FAILURE:
            self._excluded.add((facet_index, act))
            obs = self._observe(False)
        else:
            obs = self._observe(not terminated)  # an executed attempt: a new frame
        if not self._pairs and not terminated:
            truncated = True
        self._ended = bool(terminated or truncated)
        out = outcome.to_dict()
        # The wall time is no part of what a seed and an action determine (gymnasium's env
        # checker compares the infos of two identical runs): kept apart in ``last_wall_s``.
        self.last_wall_s = out.pop("wall_s", None)
        info = {"counts": dict(counts), "outcome": out, "facet_index": facet_index,
                "action": act}
        return obs, float(reward), bool(terminated), bool(truncated), info

    def close(self):
        """Close the session (and the simulator env it built)."""
        self.session.close()
