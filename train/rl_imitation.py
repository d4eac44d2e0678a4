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
from train.row_scorer import (
    block_layers,
    check_fit_rates,
    fit_row_scorer,
    grouped_cv_agreement,
    row_logits,
    training_set,
)

__all__ = ["block_layers", "fit_row_scorer", "row_logits", "grouped_cv_agreement", "dagger_episode",
           "read_episodes", "train_dagger", "DAGGER_FIELDS"]

#: Settings a resumed DAgger run must share.
DAGGER_FIELDS = ("model", "k", "seed", "train_seed", "objects", "num_objects", "layout", "rim_height_m",
                 "action_cap", "action_cost", "dagger_episodes", "dagger_beta", "dagger_hidden",
                 "dagger_epochs", "dagger_lr", "dagger_weight_decay", "lookahead_budget")


# ---- one training episode (in a worker) -------------------------------------------------
def _build_env(args_dict: dict):
    from train.rl_envs import make_sim_env

    return make_sim_env(args_dict, 0, 1).unwrapped


def _cached_env(args_dict: dict):
    from eval.backends import cached_session

    key = ("dagger",) + tuple(str(args_dict[f]) for f in ("model", "objects", "num_objects", "layout",
                                                         "rim_height_m", "k", "action_cap", "action_cost"))
    return cached_session(_build_env, args_dict, key)


def dagger_episode(args_dict: dict, seed: int, beta: float, student: dict | None, rng_seed: int,
                   env: Any = None) -> dict:
    """Play one training pile with the expert labelling every table.

    Each step follows the expert's row with probability ``beta`` (when it found one), else
    the student's best row (the ranker's first row while there is no student).

    Parameters
    ----------
    args_dict : dict
        The run's settings (:class:`train.rl.TrainRLArgs` as a dict): ``k``,
        ``lookahead_budget`` and the pile cell.
    seed : int
        The training pile's seed.
    beta : float
        Probability of following the expert.
    student : dict or None
        The row scorer fitted so far (:func:`fit_row_scorer`).
    rng_seed : int
        Seed of the draws between expert and student.
    env : PileDecisionEnv, optional
        An env whose session has the privileged ``try_candidate`` (default: this process's
        cached simulator env).

    Returns
    -------
    dict
        The samples (observation, label or None, the rows tried, the action taken) and the
        episode's figures (return, actions, objects in the bin, lookaheads, agreement).
    """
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
def read_episodes(path: Path, repair: bool = False) -> dict[int, dict]:
    """Finished episodes of one iteration file, by episode index.

    A last line cut short by a kill is dropped (and, with ``repair``, cut off the file, so
    that new lines can follow): that episode is played again (:func:`eval.logs.read_jsonl`).

    Parameters
    ----------
    path : Path
        An ``iter-NN.jsonl`` file of a DAgger run folder; a missing file holds no episodes.
    repair : bool
        Cut a cut-short last line off the file.

    Returns
    -------
    dict of int to dict
        Each finished episode's line, by its ``index``.
    """
    from eval.logs import read_jsonl

    if not path.exists():
        return {}
    return {int(doc["index"]): doc for doc in read_jsonl(path, repair=repair)}


def _share(flags: list) -> float | None:
    return float(np.mean(flags)) if flags else None


def _read_student(path: Path) -> dict:
    from eval.logs import read_json_object

    doc = read_json_object(path, "DAgger student", "delete it to refit")
    need = ("W1", "b1", "W2", "b2", "w3", "b3")
    if not all(n in doc for n in need):
        raise ValueError(f"{path}: expected a row scorer with {need}, got keys {sorted(doc)}")
    return doc


def _check_dagger_args(args) -> None:
    """Refuse bad DAgger settings. All are checked before anything is simulated or written:
    a bad setting found at the first fit would cost a whole iteration and leave a run folder
    that a corrected ``--resume`` refuses."""
    for name in ("dagger_iterations", "dagger_episodes", "dagger_hidden", "dagger_epochs",
                 "lookahead_budget", "k", "action_cap"):
        integer_at_least(name, getattr(args, name), 1)
    if not 0.0 <= finite_number("dagger_beta", args.dagger_beta) <= 1.0:
        raise ValueError(f"expected dagger_beta in [0, 1], got {args.dagger_beta!r}")
    check_fit_rates(args.dagger_lr, args.dagger_weight_decay)


