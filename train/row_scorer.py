"""The DAgger student (:mod:`train.rl_imitation`): one small tanh network scoring every row
of a candidate table alike, fitted by masked cross-entropy to the expert's row, written as
the block-diagonal layers of a flat policy network, and its cross-validated agreement with
the expert on training piles."""

from __future__ import annotations

import numpy as np

from pile_task.config_checks import finite_number, integer_at_least
from pile_task.decision_env import ROW_DIM

__all__ = ["row_logits", "fit_row_scorer", "check_fit_rates", "block_layers", "training_set",
           "grouped_cv_agreement"]


def split_observations(obs: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(N, k, ROW_DIM) rows and (N, k) bool validity of flat decision-env observations."""
    obs = np.asarray(obs, float)
    if obs.ndim != 2 or obs.shape[1] != k * ROW_DIM + k:
        raise ValueError(f"expected observations of shape (N, {k * ROW_DIM + k}), got {obs.shape}")
    return obs[:, : k * ROW_DIM].reshape(-1, k, ROW_DIM), obs[:, k * ROW_DIM:] > 0


def row_logits(params: dict, obs: np.ndarray, k: int) -> np.ndarray:
    """(N, k) logits of the row scorer ``params`` (numpy; empty rows -inf)."""
    rows, mask = split_observations(np.atleast_2d(obs), k)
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

    rows, mask = split_observations(obs, k)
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
    x = torch.as_tensor(rows, dtype=torch.float32)
    m = torch.as_tensor(mask)
    t = torch.as_tensor(y, dtype=torch.long)
    return fit_scorer(lambda z: torch.nn.functional.cross_entropy(z.masked_fill(~m, -1e9), t), x, hidden,
                      epochs, lr, weight_decay, seed, "row scorer")


def fit_scorer(loss_of, x, hidden: int, epochs: int, lr: float, weight_decay: float, seed: int, what: str,
               keep=None) -> dict:
    """Full-batch Adam on the row scorer's parameters from a seeded start (uniform in
    +-1/sqrt(fan_in), as torch.nn.Linear): ``loss_of(logits)`` of the rows ``x`` (torch,
    ``(..., ROW_DIM)``); ``keep``: a (ROW_DIM,) 0/1 mask of the input columns the scorer may
    read. Returns numpy parameters in :func:`row_logits`' format and ``train_loss``."""
    import torch

    gen = torch.Generator().manual_seed(int(seed))

    def init(*shape):
        bound = 1.0 / np.sqrt(shape[-1])
        return ((torch.rand(*shape, generator=gen) * 2 - 1) * bound).requires_grad_()

    W1, b1 = init(hidden, ROW_DIM), torch.zeros(hidden, requires_grad=True)
    W2, b2 = init(hidden, hidden), torch.zeros(hidden, requires_grad=True)
    w3, b3 = init(hidden), torch.zeros((), requires_grad=True)
    params = [W1, b1, W2, b2, w3, b3]
    opt = torch.optim.Adam(params, lr=float(lr), weight_decay=float(weight_decay))
    for _ in range(int(epochs)):
        opt.zero_grad()
        w_in = W1 if keep is None else W1 * keep
        loss = loss_of(torch.tanh(torch.tanh(x @ w_in.T + b1) @ W2.T + b2) @ w3 + b3)
        loss.backward()
        opt.step()
    if not all(bool(torch.isfinite(p).all()) for p in params) or not bool(torch.isfinite(loss)):
        raise ValueError(f"the {what}'s fit diverged (loss {float(loss.detach())}, lr {lr}): lower the "
                         "learning rate")
    out = {"W1": (W1 if keep is None else W1 * keep).detach().numpy().astype(float).tolist()}
    out.update({name: p.detach().numpy().astype(float).tolist()
                for name, p in zip(("b1", "W2", "b2", "w3"), params[1:5], strict=True)})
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
        X, y = training_set(train, k)
        Xt, yt = training_set(test, k)
        if len(yt) == 0:
            continue
        p = fit_row_scorer(X, y, k, **fit_kw)
        hits += int(np.sum(np.argmax(row_logits(p, Xt, k), axis=1) == yt))
        first += int(np.sum(yt == 0))
        n += len(yt)
    return {"folds": folds, "tables": n, "student": hits / n if n else None,
            "ranker_first_row": first / n if n else None}


def training_set(episodes: list[dict], k: int) -> tuple[np.ndarray, np.ndarray]:
    """The labelled tables of DAgger episodes, in episode and step order.

    Returns
    -------
    obs : (N, k * ROW_DIM + k) float ndarray
    labels : (N,) int64 ndarray
        The expert's row of each table.
    """
    obs, y = [], []
    for ep in episodes:
        for s in ep["samples"]:
            if s["label"] is not None:
                obs.append(s["obs"])
                y.append(int(s["label"]))
    return np.asarray(obs, float).reshape(-1, k * ROW_DIM + k), np.asarray(y, dtype=np.int64)
