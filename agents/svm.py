"""Linear-SVM affordance classifiers and the paper's ranking rule (section V).

* :class:`PaperScaler` -- the feature scaling of the paper's footnote 1.
* :class:`AffordanceSVM` -- five linear SVMs (actionable, push, pull, grasp-P, grasp-S).
* :func:`paper_ranking` -- top 3 grasps, top 3 pushes/pulls, the rest; non-actionable last.
* :class:`SVMAgent`, :class:`OnlineSVMAgent` -- agents built on them.
* :func:`save_model`, :func:`load_model` -- the plain-JSON model file (never pickle).
"""

from __future__ import annotations

import copy
import json
import os
import tempfile
from pathlib import Path

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, OneToOneFeatureMixin, TransformerMixin
from sklearn.svm import LinearSVC
from sklearn.utils.validation import check_array, check_is_fitted, validate_data

from pile_task.types import (
    ACTIONS,
    AFFORDANCES,
    EXECUTION_FAILURE,
    FEATURE_NAMES,
    GRASPS,
    PLANNING_FAILURE,
    STATUSES,
    SUCCESS,
    CandidateSet,
    Outcome,
)

from .base import ACTION_ORDER, Agent, FailureMemory, Pair

#: Name and version written into, and required from, every model file.
MODEL_FORMAT = "pile-task-affordance-svm"
MODEL_VERSION = 1

#: Column of each action's class in the (n, 5) decision matrix.
ACTION_COLUMNS: tuple[int, ...] = tuple(AFFORDANCES.index(a) for a in ACTIONS)
ACTIONABLE = AFFORDANCES.index("actionable")


