"""The streaming belief model: causal, O(1) online, equal to the batch path, cross-fitted."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from sklearn.model_selection import StratifiedKFold

from classifiers.stream_features import BLOCK, FilterBank, block_features, filter_bank
from classifiers.streaming import (
    INPUTS,
    TrainSettings,
    block_weights,
    cross_fit,
    episode_streams,
    train_model,
)

FAST = TrainSettings(epochs=2, hidden=8, batch=64)


@pytest.mark.parametrize(
    ("inputs", "kernels", "features"),
    [("ft", 0, "process"), ("ft+kin", 0, "process"), ("ft+kin", 24, "process"), ("ft", 0, "all")],
)
def test_streaming_equals_batch_at_every_block_bit_for_bit(
    small_dataset, inputs, kernels, features
):
    """Online, in any cut of the stream, the beliefs and the end verdict are the batch
    path's to the bit: of float32 or float64 samples, an odd length, and a stream shorter
    than one block; at the default width (torch picks its kernels by the batch's size)."""
    settings = replace(
        FAST, hidden=TrainSettings().hidden, kernels=kernels, features=features, end_iterations=20
    )
    model = train_model(small_dataset, inputs, settings)
    assert model.channels == INPUTS[inputs]
    assert (model.convolutions is None) == (kernels == 0)
    streams = episode_streams(small_dataset, model.channels)[:3]
    streams += [streams[0][: BLOCK - 3], streams[1][: 4 * BLOCK + 13]]
    for dtype in (np.float64, np.float32):
        streams = [s.astype(dtype) for s in streams]
        blocks, ends = model.beliefs(streams)
        scorer = model.scorer()
        rng = np.random.default_rng(0)
        for i, stream in enumerate(streams):
            assert blocks[i].shape == (len(stream) // BLOCK + 1, 3)
            assert np.allclose(blocks[i].sum(axis=1), 1.0)
            for cut in ("one", "block", "random"):
                scorer.reset()
                assert np.array_equal(scorer.proba, model.prior) and not scorer.ready
                seen = 0
                while seen < len(stream):  # chunks as an environment's strides give them
                    n = {"one": 1, "block": BLOCK, "random": int(rng.integers(1, 40))}[cut]
                    proba = scorer.update(stream[seen : seen + n])
                    seen = min(seen + n, len(stream))
                    assert np.array_equal(proba, blocks[i][seen // BLOCK]), (dtype, i, cut, seen)
                assert scorer.blocks == len(stream) // BLOCK
                assert np.array_equal(scorer.end(), ends[i]), (dtype, i, cut)
    c = len(model.channels)
    with pytest.raises(ValueError, match=rf"expected rows of shape \({c},\) or \(n, {c}\)"):
        model.scorer().update(np.zeros((3, c + 1)))


def test_beliefs_are_causal(small_dataset):
    model = train_model(small_dataset, "ft", FAST)
    stream = episode_streams([small_dataset[5]], model.channels)[0]
    changed = stream.copy()
    changed[4 * BLOCK :] += 50.0  # the future changes
    a, b = model.proba_blocks([stream, changed])
    assert np.allclose(a[:5], b[:5]) and not np.allclose(a[5:], b[5:])


def test_cross_fit_gives_out_of_fold_beliefs_for_every_episode(small_dataset):
    fitted = cross_fit(small_dataset, "ft", folds=3, settings=FAST)
    assert sorted(fitted.oof) == sorted(small_dataset.ids)
    e = small_dataset[0]
    in_sample = fitted.model.proba_blocks(episode_streams([e], fitted.model.channels))[0]
    assert fitted.oof[e.id].shape == in_sample.shape
    assert not np.allclose(fitted.oof[e.id][1:], in_sample[1:])  # another model's beliefs
    # out of fold: a held episode's beliefs are those of a model fitted on the other folds alone
    # (training is deterministic), so no held episode leaked into its fold's fitting set
    labels = [x.label for x in small_dataset]
    fit_idx, held_idx = next(StratifiedKFold(3, shuffle=True, random_state=0).split(labels, labels))
    fold_model = train_model([small_dataset[i] for i in fit_idx], "ft", FAST)
    held = [small_dataset[i] for i in held_idx]
    expected = fold_model.proba_blocks(episode_streams(held, fold_model.channels))
    for x, p in zip(held, expected, strict=True):
        np.testing.assert_array_equal(fitted.oof[x.id], p)
    with pytest.raises(ValueError, match="at least 5 episodes of each class"):
        cross_fit(small_dataset, "ft", folds=5, settings=FAST)
    with pytest.raises(ValueError, match="unknown inputs"):
        train_model(small_dataset, "all", FAST)


def test_training_is_deterministic_for_a_seed(small_dataset):
    streams = episode_streams(small_dataset, INPUTS["ft"])[:3]
    a = train_model(small_dataset, "ft", FAST).proba_blocks(streams)
    b = train_model(small_dataset, "ft", FAST).proba_blocks(streams)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_block_weights_favour_the_blocks_after_the_torque_rise():
    risen = [np.array([0, 0, 1, 1]), np.zeros(3)]
    after, never = block_weights(risen, 4.0)
    assert np.isclose(after.sum(), 1.0) and np.isclose(never.sum(), 1.0)  # each episode weighs 1
    assert np.allclose(after, [1, 1, 5, 5] / np.float64(12))
    assert np.allclose(never, 1 / 3)
    assert np.allclose(block_weights(risen, 0.0)[0], 0.25)  # uniform without the extra weight


def test_inputs_are_clipped(small_dataset):
    model = train_model(small_dataset, "ft", FAST)
    width = model.bank(0).width
    far = model.input_mean.max() + 1e6 * model.input_std.max()
    z = model.normalise(np.full((2, width), far))
    assert z.max() == np.float32(model.settings.clip)
    assert np.array_equal(model.normalise(np.full((2, width), -far)), -z)


def test_the_risen_column_is_the_latched_torque_rise(small_dataset):
    channels = INPUTS["ft+kin"]
    bank = FilterBank(channels, 0)
    outputs = filter_bank(
        [block_features(s) for s in episode_streams(small_dataset, channels)], channels
    )
    risen = [o[:, bank.column("risen")] for o in outputs]
    assert all(set(np.unique(r)) <= {0.0, 1.0} and np.all(np.diff(r) >= 0) for r in risen)
    assert any(r.max() == 1.0 for r in risen) and any(r[0] == 0.0 for r in risen)


def test_the_end_head_gives_the_verdict_on_the_complete_recording(small_dataset):
    model = train_model(small_dataset, "ft+kin", FAST)
    assert model.end_head is not None
    streams = episode_streams(small_dataset, model.channels)
    blocks, ends = model.beliefs(streams)
    assert ends.shape == (len(streams), 3) and np.allclose(ends.sum(axis=1), 1.0)
    assert all(
        np.array_equal(a, b) for a, b in zip(blocks, model.proba_blocks(streams), strict=True)
    )
    # what the end head fits: the bank outputs the network reads at each last block
    last = np.array([o[-1] for o in filter_bank(
        [block_features(s) for s in streams], model.channels)])  # fmt: skip
    assert np.allclose(ends, model.proba_end(last))
    assert not np.allclose(ends, np.array([b[-1] for b in blocks]))  # not the network's
    scorer = model.scorer()
    assert np.array_equal(scorer.end(), model.prior)  # no complete block yet
    for i in (0, 4, 20):  # online, in random chunks, it ends on the same verdict
        scorer.reset()
        rng, seen = np.random.default_rng(i), 0
        while seen < len(streams[i]):
            n = int(rng.integers(1, 40))
            scorer.update(streams[i][seen : seen + n])
            seen += n
        assert np.allclose(scorer.end(), ends[i])
    bare = train_model(small_dataset, "ft+kin", replace(FAST, end_iterations=0))
    assert bare.end_head is None and bare.scorer().end() is None
    assert bare.beliefs(streams[:2])[1] is None
    with pytest.raises(ValueError, match="no end head"):
        bare.proba_end(last[:2])


def test_the_end_head_needs_every_training_recording_to_hold_a_block(small_dataset):
    e = small_dataset[2]
    cut = slice(0, BLOCK - 1)
    short = replace(e, id="short", signals=e.signals[cut], time=e.time[cut],
                    phases=None if e.phases is None else e.phases[cut])  # fmt: skip
    episodes = [*small_dataset, short]
    with pytest.raises(ValueError, match="episode 'short' is shorter than one block"):
        train_model(episodes, "ft", FAST)
    assert train_model(episodes, "ft", replace(FAST, end_iterations=0)).end_head is None


def test_cross_fit_gives_out_of_fold_end_verdicts(small_dataset):
    fitted = cross_fit(small_dataset, "ft", folds=3, settings=FAST)
    assert sorted(fitted.oof_end) == sorted(small_dataset.ids)
    streams = episode_streams(small_dataset, fitted.model.channels)
    in_sample = fitted.model.beliefs(streams)[1]
    oof = np.array([fitted.oof_end[e.id] for e in small_dataset])
    assert oof.shape == in_sample.shape and not np.allclose(oof, in_sample)
    assert cross_fit(small_dataset, "ft", 3, replace(FAST, end_iterations=0)).oof_end == {}


def test_wrong_shapes_are_named(small_dataset):
    model = train_model(small_dataset, "ft+kin", replace(FAST, end_iterations=5))
    good = episode_streams([small_dataset[0]], model.channels)[0]
    with pytest.raises(ValueError, match=r"stream 1 has shape \(140, 6\): expected \(T, 8\), "
                                         r"the channels \['fx', .*'rotz'\]"):  # fmt: skip
        model.beliefs([good, good[:140, :6]])
    with pytest.raises(ValueError, match=r"expected the filter bank's outputs \(m, \d+\), got"):
        model.proba_end(np.zeros((2, 10)))
