"""Train-and-score of one configuration, and its stratified k-fold cross-validation.

Everything that learns from data learns from the training part it is given, and only
from it: the pre-processing (outlier cleaning, normalisation) is fitted on it, and the
estimator trains on it, applying the imbalance treatment inside ``fit`` to what it does not
hold out for early stopping; the held-out part is only transformed and predicted.
Cross-validation repeats this per fold, so SMOTE never sees a validation sample, and the
study repeats it once more on the whole training part against the test part.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from classifiers.estimator import TimeSeriesClassifier
from classifiers.metrics import SCALAR_METRICS, task_metrics
from collar_gym.data import SPLIT_SEED, Dataset
from collar_gym.preprocessing import Pipeline

#: Called after each fold with (fold index, that fold's metrics); may raise to stop early.
FoldCallback = Callable[[int, dict[str, Any]], None]


@dataclass(frozen=True)
class RunSpec:
    """One configuration to train: model, treatment, inputs and training settings.

    :param model: a model name of :data:`classifiers.models.MODELS`.
    :param treatment: ``original``, ``cw``, ``balanced`` or ``synthetic``.
    :param inputs: the channel group fed to the model (``ft`` or ``ft+rot``).
    :param params: the model's hyperparameters (Table 1), ``weight_decay`` included.
    :param epochs: the most training epochs; None keeps the estimator's default.
    :param preprocessing: keyword arguments of :class:`~collar_gym.preprocessing.Pipeline`
        besides ``channels`` (e.g. ``{"segments": 50}`` for the PAA length); the rest keep
        the pipeline's defaults.
    :param seed: seed of the estimator (weights, early-stopping split, SMOTE, shuffling).
    :param device: where the estimator trains (``auto``, ``cpu``, ``cuda``, ``cuda:1``...);
        not part of the configuration: the same one trains on any device.
    """

    model: str
    treatment: str
    inputs: str
    params: dict[str, Any] = field(default_factory=dict)
    epochs: int | None = None
    preprocessing: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    device: str = "auto"

    def pipeline(self) -> Pipeline:
        """A fresh, unfitted pre-processing pipeline for this configuration."""
        return Pipeline(channels=self.inputs, **self.preprocessing)

    def estimator(
        self, estimator_cls: type[TimeSeriesClassifier] = TimeSeriesClassifier
    ) -> TimeSeriesClassifier:
        """A fresh, unfitted estimator for this configuration (it applies the treatment)."""
        kwargs: dict[str, Any] = {
            "model": self.model, "params": dict(self.params), "treatment": self.treatment, "seed": self.seed,
            "device": self.device,
        }  # fmt: skip
        if self.epochs is not None:
            kwargs["epochs"] = self.epochs
        return estimator_cls(**kwargs)


@dataclass
class Scored:
    """What training on one part and scoring on another gave.

    :param metrics: :func:`~classifiers.metrics.task_metrics` on the scored part.
    :param train_seconds: wall time of ``estimator.fit`` alone (training, with the
        treatment's resampling it holds; no pre-processing or scoring), the "pure training
        time" of the overhead benchmark.
    :param train_labels: the labels of the training episodes given to the estimator (those
        outlier cleaning kept).
    :param estimator: the fitted estimator.
    :param pipeline: the fitted pre-processing.
    """

    metrics: dict[str, Any]
    train_seconds: float
    train_labels: np.ndarray
    estimator: TimeSeriesClassifier
    pipeline: Pipeline

    @property
    def n_train(self) -> int:
        """Training episodes given to the estimator (after outlier cleaning)."""
        return len(self.train_labels)


def train_and_score(
    train: Dataset,
    evaluate: Dataset,
    spec: RunSpec,
    estimator_cls: type[TimeSeriesClassifier] = TimeSeriesClassifier,
) -> Scored:
    """Fit pre-processing, treatment and estimator on ``train``; score on ``evaluate``.

    :param train: the episodes to learn from (a training fold or the whole training part).
    :param evaluate: the held-out episodes (a validation fold or the test part).
    :param spec: the configuration.
    :param estimator_cls: the estimator class (a subclass may instrument ``fit``).
    """
    if not len(train) or not len(evaluate):
        raise ValueError(
            f"need episodes to train and to score on, got {len(train)} and {len(evaluate)}"
        )
    pipeline = spec.pipeline()
    x, y = pipeline.fit_select(train)  # outlier cleaning may leave some training episodes out
    estimator = spec.estimator(estimator_cls)
    start = time.perf_counter()
    estimator.fit(x, y)
    train_seconds = time.perf_counter() - start
    predicted = estimator.predict(pipeline.transform(evaluate))
    return Scored(task_metrics(evaluate.labels, predicted), train_seconds, y, estimator, pipeline)


@dataclass
class CVResult:
    """Per-fold results of one cross-validation.

    :param folds: each fold's metrics, in fold order.
    :param train_seconds: each fold's pure training time.
    :param wall_seconds: wall time of the whole cross-validation.
    :param n_train: training episodes of each fold, before outlier cleaning and the
        treatment (:attr:`Scored.n_train` counts those cleaning kept).
    :param n_val: validation samples of each fold.
    """

    folds: list[dict[str, Any]]
    train_seconds: list[float]
    wall_seconds: float
    n_train: list[int]
    n_val: list[int]

    def scores(self, metric: str) -> list[float]:
        """One metric's value on every fold."""
        return [float(f[metric]) for f in self.folds]

    def per_fold(self) -> dict[str, list]:
        """Every metric (scalars and the confusion matrix) as a list over folds."""
        return {m: [f[m] for f in self.folds] for m in (*SCALAR_METRICS, "confusion")}


def cross_validate(
    train: Dataset,
    spec: RunSpec,
    k: int = 10,
    fold_seed: int = SPLIT_SEED,
    on_fold: FoldCallback | None = None,
    estimator_cls: type[TimeSeriesClassifier] = TimeSeriesClassifier,
) -> CVResult:
    """Stratified k-fold cross-validation of one configuration on the training part.

    The folds depend on the episodes and ``fold_seed`` only, never on the configuration,
    so every configuration of a study is scored on the same folds and paired tests apply.

    :param train: the training part (the test part never enters).
    :param spec: the configuration.
    :param k: number of folds; each class needs at least k episodes.
    :param fold_seed: seed of the fold assignment.
    :param on_fold: called after each fold (the search reports and prunes there).
    :param estimator_cls: the estimator class.
    :raises ValueError: when a class has fewer than ``k`` episodes.
    """
    counts = train.class_counts()
    present = {c: n for c, n in counts.items() if n}
    if k < 2 or min(present.values(), default=0) < k:
        raise ValueError(
            f"{k}-fold cross-validation needs k >= 2 and at least k episodes per class, got {counts}"
        )
    start = time.perf_counter()
    result = CVResult([], [], 0.0, [], [])
    for i, (fit_idx, val_idx) in enumerate(train.kfold(k, fold_seed)):
        scored = train_and_score(train.subset(fit_idx), train.subset(val_idx), spec, estimator_cls)
        result.folds.append(scored.metrics)
        result.train_seconds.append(scored.train_seconds)
        result.n_train.append(len(fit_idx))
        result.n_val.append(len(val_idx))
        if on_fold is not None:
            on_fold(i, scored.metrics)
    result.wall_seconds = time.perf_counter() - start
    return result
