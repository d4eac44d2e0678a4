"""eval.grasp_report on hand-made attempt logs: shares, kinds, objects, bad folders."""

from __future__ import annotations

import json

import pytest

from eval.grasp_report import GraspReportArgs, breakdown_markdown, grasp_breakdown, main


def _att(agent, action, status, zone, target=0, failure="", dev=0.0):
    return {"kind": "attempt", "agent": agent, "action": action, "in_graspable_zone": zone,
            "outcome": {"status": status, "failure": failure, "target": target, "launch_deviation_deg": dev}}


def _trial(trial, actions=6):
    return json.dumps({"agent": "svm", "seed": trial, "trial": trial, "actions": actions, "cleared": True,
                       "objects_in_bin": 1, "objects_total": 10, "grasp_attempts": 4, "grasp_successes": 1}) + "\n"


RECORDS = [
    _att("svm", "grasp_s", "success", True, 0),
    _att("svm", "grasp_p", "planning_failure", True, 1, "planning"),
    _att("svm", "grasp_p", "planning_failure", False, 1, "planning"),
    _att("svm", "grasp_s", "execution_failure", True, 1, "slipped_on_lift", dev=15.0),
    _att("svm", "push", "success", True, 1),  # not a grasp
    {"kind": "episode_end", "agent": "svm"},
    _att("heuristic", "grasp_s", "success", True, 2),
]


def test_breakdown_shares_kinds_and_objects():
    b = grasp_breakdown(RECORDS, ["block", "stick", "ball"])
    s = b["svm"]
    assert s["attempts"] == 4 and s["in_zone"] == 3 and s["pf_in_zone"] == 1
    assert s["pf_in_zone_pct"] == pytest.approx(100 / 3)
    assert s["executed"] == 2 and s["successes"] == 1
    assert s["executed_success_pct"] == 50.0 and s["attempted_success_pct"] == 25.0
    assert s["failures"] == {"planning": 2, "slipped_on_lift": 1}
    assert s["objects"] == {"block": {"executed": 1, "successes": 1}, "stick": {"executed": 1, "successes": 0}}
    assert s["deviated_share_pct"] == 50.0
    assert b["heuristic"]["objects"] == {"ball": {"executed": 1, "successes": 1}}
    md = breakdown_markdown(b)
    assert "| svm | 4 | 1/3 (33 %) | 1/2 (50 %) | 1/4 (25 %) | 50 % | planning 2, slipped_on_lift 1 |" in md
    assert "| heuristic | 1/1 | - | - |" in md and "| svm | - | 1/1 | 0/1 |" in md


def test_missing_deviations_are_unknown_and_bad_records_are_named():
    """Logs from before the deviation was recorded printed "0 %" deviated; a missing outcome
    or a null target raised a bare KeyError or TypeError."""
    old = [{k: v for k, v in r.items()} for r in RECORDS]
    for r in old:
        if "outcome" in r:
            r["outcome"] = {k: v for k, v in r["outcome"].items() if k != "launch_deviation_deg"}
    assert grasp_breakdown(old)["svm"]["deviated_share_pct"] is None
    null_target = _att("svm", "grasp_s", "success", True, None)
    assert grasp_breakdown([null_target])["svm"]["objects"] == {"none": {"executed": 1, "successes": 1}}
    for bad in ({"kind": "attempt", "agent": "svm", "action": "grasp_s"},
                {**_att("svm", "grasp_s", "success", True), "agent": None}):
        with pytest.raises(ValueError, match="attempt record 1: expected an agent and an outcome"):
            grasp_breakdown([bad])


def test_main_reads_a_run_folder_and_refuses_others(tmp_path):
    with pytest.raises(FileNotFoundError, match="attempts"):
        main(GraspReportArgs(tmp_path))
    (tmp_path / "attempts").mkdir()
    (tmp_path / "attempts" / "svm-000.jsonl").write_text("".join(json.dumps(r) + "\n" for r in RECORDS))
    with pytest.raises(FileNotFoundError, match="trials.jsonl"):
        main(GraspReportArgs(tmp_path))
    (tmp_path / "trials.jsonl").write_text(_trial(0))
    alone = main(GraspReportArgs(tmp_path))
    # a log another run left in the folder is not one of this run's units
    (tmp_path / "attempts" / "svm-007.jsonl").write_text("".join(json.dumps(r) + "\n" for r in RECORDS))
    out = main(GraspReportArgs(tmp_path))
    assert (tmp_path / "grasps.md").read_text().startswith("| agent |")
    assert json.loads((tmp_path / "grasps.json").read_text())["svm"]["attempts"] == 4
    assert out["breakdown"] == alone["breakdown"]
    (tmp_path / "trials.jsonl").write_text(_trial(1))
    with pytest.raises(FileNotFoundError, match="attempt log of every trial"):
        main(GraspReportArgs(tmp_path))


def test_main_refuses_a_malformed_trial_and_a_log_that_does_not_match_it(tmp_path):
    (tmp_path / "attempts").mkdir()
    log = tmp_path / "attempts" / "svm-000.jsonl"
    log.write_text("".join(json.dumps(r) + "\n" for r in RECORDS))
    for bad, match in ((json.dumps({"agent": "svm", "seed": 0, "actions": 6}), "has no 'cleared'"),
                       (_trial(0).replace('"trial": 0', '"trial": "x"'), "trial a non-negative integer")):
        (tmp_path / "trials.jsonl").write_text(bad + "\n")
        with pytest.raises(ValueError, match=match):
            main(GraspReportArgs(tmp_path))
    (tmp_path / "trials.jsonl").write_text(_trial(0))
    main(GraspReportArgs(tmp_path))
    log.write_text("")  # emptied: its grasps would silently drop out of the report
    with pytest.raises(ValueError, match="expected 6 attempt records .* got 0"):
        main(GraspReportArgs(tmp_path))
