"""Artifacts: saved with their pre-processing, reloaded identically, refusing mismatched data."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from classifiers.artifacts import Artifact, class_priors, training_period
from classifiers.estimator import TimeSeriesClassifier
from collar_gym.data import CLASSES, SAMPLE_PERIOD, DataError, Dataset
from collar_gym.preprocessing.pipeline import Pipeline
from tests.support.artifacts import small_artifact

torch.set_num_threads(1)


@pytest.mark.parametrize("model", ["cnn", "lstm", "vit"])
def test_reloaded_artifact_predicts_identically(tmp_path: Path, model: str) -> None:
    art, data = small_artifact(model)
    before = art.predict_proba(data)
    art.save(tmp_path / "a")
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == [
        "artifact.json",
        "model.pt",
        "pipeline.json",
    ]
    again = Artifact.load(tmp_path / "a")
    assert np.array_equal(again.predict_proba(data), before)
    assert again.channels == ("fx", "fy", "fz", "mx", "my", "mz", "rotz")
    assert again.period == SAMPLE_PERIOD and again.class_names == CLASSES
    assert again.n_params == art.n_params and again.model_name == model
    assert again.meta == {"source": "test"}
    assert np.allclose(again.priors, [20 / 40, 12 / 40, 8 / 40])
    assert again.classifier.get_params()["prefix_augmentation"] == 0.5


def test_predictions_are_per_class_name_and_accept_one_episode() -> None:
    art, data = small_artifact("mlp", epochs=1)
    proba = art.predict_proba(data)
    assert proba.shape == (len(data), 3) and np.allclose(proba.sum(axis=1), 1)
    assert np.allclose(
        art.predict_proba(data[0]), proba[:1], atol=1e-6
    )  # batch size changes rounding only
    assert np.array_equal(art.predict(data), proba.argmax(axis=1))


def test_other_channels_are_refused_by_name() -> None:
    art, data = small_artifact("mlp", epochs=1)
    ft_only = data.select_channels("ft")
    with pytest.raises(ValueError, match=r"episode e000: channels \['rotz'\] missing"):
        art.predict_proba(ft_only)


def test_other_period_is_refused() -> None:
    art, data = small_artifact("mlp", epochs=1)
    e = data[0]
    fast = replace(e, time=e.time * (10 / 12), period=0.010)
    with pytest.raises(ValueError, match="nominal sample period 10 ms.*every 12 ms"):
        art.predict_proba([fast])
    mislabelled = replace(e, time=e.time * (10 / 12))  # says 12 ms, sampled at 10 ms
    with pytest.raises(ValueError, match="measured sample period 10 ms"):
        art.predict_proba([mislabelled])


def test_training_takes_one_period_within_the_scoring_tolerance() -> None:
    _, data = small_artifact("mlp", epochs=1)
    noisy = Dataset([replace(e, period=e.period * (1 + 1e-9 * i)) for i, e in enumerate(data)])
    assert training_period(noisy) == pytest.approx(SAMPLE_PERIOD, rel=1e-6)
    mixed = Dataset([replace(e, period=0.010) if i == 3 else e for i, e in enumerate(data)])
    with pytest.raises(ValueError, match=r"sample periods \[10.0\] ms beside the median 12 ms"):
        training_period(mixed)


def test_bad_folders_are_data_errors(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="not a saved classifier artifact"):
        Artifact.load(tmp_path)
    art, _ = small_artifact("mlp", epochs=1)
    art.save(tmp_path / "a")
    (tmp_path / "a" / "model.pt").unlink()
    with pytest.raises(DataError, match="model.pt: missing"):
        Artifact.load(tmp_path / "a")


def test_artifact_needs_matching_parts() -> None:
    art, data = small_artifact("mlp", epochs=1)
    other = Pipeline(channels="ft", length=96, segments=16, clean=False).fit(data)
    with pytest.raises(ValueError, match=r"pipeline gives inputs of shape \(16, 6\)"):
        Artifact(art.classifier, other, SAMPLE_PERIOD)
    with pytest.raises(ValueError, match="not fitted"):
        Artifact(TimeSeriesClassifier(), art.pipeline, SAMPLE_PERIOD)


def test_class_priors_count_every_class_even_absent_ones():
    np.testing.assert_allclose(class_priors(np.array([0, 0, 2])), [2 / 3, 0, 1 / 3])
    with pytest.raises(ValueError, match="no labels"):
        class_priors(np.array([], dtype=np.int64))
