"""Compare action-selection agents on paired piles (the paper's section VII-A experiment).

Trial ``i`` of every agent uses the pile seed ``args.seed + i``, so all agents face the same
piles. A work unit is one (agent, trial); units run in-process (``workers=1``), spread over
``workers`` spawned processes, or over a Ray cluster (``backend="ray"``, see
:mod:`eval.backends`), and each depends only on its agent and seed, so results depend
neither on the number of workers nor on the backend. A worker keeps its simulator session
from unit to unit (the scene is rebuilt on every reset).

Output folder (``args.out``)::

    config.json              the settings that determine results (checked on resume)
    attempts/{agent}-{trial:03d}.jsonl   one attempt log per unit (its own file)
    trials.jsonl             one TrialResult per finished unit, written by the parent only
                             (as units finish; sorted by (agent, trial) once all are done)
    summary.json, summary.md, table3.md, fig6.png, fig7.png, grasps.md, grasps.json
                             (summary.md/json: per-agent 95 % intervals and paired
                             differences with Wilcoxon tests, :mod:`eval.paired`)

A ``human`` agent (:data:`RECORDED_AGENTS`) is never run here: its trials are the ones
``pile operate`` recorded in the same folder, reported beside the agents'.

Resume: units already in ``trials.jsonl`` are skipped (a truncated last line from a killed
run is repaired first); a unit with an attempt log but no trial line is rerun from scratch.
"""

from __future__ import annotations

import copy
import json
import logging
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from pile_task.config_checks import describe_differences
from pile_task.constants import CONTACT_OFFSET_M, RIM_HEIGHT_M
from pile_task.files import run_folder_lock, write_atomic

from .backends import cached_session, close_cached_session, run_units
from .compare import check_trial, paired_report, with_repeats
from .episode import EpisodeConfig, TrialResult, run_episode
from .logs import AttemptLog, JsonlWriter, dumps_record, read_json_object, read_jsonl, repair_jsonl
from .report import plot_fig6, plot_fig7, summary_markdown, write_summary, write_table3
from .run_config import (
    RECORDED_AGENTS,
    EvalArgs,
    check_simulator_inputs,
    config_differences,
    resolve_suite,
    unit_seed,
    validate_agents,
)
from .stats import summarize

__all__ = ["EvalArgs", "main", "default_session_factory",
           "default_agent_factory", "attempt_log_path", "run_unit", "longest_first"]

log = logging.getLogger(__name__)

def default_session_factory(args: EvalArgs) -> Any:
    """The simulator session: ``pile_task.interaction.make_session(args)`` (imported lazily)."""
    from pile_task.interaction import make_session

    return make_session(args)


def default_agent_factory(name: str, args: EvalArgs) -> Any:
    """``agents.make(name)``, with ``model_path=args.model`` when a model is given and, for
    ``rl``, ``policy_path=args.policy`` when a policy is given."""
    import agents

    kwargs = {}
    if args.model is not None:
        kwargs["model_path"] = args.model
    if name == "rl" and args.policy is not None:
        kwargs["policy_path"] = args.policy
    kwargs.update(training_rows_for(name, args.model))
    return agents.make(name, **kwargs)


def training_rows_for(name: str, model_path) -> dict:
    """``{"base_data": (X, Y)}`` for an agent that refits on its start model's training rows
    (:data:`agents.registry.NEEDS_TRAINING_ROWS`), rebuilt from the model file; else ``{}``."""
    from agents.registry import DEFAULT_MODEL_PATH, NEEDS_TRAINING_ROWS

    if name not in NEEDS_TRAINING_ROWS:
        return {}
    from agents.training_rows import training_rows

    return {"base_data": training_rows(model_path if model_path is not None else DEFAULT_MODEL_PATH)}


def attempt_log_path(out: Path, agent: str, trial: int) -> Path:
    """Where unit (agent, trial) writes its attempt log."""
    return Path(out) / "attempts" / f"{agent}-{int(trial):03d}.jsonl"


