"""The settings of a ``pile eval`` run: :class:`EvalArgs`, the fields that decide its results
(recorded in ``config.json`` and checked on resume) and the checks of bad input made before
any work starts."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from pile_task.config_checks import setting_differences
from pile_task.constants import CONTACT_OFFSET_M, RIM_HEIGHT_M, ROBOT_MODEL
from pile_task.files import file_sha256
from pile_task.layouts import CELLS

from .backends import check_backend
from .episode import EpisodeConfig

#: Agents whose trials are recorded by another command into the run folder, never run by
#: ``pile eval``: ``human`` (``pile operate --out`` the same folder, the same settings).
RECORDED_AGENTS: tuple[str, ...] = ("human",)

#: EvalArgs fields that change results; a resumed run must match them.
RESULT_FIELDS: tuple[str, ...] = ("seed", "objects", "num_objects", "layout", "action_cap",
                                   "stall_limit", "model", "policy", "contact_offset_m", "rim_height_m",
                                   "suite", "split")

@dataclass
class EvalArgs:
    """Run (or resume) agents on the same seeded piles: Table III, per-trial results, paired
    statistics and figures in one folder. The fields are the settings of one evaluation run.

    Attributes
    ----------
    agents : str
        Comma-separated agent names, in report order.
    trials : int or None
        Trials (piles) per agent, >= 1; trial ``i`` uses the pile seed ``seed + i`` for every
        agent (default 10), or with a bank its pile ``i`` (default: every pile of the bank).
    seed : int
        Seed of trial 0.
    objects : str
        Object set given to the session factory (``"paper10"``: the default 10 objects).
    num_objects : int or None
        Objects per pile (count); None: all of the object set.
    layout : str
        Pile layout (``pile_task.layouts.PILE_LAYOUTS``: "paper", the default, starts
        every object inside the graspable zone; "straddle" a fifth beyond the line; "far"
        the placement of runs made before layouts existed).
    contact_offset_m : float
        PhysX contact offset of every shape, m (``PileClear-v1``'s ``contact_offset_m``;
        the default is the one the shipped results use; a smaller offset makes interactions
        faster but moves the heuristic's figures: docs/experiments/contact-offset.md).
    rim_height_m : float
        Height of both reach rims of the cell, m (``PileClear-v1``'s ``rim_height_m``; the
        rims stop objects knocked out of reach, and a rim higher than the object beside it
        keeps the fingers from closing round it: docs/experiments/rim-height.md).
    workers : int
        Worker processes (>= 1); 1 runs every unit in this process. With ``backend="ray"``
        and no ``address``: the CPUs of the local Ray cluster started for the run.
    backend : str
        ``"process"`` (a pool of spawned processes) or ``"ray"`` (Ray tasks; ``pip install
        -e .[ray]``). Results are the same either way.
    address : str or None
        Address of a running Ray cluster (``"auto"``, ``"ray://host:10001"``, ``"host:6379"``);
        None: a local cluster is started and stopped by the run. Only with ``backend="ray"``.
    out : Path
        Results folder (created; reused for resume).
    action_cap : int
        Most actions (attempts, planning failures included) per trial; the default is the
        paper's.
    stall_limit : int or None
        Stop a trial after more than this many consecutive failed actions (VPG: 10);
        None: no such rule, as in the paper's own runs (use it to compare with Table III).
    model : Path or None
        Model file for the learning agents; must exist when given.
    policy : Path or None
        RL policy file (JSON, as ``pile train-rl --out`` writes it) for the ``rl`` agent;
        None: the shipped ``assets/models/rl_policy.json``. Must exist when given.
    video : bool
        Ask the session factory to record videos (the simulator side writes them), one folder
        per unit: out/videos/AGENT-TRIAL/.
    progress : bool
        Show tqdm progress bars (one per agent).
    suite : str or None
        A tier of the benchmark (:data:`pile_task.banks.tiers.TIERS`): the run takes the
        piles of its shipped bank (``split``), and from the bank the objects, the layout and
        the action cap (5 actions per object); ``seed``, ``objects``, ``num_objects``,
        ``layout`` and ``action_cap`` are then left at their defaults.
    split : str
        The tier's split with ``suite``: ``"test"`` (evaluation) or ``"train"``.
    bank : Path or None
        A bank file of one's own (``pile bank build``) instead of a tier's shipped one.
    log_decisions : bool
        Also log, with every attempt, the observation ``PileClearDecision-v0`` would show
        (the table of the first 8 rows of the SVM ranker of ``model``) and the row of the pair
        tried: the decision-level transitions ``pile dataset export`` writes as a Minari
        dataset. Changes no result (the agents do not see it).
    """

    agents: str = "all_random,random_grasp,heuristic,svm,oracle"
    trials: int | None = None
    seed: int = 0
    objects: str = "paper10"
    num_objects: int | None = None
    layout: str = "paper"
    contact_offset_m: float = CONTACT_OFFSET_M
    rim_height_m: float = RIM_HEIGHT_M
    workers: int = 1
    backend: str = "process"
    address: str | None = None
    out: Path = Path("runs/eval")
    action_cap: int = 50
    stall_limit: int | None = 10
    model: Path | None = None
    policy: Path | None = None
    video: bool = False
    progress: bool = True
    suite: str | None = None
    split: str = "test"
    bank: Path | None = None
    log_decisions: bool = False

    def agent_list(self) -> list[str]:
        """The agent names of ``agents``, stripped, in order."""
        return [a.strip() for a in str(self.agents).split(",") if a.strip()]

    def result_config(self) -> dict:
        """The settings that determine results, as plain JSON values."""
        d = {k: getattr(self, k) for k in RESULT_FIELDS}
        d["model"] = None if self.model is None else str(self.model)
        d["policy"] = None if self.policy is None else str(self.policy)
        # A path names a file, not its content: a model retrained into the same path must
        # not resume a run begun with the old one. Without a path the agents read the
        # shipped files, which a retraining can overwrite just as well: their content counts.
        d["model_sha256"] = file_sha256(self.model if self.model is not None else _default_file("model"))
        d["policy_sha256"] = file_sha256(self.policy if self.policy is not None else _default_file("policy"))
        d["robot_model"] = ROBOT_MODEL  # the simulator's, not a setting: recorded so runs never mix
        # where each cell's workspace ends decides when a pile counts as cleared
        d["workspace_radius_m"] = {name: c.workspace_radius_m for name, c in sorted(CELLS.items())}
        # the piles by their content: a bank rebuilt into the same path holds other piles
        d["bank_sha256"] = None if self.bank is None else file_sha256(self.bank)
        return d


def resolve_suite(args: EvalArgs) -> EvalArgs:
    """``args`` with the bank's settings filled in (``suite`` / ``bank``: the piles, objects,
    layout, action cap and trial count of the bank), or the seeded default of 10 trials.

    Raises
    ------
    ValueError
        An unknown tier or split, a bank of another cell or package version, settings that
        contradict the bank's, or more trials than the bank holds.
    FileNotFoundError
        A tier whose shipped bank is missing, or a bank path that does not exist.
    """
    from dataclasses import replace

    if args.suite is None and args.bank is None:
        return args if args.trials is not None else replace(args, trials=10)
    from pile_task.banks import check_bank_matches, load_bank
    from pile_task.banks.tiers import check_split, shipped_bank_path, tier

    path = args.bank
    if path is None:
        tier(args.suite)
        path = shipped_bank_path(args.suite, check_split(args.split))
        if not path.is_file():
            raise FileNotFoundError(f"no shipped bank of {args.suite}/{args.split} at {path}: build one with "
                                    f"`pile bank build --tier {args.suite} --split {args.split}` and pass --bank")
    bank = load_bank(path)
    check_bank_matches(bank, str(path))
    if args.suite is not None and (bank.tier, bank.split) != (args.suite, args.split):
        raise ValueError(f"expected a bank of {args.suite}/{args.split}, got {path} of {bank.tier}/{bank.split}")
    set_by_bank = dict(seed=bank.piles[0].seed, objects=bank.env["objects"], num_objects=bank.env["num_objects"],
                       layout=bank.env["layout"], action_cap=bank.action_cap)
    defaults = dict(seed=0, objects="paper10", num_objects=None, layout="paper", action_cap=50)
    clash = {k: getattr(args, k) for k in set_by_bank if getattr(args, k) not in (defaults[k], set_by_bank[k])}
    if clash:
        raise ValueError(f"expected {sorted(clash)} left at their defaults with a bank (it sets them), got {clash}")
    trials = len(bank) if args.trials is None else int(args.trials)
    if not 1 <= trials <= len(bank):
        raise ValueError(f"expected --trials in [1, {len(bank)}] (the bank's piles), got {args.trials}")
    return replace(args, **set_by_bank, trials=trials, suite=bank.tier, split=bank.split, bank=Path(path))


def unit_seed(args: EvalArgs, trial: int) -> int:
    """The pile seed of trial ``trial``: ``seed + trial``, or the bank's pile ``trial``."""
    if args.bank is None:
        return int(args.seed) + int(trial)
    return bank_seeds(str(args.bank))[int(trial)]


