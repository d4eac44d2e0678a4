"""bench/ab_interaction.py: paired interaction times of two checkouts on one core."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from pile_task.types import ACTIONS

_ROOT = Path(__file__).resolve().parents[2]
_SPEC = importlib.util.spec_from_file_location("ab_interaction", _ROOT / "bench" / "ab_interaction.py")
ab = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = ab  # (its dataclass looks its module up there)
_SPEC.loader.exec_module(ab)


def test_the_ratio_of_paired_medians_and_its_interval_on_known_inputs():
    b = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    r = ab.paired_ratio(2 * b, b)
    assert r["ratio"] == 2.0 and r["median_pair_ratio"] == 2.0 and r["n"] == 5
    assert r["ci"] == [2.0, 2.0]  # every resample of exact doubles is a double
    assert r["median_pair_ratio_ci"] == [2.0, 2.0]
    same = ab.paired_ratio(b, b)
    assert same["ratio"] == 1.0 and same["ci"] == [1.0, 1.0]
    rng = np.random.default_rng(1)
    noisy = ab.paired_ratio(b * rng.uniform(1.5, 2.5, 5), b)
    assert noisy["ci"][0] <= noisy["ratio"] <= noisy["ci"][1]
    assert noisy["median_pair_ratio_ci"][0] <= noisy["median_pair_ratio"] <= noisy["median_pair_ratio_ci"][1]
    assert ab.paired_ratio(2 * b, b, seed=3) == ab.paired_ratio(2 * b, b, seed=3)


@pytest.mark.parametrize("a, b, match", [
    ([1.0, 2.0], [1.0], "two 1-D arrays of one non-zero length"),
    ([], [], "two 1-D arrays of one non-zero length"),
    ([1.0, np.nan], [1.0, 1.0], "finite, positive"),
    ([1.0, 0.0], [1.0, 1.0], "finite, positive"),
])
def test_bad_times_are_refused(a, b, match):
    with pytest.raises(ValueError, match=match):
        ab.paired_ratio(a, b)


def test_the_actions_are_the_packages(tmp_path):
    assert tuple(ab.ACTIONS) == tuple(ACTIONS)
    with pytest.raises(ValueError, match="expected a pile-task checkout"):
        ab.main(ab.ABArgs(trees=(str(tmp_path), ".")))
    with pytest.raises(ValueError, match="expected two checkouts"):
        ab.main(ab.ABArgs())  # the first is not given


def test_a_resumed_run_reads_its_pairs_log_and_refuses_another_runs(tmp_path):
    settings = dict(trees=["/a", "/b"], seeds=1, repeats=1, max_candidates=4)
    log = tmp_path / "ab.json.pairs.jsonl"
    assert ab._resumed_rows(log, settings) == []  # nothing logged yet
    pair = {"seed": 0, "action": "grasp_p", "a": {"total_s": 2.0}, "b": {"total_s": 1.0}}
    log.write_text(json.dumps(settings) + "\n" + json.dumps(pair) + "\n" + '{"seed": 0, "act')
    assert ab._resumed_rows(log, settings) == [pair]  # the pair cut off is run again
    with pytest.raises(ValueError, match="settings"):
        ab._resumed_rows(log, dict(settings, seeds=2))
    log.write_text(json.dumps(settings) + "\n{not json\n" + json.dumps(pair) + "\n")
    with pytest.raises(ValueError, match="corrupt line 2"):
        ab._resumed_rows(log, settings)
    with pytest.raises(ValueError, match="expected --out with --resume"):
        ab._resumed_rows(None, settings)


@pytest.mark.slow
def test_one_checkout_against_itself_gives_the_same_outcomes(tmp_path):
    out = ab.main(ab.ABArgs(trees=(str(_ROOT), str(_ROOT)), seeds=1, repeats=1, out=tmp_path / "ab.json"))
    # the simulator is deterministic on the CPU: the same code gives the same outcome in both workers
    assert out["same_status"] == out["overall"]["n"] == len(ACTIONS)
    assert all(r["a"]["status"] == r["b"]["status"] for r in out["rows"])
    assert out["overall"]["ci"][0] <= out["overall"]["ratio"] <= out["overall"]["ci"][1]
    assert (tmp_path / "ab.json").exists()
    assert "| all (4 pairs) |" in ab.report(out)
    # every pair was logged as it finished: a resume finds nothing left to run
    again = ab.main(ab.ABArgs(trees=(str(_ROOT), str(_ROOT)), seeds=1, repeats=1, out=tmp_path / "ab.json",
                              resume=True, python="/nonexistent/python"))
    assert again["rows"] == out["rows"]
