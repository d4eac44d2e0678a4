"""DAgger from the privileged lookahead: ``pile train-rl --mode dagger``.

The ordering agent is trained in ``PileClearDecision-v0`` on the simulator, on training pile
seeds, by imitation of an expert that only a simulator has: for every table the agent meets,
the expert looks ahead on the valid rows in the ranker's order (``SimSession.lookahead``: an
exact copy of the state, the attempt run and judged, the state put back) and chooses the
first row that succeeds, as the :class:`~agents.oracle.OracleAgent` does. The student sees
only what the deployed agent sees (the candidate table of :mod:`pile_task.decision_env`).
This is DAgger (Ross, Gordon and Bagnell, 2011): iteration 0 follows the expert; iteration
``i`` follows the expert with probability ``beta ** i`` and the student fitted on every
sample so far otherwise, so the student learns on the states its own choices lead to.

Student: one small tanh network scoring every row alike (the row's 48 columns -> ``hidden``
-> ``hidden`` -> a logit; ``hidden * k`` = 64 units for 8 and 8, the size of the PPO actor),
fitted by masked cross-entropy to the expert's row. Its layers are written as the
block-diagonal layers of a flat network (:func:`block_layers`), so the policy file is that of
every other RL policy and :class:`agents.rl.RLAgent` runs it unchanged. Tables on which no
looked-ahead row succeeds carry no label and are left out of the fit.

Resume: ``run_dir/iter-NN.jsonl`` gets one line per finished training episode (its samples,
seed and figures), ``run_dir/policy-NN.json`` the student after iteration ``NN``. A resumed
run reads both, plays only the episodes missing and refits only where no student was
written; episode ``j`` of iteration ``i`` always gets seed ``train_seed + i * episodes + j``,
and the fit reads the samples in (iteration, episode, step) order, so the result does not
depend on the number of workers or on interruptions (the simulator is deterministic on the
CPU).

PRIVILEGED at training time only: the exported policy never looks ahead.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from pile_task.config_checks import finite_number, integer_at_least
from pile_task.decision_env import ROW_DIM

__all__ = ["block_layers", "fit_row_scorer", "row_logits", "grouped_cv_agreement", "dagger_episode",
           "train_dagger", "DAGGER_FIELDS"]

#: Settings a resumed DAgger run must share.
DAGGER_FIELDS = ("model", "k", "seed", "train_seed", "objects", "num_objects", "layout", "rim_height_m",
                 "action_cap", "action_cost", "dagger_episodes", "dagger_beta", "dagger_hidden",
                 "dagger_epochs", "dagger_lr", "dagger_weight_decay", "lookahead_budget")


# ---- the student ------------------------------------------------------------------------
def _split_obs(obs: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    obs = np.asarray(obs, float)
    if obs.ndim != 2 or obs.shape[1] != k * ROW_DIM + k:
        raise ValueError(f"expected observations of shape (N, {k * ROW_DIM + k}), got {obs.shape}")
    return obs[:, : k * ROW_DIM].reshape(-1, k, ROW_DIM), obs[:, k * ROW_DIM:] > 0


def row_logits(params: dict, obs: np.ndarray, k: int) -> np.ndarray:
    """(N, k) logits of the row scorer ``params`` (numpy; empty rows -inf)."""
    rows, mask = _split_obs(np.atleast_2d(obs), k)
    h = np.tanh(rows @ np.asarray(params["W1"]).T + np.asarray(params["b1"]))
    h = np.tanh(h @ np.asarray(params["W2"]).T + np.asarray(params["b2"]))
    z = h @ np.asarray(params["w3"]) + float(params["b3"])
    return np.where(mask, z, -np.inf)


def fit_row_scorer(obs: np.ndarray, labels: np.ndarray, k: int, hidden: int = 8, epochs: int = 300,
                   lr: float = 1e-2, weight_decay: float = 1e-4, seed: int = 0) -> dict:
    """Fit the row scorer by masked cross-entropy to ``labels`` (the expert's row of each
    observation). Full-batch Adam from a seeded start: the same data give the same
    parameters. Returns numpy parameters ``W1 (hidden, ROW_DIM), b1, W2, b2, w3 (hidden,),
    b3``."""
    import torch

    rows, mask = _split_obs(obs, k)
    y = np.asarray(labels)
    if y.shape != (len(rows),) or not np.issubdtype(y.dtype, np.integer):
        raise ValueError(f"expected integer labels of shape ({len(rows)},), got {y.dtype} {y.shape}")
    if len(y) == 0:
        raise ValueError("expected at least one labelled table, got none")
    bad = np.flatnonzero((y < 0) | (y >= k))
    if not len(bad):
        bad = np.flatnonzero(~mask[np.arange(len(y)), y])
    if len(bad):
        i = int(bad[0])
        raise ValueError(f"expected every label to name a valid row of its table, got label {int(y[i])} "
                         f"for table {i} (valid rows {np.flatnonzero(mask[i]).tolist()})")
    hidden, epochs = integer_at_least("hidden", hidden, 1), integer_at_least("epochs", epochs, 1)
    check_fit_rates(lr, weight_decay)
    gen = torch.Generator().manual_seed(int(seed))
    x = torch.as_tensor(rows, dtype=torch.float32)
    m = torch.as_tensor(mask)
    t = torch.as_tensor(y, dtype=torch.long)

    def init(*shape):  # uniform in +-1/sqrt(fan_in), as torch.nn.Linear
        bound = 1.0 / np.sqrt(shape[-1])
        return ((torch.rand(*shape, generator=gen) * 2 - 1) * bound).requires_grad_()

    W1, b1 = init(hidden, ROW_DIM), torch.zeros(hidden, requires_grad=True)
    W2, b2 = init(hidden, hidden), torch.zeros(hidden, requires_grad=True)
    w3, b3 = init(hidden), torch.zeros((), requires_grad=True)
    params = [W1, b1, W2, b2, w3, b3]
    opt = torch.optim.Adam(params, lr=float(lr), weight_decay=float(weight_decay))
    for _ in range(int(epochs)):
        opt.zero_grad()
        h = torch.tanh(torch.tanh(x @ W1.T + b1) @ W2.T + b2)
        z = (h @ w3 + b3).masked_fill(~m, -1e9)
        loss = torch.nn.functional.cross_entropy(z, t)
        loss.backward()
        opt.step()
    if not all(bool(torch.isfinite(p).all()) for p in params) or not bool(torch.isfinite(loss)):
        raise ValueError(f"the row scorer's fit diverged (loss {float(loss.detach())}, lr {lr}): lower the "
                         "learning rate")
    out = {name: p.detach().numpy().astype(float).tolist()
           for name, p in zip(("W1", "b1", "W2", "b2", "w3"), params[:5])}
    out["b3"] = float(b3.detach())
    out["train_loss"] = float(loss.detach())
    return out


def check_fit_rates(lr: float, weight_decay: float) -> None:
    """``lr`` finite and > 0, ``weight_decay`` finite and >= 0 (ValueError otherwise)."""
    if finite_number("lr", lr) <= 0:
        raise ValueError(f"expected lr a finite number > 0, got {lr!r}")
    if finite_number("weight_decay", weight_decay) < 0:
        raise ValueError(f"expected weight_decay a finite number >= 0, got {weight_decay!r}")


def block_layers(params: dict, k: int) -> list[dict]:
    """The row scorer as the layers of a flat network over the whole observation (``k`` rows
    of ``ROW_DIM`` columns, then the ``k`` mask entries, which get zero weight): each row's
    units see only that row, so :func:`agents.rl.policy_logits` gives :func:`row_logits`
    (on the valid rows)."""
    W1, b1 = np.asarray(params["W1"], float), np.asarray(params["b1"], float)
    W2, b2 = np.asarray(params["W2"], float), np.asarray(params["b2"], float)
    w3, b3 = np.asarray(params["w3"], float), float(params["b3"])
    h = W1.shape[0]
    L1 = np.zeros((k * h, k * ROW_DIM + k))
    L2 = np.zeros((k * h, k * h))
    L3 = np.zeros((k, k * h))
    for r in range(k):
        L1[r * h:(r + 1) * h, r * ROW_DIM:(r + 1) * ROW_DIM] = W1
        L2[r * h:(r + 1) * h, r * h:(r + 1) * h] = W2
        L3[r, r * h:(r + 1) * h] = w3
    return [{"W": L1.tolist(), "b": np.tile(b1, k).tolist(), "act": "tanh"},
            {"W": L2.tolist(), "b": np.tile(b2, k).tolist(), "act": "tanh"},
            {"W": L3.tolist(), "b": [b3] * k, "act": "identity"}]


def grouped_cv_agreement(episodes: list[dict], k: int, folds: int = 5, **fit_kw) -> dict:
    """How often the row scorer picks the expert's row on training piles it was not fitted
    on (pile ``j`` in fold ``j % folds``), against the ranker's first row on the same tables:
    a student that cannot beat row 0 here cannot order better than the ranker it reads."""
    if not (isinstance(folds, int) and folds >= 2) or len(episodes) < folds:
        raise ValueError(f"expected folds >= 2 and at least as many episodes, got {folds} and "
                         f"{len(episodes)}")
    hits = first = n = 0
    for f in range(folds):
        train = [e for j, e in enumerate(episodes) if j % folds != f]
        test = [e for j, e in enumerate(episodes) if j % folds == f]
        X, y = _training_set(train, k)
        Xt, yt = _training_set(test, k)
        if len(yt) == 0:
            continue
        p = fit_row_scorer(X, y, k, **fit_kw)
        hits += int(np.sum(np.argmax(row_logits(p, Xt, k), axis=1) == yt))
        first += int(np.sum(yt == 0))
        n += len(yt)
    return {"folds": folds, "tables": n, "student": hits / n if n else None,
            "ranker_first_row": first / n if n else None}


# ---- one training episode (in a worker) -------------------------------------------------
def _build_env(args_dict: dict):
    from train.rl_envs import _make_sim_env

    return _make_sim_env(args_dict, 0, 1).unwrapped


def _cached_env(args_dict: dict):
    from eval.backends import cached_session

    key = ("dagger",) + tuple(str(args_dict[f]) for f in ("model", "objects", "num_objects", "layout",
                                                         "rim_height_m", "k", "action_cap", "action_cost"))
    return cached_session(_build_env, args_dict, key)


def dagger_episode(args_dict: dict, seed: int, beta: float, student: dict | None, rng_seed: int,
                   env: Any = None) -> dict:
    """Play one training pile (``seed``) with the expert labelling every table; follow the
    expert's row with probability ``beta`` (when it found one), else the student's best row
    (the ranker's first row while there is no student). ``env``: a ``PileDecisionEnv``
    whose session has the privileged ``try_candidate`` (default: this process's cached
    simulator env).
    Returns the samples (observation, label or None, the rows tried) and the episode's
    figures."""
    env = env if env is not None else _cached_env(args_dict)
    k = int(args_dict["k"])
    budget = int(args_dict["lookahead_budget"])
    rng = np.random.default_rng(int(rng_seed))
    obs, _ = env.reset(seed=int(seed))
    samples, ret, done = [], 0.0, False
    lookaheads = agree = student_steps = 0
    counts = None
    while not done:
        label, tried = None, []
        for row, pair in enumerate(env.row_pairs[:budget]):
            ok = bool(env.session.try_candidate(*pair))
            lookaheads += 1
            tried.append([row, ok])
            if ok:
                label = row
                break
        u = float(rng.random())  # drawn at every step: the stream does not depend on the branch
        own = None
        if student is not None and env.row_pairs:
            own = int(np.argmax(row_logits(student, obs[None], k)[0]))
        if label is not None and u < beta:
            a = label
        elif own is not None:
            a, student_steps = own, student_steps + 1
        else:
            a = 0 if label is None else label
        if own is not None and label is not None:
            agree += own == label
        samples.append({"obs": np.round(obs.astype(float), 6).tolist(), "label": label,
                        "tried": tried, "action": int(a)})
        obs, r, term, trunc, info = env.step(a)
        ret += float(r)
        counts = info["counts"]
        done = bool(term or trunc)
    labelled = sum(s["label"] is not None for s in samples)
    return {"seed": int(seed), "samples": samples, "return": ret, "actions": len(samples),
            "objects_in_bin": int(counts["in_bin"]) if counts else 0,
            "cleared": bool(counts and counts["on_table"] == 0),
            "lookaheads": lookaheads, "labelled": labelled, "student_steps": student_steps,
            "student_agreement": (agree / labelled) if (student is not None and labelled) else None}


def _dagger_unit(args_dict: dict, seed: int, beta: float, student: dict | None, rng_seed: int,
                 index: int) -> tuple[int, dict]:
    return index, dagger_episode(args_dict, seed, beta, student, rng_seed)


# ---- the run ----------------------------------------------------------------------------
def _read_episodes(path: Path, repair: bool = False) -> dict[int, dict]:
    """Finished episodes of one iteration file, by episode index. A last line cut short by a
    kill is dropped (and, with ``repair``, cut off the file, so that new lines can follow):
    that episode is played again (:func:`eval.logs.read_jsonl`)."""
    from eval.logs import read_jsonl

    if not path.exists():
        return {}
    return {int(doc["index"]): doc for doc in read_jsonl(path, repair=repair)}


def _training_set(episodes: list[dict], k: int) -> tuple[np.ndarray, np.ndarray]:
    obs, y = [], []
    for ep in episodes:
        for s in ep["samples"]:
            if s["label"] is not None:
                obs.append(s["obs"])
                y.append(int(s["label"]))
    return np.asarray(obs, float).reshape(-1, k * ROW_DIM + k), np.asarray(y, dtype=np.int64)


def _share(flags: list) -> float | None:
    return float(np.mean(flags)) if flags else None


def _read_student(path: Path) -> dict:
    from eval.logs import read_json_object

    doc = read_json_object(path, "DAgger student", "delete it to refit")
    need = ("W1", "b1", "W2", "b2", "w3", "b3")
    if not all(n in doc for n in need):
        raise ValueError(f"{path}: expected a row scorer with {need}, got keys {sorted(doc)}")
    return doc


def train_dagger(args, run_units=None, unit=None) -> dict:
    """DAgger iterations (module docstring); resumable. ``args``: :class:`train.rl.TrainRLArgs`;
    ``unit(args_dict, seed, beta, student, rng_seed, index) -> (index, episode)`` plays one
    episode (default: :func:`dagger_episode` on this worker's simulator)."""
    from dataclasses import asdict

    from tqdm.auto import tqdm

    from agents.rl import write_policy
    from eval.backends import run_units as _run_units
    from eval.logs import JsonlWriter
    from train.rl import _settings, _write_json, plot_dagger

    run_units = run_units or _run_units
    unit = unit or _dagger_unit
    # all checked before anything is simulated or written: a bad setting found at the first
    # fit would cost a whole iteration and leave a run folder that a corrected --resume refuses
    for name in ("dagger_iterations", "dagger_episodes", "dagger_hidden", "dagger_epochs",
                 "lookahead_budget", "k", "action_cap"):
        integer_at_least(name, getattr(args, name), 1)
    if not 0.0 <= finite_number("dagger_beta", args.dagger_beta) <= 1.0:
        raise ValueError(f"expected dagger_beta in [0, 1], got {args.dagger_beta!r}")
    check_fit_rates(args.dagger_lr, args.dagger_weight_decay)
    # not the sim mode's default folder: PPO checkpoints and DAgger files stay apart
    run = Path(args.run_dir) if args.run_dir is not None else Path(args.out).with_name(
        Path(args.out).stem + "_dagger_run")
    run.mkdir(parents=True, exist_ok=True)
    settings = _settings(args, DAGGER_FIELDS)
    settings_path = run / "settings.json"
    if settings_path.exists():
        from eval.logs import read_json_object

        saved = read_json_object(settings_path, "DAgger settings", "choose another --run-dir")
        if not args.resume:
            raise ValueError(f"{run} holds a DAgger run; pass --resume to continue it or choose "
                             "another --run-dir")
        from train.rl import LEGACY_SETTINGS

        if {**LEGACY_SETTINGS, **saved} != settings:
            raise ValueError(f"{run} holds a DAgger run with other settings {saved} (requested "
                             f"{settings}); choose another --run-dir")
    else:
        _write_json(settings_path, settings)
    d = {key: (str(v) if isinstance(v, Path) else v) for key, v in asdict(args).items()}
    k, n_ep = int(args.k), int(args.dagger_episodes)
    t0 = time.perf_counter()
    history, student = [], None
    all_episodes: list[dict] = []
    for it in range(int(args.dagger_iterations)):
        beta = float(args.dagger_beta) ** it
        path = run / f"iter-{it:02d}.jsonl"
        done = _read_episodes(path, repair=True)
        units = [(d, int(args.train_seed) + it * n_ep + j, beta, student,
                  int(args.seed) * 1_000_003 + it * n_ep + j, j) for j in range(n_ep) if j not in done]
        bar = tqdm(total=n_ep, initial=n_ep - len(units), desc=f"DAgger iteration {it}",
                   disable=not args.progress)
        errors = []
        with JsonlWriter(path) as log:
            for _, res, err in run_units(unit, units, workers=int(args.workers)):
                if err is not None:
                    errors.append(err)
                    continue
                j, ep = res
                ep = {"index": j, "iteration": it, "beta": beta, **ep}
                log.write(ep)
                done[j] = ep
                bar.update(1)
        bar.close()
        if errors:
            raise RuntimeError(f"{len(errors)} DAgger episode(s) of iteration {it} failed (the others "
                               f"are kept; --resume plays the missing ones): {errors[0]!r}") from errors[0]
        episodes = [done[j] for j in range(n_ep)]
        all_episodes += episodes
        obs, y = _training_set(all_episodes, k)
        student_path = run / f"policy-{it:02d}.json"
        if student_path.exists():
            student = _read_student(student_path)
        else:
            student = fit_row_scorer(obs, y, k, hidden=int(args.dagger_hidden),
                                     epochs=int(args.dagger_epochs), lr=float(args.dagger_lr),
                                     weight_decay=float(args.dagger_weight_decay), seed=int(args.seed))
            _write_json(student_path, student)
        fit_acc = float(np.mean(np.argmax(row_logits(student, obs, k), axis=1) == y)) if len(y) else None
        mean = lambda key: float(np.mean([e[key] for e in episodes]))  # noqa: E731
        agreement = [e["student_agreement"] for e in episodes if e["student_agreement"] is not None]
        history.append({"iteration": it, "beta": beta, "episodes": n_ep,
                        "seeds": [int(args.train_seed) + it * n_ep, int(args.train_seed) + it * n_ep + n_ep - 1],
                        "actions": mean("actions"), "objects_in_bin": mean("objects_in_bin"),
                        "cleared": mean("cleared"), "return": mean("return"),
                        "lookaheads_per_action": float(sum(e["lookaheads"] for e in episodes)
                                                       / max(sum(e["actions"] for e in episodes), 1)),
                        "expert_row0_share": _share([s["label"] == 0 for e in episodes
                                                     for s in e["samples"] if s["label"] is not None]),
                        "student_agreement_on_play": float(np.mean(agreement)) if agreement else None,
                        "labelled_tables_so_far": int(len(y)), "student_fit_accuracy": fit_acc,
                        "student_train_loss": student.get("train_loss")})
    cv = (grouped_cv_agreement(all_episodes, k, hidden=int(args.dagger_hidden),
                               epochs=int(args.dagger_epochs), lr=float(args.dagger_lr),
                               weight_decay=float(args.dagger_weight_decay), seed=int(args.seed))
          if len(all_episodes) >= 5 else None)
    wall = time.perf_counter() - t0
    fig = plot_dagger(history, run / "learning_curve.png")
    training = {"mode": "dagger", **settings, "iterations": history, "cross_validated": cv,
                "train_seeds": [int(args.train_seed), int(args.train_seed) + len(history) * n_ep - 1]}
    write_policy(block_layers(student, k), Path(args.out), k,
                 None if args.model is None else str(args.model), training=training)
    _write_json(run / "history.json", history)
    last = history[-1]
    md = (f"DAgger from the lookahead ({len(history)} iterations x {n_ep} training piles, "
          f"{last['labelled_tables_so_far']} labelled tables, {wall:.0f} s this call) -> {args.out}; "
          + "; ".join(f"iteration {h['iteration']} (beta {h['beta']:.2f}): {h['actions']:.1f} actions, "
                      f"{h['objects_in_bin']:.2f} in the bin"
                      + ("" if h["student_agreement_on_play"] is None
                         else f", student = expert on {100 * h['student_agreement_on_play']:.0f} %")
                      for h in history)
          + ("" if cv is None else
             f"; on held-out training piles ({cv['folds']}-fold) the student picks the expert's row on "
             f"{100 * cv['student']:.0f} % of the tables, the ranker's first row is it on "
             f"{100 * cv['ranker_first_row']:.0f} %") + f"; curve: {fig}")
    # the wall time is returned, not written into the policy: the same training gives the same file
    return {**training, "train_wall_s_this_call": wall, "out": str(args.out), "run_dir": str(run), "markdown": md}
