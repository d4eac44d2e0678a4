"""The decision-level env PileClearDecision-v0 (over the toy FakeSession: fast)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import agents  # noqa: F401  (registers PileClearDecision-v0 with its default ranker)
import pile_task.decision_env as de
from agents.baselines import HeuristicAgent
from tests.support.fake_session import FakeSession


def make(**kw):
    return gym.make("PileClearDecision-v0", session=FakeSession(num_objects=5), **kw).unwrapped


def test_passes_gymnasium_env_checker():
    check_env(make(action_cap=10), skip_render_check=True)


def test_observation_layout_and_mask():
    env = make(k=6)
    obs, info = env.reset(seed=1)
    assert obs.shape == (6 * de.ROW_DIM + 6,)
    mask = obs[-6:]
    assert set(np.unique(mask)) <= {0.0, 1.0}
    assert int(mask.sum()) == info["n_candidates"] == min(6, len(env._pairs))
    table = obs[:-6].reshape(6, de.ROW_DIM)
    onehots = table[mask > 0, de.N_FEATURES:de.N_FEATURES + 4]
    assert np.all(onehots.sum(axis=1) == 1)
    assert np.all(np.abs(obs) <= de.OBS_BOUND)


def test_episode_ends_and_rewards_count_objects():
    env = make(action_cap=40)
    env.reset(seed=2)
    total, steps = 0.0, 0
    in_bin_before = env.session.counts()["in_bin"]
    while True:
        obs, r, term, trunc, info = env.step(0)
        total += r
        steps += 1
        if term or trunc:
            break
    c = info["counts"]
    assert term == (c["on_table"] == 0)
    expected = (c["in_bin"] - in_bin_before) - 0.05 * steps - 0.5 * c["on_floor"]
    assert total == pytest.approx(expected, abs=1e-6)


def test_invalid_row_is_penalised_and_bad_action_refused():
    env = make(k=50)
    env.reset(seed=3)
    n = len(env._pairs)
    assert n < 50
    _, r, *_ = env.step(49)
    assert r <= -0.1 - 0.05 + 1.0 + 1e-9  # at most one object gained, minus both costs
    with pytest.raises(ValueError, match="expected an integer action"):
        env.step(50)


def test_planning_failure_masks_the_row():
    sess = FakeSession(num_objects=4, p_planning_failure=1.0)
    env = de.PileDecisionEnv(ranker=HeuristicAgent(), session=sess, k=8)
    env.reset(seed=4)
    first = env._pairs[0]
    env.step(0)
    assert first not in env._pairs


@pytest.mark.slow
def test_real_decision_env_passes_gymnasium_and_sb3_checkers():
    """The env on the simulator itself (not the fake session): identical seeds and actions
    give identical observations, rewards and infos (the wall time is kept out of the info)."""
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("PileClearDecision-v0")
    try:
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
        assert env.unwrapped.last_wall_s is None or env.unwrapped.last_wall_s >= 0
    finally:
        env.close()


def test_the_ranker_is_a_parameter_and_is_told_every_outcome():
    class Spy(HeuristicAgent):
        def __init__(self):
            super().__init__()
            self.seen, self.resets = [], []

        def reset(self, seed):
            self.resets.append(seed)
            super().reset(seed)

        def observe(self, cands, i, a, outcome):
            self.seen.append((i, a, outcome.status))
            super().observe(cands, i, a, outcome)

    spy = Spy()
    env = de.PileDecisionEnv(ranker=spy, session=FakeSession(num_objects=4), k=4)
    env.reset(seed=7)
    _, _, _, _, info = env.step(0)
    assert spy.resets == [7] and spy.seen == [(info["facet_index"], info["action"],
                                               info["outcome"]["status"])]
    with pytest.raises(ValueError, match="expected a ranker"):
        de.PileDecisionEnv(session=FakeSession(num_objects=4))


def test_action_masks_match_the_valid_rows_and_nan_is_refused():
    env = make(k=50)
    env.reset(seed=3)
    m = env.action_masks()
    assert m.dtype == bool and m.sum() == len(env._pairs) < 50
    with pytest.raises(ValueError, match="expected an integer action"):
        env.step(np.nan)


def test_seed_range_keeps_training_piles_apart():
    env = make(seed_range=(100_000, 100_010))
    env.reset(seed=None)
    for _ in range(5):
        env.reset()
        assert 100_000 <= env.pile_seed < 100_010
    with pytest.raises(ValueError, match="seed_range"):
        make(seed_range=(5, 5))
    # beyond numpy's seeds (failed at the first reset), fractions (truncated), not a pair
    for bad in ((0, 2**40), (0.5, 10.7), (1, 2, 3), (True, 5)):
        with pytest.raises(ValueError, match="seed_range"):
            make(seed_range=bad)


def test_action_masks_before_the_first_reset():
    """action_masks() raised AttributeError before a reset; now no row holds a candidate,
    so all are allowed (the next step ends the episode, as with an empty pile)."""
    env = make(k=4)
    assert env.action_masks().tolist() == [True] * 4


@pytest.mark.parametrize("action", [1.7, -0.5, 2.9, np.float32(0.25)])
def test_a_fractional_action_is_refused(action):
    """1.7 ran row 1 and -0.5 row 0: no such actions are in Discrete(k)."""
    env = make(k=6)
    env.reset(seed=1)
    with pytest.raises(ValueError, match="expected an integer action"):
        env.step(action)
    env.step(np.float64(1.0))  # a float that is an integer is row 1


def test_a_step_after_the_end_asks_for_a_reset():
    env = make(action_cap=1)
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(0)  # never reset
    env.reset(seed=2)
    *_, term, trunc, _ = env.step(0)
    assert term or trunc
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(0)
    env.reset(seed=2)
    env.step(0)


@pytest.mark.parametrize("kw, match", [(dict(k=2.5), "k an integer"), (dict(k=0), "k an integer"),
                                       (dict(action_cap=0), "action_cap an integer"),
                                       (dict(action_cost=float("nan")), "action_cost a finite"),
                                       (dict(drop_penalty="0.5"), "drop_penalty a finite")])
def test_bad_settings_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        make(**kw)
