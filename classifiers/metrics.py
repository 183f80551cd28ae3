"""The task's metrics for a batch of verdicts: what the paper reports, and the task cost.

Every metric is computed from the confusion matrix, so all of them agree on one batch.
Zero divisions are settled explicitly, the way the paper's tables read:

- the precision of a class that is never predicted is 0 (no "mounted" verdict gives no
  trustworthy "mounted", the paper's 0.00 rows),
- the recall of a class absent from the batch is 0 as well, and balanced accuracy
  averages the recalls of the classes present only.

Such a 0 is not a measured one: :func:`undefined_metrics` names, from the confusion
matrix, the metrics of a batch that are settled so, and the study says so wherever it shows
them (the trial lines, the report's Table 2 marks them). They stay numbers, not NaN: the
search's objective is the fold mean, which a NaN would make undefined (Optuna fails such a
trial, and the slot's seeded draw would give the same configuration again), and for the
paper's objective a model that never says "mounted" is rightly the worst.
"""

from __future__ import annotations

import numpy as np

from collar_gym.costs import DEFAULT_COSTS, TaskCosts
from collar_gym.data.episode import CLASSES

#: The two metrics the paper selects models on.
MOUNTED_PRECISION = "mounted_precision"
JAMMED_RECALL = "jammed_recall"


def confusion(y_true: np.ndarray, y_pred: np.ndarray) -> np.ndarray:
    """Counts of (true class, predicted class), rows and columns in :data:`CLASSES` order.

    :param y_true: true class indices.
    :param y_pred: predicted class indices, as many as ``y_true``.
    :raises ValueError: for arrays of different lengths or class indices outside 0..2.
    """
    y_true, y_pred = _indices(y_true, "true labels"), _indices(y_pred, "predictions")
    if y_true.shape != y_pred.shape:
        raise ValueError(f"{len(y_true)} true labels but {len(y_pred)} predictions")
    k = len(CLASSES)
    for name, y in (("true labels", y_true), ("predictions", y_pred)):
        if y.size and (y.min() < 0 or y.max() >= k):
            raise ValueError(
                f"{name} hold class indices outside 0..{k - 1}: {sorted(set(y.tolist()))}"
            )
    return np.bincount(y_true * k + y_pred, minlength=k * k).reshape(k, k)


def _indices(y: np.ndarray, name: str) -> np.ndarray:
    """Class indices as int64, refusing what a cast would silently turn into an index."""
    y = np.asarray(y).ravel()
    if y.dtype.kind in "iub":
        return y.astype(np.int64)
    if y.dtype.kind == "f" and np.all(np.isfinite(y)) and np.all(y == np.round(y)):
        return y.astype(np.int64)
    shown = sorted(set(y.tolist()), key=str)[:5]
    raise ValueError(f"{name} must be class indices 0..{len(CLASSES) - 1}, got {shown}")


def _ratio(num: float, den: float) -> float:
    return float(num / den) if den > 0 else 0.0


def task_metrics(
    y_true: np.ndarray, y_pred: np.ndarray, costs: TaskCosts = DEFAULT_COSTS
) -> dict[str, float | list[list[int]]]:
    """The task's metrics of a batch of verdicts.

    :param y_true: true class indices (0 mounted, 1 not mounted, 2 jammed).
    :param y_pred: predicted class indices.
    :param costs: the cost matrix for ``expected_cost`` (the environment's by default).
    :return: ``mounted_precision``, ``jammed_recall``, ``precision_<class>`` and
        ``recall_<class>`` of every class, ``accuracy``, ``balanced_accuracy``,
        ``expected_cost`` (mean verdict cost) and ``confusion`` (list of lists, rows true
        class, columns verdict).
    """
    # flat class indices for the cost too: a (N, 1) column would broadcast against (N,)
    y_true, y_pred = _indices(y_true, "true labels"), _indices(y_pred, "predictions")
    cm = confusion(y_true, y_pred)
    support = cm.sum(axis=1)
    predicted = cm.sum(axis=0)
    out: dict[str, float | list[list[int]]] = {}
    for i, c in enumerate(CLASSES):
        out[f"precision_{c}"] = _ratio(cm[i, i], predicted[i])
        out[f"recall_{c}"] = _ratio(cm[i, i], support[i])
    out[MOUNTED_PRECISION] = out["precision_mounted"]
    out[JAMMED_RECALL] = out["recall_jammed"]
    out["accuracy"] = _ratio(np.trace(cm), cm.sum())
    present = [out[f"recall_{c}"] for i, c in enumerate(CLASSES) if support[i] > 0]
    out["balanced_accuracy"] = float(np.mean(present)) if present else 0.0
    out["expected_cost"] = costs.expected_cost(y_true, y_pred)
    out["confusion"] = cm.tolist()
    return out


def undefined_metrics(confusion: list[list[int]] | np.ndarray) -> list[str]:
    """The metrics of a batch that are a zero division settled as 0 (see the module).

    :param confusion: the batch's confusion matrix (rows true class, columns verdict), as
        :func:`task_metrics` returns it.
    :return: names among :data:`SCALAR_METRICS`: ``precision_<class>`` of a class never
        predicted (``mounted_precision`` when it is "mounted"), ``recall_<class>`` of a
        class absent (``jammed_recall`` for "jammed"), ``accuracy`` and
        ``balanced_accuracy`` of an empty batch.
    """
    cm = np.asarray(confusion)
    out = [f"precision_{c}" for i, c in enumerate(CLASSES) if cm[:, i].sum() == 0]
    out += [f"recall_{c}" for i, c in enumerate(CLASSES) if cm[i].sum() == 0]
    aliases = {MOUNTED_PRECISION: "precision_mounted", JAMMED_RECALL: "recall_jammed"}
    out = [alias for alias, name in aliases.items() if name in out] + out
    return out + (["accuracy", "balanced_accuracy"] if cm.sum() == 0 else [])


#: The scalar metrics :func:`task_metrics` returns, in a stable order for tables.
SCALAR_METRICS: tuple[str, ...] = (
    MOUNTED_PRECISION, JAMMED_RECALL, "accuracy", "balanced_accuracy", "expected_cost",
    *(f"precision_{c}" for c in CLASSES), *(f"recall_{c}" for c in CLASSES),
)  # fmt: skip
