"""The paper's imbalance treatments, applied to training data only.

- ``original``: the data as it is.
- ``cw``: the data as it is, with class weights from the class counts for the loss
  (``n / (n_classes * count)``, scikit-learn's "balanced" weights).
- ``balanced``: SMOTE until every class has as many samples as the majority class.
- ``synthetic``: the balanced set, then SMOTE again on it until every class has four
  times the majority's count (the paper's 243 -> 972 per class, 2,916 in all). The
  balanced set is kept whole as the first rows, so ``synthetic`` grows ``balanced``.

SMOTE (imbalanced-learn) works on flattened (N, T*C) vectors: a synthetic series is a
point on the segment between a series and one of its k nearest same-class neighbours,
reshaped back to (T, C). imblearn returns the input rows first, unchanged and in order,
then the synthetic rows; a synthetic row is only ever made from the rows passed in.

SMOTE needs ``k_neighbors + 1`` samples in every class it grows. With fewer, ``k`` is
reduced to ``smallest count - 1`` (down from 5); a class to be grown with a single sample
cannot be interpolated and is refused with an error naming it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from imblearn.over_sampling import SMOTE

from collar_gym.data import CLASSES

#: The treatments, in the paper's order.
TREATMENTS: tuple[str, ...] = ("original", "cw", "balanced", "synthetic")
#: SMOTE's neighbour count (imbalanced-learn's default), reduced for tiny classes.
K_NEIGHBORS = 5
#: How many times the majority count every class reaches under ``synthetic``.
SYNTHETIC_FACTOR = 4


def count_class_weights(y: np.ndarray) -> np.ndarray:
    """Class weights from counts, ``n / (n_classes * count)``, for the sorted classes of ``y``."""
    _, counts = np.unique(y, return_counts=True)
    return len(y) / (len(counts) * counts.astype(np.float64))


def _class_name(label: Any) -> str:
    if isinstance(label, (int, np.integer)) and 0 <= label < len(CLASSES):
        return repr(CLASSES[int(label)])
    return repr(label.item() if isinstance(label, np.generic) else label)


def smote(
    X: np.ndarray,
    y: np.ndarray,
    targets: dict[Any, int],
    seed: int,
    labels: Sequence[Any] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """SMOTE series ``X`` (N, T, C) until each class ``c`` has ``targets[c]`` samples.

    :param targets: the wanted count of every class of ``y`` (keyed by its value in ``y``,
        an index or a label); each at least the class's count.
    :param labels: the label each class index of ``y`` stands for, for error messages
        (default: ``y`` holds the labels, a class index of :data:`CLASSES` named by its name).
    :return: the input series first, then the synthetic ones, as float32 (N', T, C).
    :raises ValueError: for a class to grow that has a single sample.
    """
    X = np.asarray(X, dtype=np.float32)
    classes, counts = np.unique(y, return_counts=True)
    # Python scalars as keys: the labels of y as they are (indices, names...), never cast
    classes = classes.tolist()
    grown = {c: n for c, n in zip(classes, counts.tolist(), strict=True) if targets[c] > n}
    if not grown:
        return X, y
    tiny = {c: n for c, n in grown.items() if n < 2}
    if tiny:
        names = ", ".join(_class_name(c if labels is None else labels[c]) for c in sorted(tiny))
        raise ValueError(
            f"SMOTE cannot grow class {names}: a single training sample "
            "(it needs at least 2 to interpolate between)"
        )
    k = min(K_NEIGHBORS, min(grown.values()) - 1)
    sampler = SMOTE(
        sampling_strategy={c: int(targets[c]) for c in classes},
        k_neighbors=k,
        random_state=seed,
    )
    flat, y_out = sampler.fit_resample(X.reshape(len(X), -1), y)
    return flat.reshape((-1,) + X.shape[1:]).astype(np.float32, copy=False), y_out


def apply_treatment(
    name: str, X: np.ndarray, y: np.ndarray, seed: int = 0, labels: Sequence[Any] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Apply one treatment to a training set.

    :param name: one of :data:`TREATMENTS`.
    :param X: training series, (N, T, C).
    :param y: their class labels, (N,).
    :param seed: seed of SMOTE's random choices.
    :param labels: the label each class index of ``y`` stands for, for error messages
        (:func:`smote`).
    :return: ``(X, y, class_weight)``; ``class_weight`` (one weight per sorted class of
        ``y``) only for ``cw``, else None.
    :raises ValueError: for an unknown treatment, no series, mismatched shapes, or a class SMOTE
        cannot grow.
    """
    if name not in TREATMENTS:
        raise ValueError(f"unknown treatment {name!r}: expected one of {list(TREATMENTS)}")
    X = np.asarray(X, dtype=np.float32)
    y = np.asarray(y)
    if X.ndim != 3 or not len(X) or y.shape != (len(X),):
        raise ValueError(
            "expected X of shape (N, T, C) and y of shape (N,) with N >= 1, "
            f"got {X.shape} and {y.shape}"
        )
    if name == "original":
        return X, y, None
    if name == "cw":
        return X, y, count_class_weights(y)
    classes, counts = np.unique(y, return_counts=True)
    majority = int(counts.max())
    X, y = smote(X, y, {c: majority for c in classes.tolist()}, seed, labels)
    if name == "synthetic":
        X, y = smote(X, y, {c: SYNTHETIC_FACTOR * majority for c in classes.tolist()}, seed, labels)
    return X, y, None