def _decision_tables(args: EvalArgs) -> Any:
    """With ``args.log_decisions``: the decision env's tables (its default ranker, the SVM
    of ``args.model`` or the shipped one, and its 8 rows), else None."""
    if not getattr(args, "log_decisions", False):
        return None
    from agents.decision import default_ranker
    from pile_task.decision_env import DecisionTables

    return DecisionTables(default_ranker(args.model), k=8)


def run_unit(args: EvalArgs, agent_name: str, trial: int,
             session_factory: Callable[[EvalArgs], Any],
             agent_factory: Callable[[str, EvalArgs], Any], label: str | None = None) -> dict:
    """Run one (agent, trial) unit; write its attempt log; return its TrialResult dict.

    ``agent_name`` is what ``agent_factory`` builds the agent from (a registered name or a
    user's entry ``MODULE:ATTR``); ``label`` (default ``agent_name``) names it in the
    records and files (:func:`agent_labels`).

    Top-level so that worker processes can run it. Builds its own agent and reuses the
    process's session (:func:`eval.backends.cached_session`; a fresh one when recording
    videos), which rebuilds its scene on reset, so the result depends only on (agent, seed).
    """
    seed = unit_seed(args, trial)
    spec, agent_name = agent_name, label or agent_name
    path = attempt_log_path(args.out, agent_name, trial)
    if path.exists():
        path.unlink()  # a partial log from a killed run: start the unit from scratch
    config = EpisodeConfig(action_cap=args.action_cap, stall_limit=args.stall_limit)
    reuse = not args.video
    if not reuse:
        # each unit records into a folder of its own: a fresh session's recorder numbers its
        # videos from 0, and every unit overwrote (in parallel: raced on) OUT/videos/0.mp4
        args = copy.copy(args)
        args.video_dir = str(unit_video_dir(args.out, agent_name, trial))
        shutil.rmtree(args.video_dir, ignore_errors=True)  # a killed unit's partial video
    session = (cached_session(session_factory, args, _session_key(args, session_factory)) if reuse
               else session_factory(args))
    try:
        _check_session_layout(session, args.layout, args.contact_offset_m, args.rim_height_m)
        agent = agent_factory(spec, args)
        with AttemptLog(path) as alog:
            result: TrialResult = run_episode(
                session, agent, seed, config, alog,
                {"agent": agent_name, "trial": int(trial), "objects": args.objects,
                 "num_objects": args.num_objects, "layout": args.layout},
                decisions=_decision_tables(args))
    except BaseException:
        if reuse:
            close_cached_session()  # a session that failed mid-unit is not trusted again
        raise
    finally:
        if not reuse:
            session.close()
    return result.to_dict()


def unit_video_dir(out: Path, agent: str, trial: int) -> Path:
    """Where ``pile eval --video`` records the video of one (agent, trial) unit."""
    return Path(out) / "videos" / f"{agent}-{int(trial):03d}"


def _session_key(args: EvalArgs, factory: Callable[[EvalArgs], Any]) -> tuple:
    # What a session factory may read from the args (see interaction.make_session).
    return (getattr(factory, "__module__", ""), getattr(factory, "__qualname__", repr(factory)),
            str(args.objects), args.num_objects, str(args.layout), float(args.contact_offset_m),
            float(args.rim_height_m), bool(args.video), str(args.out), str(getattr(args, "bank", None)))


def _check_session_layout(session: Any, layout: str, contact_offset_m: float = CONTACT_OFFSET_M,
                          rim_height_m: float = RIM_HEIGHT_M) -> None:
    # A session factory that ignores args.layout (or the contact offset, the rims' height)
    # would label results with settings they were not made with.
    u = getattr(session, "u", None)
    pl = getattr(u, "pile_layout", None)
    if pl is not None and pl.name != layout:
        raise ValueError(f"expected the session's env to place piles with layout {layout!r}, "
                         f"got {pl.name!r}: the session factory does not pass args.layout on")
    co = getattr(u, "contact_offset_m", None)
    if co is not None and abs(float(co) - float(contact_offset_m)) > 1e-12:
        raise ValueError(f"expected the session's env with contact offset {contact_offset_m!r} m, got {co!r} m: "
                         "the session factory does not pass args.contact_offset_m on")
    cell = getattr(u, "layout", None)
    rims = (getattr(cell, "reach_rim_height_m", None), getattr(cell, "reach_rim_inner_height_m", None))
    if None not in rims and any(abs(float(h) - float(rim_height_m)) > 1e-12 for h in rims):
        raise ValueError(f"expected the session's env with rims {rim_height_m!r} m high, got {rims} m: "
                         "the session factory does not pass args.rim_height_m on")


