"""train/offline_dataset.py (pile dataset export): decision-level episodes logged beside a
run, written as a Minari dataset and read back; the fake session stands in for the simulator
(the logging and the format are under test, not the task)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("minari")

from eval.evaluate import main as eval_main  # noqa: E402
from eval.logs import read_jsonl  # noqa: E402
from eval.run_config import EvalArgs  # noqa: E402
from pile_task.decision_env import ACTION_COST, DROP_PENALTY  # noqa: E402
from tests.support.fake_session import make_fake_session  # noqa: E402
from train.offline_dataset import DatasetArgs, episode_arrays, load_transitions, main  # noqa: E402

DIM = 8 * 48 + 8


def _run(out, log_decisions=True):
    args = EvalArgs(agents="svm,random_grasp", trials=3, seed=0, num_objects=4, out=out, progress=False,
                    log_decisions=log_decisions)
    eval_main(args, session_factory=make_fake_session)
    return args


def _attempts(out, agent):
    return [r for p in sorted((out / "attempts").glob(f"{agent}-*.jsonl")) for r in read_jsonl(p)
            if r["kind"] == "attempt"]


def _no_wall(rec):
    if isinstance(rec, dict):
        return {k: _no_wall(v) for k, v in rec.items() if k not in ("wall_s", "decision")}
    return rec


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "run"
    _run(out)
    return out


def test_decisions_are_logged_and_change_no_result(run, tmp_path):
    plain = tmp_path / "plain"
    _run(plain, log_decisions=False)
    for agent in ("svm", "random_grasp"):
        logged, bare = _attempts(run, agent), _attempts(plain, agent)
        assert [_no_wall(r) for r in logged] == [_no_wall(r) for r in bare]
        assert all(len(r["decision"]["observation"]) == DIM and -1 <= r["decision"]["row"] < 8 for r in logged)
        assert "decision" not in bare[0]
    # the svm agent is the table's ranker, with the same memory: it always takes the first
    # row left (the rows it tried on the frame are out of the table)
    assert {r["decision"]["row"] for r in _attempts(run, "svm")} == {0}


def test_export_and_read_back(run, tmp_path):
    out = main(DatasetArgs(action="export", runs=[run], out=tmp_path / "ds"))
    svm = _attempts(run, "svm")
    assert out["episodes"] >= 3 and out["agents"][-1] == "svm"
    t = load_transitions(tmp_path / "ds")
    assert t["obs"].shape == (out["steps"], DIM) and t["next_obs"].shape == t["obs"].shape
    assert t["masks"][np.arange(len(t["actions"])), t["actions"]].all()  # every action a valid row
    # the svm episodes come back whole, in the logs' values
    n = len(svm)
    first = [np.asarray(r["decision"]["observation"], np.float32) for r in svm]
    ep_of = t["episode"]
    svm_eps = sorted(set(ep_of))[-3:]  # the runs' svm trials are exported after random_grasp's
    rows = np.flatnonzero(np.isin(ep_of, svm_eps))
    assert len(rows) == n
    np.testing.assert_array_equal(t["obs"][rows], np.stack(first))
    ends = [r for p in sorted((run / "attempts").glob("svm-*.jsonl")) for r in read_jsonl(p)
            if r["kind"] == "episode_end"]
    for e, end in zip(svm_eps, ends, strict=True):
        m = ep_of == e
        in_bin = end["counts"]["in_bin"] - end["counts_start"]["in_bin"]
        floor = end["counts"]["on_floor"] - end["counts_start"]["on_floor"]
        assert t["rewards"][m].sum() == pytest.approx(in_bin - ACTION_COST * m.sum() - DROP_PENALTY * floor)
        assert t["terminations"][m][-1] == (end["stop_reason"] == "cleared")
        assert t["terminations"][m][-1] != t["truncations"][m][-1] and not t["terminations"][m][:-1].any()
    from minari import MinariDataset

    meta = json.loads(MinariDataset(tmp_path / "ds" / "data").storage.metadata["description"])
    assert meta["action_cost"] == ACTION_COST and meta["runs"] == [str(run)]


def test_an_episode_ends_where_the_agent_leaves_the_table():
    obs = [0.0] * DIM
    c0 = {"in_bin": 0, "on_floor": 0, "on_table": 3}
    c1 = {"in_bin": 1, "on_floor": 0, "on_table": 2}
    recs = [{"kind": "attempt", "decision": {"observation": obs, "row": 2}, "counts": c1},
            {"kind": "attempt", "decision": {"observation": [1.0] * DIM, "row": -1}, "counts": c0},
            {"kind": "episode_end", "counts_start": c0, "seed": 5, "agent": "x"}]
    ep = episode_arrays(recs, 0.05, 0.5)
    assert ep["actions"].tolist() == [2] and ep["truncations"].tolist() == [True]
    assert ep["rewards"].tolist() == [pytest.approx(0.95)]
    np.testing.assert_array_equal(ep["observations"][1], np.ones(DIM, np.float32))  # the next frame, known
    recs[0]["decision"]["row"] = -1
    assert episode_arrays(recs, 0.05, 0.5) is None
    with pytest.raises(ValueError, match="expected a finished trial"):
        episode_arrays(recs[:2], 0.05, 0.5)
    recs[0]["decision"] = {"observation": [float("nan")] * DIM, "row": 0}
    with pytest.raises(ValueError, match="expected finite decision observations"):
        episode_arrays(recs, 0.05, 0.5)


def test_bad_inputs_are_refused(run, tmp_path):
    with pytest.raises(FileExistsError, match="expected a new dataset folder"):
        main(DatasetArgs(action="export", runs=[run], out=run))
    plain = tmp_path / "plain"
    _run(plain, log_decisions=False)
    with pytest.raises(ValueError, match="expected trials logged with --log-decisions"):
        main(DatasetArgs(action="export", runs=[plain], out=tmp_path / "none"))
    with pytest.raises(FileNotFoundError, match="expected a dataset folder"):
        load_transitions(tmp_path)


def test_the_pile_command_exports(run, tmp_path, capsys):
    from pile_task.cli import main as pile

    out = pile(["dataset", "export", "--runs", str(run), "--out", str(tmp_path / "cli")])
    assert out["episodes"] >= 3 and "wrote" in capsys.readouterr().out


def test_trials_hold_the_later_piles_out(run, tmp_path):
    out = main(DatasetArgs(action="export", runs=[run], out=tmp_path / "two", trials=2))
    seeds = set(load_transitions(tmp_path / "two")["episode"])
    full = main(DatasetArgs(action="export", runs=[run], out=tmp_path / "all"))
    assert out["episodes"] < full["episodes"] and len(seeds) == out["episodes"]
    with pytest.raises(ValueError, match="expected --trials >= 1"):
        main(DatasetArgs(action="export", runs=[run], out=tmp_path / "none", trials=0))