_BANK_SEEDS: dict[str, list[int]] = {}


def bank_seeds(path: str) -> list[int]:
    """The pile seeds of the bank at ``path`` (read once per process)."""
    if path not in _BANK_SEEDS:
        from pile_task.banks import load_bank

        _BANK_SEEDS[path] = load_bank(path).seeds()
    return _BANK_SEEDS[path]


def _default_file(kind: str) -> Path | None:
    """The shipped model (``kind="model"``) or RL policy the agents read when no path is
    given; None where the agents package is not there to say."""
    try:
        if kind == "model":
            from agents.registry import DEFAULT_MODEL_PATH as path
        else:
            from agents.rl import DEFAULT_POLICY_PATH as path
    except ImportError:
        return None
    return Path(path)


def config_differences(have: dict, want: dict) -> dict:
    """``{key: (stored, requested)}`` of the result settings that differ (a setting the stored
    config lacks reads ``"not recorded"``: a run from before it was recorded is refused)."""
    # the same file content under another spelling of its path (relative, absolute) is the
    # same model: the hash decides where both sides have one
    same_content = {k for k in ("model", "policy")
                    if have.get(f"{k}_sha256") is not None and have.get(f"{k}_sha256") == want.get(f"{k}_sha256")}
    return {k: d for k, d in setting_differences(have, want).items() if k not in same_content}


