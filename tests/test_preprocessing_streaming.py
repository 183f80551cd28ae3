"""The incremental pre-processing of a stream equals the batch prefix transform at every step."""

import tracemalloc

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from collar_gym.data import CHANNELS
from collar_gym.preprocessing import Pipeline, StreamingTransform, prefix_rows
from tests.support.contact import contact_dataset, contact_episode

CONFIGS = [
    {"length": 300, "segments": 30},  # 10 samples per segment
    {"length": 100, "segments": 7},  # fractional segment edges
    {"length": 30, "segments": 200},  # more segments than samples
    {"length": 80, "segments": None},  # no PAA: rows are samples
    {"length": 300, "segments": 30, "sync": False},
]


@pytest.fixture(scope="module")
def data():
    return contact_dataset()


@pytest.mark.parametrize("params", CONFIGS, ids=str)
def test_every_prefix_equals_the_batch_transform(data, params) -> None:
    pipe = Pipeline(channels="ft+rot", clean=False, **params).fit(data)
    ep = contact_episode("s", "jammed", contact=57, length=420, seed=3)
    stream = StreamingTransform(pipe, ep.channels)
    ks = prefix_rows(pipe, ep.signals, ep.channels)
    rows = []
    for t in range(len(ep)):
        new = stream.update(ep.signals[t : t + 1])
        rows.append(new.copy())
        batch = pipe.transform_prefix(ep.signals[: t + 1], pad=False)
        assert stream.k == len(batch) == ks[t], t
        np.testing.assert_array_equal(stream.rows, batch)  # equal, not merely close
    assert stream.contact_index == (0 if params.get("sync") is False else 57)
    np.testing.assert_array_equal(np.concatenate(rows), stream.rows)  # each row returned once
    if params["segments"] is not None:  # the whole episode's input begins with these rows
        full = pipe.transform_episode(ep)
        np.testing.assert_allclose(stream.rows, full[: stream.k], atol=1e-6)


def test_chunks_any_column_order_and_reset(data) -> None:
    pipe = Pipeline(channels="ft+rot", clean=False, length=300, segments=30).fit(data)
    ep = contact_episode("c", contact=40, length=400, seed=5)
    order = list(reversed(CHANNELS))
    signals = ep.signals[:, [CHANNELS.index(c) for c in order]]
    stream = StreamingTransform(pipe, order)
    for size in (1, 2, 3, 24, 37, 400):  # chunks that straddle the baseline, contact and segments
        stream.reset()
        for i in range(0, len(ep), size):
            stream.update(signals[i : i + size])
            batch = pipe.transform_prefix(ep.signals[: i + size], pad=False)
            np.testing.assert_array_equal(stream.rows, batch)
        assert stream.t == len(ep) and stream.k == 30 and stream.contact_index == 40


@pytest.mark.parametrize("size", [1, 7, 300])
def test_a_late_contact_keeps_the_samples_past_it_intact(data, size) -> None:
    # the samples that could still start a contact are kept until it is found: a contact at
    # 510 is found a few samples later, in a chunk that may also hold samples past it, which
    # the rows are then made of (a real contact comes seconds in)
    pipe = Pipeline(channels="ft+rot", clean=False, length=300, segments=30).fit(data)
    ep = contact_episode("late", "jammed", contact=510, length=900, seed=11)
    stream = StreamingTransform(pipe, ep.channels)
    for i in range(0, len(ep), size):
        stream.update(ep.signals[i : i + size])
        batch = pipe.transform_prefix(ep.signals[: i + size], pad=False)
        np.testing.assert_array_equal(stream.rows, batch)
    assert stream.contact_index == 510 and stream.k == 30


