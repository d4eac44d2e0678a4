"""Table II on synthetic data with known answers, the split and the training entry point."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.dataset import DatasetWriter
from agents.svm import load_model
from pile_task.types import AFFORDANCES, N_FEATURES
from train.fit_svm import (
    TrainSVMArgs,
    cross_validate_C,
    format_table2_markdown,
    main,
    split_indices,
    table2,
)

ROOT = Path(__file__).resolve().parents[2]


def synthetic(n, seed=0):
    """actionable, push: linearly separable (margin); pull: random; grasp_p: 80 % ones;
    grasp_s: separable on two features."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, N_FEATURES))
    X[:, 0] += np.sign(X[:, 0] + 0.5) * 0.5  # an empty band around -0.5
    X[:, 1] += np.sign(X[:, 1]) * 0.5
    Y = np.zeros((n, 5), int)
    Y[:, 0] = X[:, 0] > -0.5  # unbalanced but separable: roughly 70 % positive
    Y[:, 1] = X[:, 1] > 0
    Y[:, 2] = rng.random(n) < 0.5
    Y[:, 3] = rng.random(n) < 0.8
    s = X[:, 2] + X[:, 3]
    X[:, 2] += np.sign(s) * 0.4
    Y[:, 4] = (X[:, 2] + X[:, 3]) > 0
    return X, Y


def write_dataset(path, X, Y, per_scene=10, first_scene=0):
    with DatasetWriter(path) as w:
        for s, start in enumerate(range(0, len(X), per_scene), start=first_scene):
            recs = [
                {
                    "facet_index": k,
                    "features": X[start + k],
                    "labels": {a: (None if Y[start + k, c] < 0 else int(Y[start + k, c]))
                               for c, a in enumerate(AFFORDANCES)},
                    "outcomes": {},
                    "purity": 1.0,
                }
                for k in range(min(per_scene, len(X) - start))
            ]
            w.write_scene(s, recs)
    return path


class FixedPredictions:
    def __init__(self, pred):
        self.pred = pred

    def predict(self, X):
        return self.pred


def test_table2_hand_example_from_the_paper():
    # actionable: 75 % positive in training; the test set has the same balance, so always
    # answering "actionable" is right 75 % of the time; the classifier is right 81.2 %.
    Y_train = np.zeros((400, 5), int)
    Y_train[:300, 0] = 1
    Y_test = np.zeros((500, 5), int)
    Y_test[:375, 0] = 1
    pred = Y_test.copy()
    pred[:94, 0] = 0  # 94 wrong of 500 -> 81.2 % correct
    rows = table2(FixedPredictions(pred), None, Y_train, np.zeros((500, 1)), Y_test)
    act = rows[0]
    assert act["class"] == "actionable"
    assert act["pct_positive"] == pytest.approx(75.0) and act["pct_negative"] == pytest.approx(25.0)
    assert act["classification_rate"] == pytest.approx(81.2)
    assert act["majority_label"] == 1 and act["majority_rate"] == pytest.approx(75.0)
    assert act["improvement"] == pytest.approx(24.8)
    assert act["improvement_vs_train_balance"] == pytest.approx(24.8)
    # push: all-negative training and test, predicted perfectly: majority never wrong
    push = rows[1]
    assert push["classification_rate"] == 100.0 and push["majority_rate"] == 100.0
    assert push["improvement"] is None


