"""Table III rows from a hand-built attempt log, and per-agent aggregates, by hand."""

from __future__ import annotations

import math

import pytest

from eval.episode import TrialResult
from eval.stats import summarize, trial_stats

S, EF, PF = "success", "execution_failure", "planning_failure"

#: (step, action, status, in_bin, on_floor) of a 4-object trial; on_table = 4 - bin - floor.
SCRIPT = [
    (0, "grasp_s", PF, 0, 0),
    (0, "grasp_p", EF, 0, 0),
    (1, "push", S, 0, 0),
    (2, "grasp_s", S, 1, 0),
    (3, "pull", PF, 1, 0),
    (3, "pull", S, 1, 0),
    (4, "grasp_p", EF, 1, 1),  # dropped to the floor
    (5, "grasp_p", PF, 1, 1),
    (5, "grasp_s", S, 2, 1),
    (6, "grasp_s", S, 3, 1),
]


def make_log(with_end: bool = True) -> list[dict]:
    recs = []
    for i, (step, action, status, in_bin, floor) in enumerate(SCRIPT):
        recs.append({
            "kind": "attempt", "agent": "x", "seed": 7, "trial": 2, "step": step,
            "action": action, "outcome": {"status": status, "action": action},
            "counts": {"in_bin": in_bin, "on_floor": floor, "on_table": 4 - in_bin - floor,
                       "total": 4},
            "wall_s": 0.5 + i,
        })
    if with_end:
        recs.append({
            "kind": "episode_end", "agent": "x", "seed": 7, "trial": 2,
            "stop_reason": "cleared", "interactions": 7, "wall_s": 12.5,
            "counts": {"in_bin": 3, "on_floor": 1, "on_table": 0, "total": 4},
        })
    return recs


def test_trial_stats_hand_computed() -> None:
    row = trial_stats(make_log())
    expected = {
        "agent": "x", "seed": 7, "trial": 2, "actions": 10,
        "n_grasp_p": 3, "n_grasp_s": 4, "n_push": 1, "n_pull": 2,
        "pct_GP": 30.0, "pct_GS": 40.0, "pct_PU": 10.0, "pct_PL": 20.0,
        "failures": 5, "n_execution_failures": 2, "n_planning_failures": 3,
        "pct_EF": 40.0, "pct_PF": 60.0,
        "grasp_attempts": 7, "grasp_executed": 5, "grasp_successes": 3,
        "max_consecutive_failures": 2, "cleared": True,
        "objects_in_bin": 3, "objects_dropped": 1, "objects_on_table": 0, "objects_total": 4,
        "interactions": 7, "stop_reason": "cleared", "wall_s": 12.5,
        "start_beyond_line": None,  # an end record written before the field existed
        "pile_fingerprint": None, "frame_fingerprint": None,  # the same
        "objects_out_of_workspace": None,  # counts without it: a workspace with no outer bound
    }
    assert row == pytest.approx(expected)
    # the row is exactly a TrialResult
    assert TrialResult.from_dict(row).to_dict() == row


def test_objects_beyond_the_workspace_count_as_dropped_and_the_pile_as_cleared() -> None:
    recs = make_log()
    recs[-1]["counts"] = {"in_bin": 2, "on_floor": 1, "out_of_workspace": 1, "on_table": 0, "total": 4}
    row = trial_stats(recs)
    assert (row["cleared"], row["objects_in_bin"], row["objects_dropped"], row["objects_out_of_workspace"]) \
        == (True, 2, 2, 1)


def test_trial_stats_start_beyond_line_from_the_end_record() -> None:
    recs = make_log()
    recs[-1]["start_beyond_line"] = 2
    assert trial_stats(recs)["start_beyond_line"] == 2
    assert trial_stats(recs[:-1])["start_beyond_line"] is None  # no end record


def test_trial_stats_without_end_record() -> None:
    recs = make_log(with_end=False)[:7]  # killed after the 7th attempt
    row = trial_stats(recs)
    assert row["stop_reason"] == "incomplete"
    assert row["actions"] == 7
    assert row["cleared"] is False
    assert (row["objects_in_bin"], row["objects_dropped"], row["objects_on_table"]) == (1, 1, 2)
    assert row["wall_s"] == pytest.approx(sum(0.5 + i for i in range(7)))
    assert row["interactions"] == 5  # steps 0..4


