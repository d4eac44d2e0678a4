"""Train the RL ordering agent (``pile train-rl``): sb3-contrib MaskablePPO, or DAgger.

Five modes (:mod:`train.rl_envs`), same observation and action (:mod:`pile_task.decision_env`):

- ``sim`` (default): ``PileDecisionEnv`` on the simulator itself, whole pile-clearing
  episodes on *training* pile seeds (``train_seed``, ``train_seed + 1``, ...: episode ``j``
  of env ``i`` gets ``train_seed + j * n_envs + i``; keep them apart from every evaluation
  seed). The ranker is the SVM agent of ``model`` (with its memory of failed pairs).
- ``dagger``: the same simulator env, trained by imitation of the simulator's privileged
  lookahead (DAgger, :mod:`train.rl_imitation`): no PPO, a row scorer fitted to the first row
  that the lookahead finds to succeed, on the tables the policy itself meets.
- ``outcomes``: the attempts earlier runs logged, each a chosen row and its immediate reward
  (:mod:`train.rl_outcomes`): the row scorer fitted to the expected reward, offline.
- ``fqi``: decision-level datasets of ``pile dataset export`` (:mod:`train.rl_fqi`): fitted
  Q-iteration over the rows with the discount ``gamma``, a multi-step policy fitted offline.
- ``offline``: scenes of the self-labelled dataset, where the outcome of every (facet,
  action) from the same simulator state is known; one decision per episode (a contextual
  bandit over simulator outcomes: fast, for tests and quick experiments).

Invalid rows (no candidate) are masked out of the policy's distribution
(``action_masks``), so an empty row is never chosen, in training or in use.

Warm start (``warm_logit``): the last layer starts with a bias of ``warm_logit`` on row 0,
the ranker's first choice, and SB3's small-gain weights elsewhere: the greedy policy *is*
the SVM ranking at the start, and sampling keeps exploring (row 0 with probability
``e^b / (e^b + K - 1)``, 0.74 for b = 3, K = 8). Training improves on the base policy rather
than starting from random.

Resume (``--resume``, sim mode): after every PPO update the run folder (``run_dir``, default
beside ``out``) receives the SB3 checkpoint (policy and optimiser), the random states of
torch, numpy and Python, and each env's episode in progress (its index and the actions
taken so far). Resuming loads them, replays those actions on freshly reset piles of the
same seeds (the simulator is deterministic on the CPU) and goes on: the result equals that
of an uninterrupted run. ``episodes.jsonl`` (one line per finished training episode:
return, objects in the bin, actions, seed) is cut back to the checkpoint and continues.

Outputs: the exported actor (``out``, plain JSON: :func:`agents.rl.export_policy`),
``run_dir/learning_curve.png`` (return and objects in the bin per episode) and the SB3 zip
of the last update, ``ppo-NNNN.zip`` (for resuming only; never loaded by the agent).
"""

from __future__ import annotations

import json
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pile_task.constants import RIM_HEIGHT_M
from pile_task.files import file_sha256
from pile_task.resources import SHIPPED_AFFORDANCES, SHIPPED_SVM
from pile_task.types import ACTIONS, GRASPS
from train.rl_envs import LabelledSceneEnv, SeedSchedule, make_sim_env, vec_env
from train.rl_plots import plot_training
from train.rl_run import check_same_settings, read_checkpoint, rng_state, run_settings, set_rng_state, write_json

__all__ = ["TrainRLArgs", "main", "LabelledSceneEnv", "SeedSchedule", "warm_start"]

#: First training pile seed: every evaluation pile and labelled scene of this project has a
#: seed below it (docs/evaluation.md), so training never meets a pile it is scored on.
TRAIN_SEED = 100_000


