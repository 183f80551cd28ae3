"""Task metrics against counts worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from classifiers.metrics import SCALAR_METRICS, confusion, task_metrics
from collar_gym.costs import TaskCosts

# true: 5 mounted, 2 not mounted, 3 jammed
Y_TRUE = [0, 0, 0, 0, 1, 1, 2, 2, 2, 0]
Y_PRED = [0, 0, 1, 2, 0, 1, 0, 2, 2, 0]


def test_confusion_rows_are_true_classes():
    assert confusion(Y_TRUE, Y_PRED).tolist() == [[3, 1, 1], [1, 1, 0], [1, 0, 2]]


def test_task_metrics_by_hand():
    m = task_metrics(Y_TRUE, Y_PRED)
    assert m["mounted_precision"] == pytest.approx(3 / 5)  # 3 of 5 "mounted" verdicts right
    assert m["jammed_recall"] == pytest.approx(2 / 3)  # 2 of 3 jams caught
    assert m["precision_not_mounted"] == pytest.approx(1 / 2)
    assert m["precision_jammed"] == pytest.approx(2 / 3)
    assert m["recall_mounted"] == pytest.approx(3 / 5)
    assert m["recall_not_mounted"] == pytest.approx(1 / 2)
    assert m["accuracy"] == pytest.approx(6 / 10)
    assert m["balanced_accuracy"] == pytest.approx((3 / 5 + 1 / 2 + 2 / 3) / 3)
    # default costs: one false alarm 2, one "jammed" on mounted 2, a failed mount passed 5,
    # a jam passed 10 -> 19 over 10 verdicts
    assert m["expected_cost"] == pytest.approx(1.9)
    assert m["confusion"] == [[3, 1, 1], [1, 1, 0], [1, 0, 2]]
    assert set(SCALAR_METRICS) <= set(m)


def test_custom_costs_are_used():
    costs = TaskCosts(matrix=np.ones((3, 3)) - np.eye(3))
    assert task_metrics(Y_TRUE, Y_PRED, costs)["expected_cost"] == pytest.approx(4 / 10)


def test_never_predicted_class_has_zero_precision():
    m = task_metrics([0, 0, 2, 1], [1, 1, 1, 1])
    assert m["mounted_precision"] == 0.0
    assert m["precision_jammed"] == 0.0
    assert m["jammed_recall"] == 0.0
    assert m["precision_not_mounted"] == pytest.approx(1 / 4)


def test_absent_class_left_out_of_balanced_accuracy():
    m = task_metrics([0, 0, 1, 1], [0, 1, 1, 1])
    assert m["recall_jammed"] == 0.0
    assert m["balanced_accuracy"] == pytest.approx((1 / 2 + 1) / 2)


@pytest.mark.parametrize(
    ("y_true", "y_pred", "match"),
    [
        ([0, 1], [0], "2 true labels but 1 predictions"),
        ([0, 3], [0, 0], "outside 0..2"),
        ([0, 1.7], [0, 1], r"true labels must be class indices 0..2, got \[0.0, 1.7\]"),
        ([0, 1], ["mounted", "jammed"], "predictions must be class indices"),
    ],
)
def test_bad_input_is_refused(y_true, y_pred, match):
    with pytest.raises(ValueError, match=match):
        task_metrics(y_true, y_pred)


def test_integral_floats_are_indices():
    assert (
        confusion(np.array(Y_TRUE, dtype=float), Y_PRED).tolist()
        == confusion(Y_TRUE, Y_PRED).tolist()
    )


def test_a_column_of_labels_scores_as_a_flat_one():
    """Every metric, the cost included, from the same verdict pairs whatever the shape."""
    column = task_metrics(np.array(Y_TRUE)[:, None], Y_PRED)
    assert column == task_metrics(Y_TRUE, Y_PRED)
    assert column["expected_cost"] == pytest.approx(1.9)
