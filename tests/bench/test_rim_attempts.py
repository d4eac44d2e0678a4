"""bench/rim_attempts.py: attempts by band near the rims, and where uncleared piles ended."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    "rim_attempts", Path(__file__).resolve().parents[2] / "bench" / "rim_attempts.py")
study = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = study
_SPEC.loader.exec_module(study)


def _attempt(trial, action, d, status):
    feats = [0.0] * 41
    feats[2] = d
    return {"kind": "attempt", "agent": "svm", "trial": trial, "action": action, "features": feats,
            "outcome": {"status": status}}


def _run(folder: Path, piles):
    (folder / "attempts").mkdir(parents=True)
    with open(folder / "trials.jsonl", "w") as f:
        for trial, (cleared, attempts) in enumerate(piles):
            f.write(json.dumps({"agent": "svm", "trial": trial, "seed": trial, "cleared": cleared}) + "\n")
            with open(folder / "attempts" / f"svm-{trial:03d}.jsonl", "w") as g:
                for a in attempts:
                    g.write(json.dumps(_attempt(trial, *a)) + "\n")
    return str(folder)


def test_bands_and_endings(tmp_path):
    assert [study.band(d) for d in (1.02, 0.94, 0.90, 0.875, 0.6, 0.30)] == [
        "beyond", "beyond", "outer", "outer", "mid", "inner"]
    run = _run(tmp_path / "r", [
        (True, [("grasp_s", 0.6, "success"), ("grasp_s", 0.9, "execution_failure")]),
        (False, [("pull", 0.9, "execution_failure")] * 5),                       # stalled at the outer rim
        (False, [("grasp_p", 0.3, "execution_failure"), ("pull", 0.91, "execution_failure")]),  # both rims
        (False, [("grasp_p", 0.6, "execution_failure"), ("push", 0.6, "planning_failure")]),    # elsewhere
        (False, [("pull", 1.01, "execution_failure"), ("grasp_p", 0.9, "execution_failure")]),  # over the rim
    ])
    res = study.main(study.RimAttemptsArgs(runs=(run,)))
    assert res["counts"]["grasp_s/mid"] == [1, 1] and res["counts"]["grasp_s/outer"] == [1, 0]
    assert res["counts"]["pull/outer"] == [6, 0] and "push/mid" not in res["counts"]  # planning failures left out
    assert res["endings"] == {"outer": 1, "both": 1, "other": 1, "beyond": 1}
    assert "| pull | 1, 0 % | 6, 0 % | 0 | 0 |" in res["markdown"]


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(ValueError, match="at least one run folder"):
        study.main(study.RimAttemptsArgs(runs=()))
    with pytest.raises(FileNotFoundError, match="no trials.jsonl"):
        study.main(study.RimAttemptsArgs(runs=(str(tmp_path),)))


def test_objects_lost_per_action(tmp_path):
    run = _run(tmp_path / "r", [(True, [("grasp_s", 0.6, "success"), ("pull", 0.9, "execution_failure"),
                                        ("grasp_p", 0.8, "execution_failure"), ("grasp_p", 0.5, "success")])])
    log = tmp_path / "r" / "attempts" / "svm-000.jsonl"
    recs = [json.loads(line) for line in log.read_text().splitlines()]
    counts = [{"on_floor": 0, "out_of_workspace": 0}, {"on_floor": 1, "out_of_workspace": 0},
              {"on_floor": 1, "out_of_workspace": 2}, {"on_floor": 1}]  # the last without the key
    log.write_text("".join(json.dumps({**r, "counts": c}) + "\n" for r, c in zip(recs, counts, strict=True)))
    res = study.main(study.RimAttemptsArgs(runs=(run,)))
    assert res["lost"] == {"grasp_s": [1, 0, 0], "pull": [1, 1, 0], "grasp_p": [2, 0, 2]}
    assert "| pull | 1 | 1 | 0 |" in res["markdown"]