def test_trial_stats_undefined_percentages_are_none() -> None:
    end = {"kind": "episode_end", "agent": "x", "seed": 0, "trial": 0, "stop_reason": "cleared",
           "wall_s": 0.0, "counts": {"in_bin": 0, "on_floor": 0, "on_table": 0, "total": 0}}
    row = trial_stats([end])
    assert row["actions"] == 0 and row["pct_GP"] is None and row["pct_EF"] is None
    ok = make_log()[2:4] + [dict(make_log()[-1])]  # two successes, no failure
    row = trial_stats(ok)
    assert row["failures"] == 0 and row["pct_EF"] is None and row["pct_PF"] is None
    assert row["pct_PU"] == 50.0


def test_trial_stats_errors() -> None:
    with pytest.raises(ValueError, match="at least one"):
        trial_stats([])
    mixed = make_log()
    mixed[3] = dict(mixed[3], trial=5)
    with pytest.raises(ValueError, match="one trial"):
        trial_stats(mixed)
    bad = make_log()
    bad[0] = dict(bad[0], action="wave")
    with pytest.raises(ValueError, match="wave"):
        trial_stats(bad)
    bad = make_log()
    bad[0] = dict(bad[0], outcome={"status": "maybe"})
    with pytest.raises(ValueError, match="maybe"):
        trial_stats(bad)


def _row(agent, trial, actions, cleared, g_att, g_ok, in_bin, ef, pf, max_cf, wall):
    return {
        "agent": agent, "trial": trial, "seed": trial, "actions": actions, "cleared": cleared,
        "grasp_attempts": g_att, "grasp_executed": g_att, "grasp_successes": g_ok,
        "objects_in_bin": in_bin, "objects_total": 4, "objects_dropped": 4 - in_bin
        if cleared else 0, "n_execution_failures": ef, "n_planning_failures": pf,
        "max_consecutive_failures": max_cf, "wall_s": wall,
        "pct_GP": 10.0 * (trial + 1), "pct_GS": None, "pct_PU": 0.0, "pct_PL": 0.0,
        "pct_EF": 100.0 * ef / (ef + pf), "pct_PF": 100.0 * pf / (ef + pf),
        "stop_reason": "cleared" if cleared else "action_cap",
    }


def test_summarize_hand_computed() -> None:
    trials = [
        _row("A", 0, 10, True, 7, 3, 3, 2, 3, 2, 12.5),
        _row("B", 0, 5, True, 4, 4, 4, 0, 1, 1, 1.0),
        _row("A", 1, 20, True, 10, 4, 4, 6, 2, 11, 7.5),
        _row("A", 2, 50, False, 13, 1, 1, 30, 10, 5, 20.0),
    ]
    s = summarize(trials)
    assert list(s) == ["A", "B"]
    a = s["A"]
    assert a["n_trials"] == 3 and a["n_cleared"] == 2
    assert a["completion_pct"] == pytest.approx(200 / 3)
    assert a["completion_vpg_pct"] == pytest.approx(100 / 3)  # trial 1 had 11 failures in a row
    assert a["actions_mean"] == pytest.approx(15.0)
    assert a["actions_std"] == pytest.approx(math.sqrt(50.0))  # sample std of 10, 20
    assert a["actions_mean_all"] == pytest.approx(80 / 3)
    assert a["actions_std_all"] == pytest.approx(math.sqrt(1300 / 3))
    assert a["actions_total"] == 80
    assert (a["grasp_attempts"], a["grasp_successes"]) == (30, 8)
    assert a["grasp_success_pct"] == pytest.approx(800 / 30)
    assert a["objects_in_bin"] == 8 and a["objects_presented"] == 12
    assert a["declutter_pct"] == pytest.approx(800 / 12)
    assert a["action_efficiency_pct"] == pytest.approx(10.0)
    assert (a["failures"], a["execution_failures"], a["planning_failures"]) == (53, 38, 15)
    assert a["ef_pct"] == pytest.approx(3800 / 53)
    assert a["pf_pct"] == pytest.approx(1500 / 53)
    assert a["mean_pct_GP"] == pytest.approx(20.0)
    assert a["mean_pct_GS"] is None
    assert a["stop_reasons"] == {"cleared": 2, "action_cap": 1}
    assert a["wall_s_mean"] == pytest.approx(40 / 3)
    b = s["B"]
    assert b["actions_mean"] == 5.0 and b["actions_std"] is None  # one value: no sample std
    assert b["grasp_success_pct"] == 100.0 and b["ef_pct"] == 0.0


def test_summarize_never_cleared() -> None:
    s = summarize([_row("R", t, 50, False, 20, 1, 1, 40, 9, 6, 1.0) for t in range(2)])
    r = s["R"]
    assert r["actions_mean"] is None and r["actions_std"] is None
    assert r["completion_pct"] == 0.0
    assert r["actions_mean_all"] == 50.0 and r["actions_std_all"] == 0.0
    assert r["declutter_pct"] == pytest.approx(25.0)
