"""A class with a single episode is named, by its name, wherever it stops the work."""

from __future__ import annotations

import numpy as np
import pytest

from classifiers.treatments import apply_treatment
from collar_gym.data import Dataset
from tests.conftest import make_episode


def one_jam() -> Dataset:
    outcomes = ["mounted"] * 10 + ["not_mounted"] * 5 + ["jammed"]
    return Dataset([make_episode(f"x{i}", o, 50, seed=i) for i, o in enumerate(outcomes)])


def test_the_split_names_the_class_with_one_episode():
    with pytest.raises(ValueError, match=r"single episode of class 'jammed'") as caught:
        one_jam().train_test_split()
    assert "[2]" not in str(caught.value)


def test_smote_names_the_class_with_one_sample():
    ds = one_jam()
    with pytest.raises(ValueError, match=r"SMOTE cannot grow class 'jammed'") as caught:
        apply_treatment("balanced", np.zeros((len(ds), 5, 2)), ds.labels)
    assert "[2]" not in str(caught.value)
