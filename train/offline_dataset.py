"""The decision-level episodes of finished runs as a Minari dataset: ``pile dataset export``.

A ``pile eval --log-decisions`` run logs, with every attempt, the observation
``PileClearDecision-v0`` would have shown before it (the table of the SVM ranker's first 8
rows, :class:`pile_task.decision_env.DecisionTables`) and the row that holds the pair the
agent tried. Each finished trial becomes one episode of the dataset (Farama's Minari format,
HDF5), in the decision env's own terms:

* ``observations`` (T + 1, 392) float32: the tables before each attempt, then the one after
  the last (all zero, mask empty, where the log has no later frame: the pile cleared or the
  trial stopped);
* ``actions`` (T,) int: the row tried;
* ``rewards`` (T,): +1 per object newly in the bin, -``action_cost`` per attempt,
  -``drop_penalty`` per object newly on the floor (the env's defaults unless given);
* ``terminations``: the table cleared at the last step; ``truncations``: the trial stopped
  otherwise (action cap, stall rule), or the next attempt chose a pair outside the table's
  rows (an agent that does not follow the SVM's top 8, a random one, leaves the table: its
  episode ends there, the next observation known).

Trials logged without decisions, and those whose first attempt lies outside the table, give
no episode; the export says how many. :func:`load_transitions` reads a dataset back as the
arrays an offline learner takes.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from tyro.conf import Positional

__all__ = ["DatasetArgs", "episode_arrays", "export_dataset", "load_transitions", "main"]


@dataclass
class DatasetArgs:
    """Write the decision-level episodes of finished runs as a Minari dataset."""

    action: Positional[Literal["export"]]
    """export: read the runs' attempt logs, write the dataset"""
    runs: list[Path] = field(default_factory=list)
    """pile eval run folders made with --log-decisions"""
    out: Path = Path("runs/datasets/decisions")
    """the dataset folder (must not exist); Minari reads it as MinariDataset(OUT / "data")"""
    dataset_id: str = "pile/decisions-v0"
    """the dataset's Minari id (namespace/name-vN)"""
    action_cost: float | None = None
    """reward per attempt (default: PileClearDecision-v0's)"""
    drop_penalty: float | None = None
    """reward per object newly on the floor (default: PileClearDecision-v0's)"""
    trials: int | None = None
    """only the trials numbered below this of each run (the rest held out); None: all"""


def _obs_dim() -> int:
    from pile_task.decision_env import ROW_DIM

    return 8 * ROW_DIM + 8


def episode_arrays(records: list[dict], action_cost: float, drop_penalty: float) -> dict | None:
    """One trial's attempt records (its log, ``episode_end`` last) as the arrays of an episode,
    or None when it has no decision step (module docstring)."""
    from pile_task.types import objects_lost

    attempts = [r for r in records if r.get("kind") == "attempt"]
    end = next((r for r in records if r.get("kind") == "episode_end"), None)
    if end is None:
        raise ValueError(f"expected a finished trial (an episode_end record), got {len(records)} records without")
    if not attempts or any("decision" not in r for r in attempts):
        return None
    rows = [int(r["decision"]["row"]) for r in attempts]
    n = rows.index(-1) if -1 in rows else len(rows)
    if n == 0:
        return None
    obs = [np.asarray(r["decision"]["observation"], np.float32) for r in attempts[:n]]
    if any(o.shape != (_obs_dim(),) or not np.isfinite(o).all() for o in obs):
        raise ValueError(f"expected finite decision observations of {_obs_dim()} values, got another shape or NaN")
    obs.append(np.asarray(attempts[n]["decision"]["observation"], np.float32) if n < len(attempts)
               else np.zeros(_obs_dim(), np.float32))
    counts = [end["counts_start"]] + [r["counts"] for r in attempts[:n]]
    rewards = [(b["in_bin"] - a["in_bin"]) - action_cost - drop_penalty * (objects_lost(b) - objects_lost(a))
               for a, b in zip(counts[:-1], counts[1:], strict=True)]
    terminated = np.zeros(n, bool)
    truncated = np.zeros(n, bool)
    if n == len(attempts) and counts[-1]["on_table"] == 0:
        terminated[-1] = True
    else:
        truncated[-1] = True
    return dict(observations=np.stack(obs), actions=np.asarray(rows[:n], np.int64),
                rewards=np.asarray(rewards, np.float64), terminations=terminated, truncations=truncated,
                seed=int(end["seed"]), agent=str(end["agent"]))


def _run_episodes(runs: list[Path], action_cost: float, drop_penalty: float,
                  trials: int | None = None) -> tuple[list[dict], dict]:
    """The episodes of every finished trial of ``runs`` (numbered below ``trials``), and the
    counts of what was left out."""
    from eval.logs import read_jsonl
    from train.outcome_data import finished_logs, run_folders

    episodes, skipped = [], {"no decisions logged": 0, "first attempt outside the table": 0}
    for run in run_folders(runs):
        for log in finished_logs(run):
            recs = list(read_jsonl(log))
            if trials is not None and recs and int(recs[-1].get("trial", 0)) >= trials:
                continue
            ep = episode_arrays(recs, action_cost, drop_penalty)
            if ep is None:
                att = [r for r in recs if r.get("kind") == "attempt"]
                skipped["no decisions logged" if not att or any("decision" not in r for r in att)
                        else "first attempt outside the table"] += 1
                continue
            episodes.append(ep)
    return episodes, skipped


