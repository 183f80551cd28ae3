"""Online scoring of prefixes: equal to the batch replay, incremental, priors before contact."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from classifiers.online import OnlineScorer, fixed_input_forward, score_prefixes
from collar_gym.data import CHANNELS
from tests.support.artifacts import contact_episode, small_artifact

torch.set_num_threads(1)


@pytest.mark.parametrize("model", ["lstm", "cnn", "transformer", "vit", "mlp"])
def test_step_by_step_equals_the_batch_replay(model: str) -> None:
    art, data = small_artifact(model)
    e = data[5]
    scorer = OnlineScorer(art)
    stepped = np.array([scorer.update(s) for s in e.signals])
    replay = score_prefixes(art, e)
    assert stepped.shape == (len(e), 3)
    assert np.allclose(stepped, replay, atol=1e-6)
    assert np.allclose(stepped.sum(axis=1), 1)


def test_priors_before_contact_then_one_change_per_segment() -> None:
    art, data = small_artifact("lstm")
    e = data[0]  # contact at sample 40; segments of 96 / 16 = 6 samples
    scorer = OnlineScorer(art)
    out = np.array([scorer.update(s) for s in e.signals])
    assert scorer.contact_index == 40
    assert np.array_equal(out[:45], np.tile(art.priors, (45, 1)))  # rows complete from sample 46 on
    changes = np.flatnonzero(np.abs(np.diff(out, axis=0)).max(axis=1) > 0) + 1
    assert changes.tolist() == [45 + 6 * i for i in range(16)]  # after sample 40 + 6(i + 1) - 1
    assert scorer.ready and scorer.k == 16


def test_complete_stream_equals_the_whole_episode() -> None:
    for model in ("lstm", "vit"):
        art, data = small_artifact(model)
        e = data[2]  # 190 samples: 150 past contact cover the 96 of the input
        scorer = OnlineScorer(art)
        for s in e.signals:
            last = scorer.update(s)
        assert np.allclose(last, art.predict_proba(e)[0], atol=1e-6)


def test_chunks_equal_single_samples_and_reset_forgets() -> None:
    art, data = small_artifact("lstm")
    e = data[7]
    one = OnlineScorer(art)
    singles = [one.update(s) for s in e.signals][-1]
    chunked = OnlineScorer(art)
    for i in range(0, len(e), 25):
        out = chunked.update(e.signals[i : i + 25])
    assert np.allclose(out, singles, atol=1e-6)
    chunked.reset()
    assert not chunked.ready and chunked.t == 0
    assert np.array_equal(chunked.update(e.signals[0]), art.priors)


def test_stream_channels_are_checked() -> None:
    art, _ = small_artifact("mlp", epochs=1)
    with pytest.raises(ValueError, match=r"lacks channels \['rotz'\]"):
        OnlineScorer(art, channels=("fx", "fy", "fz", "mx", "my", "mz"))
    scorer = OnlineScorer(art, channels=CHANNELS)
    with pytest.raises(ValueError, match="expected samples of shape"):
        scorer.update(np.zeros(5))
    with pytest.raises(ValueError, match="NaN"):
        scorer.update(np.full(len(CHANNELS), np.nan))


def test_a_stream_in_another_column_order() -> None:
    art, _ = small_artifact("cnn")
    e = contact_episode("x", "jammed", 150, seed=99)
    order = list(reversed(CHANNELS))
    scorer = OnlineScorer(art, channels=order)
    reordered = e.signals[:, [CHANNELS.index(c) for c in order]]
    out = [scorer.update(s) for s in reordered][-1]
    assert np.allclose(out, score_prefixes(art, e)[-1], atol=1e-6)


def test_without_synchronisation_rows_count_from_the_first_sample() -> None:
    art, data = small_artifact("lstm", sync=False)
    e = data[4]
    scorer = OnlineScorer(art)
    stepped = np.array([scorer.update(s) for s in e.signals])
    assert np.array_equal(stepped[4], art.priors) and not np.array_equal(stepped[5], art.priors)
    assert np.allclose(stepped, score_prefixes(art, e), atol=1e-6)


@pytest.mark.parametrize("model", ["transformer", "vit"])
def test_the_traced_forward_computes_what_the_module_does(model: str) -> None:
    art, data = small_artifact(model, epochs=1)
    e = data[3]
    traced, plain = OnlineScorer(art), OnlineScorer(art, trace=False)
    assert traced._forward is not art.classifier.model_ and plain._forward is art.classifier.model_
    for s in e.signals:
        np.testing.assert_allclose(traced.update(s), plain.update(s), rtol=0, atol=1e-6)
    assert traced.k == 16
    # made once per model: the scorers of later episodes reuse it
    assert OnlineScorer(art)._forward is traced._forward
    assert fixed_input_forward(art.classifier.model_, (1, 16, 7)) is traced._forward


def test_the_stream_is_preprocessed_incrementally() -> None:
    art, data = small_artifact("lstm", epochs=1)
    e = data[1]
    scorer = OnlineScorer(art)
    for t, s in enumerate(e.signals, start=1):
        scorer.update(s)
        batch = art.pipeline.transform_prefix(e.signals[:t], pad=False)
        np.testing.assert_array_equal(scorer.stream.rows, batch)
    assert scorer.t == len(e) and scorer.contact_index == 40
