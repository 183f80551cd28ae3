"""Calibrated probabilities for cost-based decisions: temperature scaling and better.

A classifier's probabilities are usually over-confident; decisions that weigh them
against a cost matrix need them calibrated. :func:`fit_temperature` finds the single
temperature ``T`` that minimises the negative log-likelihood of validation labels under
``softmax(log p / T)`` (Guo et al., 2017: it keeps the top class, so accuracy does not
move). A classifier trained with class weights or resampling is also biased towards the
rare classes (its probabilities follow balanced priors, not the line's), which a
temperature cannot undo: :func:`fit_bias_corrected` adds one logit offset per class,
``softmax(log p / T + b)`` (bias-corrected temperature scaling, Alexandari et al., 2020),
and is what :func:`calibrate` applies. :func:`expected_calibration_error` measures
reliability: the weighted mean gap between the top-class confidence and the accuracy in
equal-width confidence bins.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import minimize, minimize_scalar

from agents.common.belief import apply_temperature
from agents.traces import BeliefTrace


def negative_log_likelihood(
    proba: np.ndarray, labels: np.ndarray, weights: np.ndarray | None = None
) -> float:
    """Mean (weighted) negative log-likelihood of ``labels`` under (N, K) ``proba``."""
    p = np.clip(proba[np.arange(len(labels)), labels], 1e-12, 1.0)
    return float(np.average(-np.log(p), weights=weights))


def fit_temperature(
    proba: np.ndarray, labels: np.ndarray, weights: np.ndarray | None = None
) -> float:
    """The temperature minimising the validation NLL (searched over 0.05 to 20).

    :param proba: (N, K) uncalibrated probabilities.
    :param labels: (N,) true class indices.
    :param weights: optional (N,) sample weights.
    """
    proba, labels = np.asarray(proba, dtype=np.float64), np.asarray(labels, dtype=np.int64)
    if len(proba) == 0:
        raise ValueError("cannot fit a temperature without validation probabilities")
    result = minimize_scalar(
        lambda log_t: negative_log_likelihood(
            apply_temperature(proba, np.exp(log_t)), labels, weights
        ),
        bounds=(np.log(0.05), np.log(20.0)),
        method="bounded",
    )
    return float(np.exp(result.x))


def fit_bias_corrected(
    proba: np.ndarray, labels: np.ndarray, weights: np.ndarray | None = None
) -> tuple[float, np.ndarray]:
    """Temperature and per-class logit offsets minimising the validation NLL.

    :param proba: (N, K) uncalibrated probabilities.
    :param labels: (N,) true class indices.
    :param weights: optional (N,) sample weights.
    :return: (T, b) with ``b[0] = 0`` (offsets are relative to the first class).
    """
    proba, labels = np.asarray(proba, dtype=np.float64), np.asarray(labels, dtype=np.int64)
    k = proba.shape[1]
    start = np.concatenate([[np.log(fit_temperature(proba, labels, weights))], np.zeros(k - 1)])

    def nll(x: np.ndarray) -> float:
        bias = np.concatenate([[0.0], x[1:]])
        return negative_log_likelihood(
            apply_temperature(proba, np.exp(x[0]), bias), labels, weights
        )

    bounds = [(np.log(0.05), np.log(20.0))] + [(-10.0, 10.0)] * (k - 1)
    result = minimize(nll, start, method="L-BFGS-B", bounds=bounds)
    x = result.x if result.fun <= nll(start) else start
    return float(np.exp(x[0])), np.concatenate([[0.0], x[1:]])


def expected_calibration_error(
    proba: np.ndarray, labels: np.ndarray, n_bins: int = 10, weights: np.ndarray | None = None
) -> float:
    """ECE: sum over confidence bins of (bin weight) × |accuracy − mean confidence|.

    :param proba: (N, K) probabilities.
    :param labels: (N,) true class indices.
    :param n_bins: equal-width bins over [0, 1] of the top-class probability.
    :param weights: optional (N,) sample weights.
    :raises ValueError: without a probability of positive weight (the mean is 0 / 0).
    """
    proba, labels = np.asarray(proba, dtype=np.float64), np.asarray(labels, dtype=np.int64)
    w = np.ones(len(labels)) if weights is None else np.asarray(weights, dtype=np.float64)
    if not w.sum() > 0:
        raise ValueError(
            f"the calibration error needs probabilities of positive total weight, got "
            f"{len(labels)} of total weight {w.sum():g}"
        )
    confidence = proba.max(axis=1)
    correct = (proba.argmax(axis=1) == labels).astype(np.float64)
    bins = np.minimum((confidence * n_bins).astype(int), n_bins - 1)
    ece = 0.0
    for b in range(n_bins):
        m = bins == b
        if m.any():
            wb = w[m].sum()
            ece += wb * abs(
                np.average(correct[m], weights=w[m]) - np.average(confidence[m], weights=w[m])
            )
    return float(ece / w.sum())


def trace_points(traces: Sequence[BeliefTrace]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The steps of the traces where the belief rests on evidence, as (proba, labels, weights).

    Each episode weighs 1 in all, however many steps it has; steps before the scorer is
    ready (the training priors, the same for every episode) carry no information to calibrate.
    """
    parts = []
    for t in traces:
        keep = np.ones(len(t.proba), bool) if t.ready is None else np.asarray(t.ready, bool)
        if keep.any():
            parts.append(
                (t.proba[keep], np.full(keep.sum(), t.label), np.full(keep.sum(), 1.0 / keep.sum()))
            )
    if not parts:
        raise ValueError("no validation step where the classifier's belief rests on evidence")
    proba, labels, weights = (np.concatenate(p) for p in zip(*parts, strict=True))
    return proba, labels, weights


def calibrate(traces: Sequence[BeliefTrace]) -> dict:
    """Fit bias-corrected temperature scaling on validation traces and report reliability.

    :return: ``method``, ``temperature``, ``bias`` (list), ``ece_before``,
        ``ece_temperature_only`` (plain temperature scaling, for comparison), ``ece_after``,
        ``nll_before``, ``nll_after``, ``n_points``.
    """
    proba, labels, weights = trace_points(traces)
    temperature_only = apply_temperature(proba, fit_temperature(proba, labels, weights))
    temperature, bias = fit_bias_corrected(proba, labels, weights)
    scaled = apply_temperature(proba, temperature, bias)
    return {
        "method": "bias-corrected temperature scaling",
        "temperature": temperature,
        "bias": bias.tolist(),
        "ece_before": expected_calibration_error(proba, labels, weights=weights),
        "ece_temperature_only": expected_calibration_error(
            temperature_only, labels, weights=weights
        ),
        "ece_after": expected_calibration_error(scaled, labels, weights=weights),
        "nll_before": negative_log_likelihood(proba, labels, weights),
        "nll_after": negative_log_likelihood(scaled, labels, weights),
        "n_points": int(len(labels)),
    }
