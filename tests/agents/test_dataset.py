"""The dataset file: writing, resuming after a crash, loading, refusing corrupt files."""

import json
import os

import numpy as np
import pytest

from agents.dataset import DATASET_FORMAT, DatasetWriter, load_dataset
from pile_task.types import AFFORDANCES, FEATURE_NAMES, N_FEATURES


def record(seed, k, labels=None):
    labels = labels or {"actionable": 1, "push": k % 2, "pull": 0, "grasp_p": None, "grasp_s": 1}
    return {
        "facet_index": k,
        "features": np.full(N_FEATURES, seed * 10.0 + k),
        "labels": labels,
        "outcomes": {"push": {"status": "success", "action": "push"}},
        "purity": 0.9,
    }


def write(path, seeds, n=2, **kw):
    with DatasetWriter(path, **kw) as w:
        for s in seeds:
            w.write_scene(s, [record(s, k) for k in range(n)])
    return w


def lines(path):
    return path.read_text().splitlines()


def test_write_and_load(tmp_path):
    p = tmp_path / "d" / "data.jsonl"
    write(p, [3, 4, 5], n=2, versions={"sim": "x"})
    header = json.loads(lines(p)[0])
    assert header == {"format": DATASET_FORMAT, "version": 1, "feature_names": list(FEATURE_NAMES)}
    X, Y, meta = load_dataset(p)
    assert X.shape == (6, N_FEATURES) and Y.shape == (6, 5)
    np.testing.assert_array_equal(X[:, 0], [30, 31, 40, 41, 50, 51])
    np.testing.assert_array_equal(Y[1], [1, 1, 0, -1, 1])  # null label -> -1
    assert [m["scene_seed"] for m in meta] == [3, 3, 4, 4, 5, 5]
    assert meta[0]["versions"]["sim"] == "x" and "pile-task" in meta[0]["versions"]
    assert meta[0]["outcomes"]["push"]["status"] == "success" and meta[0]["line"] == 2
    assert json.loads(lines(p)[3]) == {"scene_done": 3}


def test_resume_skips_done_scenes_and_refuses_duplicates(tmp_path):
    p = tmp_path / "data.jsonl"
    write(p, [0, 1])
    with DatasetWriter(p) as w:
        assert w.done_seeds() == {0, 1} and w.n_facets == 4 and w.truncated_bytes == 0
        with pytest.raises(ValueError, match="already in"):
            w.write_scene(1, [record(1, 0)])
        for s in range(4):
            if s not in w.done_seeds():
                w.write_scene(s, [record(s, k) for k in range(2)])
    X, Y, meta = load_dataset(p)
    assert [m["scene_seed"] for m in meta] == [0, 0, 1, 1, 2, 2, 3, 3]
    assert sum(1 for line in lines(p) if line.startswith('{"format"')) == 1  # one header


def crash_mid_scene(path, seed, cut):
    """Append what a crash while writing scene ``seed`` would leave."""
    rec = dict(record(seed, 0), scene_seed=seed, versions={})
    rec["features"] = rec["features"].tolist()
    full = json.dumps(rec) + "\n" + json.dumps(rec | {"facet_index": 1}) + "\n"
    with open(path, "a") as f:
        f.write(full[:cut])


@pytest.mark.parametrize("cut", [10, 200, -1, None])
def test_unfinished_scene_is_truncated_on_resume(tmp_path, cut):
    p = tmp_path / "data.jsonl"
    write(p, [0, 1])
    good_size = p.stat().st_size
    crash_mid_scene(p, 2, cut)
    tail = p.stat().st_size - good_size
    assert tail > 0
    X, _, meta = load_dataset(p)  # the loader ignores the tail
    assert len(X) == 4
    with DatasetWriter(p) as w:
        assert w.done_seeds() == {0, 1}
        assert w.truncated_bytes == tail
        assert p.stat().st_size == good_size  # the partial scene is gone
        w.write_scene(2, [record(2, k) for k in range(3)])
    X, _, meta = load_dataset(p)
    assert [m["scene_seed"] for m in meta] == [0, 0, 1, 1, 2, 2, 2]
    assert [m["facet_index"] for m in meta][-3:] == [0, 1, 2]


def test_crash_while_writing_header(tmp_path):
    p = tmp_path / "data.jsonl"
    p.write_text('{"format": "pile-task-aff')
    with DatasetWriter(p) as w:
        assert w.done_seeds() == set() and w.truncated_bytes == 25
        w.write_scene(9, [record(9, 0)])
    assert len(load_dataset(p)[0]) == 1


