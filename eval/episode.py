"""One pile-clearing episode: observe, rank, attempt, log, until the table is clear.

Counting rules (paper section VII-A):

* every attempt is one **action**, planning failures included;
* a **planning failure** leaves the scene unchanged, so the runner tries the next pair of the
  agent's ranked list on the same observation;
* the first **executed** attempt (success or execution failure) ends the *interaction*
  (one observation); the next interaction perceives the pile again;
* if every ranked pair fails in planning, the interaction ends and the next one observes
  the (unchanged) pile and asks the agent again.

Stopping rules, checked after every attempt in this order:

1. ``"cleared"``: no object is left on the table (``counts()["on_table"] == 0``); objects
   dropped to the floor, or beyond a workspace that ends at the outer rim (the dense
   cells'), count as off the table but not as in the bin;
2. ``"stalled"``: more than ``stall_limit`` consecutive failed attempts (planning or
   execution failures; any success resets the run). With the default 10 this is the
   completion rule of VPG (Zeng et al. 2018): a run fails once it has more than 10
   consecutive failures, so an episode that ends ``"cleared"`` is a VPG completion;
3. ``"action_cap"``: ``action_cap`` attempts made.

Before each interaction: ``"cleared"`` if the table is already clear, ``"no_facets"`` if the
observation holds no facet, ``"no_ranked_actions"`` if the agent ranks nothing.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import MISSING, asdict, dataclass, fields
from typing import Any

import numpy as np

from pile_task.types import (
    ACTIONS,
    PLANNING_FAILURE,
    STATUSES,
    SUCCESS,
    CandidateSet,
    Outcome,
)

from .logs import AttemptLog
from .session import COUNT_KEYS, PileSession
from .stats import trial_stats

__all__ = ["EpisodeConfig", "TrialResult", "run_episode", "STOP_REASONS"]

#: Values of ``TrialResult.stop_reason``.
STOP_REASONS: tuple[str, ...] = (
    "cleared", "stalled", "action_cap", "no_facets", "no_ranked_actions",
)


@dataclass(frozen=True)
class EpisodeConfig:
    """Limits of one episode.

    Attributes
    ----------
    action_cap : int
        Most attempts (actions, planning failures included) per episode; the paper uses 50.
    stall_limit : int or None
        The episode stops as ``"stalled"`` once the number of consecutive failed attempts
        exceeds this (i.e. at failure ``stall_limit + 1`` in a row); 10 is VPG's rule.
        ``None`` turns the rule off (the paper itself only caps actions).
    """

    action_cap: int = 50
    stall_limit: int | None = 10

    def __post_init__(self) -> None:
        if int(self.action_cap) < 1:
            raise ValueError(f"expected action_cap >= 1, got {self.action_cap}")
        if self.stall_limit is not None and int(self.stall_limit) < 0:
            raise ValueError(f"expected stall_limit >= 0 or None, got {self.stall_limit}")


@dataclass
class TrialResult:
    """The Table III row of one trial, plus what the aggregates need.

    Percentages are 0-100; a percentage whose denominator is zero is ``None``.

    Attributes
    ----------
    agent : str
    seed : int
        Pile seed.
    trial : int
        Trial index (0-based); the pile seed is paired across agents by it.
    actions : int
        Attempts made, planning failures included.
    n_grasp_p, n_grasp_s, n_push, n_pull : int
        Attempts of each action.
    pct_GP, pct_GS, pct_PU, pct_PL : float or None
        Share of actions of each kind, %.
    failures : int
        Failed attempts (execution + planning).
    n_execution_failures, n_planning_failures : int
    pct_EF, pct_PF : float or None
        Share of failures due to execution / planning, %.
    grasp_attempts : int
        Grasp attempts, planning failures included (the paper's "attempted grasps").
    grasp_executed : int
        Grasp attempts that were executed (not planning failures).
    grasp_successes : int
    max_consecutive_failures : int
        Longest run of failed attempts.
    cleared : bool
        No object left on the table at the end.
    objects_in_bin, objects_dropped, objects_on_table, objects_total : int
        Final counts (``objects_dropped``: left the workspace, on the floor or, in a cell
        whose workspace ends at the outer rim, beyond it).
    interactions : int
        Observations acted upon.
    stop_reason : str
        One of :data:`STOP_REASONS`, or ``"incomplete"`` for a log without its end record.
    wall_s : float
        Wall-clock time of the episode, s.
    pile_fingerprint, frame_fingerprint : str or None
        Fingerprints of the settled pile (object poses, 0.1 mm) and of the first depth
        frame (mm), when the session gives them: equal digits on two machines mean the same
        pile and the same first frame; different ones say which machine-dependent step
        changed a result.
    objects_out_of_workspace : int or None
        Of ``objects_dropped``, those on the table beyond the cell's workspace (``None`` in
        records written before the dense cells' workspace ended at the outer rim).
    start_beyond_line : int or None
        Objects whose centre lay beyond the graspable zone's outer radius (the white line)
        when the episode started; ``None`` when the session does not say (and in records
        written before this field existed).
    """

    agent: str
    seed: int
    trial: int
    actions: int
    n_grasp_p: int
    n_grasp_s: int
    n_push: int
    n_pull: int
    pct_GP: float | None
    pct_GS: float | None
    pct_PU: float | None
    pct_PL: float | None
    failures: int
    n_execution_failures: int
    n_planning_failures: int
    pct_EF: float | None
    pct_PF: float | None
    grasp_attempts: int
    grasp_executed: int
    grasp_successes: int
    max_consecutive_failures: int
    cleared: bool
    objects_in_bin: int
    objects_dropped: int
    objects_on_table: int
    objects_total: int
    interactions: int
    stop_reason: str
    wall_s: float
    start_beyond_line: int | None = None
    pile_fingerprint: str | None = None
    frame_fingerprint: str | None = None
    objects_out_of_workspace: int | None = None

    def to_dict(self) -> dict:
        """The row as a plain dict (field order kept), as the results files store it."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> TrialResult:
        """Build from a dict with (at least) every field without a default; extra keys are
        ignored, and fields added later (``start_beyond_line``) default for old records."""
        missing = [f.name for f in fields(cls) if f.name not in d and f.default is MISSING]
        if missing:
            raise ValueError(f"expected a trial record with {missing}")
        return cls(**{f.name: d[f.name] for f in fields(cls) if f.name in d})


def _check_counts(c: Mapping[str, Any]) -> dict:
    missing = [k for k in COUNT_KEYS if k not in c]
    if missing:
        raise ValueError(f"expected session.counts() with keys {COUNT_KEYS}, missing {missing}")
    out = {k: int(c[k]) for k in COUNT_KEYS}
    if "out_of_workspace" in c:  # optional: the simulated cells say it
        out["out_of_workspace"] = int(c["out_of_workspace"])
    return out


def _start_beyond_line(session: Any) -> int | None:
    """How many objects started beyond the white line, if the session can tell: its
    ``start_beyond_line()`` method, else its env's ``u.start_beyond_line`` (PileClear-v1, as
    :class:`pile_task.interaction.SimSession` exposes it), else ``None``."""
    fn = getattr(session, "start_beyond_line", None)
    value = fn() if callable(fn) else getattr(getattr(session, "u", None), "start_beyond_line", None)
    return None if value is None else int(value)


def _fingerprint(session: Any, name: str) -> str | None:
    """The session's ``name()`` fingerprint (the simulator's); None when it has none."""
    fn = getattr(session, name, None)
    return str(fn()) if callable(fn) else None


def _check_ranking(ranked: Any, n: int, agent_name: str) -> list[tuple[int, str]]:
    out = []
    for pos, pair in enumerate(ranked):
        try:
            i, a = pair
        except (TypeError, ValueError):
            raise ValueError(
                f"agent {agent_name!r}: expected (facet_index, action) pairs, got {pair!r} "
                f"at rank {pos}") from None
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)) \
                or not 0 <= int(i) < n:
            raise ValueError(
                f"agent {agent_name!r}: expected a facet index in [0, {n}), got {i!r} at "
                f"rank {pos}")
        if a not in ACTIONS:
            raise ValueError(
                f"agent {agent_name!r}: expected an action in {ACTIONS}, got {a!r} at rank {pos}")
        out.append((int(i), str(a)))
    return out