def package_version() -> str:
    """Installed version of ``pile-task``, or ``"unknown"`` when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pile-task")
    except PackageNotFoundError:
        return "unknown"


# --------------------------------------------------------------------------------------
# Scaling
# --------------------------------------------------------------------------------------


class PaperScaler(OneToOneFeatureMixin, TransformerMixin, BaseEstimator):
    """Feature scaling of the paper's footnote 1.

    ``transform(f) = clip((f - mean) / std, -2, 2) / 2``, so every feature lies in
    ``[-1, 1]``: standardised, capped at two standard deviations, halved.

    Attributes
    ----------
    mean_ : (n_features,) float
        Training mean of each feature.
    std_ : (n_features,) float
        Population standard deviation (``ddof=0``) of each feature; a constant feature
        gets 1 so it transforms to 0 instead of dividing by zero.
    n_features_in_ : int
    """

    def fit(self, X, y=None):
        """Store the mean and population standard deviation of each column of ``X``.

        Parameters
        ----------
        X : (n_samples, n_features) array-like
        y : ignored

        Returns
        -------
        self
        """
        X = validate_data(self, X, dtype=np.float64, reset=True)
        self.mean_ = X.mean(axis=0)
        std = X.std(axis=0)
        # A constant column can come out as ~1e-17 from rounding rather than exactly 0.
        tiny = 10 * np.finfo(np.float64).eps * np.maximum(np.abs(self.mean_), 1.0)
        std[std <= tiny] = 1.0
        self.std_ = std
        return self

    def transform(self, X):
        """Scale ``X`` into ``[-1, 1]``.

        Parameters
        ----------
        X : (n_samples, n_features) array-like

        Returns
        -------
        (n_samples, n_features) float ndarray
        """
        check_is_fitted(self, ("mean_", "std_"))
        X = validate_data(self, X, dtype=np.float64, reset=False)
        return np.clip((X - self.mean_) / self.std_, -2.0, 2.0) / 2.0


# --------------------------------------------------------------------------------------
# The classifiers
# --------------------------------------------------------------------------------------


def _label_matrix(Y, n_rows: int) -> np.ndarray:
    """``Y`` as a float (n, 5) matrix with NaN for unlabelled entries (-1 or NaN in ``Y``)."""
    if Y is None:
        raise ValueError(
            "AffordanceSVM requires y to be passed, but the target y is None; expected an "
            f"(n, {len(AFFORDANCES)}) label matrix"
        )
    try:
        Y = np.asarray(Y, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"Unknown label type: expected 0/1 labels, got {np.asarray(Y).dtype}") from None
    k = len(AFFORDANCES)
    if Y.shape != (n_rows, k):
        raise ValueError(f"expected Y of shape ({n_rows}, {k}) in {AFFORDANCES} order, got {Y.shape}")
    Y = Y.copy()
    Y[Y == -1] = np.nan
    bad = ~np.isnan(Y) & (Y != 0) & (Y != 1)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise ValueError(
            f"Unknown label type: expected labels 0, 1 or unlabelled (-1/NaN), got {Y[r, c]!r} at row {r}, "
            f"class {AFFORDANCES[c]!r}"
        )
    return Y


class AffordanceSVM(ClassifierMixin, BaseEstimator):
    """Five linear SVMs, one per affordance of :data:`~pile_task.types.AFFORDANCES`.

    Features are scaled by a :class:`PaperScaler` fitted on the training features, then
    each class gets its own :class:`sklearn.svm.LinearSVC`. The labels are not mutually
    exclusive (a facet may be both pushable and graspable), so this is a multi-label
    classifier with an ``(n, 5)`` binary target.

    Parameters
    ----------
    C : float
        Inverse regularisation strength of each LinearSVC.
    class_weight : {"balanced"} or None
        ``"balanced"`` weights each class's samples inversely to its frequency (the
        affordance labels are unbalanced, e.g. grasp-P 26 % positive in the paper).
        Default None: plain SVMs, as in the paper.
    max_iter : int
        Iteration cap of LinearSVC.
    tol : float
        Stopping tolerance of LinearSVC.
    learning_rate : float
        Constant step size of :meth:`partial_fit` (hinge-loss SGD).
    alpha : float
        L2 penalty of :meth:`partial_fit` steps (SGDClassifier's ``alpha``).
    online_epochs : int
        Passes of :meth:`partial_fit` over each new batch.
    random_state : int or None
        Seed of LinearSVC's coordinate descent.
    feature_names : tuple of str or None
        Names of the columns of ``X`` (default: the 41 of Table I). ``None`` names them
        ``x0, x1, ...``. Fitting on a pandas DataFrame uses its column names instead.

    Attributes
    ----------
    scaler_ : PaperScaler
    coef_ : (5, n_features) float
        Weights on the *scaled* features, one row per class.
    intercept_ : (5,) float
    classes_ : (5,) str ndarray
        The affordance names, the column order of ``Y``, :meth:`predict` and
        :meth:`decision_function` (not the label values {0, 1} of each output).
    n_features_in_ : int
    feature_names_in_ : (n_features,) str ndarray
    notes_ : dict of str to str
        Per class, why its decision is a constant (only one label, or none, in training).
    training_summary_ : dict
        Sample and label counts of the data the model was fitted on (JSON-serialisable).
    n_updates_ : int
        Number of labelled samples seen by :meth:`partial_fit`.

    Notes
    -----
    A class with a single label in training cannot be fitted by an SVM; it gets a
    constant decision of +1 (always positive) or -1 (always negative, also used when the
    class has no labels at all) and a note in ``notes_``.

    Deviation from scikit-learn conventions: ``feature_names_in_`` is set for plain arrays
    too, because the model file must record which feature vector the weights belong to.
    """

    def __init__(
        self,
        C: float = 1.0,
        class_weight: str | None = None,
        max_iter: int = 10_000,
        tol: float = 1e-4,
        learning_rate: float = 0.02,
        alpha: float = 1e-4,
        online_epochs: int = 1,
        random_state: int | None = 0,
        feature_names: tuple[str, ...] | None = FEATURE_NAMES,
    ) -> None:
        self.C = C
        self.class_weight = class_weight
        self.max_iter = max_iter
        self.tol = tol
        self.learning_rate = learning_rate
        self.alpha = alpha
        self.online_epochs = online_epochs
        self.random_state = random_state
        self.feature_names = feature_names

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = False
        tags.classifier_tags.multi_label = True
        return tags

    def _check_params(self) -> None:
        if not (isinstance(self.C, (int, float)) and self.C > 0):
            raise ValueError(f"expected C > 0, got {self.C!r}")
        if self.class_weight not in ("balanced", None):
            raise ValueError(f"expected class_weight 'balanced' or None, got {self.class_weight!r}")
        if not self.learning_rate > 0:
            raise ValueError(f"expected learning_rate > 0, got {self.learning_rate!r}")
        if not self.alpha >= 0:
            raise ValueError(f"expected alpha >= 0, got {self.alpha!r}")
        if not (isinstance(self.online_epochs, int) and self.online_epochs >= 1):
            raise ValueError(f"expected online_epochs >= 1, got {self.online_epochs!r}")

    def _validate_fitted_X(self, X) -> np.ndarray:
        # sklearn's validate_data would warn on every plain array, because
        # feature_names_in_ is also set for arrays (see Notes); check names and width here.
        names = getattr(X, "columns", None)  # a DataFrame's column names
        if names is not None and [str(c) for c in names] != list(self.feature_names_in_):
            raise ValueError(
                f"expected X with the fitted feature names, got other columns ({list(names)[:3]} ...)"
            )
        X = check_array(X, dtype=np.float64)
        if X.shape[1] != self.n_features_in_:
            raise ValueError(
                f"X has {X.shape[1]} features, but {type(self).__name__} is expecting "
                f"{self.n_features_in_} features as input"
            )
        return X

    def _set_feature_names(self, n_features: int) -> None:
        if hasattr(self, "feature_names_in_"):  # from a DataFrame's columns
            return
        if self.feature_names is None:
            names = [f"x{i}" for i in range(n_features)]
        else:
            names = list(self.feature_names)
            if len(names) != n_features:
                raise ValueError(
                    f"expected X with {len(names)} features ({names[0]}, ...), "
                    f"got {n_features} columns"
                )
        self.feature_names_in_ = np.asarray(names, dtype=object)

    def fit(self, X, Y):
        """Fit the scaler and the five LinearSVCs.

        Parameters
        ----------
        X : (n_samples, n_features) array-like
        Y : (n_samples, 5) array-like
            Binary labels in :data:`~pile_task.types.AFFORDANCES` order; -1 or NaN marks
            an unlabelled entry, which that class's SVM skips.

        Returns
        -------
        self
        """
        self._check_params()
        if hasattr(self, "feature_names_in_"):
            del self.feature_names_in_
        X = validate_data(self, X, dtype=np.float64, reset=True)
        self._set_feature_names(X.shape[1])
        Y = _label_matrix(Y, X.shape[0])
        self.scaler_ = PaperScaler().fit(X)
        Xs = self.scaler_.transform(X)
        k, d = len(AFFORDANCES), X.shape[1]
        self.coef_ = np.zeros((k, d))
        self.intercept_ = np.zeros(k)
        self.notes_ = {}
        per_class = {}
        for c, name in enumerate(AFFORDANCES):
            rows = ~np.isnan(Y[:, c])
            y = Y[rows, c].astype(int)
            per_class[name] = {"n_labelled": int(rows.sum()), "n_positive": int(y.sum())}
            labels = np.unique(y)
            if labels.size < 2:
                sign = 1.0 if labels.size == 1 and labels[0] == 1 else -1.0
                self.intercept_[c] = sign
                self.notes_[name] = (
                    f"only label {int(labels[0])} in training: constant decision {sign:+.0f}"
                    if labels.size == 1
                    else "no labels in training: constant decision -1"
                )
                continue
            svc = LinearSVC(
                C=self.C,
                class_weight=self.class_weight,
                max_iter=self.max_iter,
                tol=self.tol,
                random_state=self.random_state,
            ).fit(Xs[rows], y)
            self.coef_[c] = svc.coef_[0]
            self.intercept_[c] = svc.intercept_[0]
        self.classes_ = np.asarray(AFFORDANCES, dtype=object)
        self.n_updates_ = 0
        self.training_summary_ = {"n_samples": int(X.shape[0]), "per_class": per_class}
        return self

    def decision_function(self, X) -> np.ndarray:
        """Signed distances to each class's hyperplane (in scaled-feature units).

        Parameters
        ----------
        X : (n_samples, n_features) array-like

        Returns
        -------
        (n_samples, 5) float ndarray
            Column order :data:`~pile_task.types.AFFORDANCES`; positive = affords it.
        """
        check_is_fitted(self, ("coef_", "intercept_", "scaler_"))
        X = self._validate_fitted_X(X)
        return self.scaler_.transform(X) @ self.coef_.T + self.intercept_

    def predict(self, X) -> np.ndarray:
        """Binary affordance labels, ``(n_samples, 5)`` int, 1 where the decision is > 0."""
        return (self.decision_function(X) > 0).astype(int)

    def partial_fit(self, X, Y):
        """Update the classifiers from new (possibly partially) labelled samples.

        Hinge-loss stochastic gradient descent with an L2 penalty and a constant step,
        warm-started from the current weights: for each labelled entry (label ``y`` in
        {-1, +1}, scaled features ``x``), ``w <- (1 - lr * alpha) w`` and, when the
        margin ``y (w.x + b)`` is below 1, ``w <- w + lr * y * x``, ``b <- b + lr * y``.
        This is one step of ``SGDClassifier(loss="hinge", learning_rate="constant")``.

        Only the classes that got a label in a row are updated from that row; the scaler
        stays as fitted so old and new weights stay on the same scale.

        Why SGD from the current weights and not a refit on accumulated data: the model
        file stores weights, not the training set, and an agent loaded from it must learn
        online; a single outcome should nudge the decision, not replace the offline fit.
        ``SGDClassifier.partial_fit`` itself cannot be warm-started from given weights
        through its public API, so the step is written out here.

        Parameters
        ----------
        X : (n_samples, n_features) array-like
        Y : (n_samples, 5) array-like
            0/1 labels; -1 or NaN where a class got no label.

        Returns
        -------
        self
        """
        self._check_params()
        if not hasattr(self, "coef_"):
            # First call on an unfitted model: scale from this batch, start from zero.
            X0 = validate_data(self, X, dtype=np.float64, reset=True)
            self._set_feature_names(X0.shape[1])
            self.scaler_ = PaperScaler().fit(X0)
            k = len(AFFORDANCES)
            self.coef_ = np.zeros((k, X0.shape[1]))
            self.intercept_ = np.zeros(k)
            self.classes_ = np.asarray(AFFORDANCES, dtype=object)
            self.notes_ = {}
            self.n_updates_ = 0
            self.training_summary_ = {"n_samples": 0, "per_class": {}}
        X = self._validate_fitted_X(X)
        Y = _label_matrix(Y, X.shape[0])
        Xs = self.scaler_.transform(X)
        lr, shrink = float(self.learning_rate), 1.0 - float(self.learning_rate) * float(self.alpha)
        for c, name in enumerate(AFFORDANCES):
            rows = np.flatnonzero(~np.isnan(Y[:, c]))
            if rows.size == 0:
                continue
            w, b = self.coef_[c].copy(), float(self.intercept_[c])
            for _ in range(self.online_epochs):
                for r in rows:
                    y = 1.0 if Y[r, c] == 1 else -1.0
                    margin = y * (Xs[r] @ w + b)
                    w *= shrink
                    if margin < 1.0:
                        w += lr * y * Xs[r]
                        b += lr * y
            self.coef_[c], self.intercept_[c] = w, b
            # Once updated online, a class is no longer the constant of a one-label fit.
            self.notes_.pop(name, None)
        self.n_updates_ += int((~np.isnan(Y)).any(axis=1).sum())
        return self


# --------------------------------------------------------------------------------------
# Ranking
# --------------------------------------------------------------------------------------


def paper_ranking(
    scores: np.ndarray, actionable: np.ndarray, n_grasps: int = 3, n_moves: int = 3
) -> list[Pair]:
    """The paper's action list from per-(facet, action) scores (section V).

    Among facets classified actionable: the ``n_grasps`` best grasps (``grasp_p`` and
    ``grasp_s`` pooled), then the ``n_moves`` best pushes or pulls (pooled), then all their
    remaining pairs by score. Pairs of facets classified not actionable come last, also
    by score.

    Parameters
    ----------
    scores : (N, 4) float
        Decision value of each facet for each action, :data:`~pile_task.types.ACTIONS`
        column order.
    actionable : (N,) bool
        Whether each facet is classified actionable (actionable decision >= 0).
    n_grasps, n_moves : int
        Sizes of the grasp and push/pull heads of the list (3 and 3 in the paper).

    Returns
    -------
    list of (int, str)
        All ``4 N`` pairs. Ties in score are broken by facet index, then by action order
        of :data:`~pile_task.types.ACTIONS`, so the result is deterministic.
    """
    scores = np.asarray(scores, dtype=np.float64)
    actionable = np.asarray(actionable, dtype=bool)
    if scores.ndim != 2 or scores.shape[1] != len(ACTIONS):
        raise ValueError(f"expected scores of shape (N, {len(ACTIONS)}), got {scores.shape}")
    if actionable.shape != (scores.shape[0],):
        raise ValueError(
            f"expected actionable of shape ({scores.shape[0]},), got {actionable.shape}"
        )
    if not np.isfinite(scores).all():
        raise ValueError("expected finite scores, got NaN or infinity")

    def by_score(pairs: list[Pair]) -> list[Pair]:
        return sorted(
            pairs, key=lambda p: (-scores[p[0], ACTION_ORDER[p[1]]], p[0], ACTION_ORDER[p[1]])
        )

    n = scores.shape[0]
    good = [(i, a) for i in range(n) if actionable[i] for a in ACTIONS]
    bad = [(i, a) for i in range(n) if not actionable[i] for a in ACTIONS]
    grasps = by_score([p for p in good if p[1] in GRASPS])[:n_grasps]
    moves = by_score([p for p in good if p[1] not in GRASPS])[:n_moves]
    head = set(grasps) | set(moves)
    rest = by_score([p for p in good if p not in head])
    return grasps + moves + rest + by_score(bad)


# --------------------------------------------------------------------------------------
# Agents
# --------------------------------------------------------------------------------------


class SVMAgent(Agent):
    """Ranks candidates with an :class:`AffordanceSVM` and :func:`paper_ranking`.

    Parameters
    ----------
    model : AffordanceSVM
        A fitted model (see :func:`load_model`).
    n_grasps, n_moves : int
        Head sizes of the ranking (3 and 3 in the paper).

    Attributes
    ----------
    last_decision : (N, 5) float ndarray or None
        Decision values of the last ranked frame (for logging and figures).
    """

    name = "svm"

    def __init__(self, model: AffordanceSVM, n_grasps: int = 3, n_moves: int = 3,
                 avoid_repeats: bool = True) -> None:
        check_is_fitted(model, ("coef_", "intercept_", "scaler_"))
        self.model = model
        self.n_grasps = n_grasps
        self.n_moves = n_moves
        self.last_decision: np.ndarray | None = None
        #: pairs that failed in this episode, tried last while their facet has not moved
        self.memory = FailureMemory() if avoid_repeats else None

    @property
    def last_scores(self) -> dict[str, np.ndarray] | None:
        """Per affordance, the decision value of each facet of the last ranked frame."""
        if self.last_decision is None:
            return None
        return {name: self.last_decision[:, c] for c, name in enumerate(AFFORDANCES)}

    def rank(self, candidates: CandidateSet) -> list[Pair]:
        if len(candidates) == 0:
            self.last_decision = np.zeros((0, len(AFFORDANCES)))
            return []
        d = self.model.decision_function(candidates.features)
        self.last_decision = d
        pairs = paper_ranking(
            d[:, list(ACTION_COLUMNS)], d[:, ACTIONABLE] >= 0, self.n_grasps, self.n_moves
        )
        return self.memory.demote(pairs, candidates) if self.memory is not None else pairs

    def reset(self, seed: int) -> None:
        if self.memory is not None:
            self.memory.clear()

    def observe(
        self, candidates: CandidateSet, facet_index: int, action: str, outcome: Outcome
    ) -> None:
        if self.memory is not None:
            self.memory.record(candidates, facet_index, action, outcome)


def labels_from_outcome(action: str, outcome: Outcome) -> np.ndarray:
    """The (5,) label row an observed try gives, NaN where it says nothing.

    Only the tried action's class is labelled: 1 on success, 0 on an execution or a
    planning failure. ``actionable`` becomes 1 on success; a failure does not show that
    the facet is a bad hypothesis, so it stays unlabelled.
    """
    if action not in ACTIONS:
        raise ValueError(f"expected an action in {ACTIONS}, got {action!r}")
    if outcome.status not in STATUSES:
        raise ValueError(f"expected an outcome status in {STATUSES}, got {outcome.status!r}")
    row = np.full(len(AFFORDANCES), np.nan)
    col = AFFORDANCES.index(action)
    if outcome.status == SUCCESS:
        row[col] = 1.0
        row[ACTIONABLE] = 1.0
    elif outcome.status in (EXECUTION_FAILURE, PLANNING_FAILURE):
        row[col] = 0.0
    return row


class OnlineSVMAgent(SVMAgent):
    """:class:`SVMAgent` that updates its classifiers from every observed outcome.

    :meth:`observe` turns the outcome into a partial label row
    (:func:`labels_from_outcome`) and calls :meth:`AffordanceSVM.partial_fit` with the
    tried facet's features.

    Parameters
    ----------
    model : AffordanceSVM
        Starting model; it is copied, the caller's object is never modified.
    carry_over : bool
        Keep what was learnt across episodes (:meth:`reset`). Default False: each episode
        starts from the starting model, so paired evaluations do not depend on the order
        or the worker in which episodes run. True for a long-running deployment.
    n_grasps, n_moves : int
        Head sizes of the ranking.
    """

    name = "svm_online"

    def __init__(
        self, model: AffordanceSVM, carry_over: bool = False, n_grasps: int = 3, n_moves: int = 3,
        avoid_repeats: bool = True,
    ) -> None:
        super().__init__(copy.deepcopy(model), n_grasps, n_moves, avoid_repeats)
        self._initial = copy.deepcopy(model)
        self.carry_over = carry_over

    def reset(self, seed: int) -> None:
        super().reset(seed)
        if not self.carry_over:
            self.model = copy.deepcopy(self._initial)

    def observe(
        self, candidates: CandidateSet, facet_index: int, action: str, outcome: Outcome
    ) -> None:
        if not 0 <= facet_index < len(candidates):
            raise ValueError(f"expected a facet index in [0, {len(candidates)}), got {facet_index}")
        if outcome.action != action:
            raise ValueError(f"expected an outcome of action {action!r}, got {outcome.action!r}")
        super().observe(candidates, facet_index, action, outcome)
        row = labels_from_outcome(action, outcome)
        self.model.partial_fit(candidates.features[facet_index : facet_index + 1], row[None])


# --------------------------------------------------------------------------------------
# Model file
# --------------------------------------------------------------------------------------


def _finite_list(a) -> list[float]:
    a = np.asarray(a, dtype=np.float64)
    if not np.isfinite(a).all():
        raise ValueError("expected finite model numbers, got NaN or infinity")
    return [float(v) for v in a.reshape(-1)]


def save_model(model: AffordanceSVM, path: str | os.PathLike, training: dict | None = None) -> Path:
    """Write a fitted :class:`AffordanceSVM` as a plain JSON file (atomically).

    Parameters
    ----------
    model : AffordanceSVM
    path : path-like
        Destination; parent folders are created.
    training : dict, optional
        Training-data summary to store (JSON-serialisable); default
        ``model.training_summary_``.

    Returns
    -------
    Path
    """
    check_is_fitted(model, ("coef_", "intercept_", "scaler_"))
    path = Path(path)
    params = {k: v for k, v in model.get_params().items() if k != "feature_names"}
    doc = {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        "package_version": package_version(),
        "feature_names": [str(n) for n in model.feature_names_in_],
        "affordances": list(AFFORDANCES),
        "params": params,
        "scaler": {"mean": _finite_list(model.scaler_.mean_), "std": _finite_list(model.scaler_.std_)},
        "classifiers": {
            name: {
                "coef": _finite_list(model.coef_[c]),
                "intercept": _finite_list(model.intercept_[c : c + 1])[0],
                "note": model.notes_.get(name, ""),
            }
            for c, name in enumerate(AFFORDANCES)
        },
        "n_updates": int(getattr(model, "n_updates_", 0)),
        "training": training if training is not None else getattr(model, "training_summary_", {}),
    }
    text = json.dumps(doc, indent=1, allow_nan=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    # Write to a temporary file then rename, so a crash never leaves a half-written model.
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text + "\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


class _NonFinite(Exception):
    pass


def _reject_constant(token: str):
    raise _NonFinite(token)


def _numbers(value, shape: tuple[int, ...], what: str, path: Path) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"model file {path}: expected numbers for {what}, got {value!r:.80}") from None
    if a.shape != shape:
        raise ValueError(f"model file {path}: expected {what} of shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"model file {path}: expected finite numbers in {what}, got NaN or infinity")
    return a


def load_model(
    path: str | os.PathLike, feature_names: tuple[str, ...] = FEATURE_NAMES
) -> AffordanceSVM:
    """Read a model file written by :func:`save_model`.

    Parameters
    ----------
    path : path-like
    feature_names : tuple of str
        The feature vector the caller will feed; the file must have been trained on the
        same names in the same order.

    Returns
    -------
    AffordanceSVM
        Fitted, ready for ``decision_function``; ``training_summary_`` holds the stored
        training summary and ``package_version_`` the version that wrote it.

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        If the file is corrupt or truncated (not JSON), of another format or version, for
        other features, has wrongly shaped arrays or non-finite numbers.
    """
    path = Path(path)
    raw = path.read_bytes()
    try:
        doc = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
    except _NonFinite as e:
        raise ValueError(f"model file {path}: expected finite numbers, got {e.args[0]}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"model file {path} is corrupt or truncated (not valid JSON: {e})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"model file {path} is corrupt: expected a JSON object, got {type(doc).__name__}")
    if doc.get("format") != MODEL_FORMAT:
        raise ValueError(f"model file {path}: expected format {MODEL_FORMAT!r}, got {doc.get('format')!r}")
    if doc.get("version") != MODEL_VERSION:
        raise ValueError(f"model file {path}: expected version {MODEL_VERSION}, got {doc.get('version')!r}")
    try:
        names = doc["feature_names"]
        affordances = doc["affordances"]
        params = doc["params"]
        scaler = doc["scaler"]
        classifiers = doc["classifiers"]
    except KeyError as e:
        raise ValueError(f"model file {path} is corrupt: missing key {e.args[0]!r}") from None
    expected = list(feature_names)
    if not isinstance(names, list) or len(names) != len(expected):
        got = len(names) if isinstance(names, list) else names
        raise ValueError(f"model file {path}: expected {len(expected)} feature names, got {got}")
    if names != expected:
        diff = next(i for i, (a, b) in enumerate(zip(names, expected)) if a != b)
        raise ValueError(
            f"model file {path}: expected feature {diff} to be {expected[diff]!r}, got {names[diff]!r}"
            " (the model was trained on other features)"
        )
    if affordances != list(AFFORDANCES) or not isinstance(classifiers, dict) or sorted(classifiers) != sorted(AFFORDANCES):
        raise ValueError(f"model file {path}: expected classifiers for {list(AFFORDANCES)}, got {affordances!r}")
    if not isinstance(params, dict):
        raise ValueError(f"model file {path} is corrupt: expected params to be an object")
    d = len(expected)
    mean = _numbers(scaler.get("mean") if isinstance(scaler, dict) else None, (d,), "scaler mean", path)
    std = _numbers(scaler.get("std") if isinstance(scaler, dict) else None, (d,), "scaler std", path)
    if (std <= 0).any():
        raise ValueError(f"model file {path}: expected positive scaler std, got {std.min()}")
    coef = np.zeros((len(AFFORDANCES), d))
    intercept = np.zeros(len(AFFORDANCES))
    notes = {}
    for c, name in enumerate(AFFORDANCES):
        entry = classifiers[name]
        if not isinstance(entry, dict):
            raise ValueError(f"model file {path} is corrupt: classifier {name!r} is not an object")
        coef[c] = _numbers(entry.get("coef"), (d,), f"{name} coef", path)
        intercept[c] = _numbers(entry.get("intercept"), (), f"{name} intercept", path)
        if entry.get("note"):
            notes[name] = str(entry["note"])
    known = AffordanceSVM().get_params()
    try:
        model = AffordanceSVM(**{k: v for k, v in params.items() if k in known}, feature_names=tuple(expected))
        model._check_params()
    except (TypeError, ValueError) as e:
        raise ValueError(f"model file {path}: bad params {params!r}: {e}") from None
    model.scaler_ = PaperScaler()
    model.scaler_.mean_, model.scaler_.std_, model.scaler_.n_features_in_ = mean, std, d
    model.coef_, model.intercept_ = coef, intercept
    model.n_features_in_ = d
    model.feature_names_in_ = np.asarray(expected, dtype=object)
    model.classes_ = np.asarray(AFFORDANCES, dtype=object)
    model.notes_ = notes
    model.n_updates_ = int(doc.get("n_updates", 0))
    model.training_summary_ = doc.get("training", {})
    model.package_version_ = str(doc.get("package_version", "unknown"))
    return model


__all__ = [
    "MODEL_FORMAT",
    "MODEL_VERSION",
    "AffordanceSVM",
    "OnlineSVMAgent",
    "PaperScaler",
    "SVMAgent",
    "labels_from_outcome",
    "load_model",
    "paper_ranking",
    "save_model",
]
