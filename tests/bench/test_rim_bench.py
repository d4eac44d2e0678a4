"""bench/rim_bench.py: which trials count, the table, and one real trial per height."""

import importlib.util
import sys
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    "rim_bench", Path(__file__).resolve().parents[2] / "bench" / "rim_bench.py")
bench = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = bench  # (its dataclass looks its module up there)
_SPEC.loader.exec_module(bench)


def _rec(h, kind, r, ok=("pull",), status="ok"):
    return {"height_m": h, "kind": kind, "start_r_m": r, "status": status,
            "actions": {a: {"status": "success" if a in ok else "execution_failure"} for a in bench.ACTIONS}}


def test_unknown_kinds_are_refused(tmp_path):
    with pytest.raises(ValueError, match="expected kinds among .*'block'.*got \\['cup'\\]"):
        bench.main(bench.RimBenchArgs(only=("cup",), out=str(tmp_path / "r.json")))


def test_only_objects_resting_at_the_rim_count():
    assert bench.at_rim(_rec(0.04, "ball", 0.90))
    assert not bench.at_rim(_rec(0.04, "ball", 0.85))   # short of it
    assert not bench.at_rim(_rec(0.04, "ball", 0.95))   # over it
    assert not bench.at_rim(_rec(0.04, "ball", 0.90, status="no_facet"))


def test_the_table_counts_successes_per_height_and_says_what_did_not_count():
    recs = [_rec(0.04, "ball", 0.90, ok=()), _rec(0.04, "ball", 0.89, ok=("pull", "grasp_s")),
            _rec(0.02, "ball", 0.90, ok=("pull", "grasp_p", "grasp_s")), _rec(0.02, "ball", 0.97),
            _rec(0.02, "rock", 0.70)]
    md = bench.table(recs, (0.04, 0.02))
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[3:-1]] for line in md.splitlines()
            if line.startswith("| ") and "object" not in line}
    # columns: pull 4, pull 2, grasp_p 4, grasp_p 2, grasp_s 4, grasp_s 2
    assert rows["ball"] == ["1/2", "1/1", "0/2", "1/1", "1/2", "1/1"]
    assert rows["rock"] == ["0/0"] * 6
    assert "At 2 cm, 2 trial(s) did not count: 1 over the rim or off the table, 1 short" in md


@pytest.mark.slow
def test_one_trial_runs_each_action_at_each_height(tmp_path):
    res = bench.main(bench.RimBenchArgs(heights_m=(0.04, 0.02), trials=1, only=("block",),
                                        out=str(tmp_path / "r.json")))
    recs = res["records"]
    assert len(recs) == 2
    assert {r["height_m"] for r in recs} == {0.04, 0.02}
    for r in recs:
        assert r["status"] != "ok" or set(r["actions"]) == set(bench.ACTIONS)
    assert (tmp_path / "r.json").stat().st_size > 100
