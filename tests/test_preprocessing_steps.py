"""Property tests of the array steps: PAA, fixed length, normalisation."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.exceptions import NotFittedError

from collar_gym.preprocessing import Normaliser, fix_length, paa

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False, width=32)


def series(min_t=1, max_t=120, max_c=4):
    shapes = st.tuples(st.integers(min_t, max_t), st.integers(1, max_c))
    return shapes.flatmap(lambda s: arrays(np.float64, s, elements=finite))


@settings(max_examples=60, deadline=None)
@given(x=series(), n=st.integers(1, 150))
def test_paa_preserves_the_mean_and_yields_n_segments(x, n):
    out = paa(x, n)
    assert out.shape == (n, x.shape[1])  # also for T < N and N not dividing T
    np.testing.assert_allclose(out.mean(axis=0), x.mean(axis=0), rtol=1e-9, atol=1e-7)


@settings(max_examples=30, deadline=None)
@given(x=series(min_t=2, max_t=60), k=st.integers(1, 6))
def test_paa_stays_within_the_series_range_and_averages_exact_blocks(x, k):
    k = min(k, x.shape[0])
    n = x.shape[0] // k
    out = paa(x, n)
    assert np.all(out <= x.max(axis=0) + 1e-7) and np.all(out >= x.min(axis=0) - 1e-7)
    t = n * k  # a length N divides: plain block means
    np.testing.assert_allclose(paa(x[:t], n), x[:t].reshape(n, k, -1).mean(axis=1), atol=1e-7)


def test_paa_fractional_weights_by_hand():
    # T = 3, N = 2: segments [0, 1.5) and [1.5, 3).
    np.testing.assert_allclose(paa(np.array([1.0, 2.0, 4.0]), 2), [(1 + 1) / 1.5, (1 + 4) / 1.5])
    # T = 2, N = 4: each sample repeated over two narrow segments.
    np.testing.assert_allclose(paa(np.array([3.0, 5.0]), 4), [3, 3, 5, 5])
    np.testing.assert_allclose(paa(np.array([7.0]), 3), [7.0, 7.0, 7.0])


def test_paa_rejects_empty_and_bad_segments():
    with pytest.raises(ValueError, match="empty"):
        paa(np.zeros((0, 2)), 3)
    with pytest.raises(ValueError, match="n_segments"):
        paa(np.ones(4), 0)


@settings(max_examples=50, deadline=None)
@given(x=series(max_t=80), length=st.integers(1, 120), pad=st.sampled_from(["edge", "zero"]))
def test_fix_length_gives_the_length_and_keeps_the_start(x, length, pad):
    out = fix_length(x, length, pad)
    t = x.shape[0]
    assert out.shape == (length, x.shape[1]) and out.dtype == x.dtype
    np.testing.assert_array_equal(out[: min(t, length)], x[: min(t, length)])
    if t < length:
        fill = x[-1] if pad == "edge" else np.zeros(x.shape[1])
        np.testing.assert_array_equal(out[t:], np.broadcast_to(fill, (length - t, x.shape[1])))


def test_fix_length_one_dimensional_and_errors():
    assert fix_length(np.array([1, 2]), 4).tolist() == [1, 2, 2, 2]
    assert fix_length(np.array([1, 2]), 4, pad="zero").tolist() == [1, 2, 0, 0]
    assert fix_length(np.array([1, 2, 3]), 2).tolist() == [1, 2]
    with pytest.raises(ValueError, match="empty series"):
        fix_length(np.zeros((0, 3)), 5)
    assert fix_length(np.zeros((0, 3)), 5, pad="zero").shape == (5, 3)
    with pytest.raises(ValueError, match="pad mode"):
        fix_length(np.ones(3), 5, pad="mirror")


@settings(max_examples=40, deadline=None)
@given(
    batch=st.tuples(st.integers(1, 5), st.integers(1, 30), st.integers(1, 4)).flatmap(
        lambda s: arrays(np.float64, s, elements=finite)
    )
)
def test_normalise_then_invert_returns_the_input(batch):
    norm = Normaliser().fit(batch)
    z = norm.transform(batch)
    assert np.all(np.isfinite(z))
    np.testing.assert_allclose(norm.inverse_transform(z), batch, rtol=1e-9, atol=1e-6)


def test_normaliser_statistics_pool_all_samples_and_constant_channel_is_safe():
    a = np.array([[0.0, 5.0], [2.0, 5.0]])
    b = np.array([[4.0, 5.0], [6.0, 5.0], [8.0, 5.0]])  # series of different lengths
    norm = Normaliser().fit([a, b])
    np.testing.assert_allclose(norm.mean_, [4.0, 5.0])
    np.testing.assert_allclose(norm.std_, [np.std([0, 2, 4, 6, 8]), 1.0])  # constant: std 1
    z = norm.transform(b)
    assert not np.isnan(z).any() and np.all(z[:, 1] == 0)
    restored = Normaliser.from_dict(norm.to_dict())
    np.testing.assert_array_equal(restored.transform(b), z)


@pytest.mark.parametrize("layout", ["C", "F", "mixed"])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_normaliser_statistics_are_numpys_over_the_joined_samples_bit_for_bit(layout, dtype):
    # the fit holds one float64 copy and squares in it; its figures must not move by a bit
    rng = np.random.default_rng(3)
    scale, offset = np.array([1.0, 10.0, 0.01, 300.0]), np.array([0.0, -5.0, 1.0, 1e3])
    orders = {"C": "CCCC", "F": "FFFF", "mixed": "CFCF"}[layout]
    series = [np.asarray(rng.normal(size=(n, 4)) * scale + offset, dtype=dtype, order=o)
              for n, o in zip((129, 7, 1000, 3), orders, strict=True)]  # fmt: skip
    given = [s.copy() for s in series]
    for data in (series, np.stack([s[:7] for s in series[:3]])):  # a sequence; (N, T, C)
        joined = np.concatenate([np.asarray(s, dtype=np.float64) for s in data], axis=0)
        norm = Normaliser().fit(data)
        assert np.array_equal(norm.mean_, joined.mean(axis=0))
        assert np.array_equal(norm.std_, joined.std(axis=0))
    assert all(np.array_equal(a, b) for a, b in zip(series, given, strict=True))  # left as given


def test_normaliser_errors():
    with pytest.raises(NotFittedError, match="not fitted"):
        Normaliser().transform(np.ones((2, 2)))
    norm = Normaliser().fit([np.ones((3, 2))])
    with pytest.raises(ValueError, match="expected 2 channels"):
        norm.transform(np.ones((3, 3)))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_paa_a_non_finite_sample_leaves_the_segments_before_it_alone(bad):
    # the segment [0, 2) ends where the bad sample begins: it holds none of it (no 0 * NaN)
    x = np.arange(12.0).reshape(6, 2)
    x[3, 1] = bad
    with np.errstate(invalid="ignore"):  # inf - inf in the running sums past it
        out1 = paa(np.array([1.0, 2.0, bad, 4.0]), 2)
        out = paa(x, 3)  # segments of two samples: the second one holds it
    assert out1[0] == 1.5 and not np.isfinite(out1[1])
    np.testing.assert_array_equal(out[:, 0], [0.5 * (0 + 2), 0.5 * (4 + 6), 0.5 * (8 + 10)])
    np.testing.assert_array_equal(out[:1, 1], [2.0])
    assert not np.isfinite(out[1, 1])


def test_normaliser_refuses_a_state_that_broadcasting_would_hide():
    with pytest.raises(ValueError, match=r"one value per channel, got shapes \(2,\) and \(1,\)"):
        Normaliser([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="std must be positive"):
        Normaliser([1.0, 2.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="must be finite"):
        Normaliser([1.0, np.nan], [1.0, 1.0])
    norm = Normaliser([1.0, 2.0], [2.0, 4.0])
    np.testing.assert_array_equal(norm.transform(np.array([[3.0, 6.0]])), [[1.0, 1.0]])
    with pytest.raises(ValueError, match="expected 2 channels"):
        norm.transform(np.float64(3.0))  # a scalar has no channel axis
    with pytest.raises(ValueError, match=r"series 0 has shape \(3,\): expected \(T, C\) series"):
        Normaliser().fit(np.ones((4, 3)))  # one (T, C) array, not a sequence of them