def test_table2_majority_from_training_and_unlabelled_left_out():
    Y_train = np.array([[0, 1, 1, 0, -1]] * 3 + [[1, 0, -1, 0, -1]])
    Y_test = np.array([[1, 0, -1, 1, 1], [1, 1, 0, 1, 0]])
    pred = np.array([[1, 1, 1, 1, 1], [1, 1, 1, 0, 0]])
    rows = {r["class"]: r for r in table2(FixedPredictions(pred), None, Y_train, np.zeros((2, 1)), Y_test)}
    a = rows["actionable"]
    assert a["majority_label"] == 0 and a["majority_rate"] == 0.0 and a["classification_rate"] == 100.0
    assert a["improvement"] == pytest.approx(100.0)
    pull = rows["pull"]
    assert pull["n_train"] == 3 and pull["n_test"] == 1 and pull["classification_rate"] == 0.0
    assert pull["majority_label"] == 1 and pull["majority_rate"] == 0.0
    assert pull["improvement"] == pytest.approx(0.0)  # as wrong as always saying "pull"
    gp = rows["grasp_p"]  # majority 0 right on neither test facet; the model on one
    assert gp["majority_rate"] == 0.0 and gp["classification_rate"] == 50.0
    assert gp["improvement"] == pytest.approx(50.0)
    gs = rows["grasp_s"]
    assert gs["n_train"] == 0 and np.isnan(gs["pct_positive"])
    md = format_table2_markdown(list(rows.values()))
    assert "| Grasp-S | n/a | n/a |" in md and "| Actionable | 25.0 | 75.0 | 100.0 | 0.0 | 100.0 | 4 | 2 |" in md


def test_paper_split_when_data_allow():
    Y = np.zeros((600, 5), int)
    train, test, desc = split_indices(Y, 100, 450, seed=1)
    assert len(train) == 450 and len(test) == 100 and not set(train) & set(test)
    assert "450 train / 100 test of 600" in desc and "50 unused" in desc
    again = split_indices(Y, 100, 450, seed=1)
    np.testing.assert_array_equal(again[0], train)
    train, test, desc = split_indices(Y, 100, None, seed=1)
    assert len(train) == 500 and "500 train / 100 test" in desc
    with pytest.raises(ValueError, match="expected a test count below the 50 labelled facets"):
        split_indices(Y[:50], 100, None)  # would have trained on one facet


def test_small_data_stratified_split():
    Y = np.zeros((55, 5), int)
    Y[:40, 0] = 1
    train, test, desc = split_indices(Y, 100, 450, seed=0)
    assert len(test) == 10 and len(train) == 45  # the paper's 100 : 450 proportion
    assert "stratified" in desc and "too few" in desc
    assert set(Y[test, 0]) == {0, 1} and set(Y[train, 0]) == {0, 1}
    assert sorted(np.concatenate([train, test])) == list(range(55))
    train, test, desc = split_indices(Y, 0.2, 450, seed=0)
    assert len(test) == 11 and len(train) == 44 and "0.2 test fraction" in desc
    assert "too few" not in desc
    with pytest.raises(ValueError, match="at least 2"):
        split_indices(Y[:1])
    with pytest.raises(ValueError, match="test_size"):
        split_indices(Y, 0)


def test_main_on_synthetic_data(tmp_path):
    X, Y = synthetic(600)
    data = write_dataset(tmp_path / "data.jsonl", X, Y)
    out = tmp_path / "models" / "svm.json"
    result = main(TrainSVMArgs(data=data, out=out, seed=0))
    rows = {r["class"]: r for r in result["rows"]}
    assert result["split"]["n_train"] == 450 and result["split"]["n_test"] == 100
    assert rows["actionable"]["classification_rate"] >= 98.0
    assert rows["push"]["classification_rate"] >= 98.0
    assert rows["grasp_s"]["classification_rate"] >= 95.0
    assert rows["actionable"]["improvement"] >= 90.0
    assert rows["pull"]["classification_rate"] < 75.0  # noise cannot be learnt
    assert 60.0 < rows["grasp_p"]["pct_positive"] < 90.0
    assert "450 train / 100 test" in result["markdown"] and "| Actionable |" in result["markdown"]
    model = load_model(out)
    assert result["model_path"] == str(out)
    t = model.training_summary_
    assert t["n_facets"] == 600 and t["n_scenes"] == 60 and t["split"]["n_train"] == 450
    assert len(t["dataset_sha256"]) == 64 and t["table2"] == result["rows"]
    json.dumps(result)  # JSON-serialisable for the CLI
    Xt, Yt = synthetic(300, seed=9)
    assert (model.predict(Xt)[:, 0] == Yt[:, 0]).mean() > 0.97