def _check_resume_config(out: Path, args: EvalArgs) -> None:
    cfg_path = out / "config.json"
    want = args.result_config()
    if cfg_path.exists():
        stored = read_json_object(cfg_path, "run config", "choose another --out or delete that folder")
        diff = config_differences(stored, want)
        if diff:
            raise ValueError(f"{out} holds a run made with other settings ({describe_differences(diff)}): "
                             "choose another --out or delete that folder")
        return
    if (out / "trials.jsonl").exists() and (out / "trials.jsonl").stat().st_size > 0:
        # trials without the settings they ran under: adopting them would mix runs
        raise ValueError(f"{out} holds trials but no config.json, so their settings cannot be "
                         "checked; choose another --out or delete that folder")
    write_atomic(cfg_path, json.dumps(want, indent=2) + "\n")


def _read_done(trials_path: Path) -> dict[tuple[str, int], dict]:
    done: dict[tuple[str, int], dict] = {}
    if not trials_path.exists():
        return done
    repair_jsonl(trials_path)
    for n, rec in enumerate(read_jsonl(trials_path), start=1):
        if not isinstance(rec, dict) or "agent" not in rec or "trial" not in rec:
            raise ValueError(f"{trials_path}: record {n} has no agent or trial: {rec}")
        check_trial(rec, f"{trials_path}: record {n}")  # a missing 'cleared' failed in the report
        key = (rec["agent"], rec["trial"])
        if key in done:
            log.warning("%s: unit %s appears twice; keeping the first", trials_path, key)
            continue
        done[key] = rec
    return done


def longest_first(todo: list[tuple[str, int]], args: EvalArgs,
                   agent_factory: Callable[[str, EvalArgs], Any],
                   specs: dict[str, str] | None = None) -> list[tuple[str, int]]:
    """The order units are handed to the workers: agents that look ahead first, then trial by trial.

    Agents that look ahead in the simulator (``bind``: the oracle tries candidates before it
    acts, so its units run much longer) go first: with the long units at the end, one worker
    would finish them alone while the others idle. Results do not depend on the order.

    Parameters
    ----------
    todo : list of (agent, trial)
        The units still to run.
    args : EvalArgs
        Given to ``agent_factory``.
    agent_factory : callable
        ``agent_factory(name, args) -> agent``; a name whose agent cannot be built is left
        with the others (its unit reports the error).
    specs : dict, optional
        ``{label: what agent_factory builds it from}`` where the two differ (user entries).

    Returns
    -------
    list of (agent, trial)
        ``todo`` reordered.
    """
    slow = set()
    for name in {a for a, _ in todo}:
        try:
            agent = agent_factory((specs or {}).get(name, name), args)
        except Exception:  # the unit itself reports a broken agent
            continue
        if callable(getattr(agent, "bind", None)):
            slow.add(name)
    return sorted(todo, key=lambda u: (u[0] not in slow, u[1]))


def _write_sorted(trials_path: Path, done: dict[tuple[str, int], dict],
                  order: dict[str, int]) -> None:
    """Rewrite trials.jsonl in (agent, trial) order, atomically: the same file whatever the
    backend, the number of workers or the order units finished in."""
    rank = lambda u: (order.get(u[0], len(order)), u[0], u[1])  # noqa: E731
    write_atomic(trials_path, "".join(dumps_record(done[unit]) + "\n" for unit in sorted(done, key=rank)))


