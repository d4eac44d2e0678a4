"""train/rl_fqi.py: fitted Q-iteration over candidate rows learns the value of a delayed
reward, which the one-step scorer cannot see, and its policy is written as the others."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pile_task.decision_env import ROW_DIM
from train.rl_fqi import fit_fqi, q_values

K = 2
DIM = K * ROW_DIM + K


def _obs(kind_a: float, kind_b: float, valid=(1, 1)) -> np.ndarray:
    o = np.zeros(DIM, np.float32)
    o[0], o[ROW_DIM] = kind_a, kind_b  # the first feature tells the two rows apart
    o[K * ROW_DIM:] = valid
    return o


def _chain(n: int = 200, seed: int = 0) -> dict:
    """Two-step episodes: row 0 (feature +1) pays 0.3 now and ends; row 1 (feature -1) pays
    nothing now but leads to a table whose row pays 1.0. Both were logged equally often."""
    rng = np.random.default_rng(seed)
    obs, nxt, act, rew, term = [], [], [], [], []
    for _ in range(n):
        a = int(rng.integers(2))
        start = _obs(1.0, -1.0)
        if a == 0:
            obs.append(start), nxt.append(np.zeros(DIM, np.float32)), act.append(0), rew.append(0.3), term.append(True)
        else:
            later = _obs(0.5, 0.5, valid=(1, 0))
            obs += [start, later]
            nxt += [later, np.zeros(DIM, np.float32)]
            act += [1, 0]
            rew += [0.0, 1.0]
            term += [False, True]
    obs, nxt = np.stack(obs), np.stack(nxt)
    return dict(obs=obs, next_obs=nxt, actions=np.array(act), rewards=np.array(rew, float),
                terminations=np.array(term), truncations=np.zeros(len(act), bool),
                masks=obs[:, -K:] > 0.5, next_masks=nxt[:, -K:] > 0.5)


def test_a_discount_above_zero_prefers_the_delayed_reward():
    t = _chain()
    start = _obs(1.0, -1.0)[None]
    myopic = fit_fqi(t, K, gamma=0.0, iterations=1, epochs=400, cql_alpha=0.0)
    ahead = fit_fqi(t, K, gamma=0.9, iterations=6, epochs=400, cql_alpha=0.0)
    assert np.argmax(q_values(myopic, start, K)[0]) == 0  # 0.3 now beats 0 now
    assert np.argmax(q_values(ahead, start, K)[0]) == 1  # 0.9 * 1.0 later beats 0.3 now
    assert len(ahead["iterations"]) == 6


def test_bad_settings_and_data_are_refused():
    t = _chain(20)
    with pytest.raises(ValueError, match="expected gamma in"):
        fit_fqi(t, K, gamma=1.0)
    with pytest.raises(ValueError, match="expected cql_alpha >= 0"):
        fit_fqi(t, K, cql_alpha=-1.0)
    bad = dict(t, actions=np.where(t["actions"] == 0, 1, t["actions"]))
    bad["obs"] = bad["obs"].copy()
    bad["obs"][:, -1] = 0.0  # row 1 empty everywhere
    with pytest.raises(ValueError, match="valid rows"):
        fit_fqi(bad, K)


def test_the_policy_file_is_written_as_the_others(tmp_path):
    """Fake-session episodes logged with --log-decisions, exported, fitted: the rl agent loads
    the policy and ranks a fake pile with it (the format, not the task, is under test)."""
    pytest.importorskip("minari")
    from agents import make
    from eval.evaluate import main as eval_main
    from eval.run_config import EvalArgs
    from pile_task.resources import SHIPPED_SVM
    from tests.support.fake_session import make_fake_session
    from train.offline_dataset import DatasetArgs
    from train.offline_dataset import main as export
    from train.rl import TrainRLArgs
    from train.rl import main as train_main

    with pytest.raises(ValueError, match="expected at least one dataset folder"):
        train_main(TrainRLArgs(mode="fqi", out=tmp_path / "p.json"))
    run = tmp_path / "run"
    eval_main(EvalArgs(agents="svm,heuristic", trials=3, seed=0, num_objects=4, out=run, progress=False,
                       log_decisions=True), session_factory=make_fake_session)
    export(DatasetArgs(action="export", runs=[run], out=tmp_path / "ds"))
    out = train_main(TrainRLArgs(mode="fqi", dataset=(tmp_path / "ds",), out=tmp_path / "fqi.json",
                                 fqi_iterations=2, fqi_epochs=50))
    assert out["transitions"] > 0 and len(out["iterations"]) == 2
    policy = json.loads((tmp_path / "fqi.json").read_text())
    assert policy["training"]["mode"] == "fqi" and policy["k"] == 8
    agent = make("rl", policy_path=tmp_path / "fqi.json", model_path=SHIPPED_SVM)
    sess = make_fake_session(EvalArgs(num_objects=4, out=tmp_path))
    sess.reset(7)
    agent.reset(7)
    ranked = agent.rank(sess.observe())
    assert ranked and all(a in ("grasp_p", "grasp_s", "push", "pull") for _, a in ranked)
