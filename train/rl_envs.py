"""The environments of ``pile train-rl``: whole pile-clearing episodes in the simulator on a
schedule of training pile seeds (:class:`SeedSchedule` around ``PileDecisionEnv``), or one
decision per scene of the self-labelled dataset (:class:`LabelledSceneEnv`), and the vector
env that runs them (in worker processes when there is more than one)."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pile_task.types import ACTIONS, AFFORDANCES, GRASPS, CandidateSet, Facet

__all__ = ["LabelledSceneEnv", "SeedSchedule"]


def _dummy_facet(i: int, features: np.ndarray) -> Facet:
    return Facet(mask=np.zeros((1, 1), bool), points_world=np.zeros((1, 3)), cog=np.zeros(3),
                 axes=np.eye(3)[:2], lengths=np.asarray(features[4:6], float), normal=np.array([0, 0, 1.0]),
                 index=i)


def _ranker(model_path):
    if model_path is None:
        from agents.baselines import HeuristicAgent

        return HeuristicAgent()
    from agents.decision import default_ranker

    return default_ranker(model_path)


class LabelledSceneEnv(gym.Env):
    """One decision per episode over a labelled scene (offline mode: see :mod:`train.rl`).

    Every scene of the dataset becomes a candidate set whose outcome of each (facet, action)
    is its label; an episode draws a scene, the policy chooses one row of the ranker's top
    ``k``, and the reward is that row's outcome less ``action_cost``.

    Parameters
    ----------
    data_path : path-like
        A labelled dataset (:mod:`agents.dataset`).
    model_path : path-like or None
        The ranker's SVM model (None: the heuristic ranks).
    k : int
        Rows of the table.
    action_cost : float
        Reward subtracted from every decision.
    grasp_r_max_m : float, optional
        Facets farther from the base than this lie outside the graspable zone (default:
        the robot's graspable radius).
    move_reward : float
        Reward of a successful push or pull (a grasp earns 1).
    """

    metadata = {"render_modes": []}

    def __init__(self, data_path, model_path=None, k: int = 8, action_cost: float = 0.05,
                 grasp_r_max_m: float | None = None, move_reward: float = 0.2):
        from agents.dataset import load_dataset
        from pile_task.decision_env import OBS_BOUND, ROW_DIM

        X, Y, meta = load_dataset(data_path)
        if len(X) == 0:
            raise ValueError(f"dataset {data_path} has no facets")
        if grasp_r_max_m is None:
            from pile_task.robot.kinematics import graspable_radii_cached

            grasp_r_max_m = graspable_radii_cached()[1]
        self.scenes = []
        by_seed: dict[int, list[int]] = {}
        for j, m in enumerate(meta):
            by_seed.setdefault(int(m["scene_seed"]), []).append(j)
        for seed in sorted(by_seed):
            rows = by_seed[seed]
            feats = X[rows]
            # success of each (facet, action) in ACTIONS order, from the labels
            succ = np.stack([Y[rows, AFFORDANCES.index(a)] == 1 for a in ACTIONS], axis=1)
            # distance (feature 2) from the base stands in for the zone flag (COG near the table)
            zone = feats[:, 2] <= grasp_r_max_m
            cands = CandidateSet(facets=[_dummy_facet(i, f) for i, f in enumerate(feats)],
                                 features=feats, in_graspable_zone=zone)
            self.scenes.append((cands, succ))
        self.ranker = _ranker(model_path)
        self.k = int(k)
        self.action_cost = float(action_cost)
        self.move_reward = float(move_reward)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(self.k * ROW_DIM + self.k,),
                                            dtype=np.float32)
        self.action_space = spaces.Discrete(self.k)

    def table(self, cands: CandidateSet):
        """The decision env's ``(table, mask, pairs)`` of a scene, ranked by this env's ranker."""
        from pile_task.decision_env import candidate_table, ranked_rows, scaled_features

        return candidate_table(cands, ranked_rows(cands, self.ranker),
                               scaled_features(self.ranker, cands.features), self.k)

    def reset(self, *, seed=None, options=None):
        """Draw a scene; returns its flat observation and an empty info."""
        from pile_task.decision_env import flat_observation

        super().reset(seed=seed)
        self._scene = self.scenes[int(self.np_random.integers(len(self.scenes)))]
        table, self._mask, self._pairs = self.table(self._scene[0])
        return flat_observation(table, self._mask), {}

    def action_masks(self) -> np.ndarray:
        """The valid rows (every row when a scene has none, so the policy can still act)."""
        m = np.asarray(self._mask, bool)
        return m if m.any() else np.ones_like(m)

    def step(self, action):
        """Judge the chosen row by its label; the episode ends and the next scene is drawn."""
        a = int(action)
        if not self._pairs:
            return self.reset()[0], 0.0, False, True, {}
        if a >= len(self._pairs):
            a = 0
        i, act = self._pairs[a]
        ok = bool(self._scene[1][i, ACTIONS.index(act)])
        gain = (1.0 if act in GRASPS else self.move_reward) if ok else 0.0
        obs, _ = self.reset()
        return obs, gain - self.action_cost, True, False, {"success": ok}


class SeedSchedule(gym.Wrapper):
    """Gives episode ``j`` of env ``index`` the pile seed ``first + j * stride + index``
    (whatever seed the vector env passes), sums each episode's return and reports the
    finished episode in ``info["pile_episode"]``. Its state (episode count, actions of the
    episode in progress) is what a checkpoint needs to replay the env."""

    def __init__(self, env: gym.Env, first: int, stride: int, index: int) -> None:
        super().__init__(env)
        self.first, self.stride, self.index = int(first), int(stride), int(index)
        self.episode = -1
        self.actions: list[int] = []
        self._return = 0.0

    def seed_of(self, episode: int) -> int:
        """The pile seed of episode ``episode`` of this env."""
        return self.first + int(episode) * self.stride + self.index

    def reset(self, *, seed=None, options=None):
        """Start the next episode on its scheduled pile (``seed`` is ignored)."""
        self.episode += 1
        self.actions, self._return = [], 0.0
        return self.env.reset(seed=self.seed_of(self.episode), options=options)

    def step(self, action):
        """Step the env; a finished episode is reported in ``info["pile_episode"]``."""
        obs, r, term, trunc, info = self.env.step(action)
        self.actions.append(int(np.asarray(action).reshape(-1)[0]))
        self._return += float(r)
        if term or trunc:
            counts = info.get("counts", {})
            info = {**info, "pile_episode": {
                "env": self.index, "episode": self.episode, "seed": self.seed_of(self.episode),
                "return": self._return, "actions": len(self.actions),
                "objects_in_bin": int(counts.get("in_bin", 0)),
                "cleared": bool(term)}}
        return obs, r, term, trunc, info

    def action_masks(self) -> np.ndarray:
        """The wrapped decision env's valid rows."""
        return self.env.unwrapped.action_masks()

    def replay(self, episode: int, actions: list[int]):
        """Reset to ``episode`` and take ``actions``: the env as a checkpoint left it."""
        self.episode = int(episode) - 1
        obs, _ = self.reset()
        for a in actions:
            obs, _, term, trunc, _ = self.step(a)
            if term or trunc:
                raise RuntimeError(f"replay of env {self.index} episode {episode} ended early: "
                                   "the simulator gave another result than when it was logged")
        return obs

    def state(self) -> dict:
        """What a checkpoint keeps of this env: its episode and that episode's actions so far."""
        return {"episode": self.episode, "actions": list(self.actions)}


def make_sim_env(args_dict: dict, index: int, stride: int):
    """Env ``index`` of ``stride`` for sim and dagger mode: a ``PileDecisionEnv`` on its own
    simulator session, its ranker that of ``args_dict["model"]``, on the training pile seeds
    of :class:`SeedSchedule`.

    Parameters
    ----------
    args_dict : dict
        :class:`train.rl.TrainRLArgs` as a dict (paths as text).
    index, stride : int
        This env's index and the number of envs.
    """
    from pile_task.decision_env import PileDecisionEnv
    from pile_task.interaction import SessionConfig, SimSession
    from pile_task.runtime import freeze_long_lived_objects

    session = SimSession(SessionConfig(objects=args_dict["objects"],
                                       num_objects=args_dict["num_objects"],
                                       layout=args_dict["layout"],
                                       rim_height_m=float(args_dict["rim_height_m"])))
    freeze_long_lived_objects()  # this env's process keeps the session to the end
    env = PileDecisionEnv(ranker=_ranker(args_dict["model"]), session=session, k=args_dict["k"],
                          action_cap=args_dict["action_cap"], action_cost=args_dict["action_cost"])
    return SeedSchedule(env, args_dict["train_seed"], stride, index)


class _EnvFactory:
    """Picklable env constructor for SubprocVecEnv (and the tests' fake sessions)."""

    def __init__(self, build, args_dict: dict, index: int, stride: int) -> None:
        self.build, self.args_dict, self.index, self.stride = build, args_dict, index, stride

    def __call__(self):
        from pile_task.runtime import limit_threads

        limit_threads(1)  # a subprocess env computes as a pool worker does
        return self.build(self.args_dict, self.index, self.stride)


def vec_env(args, build) -> Any:
    """The vector env of ``args.workers`` envs made by ``build(args_dict, index, stride)``:
    each in a Ray actor with ``args.backend == "ray"``, else in a spawned process of its own
    when there are more than one."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    d = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(args).items()}
    n = int(args.workers)
    fns = [_EnvFactory(build, d, i, n) for i in range(n)]
    if args.backend == "ray":
        from train.rl_ray import RayVecEnv

        return RayVecEnv(fns, address=args.address)
    return SubprocVecEnv(fns, start_method="spawn") if n > 1 else DummyVecEnv(fns)