def _check_recorded(units: list[tuple[str, int]], done: dict, trials_path: Path, out: Path,
                    args: EvalArgs) -> None:
    """Refuse a run whose recorded (human) trials are not all in ``trials.jsonl``: this runner
    cannot make them, ``pile operate`` records them with the same settings."""
    missing = [u for u in units if u not in done and u[0] in RECORDED_AGENTS]
    if missing:
        raise ValueError(
            f"the {missing[0][0]!r} trials {sorted(t for _, t in missing)} are not in {trials_path}: "
            f"record them with `pile operate --out {out} --seed {args.seed} --trials {args.trials} "
            f"--objects {args.objects} --num-objects {args.num_objects} --layout {args.layout} "
            f"--action-cap {args.action_cap} --stall-limit {args.stall_limit}` (the same "
            "settings), then run this again")


def agent_labels(names: Sequence[str], args: EvalArgs, agent_factory: Callable[[str, EvalArgs], Any]
                 ) -> dict[str, str]:
    """``{label: spec}`` of the run's agents, in ``names`` order: a registered name labels
    itself; a user's agent (``MODULE:ATTR`` or an installed entry point) is built once here,
    so that a module that does not import, a missing attribute or a factory that returns no
    agent fails before any work, and is labelled by its ``name`` (or its entry).

    Raises
    ------
    ValueError
        A user's agent that cannot be built, or two agents that report under one name.
    """
    from agents.registry import agent_label, entry_point_agents, is_entry

    installed = entry_point_agents()
    labels: dict[str, str] = {}
    for spec in names:
        label = agent_label(spec, agent_factory(spec, args)) if is_entry(spec) or spec in installed else spec
        if label in labels:
            raise ValueError(f"expected agents under distinct names, got {spec!r} and {labels[label]!r} "
                             f"both reporting as {label!r}")
        labels[label] = spec
    return labels


def _record_failure(out: Path, unit: tuple[str, int], args: EvalArgs, err: BaseException) -> None:
    """Append a failed unit and its reason to ``failures.jsonl`` (a rerun runs it again)."""
    with JsonlWriter(out / "failures.jsonl") as w:
        w.write({"agent": unit[0], "trial": int(unit[1]), "seed": unit_seed(args, unit[1]),
                 "error": f"{type(err).__name__}: {err}"})


def _run_todo(args: EvalArgs, names: list[str], todo: list[tuple[str, int]], done: dict,
              trials_path: Path, session_factory: Callable[[EvalArgs], Any],
              agent_factory: Callable[[str, EvalArgs], Any],
              specs: dict[str, str] | None = None) -> list[tuple[tuple[str, int], BaseException]]:
    """Run the units of ``todo`` on the chosen backend, appending each finished one to
    ``trials.jsonl`` and ``done`` as it comes; the units that failed, with their errors (each
    also in ``failures.jsonl``). ``specs``: :func:`agent_labels`, where labels and what the
    factory builds differ."""
    from agents.registry import is_entry

    errors: list[tuple[tuple[str, int], BaseException]] = []
    specs = specs or {}
    # a user's MODULE:ATTR travels to Ray workers with the tasks (Ray's runtime_env)
    ship = sorted({s.partition(":")[0] for s in specs.values() if is_entry(s)})

    from tqdm.auto import tqdm

    bars = {
        a: tqdm(total=int(args.trials), initial=sum((a, t) in done for t in range(args.trials)),
                desc=a, position=i, leave=True, disable=not args.progress)
        for i, a in enumerate(names)
    }
    try:
        with JsonlWriter(trials_path) as writer:
            def finish(unit: tuple[str, int], result: dict) -> None:
                writer.write(result)  # the parent is the only writer of trials.jsonl
                done[unit] = result
                bars[unit[0]].update(1)
                bars[unit[0]].set_postfix(cleared=sum(
                    bool(r["cleared"]) for (a, _), r in done.items() if a == unit[0]))

            for k, result, err in run_units(
                    run_unit, [(args, specs.get(a, a), t, session_factory, agent_factory, a) for a, t in todo],
                    workers=int(args.workers), backend=args.backend, address=args.address, py_modules=ship):
                if err is None:
                    finish(todo[k], result)
                else:  # keep the other units; report at the end
                    log.error("unit %s failed: %r", todo[k], err)
                    _record_failure(Path(args.out), todo[k], args, err)
                    errors.append((todo[k], err))
    finally:
        for bar in bars.values():
            bar.close()
        close_cached_session()  # the in-process session (workers' die with them)
    return errors


