"""pile train-rl offline: PPO on labelled scenes learns to pick the candidate that succeeded."""

import json

import numpy as np
import pytest

from agents.dataset import DatasetWriter
from pile_task.types import AFFORDANCES, FEATURE_NAMES
from train.rl import LabelledSceneEnv, TrainRLArgs, main


def _dataset(path, scenes=12, facets=4, seed=0):
    rng = np.random.default_rng(seed)
    with DatasetWriter(path) as w:
        for s in range(scenes):
            recs = []
            good = int(rng.integers(facets))
            for i in range(facets):
                f = rng.uniform(0, 0.2, size=len(FEATURE_NAMES))
                f[3] = 0.3 if i == good else 0.01  # height marks the one that works
                labels = {k: 0 for k in AFFORDANCES}
                labels["actionable"] = 1
                if i == good:
                    labels["grasp_s"] = 1
                recs.append({"scene_seed": s, "facet_index": i, "features": f.tolist(), "labels": labels,
                             "outcomes": {}, "purity": 1.0, "versions": {}})
            w.write_scene(s, recs)
    return path


def test_offline_env_rewards_the_labelled_outcome(tmp_path):
    env = LabelledSceneEnv(_dataset(tmp_path / "d.jsonl"), model_path=None, k=4, grasp_r_max_m=0.8)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    rewards = set()
    for a in range(4):
        env.reset(seed=1)
        _, r, term, trunc, info = env.step(a)
        assert term and not trunc
        rewards.add(round(r, 3))
    assert rewards <= {0.95, 0.15, -0.05}


@pytest.mark.slow
def test_ppo_offline_training_exports_a_loadable_policy(tmp_path):
    data = _dataset(tmp_path / "d.jsonl")
    out = main(TrainRLArgs(out=tmp_path / "p.json", data=data, model=None, timesteps=512, k=4,
                           mode="offline"))
    assert (tmp_path / "p.json").is_file()
    import agents

    agent = agents.make("rl", policy_path=tmp_path / "p.json")
    assert agent.k == 4
    assert 0.0 <= out["policy_first_choice_success"] <= 1.0


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="timesteps"):
        main(TrainRLArgs(out=tmp_path / "p.json", timesteps=0, model=None))
    with pytest.raises(FileNotFoundError, match="pile label"):
        main(TrainRLArgs(out=tmp_path / "p.json", data=tmp_path / "none.jsonl", model=None,
                         mode="offline"))
    with pytest.raises(ValueError, match="mode"):
        main(TrainRLArgs(out=tmp_path / "p.json", mode="bogus", model=None))
    for kw, match in (({"gamma": 2.0}, "--gamma a discount in"), ({"gamma": float("nan")}, "--gamma a finite"),
                      ({"learning_rate": 0.0}, "--learning-rate > 0"), ({"n_steps": 0}, "--n-steps an integer"),
                      ({"k": 0}, "--k an integer")):
        with pytest.raises(ValueError, match=match):  # a discount of 2 trained on
            main(TrainRLArgs(out=tmp_path / "p.json", model=None, **kw))
    assert not (tmp_path / "p.json").exists()


# ---- sim mode, on the deterministic FakeSession (the simulator's stand-in for speed) -------

def _fake_build(args_dict, index, stride):
    from agents.baselines import HeuristicAgent
    from pile_task.decision_env import PileDecisionEnv
    from tests.support.fake_session import FakeSession
    from train.rl import SeedSchedule

    class StrictEnv(PileDecisionEnv):
        def step(self, action):
            # masking must never let the policy pick an empty row
            assert not self._pairs or int(action) < len(self._pairs), "an invalid row was chosen"
            return super().step(action)

    env = StrictEnv(ranker=HeuristicAgent(), session=FakeSession(num_objects=4),
                    k=args_dict["k"], action_cap=args_dict["action_cap"])
    return SeedSchedule(env, args_dict["train_seed"], stride, index)


def _sim_args(tmp_path, name, **kw):
    base = dict(out=tmp_path / f"{name}.json", run_dir=tmp_path / name, model=None, mode="sim",
                timesteps=39, n_steps=13, batch_size=13, n_epochs=2, k=12, action_cap=8,
                workers=1)
    base.update(kw)
    return TrainRLArgs(**base)


