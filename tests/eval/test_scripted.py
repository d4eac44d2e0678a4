"""The scripted scenes of eval.scripted: scene folders, placement, and a few real trials of the
pull at full reach and the push on a leaning slab (the two primitives the literal paper
definitions failed on)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from eval.scripted import (
    LEAN_X_M,
    SCENE_ACTIONS,
    SLAB_TILT_RAD,
    ScriptedArgs,
    main,
    scene_folder,
)


def test_scene_folders_hold_coloured_exact_meshes(tmp_path):
    for scene in SCENE_ACTIONS:
        folder = scene_folder(scene, tmp_path)
        opts = json.loads((folder / "objects.json").read_text())
        assert opts and all((folder / name).is_file() for name in opts)
        for o in opts.values():
            assert o["mass_kg"] > 0 and len(o["color_rgba"]) in (3, 4)
    lean = json.loads((scene_folder("leaning", tmp_path) / "objects.json").read_text())
    colours = [tuple(o["color_rgba"]) for o in lean.values()]
    assert len(set(colours)) == 2, "touching support and slab need distinct colours"
    # writing again changes nothing (the mesh cache keys on the bytes)
    before = {p.name: p.stat().st_mtime_ns for p in scene_folder("leaning", tmp_path).iterdir()}
    after = {p.name: p.stat().st_mtime_ns for p in scene_folder("leaning", tmp_path).iterdir()}
    assert before == after


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="scenes"):
        main(ScriptedArgs(scenes=("nope",)))
    with pytest.raises(ValueError, match="trials"):
        main(ScriptedArgs(trials=0))
    with pytest.raises(ValueError, match="scene"):
        scene_folder("nope")
    with pytest.raises(ValueError, match="push_max_descent_deg"):
        main(ScriptedArgs(push_max_descent_deg=120.0))


@pytest.fixture(scope="module")
def scripted_pull_and_push(tmp_path_factory):
    """Three trials each of the far pull and the leaning push (about a minute)."""
    import eval.scripted as S

    cache = tmp_path_factory.mktemp("scripted")
    saved = dict(S.SCENE_ACTIONS)
    S.SCENE_ACTIONS["block_far"] = ("pull",)
    try:
        out = main(ScriptedArgs(trials=3, scenes=("block_far", "leaning"), cache_dir=str(cache)))
    finally:
        S.SCENE_ACTIONS.clear()
        S.SCENE_ACTIONS.update(saved)
    return out


@pytest.mark.slow
def test_pull_at_full_reach_drags_the_block_closer(scripted_pull_and_push):
    trials = [t for t in scripted_pull_and_push["trials"] if t["scene"] == "block_far"]
    assert len(trials) == 3
    for t in trials:
        assert t["start_r_m"] > 0.9  # beyond the graspable zone
    ok = [t for t in trials if t["status"] == "success"]
    assert len(ok) >= 2, [t.get("reason") for t in trials]
    for t in ok:
        assert t["toward_robot_m"] >= 0.03


@pytest.mark.slow
def test_push_moves_the_leaning_slab(scripted_pull_and_push):
    trials = [t for t in scripted_pull_and_push["trials"] if t["scene"] == "leaning"]
    assert len(trials) == 3
    for t in trials:
        # the slab leans away from the robot: its face (the chosen facet) faces the robot
        n = np.asarray(t["facet_normal"])
        assert math.degrees(math.acos(n[2])) == pytest.approx(math.degrees(SLAB_TILT_RAD), abs=8)
        assert float(np.dot(n[:2], -np.asarray(t["start_xyz"][:2]))) > 0
        assert t["start_r_m"] < LEAN_X_M
    assert sum(t["status"] == "success" for t in trials) >= 2, [t.get("reason") for t in trials]


def test_medians_count_only_the_trials_that_moved_the_arm(monkeypatch):
    """Trials without a facet (or a plan) counted as 0 cm and 0 N in the medians: 2 such
    trials and one push of 10 cm printed a median displacement of 0.0 cm."""
    import eval.scripted as sc

    class StubRunner:
        def __init__(self, scene, k, args):
            self.ctx = None

        def run(self, action, i, record_video=False):
            if i < 2:
                return {"status": "no_facet", "action": action}
            return {"status": "success", "action": action, "displacement_m": 0.10,
                    "toward_robot_m": 0.02, "peak_force_n": 30.0}

        def close(self):
            pass

    monkeypatch.setattr(sc, "SceneRunner", StubRunner)
    res = main(ScriptedArgs(scenes=("leaning",), trials=3, plot=None))
    row = res["rows"][0]
    assert row["median_disp_cm"] == pytest.approx(10.0) and row["median_peak_n"] == 30.0
    monkeypatch.setattr(StubRunner, "run", lambda self, action, i, record_video=False:
                        {"status": "no_facet", "action": action})
    res = main(ScriptedArgs(scenes=("leaning",), trials=2, plot=None))
    assert res["rows"][0]["median_disp_cm"] is None and "| - | - | - |" in res["markdown"]