def _open_run_folder(args) -> tuple[Path, dict]:
    """The run folder (created) and its settings: a new folder gets ``settings.json``, an
    existing one is continued only with ``--resume`` and under the same settings."""
    from train.rl_run import run_settings, write_json

    # not the sim mode's default folder: PPO checkpoints and DAgger files stay apart
    run = Path(args.run_dir) if args.run_dir is not None else Path(args.out).with_name(
        Path(args.out).stem + "_dagger_run")
    run.mkdir(parents=True, exist_ok=True)
    settings = run_settings(args, DAGGER_FIELDS)
    settings_path = run / "settings.json"
    if settings_path.exists():
        from eval.logs import read_json_object

        saved = read_json_object(settings_path, "DAgger settings", "choose another --run-dir")
        if not args.resume:
            raise ValueError(f"{run} holds a DAgger run; pass --resume to continue it or choose "
                             "another --run-dir")
        from train.rl_run import check_same_settings

        check_same_settings(f"the DAgger run in {run}", saved, settings, "choose another --run-dir")
    else:
        write_json(settings_path, settings)
    return run, settings


def _play_iteration(args, args_dict: dict, run: Path, it: int, beta: float, student: dict | None,
                    run_units, unit) -> list[dict]:
    """The ``dagger_episodes`` episodes of iteration ``it``: those its file holds, the others
    played (``unit`` over ``run_units``) and appended to it as they finish. Returns them in
    episode order; raises once the others are saved when an episode failed."""
    from tqdm.auto import tqdm

    from eval.logs import JsonlWriter

    n_ep = int(args.dagger_episodes)
    path = run / f"iter-{it:02d}.jsonl"
    done = read_episodes(path, repair=True)
    units = [(args_dict, int(args.train_seed) + it * n_ep + j, beta, student,
              int(args.seed) * 1_000_003 + it * n_ep + j, j) for j in range(n_ep) if j not in done]
    bar = tqdm(total=n_ep, initial=n_ep - len(units), desc=f"DAgger iteration {it}",
               disable=not args.progress)
    errors = []
    with JsonlWriter(path) as log:
        for _, res, err in run_units(unit, units, workers=int(args.workers), backend=args.backend,
                                     address=args.address):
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
    return [done[j] for j in range(n_ep)]


def _fit_fields(args) -> dict:
    """The student fit's settings, as :func:`fit_row_scorer` takes them."""
    return dict(hidden=int(args.dagger_hidden), epochs=int(args.dagger_epochs), lr=float(args.dagger_lr),
                weight_decay=float(args.dagger_weight_decay), seed=int(args.seed))


def _iteration_student(args, run: Path, it: int, obs: np.ndarray, y: np.ndarray) -> dict:
    """The student after iteration ``it``: read from its file, or fitted on every labelled
    table so far and written there."""
    from train.rl_run import write_json

    student_path = run / f"policy-{it:02d}.json"
    if student_path.exists():
        return _read_student(student_path)
    student = fit_row_scorer(obs, y, int(args.k), **_fit_fields(args))
    write_json(student_path, student)
    return student


def _iteration_record(args, it: int, beta: float, episodes: list[dict], student: dict,
                      obs: np.ndarray, y: np.ndarray) -> dict:
    """The figures of one iteration: its episodes' means and the student's fit."""
    k, n_ep = int(args.k), int(args.dagger_episodes)
    fit_acc = float(np.mean(np.argmax(row_logits(student, obs, k), axis=1) == y)) if len(y) else None

    def mean(key):
        return float(np.mean([e[key] for e in episodes]))

    agreement = [e["student_agreement"] for e in episodes if e["student_agreement"] is not None]
    first_seed = int(args.train_seed) + it * n_ep
    return {"iteration": it, "beta": beta, "episodes": n_ep,
            "seeds": [first_seed, first_seed + n_ep - 1],
            "actions": mean("actions"), "objects_in_bin": mean("objects_in_bin"),
            "cleared": mean("cleared"), "return": mean("return"),
            "lookaheads_per_action": float(sum(e["lookaheads"] for e in episodes)
                                           / max(sum(e["actions"] for e in episodes), 1)),
            "expert_row0_share": _share([s["label"] == 0 for e in episodes
                                         for s in e["samples"] if s["label"] is not None]),
            "student_agreement_on_play": float(np.mean(agreement)) if agreement else None,
            "labelled_tables_so_far": int(len(y)), "student_fit_accuracy": fit_acc,
            "student_train_loss": student.get("train_loss")}


