"""Fit the affordance SVMs on a labelled dataset and report the paper's Table II.

Standalone: ``python -m train.fit_svm --data data.jsonl --out assets/models/svm_default.json``
(the ``pile train-svm`` command calls :func:`main` the same way).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from agents.svm import AffordanceSVM, save_model
from agents.training_rows import (
    PAPER_TRAIN,
    first_scenes,
    held_out_split,
    labelled_rows,
    split_indices,
    training_rows,
)
from pile_task.files import file_sha256
from pile_task.resources import shipped_name

from .table2 import format_table2_markdown, json_safe, table2

__all__ = ["TrainSVMArgs", "main", "cross_validate_C", "first_scenes", "split_indices", "training_rows",
           "table2", "format_table2_markdown"]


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
    test_data : tuple of Path
        Held-out datasets (scenes never used in training): when given, every facet of
        ``data`` and ``extra_data`` trains (``test_size`` and ``train_size`` are ignored) and
        Table II is measured on these files' facets. A scene seed on both sides is refused.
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
    test_data: tuple[Path, ...] = ()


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


def _labelled_rows(args: TrainSVMArgs) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """The labelled facets ``args`` asks for (dataset, first scenes, extra data), split next."""
    return labelled_rows(args.data, args.extra_data, args.scenes)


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
    if args.test_data:
        X, Y, train, test, desc = held_out_split(X, Y, meta, args.test_data)
    else:
        train, test, desc = split_indices(Y, args.test_size, args.train_size, args.seed)
    class_weight = "balanced" if args.balanced else None
    C, cv_scores = args.C, None
    if args.cv_folds:
        C, cv_scores = cross_validate_C(X[train], Y[train], args.C_grid, args.cv_folds, args.seed, class_weight)
    model = AffordanceSVM(C=C, class_weight=class_weight, random_state=args.seed).fit(X[train], Y[train])
    rows = json_safe(table2(model, X[train], Y[train], X[test], Y[test]))
    split = {"description": desc, "n_train": int(len(train)), "n_test": int(len(test)), "n_total": int(len(X))}
    summary = {
        "dataset": shipped_name(data),
        "dataset_sha256": file_sha256(data),
        "n_facets": int(len(X)),
        "n_scenes": len({(m.get("dataset"), m["scene_seed"]) for m in meta}),
        "extra_data": [{"path": shipped_name(p), "sha256": file_sha256(p)}
                       for p in args.extra_data],
        "test_data": [{"path": shipped_name(p), "sha256": file_sha256(p)} for p in args.test_data],
        "split": split,
        # shipped files by their name assets/..., the same wherever the package is installed
        "args": {k: (shipped_name(v) if isinstance(v, Path) else
                     [shipped_name(x) for x in v] if isinstance(v, tuple) and v and isinstance(v[0], Path)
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