def test_no_contact_gives_no_rows_and_bad_input_is_refused(data) -> None:
    pipe = Pipeline(channels="ft", clean=False, length=300, segments=30).fit(data)
    ep = contact_episode("free", contact=None, length=200)
    stream = StreamingTransform(pipe, ep.channels)
    for s in ep.signals:
        assert stream.update(s[None]).shape == (0, 6)
    assert stream.contact_index is None and stream.k == 0
    assert not prefix_rows(pipe, ep.signals, ep.channels).any()
    with pytest.raises(ValueError, match="expected samples of shape"):
        stream.update(np.zeros((1, 5)))
    no_fx = [c for c in CHANNELS if c != "fx"]
    with pytest.raises(ValueError, match=r"lacks channels \['fx'\]"):
        StreamingTransform(pipe, no_fx)
    with pytest.raises(ValueError, match=r"lacks channels \['fx'\]"):
        prefix_rows(pipe, ep.signals[:, 1:], no_fx)
    with pytest.raises(ValueError, match=r"expected signals of shape \(T, 18\)"):
        prefix_rows(pipe, ep.signals[:, 1:], ep.channels)
    with pytest.raises(ValueError, match="fixed length"):
        StreamingTransform(Pipeline(length=None, segments=None, clean=False).fit(data))


ODD_CONFIGS = [
    {"length": 100, "segments": 7},
    {"length": 1, "segments": 1},
    {"length": 60, "segments": None, "normalise": False},
    {"length": 100, "segments": 7, "baseline_samples": 1, "min_contact_samples": 1},
    {"length": 100, "segments": 7, "baseline_samples": 2, "min_contact_samples": 5},
]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    config=st.sampled_from(ODD_CONFIGS),
    contact=st.sampled_from([None, 0, 3, 30, 57]),
    length=st.integers(1, 160),
    dtype=st.sampled_from([np.float32, np.float64]),
    sizes=st.lists(st.integers(0, 40), min_size=1, max_size=30),
)
# an empty chunk once the baseline is complete, with one-sample contacts: no run fits in it
@example(config=ODD_CONFIGS[3], contact=30, length=60, dtype=np.float64, sizes=[30, 0])
def test_any_chunking_with_empty_chunks_equals_the_batch_transform(
    data, config, contact, length, dtype, sizes
):
    pipe = Pipeline(channels="ft+rot", clean=False, **config).fit(data)
    contact = None if contact is None or contact >= length else contact
    signals = contact_episode("h", contact=contact, length=length, seed=2).signals.astype(dtype)
    stream = StreamingTransform(pipe, CHANNELS)
    t = 0
    for size in [*sizes, length]:  # empty chunks too; the last one gives the rest
        stream.update(signals[t : t + size])
        t = min(t + size, length)
        batch = pipe.transform_prefix(signals[:t], pad=False)
        np.testing.assert_array_equal(stream.rows, batch)
        assert stream.t == t
    assert stream.k == prefix_rows(pipe, signals)[-1]


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_sample_past_contact_keeps_stream_and_batch_equal(data, bad) -> None:
    # a bad sample that starts a segment (contact 57, 10 samples a segment) must not reach
    # back into the segment before it: the batch prefix would then change rows already given
    pipe = Pipeline(channels="ft+rot", clean=False, length=300, segments=30).fit(data)
    ep = contact_episode("bad", contact=57, length=200, seed=4)
    signals = ep.signals.astype(np.float64)
    signals[57 + 20, CHANNELS.index("mz")] = bad
    stream = StreamingTransform(pipe, ep.channels)
    with np.errstate(invalid="ignore"):  # inf - inf in the running sums past it
        for t in range(len(signals)):
            stream.update(signals[t : t + 1])
            batch = pipe.transform_prefix(signals[: t + 1], pad=False)
            np.testing.assert_array_equal(stream.rows, batch)
    assert np.isfinite(stream.rows[:2]).all() and not np.isfinite(stream.rows[2, 5])


def test_a_long_wait_for_contact_holds_a_bounded_memory(data) -> None:
    # before contact only the last min_contact_samples - 1 samples can still start a run: a
    # stream that waits (a robot idle in free air) must not keep, nor rescan, all it has seen
    pipe = Pipeline(channels="ft", clean=False, length=300, segments=30).fit(data)
    ep = contact_episode("late", contact=3000, length=3400, seed=6)
    stream = StreamingTransform(pipe, ep.channels)
    for s in ep.signals[:100]:
        stream.update(s[None])
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for s in ep.signals[100:2990]:  # 2890 samples: 416 kB as float64
            stream.update(s[None])
        held = tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()
    assert held < 50_000 and stream.k == 0
    for s in ep.signals[2990:]:
        stream.update(s[None])
    assert stream.contact_index == 3000 and stream.k == 30
    np.testing.assert_array_equal(stream.rows, pipe.transform_prefix(ep.signals, pad=False))