def export_dataset(args: DatasetArgs) -> dict:
    """Write the Minari dataset; returns what was written (episodes, steps, agents, skipped)."""
    from gymnasium import spec
    from gymnasium.spaces import Box, Discrete
    from minari import MinariDataset, __version__
    from minari.data_collector import EpisodeBuffer
    from minari.dataset.minari_storage import MinariStorage

    import agents  # noqa: F401  (registers PileClearDecision-v0, whose spec the dataset names)
    from pile_task.decision_env import ACTION_COST, DROP_PENALTY, OBS_BOUND

    cost = ACTION_COST if args.action_cost is None else float(args.action_cost)
    drop = DROP_PENALTY if args.drop_penalty is None else float(args.drop_penalty)
    out = Path(args.out)
    if out.exists():
        raise FileExistsError(f"expected a new dataset folder, got {out}, which exists: choose another --out")
    if args.trials is not None and int(args.trials) < 1:
        raise ValueError(f"expected --trials >= 1 or none, got {args.trials!r}")
    episodes, skipped = _run_episodes(list(args.runs), cost, drop, args.trials)
    if not episodes:
        raise ValueError(f"expected trials logged with --log-decisions in {[str(r) for r in args.runs]}, got none "
                         f"with a decision step ({skipped})")
    buffers = [EpisodeBuffer(id=i, seed=ep["seed"], observations=list(ep["observations"]),
                             actions=list(ep["actions"]), rewards=list(ep["rewards"]),
                             terminations=list(ep["terminations"]), truncations=list(ep["truncations"]))
               for i, ep in enumerate(episodes)]
    # written beside, then renamed: an interrupted export leaves no half dataset under OUT
    part = out.resolve().with_name(out.name + ".partial")
    shutil.rmtree(part, ignore_errors=True)
    (part / "data").mkdir(parents=True)
    storage = MinariStorage.new(part / "data", observation_space=Box(-OBS_BOUND, OBS_BOUND, (_obs_dim(),), np.float32),
                                action_space=Discrete(8), env_spec=spec("PileClearDecision-v0"), data_format="hdf5")
    agents_seen = sorted({ep["agent"] for ep in episodes})
    storage.update_metadata({
        "dataset_id": args.dataset_id, "minari_version": __version__, "algorithm_name": ",".join(agents_seen),
        "author": {"pile-task"},
        "description": json.dumps({"runs": [str(r) for r in args.runs], "trials": args.trials, "action_cost": cost,
                                   "drop_penalty": drop, "skipped": skipped}),
    })
    storage.update_episodes(buffers)
    part.rename(out)
    data = MinariDataset(out.resolve() / "data")
    return dict(out=str(out), episodes=data.total_episodes, steps=data.total_steps, agents=agents_seen,
                skipped=skipped)


def load_transitions(path) -> dict:
    """A dataset written by :func:`export_dataset` (its folder) as flat transitions.

    Returns
    -------
    dict of arrays, one row per step: ``obs`` and ``next_obs`` (N, 392) float32, ``actions``
    (N,) int64, ``rewards`` (N,), ``terminations`` and ``truncations`` (N,) bool,
    ``masks`` and ``next_masks`` (N, 8) bool (the valid rows), ``episode`` (N,) int.
    """
    from minari import MinariDataset

    path = Path(path)
    if not (path / "data").is_dir():
        raise FileNotFoundError(f"expected a dataset folder of pile dataset export (with data/), got {path}")
    parts: dict[str, list] = {k: [] for k in ("obs", "next_obs", "actions", "rewards", "terminations",
                                             "truncations", "episode")}
    for ep in MinariDataset(path.resolve() / "data").iterate_episodes():
        o = np.asarray(ep.observations, np.float32)
        parts["obs"].append(o[:-1])
        parts["next_obs"].append(o[1:])
        parts["actions"].append(np.asarray(ep.actions, np.int64))
        parts["rewards"].append(np.asarray(ep.rewards, np.float64))
        parts["terminations"].append(np.asarray(ep.terminations, bool))
        parts["truncations"].append(np.asarray(ep.truncations, bool))
        parts["episode"].append(np.full(len(ep.actions), int(ep.id)))
    if not parts["actions"]:
        raise ValueError(f"expected at least one episode in the dataset {path}, got none")
    out = {k: np.concatenate(v) for k, v in parts.items()}
    out["masks"] = out["obs"][:, -8:] > 0.5
    out["next_masks"] = out["next_obs"][:, -8:] > 0.5
    return out


def main(args: DatasetArgs) -> dict:
    """``pile dataset export``."""
    result = export_dataset(args)
    result["markdown"] = (f"wrote {result['episodes']} episodes, {result['steps']} steps "
                          f"({', '.join(result['agents'])}) to {result['out']}; left out: {result['skipped']}")
    return result
