"""Random causal convolutions: a causal MiniRocket over the block means, O(1) per block."""

from __future__ import annotations

import numpy as np
import pytest

from classifiers import random_convolutions
from classifiers.random_convolutions import (
    BIAS_LEVELS,
    KERNEL_LENGTH,
    KERNEL_WEIGHTS,
    PPV_TAU,
    ConvolutionState,
    RandomConvolutions,
    side_by_side,
)
from classifiers.stream_features import FilterBank, block_features, filter_bank, relative_means
from classifiers.streaming import INPUTS, episode_streams


def _relative(n_streams: int = 3, c: int = 4, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for n in rng.integers(5, 60, n_streams):
        walk = np.cumsum(rng.normal(size=(int(n), c)), axis=0)
        out.append(walk - walk[:1])
    return out


def test_kernels_are_minirockets():
    assert KERNEL_WEIGHTS.shape == (84, KERNEL_LENGTH)
    assert np.all(KERNEL_WEIGHTS.sum(axis=1) == 0.0)  # a constant input responds 0
    assert len({tuple(row) for row in KERNEL_WEIGHTS}) == 84


def test_responses_are_the_causal_convolution_padded_with_the_first_block():
    relative = _relative()
    conv = RandomConvolutions.from_streams(relative, 30, seed=1)
    state = ConvolutionState(conv, len(relative))
    got = side_by_side(state.respond, relative, conv.n_kernels)
    for x, out in zip(relative, got, strict=True):
        z = (x - conv.center) / conv.scale
        for j in range(conv.n_kernels):
            s = z @ conv.mixing[:, j]
            d = int(conv.dilations[j])
            padded = np.concatenate([np.full((KERNEL_LENGTH - 1) * d, s[0]), s])
            ref = [padded[k : k + (KERNEL_LENGTH - 1) * d + 1 : d] @ conv.weights[j]
                   for k in range(len(s))]  # fmt: skip
            assert np.allclose(out[:, j], ref)


def test_side_by_side_equals_one_stream_at_a_time_bit_for_bit():
    relative = _relative(4)
    conv = RandomConvolutions.from_streams(relative, 40, seed=2)
    together = side_by_side(ConvolutionState(conv, 4).push, relative, conv.n_kernels)
    for x, t in zip(relative, together, strict=True):
        state = ConvolutionState(conv, 1)
        alone = np.vstack([state.push(row[None], np.array([0])) for row in x])
        assert np.array_equal(alone, t)
        assert np.all((t >= 0.0) & (t <= 1.0))
    state.reset()  # a reset stream starts again from its first block
    again = np.vstack([state.push(row[None], np.array([0])) for row in relative[-1]])
    assert np.array_equal(again, together[-1])


def test_ppv_is_the_exponential_share_of_responses_above_the_bias():
    relative = _relative(1)
    conv = RandomConvolutions.from_streams(relative, 10, seed=3)
    responses = side_by_side(ConvolutionState(conv, 1).respond, relative, 10)[0]
    ppv = side_by_side(ConvolutionState(conv, 1).push, relative, 10)[0]
    positive = (responses > conv.biases).astype(float)
    expected = positive[0].copy()
    assert np.array_equal(ppv[0], expected)
    for k in range(1, len(positive)):
        expected = expected + (positive[k] - expected) / PPV_TAU
    assert np.allclose(ppv[-1], expected)


def test_later_blocks_do_not_change_earlier_outputs():
    x = _relative(1)[0]
    conv = RandomConvolutions.from_streams([x], 20, seed=4)
    changed = x.copy()
    changed[10:] += 5.0
    a = side_by_side(ConvolutionState(conv, 1).push, [x], 20)[0]
    b = side_by_side(ConvolutionState(conv, 1).push, [changed], 20)[0]
    assert np.array_equal(a[:10], b[:10]) and not np.array_equal(a[10:], b[10:])


def test_fit_is_seeded_read_only_and_puts_biases_inside_the_responses():
    relative = _relative()
    a = RandomConvolutions.from_streams(relative, 25, seed=5)
    b = RandomConvolutions.from_streams(relative, 25, seed=5)
    c = RandomConvolutions.from_streams(relative, 25, seed=6)
    assert all(np.array_equal(getattr(a, k), getattr(b, k)) for k in vars(a))
    assert not np.array_equal(a.biases, c.biases)
    assert set(np.unique(a.mixing)) <= {0.0, 1.0} and np.all(a.mixing.sum(axis=0) >= 1)
    with pytest.raises(ValueError):
        a.biases[0] = 1.0
    responses = np.concatenate(side_by_side(ConvolutionState(a, 3).respond, relative, 25))
    share = (responses > a.biases).mean(axis=0)  # the share above each bias: 1 - its level
    assert np.all((share >= 1 - BIAS_LEVELS[1] - 0.02) & (share <= 1 - BIAS_LEVELS[0] + 0.02))
    with pytest.raises(ValueError, match="at least 1"):
        RandomConvolutions.from_streams(relative, 0, seed=0)


def test_the_bank_appends_the_ppvs_and_the_process_columns_read_them(small_dataset):
    channels = INPUTS["ft+kin"]
    features = [block_features(s) for s in episode_streams(small_dataset, channels)][:4]
    conv = RandomConvolutions.from_streams([relative_means(f) for f in features], 12, seed=0)
    plain, with_conv = FilterBank(channels, 0), FilterBank(channels, 0, conv)
    assert with_conv.width == plain.width + 12
    extra = with_conv.columns("process")
    assert np.array_equal(extra[: len(plain.columns("process"))], plain.columns("process"))
    assert extra[-12:].tolist() == list(range(plain.width, plain.width + 12))
    out = filter_bank(features, channels, conv)
    base = filter_bank(features, channels)
    ppv = side_by_side(ConvolutionState(conv, 4).push, [relative_means(f) for f in features], 12)
    for o, b, p in zip(out, base, ppv, strict=True):
        assert np.array_equal(o[:, : plain.width], b) and np.array_equal(o[:, plain.width :], p)


def test_streams_run_in_groups_give_what_one_state_for_all_gives(small_dataset, monkeypatch):
    channels = INPUTS["ft+kin"]
    features = [block_features(s) for s in episode_streams(small_dataset, channels)][:5]
    relative = [relative_means(f) for f in features]
    whole = RandomConvolutions.from_streams(relative, 12, seed=0)
    bank = FilterBank(channels, len(features), whole)
    together = side_by_side(bank.push, features, bank.width)  # one state for all five
    monkeypatch.setattr(random_convolutions, "STREAMS_AT_ONCE", 2)  # groups of 2, 2 and 1
    grouped = RandomConvolutions.from_streams(relative, 12, seed=0)
    assert np.array_equal(grouped.biases, whole.biases)  # its responses came in groups too
    for a, b in zip(filter_bank(features, channels, whole), together, strict=True):
        assert np.array_equal(a, b)