def test_sim_training_resumed_equals_uninterrupted(tmp_path, monkeypatch):
    import tempfile

    from train.rl import train_sim

    scratch = tmp_path / "tmpdir"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    full = train_sim(_sim_args(tmp_path, "full"), build=_fake_build)
    assert not list(scratch.glob("SB3-*")), "SB3's default logger left folders in the temp dir"
    assert full["finished"] and full["updates"] == 3
    cut = train_sim(_sim_args(tmp_path, "cut", stop_after_updates=1), build=_fake_build)
    assert not cut["finished"] and not (tmp_path / "cut.json").exists()
    envs = json.loads((tmp_path / "cut" / "checkpoint.json").read_text())["envs"]
    assert envs[0]["actions"], "the checkpoint should fall mid-episode, so that resuming replays"
    # a killed run also leaves episode lines after its checkpoint: they are cut and rerun
    with open(tmp_path / "cut" / "episodes.jsonl", "a") as f:
        f.write('{"env": 0, "episode": 99, "return": 5.0}\n')
    res = train_sim(_sim_args(tmp_path, "cut", resume=True), build=_fake_build)
    assert res["finished"]
    a = json.loads((tmp_path / "full.json").read_text())
    b = json.loads((tmp_path / "cut.json").read_text())
    assert a["layers"] == b["layers"]
    # no wall time in the file: the resumed run writes the uninterrupted one's policy byte for byte
    assert (tmp_path / "full.json").read_bytes() == (tmp_path / "cut.json").read_bytes()
    assert full["train_wall_s_this_call"] > 0
    assert ((tmp_path / "full" / "episodes.jsonl").read_text()
            == (tmp_path / "cut" / "episodes.jsonl").read_text())
    assert (tmp_path / "full" / "learning_curve.png").stat().st_size > 5_000
    with pytest.raises(ValueError, match="other settings"):
        train_sim(_sim_args(tmp_path, "cut", resume=True, gamma=0.5), build=_fake_build)
    with pytest.raises(ValueError, match="other settings"):  # another cell
        train_sim(_sim_args(tmp_path, "cut", resume=True, rim_height_m=0.031), build=_fake_build)
    with pytest.raises(ValueError, match="--resume"):
        train_sim(_sim_args(tmp_path, "full"), build=_fake_build)


