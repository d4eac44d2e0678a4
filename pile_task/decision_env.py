"""A decision-level gymnasium env over a pile session: each step is one attempt.

``PileClearDecision-v0``. The observation is a fixed-size table of K candidate
(facet, action) pairs, the top K of a proposal ranking (the SVM ranker when a model is
given, else the heuristic), each row holding the facet's scaled 41 features, the action
one-hot, the proposal's score and rank, and whether the facet is inside the graspable zone,
followed by a validity mask. The action picks a row. Reward: +1 per object newly in the
bin, -``action_cost`` per attempt, -``drop_penalty`` per object newly on the floor, and
-``invalid_penalty`` for picking an empty row (the first valid row is tried instead). The
episode ends when the table is clear (terminated) or at ``action_cap`` (truncated).

A planning failure leaves the scene as it was: the same table is offered again with the
failed row masked out.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pile_task.registration import register_lazily
from pile_task.types import ACTIONS, N_FEATURES, PLANNING_FAILURE, CandidateSet

#: Columns of one candidate row.
ROW_DIM = N_FEATURES + len(ACTIONS) + 3
#: Every observation entry lies in [-OBS_BOUND, OBS_BOUND] (scaled features, clipped scores).
OBS_BOUND = 5.0


def squash_features(features: np.ndarray) -> np.ndarray:
    """Scale-free fallback when no scaler is known: signed log1p, clipped to [-5, 5]."""
    f = np.asarray(features, float)
    return np.clip(np.sign(f) * np.log1p(np.abs(f) * 100.0) / 3.0, -5.0, 5.0)


class Proposer:
    """Ranks candidates and gives each pair a score; with a model, the paper's SVM ranking."""

    def __init__(self, model_path=None):
        self.model = None
        if model_path is not None:
            from agents.svm import load_model

            self.model = load_model(model_path)

    def scaled(self, features: np.ndarray) -> np.ndarray:
        if self.model is None:
            return squash_features(features)
        return self.model.scaler_.transform(np.asarray(features, float))

    def ranked(self, cands: CandidateSet) -> list[tuple[int, str, float]]:
        if len(cands) == 0:
            return []
        if self.model is None:
            from agents.baselines import HeuristicAgent

            order = HeuristicAgent().rank(cands)
            n = len(order)
            return [(i, a, 1.0 - k / max(n, 1)) for k, (i, a) in enumerate(order)]
        from agents.svm import ACTION_COLUMNS, ACTIONABLE, paper_ranking

        d = self.model.decision_function(cands.features)
        scores = d[:, list(ACTION_COLUMNS)]
        order = paper_ranking(scores, d[:, ACTIONABLE] >= 0)
        return [(i, a, float(scores[i, ACTIONS.index(a)])) for i, a in order]


def candidate_table(cands: CandidateSet, proposer: Proposer, k: int,
                    excluded: set | None = None) -> tuple[np.ndarray, np.ndarray, list]:
    """(K, ROW_DIM) table, (K,) validity mask, and the (facet, action) of each valid row."""
    excluded = excluded or set()
    ranked = [r for r in proposer.ranked(cands) if (r[0], r[1]) not in excluded][:k]
    table = np.zeros((k, ROW_DIM), dtype=np.float32)
    mask = np.zeros(k, dtype=np.float32)
    pairs = []
    if ranked:
        scaled = proposer.scaled(cands.features)
    for row, (i, a, s) in enumerate(ranked):
        table[row, :N_FEATURES] = np.clip(scaled[i], -OBS_BOUND, OBS_BOUND)
        table[row, N_FEATURES + ACTIONS.index(a)] = 1.0
        table[row, N_FEATURES + 4] = float(np.clip(s, -5, 5))
        table[row, N_FEATURES + 5] = row / max(k - 1, 1)
        table[row, N_FEATURES + 6] = float(cands.in_graspable_zone[i])
        mask[row] = 1.0
        pairs.append((i, a))
    return table, mask, pairs


def flat_observation(table: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return np.concatenate([table.reshape(-1), mask]).astype(np.float32)


class PileDecisionEnv(gym.Env):
    """See the module docstring. ``session`` is any :class:`eval.session.PileSession`."""

    metadata = {"render_modes": []}

    def __init__(self, session=None, session_config=None, model_path=None, k: int = 8,
                 action_cap: int = 50, action_cost: float = 0.05, drop_penalty: float = 0.5,
                 invalid_penalty: float = 0.1):
        if k < 1:
            raise ValueError(f"expected k >= 1, got {k}")
        if session is None:
            from pile_task.interaction import SessionConfig, SimSession

            session = SimSession(session_config or SessionConfig())
        self.session = session
        #: wall time (s) of the last step's attempt; kept out of ``info`` (not seed-determined)
        self.last_wall_s: float | None = None
        self.proposer = Proposer(model_path)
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

    def _observe(self, fresh: bool) -> np.ndarray:
        if fresh:
            self._cands = self.session.observe()
            self._excluded = set()
        table, mask, self._pairs = candidate_table(self._cands, self.proposer, self.k, self._excluded)
        self._mask = mask
        return flat_observation(table, mask)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(2**31 - 1))
        self.session.reset(int(seed))
        self._actions = 0
        self._counts = self.session.counts()
        obs = self._observe(True)
        return obs, {"counts": dict(self._counts), "n_candidates": len(self._pairs)}

    def step(self, action):
        a = int(np.asarray(action).reshape(-1)[0]) if np.ndim(action) else int(action)
        if not 0 <= a < self.k:
            raise ValueError(f"expected an action in [0, {self.k}), got {action!r}")
        reward = 0.0
        if not self._pairs:  # nothing to try: the episode cannot go on
            return self._observe(False), 0.0, False, True, {"counts": dict(self._counts), "outcome": None}
        if a >= len(self._pairs):
            reward -= self.invalid_penalty
            a = 0
        facet_index, act = self._pairs[a]
        outcome = self.session.execute(facet_index, act)
        self._actions += 1
        counts = self.session.counts()
        reward += (counts["in_bin"] - self._counts["in_bin"]) - self.action_cost
        reward -= self.drop_penalty * (counts["on_floor"] - self._counts["on_floor"])
        self._counts = counts
        terminated = counts["on_table"] == 0
        truncated = self._actions >= self.action_cap
        if outcome.status == PLANNING_FAILURE:
            self._excluded.add((facet_index, act))
            obs = self._observe(False)
        else:
            obs = self._observe(not terminated)
        if not self._pairs and not terminated:
            truncated = True
        out = outcome.to_dict()
        # The wall time is no part of what a seed and an action determine (gymnasium's env
        # checker compares the infos of two identical runs): kept apart in ``last_wall_s``.
        self.last_wall_s = out.pop("wall_s", None)
        info = {"counts": dict(counts), "outcome": out, "facet_index": facet_index,
                "action": act}
        return obs, float(reward), bool(terminated), bool(truncated), info

    def close(self):
        self.session.close()


register_lazily()  # idempotent: PileClearDecision-v0 is registered by ``import pile_task``
