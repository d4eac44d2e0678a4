"""Table III rows from attempt logs, and the per-agent aggregates of Figs. 6-7.

Definitions (``reference/benchmarks.md``); percentages are 0-100:

* **actions**: attempts, planning failures included (as in the paper);
* **%GP / %GS / %PU / %PL**: share of actions that were grasp-principal, grasp-secondary,
  push, pull; **failures**: failed attempts; **%EF / %PF**: share of failures due to
  execution / planning;
* **grasp success**: successful grasps / grasp attempts, pooled over trials; grasp attempts
  include grasps that failed in planning (the paper's "attempted grasps");
  ``grasp_success_executed_pct`` also gives the rate over executed grasps only;
* **completion**: share of trials that cleared the table. With the runner's stall rule at
  its default (more than 10 consecutive failures stops the episode) this is also VPG's
  completion; ``completion_vpg_pct`` applies that rule to the logs whatever the runner did;
* **declutter rate**: objects in the bin / objects presented, pooled;
* **action efficiency**: objects in the bin / actions, pooled;
* **mean / std of actions** (Fig. 6): over cleared trials (the paper's "actions to clear"),
  and over all trials; std is the sample standard deviation (ddof = 1), ``None`` with fewer
  than two values.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from pile_task.types import EXECUTION_FAILURE, GRASPS, PLANNING_FAILURE, SUCCESS, objects_lost

__all__ = ["trial_stats", "summarize", "VPG_FAILURE_LIMIT"]

#: VPG's completion rule: a run fails once it has more than this many consecutive failures.
VPG_FAILURE_LIMIT = 10


def _pct(num: float, den: float) -> float | None:
    return None if den == 0 else 100.0 * float(num) / float(den)


def _one_trial(records: list[Mapping[str, Any]]) -> tuple[tuple, list, Mapping[str, Any] | None]:
    """``((agent, seed, trial), attempts, end record or None)`` of one trial's records.

    Raises
    ------
    ValueError
        If there is no record, more than one end record, a bad label or a mix of trials.
    """
    attempts = [r for r in records if r.get("kind", "attempt") == "attempt"]
    ends = [r for r in records if r.get("kind") == "episode_end"]
    if not attempts and not ends:
        raise ValueError("expected at least one attempt or episode_end record, got none")
    if len(ends) > 1:
        raise ValueError(f"expected at most one episode_end record, got {len(ends)}")
    for i, r in enumerate(attempts + ends):
        a, sd, t = r.get("agent"), r.get("seed"), r.get("trial")
        if not isinstance(a, str) or isinstance(sd, bool) or not isinstance(sd, int) \
                or isinstance(t, bool) or not isinstance(t, int):
            raise ValueError(f"expected records with a str agent and int seed and trial, got "
                             f"agent {a!r}, seed {sd!r}, trial {t!r} in record {i}")
    labels = {(r["agent"], r["seed"], r["trial"]) for r in attempts + ends}
    if len(labels) != 1:
        raise ValueError(f"expected the records of one trial, got (agent, seed, trial) {labels}")
    return labels.pop(), attempts, (ends[0] if ends else None)


def _count_attempts(attempts: list[Mapping[str, Any]]) -> dict:
    """Attempts per action, failures per kind, grasp counts and the longest failure run.

    Raises
    ------
    ValueError
        If an attempt lacks its action or status, or names an unknown one.
    """
    n = {a: 0 for a in ("grasp_p", "grasp_s", "push", "pull")}
    n_ef = n_pf = grasp_attempts = grasp_executed = grasp_successes = 0
    run = max_run = 0
    for i, r in enumerate(attempts):
        try:
            action, status = r["action"], r["outcome"]["status"]
        except (KeyError, TypeError):
            raise ValueError(
                f"expected attempt records with 'action' and 'outcome.status', record {i}: "
                f"{dict(r)}") from None
        if action not in n:
            raise ValueError(f"unknown action {action!r} in attempt record {i}")
        n[action] += 1
        if status == EXECUTION_FAILURE:
            n_ef += 1
        elif status == PLANNING_FAILURE:
            n_pf += 1
        elif status != SUCCESS:
            raise ValueError(f"unknown outcome status {status!r} in attempt record {i}")
        run = 0 if status == SUCCESS else run + 1
        max_run = max(max_run, run)
        if action in GRASPS:
            grasp_attempts += 1
            grasp_executed += status != PLANNING_FAILURE
            grasp_successes += status == SUCCESS
    return {"n": n, "n_ef": n_ef, "n_pf": n_pf, "grasp_attempts": grasp_attempts,
            "grasp_executed": grasp_executed, "grasp_successes": grasp_successes, "max_run": max_run}


def _ending(attempts: list[Mapping[str, Any]], end: Mapping[str, Any] | None) -> tuple[Mapping, str, float, int]:
    """``(final counts, stop reason, wall time, interactions)``: from the end record, or
    reconstructed from the attempts of a trial that has none."""
    if end is not None:
        return (end["counts"], str(end["stop_reason"]), float(end["wall_s"]),
                int(end.get("interactions", 0)))
    return (attempts[-1]["counts"], "incomplete",
            float(sum(float(r.get("wall_s", 0.0)) for r in attempts)),
            len({r.get("step") for r in attempts}))


def trial_stats(records: Iterable[Mapping[str, Any]]) -> dict:
    """The Table III row (a :class:`~eval.episode.TrialResult` dict) of one trial's log.

    Parameters
    ----------
    records : iterable of dict
        The trial's log records in order: ``"attempt"`` records (a record without ``kind``
        counts as one) and, for a finished trial, its ``"episode_end"`` record, which gives
        the stop reason, final counts and wall time. Without it the final counts are those
        of the last attempt, ``stop_reason`` is ``"incomplete"`` and the wall time is the
        sum of the attempts'. Other kinds are ignored.

    Returns
    -------
    dict
        The fields of :class:`~eval.episode.TrialResult`.

    Raises
    ------
    ValueError
        If there is no record, the records mix trials, or an attempt lacks a field.
    """
    (agent, seed, trial), attempts, end = _one_trial(list(records))
    c = _count_attempts(attempts)
    n, n_ef, n_pf = c["n"], c["n_ef"], c["n_pf"]
    actions = len(attempts)
    failures = n_ef + n_pf
    counts, stop_reason, wall_s, interactions = _ending(attempts, end)

    return {
        "agent": str(agent),
        "seed": int(seed),
        "trial": int(trial),
        "actions": actions,
        "n_grasp_p": n["grasp_p"],
        "n_grasp_s": n["grasp_s"],
        "n_push": n["push"],
        "n_pull": n["pull"],
        "pct_GP": _pct(n["grasp_p"], actions),
        "pct_GS": _pct(n["grasp_s"], actions),
        "pct_PU": _pct(n["push"], actions),
        "pct_PL": _pct(n["pull"], actions),
        "failures": failures,
        "n_execution_failures": n_ef,
        "n_planning_failures": n_pf,
        "pct_EF": _pct(n_ef, failures),
        "pct_PF": _pct(n_pf, failures),
        "grasp_attempts": c["grasp_attempts"],
        "grasp_executed": int(c["grasp_executed"]),
        "grasp_successes": int(c["grasp_successes"]),
        "max_consecutive_failures": c["max_run"],
        "cleared": int(counts["on_table"]) == 0,
        "objects_in_bin": int(counts["in_bin"]),
        "objects_dropped": objects_lost(counts),
        "objects_on_table": int(counts["on_table"]),
        "objects_total": int(counts["total"]),
        "interactions": interactions,
        "stop_reason": stop_reason,
        "wall_s": wall_s,
        # written by the runner since pile layouts exist; older logs have none
        "start_beyond_line": None if end is None or end.get("start_beyond_line") is None
        else int(end["start_beyond_line"]),
        # what depends on the machine: the settled pile and the first depth frame
        "pile_fingerprint": None if end is None else end.get("pile_fingerprint"),
        "frame_fingerprint": None if end is None else end.get("frame_fingerprint"),
        "objects_out_of_workspace": None if "out_of_workspace" not in counts else int(counts["out_of_workspace"]),
    }


def _mean_std(values: Sequence[float]) -> tuple[float | None, float | None]:
    if not values:
        return None, None
    arr = np.asarray(values, dtype=float)
    return float(arr.mean()), (float(arr.std(ddof=1)) if arr.size >= 2 else None)


def _mean_defined(values: Iterable[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def summarize(trials: Iterable[Mapping[str, Any]]) -> dict:
    """Per-agent aggregates of trial rows (see the module docstring for definitions).

    Parameters
    ----------
    trials : iterable of dict
        :class:`~eval.episode.TrialResult` dicts, any agents, any order.

    Returns
    -------
    dict
        ``{agent: stats}`` in order of each agent's first trial. ``stats`` holds
        ``n_trials``, ``n_cleared``, ``completion_pct``, ``completion_vpg_pct``,
        ``actions_mean`` / ``actions_std`` (cleared trials), ``actions_mean_all`` /
        ``actions_std_all`` (all trials), ``actions_total``, ``grasp_attempts``,
        ``grasp_executed``, ``grasp_successes``, ``grasp_success_pct``,
        ``grasp_success_executed_pct``, ``objects_in_bin``, ``objects_dropped``,
        ``objects_presented``, ``declutter_pct``, ``action_efficiency_pct``, ``failures``,
        ``execution_failures``, ``planning_failures``, ``ef_pct``, ``pf_pct`` (shares of all
        failures), the mean Table III percentages ``mean_pct_GP`` ... ``mean_pct_PF`` (over
        trials where defined), ``stop_reasons`` (count per reason) and ``wall_s_mean``.
    """
    by_agent: dict[str, list[Mapping[str, Any]]] = {}
    for t in trials:
        by_agent.setdefault(str(t["agent"]), []).append(t)

    out: dict[str, dict] = {}
    for agent, rows in by_agent.items():
        cleared = [r for r in rows if r["cleared"]]
        vpg = [r for r in cleared if int(r["max_consecutive_failures"]) <= VPG_FAILURE_LIMIT]
        mean_c, std_c = _mean_std([float(r["actions"]) for r in cleared])
        mean_a, std_a = _mean_std([float(r["actions"]) for r in rows])
        actions = sum(int(r["actions"]) for r in rows)
        g_att = sum(int(r["grasp_attempts"]) for r in rows)
        g_exe = sum(int(r["grasp_executed"]) for r in rows)
        g_ok = sum(int(r["grasp_successes"]) for r in rows)
        in_bin = sum(int(r["objects_in_bin"]) for r in rows)
        total = sum(int(r["objects_total"]) for r in rows)
        ef = sum(int(r["n_execution_failures"]) for r in rows)
        pf = sum(int(r["n_planning_failures"]) for r in rows)
        reasons: dict[str, int] = {}
        for r in rows:
            reasons[str(r["stop_reason"])] = reasons.get(str(r["stop_reason"]), 0) + 1
        stats = {
            "n_trials": len(rows),
            "n_cleared": len(cleared),
            "completion_pct": _pct(len(cleared), len(rows)),
            "completion_vpg_pct": _pct(len(vpg), len(rows)),
            "actions_mean": mean_c,
            "actions_std": std_c,
            "actions_mean_all": mean_a,
            "actions_std_all": std_a,
            "actions_total": actions,
            "grasp_attempts": g_att,
            "grasp_executed": g_exe,
            "grasp_successes": g_ok,
            "grasp_success_pct": _pct(g_ok, g_att),
            "grasp_success_executed_pct": _pct(g_ok, g_exe),
            "objects_in_bin": in_bin,
            "objects_dropped": sum(int(r["objects_dropped"]) for r in rows),
            "objects_presented": total,
            "declutter_pct": _pct(in_bin, total),
            "action_efficiency_pct": _pct(in_bin, actions),
            "failures": ef + pf,
            "execution_failures": ef,
            "planning_failures": pf,
            "ef_pct": _pct(ef, ef + pf),
            "pf_pct": _pct(pf, ef + pf),
        }
        for col in ("pct_GP", "pct_GS", "pct_PU", "pct_PL", "pct_EF", "pct_PF"):
            stats[f"mean_{col}"] = _mean_defined(r[col] for r in rows)
        stats["stop_reasons"] = reasons
        stats["wall_s_mean"] = float(np.mean([float(r["wall_s"]) for r in rows]))
        out[agent] = stats
    return out
