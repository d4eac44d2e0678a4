"""Multi-step ordering fitted offline: ``pile train-rl --mode fqi`` on decision-level datasets.

Fitted Q-iteration over the rows of the candidate table, with a discount above 0 (``gamma``):
the row scorer of :mod:`train.row_scorer` is the Q function, ``Q(s, a) = f(row a of s)``, one
small network scoring every row alike. Each iteration fits a new scorer, from the same seeded
start, to the targets

    y = r + gamma * (1 - terminated) * max over the valid rows a' of s' of Q_prev(s', a')

(0 for the max when ``s'`` has no valid row: the log holds no later frame), by the mean squared
error on the logged row plus a conservative term (``cql_alpha`` times the masked log-sum-exp
of the table's values less the logged row's value, as discrete CQL): the data are the logging
agents' choices, so rows they never chose are held down rather than extrapolated upwards.
The rank column is left out (its weights are zero), as in :mod:`train.rl_outcomes`: the
logging agents' ranks say who logged, not what a row is worth.

The data are Minari datasets of ``pile dataset export`` (:mod:`train.offline_dataset`),
made on train-split piles. The policy takes, of the ranker's first ``k`` rows, the one with
the highest value; it is written as the other policies are (JSON, :func:`agents.rl.write_policy`),
so ``pile eval --agents rl --policy FILE`` runs it.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pile_task.config_checks import finite_number, integer_at_least

__all__ = ["fit_fqi", "q_values", "train_fqi"]


def q_values(params: dict, obs: np.ndarray, k: int) -> np.ndarray:
    """(N, k) values of the scorer ``params`` (empty rows -inf)."""
    from train.row_scorer import row_logits

    return row_logits(params, obs, k)


def _targets(params: dict | None, t: dict, k: int, gamma: float) -> np.ndarray:
    """The regression targets of one iteration (module docstring)."""
    if params is None:
        return t["rewards"].astype(float)
    q_next = q_values(params, t["next_obs"], k)
    best = np.where(t["next_masks"].any(axis=1), np.max(q_next, axis=1, initial=-np.inf), 0.0)
    best = np.where(np.isfinite(best), best, 0.0)
    return t["rewards"] + gamma * (~t["terminations"]) * best


def fit_fqi(t: dict, k: int = 8, gamma: float = 0.9, iterations: int = 10, hidden: int = 8, epochs: int = 300,
            lr: float = 1e-2, weight_decay: float = 1e-4, cql_alpha: float = 0.1, seed: int = 0) -> dict:
    """Fitted Q-iteration on the transitions ``t`` (:func:`train.offline_dataset.load_transitions`).

    Returns the last scorer's parameters (:func:`train.row_scorer.row_logits`' format) with
    ``iterations`` (per iteration: the mean target and the training loss) added.
    """
    import torch

    from train.rl_outcomes import RANK_COLUMN
    from train.row_scorer import fit_scorer, split_observations

    if not 0.0 <= finite_number("gamma", gamma) < 1.0:
        raise ValueError(f"expected gamma in [0, 1), got {gamma!r}")
    if finite_number("cql_alpha", cql_alpha) < 0:
        raise ValueError(f"expected cql_alpha >= 0, got {cql_alpha!r}")
    iterations = integer_at_least("iterations", iterations, 1)
    rows, mask = split_observations(t["obs"], k)
    a = np.asarray(t["actions"], np.int64)
    if len(a) == 0 or not mask[np.arange(len(a)), a].all():
        raise ValueError("expected transitions whose actions are valid rows of their tables, got "
                         f"{len(a)} transitions, some not")
    x = torch.as_tensor(rows, dtype=torch.float32)
    m = torch.as_tensor(mask)
    idx = torch.as_tensor(a)
    keep = torch.ones(rows.shape[-1])
    keep[RANK_COLUMN] = 0.0
    params, log = None, []
    for _ in range(iterations):
        y = torch.as_tensor(_targets(params, t, k, gamma), dtype=torch.float32)

        def loss_of(z, y=y):
            q = z.gather(1, idx[:, None])[:, 0]
            cql = torch.logsumexp(z.masked_fill(~m, -1e9), dim=1) - q
            return torch.mean((q - y) ** 2) + float(cql_alpha) * torch.mean(cql)

        params = fit_scorer(loss_of, x, hidden, epochs, lr, weight_decay, seed, "Q scorer", keep=keep)
        log.append({"mean_target": float(y.mean()), "train_loss": params["train_loss"]})
    params["iterations"] = log
    return params


def train_fqi(args) -> dict:
    """``pile train-rl --mode fqi`` (module docstring). ``args``: :class:`train.rl.TrainRLArgs`."""
    from agents.rl import write_policy
    from train.offline_dataset import load_transitions
    from train.row_scorer import block_layers

    if args.model is None:
        raise ValueError("expected --model, the ranker whose rows the policy chooses among, got none")
    if not args.dataset:
        raise ValueError("expected at least one dataset folder of pile dataset export (--dataset), got none")
    k = integer_at_least("k", args.k, 1)
    t0 = time.perf_counter()
    parts = [load_transitions(p) for p in args.dataset]
    t = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    fit_kw = dict(gamma=float(args.gamma), iterations=args.fqi_iterations, hidden=args.fqi_hidden,
                  epochs=args.fqi_epochs, lr=float(args.fqi_lr), weight_decay=float(args.fqi_weight_decay),
                  cql_alpha=float(args.fqi_cql_alpha), seed=args.seed)
    params = fit_fqi(t, k, **fit_kw)
    wall = time.perf_counter() - t0
    q = q_values(params, t["obs"], k)
    agree = float(np.mean(np.argmax(q, axis=1) == t["actions"]))
    training = {"mode": "fqi", "datasets": [str(p) for p in args.dataset], "transitions": int(len(t["actions"])),
                "episodes": int(sum(len(set(p["episode"])) for p in parts)),
                **{f"fqi_{key}": v for key, v in fit_kw.items()}, "iterations": params["iterations"],
                "agreement_with_logged_rows": agree}
    write_policy(block_layers(params, k), Path(args.out), k, str(args.model), training=training,
                 avoid_remembered_failures=bool(args.avoid_remembered_failures))
    md = (f"Fitted Q-iteration (gamma {args.gamma}, {args.fqi_iterations} iterations, {len(t['actions'])} "
          f"transitions, {wall:.0f} s) -> {args.out}; the greedy row is the logged one on {100 * agree:.1f} % "
          f"of the tables; mean target of the last iteration {params['iterations'][-1]['mean_target']:.3f}")
    return {**training, "train_wall_s": wall, "out": str(args.out), "markdown": md}
