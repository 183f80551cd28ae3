"""Cross-validation: everything that learns sees the training fold only."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from classifiers.cv import RunSpec, cross_validate, train_and_score
from classifiers.estimator import TimeSeriesClassifier
from collar_gym.data import Dataset
from tests.support.learnable import learnable_dataset

torch.set_num_threads(1)

PRE = {"segments": 10, "clean": False}


class RecordingClassifier(TimeSeriesClassifier):
    """The real estimator, keeping what it was given: fit's input, the resampled training
    set it trains on (after the treatment), and what it is asked to predict."""

    calls: list[dict[str, np.ndarray]] = []

    def fit(self, X, y):
        RecordingClassifier.calls.append({"fit": np.array(X)})
        return super().fit(X, y)

    def _train(self, model, X_fit, y_fit, X_val, y_val, *args):
        RecordingClassifier.calls[-1].update(
            train=np.array(X_fit), train_y=np.array(y_fit), early=np.array(X_val)
        )
        return super()._train(model, X_fit, y_fit, X_val, y_val, *args)

    def predict_proba(self, X, lengths=None):
        RecordingClassifier.calls[-1]["predict"] = np.array(X)
        return super().predict_proba(X, lengths)


def _rows(x: np.ndarray) -> set[bytes]:
    return {r.tobytes() for r in x.reshape(len(x), -1)}


def _on_a_segment(s: np.ndarray, pool: np.ndarray) -> bool:
    """Is ``s`` a + lam (b - a) for two rows a, b of ``pool`` and lam in [0, 1]?"""
    for a in pool:
        d = b_minus_a = pool - a
        norm = (d * d).sum(axis=1)
        ok = norm > 0
        lam = ((s - a) * b_minus_a).sum(axis=1)[ok] / norm[ok]
        resid = np.abs(a + lam[:, None] * b_minus_a[ok] - s).max(axis=1)
        if np.any((resid < 1e-4) & (lam >= -1e-6) & (lam <= 1 + 1e-6)):
            return True
    return False


def test_resampling_never_sees_a_validation_sample():
    train, _ = learnable_dataset((36, 14, 10)).train_test_split()
    RecordingClassifier.calls = []
    spec = RunSpec(
        "mlp", "balanced", "ft", {"n_layers": 1, "n_units": 8}, epochs=1, preprocessing=PRE
    )
    result = cross_validate(train, spec, k=3, estimator_cls=RecordingClassifier)
    assert len(RecordingClassifier.calls) == 3 and result.n_val == [
        len(c["predict"]) for c in RecordingClassifier.calls
    ]
    for call in RecordingClassifier.calls:
        validation = _rows(call["predict"])
        assert not validation & _rows(call["fit"]), "a validation episode reached fit()"
        assert not validation & _rows(call["train"]), (
            "a validation episode reached the resampled training set"
        )
        # SMOTE grew the set: the originals come first, the synthetic rows are made from them only
        n_orig = len(call["fit"]) - len(call["early"])
        assert len(call["train"]) > n_orig
        assert np.bincount(call["train_y"]).min() == np.bincount(call["train_y"]).max()
        originals = call["train"][:n_orig].reshape(n_orig, -1)
        assert _rows(originals) <= _rows(call["fit"])
        assert not _rows(call["train"]) & _rows(call["early"]), (
            "an early-stopping sample was resampled"
        )
        for label in np.unique(call["train_y"][n_orig:]):
            pool = originals[call["train_y"][:n_orig] == label]
            synthetic = call["train"][n_orig:][call["train_y"][n_orig:] == label].reshape(
                -1, originals.shape[1]
            )
            assert all(_on_a_segment(s, pool) for s in synthetic)


def test_folds_are_the_same_for_every_configuration():
    train, _ = learnable_dataset((36, 14, 10)).train_test_split()
    seen = []
    for model in ("mlp", "cnn"):
        RecordingClassifier.calls = []
        cross_validate(
            train,
            RunSpec(model, "original", "ft", {}, epochs=1, preprocessing=PRE),
            k=2,
            estimator_cls=RecordingClassifier,
        )
        seen.append([len(c["fit"]) for c in RecordingClassifier.calls])
    assert seen[0] == seen[1]


def test_train_and_score_keeps_the_labels_it_learned_from():
    # what the study's saved artifact takes its class priors from, as train_artifact does
    train, test = learnable_dataset((36, 14, 10)).train_test_split()
    i = int(np.flatnonzero(train.labels == 0)[0])
    e = train[i]
    long = replace(e, signals=np.tile(e.signals, (6, 1)), time=np.arange(6 * len(e)) * e.period)
    train = Dataset([long if j == i else x for j, x in enumerate(train)])
    scored = train_and_score(
        train, test, RunSpec("mlp", "original", "ft", {}, epochs=1, preprocessing={"segments": 10})
    )
    kept = scored.pipeline.kept_ids_
    assert e.id not in kept and scored.n_train == len(kept) < len(train)
    np.testing.assert_array_equal(scored.train_labels, [train.by_id(k).label for k in kept])


def test_train_and_score_reports_metrics_and_training_time():
    train, test = learnable_dataset((36, 14, 10)).train_test_split()
    scored = train_and_score(
        train, test, RunSpec("cnn", "cw", "ft+rot", {}, epochs=2, preprocessing=PRE)
    )
    assert scored.train_seconds > 0 and scored.n_train == len(train)
    assert np.sum(scored.metrics["confusion"]) == len(test)
    assert scored.estimator.n_channels_ == 7  # F/T + rotation
    assert 0.0 <= scored.metrics["mounted_precision"] <= 1.0


def test_too_few_episodes_for_k_folds_is_refused():
    train, _ = learnable_dataset((36, 14, 10)).train_test_split()
    with pytest.raises(ValueError, match="at least k episodes per class"):
        cross_validate(train, RunSpec("mlp", "original", "ft", preprocessing=PRE), k=20)
