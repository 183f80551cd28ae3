"""CollarScrew-v0's replay frames: the signals seen so far, the decision marked."""

from __future__ import annotations

import numpy as np

from collar_gym.envs.collar_screw import CollarScrewEnv


def test_replay_frame_grows_and_marks_the_decision(small_dataset):
    env = CollarScrewEnv(dataset=small_dataset, render_mode="rgb_array", stride=20)
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (480, 640, 3)
    for _ in range(3):
        env.step(0)
    later = env.render()
    assert not np.array_equal(first, later)
    env.step(3)
    decided = env.render()
    # the verdict adds a dashed line and a longer title: more dark pixels than before
    assert (decided.sum(axis=2) < 200).sum() > (later.sum(axis=2) < 200).sum()


def test_render_without_mode_warns_and_returns_none(small_dataset, recwarn):
    env = CollarScrewEnv(dataset=small_dataset)
    env.reset(seed=0)
    assert env.render() is None
    assert "render_mode" in str(recwarn.pop(UserWarning).message)
