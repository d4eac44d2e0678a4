"""bench/outcome_auc.py: per-class ROC AUC of models on logged attempt outcomes."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.svm import AffordanceSVM, save_model
from pile_task.types import N_FEATURES

_SPEC = importlib.util.spec_from_file_location(
    "outcome_auc", Path(__file__).resolve().parents[2] / "bench" / "outcome_auc.py")
auc = importlib.util.module_from_spec(_SPEC)
sys.modules[_SPEC.name] = auc
_SPEC.loader.exec_module(auc)


def test_class_auc_on_known_inputs():
    assert auc.class_auc([0.1, 0.2, 0.9, 0.8], [0, 0, 1, 1]) == 1.0
    assert auc.class_auc([0.9, 0.8, 0.1, 0.2], [0, 0, 1, 1]) == 0.0
    assert auc.class_auc([0.5, 0.5, 0.5, 0.5], [0, 1, 0, 1]) == 0.5
    assert auc.class_auc([0.3, 0.1, 7.0], [1, np.nan, 1]) is None  # one label only
    with pytest.raises(ValueError, match="1-D arrays of one length"):
        auc.class_auc([0.1, 0.2], [0])


def test_a_model_that_orders_the_logged_outcomes_scores_one(tmp_path):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(80, N_FEATURES))
    Y = (X[:, :5] > 0).astype(int)
    good = save_model(AffordanceSVM().fit(X, Y), tmp_path / "good.json")
    bad = save_model(AffordanceSVM().fit(X, 1 - Y), tmp_path / "bad.json")
    actions = ["push", "pull", "grasp_p", "grasp_s"]
    with open(tmp_path / "a.jsonl", "w") as f:
        for i in range(80):
            a = actions[i % 4]
            ok = X[i, 1 + i % 4] > 0
            f.write(json.dumps({"kind": "attempt", "features": X[i].tolist(), "action": a,
                                "outcome": {"status": "success" if ok else "execution_failure", "action": a}})
                    + "\n")
    out = auc.main(auc.OutcomeAucArgs(logs=(tmp_path / "a.jsonl",), models=(good, bad)))
    assert out["attempts"] == 80
    assert all(out["models"][str(good)][c]["auc"] > 0.95 for c in actions)
    assert all(out["models"][str(bad)][c]["auc"] < 0.05 for c in actions)
    assert "push AUC" in out["markdown"]
    with pytest.raises(ValueError, match="at least one model"):
        auc.main(auc.OutcomeAucArgs(logs=(tmp_path / "a.jsonl",), models=()))
