"""The study's runs as the report reads them: names, labels and the paper's own figures.

A run is one entry of ``results.json`` (:mod:`classifiers.study`); the report's tables
(:mod:`classifiers.report_tables`), findings (:mod:`classifiers.report_findings`) and
figures (:mod:`classifiers.report_figures`) index and label runs with what is here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

Run = dict[str, Any]

MODEL_LABELS = {
    "mlp": "MLP",
    "cnn": "CNN",
    "lstm": "LSTM",
    "transformer": "Transformer",
    "vit": "ViT",
}
TREATMENT_LABELS = {
    "original": "Original",
    "cw": "Original + CW",
    "balanced": "Balanced",
    "synthetic": "Synthetic",
}
INPUT_LABELS = {"ft": "F/T (without rotation)", "ft+rot": "F/T + rotation"}

#: The paper's Table 2 (10-fold means): (model, inputs, treatment) -> (mounted Pr, jammed Re).
PAPER_TABLE2: dict[tuple[str, str, str], tuple[float, float]] = {
    (m, i, t): v
    for (m, i), row in {
        ("mlp", "ft"): [(0.79, 0.00), (0.86, 0.81), (0.85, 0.00), (0.87, 0.00)],
        ("cnn", "ft"): [(0.87, 0.25), (0.74, 0.20), (0.90, 0.25), (0.89, 0.42)],
        ("lstm", "ft"): [(0.71, 0.00), (0.63, 0.37), (0.70, 0.17), (0.76, 0.08)],
        ("transformer", "ft"): [(0.75, 0.00), (0.40, 0.34), (0.87, 0.42), (0.86, 0.75)],
        ("vit", "ft"): [(0.95, 0.00), (0.79, 0.02), (0.87, 0.33), (0.83, 0.17)],
        ("mlp", "ft+rot"): [(0.79, 0.00), (0.81, 0.57), (0.85, 0.00), (0.87, 0.00)],
        ("cnn", "ft+rot"): [(0.82, 0.00), (0.83, 0.48), (0.88, 0.17), (0.88, 0.17)],
        ("lstm", "ft+rot"): [(0.64, 0.00), (0.61, 0.42), (0.73, 0.17), (0.84, 0.42)],
        ("transformer", "ft+rot"): [(0.85, 0.00), (0.44, 0.36), (0.83, 0.75), (0.87, 0.00)],
        ("vit", "ft+rot"): [(0.93, 0.00), (0.84, 0.01), (0.89, 0.92), (0.82, 0.25)],
    }.items()
    for t, v in zip(TREATMENT_LABELS, row, strict=True)
}


def run_key(run: Run) -> str:
    """``model-treatment-inputs``: a run's name in the report, its figures and ``models/``."""
    return f"{run['model']}-{run['treatment']}-{run['inputs']}"


def _ordered(values: Sequence[str], order: Sequence[str]) -> list[str]:
    known = [v for v in order if v in values]
    return known + sorted(v for v in set(values) if v not in order)


def run_axes(runs: list[Run]) -> tuple[list[str], list[str], list[str]]:
    """The (inputs, models, treatments) of the runs, each in the paper's order, then unknown ones."""
    return (
        _ordered([r["inputs"] for r in runs], list(INPUT_LABELS)),
        _ordered([r["model"] for r in runs], list(MODEL_LABELS)),
        _ordered([r["treatment"] for r in runs], list(TREATMENT_LABELS)),
    )


def index_runs(runs: list[Run]) -> dict[tuple[str, str, str], Run]:
    """The runs by (model, inputs, treatment)."""
    return {(r["model"], r["inputs"], r["treatment"]): r for r in runs}