def test_empty_file_gets_a_header_and_scene_without_facets(tmp_path):
    p = tmp_path / "data.jsonl"
    p.touch()
    with pytest.raises(ValueError, match="empty"):
        load_dataset(p)
    with DatasetWriter(p) as w:
        w.write_scene(0, [])
    X, Y, meta = load_dataset(p)
    assert X.shape == (0, N_FEATURES) and Y.shape == (0, 5) and meta == []
    assert DatasetWriter(p).done_seeds() == {0}


def test_marker_without_newline_counts_as_unfinished(tmp_path):
    p = tmp_path / "data.jsonl"
    write(p, [0, 1])
    p.write_bytes(p.read_bytes()[:-1])  # the final newline of scene 1's marker is missing
    assert {m["scene_seed"] for m in load_dataset(p)[2]} == {0}
    assert DatasetWriter(p).done_seeds() == {0}
    assert {m["scene_seed"] for m in load_dataset(p)[2]} == {0}


def test_one_fsync_per_scene(tmp_path, monkeypatch):
    p = tmp_path / "data.jsonl"
    w = DatasetWriter(p)
    calls = []
    monkeypatch.setattr(os, "fsync", lambda fd: calls.append(fd))
    w.write_scene(0, [record(0, 0), record(0, 1)])
    w.write_scene(1, [record(1, 0)])
    assert len(calls) == 2
    # flushed: another reader sees both scenes while the writer is still open
    assert len(load_dataset(p)[0]) == 3
    w.close()
    with pytest.raises(ValueError, match="closed"):
        w.write_scene(2, [])


def test_corrupt_line_in_a_finished_scene(tmp_path):
    p = tmp_path / "data.jsonl"
    write(p, [0, 1, 2])
    text = lines(p)
    text[4] = text[4][:30]  # line 5 = first facet of scene 1
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match=r"data.jsonl:5: corrupt line"):
        load_dataset(p)
    with pytest.raises(ValueError, match=r":5: corrupt line"):
        DatasetWriter(p)


def test_malformed_record_in_a_finished_scene(tmp_path):
    p = tmp_path / "data.jsonl"
    write(p, [0, 1])
    text = lines(p)
    rec = json.loads(text[1])
    rec["features"] = rec["features"][:40]
    text[1] = json.dumps(rec)
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match=r":2: expected 41 features, got 40"):
        load_dataset(p)


def test_scene_written_twice_or_mismatched_marker(tmp_path):
    p = tmp_path / "data.jsonl"
    write(p, [0])
    text = lines(p)
    p.write_text("\n".join(text + text[1:]) + "\n")
    with pytest.raises(ValueError, match="appears twice"):
        load_dataset(p)
    with pytest.raises(ValueError, match="appears twice"):
        DatasetWriter(p)
    text[-1] = json.dumps({"scene_done": 5})
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match="expected scene_seed 5"):
        load_dataset(p)
    with pytest.raises(ValueError, match="expected scene_done 0"):
        DatasetWriter(p)


def test_other_feature_names_or_foreign_header(tmp_path):
    p = tmp_path / "data.jsonl"
    other = list(FEATURE_NAMES)
    other[3] = "elevation"
    write(p, [0], feature_names=other)
    with pytest.raises(ValueError, match="other feature names"):
        load_dataset(p)
    with pytest.raises(ValueError, match="other feature names"):
        DatasetWriter(p)
    p.write_text('{"format": "something", "version": 1}\n')
    with pytest.raises(ValueError, match="expected a header with format"):
        load_dataset(p)
    p.write_text('{"format": "pile-task-affordance-dataset", "version": 7, "feature_names": []}\n')
    with pytest.raises(ValueError, match="expected dataset version 1"):
        DatasetWriter(p)
    p.write_text("garbage\n")
    with pytest.raises(ValueError, match=":1: corrupt header"):
        load_dataset(p)


@pytest.mark.parametrize(
    "change, match",
    [
        ({"features": np.zeros(40)}, "expected 41 features"),
        ({"features": np.full(N_FEATURES, np.nan)}, "finite"),
        ({"labels": {a: 2 for a in AFFORDANCES}}, "expected a label 0, 1 or null"),
        ({"labels": {"push": 1}}, "expected labels for"),
        ({"purity": 1.5}, "purity"),
        ({"scene_seed": 99}, "expected scene_seed 4"),
    ],
)
def test_write_refuses_bad_records(tmp_path, change, match):
    p = tmp_path / "data.jsonl"
    with DatasetWriter(p) as w:
        with pytest.raises(ValueError, match=match):
            w.write_scene(4, [record(4, 0) | change])
        rec = record(4, 0)
        del rec["purity"]
        with pytest.raises(ValueError, match="purity"):
            w.write_scene(4, [rec])
        assert w.done_seeds() == set()
    assert len(lines(p)) == 1  # nothing but the header was written


