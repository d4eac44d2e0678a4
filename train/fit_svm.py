"""Fit the affordance SVMs on a labelled dataset and report the paper's Table II.

Standalone: ``python -m train.fit_svm --data data.jsonl --out assets/models/svm_default.json``
(the ``pile train-svm`` command calls :func:`main` the same way).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from agents.svm import AffordanceSVM, save_model
from pile_task.files import file_sha256
from pile_task.types import AFFORDANCES

from .dataset import load_dataset
from .table2 import format_table2_markdown, json_safe, table2

__all__ = ["TrainSVMArgs", "main", "cross_validate_C", "first_scenes", "split_indices", "training_rows",
           "table2", "format_table2_markdown"]

#: The paper's split: 450 training and 100 test facets out of 550 (section V).
PAPER_TRAIN, PAPER_TEST = 450, 100

@dataclass
class TrainSVMArgs:
    """Fit the five affordance SVMs on a labelled dataset; print Table II.

    Attributes
    ----------
    data : Path
        Labelled dataset (JSON lines, as pile label writes it).
    out : Path
        Where to write the model JSON.
    test_size : float
        Held-out facets: a count if >= 1 (default 100, as the paper), a fraction if < 1.
    train_size : int or None
        Training facets when the data allow (default 450, as the paper); None = all
        facets not held out. Ignored with a fraction ``test_size``.
    seed : int
        Seed of the split and of LinearSVC.
    C : float
        SVM inverse regularisation strength.
    balanced : bool
        Weight each class's labels inversely to their frequency (default False: plain
        SVMs, as the paper).
    cv_folds : int
        When >= 2, choose C among ``C_grid`` by ``cv_folds``-fold cross-validation on the
        training split only (the mean over the five classes of the classification rate on
        the held-out folds), instead of using ``C``. 0 (default) uses ``C``.
    C_grid : tuple of float
        The candidate values of C for ``cv_folds``.
    extra_data : tuple of Path
        More labelled datasets to train on beside ``data`` (e.g. human labels from ``pile
        operate --label`` mixed with the self-made ones); their facets join the split.
    scenes : int or None
        Use only the facets of the first ``scenes`` scenes of the dataset (lowest scene
        seeds): a deliberately weak start for the online learner (``pile learn``).
        None (default): every complete scene.
    """

    data: Path
    out: Path
    test_size: float = 100
    train_size: int | None = PAPER_TRAIN
    seed: int = 0
    C: float = 1.0
    balanced: bool = False
    cv_folds: int = 0
    C_grid: tuple[float, ...] = (0.001, 0.01, 0.1, 1.0, 10.0)
    extra_data: tuple[Path, ...] = ()
    scenes: int | None = None


def cross_validate_C(X: np.ndarray, Y: np.ndarray, C_grid, folds: int, seed: int = 0,
                     class_weight: str | None = None) -> tuple[float, dict[float, float]]:
    """The C of ``C_grid`` with the best mean classification rate over the five classes on
    held-out folds of ``(X, Y)`` (unlabelled entries, -1, left out), and every C's rate (%).

    Folds are stratified by the ``actionable`` label and shuffled with ``seed``; a tie goes
    to the smaller C (the stronger regularisation).
    """
    from sklearn.model_selection import KFold, StratifiedKFold

    X, Y = np.asarray(X, float), np.asarray(Y)
    if not (isinstance(folds, int) and folds >= 2):
        raise ValueError(f"expected cv_folds >= 2, got {folds!r}")
    grid = sorted(float(c) for c in C_grid)
    if not grid or any(not (np.isfinite(c) and c > 0) for c in grid):
        raise ValueError(f"expected C_grid of positive numbers, got {tuple(C_grid)}")
    if len(X) < 2 * folds:
        raise ValueError(f"expected at least {2 * folds} facets for {folds}-fold cross-validation, got {len(X)}")
    strat = np.where(Y[:, 0] == -1, 2, Y[:, 0]).astype(int)
    counts = np.bincount(strat)
    if counts[counts > 0].min() >= folds:
        splits = list(StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed).split(X, strat))
    else:  # a label too rare to stratify: plain shuffled folds
        splits = list(KFold(n_splits=folds, shuffle=True, random_state=seed).split(X))
    scores: dict[float, float] = {}
    for C in grid:
        correct = np.zeros(Y.shape[1])
        counted = np.zeros(Y.shape[1])
        for tr, va in splits:
            pred = AffordanceSVM(C=C, class_weight=class_weight, random_state=seed).fit(X[tr], Y[tr]).predict(X[va])
            lab = Y[va] != -1
            correct += ((pred == Y[va]) & lab).sum(axis=0)
            counted += lab.sum(axis=0)
        scores[C] = float(100.0 * np.mean(correct[counted > 0] / counted[counted > 0]))
    best = max(grid, key=lambda c: (scores[c], -c))
    return best, scores


def first_scenes(X: np.ndarray, Y: np.ndarray, meta: list[dict], scenes: int
                 ) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """The rows of the ``scenes`` lowest scene seeds (a small labelled set)."""
    if isinstance(scenes, bool) or int(scenes) < 1:
        raise ValueError(f"expected scenes >= 1, got {scenes!r}")
    seeds = sorted({int(m["scene_seed"]) for m in meta})
    if int(scenes) > len(seeds):
        raise ValueError(f"expected scenes <= {len(seeds)} (the dataset's complete scenes), "
                         f"got {scenes}")
    keep_seeds = set(seeds[: int(scenes)])
    keep = np.array([int(m["scene_seed"]) in keep_seeds for m in meta], dtype=bool)
    return X[keep], Y[keep], [m for m, k in zip(meta, keep) if k]


def split_indices(
    Y: np.ndarray, test_size: float = PAPER_TEST, train_size: int | None = PAPER_TRAIN, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, str]:
    """Choose training and test rows.

    With a count ``test_size`` and enough data (``train_size + test_size`` facets): a
    random test set of ``test_size`` and a random training set of ``train_size`` facets
    (the paper's 450/100). With too few facets for that, or a fraction ``test_size``
    (then ``train_size`` is ignored and every facet not held out trains): a split in that
    proportion, stratified by the ``actionable`` label (so both parts see both labels),
    with at least one facet on each side.

    Parameters
    ----------
    Y : (n, 5) int
        Labels (only the actionable column is used, for stratification).
    test_size : float
        Count if >= 1, fraction if in (0, 1).
    train_size : int or None
        Training count when the data allow; None = everything not held out.
    seed : int

    Returns
    -------
    train : int ndarray
    test : int ndarray
    description : str
        How the split was made, for the report.
    """
    n = int(len(Y))
    if n < 2:
        raise ValueError(f"expected at least 2 labelled facets to split, got {n}")
    if not test_size > 0:
        raise ValueError(f"expected test_size > 0, got {test_size!r}")
    if train_size is not None and train_size < 1:
        raise ValueError(f"expected train_size >= 1 or None, got {train_size!r}")
    fraction = test_size < 1
    if not fraction and train_size is None and test_size >= n:
        # "everything not held out trains" would leave nothing (or one facet) to train on
        raise ValueError(f"expected a test count below the {n} labelled facets, got test_size={test_size!r}")
    n_test = int(round(test_size * n)) if fraction else int(test_size)
    n_test = min(max(n_test, 1), n - 1)
    rng = np.random.default_rng(seed)
    need = n_test + (train_size if train_size is not None else 1)
    if not fraction and n >= need:
        order = rng.permutation(n)
        test = np.sort(order[:n_test])
        rest = order[n_test:]
        train = np.sort(rest if train_size is None else rest[:train_size])
        desc = f"random split: {len(train)} train / {len(test)} test of {n} facets (seed {seed})"
        if len(train) + len(test) < n:
            desc += f", {n - len(train) - len(test)} unused"
        return train, test, desc
    # Too few facets for the requested counts: keep the requested proportion.
    if not fraction:
        share = test_size / (test_size + (train_size if train_size is not None else n - test_size))
        n_test = min(max(int(round(share * n)), 1), n - 1)
    strata = np.asarray(Y)[:, AFFORDANCES.index("actionable")]
    test_parts = []
    for value in np.unique(strata):
        rows = rng.permutation(np.flatnonzero(strata == value))
        test_parts.append(rows[: int(round(n_test * len(rows) / n))])
    test = np.concatenate(test_parts) if test_parts else np.zeros(0, int)
    # Rounding per stratum may miss the target by one or two: fix at random.
    rest = np.setdiff1d(np.arange(n), test)
    if len(test) < n_test:
        test = np.concatenate([test, rng.choice(rest, n_test - len(test), replace=False)])
    elif len(test) > n_test:
        test = rng.choice(test, n_test, replace=False)
    test = np.sort(test)
    train = np.setdiff1d(np.arange(n), test)
    desc = (
        f"stratified (by actionable) split: {len(train)} train / {len(test)} test of {n} "
        f"facets (seed {seed}); "
        + (
            f"a {test_size:g} test fraction"
            if fraction
            else f"too few facets for {train_size} + {int(test_size)}, kept their proportion"
        )
    )
    return train, test, desc


def _labelled_rows(args: TrainSVMArgs) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """The labelled facets ``args`` asks for (dataset, first scenes, extra data), split next."""
    data = Path(args.data)
    X, Y, meta = load_dataset(data)
    if len(X) == 0:
        raise ValueError(f"expected labelled facets in {data}, got none (no complete scene)")
    if args.scenes is not None:
        X, Y, meta = first_scenes(X, Y, meta, args.scenes)
    # A facet of one scene in two files (the same file twice, overlapping labelling runs)
    # would sit in both the training and the test split and inflate Table II.
    seen = {(m["scene_seed"], m["facet_index"], x.tobytes()): str(data) for m, x in zip(meta, X)}
    for extra in args.extra_data:
        Xe, Ye, me = load_dataset(Path(extra))
        for m, x in zip(me, Xe):
            key = (m["scene_seed"], m["facet_index"], x.tobytes())
            if key in seen:
                raise ValueError(f"expected each labelled facet once, got facet {m['facet_index']} of scene "
                                 f"{m['scene_seed']} in both {seen[key]} and {extra}")
            seen[key] = str(extra)
        X, Y = np.vstack([X, Xe]), np.vstack([Y, Ye])
        meta = meta + [{**m, "dataset": str(extra)} for m in me]
    if not np.any(Y >= 0):
        raise ValueError(f"expected labelled facets in {data}, got none labelled (every label is null)")
    return X, Y, meta


def training_rows(model_path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The training rows of a model written by :func:`main`, rebuilt from its file.

    The model file records the dataset (with its SHA-256), the first ``scenes``, the extra
    data and the split's arguments; the same split of the same files gives back the rows it
    was fitted on. A learner that refits on them plus its own outcomes
    (:class:`agents.svm.RefitSVMAgent`) starts from the data of its start model.

    Returns
    -------
    X : (n, 41) float ndarray
    Y : (n, 5) float ndarray, NaN where a facet has no label for a class
    """
    from agents.svm import load_model

    model = load_model(model_path)
    training = getattr(model, "training_summary_", {}) or {}
    stored = training.get("args")
    if not isinstance(stored, dict) or "data" not in stored:
        raise ValueError(f"{model_path}: expected a model written by pile train-svm (its training record "
                         "names the dataset and the split), got none; its training rows cannot be rebuilt")
    known = {f.name for f in fields(TrainSVMArgs)}
    kw = {k: v for k, v in stored.items() if k in known}
    kw["data"], kw["out"] = Path(kw["data"]), Path(kw.get("out", model_path))
    kw["extra_data"] = tuple(Path(p) for p in kw.get("extra_data", ()))
    kw["C_grid"] = tuple(kw.get("C_grid", ()))
    args = TrainSVMArgs(**kw)
    checks = [(args.data, training.get("dataset_sha256"))]
    checks += [(Path(e["path"]), e.get("sha256")) for e in training.get("extra_data", [])]
    for path, sha in checks:
        if not path.is_file():
            raise FileNotFoundError(f"{model_path}: its training data {path} is missing")
        if sha is not None and file_sha256(path) != sha:
            raise ValueError(f"{model_path}: its training data {path} changed since the fit "
                             f"(expected SHA-256 {sha[:12]}..., got {file_sha256(path)[:12]}...)")
    X, Y, _ = _labelled_rows(args)
    train, _, _ = split_indices(Y, args.test_size, args.train_size, args.seed)
    Y = Y[train].astype(float)
    Y[Y < 0] = np.nan
    return X[train], Y


def main(args: TrainSVMArgs) -> dict:
    """Load the dataset, split, fit, write the model and return Table II.

    Returns
    -------
    dict
        ``rows`` (:func:`table2`), ``markdown`` (split line + table), ``split``
        (description and sizes), ``model_path`` (str).
    """
    data = Path(args.data)
    X, Y, meta = _labelled_rows(args)
    train, test, desc = split_indices(Y, args.test_size, args.train_size, args.seed)
    class_weight = "balanced" if args.balanced else None
    C, cv_scores = args.C, None
    if args.cv_folds:
        C, cv_scores = cross_validate_C(X[train], Y[train], args.C_grid, args.cv_folds, args.seed, class_weight)
    model = AffordanceSVM(C=C, class_weight=class_weight, random_state=args.seed).fit(X[train], Y[train])
    rows = json_safe(table2(model, X[train], Y[train], X[test], Y[test]))
    split = {"description": desc, "n_train": int(len(train)), "n_test": int(len(test)), "n_total": int(len(X))}
    summary = {
        "dataset": str(data),
        "dataset_sha256": file_sha256(data),
        "n_facets": int(len(X)),
        "n_scenes": len({(m.get("dataset"), m["scene_seed"]) for m in meta}),
        "extra_data": [{"path": str(p), "sha256": file_sha256(p)}
                       for p in args.extra_data],
        "split": split,
        "args": {k: (str(v) if isinstance(v, Path) else
                     [str(x) for x in v] if isinstance(v, tuple) and v and isinstance(v[0], Path)
                     else v) for k, v in asdict(args).items()},
        "per_class": model.training_summary_["per_class"],
        "notes": dict(model.notes_),
        "table2": rows,
        "C": float(C),
        "cv_rate_by_C": None if cv_scores is None else {str(k): v for k, v in cv_scores.items()},
    }
    out = save_model(model, args.out, training=summary)
    markdown = f"{desc}\n\n"
    if cv_scores is not None:
        markdown += (f"C = {C:g}, chosen by {args.cv_folds}-fold cross-validation on the training split "
                     "(mean classification rate over the classes: "
                     + ", ".join(f"C {k:g}: {v:.1f} %" for k, v in cv_scores.items()) + ")\n\n")
    markdown += format_table2_markdown(rows)
    if model.notes_:
        markdown += "\n" + "\n".join(f"- {k}: {v}" for k, v in model.notes_.items()) + "\n"
    return {"rows": rows, "markdown": markdown, "split": split, "model_path": str(out)}


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(TrainSVMArgs))["markdown"])