@dataclass
class TrainRLArgs:
    """Train the RL agent that orders the ranked candidates."""

    out: Path = Path("runs/rl/rl_policy.json")
    """exported policy (JSON); the shipped one, assets/models/rl_policy.json, is replaced only when named here"""
    data: Path = SHIPPED_AFFORDANCES
    """labelled dataset (offline mode)"""
    model: Path | None = SHIPPED_SVM
    """SVM model of the ranker (None: the heuristic ranks)"""
    mode: str = "sim"
    """sim (MaskablePPO on whole episodes in the simulator), dagger (imitation of the
    simulator's lookahead on training piles, train/rl_imitation.py), outcomes (the expected
    reward of a row fitted on the attempts earlier runs logged, train/rl_outcomes.py), fqi
    (fitted Q-iteration on decision-level datasets, train/rl_fqi.py) or offline (dataset scenes)"""
    timesteps: int = 1536
    """environment steps (attempts) in all"""
    k: int = 8
    """candidate rows the policy chooses among (the ranker's first k)"""
    seed: int = 0
    """seed of the policy's initialisation and sampling"""
    workers: int = 1
    """envs, each in its own process when > 1 (SubprocVecEnv), or Ray workers with --backend ray"""
    backend: str = "process"
    """where sim and dagger episodes run: process (spawned processes) or ray (Ray actors or tasks,
    on a local cluster of --workers CPUs or the one at --address); the same training either way"""
    address: str | None = None
    """address of a running Ray cluster (only with --backend ray); None starts a local one"""
    n_steps: int = 32
    """steps per env between PPO updates"""
    batch_size: int = 32
    """PPO minibatch size"""
    n_epochs: int = 4
    """PPO epochs over each rollout"""
    learning_rate: float = 3e-4
    """PPO learning rate"""
    gamma: float = 0.95
    """discount factor per action"""
    warm_logit: float = 3.0
    """initial bias of row 0 (the ranker's choice); 0: a uniform start"""
    train_seed: int = TRAIN_SEED
    """first training pile seed (sim mode)"""
    objects: str = "paper10"
    """object set of the training piles"""
    num_objects: int | None = None
    """objects per training pile (None: every object of the set)"""
    layout: str = "paper"
    """pile layout: paper, straddle or far (pile_task.layouts.PILE_LAYOUTS)"""
    rim_height_m: float = RIM_HEIGHT_M
    """height of both reach rims, m (as pile eval's)"""
    action_cap: int = 50
    """actions per training pile before the episode ends"""
    action_cost: float = 0.05
    """reward subtracted for every action (every object newly in the bin earns 1)"""
    move_reward: float = 0.2
    """reward of a successful push or pull in offline and outcomes modes (a grasp into the bin earns 1)"""
    run_dir: Path | None = None
    """checkpoints, episode log, curve (default: OUT's stem + '_run'; + '_dagger_run' in dagger mode; none offline)"""
    resume: bool = False
    """continue the run in run_dir from its last checkpoint"""
    progress: bool = False
    """show progress bars"""
    stop_after_updates: int | None = None
    """stop after this many PPO updates in this call (to test resuming)"""
    dagger_iterations: int = 3
    """dagger mode: iterations (the first follows the expert)"""
    dagger_episodes: int = 32
    """dagger mode: training piles per iteration"""
    dagger_beta: float = 0.5
    """dagger mode: iteration i follows the expert with probability beta ** i"""
    dagger_hidden: int = 8
    """dagger mode: hidden units per row of the row scorer (two tanh layers)"""
    dagger_epochs: int = 300
    """dagger mode: full-batch epochs of each student fit"""
    dagger_lr: float = 1e-2
    """dagger mode: Adam learning rate of the student fit"""
    dagger_weight_decay: float = 1e-4
    """dagger mode: weight decay of the student fit"""
    logs: tuple[Path, ...] = ()
    """outcomes mode: pile eval / pile learn run folders whose logged attempts are the data"""
    outcome_hidden: int = 8
    """outcomes mode: hidden units of the row scorer (two tanh layers)"""
    outcome_epochs: int = 1500
    """outcomes mode: full-batch epochs of the fit"""
    outcome_lr: float = 1e-2
    """outcomes mode: Adam learning rate"""
    outcome_weight_decay: float = 1e-4
    """outcomes mode: weight decay"""
    avoid_remembered_failures: bool = False
    """outcomes mode: the policy takes a pair remembered as failed on an unmoved facet only when no other row is left"""
    lookahead_budget: int = 8
    """dagger mode: rows the expert looks ahead on per table, in the ranker's order"""
    dataset: tuple[Path, ...] = ()
    """fqi mode: dataset folders of pile dataset export (decision-level episodes of train-split piles)"""
    fqi_iterations: int = 10
    """fqi mode: fitted Q-iterations (each a new fit of the row scorer to the bootstrapped targets)"""
    fqi_hidden: int = 8
    """fqi mode: hidden units of the row scorer (two tanh layers)"""
    fqi_epochs: int = 300
    """fqi mode: full-batch epochs of each fit"""
    fqi_lr: float = 1e-2
    """fqi mode: Adam learning rate"""
    fqi_weight_decay: float = 1e-4
    """fqi mode: weight decay"""
    fqi_cql_alpha: float = 0.1
    """fqi mode: weight of the conservative term (masked log-sum-exp less the logged row's value)"""
    init_policy: Path | None = None
    """sim mode: start PPO's actor from this policy file (pile train-rl --out of any mode, e.g. an
    fqi policy to fine-tune online) instead of the warm start; its hidden layers set PPO's"""


