"""Train the RL ordering agent with stable-baselines3 PPO (``pile train-rl``).

Two environments, same observation and action (:mod:`pile_task.decision_env`):

- ``offline`` (default): scenes of the self-labelled dataset, where the outcome of every
  (facet, action) from the same simulator state is known. Each episode is one decision:
  pick one of the top K proposals; reward 1 for a successful grasp (an object in the bin),
  ``move_reward`` for a successful push or pull (preparatory: nothing leaves the table),
  minus ``action_cost``. A contextual bandit over real simulator outcomes: fast to train.
  (With ``move_reward`` = 1 the policy learned to pull, the easiest success, and put fewer
  objects in the bin than the SVM ranking it chose from.)
- ``online``: ``PileClearDecision-v0`` on the simulator itself, whole pile-clearing
  episodes (slow: seconds per step on a CPU); use it to fine-tune.

The trained actor is exported to JSON (:func:`agents.rl.export_policy`); the SB3 zip is
kept beside it for resuming training only (it is never loaded by the agent).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from pile_task.types import ACTIONS, AFFORDANCES, GRASPS, CandidateSet, Facet


@dataclass
class TrainRLArgs:
    """Arguments of ``pile train-rl``."""

    out: Path = Path("assets/models/rl_policy.json")
    """exported policy (JSON)"""
    data: Path = Path("assets/data/affordances.jsonl")
    """labelled dataset (offline mode)"""
    model: Path | None = Path("assets/models/svm_default.json")
    """SVM model of the proposal ranking (None: the heuristic proposes)"""
    mode: str = "offline"
    """offline (dataset scenes) or online (the simulator)"""
    timesteps: int = 20000
    k: int = 8
    seed: int = 0
    action_cost: float = 0.05
    move_reward: float = 0.2
    """offline reward of a successful push or pull (a grasp into the bin earns 1)"""
    progress: bool = False


def _dummy_facet(i: int, features: np.ndarray) -> Facet:
    return Facet(mask=np.zeros((1, 1), bool), points_world=np.zeros((1, 3)), cog=np.zeros(3),
                 axes=np.eye(3)[:2], lengths=np.asarray(features[4:6], float), normal=np.array([0, 0, 1.0]),
                 index=i)


class LabelledSceneEnv(gym.Env):
    """One decision per episode over a labelled scene (see the module docstring)."""

    metadata = {"render_modes": []}

    def __init__(self, data_path, model_path=None, k: int = 8, action_cost: float = 0.05,
                 grasp_r_max_m: float | None = None, move_reward: float = 0.2):
        from pile_task.decision_env import OBS_BOUND, ROW_DIM, Proposer
        from train.dataset import load_dataset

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
        self.proposer = Proposer(model_path)
        self.k = int(k)
        self.action_cost = float(action_cost)
        self.move_reward = float(move_reward)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, shape=(self.k * ROW_DIM + self.k,),
                                            dtype=np.float32)
        self.action_space = spaces.Discrete(self.k)

    def reset(self, *, seed=None, options=None):
        from pile_task.decision_env import candidate_table, flat_observation

        super().reset(seed=seed)
        self._scene = self.scenes[int(self.np_random.integers(len(self.scenes)))]
        table, mask, self._pairs = candidate_table(self._scene[0], self.proposer, self.k)
        return flat_observation(table, mask), {}

    def step(self, action):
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


def main(args: TrainRLArgs) -> dict:
    """Train PPO and export the policy; returns training figures and a markdown line."""
    from stable_baselines3 import PPO

    from agents.rl import export_policy

    if args.timesteps < 1:
        raise ValueError(f"expected timesteps >= 1, got {args.timesteps}")
    model_path = str(args.model) if args.model is not None else None
    if model_path is not None and not Path(model_path).is_file():
        raise FileNotFoundError(f"no SVM model at {model_path} (train one with `pile train-svm`)")
    if args.mode == "offline":
        if not Path(args.data).is_file():
            raise FileNotFoundError(f"no dataset at {args.data} (make one with `pile label`)")
        env = LabelledSceneEnv(args.data, model_path, args.k, args.action_cost, move_reward=args.move_reward)
        n_steps = 256
    elif args.mode == "online":
        from pile_task.decision_env import PileDecisionEnv

        env = PileDecisionEnv(model_path=model_path, k=args.k, action_cost=args.action_cost)
        n_steps = 64
    else:
        raise ValueError(f"expected mode 'offline' or 'online', got {args.mode!r}")
    t0 = time.perf_counter()
    ppo = PPO("MlpPolicy", env, n_steps=n_steps, batch_size=64, learning_rate=3e-4, gamma=0.9,
              seed=args.seed, verbose=0, device="cpu", policy_kwargs=dict(net_arch=[64, 64]))
    ppo.learn(total_timesteps=args.timesteps, progress_bar=args.progress)
    wall = time.perf_counter() - t0
    # Evaluate greedily on the training distribution: success rate of the chosen candidate.
    stats = {}
    if args.mode == "offline":
        from agents.rl import load_policy, policy_logits

        out_tmp = export_policy(ppo, Path(args.out), args.k, model_path,
                                training={"mode": args.mode, "timesteps": args.timesteps})
        doc = load_policy(out_tmp)
        hits = first = hits_g = first_g = 0
        for cands, succ in env.scenes:
            from pile_task.decision_env import candidate_table, flat_observation

            table, mask, pairs = candidate_table(cands, env.proposer, env.k)
            if not pairs:
                continue
            logits = np.where(mask > 0, policy_logits(doc, flat_observation(table, mask)), -np.inf)
            i, a = pairs[int(np.argmax(logits))]
            hits += bool(succ[i, ACTIONS.index(a)])
            hits_g += bool(succ[i, ACTIONS.index(a)]) and a in GRASPS
            i0, a0 = pairs[0]
            first += bool(succ[i0, ACTIONS.index(a0)])
            first_g += bool(succ[i0, ACTIONS.index(a0)]) and a0 in GRASPS
        n = len(env.scenes)
        stats = {"policy_first_choice_success": hits / n, "proposal_first_choice_success": first / n,
                 "policy_first_choice_grasp_success": hits_g / n,
                 "proposal_first_choice_grasp_success": first_g / n, "scenes": n}
    training = {"mode": args.mode, "timesteps": args.timesteps, "seed": args.seed,
                "move_reward": args.move_reward,
                "train_wall_s": wall, **stats,
                "data": str(args.data) if args.mode == "offline" else None}
    export_policy(ppo, Path(args.out), args.k, model_path, training=training)
    ppo.save(str(Path(args.out).with_suffix(".sb3.zip")))
    md = (f"PPO ({args.mode}, {args.timesteps} steps, {wall:.0f} s) -> {args.out}"
          + (f"; first-choice success on the labelled scenes: policy "
             f"{100 * stats['policy_first_choice_success']:.0f} % vs proposal "
             f"{100 * stats['proposal_first_choice_success']:.0f} %; successful grasp: policy "
             f"{100 * stats['policy_first_choice_grasp_success']:.0f} % vs proposal "
             f"{100 * stats['proposal_first_choice_grasp_success']:.0f} % ({stats['scenes']} scenes)"
             if stats else ""))
    return {**training, "out": str(args.out), "markdown": md}


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(TrainRLArgs))["markdown"])