def registered_agent_names() -> tuple[str, ...]:
    """The agent names the agents package registers (``agents.registry.known_agents``)."""
    # no fallback list: a broken agents package must fail here, by its own error, not
    # hide behind names that no longer match what it registers
    from agents.registry import known_agents

    return tuple(known_agents())


def validate_agents(args: EvalArgs, known_agents: Sequence[str] | None) -> list[str]:
    """Check the run's settings before any work starts; the agent names, in order.

    Parameters
    ----------
    args : EvalArgs
        The run's settings.
    known_agents : sequence of str or None
        Accepted agent names; None: those the agents package registers and installed
        packages declare. Recorded agents (:data:`RECORDED_AGENTS`) and entries
        ``MODULE:ATTR`` are always accepted (an entry is checked when its agent is built).

    Returns
    -------
    list of str
        ``args.agent_list()``.

    Raises
    ------
    ValueError
        No, a repeated or an unknown agent; trials, seed, workers, backend, object count,
        layout, contact offset, rim height or episode limits out of range; non-default cell
        settings with recorded agents; ``--policy`` without the ``rl`` agent.
    FileNotFoundError
        A model or policy path that does not exist.
    """
    names = args.agent_list()
    if not names:
        raise ValueError(f"expected at least one agent name in --agents, got {args.agents!r}")
    dupes = sorted({a for a in names if names.count(a) > 1})
    if dupes:
        raise ValueError(f"expected each agent once in --agents, got {dupes} more than once")
    from agents.registry import is_entry

    known = (tuple(known_agents) if known_agents is not None else registered_agent_names()) + RECORDED_AGENTS
    unknown = [a for a in names if a not in known and not is_entry(a)]
    if unknown:
        raise ValueError(f"unknown agent(s) {unknown}; known agents: {', '.join(known)}, or an entry MODULE:ATTR")
    if isinstance(args.trials, bool) or int(args.trials) < 1:
        raise ValueError(f"expected --trials >= 1, got {args.trials}")
    # pile seeds seed .. seed + trials - 1 go to numpy's seeding: checked here, not per unit
    if isinstance(args.seed, bool) or not 0 <= int(args.seed) <= 2**32 - int(args.trials):
        raise ValueError(f"expected --seed in [0, 2**32 - trials], got {args.seed}")
    if int(args.workers) < 1:
        raise ValueError(f"expected --workers >= 1, got {args.workers}")
    check_backend(args.backend, args.address)
    if args.num_objects is not None and int(args.num_objects) < 1:
        raise ValueError(f"expected --num-objects >= 1 (or None), got {args.num_objects}")
    from pile_task.layouts import pile_layout

    pile_layout(args.layout)  # an unknown name fails here, listing the known ones
    from pile_task.config_checks import contact_offset, rim_height

    co = contact_offset("--contact-offset-m", args.contact_offset_m)
    rh = rim_height("--rim-height-m", args.rim_height_m)
    if (co != CONTACT_OFFSET_M or rh != RIM_HEIGHT_M) and any(a in RECORDED_AGENTS for a in names):
        raise ValueError(f"expected the default --contact-offset-m {CONTACT_OFFSET_M} and --rim-height-m "
                         f"{RIM_HEIGHT_M} with recorded agents ({', '.join(RECORDED_AGENTS)}): pile operate "
                         f"records at the defaults, got {co!r} and {rh!r}")
    EpisodeConfig(action_cap=args.action_cap, stall_limit=args.stall_limit)  # checks both
    if args.model is not None and not Path(args.model).is_file():
        raise FileNotFoundError(f"model file not found: {args.model}")
    if args.policy is not None:
        if "rl" not in names:
            raise ValueError(f"--policy is for the rl agent, which is not in --agents ({args.agents!r})")
        if not Path(args.policy).is_file():
            raise FileNotFoundError(f"policy file not found: {args.policy}")
    return names


