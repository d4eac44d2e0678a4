"""``pile bank build|verify``, ``pile suite list`` and ``pile eval --suite``: the refusals (no
simulator), the hard tier's arrangement files, and one small bank end to end through the
command line (build, verify, evaluate)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from eval.suite import BankArgs, SuiteArgs, bank_main, suite_main
from pile_task.banks.tiers import TIERS, arrangement, hard_arrangements, tier
from pile_task.layouts import CELLS, cell_layout

REPO = Path(__file__).resolve().parents[2]


def test_suite_list_names_every_tier_and_split():
    md = suite_main(SuiteArgs())["markdown"]
    for name, t in TIERS.items():
        shown = "1-2" if name == "hard" else str(t.n_objects)  # the hard piles hold 1 or 2 objects
        assert f"| {name} | {shown} | {5 * t.n_objects} | test |" in md
        assert f"| {name} | {shown} | {5 * t.n_objects} | train |" in md


@pytest.mark.parametrize("args, match", [
    (BankArgs("build"), "expected --tier, one of"),
    (BankArgs("build", tier="nope"), "expected a tier in"),
    (BankArgs("build", tier="paper", split="dev"), "expected a split in"),
    (BankArgs("build", tier="paper", split="test", seed=10_500_000, piles=1), "training seeds never meet"),
    (BankArgs("verify"), "expected a bank FILE to verify, or --tier"),
])
def test_bank_commands_refuse_bad_settings_in_one_line(args, match):
    with pytest.raises(ValueError, match=match):
        bank_main(args)


def test_verify_refuses_a_missing_or_corrupt_file(tmp_path):
    with pytest.raises((ValueError, OSError), match="bank"):
        bank_main(BankArgs("verify", file=tmp_path / "none.bank.json.gz"))
    bad = tmp_path / "bad.bank.json.gz"
    bad.write_bytes(b"not gzip")
    with pytest.raises(ValueError, match="bank"):
        bank_main(BankArgs("verify", file=bad))


def test_named_cells_and_unknown_ones():
    assert cell_layout("standard") == CELLS["standard"]
    big, std = cell_layout("large-bin"), cell_layout("standard")
    assert big.bin_inner_m[0] * big.bin_inner_m[1] * big.bin_wall_height_m > \
        1.9 * std.bin_inner_m[0] * std.bin_inner_m[1] * std.bin_wall_height_m
    with pytest.raises(ValueError, match="expected a cell in"):
        cell_layout("huge")
    assert all(TIERS[n].env.get("cell") == "large-bin" for n in ("dense-20", "dense-30"))


def _fake_building(monkeypatch, restless: set[int]):
    """``eval.suite``'s settling and restoring replaced by records of seeds: the piles of
    ``restless`` seeds move 5 cm once restored, the others stay at rest."""
    import eval.suite as suite
    from pile_task.banks import BankPile
    from pile_task.banks.build import PileCheck

    def record(t, args, seeds):
        return [{"name": "o0"}], [BankPile(index=k, seed=s, in_play=[0], beyond_line=[], start_beyond_line=0,
                                           poses=[[0.5, 0, 0.05, 1, 0, 0, 0]], sleeping=[True], qpos=[0.0],
                                           drive_targets=[0.0]) for k, s in enumerate(seeds)]

    def verify(bank, args, indices=None):
        todo = range(len(bank)) if indices is None else indices
        return [PileCheck(index=k, exact=True, pile=True, frame=None, frame_fingerprint=f"f{bank.piles[k].seed}",
                          max_motion_m=0.05 if bank.piles[k].seed in restless else 0.0) for k in todo]

    monkeypatch.setattr(suite, "_record", record)
    monkeypatch.setattr(suite, "_verify_all", verify)
    return suite


def test_a_pile_that_does_not_restore_at_rest_is_replaced_by_the_next_seed(monkeypatch, tmp_path):
    first = tier("paper").first_seed["train"]
    suite = _fake_building(monkeypatch, restless={first + 3})
    bank, checks, skipped = suite._settled_bank(tier("paper"), BankArgs("build", tier="paper", split="train"),
                                                list(range(first, first + 20)))
    assert skipped == [first + 3] and len(bank) == 20 and all(c.ok for c in checks)
    assert bank.seeds() == [s for s in range(first, first + 21) if s != first + 3]
    assert [p.index for p in bank.piles] == list(range(20))
    assert [p.fingerprints["frame"] for p in bank.piles] == [f"f{s}" for s in bank.seeds()]


def test_a_tier_whose_piles_are_often_restless_is_refused(monkeypatch):
    first = tier("paper").first_seed["train"]
    suite = _fake_building(monkeypatch, restless={first, first + 1, first + 2})
    with pytest.raises(RuntimeError, match="not at rest after"):
        suite._settled_bank(tier("paper"), BankArgs("build", tier="paper", split="train"),
                            list(range(first, first + 20)))


# ---- the hard tier's arrangements ----------------------------------------------------------
def test_every_arrangement_file_holds_together_and_has_its_picture():
    names = hard_arrangements()
    assert len(names) >= 10 and tier("hard").arrangements == names
    for name in names:
        a = arrangement(name)
        assert a["name"] == name and a["sentence"].endswith(".") and len(a["sentence"]) < 200
        assert a["target"] in a["in_play"] and len(a["poses"]) == len(a["in_play"])
        for p in a["poses"]:
            assert len(p) == 7 and math.isclose(sum(q * q for q in p[3:]), 1.0, abs_tol=1e-4)
            assert 0.0 < p[2] < 0.2  # resting on the table top
        assert (REPO / "docs" / "img" / "hard" / f"{name}.png").is_file(), name
    with pytest.raises(ValueError, match="expected an arrangement among"):
        arrangement("nope")


def test_hard_piles_take_the_arrangements_in_turn():
    t = tier("hard")
    first = t.first_seed["test"]
    names = [t.reset_options("test", first + k)["arrangement"]["name"] for k in range(2 * len(t.arrangements))]
    assert names == list(t.arrangements) * 2
    assert tier("paper").reset_options("test", tier("paper").first_seed["test"]) == {}


def test_the_hard_cases_table_was_checked_for_every_shipped_arrangement():
    table = (REPO / "docs" / "suite.md").read_text(encoding="utf-8")
    for name in hard_arrangements():
        rows = [r for r in table.splitlines() if r.startswith(f"| {name} | as designed |")]
        assert rows and rows[0].endswith("| yes |"), name


# ---- one small bank end to end, through the command line -----------------------------------
@pytest.mark.sim
@pytest.mark.slow
def test_a_hard_bank_builds_verifies_and_evaluates_from_the_command_line(tmp_path):
    from pile_task import cli

    bank = tmp_path / "hard.bank.json.gz"
    first = tier("hard").first_seed["train"]
    built = cli.main(["bank", "build", "--tier", "hard", "--split", "train", "--piles", "1",
                      "--out", str(bank), "--no-progress"])
    assert built["piles"] == 1 and built["max_motion_m"] <= 0.001 and bank.is_file()
    checked = cli.main(["bank", "verify", str(bank), "--no-progress"])
    assert checked["exact"] == checked["pile"] == checked["frame"] == 1
    out = tmp_path / "ev"
    cli.main(["eval", "--bank", str(bank), "--agents", "heuristic", "--stall-limit", "None",
              "--out", str(out), "--no-progress"])
    trial = json.loads((out / "trials.jsonl").read_text().splitlines()[0])
    in_play = arrangement(tier("hard").arrangements[0])["in_play"]
    assert trial["seed"] == first and trial["objects_total"] == len(in_play)


@pytest.mark.sim
def test_the_large_bin_cell_catches_what_the_standard_bin_would_not(make_pile_env):
    import sapien

    # A point inside the large bin and outside the standard one (its x half-width is 0.20 m).
    drop = [0.62, -0.80, 0.05]
    ends = {}
    for cell in ("standard", "large-bin"):
        u = make_pile_env(cell=cell, num_objects=1).unwrapped
        u.reset(seed=0, options={"objects_in_play": [0]})
        u.objs[0].set_pose(sapien.Pose(p=drop))
        u._settle(max_s=2.0)
        ends[cell] = u.object_status()[0]
    assert u.cell_name == "large-bin" and u.layout == CELLS["large-bin"]
    assert ends == {"standard": "floor", "large-bin": "bin"}
    with pytest.raises(ValueError, match="expected a cell in"):
        make_pile_env(cell="huge")


@pytest.mark.sim
def test_an_object_beyond_the_large_bin_cells_outer_rim_has_left_the_workspace(make_pile_env):
    import sapien

    # Beyond the outer rim's outer face (0.94 m from the base) on the table top, at rest.
    u = make_pile_env(cell="large-bin", num_objects=2).unwrapped
    u.reset(seed=0, options={"objects_in_play": [0, 1]})
    u.objs[0].set_pose(sapien.Pose(p=[1.05, 0.0, 0.06]))
    u.objs[1].set_pose(sapien.Pose(p=[0.60, 0.0, 0.06]))
    u._settle(max_s=2.0)
    assert u.object_status() == ["out", "table"]
    c = u.counts()
    assert (c["on_table"], c["out_of_workspace"], c["on_floor"], c["total"]) == (1, 1, 0, 2)
    info = u.evaluate()
    assert bool(info["fail"]) and int(info["objects_out_of_workspace"]) == 1
