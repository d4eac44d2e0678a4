"""DAgger from the lookahead (train/rl_imitation.py): the row scorer, its export, episodes
and resumable runs on the deterministic FakeSession; one slow run on the simulator."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pile_task.decision_env import ROW_DIM
from train.rl import TrainRLArgs
from train.rl_imitation import block_layers, dagger_episode, fit_row_scorer, row_logits, train_dagger


def _tables(n, k, seed=0):
    """Random tables with a known best row: the valid row with the largest column 3."""
    rng = np.random.default_rng(seed)
    rows = rng.normal(size=(n, k, ROW_DIM))
    valid = rng.integers(2, k + 1, size=n)
    mask = np.arange(k)[None, :] < valid[:, None]
    rows[~mask] = 0.0
    labels = np.argmax(np.where(mask, rows[:, :, 3], -np.inf), axis=1)
    obs = np.concatenate([rows.reshape(n, -1), mask.astype(float)], axis=1)
    return obs, labels


def test_the_row_scorer_learns_a_rule_and_is_deterministic():
    k = 6
    obs, y = _tables(400, k)
    p = fit_row_scorer(obs, y, k, epochs=300, seed=3)
    test_obs, test_y = _tables(200, k, seed=1)
    acc = np.mean(np.argmax(row_logits(p, test_obs, k), axis=1) == test_y)
    assert acc > 0.6, acc
    chance = np.mean(1.0 / test_obs[:, k * ROW_DIM:].sum(axis=1))
    assert acc > chance + 0.3
    assert fit_row_scorer(obs, y, k, epochs=300, seed=3) == p
    assert fit_row_scorer(obs, y, k, epochs=300, seed=4) != p
    # empty rows are never the argmax
    logits = row_logits(p, test_obs, k)
    assert np.isneginf(logits[test_obs[:, k * ROW_DIM:] == 0]).all()


def test_the_row_scorer_refuses_bad_input():
    k = 4
    obs, y = _tables(10, k)
    with pytest.raises(ValueError, match="expected observations of shape"):
        fit_row_scorer(obs[:, :-1], y, k)
    with pytest.raises(ValueError, match="integer labels"):
        fit_row_scorer(obs, y.astype(float), k)
    bad = y.copy()
    bad[0] = k - 1
    obs[0, k * ROW_DIM + k - 1] = 0.0  # the labelled row is empty
    with pytest.raises(ValueError, match="valid row"):
        fit_row_scorer(obs, bad, k)
    with pytest.raises(ValueError, match="at least one"):
        fit_row_scorer(obs[:0], y[:0], k)
    with pytest.raises(ValueError, match="hidden"):
        fit_row_scorer(*_tables(10, k), k, hidden=0)


def test_the_exported_policy_scores_as_the_row_scorer(tmp_path):
    from agents.rl import load_policy, policy_logits, write_policy

    k = 8
    obs, y = _tables(50, k)
    p = fit_row_scorer(obs, y, k, epochs=20)
    write_policy(block_layers(p, k), tmp_path / "p.json", k, None, training={"mode": "dagger"})
    doc = load_policy(tmp_path / "p.json")
    for o in obs[:10]:
        flat = policy_logits(doc, o)
        rows = row_logits(p, o[None], k)[0]
        ok = np.isfinite(rows)
        np.testing.assert_allclose(flat[ok], rows[ok], atol=1e-9)
    # the layers have the PPO actor's shape for 8 rows of 8 units
    assert [np.shape(layer["W"]) for layer in doc["layers"]] == [(64, k * ROW_DIM + k), (64, 64), (k, 64)]


# ---- episodes and runs on the FakeSession ---------------------------------------------------
def _fake_env(k=6, cap=12):
    from agents.baselines import HeuristicAgent
    from pile_task.decision_env import PileDecisionEnv
    from tests.support.fake_session import FakeSession

    class StrictEnv(PileDecisionEnv):
        def step(self, action):
            assert not self._pairs or int(action) < len(self._pairs), "an invalid row was chosen"
            return super().step(action)

    return StrictEnv(ranker=HeuristicAgent(), session=FakeSession(num_objects=4), k=k, action_cap=cap)


def _args(tmp_path, name, **kw):
    base = dict(out=tmp_path / f"{name}.json", run_dir=tmp_path / name, model=None, mode="dagger",
                k=6, action_cap=12, workers=1, dagger_iterations=3, dagger_episodes=3,
                dagger_epochs=30, lookahead_budget=6, train_seed=100_000)
    base.update(kw)
    return TrainRLArgs(**base)


def _fake_unit(args_dict, seed, beta, student, rng_seed, index):
    return index, dagger_episode(args_dict, seed, beta, student, rng_seed,
                                 env=_fake_env(args_dict["k"], args_dict["action_cap"]))


def test_an_expert_episode_labels_the_first_row_that_succeeds(tmp_path):
    d = dict(k=6, lookahead_budget=6)
    ep = dagger_episode(d, 7, 1.0, None, 0, env=_fake_env())
    assert ep["actions"] == len(ep["samples"]) and ep["samples"]
    for s in ep["samples"]:
        oks = [ok for _, ok in s["tried"]]
        assert [r for r, _ in s["tried"]] == list(range(len(s["tried"])))
        if s["label"] is None:
            assert not any(oks)
        else:
            assert oks[-1] and not any(oks[:-1]) and s["tried"][-1][0] == s["label"]
            assert s["action"] == s["label"]  # beta = 1 follows the expert
    # the same seed gives the same episode
    assert dagger_episode(d, 7, 1.0, None, 0, env=_fake_env()) == ep


def test_a_dagger_run_resumed_equals_an_uninterrupted_one(tmp_path):
    full = train_dagger(_args(tmp_path, "full"), unit=_fake_unit)
    assert len(full["iterations"]) == 3 and full["iterations"][0]["beta"] == 1.0
    assert full["iterations"][2]["beta"] == 0.25
    assert full["iterations"][1]["student_agreement_on_play"] is not None

    from eval.backends import run_units

    calls = {"n": 0}

    def dying(fn, units, workers=1, **kw):  # an interruption after 4 finished episodes
        for out in run_units(fn, units, workers=workers, **kw):
            calls["n"] += 1
            if calls["n"] > 4:
                raise KeyboardInterrupt
            yield out

    with pytest.raises(KeyboardInterrupt):
        train_dagger(_args(tmp_path, "cut"), run_units=dying, unit=_fake_unit)
    assert not (tmp_path / "cut.json").exists()
    with open(tmp_path / "cut" / "iter-01.jsonl", "a") as f:
        f.write('{"index": 2, "iter')  # a line cut by a kill
    with pytest.raises(ValueError, match="--resume"):
        train_dagger(_args(tmp_path, "cut"), unit=_fake_unit)
    played = []

    def counting(fn, units, workers=1, **kw):  # finishes the units in reverse order
        played.extend(u[-1] for u in units)
        return reversed(list(run_units(fn, units, workers=workers, **kw)))

    res = train_dagger(_args(tmp_path, "cut", resume=True), run_units=counting, unit=_fake_unit)
    # only what the interruption left: iteration 1's episodes 1 and 2, then iteration 2's
    assert played == [1, 2, 0, 1, 2]
    a = json.loads((tmp_path / "full.json").read_text())
    b = json.loads((tmp_path / "cut.json").read_text())
    assert a["layers"] == b["layers"]
    for it in range(3):
        assert (sorted((tmp_path / "full" / f"iter-{it:02d}.jsonl").read_text().splitlines())
                == sorted((tmp_path / "cut" / f"iter-{it:02d}.jsonl").read_text().splitlines()))
    assert res["iterations"] == full["iterations"]
    assert (tmp_path / "full" / "learning_curve.png").stat().st_size > 5_000
    with pytest.raises(ValueError, match="other settings"):
        train_dagger(_args(tmp_path, "cut", resume=True, dagger_beta=0.3), unit=_fake_unit)


def test_bad_dagger_settings(tmp_path):
    with pytest.raises(ValueError, match="dagger_episodes"):
        train_dagger(_args(tmp_path, "x", dagger_episodes=0), unit=_fake_unit)
    with pytest.raises(ValueError, match="dagger_beta"):
        train_dagger(_args(tmp_path, "y", dagger_beta=1.5), unit=_fake_unit)
    # refused before anything is simulated or written
    for kw, match in ((dict(dagger_lr=-0.01), "expected lr a finite number > 0"),
                      (dict(dagger_weight_decay=float("nan")), "weight_decay"),
                      (dict(k=0), "expected k an integer")):
        with pytest.raises(ValueError, match=match):
            train_dagger(_args(tmp_path, "w", **kw), unit=_fake_unit)
        assert not (tmp_path / "w").exists()
    obs, y = _tables(20, 4)
    with pytest.raises(ValueError, match="diverged"):
        fit_row_scorer(obs * 1e30, y, 4, lr=1e30, epochs=5)
    with pytest.raises(ValueError, match="hidden an integer"):
        fit_row_scorer(obs, y, 4, hidden=True)
    assert fit_row_scorer(obs, y, 4, hidden=np.int64(2), epochs=2)["b3"] is not None
    (tmp_path / "z").mkdir()
    (tmp_path / "z" / "settings.json").write_text("{}")
    with pytest.raises(ValueError, match="other settings"):
        train_dagger(_args(tmp_path, "z", resume=True), unit=_fake_unit)


def test_episode_files_drop_a_cut_last_line_and_refuse_a_corrupt_one(tmp_path):
    from train.rl_imitation import read_episodes

    p = tmp_path / "iter-00.jsonl"
    p.write_text('{"index": 1}\n{"index": 0}\n{"ind')
    assert sorted(read_episodes(p, repair=True)) == [0, 1]
    assert p.read_text() == '{"index": 1}\n{"index": 0}\n'  # safe to append to again
    p.write_text('{"index": 0}\nnot json\n{"index": 1}\n')
    with pytest.raises(ValueError, match="line 2: corrupt"):
        read_episodes(p)
    assert read_episodes(tmp_path / "none.jsonl") == {}


@pytest.mark.slow
def test_dagger_on_the_simulator_writes_a_policy_the_rl_agent_runs(tmp_path):
    from agents.rl import RLAgent
    from train.rl import main

    res = main(TrainRLArgs(mode="dagger", out=tmp_path / "p.json", run_dir=tmp_path / "run",
                           num_objects=2, dagger_iterations=2, dagger_episodes=1, dagger_epochs=20,
                           workers=1, train_seed=900_000))
    assert res["iterations"][1]["beta"] == 0.5
    ep = json.loads((tmp_path / "run" / "iter-00.jsonl").read_text().splitlines()[0])
    assert ep["objects_in_bin"] >= 1 and ep["lookaheads"] >= ep["actions"] - ep["labelled"]
    agent = RLAgent(policy_path=tmp_path / "p.json")
    assert agent.k == 8
    # the agent ranks a real frame's valid rows by the student's logits
    from pile_task.decision_env import candidate_table, flat_observation, ranked_rows, scaled_features
    from pile_task.interaction import SessionConfig, SimSession

    student = json.loads((tmp_path / "run" / "policy-01.json").read_text())
    session = SimSession(SessionConfig(num_objects=3))
    try:
        session.reset(900_010)
        cands = session.observe()
    finally:
        session.close()
    agent.reset(900_010)
    table, mask, pairs = candidate_table(cands, ranked_rows(cands, agent.ranker),
                                         scaled_features(agent.ranker, cands.features), agent.k)
    logits = row_logits(student, flat_observation(table, mask)[None], agent.k)[0]
    want = [pairs[r] for r in np.argsort(-logits, kind="stable") if mask[r] > 0]
    assert len(want) >= 2 and agent.rank(cands)[: len(want)] == want


def test_cross_validated_agreement_holds_piles_out():
    from train.rl_imitation import grouped_cv_agreement

    k = 4
    episodes = []
    for j in range(6):
        obs, y = _tables(30, k, seed=j)
        episodes.append({"samples": [{"obs": o.tolist(), "label": int(t)} for o, t in zip(obs, y, strict=True)]
                         + [{"obs": obs[0].tolist(), "label": None}]})
    cv = grouped_cv_agreement(episodes, k, folds=3, epochs=150)
    assert cv["tables"] == 180
    assert cv["ranker_first_row"] == pytest.approx(
        np.mean([s["label"] == 0 for e in episodes for s in e["samples"] if s["label"] is not None]))
    assert cv["student"] > cv["ranker_first_row"] + 0.2  # the rule is learnable across piles
    with pytest.raises(ValueError, match="folds"):
        grouped_cv_agreement(episodes[:2], k, folds=3)