def facet_scores(last_scores: Any, facet_index: int, n_facets: int) -> Any:
    """The part of an agent's optional ``last_scores`` that concerns one facet, as JSON.

    Accepted layouts: an array with one row (or value) per facet; a mapping of name to such
    arrays (e.g. one score vector per action); a mapping keyed by ``(facet, action)``.
    Anything else is logged whole if small (<= 64 numbers), else omitted (``None``).
    """
    if last_scores is None:
        return None
    if isinstance(last_scores, Mapping):
        keys = list(last_scores)
        if keys and all(isinstance(k, tuple) and len(k) == 2 for k in keys):
            return {str(k[1]): _plain(v) for k, v in last_scores.items()
                    if int(k[0]) == facet_index}
        return {str(k): facet_scores(v, facet_index, n_facets) for k, v in last_scores.items()}
    arr = np.asarray(last_scores)
    if arr.dtype.kind not in "biuf":
        return None
    if arr.ndim >= 1 and arr.shape[0] == n_facets:
        return _plain(arr[facet_index])
    return _plain(arr) if arr.size <= 64 else None


def _plain(v: Any) -> Any:
    arr = np.asarray(v)
    if arr.dtype.kind not in "biuf":
        return None
    # NaN cannot be written as strict JSON; the log writer maps it to null
    return arr.astype(float).tolist()


