"""The incremental pre-processing of a stream equals the batch prefix transform at every step."""

import numpy as np
import pytest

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
def test_a_late_contact_grows_the_pending_samples_intact(data, size) -> None:
    # the samples before contact are kept in a buffer that starts at 256 rows and grows:
    # a contact at 510, found a few samples later, makes it grow (256 -> 512 -> 1024) while it holds samples past
    # the contact, which the rows are then made of (a real contact comes seconds in)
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