def _quiet_logger(ppo) -> None:
    """A logger with no output: without one, every ``learn()`` call makes SB3 create an empty
    ``SB3-<date>`` folder in the temporary directory (one per PPO update here). The learning
    curves are this module's own episode log."""
    from stable_baselines3.common.logger import Logger

    ppo.set_logger(Logger(folder=None, output_formats=[]))


def warm_start(ppo, warm_logit: float) -> None:
    """Bias the last layer towards row 0 (the ranker's first choice); see the docstring."""
    import torch

    with torch.no_grad():
        ppo.policy.action_net.bias.zero_()
        ppo.policy.action_net.bias[0] = float(warm_logit)


def _episode_log(ep_path: Path):
    """An SB3 callback that appends each training episode that finished
    (``info["pile_episode"]`` of :class:`~train.rl_envs.SeedSchedule`) to ``ep_path``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _Log(BaseCallback):
        def _on_step(self) -> bool:
            with open(ep_path, "a", encoding="utf-8") as f:
                for info in self.locals.get("infos", []):
                    if "pile_episode" in info:
                        f.write(json.dumps(info["pile_episode"]) + "\n")
            return True

    return _Log()


def _resume_ppo(ppo_class, run: Path, venv, settings: dict):
    """The PPO of the checkpoint in ``run``, its envs replayed to where the checkpoint left
    them, the random states restored and the episode log cut back to the checkpoint.
    Returns the PPO and its number of updates."""
    ckpt, ep_path = run / "checkpoint.json", run / "episodes.jsonl"
    state = read_checkpoint(ckpt)
    # checkpoints from before --init-policy started from the warm start: none, as recorded
    saved = {"init_policy": None, "init_policy_sha256": None, **state["settings"]}
    check_same_settings(f"the training run in {run}", saved, settings, "choose another --run-dir or drop --resume")
    ppo = ppo_class.load(str(run / state.get("zip", "ppo.zip")), env=venv, device="cpu")
    obs = np.stack([venv.env_method("replay", e["episode"], e["actions"], indices=[i])[0]
                    for i, e in enumerate(state["envs"])])
    # the replayed envs' state is where the next rollout starts: SB3 keeps it in private
    # members and has no public way to set them
    starts = np.array([len(e["actions"]) == 0 for e in state["envs"]])
    ppo._last_obs = obs  # noqa: SLF001 -- no public setter in SB3 (above)
    ppo._last_episode_starts = starts  # noqa: SLF001 -- no public setter in SB3 (above)
    ppo.num_timesteps = int(state["num_timesteps"])
    set_rng_state(state["rng"])
    # the episode log as it was at the checkpoint: later lines are run again
    lines = ep_path.read_text(encoding="utf-8").splitlines() if ep_path.exists() else []
    lines = lines[: int(state["episodes_logged"])]
    ep_path.write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    return ppo, int(state["updates"])


def init_layers(args: TrainRLArgs) -> list | None:
    """The layers of ``args.init_policy`` (None without one), checked to make a PPO actor over
    the same rows: ``k`` rows, tanh hidden layers, logits out, ranked by ``args.model``."""
    from agents.rl import load_policy

    if args.init_policy is None:
        return None
    path = Path(args.init_policy)
    doc = load_policy(path)
    if doc["k"] != int(args.k):
        raise ValueError(f"expected an init policy over k={args.k} rows, got k={doc['k']} ({path})")
    if doc.get("avoid_remembered_failures"):
        raise ValueError(f"expected an init policy that chooses by its logits alone, got {path} with "
                         "avoid_remembered_failures (PPO's actor cannot express it)")
    acts = [act for _, _, act in doc["_layers"]]
    if len(acts) < 2 or any(a != "tanh" for a in acts[:-1]) or acts[-1] != "identity":
        raise ValueError(f"expected an init policy of tanh hidden layers and identity logits (PPO's actor), "
                         f"got activations {acts} ({path})")
    theirs, digest = doc.get("proposer_model"), doc.get("proposer_model_sha256")
    same = (theirs is None) == (args.model is None) and (
        digest is None or args.model is None or digest == file_sha256(args.model))
    if not same:
        name = {None: "the heuristic ranker"}
        raise ValueError(f"expected an init policy fitted on the rows of {name.get(args.model, args.model)}, got "
                         f"{path}, whose rows came from {name.get(theirs, theirs)} (by path and SHA-256)")
    return doc["_layers"]


def load_actor(ppo, layers: list) -> None:
    """Copy ``layers`` (``(W, b, act)``, as :func:`init_layers` returns them) into PPO's actor:
    its policy network's linear layers, then the action net."""
    import torch

    linear = [m for m in ppo.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    targets = linear + [ppo.policy.action_net]
    if len(targets) != len(layers):
        raise ValueError(f"expected {len(targets)} layers for PPO's actor, got {len(layers)}")
    with torch.no_grad():
        for m, (W, b, _) in zip(targets, layers, strict=True):
            if tuple(m.weight.shape) != W.shape:
                raise ValueError(f"expected a layer of shape {tuple(m.weight.shape)}, got {W.shape}")
            m.weight.copy_(torch.as_tensor(W, dtype=m.weight.dtype))
            m.bias.copy_(torch.as_tensor(b, dtype=m.bias.dtype))


def _new_ppo(ppo_class, args: TrainRLArgs, run: Path, venv):
    """A fresh PPO, warm-started or with the actor of ``args.init_policy``, and an empty
    episode log; a run folder that holds a run is refused without ``--resume``."""
    if (run / "checkpoint.json").exists() and not args.resume:
        raise ValueError(f"{run} holds a training run; pass --resume to continue it "
                         "or choose another --run-dir")
    layers = init_layers(args)
    net_arch = [64, 64] if layers is None else [W.shape[0] for W, _, _ in layers[:-1]]
    (run / "episodes.jsonl").write_text("", encoding="utf-8")
    ppo = ppo_class("MlpPolicy", venv, n_steps=int(args.n_steps),
                    batch_size=int(args.batch_size), n_epochs=int(args.n_epochs),
                    learning_rate=float(args.learning_rate), gamma=float(args.gamma),
                    seed=int(args.seed), verbose=0, device="cpu",
                    policy_kwargs=dict(net_arch=net_arch))  # tanh, as an init policy's layers
    if layers is None:
        warm_start(ppo, args.warm_logit)
    else:
        load_actor(ppo, layers)
    return ppo


def _save_checkpoint(ppo, venv, run: Path, settings: dict, updates_done: int) -> None:
    """Write the SB3 zip of update ``updates_done`` and the checkpoint that names it, then
    delete the older zips."""
    ckpt, ep_path = run / "checkpoint.json", run / "episodes.jsonl"
    # One zip per update, named in the checkpoint written after it: a kill between
    # the two leaves the previous, consistent pair (SB3's save is not atomic).
    zip_name = f"ppo-{updates_done:04d}.zip"
    ppo.save(str(run / zip_name))
    with open(ep_path, encoding="utf-8") as f:
        n_logged = sum(1 for _ in f)
    write_json(ckpt, {"settings": settings, "updates": updates_done, "zip": zip_name,
                      "num_timesteps": int(ppo.num_timesteps),
                      "envs": venv.env_method("state"), "rng": rng_state(),
                      "episodes_logged": n_logged})
    for old_zip in run.glob("ppo-*.zip"):
        if old_zip.name != zip_name:
            old_zip.unlink(missing_ok=True)


def _run_updates(args: TrainRLArgs, ppo, venv, run: Path, settings: dict, updates_done: int,
                 total_updates: int) -> int:
    """PPO updates from ``updates_done`` until ``total_updates`` (or ``stop_after_updates``
    more), each followed by a checkpoint; returns the updates done."""
    from tqdm.auto import tqdm

    per_update = int(args.n_steps) * int(args.workers)
    bar = tqdm(total=total_updates, initial=updates_done, desc="PPO updates",
               disable=not args.progress)
    stop = total_updates if args.stop_after_updates is None else min(
        total_updates, updates_done + int(args.stop_after_updates))
    while updates_done < stop:
        ppo.learn(total_timesteps=per_update, reset_num_timesteps=False,
                  callback=_episode_log(run / "episodes.jsonl"))
        updates_done += 1
        _save_checkpoint(ppo, venv, run, settings, updates_done)
        bar.update(1)
    bar.close()
    return updates_done


def _sim_training_record(settings: dict, episodes: list[dict], ppo, updates_done: int, finished: bool) -> dict:
    """What the exported policy records of its training: the settings and the mean return
    and objects in the bin of the first and second half of the episodes."""
    half = len(episodes) // 2
    first = episodes[:half] or episodes
    last = episodes[half:] or episodes
    mean = lambda rows, k: float(np.mean([r[k] for r in rows])) if rows else None  # noqa: E731
    return {"mode": "sim", **settings, "updates": updates_done, "finished": finished,
            "num_timesteps": int(ppo.num_timesteps), "episodes": len(episodes),
            "return_first_half": mean(first, "return"), "return_second_half": mean(last, "return"),
            "in_bin_first_half": mean(first, "objects_in_bin"),
            "in_bin_second_half": mean(last, "objects_in_bin"),
            "train_seeds": [settings["train_seed"],
                            max([e["seed"] for e in episodes], default=settings["train_seed"])]}


def _sim_markdown(training: dict, args: TrainRLArgs, run: Path, total_updates: int, wall: float,
                  fig: Path) -> str:
    """The one-line report of a sim-mode call."""
    finished = training["finished"]
    return (f"MaskablePPO (sim, {training['updates']}/{total_updates} updates, {training['num_timesteps']} steps, "
            f"{training['episodes']} finished episodes, {wall:.0f} s this call)"
            + (f" -> {args.out}" if finished else f"; resume with --resume (run folder {run})")
            + (f"; return per episode {training['return_first_half']:.2f} (first half) -> "
               f"{training['return_second_half']:.2f} (second half), objects in the bin "
               f"{training['in_bin_first_half']:.2f} -> {training['in_bin_second_half']:.2f}"
               if training["episodes"] else "") + f"; curve: {fig}")


def train_sim(args: TrainRLArgs, build=make_sim_env) -> dict:
    """Train MaskablePPO on whole episodes (module docstring); resumable.

    Parameters
    ----------
    args : TrainRLArgs
    build : callable, optional
        ``build(args_dict, index, stride)`` makes one wrapped env (default: the simulator).

    Returns
    -------
    dict
        The training record, ``train_wall_s_this_call``, ``out``, ``run_dir`` and a
        ``markdown`` line. The policy is exported only once every update is done.
    """
    from sb3_contrib import MaskablePPO

    from agents.rl import export_policy

    run = Path(args.run_dir) if args.run_dir is not None else Path(args.out).with_name(
        Path(args.out).stem + "_run")
    run.mkdir(parents=True, exist_ok=True)
    ckpt, ep_path = run / "checkpoint.json", run / "episodes.jsonl"
    settings = run_settings(args)
    settings.update(init_policy=None if args.init_policy is None else str(args.init_policy),
                    init_policy_sha256=None if args.init_policy is None else file_sha256(args.init_policy))
    per_update = int(args.n_steps) * int(args.workers)
    venv = vec_env(args, build)
    try:
        if args.resume and not ckpt.exists():
            warnings.warn(f"--resume: no checkpoint in {run}; starting a new run there", stacklevel=2)
        if args.resume and ckpt.exists():
            ppo, updates_done = _resume_ppo(MaskablePPO, run, venv, settings)
        else:
            ppo, updates_done = _new_ppo(MaskablePPO, args, run, venv), 0
        _quiet_logger(ppo)
        total_updates = -(-int(args.timesteps) // per_update)
        t0 = time.perf_counter()
        updates_done = _run_updates(args, ppo, venv, run, settings, updates_done, total_updates)
        wall = time.perf_counter() - t0
    finally:
        venv.close()
    episodes = [json.loads(line) for line in ep_path.read_text(encoding="utf-8").splitlines()
                if line.strip()]
    finished = updates_done >= total_updates
    fig = plot_training(episodes, run / "learning_curve.png")
    training = _sim_training_record(settings, episodes, ppo, updates_done, finished)
    if finished:
        export_policy(ppo, Path(args.out), args.k,
                      None if args.model is None else str(args.model), training=training)
    md = _sim_markdown(training, args, run, total_updates, wall, fig)
    # the wall time is returned, not written into the policy: the same training gives the same file
    return {**training, "train_wall_s_this_call": wall, "out": str(args.out), "run_dir": str(run), "markdown": md}


def train_offline(args: TrainRLArgs) -> dict:
    """MaskablePPO on the labelled scenes (module docstring)."""
    from sb3_contrib import MaskablePPO

    from agents.rl import export_policy, load_policy, policy_logits
    from pile_task.decision_env import flat_observation

    model_path = str(args.model) if args.model is not None else None
    if not Path(args.data).is_file():
        raise FileNotFoundError(f"no dataset at {args.data} (make one with `pile label`)")
    env = LabelledSceneEnv(args.data, model_path, args.k, args.action_cost, move_reward=args.move_reward)
    t0 = time.perf_counter()
    ppo = MaskablePPO("MlpPolicy", env, n_steps=256, batch_size=64, learning_rate=3e-4, gamma=0.9,
                      seed=args.seed, verbose=0, device="cpu", policy_kwargs=dict(net_arch=[64, 64]))
    warm_start(ppo, args.warm_logit)
    _quiet_logger(ppo)
    ppo.learn(total_timesteps=args.timesteps, progress_bar=args.progress)
    wall = time.perf_counter() - t0
    out_tmp = export_policy(ppo, Path(args.out), args.k, model_path,
                            training={"mode": "offline", "timesteps": args.timesteps})
    doc = load_policy(out_tmp)
    hits = first = hits_g = first_g = 0
    for cands, succ in env.scenes:
        table, mask, pairs = env.table(cands)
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
    training = {"mode": "offline", "timesteps": args.timesteps, "seed": args.seed,
                "move_reward": args.move_reward, **stats,
                "data": str(args.data)}
    export_policy(ppo, Path(args.out), args.k, model_path, training=training)
    md = (f"MaskablePPO (offline, {args.timesteps} steps, {wall:.0f} s) -> {args.out}; first-choice "
          f"success on the labelled scenes (in-sample): policy "
          f"{100 * stats['policy_first_choice_success']:.0f} % vs ranker "
          f"{100 * stats['proposal_first_choice_success']:.0f} % ({n} scenes)")
    return {**training, "train_wall_s": wall, "out": str(args.out), "markdown": md}


def main(args: TrainRLArgs) -> dict:
    """Train and export the policy; returns training figures and a markdown line."""
    from pile_task.config_checks import finite_number, integer_at_least

    integer_at_least("--timesteps", args.timesteps, 1)
    integer_at_least("--workers", args.workers, 1)
    for name in ("n_steps", "batch_size", "n_epochs", "k"):
        integer_at_least(f"--{name.replace('_', '-')}", getattr(args, name), 1)
    # PPO took a discount of 2 (returns that grow without bound) and trained on
    if not 0 <= finite_number("--gamma", args.gamma) <= 1:
        raise ValueError(f"expected --gamma a discount in [0, 1], got {args.gamma!r}")
    if finite_number("--learning-rate", args.learning_rate) <= 0:
        raise ValueError(f"expected --learning-rate > 0, got {args.learning_rate!r}")
    finite_number("--warm-logit", args.warm_logit)
    from pile_task.config_checks import rim_height

    rim_height("--rim-height-m", args.rim_height_m)
    from eval.backends import check_backend

    check_backend(args.backend, args.address)
    if args.model is not None and not Path(args.model).is_file():
        raise FileNotFoundError(f"no SVM model at {args.model} (train one with `pile train-svm`)")
    if args.init_policy is not None:
        if args.mode != "sim":
            raise ValueError(f"expected --init-policy with --mode sim (online fine-tuning), got --mode {args.mode}")
        init_layers(args)  # a wrong or foreign file refused before any env starts
    if args.mode == "offline":
        return train_offline(args)
    if args.mode == "outcomes":
        from train.rl_outcomes import train_outcomes

        return train_outcomes(args)
    if args.mode == "fqi":
        from train.rl_fqi import train_fqi

        return train_fqi(args)
    if args.mode in ("sim", "dagger"):
        if int(args.train_seed) < TRAIN_SEED:
            import logging

            logging.getLogger(__name__).warning(
                "training pile seeds from %d overlap this project's evaluation seeds (< %d)",
                args.train_seed, TRAIN_SEED)
        if args.mode == "dagger":
            from train.rl_imitation import train_dagger

            return train_dagger(args)
        return train_sim(args)
    raise ValueError(f"expected mode 'sim', 'dagger', 'outcomes', 'fqi' or 'offline', got {args.mode!r}")


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(TrainRLArgs))["markdown"])