def check_simulator_inputs(args: EvalArgs, sessions: bool = True, agents: bool = True) -> None:
    """Read what the simulator's sessions and the registered agents will read, once, before
    config.json records it and units start.

    Otherwise an objects folder that does not load, or a model or policy file of the wrong
    kind, would fail in every unit, and the folder would then refuse the corrected run as "a
    run with other settings".

    Parameters
    ----------
    args : EvalArgs
        The run's settings.
    sessions, agents : bool
        Whether the default session / agent factory is in use (another one may read other
        objects and files).
    """
    if sessions:
        from pile_task.objects.sets import OBJECT_SETS, load_object_set

        if args.objects not in OBJECT_SETS:  # a folder: loaded (its decompositions cached) once
            load_object_set(str(args.objects), seed=0, num_objects=args.num_objects)
    if agents:
        if args.model is not None:
            from agents.model_file import load_model

            load_model(args.model)
        if args.policy is not None:
            from agents.rl import load_policy

            load_policy(args.policy)
        if args.model is not None and "rl" in args.agent_list():
            # rl ranks with its policy's own model and refuses another: refused in its unit,
            # it would fail only after the other agents' units ran, with config.json holding
            # the wrong --model
            from agents.rl import make_rl_agent

            make_rl_agent(model_path=args.model, policy_path=args.policy)
