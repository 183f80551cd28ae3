"""The learnable dataset the study's tests use (tests/support/learnable.py) is what it says."""

from __future__ import annotations

import numpy as np

from tests.support.learnable import learnable_dataset


def test_learnable_dataset_is_what_it_says():
    ds = learnable_dataset()
    assert ds.class_counts() == {"mounted": 24, "not_mounted": 10, "jammed": 6}
    jammed = [e for e in ds if e.outcome == "jammed"]
    mounted = [e for e in ds if e.outcome == "mounted"]
    assert np.mean([e.channel("mz")[-20:].mean() for e in jammed]) > np.mean(
        [e.channel("mz")[-20:].mean() for e in mounted]
    )