def test_main_balanced_and_no_complete_scene(tmp_path):
    X, Y = synthetic(80)
    data = write_dataset(tmp_path / "data.jsonl", X, Y)
    result = main(TrainSVMArgs(data=data, out=tmp_path / "m.json", balanced=True, C=0.5))
    assert result["split"]["n_test"] == 15 and "stratified" in result["split"]["description"]
    assert load_model(tmp_path / "m.json").class_weight == "balanced"
    empty = tmp_path / "empty.jsonl"
    DatasetWriter(empty).close()
    with pytest.raises(ValueError, match="got none"):
        main(TrainSVMArgs(data=empty, out=tmp_path / "e.json"))


def test_module_runs_standalone(tmp_path):
    X, Y = synthetic(120)
    data = write_dataset(tmp_path / "data.jsonl", X, Y)
    out = tmp_path / "cli.json"
    proc = subprocess.run(
        [sys.executable, "-m", "train.fit_svm", "--data", str(data), "--out", str(out), "--seed", "3"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "| class | % positive |" in proc.stdout and "| Grasp-P |" in proc.stdout
    assert load_model(out).training_summary_["args"]["seed"] == 3


def test_cross_validated_C(tmp_path):
    X, Y = synthetic(200)
    Y[:5, 2] = -1  # unlabelled entries are left out, not counted as errors
    best, scores = cross_validate_C(X, Y, (10.0, 1e-4, 1.0), folds=4, seed=0)
    assert sorted(scores) == [1e-4, 1.0, 10.0] and best in scores
    assert scores[best] == max(scores.values())
    # so strong a penalty predicts the majority everywhere: worse than a usable C on
    # separable classes
    assert scores[1e-4] < scores[1.0]
    assert cross_validate_C(X, Y, (10.0, 1e-4, 1.0), folds=4, seed=0) == (best, scores)
    with pytest.raises(ValueError, match="cv_folds"):
        cross_validate_C(X, Y, (1.0,), folds=1)
    with pytest.raises(ValueError, match="C_grid"):
        cross_validate_C(X, Y, (0.0, 1.0), folds=3)
    with pytest.raises(ValueError, match="at least"):
        cross_validate_C(X[:5], Y[:5], (1.0,), folds=3)
    X, Y = synthetic(200)
    data = write_dataset(tmp_path / "data.jsonl", X, Y)
    result = main(TrainSVMArgs(data=data, out=tmp_path / "m.json", cv_folds=3, C_grid=(0.01, 1.0)))
    model = load_model(tmp_path / "m.json")
    assert model.C in (0.01, 1.0) and model.training_summary_["C"] == model.C
    assert set(model.training_summary_["cv_rate_by_C"]) == {"0.01", "1.0"}
    assert "cross-validation on the training split" in result["markdown"]


def test_extra_data_mixes_datasets_and_scenes_takes_the_first(tmp_path):
    X, Y = synthetic(300)
    self_made = write_dataset(tmp_path / "self.jsonl", X[:200], Y[:200])
    human = write_dataset(tmp_path / "human.jsonl", X[200:], Y[200:])
    res = main(TrainSVMArgs(data=self_made, out=tmp_path / "m.json", extra_data=(human,),
                            test_size=0.2))
    t = load_model(tmp_path / "m.json").training_summary_
    assert t["n_facets"] == 300 and t["n_scenes"] == 30  # scene seeds repeat across files
    assert t["extra_data"][0]["path"] == str(human) and len(t["extra_data"][0]["sha256"]) == 64
    assert res["split"]["n_total"] == 300
    main(TrainSVMArgs(data=self_made, out=tmp_path / "w.json", scenes=3, test_size=0.2))
    assert load_model(tmp_path / "w.json").training_summary_["n_facets"] == 30
    with pytest.raises(ValueError, match="scenes <= 20"):
        main(TrainSVMArgs(data=self_made, out=tmp_path / "x.json", scenes=21))


def test_a_facet_in_two_datasets_and_an_unlabelled_dataset_are_refused(tmp_path):
    """--extra-data with the main dataset again would double every facet, and copies of test
    facets would land in training and inflate Table II; a dataset whose labels are all null
    would train a model answering -1 everywhere."""
    X, Y = synthetic(80)
    data = write_dataset(tmp_path / "data.jsonl", X, Y)
    with pytest.raises(ValueError, match="facet 0 of scene 0 in both"):
        main(TrainSVMArgs(data=data, extra_data=(data,), out=tmp_path / "dup.json"))
    other = write_dataset(tmp_path / "other.jsonl", *synthetic(40, seed=5))  # same seeds, other facets
    assert main(TrainSVMArgs(data=data, extra_data=(other,), out=tmp_path / "ok.json"))["split"]["n_total"] == 120
    blank = tmp_path / "blank.jsonl"
    with DatasetWriter(blank) as w:
        w.write_scene(0, [{"facet_index": k, "features": X[k], "labels": dict.fromkeys(AFFORDANCES),
                           "outcomes": {}, "purity": 1.0} for k in range(10)])
    with pytest.raises(ValueError, match="none labelled"):
        main(TrainSVMArgs(data=blank, out=tmp_path / "blank.json"))
    assert not (tmp_path / "blank.json").exists() and not (tmp_path / "dup.json").exists()


def test_training_rows_rebuild_the_fit_of_a_model(tmp_path):
    from agents.svm import AffordanceSVM
    from agents.training_rows import training_rows

    weak = ROOT / "assets" / "models" / "svm_weak4.json"
    X, Y = training_rows(weak)
    model = load_model(weak)
    assert X.shape == (26, N_FEATURES) and Y.shape == (26, 5)
    again = AffordanceSVM(**model.get_params()).fit(X, Y)
    np.testing.assert_array_equal(again.coef_, model.coef_)
    np.testing.assert_array_equal(again.intercept_, model.intercept_)
    # a model whose data changed since its fit, or with no training record, is refused
    doc = json.loads(weak.read_text())
    doc["training"]["dataset_sha256"] = "0" * 64
    (tmp_path / "changed.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="changed since the fit"):
        training_rows(tmp_path / "changed.json")
    doc["training"] = {"piles_seen": 3}
    (tmp_path / "online.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="written by pile train-svm"):
        training_rows(tmp_path / "online.json")


def test_held_out_test_data_train_on_every_facet_and_refuse_shared_scenes(tmp_path):
    from agents.training_rows import training_rows

    X, Y = synthetic(600)
    data = write_dataset(tmp_path / "data.jsonl", X[:400], Y[:400])
    held = write_dataset(tmp_path / "held.jsonl", X[400:], Y[400:], first_scene=1000)
    out = tmp_path / "svm.json"
    result = main(TrainSVMArgs(data=data, out=out, test_data=(held,)))
    assert result["split"]["n_train"] == 400 and result["split"]["n_test"] == 200
    assert "held-out scenes" in result["markdown"]
    rows = {r["class"]: r for r in result["rows"]}
    assert rows["push"]["n_test"] == 200 and rows["push"]["classification_rate"] >= 95.0
    # the majority label is the training split's, its rate measured on the held-out facets
    assert rows["grasp_p"]["majority_label"] == 1
    assert rows["grasp_p"]["majority_rate"] == pytest.approx(100.0 * Y[400:, 3].mean())
    Xr, Yr = training_rows(out)  # every training facet, none of the held-out ones
    np.testing.assert_array_equal(Xr, X[:400])
    assert load_model(out).training_summary_["test_data"][0]["sha256"]
    overlap = write_dataset(tmp_path / "overlap.jsonl", X[400:], Y[400:], first_scene=39)
    with pytest.raises(ValueError, match="scene seeds \\[39\\] in both"):
        main(TrainSVMArgs(data=data, out=out, test_data=(overlap,)))
    with pytest.raises(ValueError, match="each labelled facet once"):  # the same file twice
        main(TrainSVMArgs(data=data, out=out, test_data=(held, held)))
    empty = write_dataset(tmp_path / "nolabels.jsonl", X[400:410], -np.ones((10, 5), int), first_scene=2000)
    with pytest.raises(ValueError, match="every label is null"):
        main(TrainSVMArgs(data=data, out=out, test_data=(empty,)))
