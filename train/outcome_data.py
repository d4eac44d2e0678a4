"""The logged outcomes an ordering policy is fitted on, as one compact file.

Every attempt that ``pile eval`` or ``pile learn`` logged is a chosen (facet, action) and its
judged outcome. The outcome-fitted policy (``pile train-rl --mode outcomes``) reads of each
attempt only its facet's 41 features, the action, whether it succeeded, whether the facet lay
in the graspable zone and the pile's seed; :func:`collect_outcomes` gathers those from run
folders, :func:`save_outcomes` writes them as one compressed ``.npz`` (numpy arrays, no
pickle) and :func:`load_outcomes` reads them back, checked. A fit from the file and a fit
from the run folders it was collected from are the same fit, bit for bit: the rows keep the
folders' order and the features their float64 values.

File layout (``np.savez_compressed``; every array has one entry per attempt, N):

=====================  ================  ==================================================
key                    dtype, shape      meaning
=====================  ================  ==================================================
``features``           float64 (N, 41)   the facet's features, Table I order
``action``             str (N,)          ``grasp_p``, ``grasp_s``, ``push`` or ``pull``
``success``            bool (N,)         the action's objective met (the paper's success)
``in_graspable_zone``  bool (N,)         the facet inside the graspable zone
``seed``               int64 (N,)        the pile's seed (-1: not logged)
``run``                int64 (N,)        index of the run folder in ``meta["runs"]``
``meta``               str ()            JSON: format, version, runs, cell, package version
=====================  ================  ==================================================
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pile_task.config_checks import check_recorded_settings
from pile_task.files import package_version, write_atomic
from pile_task.types import ACTIONS, AFFORDANCES, N_FEATURES

__all__ = ["OUTCOMES_FORMAT", "OUTCOMES_VERSION", "OutcomeData", "collect_outcomes", "save_outcomes",
           "load_outcomes", "run_folders"]

OUTCOMES_FORMAT = "pile-task-outcomes"
OUTCOMES_VERSION = 1
_ARRAYS = {"features": (np.float64, 2), "action": (np.str_, 1), "success": (np.bool_, 1),
           "in_graspable_zone": (np.bool_, 1), "seed": (np.int64, 1), "run": (np.int64, 1)}


@dataclass
class OutcomeData:
    """The logged attempts of some runs, one entry per attempt (module docstring)."""

    features: np.ndarray
    action: np.ndarray
    success: np.ndarray
    in_graspable_zone: np.ndarray
    seed: np.ndarray
    run: np.ndarray
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(len(self.features))


def run_folders(paths) -> list[Path]:
    """The run folders ``paths`` (each with ``config.json`` and ``attempts/``), each once."""
    runs = []
    for p in paths:
        p = Path(p)
        if not (p / "config.json").is_file() or not (p / "attempts").is_dir():
            raise FileNotFoundError(f"expected a pile eval or pile learn run folder (config.json, trials.jsonl, "
                                    f"attempts/), got {p}")
        runs.append(p)
    if not runs:
        raise ValueError("expected at least one run folder of logged attempts (--logs), got none")
    if len({r.resolve() for r in runs}) != len(runs):
        raise ValueError(f"expected each run folder once, got {[str(r) for r in runs]}")
    return runs


def finished_logs(run: Path) -> list[Path]:
    """The attempt logs of a run's finished units (``trials.jsonl``), not whatever else lies
    in ``attempts/``, in file order."""
    from eval.logs import read_jsonl

    trials = list(read_jsonl(run / "trials.jsonl")) if (run / "trials.jsonl").is_file() else []
    logs = sorted({run / "attempts" / f"{t['agent']}-{int(t['trial']):03d}.jsonl" for t in trials})
    missing = [str(p) for p in logs if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"{run}: expected the attempt log of every finished trial, got none at {missing[:3]}")
    return logs


def collect_outcomes(paths, cell: dict, allow_empty: bool = False) -> OutcomeData:
    """The attempts logged in the run folders ``paths``; a run made under another cell than
    ``cell`` (settings as ``config.json`` records them) is refused by name, and runs that
    hold no attempt unless ``allow_empty``."""
    from eval.attempt_rows import read_attempts
    from eval.logs import read_json_object

    runs = run_folders(paths)
    parts: list[tuple[np.ndarray, np.ndarray, list[dict], int]] = []
    for r, run in enumerate(runs):
        config = read_json_object(run / "config.json", "run config")
        check_recorded_settings(f"the run {run}", config, cell, "train on runs of the cell trained for")
        logs = finished_logs(run)
        if logs:
            X, Y, meta = read_attempts(logs, allow_empty=True)
            parts.append((X, Y, meta, r))
    n = sum(len(X) for X, _, _, _ in parts)
    if n == 0 and not allow_empty:
        raise ValueError(f"the run folders {[str(r) for r in runs]} hold no attempts")
    if n == 0:
        parts = [(np.zeros((0, N_FEATURES)), np.zeros((0, len(AFFORDANCES))), [], 0)]
    meta = [m for _, _, ms, _ in parts for m in ms]
    zone = [m["in_graspable_zone"] for m in meta]
    if any(z is None for z in zone):
        raise ValueError(f"{meta[zone.index(None)]['file']}: expected attempts that log in_graspable_zone, "
                         "got one without")
    Y = np.concatenate([Y for _, Y, _, _ in parts])
    action = np.array([m["action"] for m in meta], dtype="<U7")
    col = np.array([AFFORDANCES.index(a) for a in action], dtype=np.int64)
    return OutcomeData(
        features=np.concatenate([X for X, _, _, _ in parts]).astype(np.float64),
        action=action, success=Y[np.arange(n), col] == 1.0, in_graspable_zone=np.array(zone, bool),
        seed=np.array([int(m["seed"]) if m["seed"] is not None else -1 for m in meta], np.int64),
        run=np.concatenate([np.full(len(X), r, np.int64) for X, _, _, r in parts]),
        meta={"format": OUTCOMES_FORMAT, "version": OUTCOMES_VERSION, "runs": [str(r) for r in runs],
              "cell": dict(cell), "package_version": package_version()})


def save_outcomes(data: OutcomeData, path) -> Path:
    """Write ``data`` to ``path`` (``.npz``, compressed, atomically); returns the path."""
    import io

    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"expected an outcomes file name ending in .npz, got {path}")
    _check(data, str(path))
    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.array(json.dumps(data.meta, sort_keys=True)),
                        **{k: getattr(data, k) for k in _ARRAYS})
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, buf.getvalue())
    return path


def load_outcomes(path) -> OutcomeData:
    """Read an outcomes file written by :func:`save_outcomes`; a file of another format, a
    corrupt one or one whose arrays disagree is refused by name."""
    import zipfile

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no outcomes file at {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise ValueError(f"{path}: expected an outcomes file (.npz), got an unreadable one ({err})") from None
    missing = sorted((set(_ARRAYS) | {"meta"}) - set(arrays))
    if missing:
        raise ValueError(f"{path}: expected an outcomes file with {sorted(_ARRAYS)} and meta, got none of {missing}")
    try:
        meta = json.loads(str(arrays["meta"]))
    except ValueError:
        meta = None
    if not isinstance(meta, dict) or meta.get("format") != OUTCOMES_FORMAT or meta.get("version") != OUTCOMES_VERSION:
        raise ValueError(f"{path}: expected format {OUTCOMES_FORMAT!r} version {OUTCOMES_VERSION}, got "
                         f"{meta.get('format') if isinstance(meta, dict) else meta!r}")
    data = OutcomeData(**{k: arrays[k] for k in _ARRAYS}, meta=meta)
    _check(data, str(path))
    return data


def _check(data: OutcomeData, where: str) -> None:
    n = len(data.features)
    for key, (kind, ndim) in _ARRAYS.items():
        a = np.asarray(getattr(data, key))
        if a.ndim != ndim or len(a) != n or not np.issubdtype(a.dtype, kind):
            raise ValueError(f"{where}: expected {key} of {n} entries ({np.dtype(kind).name}), got shape "
                             f"{a.shape} {a.dtype}")
    if data.features.shape[1:] != (N_FEATURES,) or not np.isfinite(data.features).all():
        raise ValueError(f"{where}: expected finite features (N, {N_FEATURES}), got shape {data.features.shape}")
    bad = sorted(set(data.action.tolist()) - set(ACTIONS))
    if bad:
        raise ValueError(f"{where}: expected actions in {ACTIONS}, got {bad}")
    runs = data.meta.get("runs", [])
    if n and (data.run.min() < 0 or data.run.max() >= len(runs)):
        raise ValueError(f"{where}: expected run indices below {len(runs)} (meta runs), got {int(data.run.max())}")
