"""train/rl_ray.py: pile train-rl --backend ray steps its envs in Ray actors on a real local
cluster and trains the same policy as the process pool."""

import json
import sys

import pytest

from train.rl import TrainRLArgs, main, train_sim

ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")


def _fake_build(args_dict, index, stride):
    from agents.baselines import HeuristicAgent
    from pile_task.decision_env import PileDecisionEnv
    from tests.support.fake_session import FakeSession
    from train.rl import SeedSchedule

    env = PileDecisionEnv(ranker=HeuristicAgent(), session=FakeSession(num_objects=4),
                          k=args_dict["k"], action_cap=args_dict["action_cap"])
    return SeedSchedule(env, args_dict["train_seed"], stride, index)


def _args(tmp_path, name, **kw):
    base = dict(out=tmp_path / f"{name}.json", run_dir=tmp_path / name, model=None, mode="sim",
                timesteps=52, n_steps=13, batch_size=13, n_epochs=2, k=12, action_cap=8, workers=2)
    base.update(kw)
    return TrainRLArgs(**base)


@pytest.fixture
def by_value():
    """This module's functions travel to the Ray workers by value (they cannot import test modules)."""
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


@pytest.mark.slow
def test_ppo_on_ray_actors_trains_as_the_process_pool_and_resumes_on_it(tmp_path, by_value):
    """Interrupted after its first update on Ray, resumed on the pool: the policy file and the
    episode log of an uninterrupted pool run, byte for byte (one Ray start keeps it short)."""
    pool = train_sim(_args(tmp_path, "pool"), build=_fake_build)
    cut = train_sim(_args(tmp_path, "ray", backend="ray", stop_after_updates=1), build=_fake_build)
    assert pool["finished"] and pool["updates"] == 2 and not cut["finished"]
    assert not ray.is_initialized()  # the local cluster it started is shut down
    assert json.loads((tmp_path / "ray" / "checkpoint.json").read_text())["updates"] == 1
    assert train_sim(_args(tmp_path, "ray", resume=True), build=_fake_build)["finished"]
    assert (tmp_path / "pool.json").read_bytes() == (tmp_path / "ray.json").read_bytes()
    assert ((tmp_path / "pool" / "episodes.jsonl").read_text()
            == (tmp_path / "ray" / "episodes.jsonl").read_text())


def test_an_address_without_ray_backend_is_refused(tmp_path):
    with pytest.raises(ValueError, match="--address is for --backend ray"):
        main(_args(tmp_path, "x", address="127.0.0.1:6379"))
    with pytest.raises(ValueError, match="backend"):
        main(_args(tmp_path, "x", backend="slurm"))