def _write_results(args: EvalArgs, out: Path, names: list[str], units: list[tuple[str, int]],
                   done: dict, trials_path: Path) -> dict:
    """Sort ``trials.jsonl`` and write the summary, Table III, the figures and the grasp
    report of the requested units; the summary."""
    order = {a: i for i, a in enumerate(names)}
    trials = sorted((done[u] for u in units), key=lambda r: (order[r["agent"]], r["trial"]))
    _write_sorted(trials_path, done, order)
    summary = summarize(trials)
    counted = with_repeats(trials, out / "attempts")
    paired = paired_report(counted, int(args.action_cap))
    for agent, stats in summary.items():
        stats["action_cap"] = int(args.action_cap)
        stats["intervals"] = paired["intervals"][agent]
        stats["paired"] = [r for r in paired["paired"] if r["a"] == agent]
    write_summary(summary, out / "summary.json")
    write_table3(counted, out / "table3.md")
    plot_fig6(summary, out / "fig6.png")
    plot_fig7(summary, out / "fig7.png")
    (out / "summary.md").write_text(summary_markdown(summary), encoding="utf-8")
    # grasps.md / grasps.json: where the grasps went (planning failures, kinds, objects)
    from .grasp_report import write_report

    write_report(out, [attempt_log_path(out, a, t) for a, t in units])
    return summary


def main(args: EvalArgs, session_factory: Callable[[EvalArgs], Any] | None = None,
         agent_factory: Callable[[str, EvalArgs], Any] | None = None,
         known_agents: Sequence[str] | None = None) -> dict:
    """Run (or resume) an evaluation and write its tables and figures.

    Parameters
    ----------
    args : EvalArgs
        The run's settings.
    session_factory : callable, optional
        ``session_factory(args) -> PileSession``, a picklable top-level callable (it is sent
        to worker processes); default :func:`default_session_factory`.
    agent_factory : callable, optional
        ``agent_factory(name, args) -> agent``, picklable; default
        :func:`default_agent_factory`.
    known_agents : sequence of str, optional
        Accepted agent names; default: ``agents.registry.known_agents()``.

    Returns
    -------
    dict
        :func:`eval.stats.summarize` of the requested units, agents in ``args.agents``
        order.

    Raises
    ------
    ValueError
        Bad settings (unknown or repeated agent, trials < 1, workers < 1, bad limits), or an
        output folder holding a run with other result-affecting settings. Raised before any
        work starts.
    FileNotFoundError
        A model path that does not exist.
    RuntimeError
        Some units failed; the others are saved and a rerun resumes with the failed ones. Or
        another process is running into the same folder (:func:`pile_task.files.run_folder_lock`).
    """
    args = resolve_suite(args)
    specs = validate_agents(args, known_agents)
    check_simulator_inputs(args, sessions=session_factory is None, agents=agent_factory is None)
    session_factory = session_factory or default_session_factory
    agent_factory = agent_factory or default_agent_factory
    labels = agent_labels(specs, args, agent_factory)
    names = list(labels)
    out = Path(args.out)
    with run_folder_lock(out):
        _check_resume_config(out, args)
        (out / "attempts").mkdir(parents=True, exist_ok=True)
        trials_path = out / "trials.jsonl"
        done = _read_done(trials_path)
        units = [(a, t) for a in names for t in range(int(args.trials))]
        _check_recorded(units, done, trials_path, out, args)
        todo = longest_first([u for u in units if u not in done], args, agent_factory, labels)
        errors = _run_todo(args, names, todo, done, trials_path, session_factory, agent_factory, labels)
        if not errors:
            return _write_results(args, out, names, units, done, trials_path)
    units_txt = ", ".join(f"{a}-{t:03d}" for (a, t), _ in errors)
    raise RuntimeError(
        f"{len(errors)} unit(s) failed ({units_txt}), their reasons in {out / 'failures.jsonl'}; "
        f"finished units are saved in {trials_path}, rerun to resume. First error: "
        f"{type(errors[0][1]).__name__}: {errors[0][1]}") from errors[0][1]


if __name__ == "__main__":
    import tyro

    main(tyro.cli(EvalArgs))
