"""bench/table2_heldout.py: held-out Table II of model families and actionable-label rules."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.dataset import DatasetWriter
from pile_task.types import AFFORDANCES, N_FEATURES

_SPEC = importlib.util.spec_from_file_location(
    "table2_heldout", Path(__file__).resolve().parents[2] / "bench" / "table2_heldout.py")
t2 = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = t2
_SPEC.loader.exec_module(t2)


def _outcome(ok: bool) -> dict:
    return {"status": "success" if ok else "execution_failure"}


def write(path, rng, n_scenes, first_seed, per_scene=10):
    """Facets whose grasp_p label follows feature 0, push a rare label following nothing,
    purity-actionable always 1; the record's outcomes agree with the labels."""
    with DatasetWriter(path) as w:
        for s in range(first_seed, first_seed + n_scenes):
            recs = []
            for k in range(per_scene):
                x = rng.normal(size=N_FEATURES)
                lab = {"actionable": 1, "push": int(rng.random() < 0.1), "pull": 0,
                       "grasp_p": int(x[0] > 0), "grasp_s": 0}
                recs.append({"facet_index": k, "features": x, "labels": lab, "purity": 1.0,
                             "outcomes": {a: _outcome(lab[a]) for a in t2.ACTIONS4},
                             "geometry": {"cog_m": [0.6, 0.1, 0.05], "normal": [0.0, 0.0, 1.0],
                                          "axes": [[1, 0, 0], [0, 1, 0]], "lengths_m": [0.1, 0.05]}})
            w.write_scene(s, recs)
    return path


def test_actionable_rules():
    Y = np.array([[1, 0, 0, 0, 0], [1, 0, 0, 0, 0], [0, 0, 0, 0, 0]])
    meta = [{"outcomes": {"push": _outcome(False), "grasp_p": _outcome(True)}},
            {"outcomes": {"push": _outcome(False)}},
            {"outcomes": {"pull": _outcome(True)}}]
    assert t2.actionable_labels(Y, meta, "purity").tolist() == [1, 1, 0]
    assert t2.actionable_labels(Y, meta, "outcome").tolist() == [1, 0, 1]
    assert t2.actionable_labels(Y, meta, "both").tolist() == [1, 0, 0]
    with pytest.raises(ValueError, match="expected an actionable rule"):
        t2.actionable_labels(Y, meta, "any")


def test_tables_on_synthetic_data(tmp_path):
    rng = np.random.default_rng(0)
    train = write(tmp_path / "train.jsonl", rng, 30, 0)
    test = write(tmp_path / "test.jsonl", rng, 20, 100)
    text = t2.main(t2.Table2HeldOutArgs(train=(train,), test=(test,), actionable=("purity",), orientation=True,
                                        pose_cv=True))
    assert "5-fold CV over the scenes of 300 facets with a pose" in text
    assert "300 training facets, 200 held-out facets" in text
    held_out, pose = text.split("5-fold CV over the scenes")
    assert "| push |" in pose
    rows = {line.split("|")[1].strip(): line.split("|")[2:] for line in held_out.splitlines()
            if line.startswith("| ") and line.split("|")[1].strip() in AFFORDANCES}
    assert float(rows["grasp_p"][2].split()[0]) > 90.0 > float(rows["grasp_p"][1])  # learnt, above its majority
    assert float(rows["grasp_p"][2].split()[1].strip("[,")) > 0  # the interval of its gain above 0
    assert float(rows["grasp_p"][6]) > 0.95  # the AUC of a separable class
    assert rows["actionable"][6].strip() == "n/a"  # one label only: no AUC
    assert "facing up" in text and "| 300 |" in text  # every training facet faces up
    with pytest.raises(ValueError, match="never used in training"):
        t2.main(t2.Table2HeldOutArgs(train=(train,), test=(train,)))


def test_pose_features():
    meta = [{"geometry": {"cog_m": [0.0, 0.5, 0.0], "normal": [0.0, 1.0, 0.0]}},
            {"geometry": {"cog_m": [0.5, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]}}]
    P = t2.pose_features(meta)
    np.testing.assert_allclose(P[0], [1.0, 0.0, 0.5, np.pi / 2], atol=1e-12)  # faces away: pushed toward the robot
    np.testing.assert_allclose(P[1], [0.0, 0.0, 0.5, 0.0], atol=1e-12)  # faces up


def test_grouped_cv_that_cannot_be_made_is_none():
    from sklearn.linear_model import LogisticRegression

    X = np.random.default_rng(0).normal(size=(40, 3))
    y = np.r_[np.zeros(39), 1].astype(int)  # the one positive: some fold trains on zeros only
    g = np.repeat(np.arange(10), 4)
    assert t2.grouped_cv(LogisticRegression, X, y, g) is None
    assert t2.grouped_cv(LogisticRegression, X, (X[:, 0] > 0).astype(int), g[:40] % 3) is None  # 3 scenes
    assert t2.grouped_cv(LogisticRegression, X, (X[:, 0] > 0).astype(int), g).shape == (40,)
