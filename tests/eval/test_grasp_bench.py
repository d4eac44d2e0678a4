"""The grasp bench (eval.grasp_bench): the facet rule, groups, summary and report on fake
records, bad arguments, and one slow real run (a stick and a plate, 3 seeded poses each)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from eval.grasp_bench import (
    GraspBenchArgs,
    bench_markdown,
    choose_bench_facet,
    main,
    object_groups,
    summarize_bench,
)
from pile_task.types import Facet, Frame


class _Spec:
    def __init__(self, name):
        self.name = name


def test_groups_merge_objects_of_one_kind():
    specs = [_Spec(n) for n in ("block_0", "rock_6", "rock_7", "my_mug_0")]
    assert object_groups(specs) == {"block": [0], "rock": [1, 2], "my_mug": [3]}


def test_a_tier_sized_set_groups_each_kind_s_objects():
    from pile_task.objects import load_object_set

    # the unseen-kinds tier's 10 objects: two rings, books, wedges and cones, one dumbbell, one tube
    groups = object_groups(load_object_set("unseen", seed=0, num_objects=10))
    assert groups["ring"] == [0, 6] and groups["cone"] == [3, 9] and groups["tube"] == [5]


def _facet(mask, normal):
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    return Facet(mask=mask, points_world=np.zeros((0, 3)), cog=np.zeros(3),
                 axes=np.array([[1.0, 0, 0], [0, 1.0, 0]]), lengths=np.array([0.05, 0.03]), normal=n, frame_id=0)


def test_facet_rule_prefers_the_largest_upward_facet_on_the_object():
    ids = np.full((10, 10), -1, np.int32)
    ids[:, :6] = 3  # the object
    frame = Frame(rgb=np.zeros((10, 10, 3), np.uint8), depth_m=np.ones((10, 10), np.float32), K=np.eye(3),
                  cam2world=np.eye(4), object_ids=ids)
    m_side = np.zeros((10, 10), bool)
    m_side[:, :4] = True  # 40 px, steep
    m_top = np.zeros((10, 10), bool)
    m_top[:3, 4:6] = True  # 6 px, facing up within 45 deg
    m_other = np.zeros((10, 10), bool)
    m_other[:, 6:] = True  # another object's pixels
    side, top, other = _facet(m_side, (1, 0, 0.3)), _facet(m_top, (0.3, 0, 1)), _facet(m_other, (0, 0, 1))
    assert choose_bench_facet([side, top, other], frame, 3) is top
    assert choose_bench_facet([side, other], frame, 3) is side  # no upward facet: the largest
    assert choose_bench_facet([other], frame, 3) is None
    assert math.isclose(float(top.normal[2]), 1 / math.sqrt(1.09))


def _rec(group, trial, p, s, status="ok"):
    g = {}
    if status == "ok":
        g = {"grasp_p": {"status": "success" if p is True else "execution_failure", "failure": "" if p is True else p},
             "grasp_s": {"status": "success" if s is True else "planning_failure", "failure": "" if s is True else s}}
    return {"group": group, "trial": trial, "status": status, "grasps": g}


def test_summary_counts_the_better_grasp_and_failure_kinds():
    recs = [_rec("stick", 0, "slipped_on_lift", True), _rec("stick", 1, True, "planning"),
            _rec("stick", 2, "no_contact", "planning"), _rec("stick", 3, None, None, status="no_facet"),
            _rec("ball", 0, True, True)]
    s = summarize_bench(recs, ("grasp_p", "grasp_s"))
    st = s["stick"]
    assert st["trials"] == 4 and st["success"] == {"grasp_p": 1, "grasp_s": 1} and st["better"] == 2
    assert st["better_rate"] == 0.5 and st["no_facet"] == 1
    assert st["failures"]["grasp_p"] == {"no_contact": 1, "no_facet": 1, "slipped_on_lift": 1}
    assert st["failures"]["grasp_s"] == {"no_facet": 1, "planning": 2}
    md = bench_markdown(s, ("grasp_p", "grasp_s"))
    assert "| stick | 4 | 1/4 (25 %) | 1/4 (25 %) | 2/4 (50 %) |" in md
    assert "| **all** | 5 |" in md and "3/5 (60 %)" in md


def test_bad_arguments_fail_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="trials"):
        main(GraspBenchArgs(trials=0, out=str(tmp_path)))
    with pytest.raises(ValueError, match="grasps"):
        main(GraspBenchArgs(grasps=("push",), out=str(tmp_path)))
    with pytest.raises(ValueError, match="groups"):
        main(GraspBenchArgs(only=("teapot",), out=str(tmp_path)))
    with pytest.raises(FileNotFoundError):
        main(GraspBenchArgs(objects=str(tmp_path / "nope"), out=str(tmp_path)))
    for n in (0, 256):
        with pytest.raises(ValueError, match="solver_iterations"):
            main(GraspBenchArgs(solver_iterations=n, out=str(tmp_path)))
    for co in (0.0, -0.01, 0.5, float("nan")):
        with pytest.raises(ValueError, match="contact_offset_m"):
            main(GraspBenchArgs(contact_offset_m=co, out=str(tmp_path)))
    with pytest.raises(ValueError, match="seed a non-negative integer"):
        main(GraspBenchArgs(seed=-1, out=str(tmp_path)))
    for n in (0, 2.5, True):
        with pytest.raises(ValueError, match="num_objects a positive integer"):
            main(GraspBenchArgs(num_objects=n, out=str(tmp_path)))
    (tmp_path / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match="corrupt bench config"):
        main(GraspBenchArgs(trials=1, out=str(tmp_path)))


@pytest.mark.slow
def test_a_stick_and_a_plate_are_grasped_in_two_of_three_seeded_poses(tmp_path):
    out = tmp_path / "bench"
    args = GraspBenchArgs(trials=3, seed=7, only=("stick", "plate"), out=str(out))
    res = main(args)
    for group in ("stick", "plate"):
        row = res["summary"][group]
        assert row["trials"] == 3
        assert row["better"] >= 2, (group, row)
    lines = (out / "trials.jsonl").read_text().splitlines()
    assert len(lines) == 6 and all(json.loads(x)["grasps"] or json.loads(x)["status"] != "ok" for x in lines)
    assert (out / "grasp_bench.md").read_text().count("| stick |") == 1
    # a second run resumes: nothing is run again, the same summary comes back
    again = main(args)
    assert again["summary"] == res["summary"]
    assert len((out / "trials.jsonl").read_text().splitlines()) == 6
    # other settings in the same folder are refused
    with pytest.raises(ValueError, match="other settings"):
        main(GraspBenchArgs(trials=3, seed=8, only=("stick", "plate"), out=str(out)))
    # and so is a folder from before the robot model was recorded (the 28-link robot)
    cfg = json.loads((out / "config.json").read_text())
    del cfg["robot_model"]
    (out / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ValueError, match="other settings.*robot_model"):
        main(args)


def test_a_failed_unit_keeps_the_others_and_is_named(tmp_path, monkeypatch):
    """With a pool, one failed unit threw away every finished one (the executor's exit
    waited for them, then the first error propagated); now the others are written and the
    failed unit is named."""
    import eval.grasp_bench as gb

    class FakeRunner:
        closed = 0

        def __init__(self, args):
            pass

        def run(self, group, g, obj, trial):
            if trial == 1:
                raise RuntimeError("the arm fell off")
            return {"group": group, "trial": trial, "object": obj, "status": "no_facet", "grasps": {}}

        def close(self):
            FakeRunner.closed += 1

    monkeypatch.setattr(gb, "BenchRunner", FakeRunner)
    with pytest.raises(RuntimeError,
                       match=r"1 grasp-bench unit\(s\) failed.*block trial 1: RuntimeError: the arm fell off"):
        main(GraspBenchArgs(trials=3, only=("block",), out=str(tmp_path)))
    lines = [json.loads(line) for line in (tmp_path / "trials.jsonl").read_text().splitlines()]
    assert sorted(r["trial"] for r in lines) == [0, 2] and FakeRunner.closed == 1