def test_resume_checks_the_models_content_and_the_checkpoint(tmp_path):
    """Another model under the same path was resumed on (a policy half trained on each
    ranker); a truncated checkpoint gave a raw JSONDecodeError, {} a KeyError."""
    from train.rl import train_sim

    model = tmp_path / "ranker.json"
    model.write_text('{"a": 1}')
    cut = _sim_args(tmp_path, "cut", model=model, stop_after_updates=1)
    assert not train_sim(cut, build=_fake_build)["finished"]
    ckpt = tmp_path / "cut" / "checkpoint.json"
    good = ckpt.read_text()
    assert len(json.loads(good)["settings"]["model_sha256"]) == 64
    model.write_text('{"a": 2}')
    with pytest.raises(ValueError, match="other settings"):
        train_sim(_sim_args(tmp_path, "cut", model=model, resume=True), build=_fake_build)
    for text, match in ((good[: len(good) // 2], "corrupt checkpoint"), ("{}", "without"),
                        ("[1]", "a JSON object")):
        ckpt.write_text(text)
        with pytest.raises(ValueError, match=match):
            train_sim(_sim_args(tmp_path, "cut", model=model, resume=True), build=_fake_build)
    # a checkpoint that did not keep the hash is refused by name
    old = json.loads(good)
    del old["settings"]["model_sha256"]
    ckpt.write_text(json.dumps(old))
    with pytest.raises(ValueError, match="model_sha256: not recorded"):
        train_sim(_sim_args(tmp_path, "cut", model=model, resume=True), build=_fake_build)
    with pytest.warns(UserWarning, match="no checkpoint"):
        train_sim(_sim_args(tmp_path, "typo", resume=True, stop_after_updates=1), build=_fake_build)


def test_warm_start_makes_the_greedy_policy_the_rankers_choice(tmp_path):
    import agents
    from train.rl import train_sim

    train_sim(_sim_args(tmp_path, "w", timesteps=13, learning_rate=0.0), build=_fake_build)
    agent = agents.make("rl", policy_path=tmp_path / "w.json")
    from tests.support.fake_session import FakeSession

    s = FakeSession(num_objects=4)
    s.reset(3)
    c = s.observe()
    assert agent.rank(c)[0] == agent.ranker.rank(c)[0]


def test_a_checkpoint_of_other_or_unrecorded_settings_is_refused_by_name():
    """Runs record their settings and the robot model; a checkpoint with another value, or
    without one, is not resumed, and the line says which setting."""
    from pile_task.constants import ROBOT_MODEL
    from train.rl_run import check_same_settings, run_settings

    now = run_settings(TrainRLArgs())
    assert now["robot_model"] == ROBOT_MODEL
    check_same_settings("the run", dict(now), now, "fix")
    with pytest.raises(ValueError, match=r"the run was made with other settings \(rim_height_m: 0.031 recorded"):
        check_same_settings("the run", {**now, "rim_height_m": 0.031}, now, "fix")
    with pytest.raises(ValueError, match=r"\(robot_model: not recorded \(made before it was\), .*\): fix"):
        check_same_settings("the run", {k: v for k, v in now.items() if k != "robot_model"}, now, "fix")


def test_init_policy_starts_ppo_from_an_offline_policy_and_resumes(tmp_path):
    """Online fine-tuning from an offline policy: at a learning rate of 0 PPO's exported actor
    is the offline policy's layers; the init file is part of the run's settings."""
    from agents.rl import load_policy, write_policy
    from pile_task.decision_env import ROW_DIM
    from train.rl import train_sim
    from train.row_scorer import block_layers

    k, h = 12, 4
    rng = np.random.default_rng(0)
    params = {"W1": rng.normal(size=(h, ROW_DIM)) * 0.1, "b1": rng.normal(size=h),
              "W2": rng.normal(size=(h, h)), "b2": rng.normal(size=h), "w3": rng.normal(size=h), "b3": 0.3}
    start = write_policy(block_layers(params, k), tmp_path / "offline.json", k, None)
    res = train_sim(_sim_args(tmp_path, "ft", init_policy=start, learning_rate=1e-9, timesteps=26), build=_fake_build)
    assert res["finished"]
    a, b = load_policy(start)["_layers"], load_policy(tmp_path / "ft.json")["_layers"]
    shapes = [(k * h, k * ROW_DIM + k), (k * h, k * h), (k, k * h)]
    assert [W.shape for W, _, _ in a] == [W.shape for W, _, _ in b] == shapes
    for (Wa, ba, _), (Wb, bb, _) in zip(a, b, strict=True):
        np.testing.assert_allclose(Wb, Wa, atol=1e-5)
        np.testing.assert_allclose(bb, ba, atol=1e-5)
    ckpt = json.loads((tmp_path / "ft" / "checkpoint.json").read_text())
    assert ckpt["settings"]["init_policy"] == str(start) and len(ckpt["settings"]["init_policy_sha256"]) == 64
    # resuming with another init file (or none) is another run
    cut = _sim_args(tmp_path, "cut", init_policy=start, stop_after_updates=1)
    assert not train_sim(cut, build=_fake_build)["finished"]
    with pytest.raises(ValueError, match="other settings"):
        train_sim(_sim_args(tmp_path, "cut", resume=True), build=_fake_build)
    assert train_sim(_sim_args(tmp_path, "cut", init_policy=start, resume=True), build=_fake_build)["finished"]


def test_a_wrong_init_policy_is_refused_before_any_env(tmp_path):
    from agents.rl import write_policy
    from pile_task.decision_env import ROW_DIM

    k = 12
    relu = [{"W": np.zeros((3, k * ROW_DIM + k)).tolist(), "b": [0.0] * 3, "act": "relu"},
            {"W": np.zeros((k, 3)).tolist(), "b": [0.0] * k, "act": "identity"}]
    bad = write_policy(relu, tmp_path / "relu.json", k, None)
    with pytest.raises(ValueError, match="tanh hidden layers"):
        main(_sim_args(tmp_path, "x", init_policy=bad))
    other_k = write_policy([{"W": np.zeros((3, 4 * ROW_DIM + 4)).tolist(), "b": [0.0] * 3, "act": "tanh"},
                            {"W": np.zeros((4, 3)).tolist(), "b": [0.0] * 4, "act": "identity"}],
                           tmp_path / "k4.json", 4, None)
    with pytest.raises(ValueError, match="k=12 rows, got k=4"):
        main(_sim_args(tmp_path, "x", init_policy=other_k))
    with pytest.raises(ValueError, match="--mode sim"):
        main(_sim_args(tmp_path, "x", init_policy=other_k, mode="dagger"))
    with pytest.raises(FileNotFoundError):
        main(_sim_args(tmp_path, "x", init_policy=tmp_path / "missing.json"))
    good = write_policy([{"W": np.zeros((3, k * ROW_DIM + k)).tolist(), "b": [0.0] * 3, "act": "tanh"},
                         {"W": np.zeros((k, 3)).tolist(), "b": [0.0] * k, "act": "identity"}],
                        tmp_path / "heuristic.json", k, None)
    ranker = tmp_path / "ranker.json"
    ranker.write_text('{"a": 1}')
    with pytest.raises(ValueError, match="whose rows came from the heuristic ranker"):
        main(_sim_args(tmp_path, "x", init_policy=good, model=ranker))
    assert not (tmp_path / "x").exists()