def _attempt_record(head: dict, step: int, attempt: int, actions: int, fi: int, action: str,
                    ranked: list, cands: CandidateSet, scores: Any, outcome: Outcome, counts: dict,
                    consecutive_failures: int, attempt_wall: float) -> dict:
    """The log record of one attempt (``head`` holds the agent, seed and trial labels)."""
    return {
        "kind": "attempt",
        **head,
        "step": step,
        "attempt": attempt,
        "action_index": actions,
        "facet_index": fi,
        "action": action,
        "rank": attempt,
        "n_ranked": len(ranked),
        "n_facets": len(cands),
        "frame_id": int(cands.frame_id),
        "in_graspable_zone": bool(cands.in_graspable_zone[fi]),
        "features": cands.features[fi].tolist(),
        "scores": facet_scores(scores, fi, len(cands)),
        "outcome": outcome.to_dict(),
        "counts": counts,
        "consecutive_failures": consecutive_failures,
        "wall_s": attempt_wall,
    }


def _stop_after_attempt(counts: dict, consecutive_failures: int, actions: int,
                        config: EpisodeConfig) -> str | None:
    """The stopping rules checked after every attempt, in the module docstring's order."""
    if counts["on_table"] == 0:
        return "cleared"
    if config.stall_limit is not None and consecutive_failures > config.stall_limit:
        return "stalled"
    if actions >= config.action_cap:
        return "action_cap"
    return None


class _Episode:
    """The running state of one episode: counters, the records so far, the stop reason."""

    def __init__(self, session: Any, agent: Any, config: EpisodeConfig, log: AttemptLog | None,
                 head: dict, decisions: Any = None) -> None:
        self.session, self.agent, self.config, self.log, self.head = session, agent, config, log, head
        self.decisions = decisions
        self.tried: set = set()  # the pairs tried on the frame in hand (planning failures)
        self.records: list[dict] = []
        self.actions = 0
        self.consecutive_failures = 0
        self.step = 0
        self.counts: dict = {}
        self.frame_fp: str | None = None

    def emit(self, rec: dict) -> None:
        """Keep ``rec`` for the statistics and write it to the log, if any."""
        self.records.append(rec)
        if self.log is not None:
            self.log.write(rec)

    def interaction(self) -> str | None:
        """Observe once, then try the ranked pairs until one is executed or a rule stops
        the episode; the stop reason, or None to go on."""
        cands: CandidateSet = self.session.observe()
        if self.step == 0:
            self.frame_fp = _fingerprint(self.session, "frame_fingerprint")
        if len(cands) == 0:
            return "no_facets"
        ranked = _check_ranking(self.agent.rank(cands), len(cands), self.head["agent"])
        if not ranked:
            return "no_ranked_actions"
        scores = getattr(self.agent, "last_scores", None)
        stop = None
        self.tried = set()
        for attempt, (fi, action) in enumerate(ranked):
            outcome, stop = self.attempt(cands, ranked, scores, attempt, fi, action)
            if stop is not None or outcome.status != PLANNING_FAILURE:
                break
        self.step += 1
        return stop

    def attempt(self, cands: CandidateSet, ranked: list, scores: Any, attempt: int, fi: int,
                action: str) -> tuple[Outcome, str | None]:
        """Execute one ranked pair, log it; its outcome and the stop reason it causes."""
        decision = self.decision(cands, fi, action)
        ta = time.perf_counter()
        outcome: Outcome = self.session.execute(fi, action)
        attempt_wall = time.perf_counter() - ta
        if outcome.status not in STATUSES:
            raise ValueError(
                f"expected an outcome status in {STATUSES} from the session, got "
                f"{outcome.status!r} for {(fi, action)}")
        self.actions += 1
        self.agent.observe(cands, fi, action, outcome)
        if self.decisions is not None:
            self.decisions.observe(cands, fi, action, outcome)
        self.tried.add((fi, action))
        self.counts = _check_counts(self.session.counts())
        self.consecutive_failures = 0 if outcome.status == SUCCESS else self.consecutive_failures + 1
        rec = _attempt_record(self.head, self.step, attempt, self.actions, fi, action, ranked, cands,
                              scores, outcome, self.counts, self.consecutive_failures, attempt_wall)
        if decision is not None:
            rec["decision"] = decision
        self.emit(rec)
        return outcome, _stop_after_attempt(self.counts, self.consecutive_failures, self.actions, self.config)

    def decision(self, cands: CandidateSet, fi: int, action: str) -> dict | None:
        """With ``decisions``: the decision env's observation before this attempt (rounded to
        1e-6) and the row that holds the pair tried (-1: not among the table's rows)."""
        if self.decisions is None:
            return None
        obs, pairs = self.decisions.view(cands, self.tried)
        row = pairs.index((fi, action)) if (fi, action) in pairs else -1
        return {"observation": np.round(obs.astype(np.float64), 6).tolist(), "row": row}


