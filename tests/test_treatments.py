"""Imbalance treatments: counts, weights, SMOTE's interpolation of training rows only."""

from __future__ import annotations

import numpy as np
import pytest

from classifiers.treatments import (
    SYNTHETIC_FACTOR,
    TREATMENTS,
    apply_treatment,
    count_class_weights,
    smote,
)


def imbalanced(counts=(12, 5, 3), length: int = 8, channels: int = 2, seed: int = 0):
    rng = np.random.default_rng(seed)
    y = np.repeat(np.arange(len(counts)), counts)
    X = (rng.normal(size=(len(y), length, channels)) + 10 * y[:, None, None]).astype(np.float32)
    return X, y


def on_segments(points: np.ndarray, pool: np.ndarray, tol: float = 1e-4) -> np.ndarray:
    """For each point, whether it lies on a segment between two rows of ``pool``."""
    a = pool[:, None, :]
    ab = pool[None, :, :] - a  # every pair (i, j)
    norm = (ab**2).sum(-1)
    ok = []
    for p in points:
        lam = np.where(norm > 0, ((p - a) * ab).sum(-1) / np.where(norm > 0, norm, 1), 0)
        lam = np.clip(lam, 0, 1)
        dist = np.abs(a + lam[..., None] * ab - p).max(-1)
        ok.append(dist.min() < tol)
    return np.array(ok)


def flat(a: np.ndarray) -> np.ndarray:
    return a.reshape(a.shape[0], a.shape[1] * a.shape[2])


def test_counts_of_every_treatment() -> None:
    X, y = imbalanced()
    for name in TREATMENTS:
        Xt, yt, w = apply_treatment(name, X, y, seed=0)
        counts = np.bincount(yt)
        assert Xt.shape[1:] == X.shape[1:] and Xt.dtype == np.float32
        if name in ("original", "cw"):
            assert np.array_equal(Xt, X) and np.array_equal(counts, [12, 5, 3])
        elif name == "balanced":
            assert counts.tolist() == [12, 12, 12]
        else:
            assert counts.tolist() == [SYNTHETIC_FACTOR * 12] * 3
        assert (w is not None) == (name == "cw")


def test_count_weights() -> None:
    w = count_class_weights(np.array([0] * 6 + [1] * 3 + [2] * 1))
    assert np.allclose(w, [10 / 18, 10 / 9, 10 / 3])
    assert np.allclose(
        apply_treatment("cw", *imbalanced())[2], count_class_weights(imbalanced()[1])
    )


def test_synthetic_grows_balanced_which_keeps_the_originals() -> None:
    X, y = imbalanced()
    Xb, yb, _ = apply_treatment("balanced", X, y, seed=3)
    Xs, ys, _ = apply_treatment("synthetic", X, y, seed=3)
    assert np.array_equal(Xb[: len(X)], X) and np.array_equal(yb[: len(y)], y)
    assert np.array_equal(Xs[: len(Xb)], Xb) and np.array_equal(ys[: len(yb)], yb)


def test_resampled_sets_hold_only_training_rows_and_their_interpolations() -> None:
    """No leak: held-out rows never enter, every new row is made from same-class training rows."""
    X, y = imbalanced(counts=(16, 7, 4))
    rng = np.random.default_rng(1)
    held_out = rng.permutation(len(y))[:6]
    train = np.setdiff1d(np.arange(len(y)), held_out)
    X_tr, y_tr = X[train], y[train]
    Xb, yb, _ = apply_treatment("balanced", X_tr, y_tr, seed=0)
    Xs, ys, _ = apply_treatment("synthetic", X_tr, y_tr, seed=0)
    for c in np.unique(y_tr):
        new_b = flat(Xb[len(X_tr) :][yb[len(X_tr) :] == c])
        assert on_segments(new_b, flat(X_tr[y_tr == c])).all()
        new_s = flat(Xs[len(Xb) :][ys[len(Xb) :] == c])
        assert on_segments(new_s, flat(Xb[yb == c])).all()
    # and no held-out series appears in either set
    for Xt in (Xb, Xs):
        d = np.abs(flat(Xt)[:, None, :] - flat(X[held_out])[None]).max(-1)
        assert d.min() > 1e-3


def test_tiny_classes_reduce_k_or_are_refused() -> None:
    X, y = imbalanced(counts=(10, 4, 2))
    Xb, yb, _ = apply_treatment("balanced", X, y, seed=0)  # k reduced to 1 for the class of 2
    assert np.bincount(yb).tolist() == [10, 10, 10]
    X, y = imbalanced(counts=(10, 4, 1))
    with pytest.raises(ValueError, match=r"class 'jammed': a single training sample"):
        apply_treatment("synthetic", X, y)


def test_bad_calls() -> None:
    X, y = imbalanced()
    with pytest.raises(ValueError, match="unknown treatment 'smote'"):
        apply_treatment("smote", X, y)
    with pytest.raises(ValueError, match=r"shape \(N, T, C\)"):
        apply_treatment("balanced", X[:, :, 0], y)
    with pytest.raises(ValueError, match=r"N >= 1, got \(0, 8, 2\)"):
        apply_treatment("balanced", X[:0], y[:0])


def test_same_seed_same_synthetic_set() -> None:
    X, y = imbalanced()
    a = apply_treatment("synthetic", X, y, seed=5)[0]
    b = apply_treatment("synthetic", X, y, seed=5)[0]
    c = apply_treatment("synthetic", X, y, seed=6)[0]
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_labels_of_any_kind_are_resampled_as_given() -> None:
    """apply_treatment takes class labels, not only indices: names come back as names."""
    X, y = imbalanced()
    names = np.array(["mounted", "not_mounted", "jammed"])[y]
    for name, per_class in (("balanced", 12), ("synthetic", SYNTHETIC_FACTOR * 12)):
        Xt, yt, _ = apply_treatment(name, X, names, seed=0)
        indexed = apply_treatment(name, X, y, seed=0)
        labels, counts = np.unique(yt, return_counts=True)
        assert labels.tolist() == sorted(set(names)) and counts.tolist() == [per_class] * 3
        assert np.array_equal(yt[: len(y)], names) and len(Xt) == len(indexed[0])
    X, y = imbalanced(counts=(10, 4, 1))
    with pytest.raises(ValueError, match=r"class 'j': a single training sample"):
        apply_treatment("balanced", X, np.array(["m", "n", "j"])[y])


def test_smote_gives_float32_even_when_nothing_grows() -> None:
    X, y = imbalanced(counts=(4, 4, 4))
    Xt, yt = smote(X.astype(np.float64), y, {0: 4, 1: 4, 2: 4}, seed=0)
    assert Xt.dtype == np.float32 and np.array_equal(yt, y)
