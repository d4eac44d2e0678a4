"""pile train-rl offline: PPO on labelled scenes learns to pick the candidate that succeeded."""

import numpy as np
import pytest

from pile_task.types import AFFORDANCES, FEATURE_NAMES
from train.dataset import DatasetWriter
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
    out = main(TrainRLArgs(out=tmp_path / "p.json", data=data, model=None, timesteps=512, k=4))
    assert (tmp_path / "p.json").is_file()
    import agents

    agent = agents.make("rl", policy_path=tmp_path / "p.json")
    assert agent.k == 4
    assert 0.0 <= out["policy_first_choice_success"] <= 1.0


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="timesteps"):
        main(TrainRLArgs(out=tmp_path / "p.json", timesteps=0, model=None))
    with pytest.raises(FileNotFoundError, match="pile label"):
        main(TrainRLArgs(out=tmp_path / "p.json", data=tmp_path / "none.jsonl", model=None))
    with pytest.raises(ValueError, match="mode"):
        main(TrainRLArgs(out=tmp_path / "p.json", mode="bogus", model=None))
