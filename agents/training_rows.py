"""The rows an affordance model is fitted on: the labelled facets of its datasets and the
paper's train/test split (450 / 100 facets, section V), rebuilt from a model file's training
record so that a learner that refits (``svm_online_refit``) starts from its model's data."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pile_task.files import file_sha256
from pile_task.resources import resolve_shipped
from pile_task.types import AFFORDANCES

from .dataset import load_dataset

__all__ = ["PAPER_TRAIN", "PAPER_TEST", "first_scenes", "split_indices", "held_out_split", "labelled_rows",
           "training_rows"]

#: The paper's split: 450 training and 100 test facets out of 550 (section V).
PAPER_TRAIN, PAPER_TEST = 450, 100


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
    return X[keep], Y[keep], [m for m, k in zip(meta, keep, strict=True) if k]


def _check_split(n: int, test_size: float, train_size: int | None) -> None:
    """Refuse a split of ``n`` facets that cannot be made."""
    if n < 2:
        raise ValueError(f"expected at least 2 labelled facets to split, got {n}")
    if not test_size > 0:
        raise ValueError(f"expected test_size > 0, got {test_size!r}")
    if train_size is not None and train_size < 1:
        raise ValueError(f"expected train_size >= 1 or None, got {train_size!r}")
    if test_size >= 1 and train_size is None and test_size >= n:
        # "everything not held out trains" would leave nothing (or one facet) to train on
        raise ValueError(f"expected a test count below the {n} labelled facets, got test_size={test_size!r}")


def _random_split(rng: np.random.Generator, n: int, n_test: int, train_size: int | None,
                  seed: int) -> tuple[np.ndarray, np.ndarray, str]:
    """A random test set of ``n_test`` facets and a random training set of ``train_size``
    (every other facet when None)."""
    order = rng.permutation(n)
    test = np.sort(order[:n_test])
    rest = order[n_test:]
    train = np.sort(rest if train_size is None else rest[:train_size])
    desc = f"random split: {len(train)} train / {len(test)} test of {n} facets (seed {seed})"
    if len(train) + len(test) < n:
        desc += f", {n - len(train) - len(test)} unused"
    return train, test, desc


def _stratified_test(Y: np.ndarray, rng: np.random.Generator, n: int, n_test: int) -> np.ndarray:
    """``n_test`` test rows drawn per value of the ``actionable`` label in proportion, sorted."""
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
    return np.sort(test)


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
    _check_split(n, test_size, train_size)
    fraction = test_size < 1
    n_test = int(round(test_size * n)) if fraction else int(test_size)
    n_test = min(max(n_test, 1), n - 1)
    rng = np.random.default_rng(seed)
    need = n_test + (train_size if train_size is not None else 1)
    if not fraction and n >= need:
        return _random_split(rng, n, n_test, train_size, seed)
    # Too few facets for the requested counts: keep the requested proportion.
    if not fraction:
        share = test_size / (test_size + (train_size if train_size is not None else n - test_size))
        n_test = min(max(int(round(share * n)), 1), n - 1)
    test = _stratified_test(Y, rng, n, n_test)
    train = np.setdiff1d(np.arange(n), test)
    how = (f"a {test_size:g} test fraction" if fraction
           else f"too few facets for {train_size} + {int(test_size)}, kept their proportion")
    desc = (f"stratified (by actionable) split: {len(train)} train / {len(test)} test of {n} "
            f"facets (seed {seed}); {how}")
    return train, test, desc


def held_out_split(X: np.ndarray, Y: np.ndarray, meta: list[dict], test_data
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str]:
    """Every row of ``(X, Y)`` trains; the facets of the datasets ``test_data`` (scenes never
    used in training) are the test set, appended after them.

    Returns
    -------
    X, Y : the training rows followed by the test rows
    train, test : int ndarray, the indices of each part
    description : str

    Raises
    ------
    ValueError
        When a scene seed is in both parts (a scene's facets are alike: Table II would not
        measure scenes never seen), or the test files hold no labelled facet or one facet
        twice (:func:`labelled_rows`).
    """
    if not test_data:
        raise ValueError("expected at least one held-out dataset, got none")
    # the test files are read as training files are: each facet once, some label set
    Xt, Yt, mt = labelled_rows(test_data[0], tuple(test_data[1:]))
    both = sorted({int(m["scene_seed"]) for m in meta} & {int(m["scene_seed"]) for m in mt})
    if both:
        raise ValueError(f"expected held-out scenes never used in training, got scene seeds {both[:5]} "
                         f"in both the training data and the held-out data")
    n_test = len(Xt)
    X, Y = np.vstack([X, Xt]), np.vstack([Y, Yt])
    train, test = np.arange(len(X) - n_test), np.arange(len(X) - n_test, len(X))
    desc = (f"held-out scenes: {len(train)} train facets, {n_test} test facets of "
            f"{', '.join(Path(p).name for p in test_data)} (scenes never used in training)")
    return X, Y, train, test, desc


def labelled_rows(data, extra_data=(), scenes: int | None = None) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """The labelled facets of the dataset ``data`` (its first ``scenes`` scenes when given)
    and of the datasets ``extra_data``, each facet once; the rows a split is made of."""
    data = Path(data)
    X, Y, meta = load_dataset(data)
    if len(X) == 0:
        raise ValueError(f"expected labelled facets in {data}, got none (no complete scene)")
    if scenes is not None:
        X, Y, meta = first_scenes(X, Y, meta, scenes)
    # A facet of one scene in two files (the same file twice, overlapping labelling runs)
    # would sit in both the training and the test split and inflate Table II.
    seen = {(m["scene_seed"], m["facet_index"], x.tobytes()): str(data) for m, x in zip(meta, X, strict=True)}
    for extra in extra_data:
        Xe, Ye, me = load_dataset(Path(extra))
        for m, x in zip(me, Xe, strict=True):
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
    """The training rows of a model written by ``pile train-svm``, rebuilt from its file.

    The model file records the dataset (with its SHA-256), the first ``scenes``, the extra
    data and the split's arguments; the same split of the same files gives back the rows it
    was fitted on. A learner that refits on them plus its own outcomes
    (:class:`agents.svm.RefitSVMAgent`) starts from the data of its start model.

    Returns
    -------
    X : (n, 41) float ndarray
    Y : (n, 5) float ndarray, NaN where a facet has no label for a class
    """
    from .svm import load_model

    model = load_model(model_path)
    training = getattr(model, "training_summary_", {}) or {}
    stored = training.get("args")
    if not isinstance(stored, dict) or "data" not in stored:
        raise ValueError(f"{model_path}: expected a model written by pile train-svm (its training record "
                         "names the dataset and the split), got none; its training rows cannot be rebuilt")
    data = resolve_shipped(stored["data"])  # a shipped dataset wherever the package is installed
    checks = [(data, training.get("dataset_sha256"))]
    checks += [(resolve_shipped(e["path"]), e.get("sha256")) for e in training.get("extra_data", [])]
    for path, sha in checks:
        if not path.is_file():
            raise FileNotFoundError(f"{model_path}: its training data {path} is missing")
        if sha is not None and file_sha256(path) != sha:
            raise ValueError(f"{model_path}: its training data {path} changed since the fit "
                             f"(expected SHA-256 {sha[:12]}..., got {file_sha256(path)[:12]}...)")
    X, Y, _ = labelled_rows(data, tuple(resolve_shipped(p) for p in stored.get("extra_data", ())), stored.get("scenes"))
    if stored.get("test_data"):  # a held-out test set: every facet of the training files trained
        Y = Y.astype(float)
        Y[Y < 0] = np.nan
        return X, Y
    train, _, _ = split_indices(Y, stored.get("test_size", PAPER_TEST), stored.get("train_size", PAPER_TRAIN),
                                stored.get("seed", 0))
    Y = Y[train].astype(float)
    Y[Y < 0] = np.nan
    return X[train], Y
