"""The scikit-learn estimator: contract, learning, determinism, early stopping, weights, prefixes."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.base import clone
from sklearn.model_selection import cross_val_score

import classifiers.estimator as estimator_module
from classifiers.estimator import TimeSeriesClassifier, hold_after, resolve_device

torch.set_num_threads(1)


def separable(
    n: int = 40, length: int = 32, channels: int = 6, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Noise series whose class sets the level of channel 0 over the second half."""
    rng = np.random.default_rng(seed)
    y = np.array(([0, 0, 0, 0, 1, 1, 2] * n)[:n])
    X = rng.normal(size=(n, length, channels)).astype(np.float32)
    X[:, length // 2 :, 0] += 2.0 * y[:, None]
    return X, y


def test_sklearn_contract() -> None:
    est = TimeSeriesClassifier("cnn", params={"n_conv": 1}, epochs=2, seed=4)
    assert est.get_params()["params"] == {"n_conv": 1} and est.get_params()["seed"] == 4
    est.set_params(model="mlp", params={"n_layers": 1}, epochs=1)
    assert clone(est).get_params() == est.get_params()
    X, y = separable()
    assert est.fit(X, y) is est
    proba = est.predict_proba(X)
    assert proba.shape == (40, 3) and np.allclose(proba.sum(axis=1), 1)
    assert set(est.predict(X)) <= {0, 1, 2}
    assert 0.0 <= est.score(X, y) <= 1.0
    assert est.n_params_ == est.model_.n_params


def test_string_labels_come_back_as_labels() -> None:
    X, y = separable()
    names = np.array(["mounted", "not_mounted", "jammed"])[y]
    est = TimeSeriesClassifier("mlp", epochs=1).fit(X, names)
    assert list(est.classes_) == ["jammed", "mounted", "not_mounted"]
    assert set(est.predict(X)) <= set(names)


@pytest.mark.parametrize("model", ["cnn", "lstm"])
def test_learns_a_separable_task(model: str) -> None:
    X, y = separable(60)
    Xt, yt = separable(40, seed=1)
    est = TimeSeriesClassifier(model, epochs=30, patience=30, lr=3e-3, seed=0).fit(X, y)
    assert est.score(Xt, yt) >= 0.8


def test_same_seed_same_model_other_seed_other_model() -> None:
    X, y = separable()
    a = (
        TimeSeriesClassifier("transformer", epochs=2, prefix_augmentation=0.5, seed=1, device="cpu")
        .fit(X, y)
        .predict_proba(X)
    )
    b = (
        TimeSeriesClassifier("transformer", epochs=2, prefix_augmentation=0.5, seed=1, device="cpu")
        .fit(X, y)
        .predict_proba(X)
    )
    c = (
        TimeSeriesClassifier("transformer", epochs=2, prefix_augmentation=0.5, seed=2, device="cpu")
        .fit(X, y)
        .predict_proba(X)
    )
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_fit_leaves_the_global_torch_generator_alone() -> None:
    X, y = separable()
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    TimeSeriesClassifier("mlp", epochs=1).fit(X, y)
    assert torch.equal(torch.rand(3), expected)


def test_early_stopping_and_no_validation() -> None:
    X, y = separable()
    est = TimeSeriesClassifier("mlp", epochs=200, patience=2, lr=0.05, seed=0).fit(X, y)
    assert len(est.history_) < 200
    assert len(est.history_) - est.best_epoch_ == 2
    assert est.history_[est.best_epoch_ - 1]["val_loss"] == min(r["val_loss"] for r in est.history_)
    full = TimeSeriesClassifier("mlp", epochs=3, val_fraction=0.0).fit(X, y)
    assert len(full.history_) == 3 and "val_loss" not in full.history_[0]


def test_verbose_prints_an_epoch_line(capsys: pytest.CaptureFixture[str]) -> None:
    X, y = separable()
    TimeSeriesClassifier("mlp", epochs=2, verbose=True).fit(X, y)
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and lines[0].startswith("epoch 1") and "val_loss" in lines[0]


def test_validation_part_is_real_and_never_treated(monkeypatch: pytest.MonkeyPatch) -> None:
    X, y = separable()
    X = X + np.arange(40, dtype=np.float32)[:, None, None] * 100  # every series recognisable
    seen = {}
    real = estimator_module.apply_treatment

    def spy(name, X_fit, y_fit, seed, labels=None):
        seen["ids"] = set(np.round(X_fit[:, 0, 1] / 100).astype(int))
        return real(name, X_fit, y_fit, seed, labels)

    monkeypatch.setattr(estimator_module, "apply_treatment", spy)
    est = TimeSeriesClassifier("mlp", epochs=1, treatment="balanced", val_fraction=0.25).fit(X, y)
    fit_idx, val_idx = est._split(np.unique(y, return_inverse=True)[1])
    assert seen["ids"] == set(fit_idx) and not seen["ids"] & set(val_idx)
    assert np.bincount(y[val_idx]).min() >= 1  # stratified: every class in validation


def test_class_weights_accepted_forms_and_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    X, y = separable()
    used = []
    real = TimeSeriesClassifier._loss_weights

    def spy(self, y_fit, treatment_weights):
        used.append((y_fit, real(self, y_fit, treatment_weights)))
        return used[-1][1]

    def balanced(y_fit):  # n / (n_classes * count)
        return len(y_fit) / (3 * np.bincount(y_fit))

    monkeypatch.setattr(TimeSeriesClassifier, "_loss_weights", spy)
    forms = [
        (None, lambda y_fit: None),
        ("balanced", balanced),
        (np.array([1.0, 2.0, 4.0]), lambda y_fit: [1.0, 2.0, 4.0]),
        ({2: 5.0}, lambda y_fit: [1.0, 1.0, 5.0]),
    ]
    for cw, expected in forms:
        TimeSeriesClassifier("mlp", epochs=1, class_weight=cw).fit(X, y)
        y_fit, weights = used[-1]
        if expected(y_fit) is None:
            assert weights is None
        else:
            np.testing.assert_allclose(weights, expected(y_fit))
    TimeSeriesClassifier("mlp", epochs=1, treatment="cw").fit(X, y)
    np.testing.assert_allclose(used[-1][1], balanced(used[-1][0]))
    with pytest.raises(ValueError, match="3 finite non-negative"):
        TimeSeriesClassifier("mlp", epochs=1, class_weight=[1.0, 2.0]).fit(X, y)
    with pytest.raises(ValueError, match="not in y"):
        TimeSeriesClassifier("mlp", epochs=1, class_weight={7: 1.0}).fit(X, y)
    with pytest.raises(ValueError, match="class_weight must be"):
        TimeSeriesClassifier("mlp", epochs=1, class_weight="inverse").fit(X, y)


def test_class_weights_change_the_loss() -> None:
    X, y = separable()
    a = TimeSeriesClassifier("mlp", epochs=2).fit(X, y).history_[0]["loss"]
    b = (
        TimeSeriesClassifier("mlp", epochs=2, class_weight=[1.0, 1.0, 50.0])
        .fit(X, y)
        .history_[0]["loss"]
    )
    assert a != b


def test_bad_input_is_refused_with_its_place() -> None:
    X, y = separable()
    est = TimeSeriesClassifier("mlp", epochs=1)
    with pytest.raises(ValueError, match=r"shape \(n_series, time, channels\)"):
        est.fit(X[:, :, 0], y)
    bad = X.copy()
    bad[3, 5, 2] = np.nan
    with pytest.raises(ValueError, match="series 3, step 5, channel 2"):
        est.fit(bad, y)
    with pytest.raises(ValueError, match="one label per series"):
        est.fit(X, y[:-1])
    with pytest.raises(ValueError, match="unknown treatment"):
        TimeSeriesClassifier(treatment="smote").fit(X, y)
    est.fit(X, y)
    with pytest.raises(ValueError, match="fitted on 32 x 6"):
        est.predict_proba(X[:, :20])


def test_prefixes_are_held_and_scored() -> None:
    x = torch.arange(12, dtype=torch.float32).view(2, 6, 1)
    held = hold_after(x, torch.tensor([2, 6]))
    assert held[0, :, 0].tolist() == [0, 1, 1, 1, 1, 1] and torch.equal(held[1], x[1])
    X, y = separable()
    est = TimeSeriesClassifier("lstm", epochs=2, prefix_augmentation=0.7).fit(X, y)
    p = est.predict_proba(X[:3], lengths=np.array([1, 16, 32]))
    assert np.allclose(p[2], est.predict_proba(X[2:3])[0], atol=1e-6)
    with pytest.raises(ValueError, match="lengths"):
        est.predict_proba(X[:2], lengths=np.array([0, 40]))
    with pytest.raises(ValueError, match=r"lengths must be \(2,\) whole numbers"):
        est.predict_proba(X[:2], lengths=np.array([1.5, 16.7]))  # not cut to 1 and 16
    assert np.array_equal(
        est.predict_proba(X[:2], lengths=np.array([16.0, 32.0])),
        est.predict_proba(X[:2], lengths=np.array([16, 32])),
    )


def test_cross_validation_and_devices() -> None:
    X, y = separable()
    scores = cross_val_score(TimeSeriesClassifier("cnn", epochs=1), X, y, cv=2)
    assert scores.shape == (2,)
    assert resolve_device("cpu").type == "cpu"
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")


def test_l2_acts_on_the_dense_head_only(monkeypatch: pytest.MonkeyPatch) -> None:
    groups = []

    class RecordingAdam(torch.optim.Adam):
        def __init__(self, params, **kwargs) -> None:
            groups.extend(params)
            super().__init__(params, **kwargs)

    monkeypatch.setattr(torch.optim, "Adam", RecordingAdam)
    X, y = separable()
    est = TimeSeriesClassifier("cnn", params={"weight_decay": 0.05}, epochs=1).fit(X, y)
    decayed = {id(p) for g in groups if g["weight_decay"] == 0.05 for p in g["params"]}
    free = {id(p) for g in groups if g["weight_decay"] == 0.0 for p in g["params"]}
    assert decayed == {id(p) for p in est.model_.head.parameters()}
    assert free == {id(p) for p in est.model_.features.parameters()}


def test_unfitted_predict_and_score_raise_not_fitted() -> None:
    from sklearn.exceptions import NotFittedError

    X, y = separable()
    est = TimeSeriesClassifier("mlp", params={"n_layers": 1}, epochs=1)
    for call in (est.predict_proba, est.predict, lambda X: est.score(X, y)):
        with pytest.raises(NotFittedError):
            call(X)


def test_a_class_seen_once_is_trained_on_and_weighted() -> None:
    X, y = separable(n=30)
    y[y == 2] = 1
    y[-1] = 2  # one jam: held out, no model would learn it and its weight would be missing
    for seed in range(60):
        est = TimeSeriesClassifier(seed=seed)
        est.classes_ = np.unique(y)
        fit_idx, val_idx = est._split(y)
        assert len(X) - 1 in fit_idx and len(X) - 1 not in val_idx
        assert sorted([*fit_idx, *val_idx]) == list(range(len(X)))
    for kw in ({"treatment": "cw"}, {"class_weight": "balanced"}, {"treatment": "original"}):
        est = TimeSeriesClassifier("mlp", params={"n_layers": 1}, epochs=1, seed=39, **kw)
        assert est.fit(X, y).predict_proba(X).shape == (30, 3)
    with pytest.raises(ValueError, match=r"too few to hold out .*a class seen once"):
        TimeSeriesClassifier(val_fraction=0.5).fit(X[[0, 4, 5, -1]], np.array([0, 1, 1, 2]))


def test_every_class_keeps_a_series_to_fit_on() -> None:
    # a large validation share: stratification alone leaves the two jams wholly in validation
    y = np.array([0] * 10 + [1] * 10 + [2] * 2)
    for seed in range(20):
        est = TimeSeriesClassifier(val_fraction=0.85, seed=seed)
        est.classes_ = np.unique(y)
        fit_idx, val_idx = est._split(y)
        assert set(y[fit_idx]) == {0, 1, 2} and len(val_idx) == 19
        assert sorted([*fit_idx, *val_idx]) == list(range(len(y)))
    # too few to hold out the validation part and keep every class: refused, whatever the
    # treatment (a class seen only in validation was never learnt, its count weight missing)
    X, y = separable(n=6)
    y = np.array([0, 0, 1, 1, 2, 2])
    for treatment in ("original", "cw", "balanced"):
        est = TimeSeriesClassifier("mlp", epochs=1, val_fraction=0.6, treatment=treatment)
        with pytest.raises(ValueError, match=r"too few to hold out .* each of the 3 classes"):
            est.fit(X, y)


def test_smote_error_names_the_label_not_its_index() -> None:
    X, y = separable(n=30)
    y = np.where(y == 1, 0, y)
    y[np.flatnonzero(y == 2)[1:]] = 0  # labels {0, 2}: 'jammed' seen once (its index is 1)
    est = TimeSeriesClassifier("mlp", params={"n_layers": 1}, epochs=1, treatment="balanced")
    with pytest.raises(ValueError, match=r"grow class 'jammed'"):
        est.fit(X, y)
    with pytest.raises(ValueError, match=r"grow class 'j'"):
        est.fit(X, np.where(y == 2, "j", "m"))


def test_probabilities_sum_to_one_in_float64_and_targets_are_classes() -> None:
    X, y = separable()
    est = TimeSeriesClassifier("mlp", params={"n_layers": 1}, epochs=1).fit(X, y)
    proba = est.predict_proba(X)
    assert proba.dtype == np.float64 and np.abs(proba.sum(axis=1) - 1).max() < 1e-12
    with pytest.raises(ValueError, match="continuous"):
        est.fit(X, np.linspace(0, 1, len(X)))
    tags = est.__sklearn_tags__()
    assert tags.input_tags.three_d_array and not tags.input_tags.two_d_array


def test_a_failed_refit_leaves_it_unfitted_not_stale() -> None:
    from sklearn.exceptions import NotFittedError

    X, y = separable(n=30)
    est = TimeSeriesClassifier("mlp", params={"n_layers": 1}, epochs=1).fit(X, y)
    names = np.array(["p", "q", "r"])[y]
    names[np.flatnonzero(y == 2)[1:]] = "p"  # a single 'r': SMOTE cannot grow it
    with pytest.raises(ValueError, match="grow class 'r'"):
        est.set_params(treatment="balanced").fit(X, names)
    # the first fit's model must not answer under the second call's labels
    with pytest.raises(NotFittedError):
        est.predict(X)
    assert not hasattr(est, "classes_") and not hasattr(est, "history_")