@pytest.mark.parametrize("value", [1e308, 10**400, -2e9])
def test_features_beyond_any_facet_are_refused_by_line(tmp_path, value):
    """1e308 passed, fitted to NaN weights and was refused only when the model was saved,
    naming no record; an integer of 400 digits overflowed inside math.isfinite."""
    p = tmp_path / "data.jsonl"
    write(p, [0])
    text = lines(p)
    rec = json.loads(text[1])
    text[1] = json.dumps(rec).replace(json.dumps(rec["features"][0]), str(value), 1)
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match=r":2: expected finite numeric features of magnitude below 1e\+09"):
        load_dataset(p)


def test_nan_token_in_file_is_corrupt(tmp_path):
    p = tmp_path / "data.jsonl"
    write(p, [0])
    text = lines(p)
    rec = json.loads(text[1])
    text[1] = json.dumps(rec).replace(json.dumps(rec["features"][0]), "NaN", 1)
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match=r":2: corrupt line \(non-finite number NaN\)"):
        load_dataset(p)


@pytest.mark.parametrize("value", [0.9, True, 2, "1"])
def test_a_label_that_is_not_0_1_or_null_is_refused_not_rounded(tmp_path, value):
    labels = {"actionable": value, "push": 0, "pull": 0, "grasp_p": None, "grasp_s": 1}
    with DatasetWriter(tmp_path / "d.jsonl") as w:
        with pytest.raises(ValueError, match="expected a label 0, 1 or null"):
            w.write_scene(0, [record(0, 0, labels)])
        assert w.done_seeds() == set()


def test_optional_keys_are_kept_and_the_pose_reaches_meta(tmp_path):
    p = tmp_path / "data.jsonl"
    pose = {"cog_m": [0.6, 0.1, 0.05], "normal": [0.0, 0.0, 1.0], "axes": [[1, 0, 0], [0, 1, 0]],
            "lengths_m": [0.1, 0.05]}
    with DatasetWriter(p) as w:
        w.write_scene(1, [{**record(1, 0), "target": 3, "in_graspable_zone": True, "geometry": pose,
                           "unknown_key": 1}])
    line = json.loads(lines(p)[1])
    assert line["target"] == 3 and line["in_graspable_zone"] is True and "unknown_key" not in line
    _, _, meta = load_dataset(p)
    assert meta[0]["geometry"] == pose


@pytest.mark.parametrize("extra, match", [
    ({"target": 1.5}, "integer target"),
    ({"in_graspable_zone": 1}, "in_graspable_zone true or false"),
    ({"geometry": {"cog_m": [0, 0, 0]}}, "expected geometry with"),
    ({"geometry": {"cog_m": [0, 0], "normal": [0, 0, 1], "axes": [[1, 0, 0], [0, 1, 0]], "lengths_m": [1, 1]}},
     "geometry cog_m of \\(3,\\)"),
    ({"geometry": {"cog_m": [0, 0, float("nan")], "normal": [0, 0, 1], "axes": [[1, 0, 0], [0, 1, 0]],
                   "lengths_m": [1, 1]}}, "finite"),
])
def test_malformed_optional_keys_are_refused_with_the_record(tmp_path, extra, match):
    with DatasetWriter(tmp_path / "d.jsonl") as w, pytest.raises(ValueError, match=match):
        w.write_scene(1, [{**record(1, 0), **extra}])


def test_numpy_values_in_optional_keys_are_written_as_json(tmp_path):
    p = tmp_path / "d.jsonl"
    pose = {"cog_m": np.array([0.6, 0.1, 0.05]), "normal": np.array([0.0, 0.0, 1.0], np.float32),
            "axes": np.eye(3)[:2], "lengths_m": (np.float64(0.1), np.float32(0.05))}
    with DatasetWriter(p) as w:
        w.write_scene(1, [{**record(1, 0), "target": np.int64(2), "in_graspable_zone": np.bool_(True),
                           "geometry": pose}])
    line = json.loads(lines(p)[1])
    assert line["target"] == 2 and line["in_graspable_zone"] is True and line["geometry"]["axes"][1] == [0, 1, 0]