def _dagger_markdown(history: list[dict], n_ep: int, wall: float, out, cv: dict | None, fig: Path) -> str:
    """The one-line report of a DAgger run."""
    last = history[-1]
    return (f"DAgger from the lookahead ({len(history)} iterations x {n_ep} training piles, "
            f"{last['labelled_tables_so_far']} labelled tables, {wall:.0f} s this call) -> {out}; "
            + "; ".join(f"iteration {h['iteration']} (beta {h['beta']:.2f}): {h['actions']:.1f} actions, "
                        f"{h['objects_in_bin']:.2f} in the bin"
                        + ("" if h["student_agreement_on_play"] is None
                           else f", student = expert on {100 * h['student_agreement_on_play']:.0f} %")
                        for h in history)
            + ("" if cv is None else
               f"; on held-out training piles ({cv['folds']}-fold) the student picks the expert's row on "
               f"{100 * cv['student']:.0f} % of the tables, the ranker's first row is it on "
               f"{100 * cv['ranker_first_row']:.0f} %") + f"; curve: {fig}")


def train_dagger(args, run_units=None, unit=None) -> dict:
    """Run the DAgger iterations of the module docstring; resumable.

    Parameters
    ----------
    args : train.rl.TrainRLArgs
        The ``dagger_*`` settings, ``k``, ``seed``, ``train_seed``, the pile cell, ``out``,
        ``run_dir`` and ``resume``.
    run_units : callable, optional
        Runs the episodes (default :func:`eval.backends.run_units`).
    unit : callable, optional
        ``unit(args_dict, seed, beta, student, rng_seed, index) -> (index, episode)`` plays
        one episode (default: :func:`dagger_episode` on this worker's simulator).

    Returns
    -------
    dict
        The policy's training record, ``train_wall_s_this_call``, ``out``, ``run_dir`` and
        a ``markdown`` line.

    Raises
    ------
    ValueError
        For bad settings (before anything is written) or a run folder that cannot be resumed.
    RuntimeError
        When an episode failed (the others are kept for ``--resume``).
    """
    from dataclasses import asdict

    from agents.rl import write_policy
    from eval.backends import run_units as _run_units
    from train.rl_plots import plot_dagger
    from train.rl_run import write_json

    run_units = run_units or _run_units
    unit = unit or _dagger_unit
    _check_dagger_args(args)
    run, settings = _open_run_folder(args)
    d = {key: (str(v) if isinstance(v, Path) else v) for key, v in asdict(args).items()}
    k, n_ep = int(args.k), int(args.dagger_episodes)
    t0 = time.perf_counter()
    history, student = [], None
    all_episodes: list[dict] = []
    for it in range(int(args.dagger_iterations)):
        beta = float(args.dagger_beta) ** it
        episodes = _play_iteration(args, d, run, it, beta, student, run_units, unit)
        all_episodes += episodes
        obs, y = training_set(all_episodes, k)
        student = _iteration_student(args, run, it, obs, y)
        history.append(_iteration_record(args, it, beta, episodes, student, obs, y))
    cv = grouped_cv_agreement(all_episodes, k, **_fit_fields(args)) if len(all_episodes) >= 5 else None
    wall = time.perf_counter() - t0
    fig = plot_dagger(history, run / "learning_curve.png")
    training = {"mode": "dagger", **settings, "iterations": history, "cross_validated": cv,
                "train_seeds": [int(args.train_seed), int(args.train_seed) + len(history) * n_ep - 1]}
    write_policy(block_layers(student, k), Path(args.out), k,
                 None if args.model is None else str(args.model), training=training)
    write_json(run / "history.json", history)
    md = _dagger_markdown(history, n_ep, wall, args.out, cv, fig)
    # the wall time is returned, not written into the policy: the same training gives the same file
    return {**training, "train_wall_s_this_call": wall, "out": str(args.out), "run_dir": str(run), "markdown": md}
