"""pile label's checks before any work: values, and the settings a resumed file keeps."""

import json

import numpy as np
import pytest

from agents.dataset import DatasetWriter
from pile_task.types import AFFORDANCES, N_FEATURES
from train.label import LabelArgs, main, settings_path


@pytest.mark.parametrize("kw, match", [
    (dict(max_facets=0), "max_facets >= 1"),     # wrote scenes without facets
    (dict(max_facets=-1), "max_facets >= 1"),    # failed in numpy
    (dict(seed=-1), "seed in"),                  # failed in numpy's seeding, scene by scene
    (dict(disturb_share=1.5), "disturb_share"),
    (dict(purity_min=-0.1), "purity_min"),
    (dict(scenes=0), "scenes >= 1"),
    (dict(rim_height_m=0.0), "rim-height-m"),
])
def test_bad_values_are_refused_before_any_work(tmp_path, kw, match):
    with pytest.raises(ValueError, match=match):
        main(LabelArgs(out=tmp_path / "d.jsonl", progress=False, **kw))
    assert not (tmp_path / "d.jsonl").exists()


def _one_scene(path, seed=0):
    rng = np.random.default_rng(0)
    with DatasetWriter(path) as w:
        w.write_scene(seed, [{"facet_index": 0, "features": rng.normal(size=N_FEATURES),
                              "labels": dict.fromkeys(AFFORDANCES, 1), "outcomes": {}, "purity": 1.0}])


def test_a_resumed_file_keeps_its_settings(tmp_path):
    """Scenes labelled with another layout, facet count or threshold were appended silently."""
    out = tmp_path / "d.jsonl"
    _one_scene(out)
    with pytest.warns(UserWarning, match="no settings file"):  # a file from before the settings file
        assert main(LabelArgs(out=out, scenes=1, seed=0, progress=False))["scenes_labelled"] == 0
    stored = json.loads(settings_path(out).read_text())
    assert stored["layout"] == "paper" and stored["max_facets"] == 12
    for kw in (dict(layout="far"), dict(max_facets=6), dict(purity_min=0.5), dict(depth_noise=False),
               dict(rim_height_m=0.031)):
        with pytest.raises(ValueError, match="other settings"):
            main(LabelArgs(out=out, scenes=1, seed=0, progress=False, **kw))
    # a settings file that does not record a setting was labelled under a value nobody can
    # tell: refused by name
    from pile_task.constants import ROBOT_MODEL

    assert stored["robot_model"] == ROBOT_MODEL
    for key in ("rim_height_m", "robot_model"):
        settings_path(out).write_text(json.dumps({k: v for k, v in stored.items() if k != key}))
        with pytest.raises(ValueError, match=f"other settings \\({key}: not recorded"):
            main(LabelArgs(out=out, scenes=1, seed=0, progress=False))
    settings_path(out).write_text(json.dumps(stored))
    done = main(LabelArgs(out=out, scenes=1, seed=0, progress=False))
    assert done["scenes_labelled"] == 0 and "nothing to label" in done["markdown"]  # was "labelled 0 scenes"


def test_a_file_of_other_seeds_is_not_extended_by_a_range_far_from_them(tmp_path):
    """The default first seed was 0 before it became 1000: the same command on a file begun
    then appended scenes 1000+ to it instead of resuming."""
    out = tmp_path / "d.jsonl"
    _one_scene(out, seed=0)
    with pytest.warns(UserWarning, match="no settings file"):  # writes the settings file, resumes nothing
        main(LabelArgs(out=out, scenes=1, seed=0, progress=False))
    with pytest.raises(ValueError, match=r"holds scenes of seeds 0-0, none of them among the requested 1000-1001"):
        main(LabelArgs(out=out, scenes=2, progress=False))
    assert main(LabelArgs(out=out, scenes=1, seed=0, progress=False))["scenes_labelled"] == 0  # resumes


def test_facet_geometry_is_plain_json_of_the_facets_pose():
    from types import SimpleNamespace

    from train.label import facet_geometry

    f = SimpleNamespace(cog=np.array([0.6, 0.1, 0.05], np.float32), normal=np.array([0.0, 0.0, 1.0]),
                        axes=np.eye(3)[:2], lengths=np.array([0.1, 0.05]))
    g = facet_geometry(f)
    assert json.loads(json.dumps(g)) == g
    assert g["cog_m"] == pytest.approx([0.6, 0.1, 0.05]) and g["axes"] == [[1, 0, 0], [0, 1, 0]]
    assert g["normal"] == [0.0, 0.0, 1.0] and g["lengths_m"] == [0.1, 0.05]