def run_episode(
    session: PileSession,
    agent: Any,
    seed: int,
    config: EpisodeConfig | None = None,
    log: AttemptLog | None = None,
    trial_meta: Mapping[str, Any] | None = None,
    decisions: Any = None,
) -> TrialResult:
    """Run one episode of ``agent`` on the pile ``seed`` of ``session``.

    Parameters
    ----------
    session : PileSession
        Reset with ``seed`` here; not closed here.
    agent
        Has ``name``, ``reset(seed)``, ``rank(candidates) -> [(facet_index, action)]`` and
        ``observe(candidates, facet_index, action, outcome)``; an optional ``last_scores``
        attribute (set by ``rank``) is logged per attempt (see :func:`facet_scores`). An
        agent with ``bind(try_candidate)`` (the oracle) is bound to the session's
        ``try_candidate`` when the session has one.
    seed : int
        Pile seed, also given to ``agent.reset``.
    config : EpisodeConfig, optional
        Limits; the defaults when None.
    log : AttemptLog, optional
        Receives one record per attempt and one ``"episode_end"`` record.
    trial_meta : mapping, optional
        ``"trial"`` (int, default 0) and ``"agent"`` (default ``agent.name``) label the
        records; other keys are copied into the end record under ``"meta"``.
    decisions : pile_task.decision_env.DecisionTables, optional
        Each attempt record also holds ``"decision"``: the observation the decision env would
        show before it and the row of the pair tried (``pile dataset export`` reads them).

    Returns
    -------
    TrialResult
        Computed by :func:`eval.stats.trial_stats` from exactly the records logged, so the
        same row can be recomputed from the log file.
    """
    config = config or EpisodeConfig()
    meta = dict(trial_meta or {})
    agent_name = str(meta.pop("agent", getattr(agent, "name", type(agent).__name__)))
    trial = int(meta.pop("trial", 0))
    seed = int(seed)
    head = {"agent": agent_name, "seed": seed, "trial": trial}

    t0 = time.perf_counter()
    lookahead = getattr(session, "try_candidate", None)
    if callable(getattr(agent, "bind", None)) and callable(lookahead):
        agent.bind(lookahead)  # privileged agents (the oracle) look ahead in this session
    session.reset(seed)
    agent.reset(seed)
    if decisions is not None:
        decisions.reset(seed)
    ep = _Episode(session, agent, config, log, head, decisions)
    ep.counts = _check_counts(session.counts())
    counts_start = dict(ep.counts)
    beyond_start = _start_beyond_line(session)
    pile_fp = _fingerprint(session, "pile_fingerprint")

    stop: str | None = "cleared" if ep.counts["on_table"] == 0 else None
    while stop is None:
        stop = ep.interaction()

    ep.emit({"kind": "episode_end", **head, "stop_reason": stop, "actions": ep.actions,
             "interactions": ep.step, "counts_start": counts_start, "start_beyond_line": beyond_start,
             "pile_fingerprint": pile_fp, "frame_fingerprint": ep.frame_fp, "counts": ep.counts,
             "action_cap": config.action_cap, "stall_limit": config.stall_limit, "meta": meta,
             "wall_s": time.perf_counter() - t0})
    return TrialResult(**trial_stats(ep.records))
