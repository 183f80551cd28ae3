"""``TaskCosts`` and ``LineCosts`` refuse what is not a cost, naming the field."""

from __future__ import annotations

import copy
import pickle
import re

import numpy as np
import pytest

from collar_gym.costs import DEFAULT_COSTS, DEFAULT_LINE_COSTS, LineCosts, TaskCosts


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"time_cost": True}, "TaskCosts.time_cost must be finite and non-negative (a number, "
                              "not a bool), got True"),
        ({"damage_cost": "0.1"}, "TaskCosts.damage_cost must be finite and non-negative (a "
                                 "number, not a bool), got '0.1'"),
        ({"time_cost": [0.1]}, "TaskCosts.time_cost must be finite"),
        ({"matrix": "abc"}, "TaskCosts.matrix must be a 3x3 array of numbers, got 'abc'"),
        ({"matrix": [["a"] * 3] * 3}, "TaskCosts.matrix must be a 3x3 array of numbers"),
    ],
)  # fmt: skip
def test_task_costs_refuse_what_is_not_a_number(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        TaskCosts(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"collar_cost": "a"}, "LineCosts.collar_cost must be finite and non-negative (a "
                               "number, not a bool), got 'a'"),
        ({"max_aborts": True}, "LineCosts.max_aborts must be finite and non-negative (a "
                               "number, not a bool), got True"),
        ({"time_cost": np.bool_(False)}, "LineCosts.time_cost must be finite"),
        ({"backoff_cost": None}, "LineCosts.backoff_cost must be finite"),
        ({"damage_cost": float("nan")}, "LineCosts.damage_cost must be finite"),
        ({"max_aborts": 0}, "LineCosts.max_aborts must be a positive integer, got 0"),
        ({"max_aborts": 2.5}, "LineCosts.max_aborts must be a positive integer, got 2.5"),
    ],
)  # fmt: skip
def test_line_costs_refuse_what_is_not_a_number(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        LineCosts(**kwargs)


def test_numbers_are_stored_as_floats_and_max_aborts_as_an_int():
    costs = LineCosts(collar_cost=np.float32(0.25), max_aborts=4.0, time_cost=0)
    assert costs.collar_cost == 0.25 and type(costs.collar_cost) is float
    assert costs.max_aborts == 4 and type(costs.max_aborts) is int
    assert type(costs.time_cost) is float
    assert TaskCosts(time_cost=np.int64(1)).time_cost == 1.0
    assert LineCosts() == DEFAULT_LINE_COSTS


def test_task_costs_are_frozen_matrix_included():
    given = DEFAULT_LINE_COSTS.single_attempt_matrix()
    costs = TaskCosts(matrix=given)
    given[2, 0] = 0.0  # the caller's array is copied, not kept
    assert costs.matrix[2, 0] == 10.0
    for frozen in (costs, DEFAULT_COSTS, copy.deepcopy(costs), pickle.loads(pickle.dumps(costs))):
        with pytest.raises(ValueError, match="read-only"):
            frozen.matrix[0, 1] = 0.0
    assert DEFAULT_COSTS.matrix[0, 1] == 2.0


def test_task_costs_compare_and_hash_by_value():
    assert TaskCosts() == DEFAULT_COSTS and hash(TaskCosts()) == hash(DEFAULT_COSTS)
    assert TaskCosts(time_cost=0.01) != DEFAULT_COSTS
    assert TaskCosts(matrix=np.ones((3, 3))) != DEFAULT_COSTS
    assert TaskCosts() != DEFAULT_LINE_COSTS
    assert len({TaskCosts(), DEFAULT_COSTS, TaskCosts(damage_cost=0)}) == 2


def test_expected_cost_refuses_labels_and_verdicts_of_two_shapes():
    costs = TaskCosts()
    y = np.array([0, 2, 1])
    assert costs.expected_cost(y, y) == pytest.approx(np.mean(np.diag(costs.matrix)[y]))
    with pytest.raises(ValueError, match=r"one shape, got \(3, 1\) and \(3,\)"):
        costs.expected_cost(y[:, None], y)  # it broadcast to 9 pairs
