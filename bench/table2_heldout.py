"""Why a class of the base ranker does or does not beat its majority label on held-out scenes.

    .venv/bin/python bench/table2_heldout.py --train assets/data/affordances.jsonl runs/table2/train160.jsonl \\
        --test runs/table2/heldout.jsonl

For each affordance class, models fitted on every facet of ``--train`` and scored on the
facets of ``--test`` (scenes never used in training): the class balance, the majority label's
rate, the paper's linear SVM (its scaling, C = 1), the same SVM with its threshold chosen by
5-fold cross-validation over the training scenes, an RBF SVM and a random forest (is it the
kernel?), and the ROC AUC of the linear SVM's decision values (does the class carry
information at all, whatever the threshold?). Each rate comes with the 95 % interval of its
gain over the majority label, in points, resampling whole held-out scenes. ``--actionable`` re-derives the actionable
label from each facet's record: ``purity`` (the stored label: the facet lies mostly on one
object), ``outcome`` (at least one of the four actions succeeded on it) or ``both``.
``--orientation`` adds, for the training facets that store their pose (``pile label`` since
2026-12-25), success and planning-failure rates by which way the facet faces. Prints
Markdown tables.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ACTIONS4 = ("push", "pull", "grasp_p", "grasp_s")


@dataclass
class Table2HeldOutArgs:
    """Held-out Table II of model families and label rules."""

    train: tuple[Path, ...]
    """labelled datasets to fit on (pile label files)"""
    test: tuple[Path, ...]
    """labelled datasets of scenes never used in training"""
    actionable: tuple[str, ...] = ("purity", "outcome", "both")
    """rules for the actionable label to compare: purity, outcome, both"""
    orientation: bool = False
    """also print success by facet orientation (training facets with a stored pose)"""
    pose_cv: bool = False
    """also print 5-fold scene-grouped CV rates on the training facets with a stored pose, with and
    without 4 pose features Table I lacks (the normal's parts along and across the bearing from
    the robot, the distance and the bearing)"""


def load(paths) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """The facets of several dataset files, each once (:func:`agents.training_rows.labelled_rows`)."""
    from agents.training_rows import labelled_rows

    return labelled_rows(paths[0], tuple(paths[1:]))


def actionable_labels(Y: np.ndarray, meta: list[dict], rule: str) -> np.ndarray:
    """The actionable column under ``rule`` (``purity``: as stored; ``outcome``: some action
    succeeded; ``both``)."""
    if rule not in ("purity", "outcome", "both"):
        raise ValueError(f"expected an actionable rule among purity, outcome, both, got {rule!r}")
    stored = Y[:, 0].copy()
    if rule == "purity":
        return stored
    some = np.array([any(m["outcomes"].get(a, {}).get("status") == "success" for a in ACTIONS4) for m in meta])
    return some.astype(int) if rule == "outcome" else (some & (stored == 1)).astype(int)


def grouped_cv(make, X: np.ndarray, y: np.ndarray, groups: np.ndarray, method: str = "predict"):
    """Out-of-fold predictions over 5 folds of whole scenes, or None where they cannot be made
    (fewer than 5 scenes, or a fold whose training part holds one label)."""
    from sklearn.model_selection import GroupKFold, cross_val_predict

    cv = GroupKFold(5)
    if len(np.unique(groups)) < 5 or any(len(set(y[tr])) < 2 for tr, _ in cv.split(X, y, groups)):
        return None
    return cross_val_predict(make(), X, y, groups=groups, cv=cv, method=method)


def cv_threshold(X: np.ndarray, y: np.ndarray, groups: np.ndarray, make) -> float:
    """The decision threshold that maximises the accuracy over 5 folds of whole scenes (0, the
    SVM's own, where the folds cannot be made)."""
    s = grouped_cv(make, X, y, groups, method="decision_function")
    if s is None:
        return 0.0
    cand = np.concatenate([[-np.inf], np.sort(s)])
    acc = [np.mean((s > c) == y) for c in cand]
    return float(cand[int(np.argmax(acc))])


def scene_interval(gain: np.ndarray, groups: np.ndarray, n_boot: int = 2000, seed: int = 0) -> tuple[float, float]:
    """95 % bootstrap interval of the mean of ``gain`` (per facet, percentage points),
    resampling whole held-out scenes (a scene's facets are not independent)."""
    scenes = np.unique(groups)
    sums = np.array([gain[groups == g].sum() for g in scenes])
    counts = np.array([np.sum(groups == g) for g in scenes])
    idx = np.random.default_rng(seed).integers(0, len(scenes), size=(n_boot, len(scenes)))
    means = sums[idx].sum(axis=1) / counts[idx].sum(axis=1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def class_row(Xtr, ytr, gtr, Xte, yte, gte) -> dict:
    """One class: balance, majority rate and the held-out rates of each model family; the
    gain of the thresholded linear SVMs over the majority label with its scene interval."""
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.metrics import roc_auc_score
    from sklearn.pipeline import make_pipeline
    from sklearn.svm import SVC, LinearSVC

    from agents.scaler import PaperScaler

    def linear():
        return make_pipeline(PaperScaler(), LinearSVC(C=1.0, dual="auto", max_iter=20000))

    majority = int(ytr.mean() > 0.5)
    row = {"n_train": len(ytr), "n_test": len(yte), "pos_train": 100 * ytr.mean(), "pos_test": 100 * yte.mean(),
           "majority": 100 * np.mean(yte == majority)}
    if len(set(ytr)) < 2:
        same = {k: row["majority"] for k in ("linear", "linear_cv_threshold", "rbf", "forest")}
        return {**row, **same, **{k + "_gain_ci": (0.0, 0.0) for k in same}, "auc": None}
    lin = linear().fit(Xtr, ytr)
    s = lin.decision_function(Xte)
    maj_ok = (yte == majority).astype(float)
    for key, thr in (("linear", 0.0), ("linear_cv_threshold", cv_threshold(Xtr, ytr, gtr, linear))):
        ok = ((s > thr) == yte).astype(float)
        row[key] = 100 * ok.mean()
        row[key + "_gain_ci"] = scene_interval(100 * (ok - maj_ok), gte)
    rbf = make_pipeline(PaperScaler(), SVC(C=1.0, kernel="rbf", gamma="scale")).fit(Xtr, ytr)
    forest = RandomForestClassifier(300, min_samples_leaf=3, random_state=0).fit(Xtr, ytr)
    for key, model in (("rbf", rbf), ("forest", forest)):
        ok = (model.predict(Xte) == yte).astype(float)
        row[key] = 100 * ok.mean()
        row[key + "_gain_ci"] = scene_interval(100 * (ok - maj_ok), gte)
    row["auc"] = float(roc_auc_score(yte, s)) if len(set(yte)) == 2 else None
    return row


def table(train, test, rule: str) -> str:
    """The Markdown table of every class with the actionable label under ``rule``."""
    from pile_task.types import AFFORDANCES

    (Xtr, Ytr, mtr), (Xte, Yte, mte) = train, test
    Ytr, Yte = Ytr.copy(), Yte.copy()
    Ytr[:, 0], Yte[:, 0] = actionable_labels(Ytr, mtr, rule), actionable_labels(Yte, mte, rule)
    gtr = np.array([m["scene_seed"] for m in mtr])
    gte = np.array([m["scene_seed"] for m in mte])
    lines = [f"actionable rule: {rule}", "",
             "| class | % positive train / test | majority rate | linear SVM | linear SVM, CV threshold "
             "| RBF SVM | random forest | AUC (linear) | n train / test |", "|---|---|---|---|---|---|---|---|---|"]
    for c, name in enumerate(AFFORDANCES):
        tr, te = Ytr[:, c] != -1, Yte[:, c] != -1
        r = class_row(Xtr[tr], Ytr[tr, c], gtr[tr], Xte[te], Yte[te, c], gte[te])
        auc = "n/a" if r["auc"] is None else f"{r['auc']:.3f}"
        cells = " | ".join(f"{r[k]:.1f} [{r[k + '_gain_ci'][0]:+.1f}, {r[k + '_gain_ci'][1]:+.1f}]"
                           for k in ("linear", "linear_cv_threshold", "rbf", "forest"))
        lines.append(f"| {name} | {r['pos_train']:.1f} / {r['pos_test']:.1f} | {r['majority']:.1f} | {cells} "
                     f"| {auc} | {r['n_train']} / {r['n_test']} |")
    return "\n".join(lines) + "\n"


def orientation_table(X, Y, meta) -> str:
    """Success and planning-failure rates of each action by the way the facet faces."""
    keep = [i for i, m in enumerate(meta) if "geometry" in m]
    if not keep:
        return "no training facet stores its pose (label with pile label since 2026-12-25)\n"
    cog = np.array([meta[i]["geometry"]["cog_m"] for i in keep])
    nrm = np.array([meta[i]["geometry"]["normal"] for i in keep])
    radial = cog[:, :2] / np.linalg.norm(cog[:, :2], axis=1, keepdims=True)
    toward = -np.einsum("ij,ij->i", -nrm[:, :2], radial) / np.maximum(np.linalg.norm(nrm[:, :2], axis=1), 1e-9)
    groups = {"facing up (normal within 26 deg of vertical)": nrm[:, 2] > 0.9,
              "side, pushed toward the robot": (nrm[:, 2] < 0.7) & (toward > 0.3),
              "side, pushed away from the robot": (nrm[:, 2] < 0.7) & (toward < -0.3)}
    lines = ["| facets | n | " + " | ".join(f"{a}: success / PF" for a in ACTIONS4) + " |",
             "|---|---|" + "---|" * len(ACTIONS4)]
    for name, g in groups.items():
        idx = [keep[i] for i in np.flatnonzero(g)]
        cells = []
        for a in ACTIONS4:
            st = [meta[i]["outcomes"][a]["status"] for i in idx if a in meta[i]["outcomes"]]
            cells.append(f"{100 * np.mean([s == 'success' for s in st]):.0f} / "
                         f"{100 * np.mean([s == 'planning_failure' for s in st]):.0f} %" if st else "-")
        lines.append(f"| {name} | {len(idx)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def pose_features(meta: list[dict]) -> np.ndarray:
    """(N, 4): the outward normal's horizontal part along the facet's bearing from the robot's
    base (> 0: a push goes toward the robot) and across it, the horizontal distance from the
    base and the bearing (rad)."""
    cog = np.array([m["geometry"]["cog_m"] for m in meta])
    nrm = np.array([m["geometry"]["normal"] for m in meta])
    r = np.linalg.norm(cog[:, :2], axis=1)
    radial = cog[:, :2] / np.maximum(r, 1e-9)[:, None]
    along = np.einsum("ij,ij->i", nrm[:, :2], radial)
    across = radial[:, 0] * nrm[:, 1] - radial[:, 1] * nrm[:, 0]
    return np.column_stack([along, across, r, np.arctan2(cog[:, 1], cog[:, 0])])


def pose_cv_table(X, Y, meta) -> str:
    """Scene-grouped 5-fold CV rates of the linear SVM and the forest, Table I's features alone
    and with :func:`pose_features`, on the facets that store their pose."""
    from sklearn.ensemble import RandomForestClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.svm import LinearSVC

    from agents.scaler import PaperScaler
    from pile_task.types import AFFORDANCES

    keep = np.array(["geometry" in m for m in meta])
    if not keep.any():
        return "no training facet stores its pose (label with pile label since 2026-12-25)\n"
    X, Y, meta = X[keep], Y[keep], [m for m, k in zip(meta, keep, strict=True) if k]
    g = np.array([m["scene_seed"] for m in meta])
    Xp = np.hstack([X, pose_features(meta)])
    makers = {"linear": lambda: make_pipeline(PaperScaler(), LinearSVC(C=1.0, dual="auto", max_iter=20000)),
              "forest": lambda: RandomForestClassifier(300, min_samples_leaf=3, random_state=0)}
    lines = [f"5-fold CV over the scenes of {len(X)} facets with a pose", "",
             "| class | majority | linear | linear + pose | forest | forest + pose |", "|---|---|---|---|---|---|"]
    for c, name in enumerate(AFFORDANCES):
        ok = Y[:, c] != -1
        y = Y[ok, c]
        cells = [f"{100 * max(y.mean(), 1 - y.mean()):.1f}"]
        if len(set(y)) < 2:  # one label: every model answers it
            lines.append(f"| {name} | " + " | ".join(cells * 5) + " |")
            continue
        for mk in makers.values():
            for XX in (X, Xp):
                p = grouped_cv(mk, XX[ok], y, g[ok])
                cells.append("n/a" if p is None else f"{100 * np.mean(p == y):.1f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(args: Table2HeldOutArgs) -> str:
    """The tables as Markdown."""
    warnings.filterwarnings("ignore", category=UserWarning)
    train, test = load(args.train), load(args.test)
    both = {int(m["scene_seed"]) for m in train[2]} & {int(m["scene_seed"]) for m in test[2]}
    if both:
        raise ValueError(f"expected held-out scenes never used in training, got seeds {sorted(both)[:5]} in both")
    out = [f"{len(train[0])} training facets, {len(test[0])} held-out facets\n"]
    out += [table(train, test, rule) for rule in args.actionable]
    if args.orientation:
        out.append(orientation_table(*train))
    if args.pose_cv:
        out.append(pose_cv_table(*train))
    return "\n".join(out)


if __name__ == "__main__":
    import tyro

    print(main(tyro.cli(Table2HeldOutArgs)))
