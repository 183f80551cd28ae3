"""The fitted pipeline: shapes, train-only fitting, persistence, prefixes."""

import json
from dataclasses import replace

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_is_fitted

from collar_gym.data import CHANNELS, DataError, Dataset
from collar_gym.preprocessing import DEFAULT_LENGTH, DEFAULT_SEGMENTS, Pipeline
from tests.support.contact import contact_dataset, contact_episode


def small_pipeline(**kw) -> Pipeline:
    return Pipeline(**{"length": 300, "segments": 30, **kw})


def test_defaults_match_the_documented_protocol():
    pipe = Pipeline()
    assert (pipe.channels, pipe.sync, pipe.clean, pipe.normalise) == ("ft", True, True, True)
    assert (pipe.length, pipe.segments) == (DEFAULT_LENGTH, DEFAULT_SEGMENTS) == (5000, 200)


def test_fit_select_shapes_dtype_and_train_statistics():
    data = contact_dataset()
    pipe = small_pipeline()
    x, y = pipe.fit_select(data)
    assert x.dtype == np.float32 and x.shape == (len(pipe.kept_ids_), 30, 6)
    assert pipe.output_shape == (30, 6) and pipe.channels_ == ("fx", "fy", "fz", "mx", "my", "mz")
    np.testing.assert_array_equal(y, [data.by_id(i).label for i in pipe.kept_ids_])
    flat = x.reshape(-1, 6).astype(np.float64)
    np.testing.assert_allclose(flat.mean(axis=0), 0, atol=1e-5)
    np.testing.assert_allclose(flat.std(axis=0), 1, atol=1e-4)
    np.testing.assert_array_equal(pipe.transform(data.subset(range(3))), pipe.transform(data)[:3])
    assert Pipeline(channels="ft+rot", length=300, segments=None).fit(data).transform(
        data
    ).shape == (24, 300, 7)


def test_outlier_is_removed_from_training_but_never_from_test():
    train = list(contact_dataset())
    train[5] = contact_episode("huge", "mounted", contact=50, length=360, seed=77, push=2500.0)
    pipe = small_pipeline().fit(Dataset(train))
    assert "huge" in pipe.report_.removed_ids and "huge" not in pipe.kept_ids_
    assert any(r.feature.startswith("range:f") for r in pipe.report_.records)
    test = Dataset([train[5], contact_episode("t1", "jammed", seed=5)])
    assert pipe.transform(test).shape == (2, 30, 6)  # the test outlier is transformed, not dropped
    assert small_pipeline(clean=False).fit(Dataset(train)).kept_ids_ == [e.id for e in train]


def test_fit_transform_is_fit_then_transform_of_every_episode():
    train = list(contact_dataset())
    train[5] = contact_episode("huge", "mounted", contact=50, length=360, seed=77, push=2500.0)
    data = Dataset(train)
    pipe = small_pipeline()
    x = pipe.fit_transform(data)
    assert "huge" not in pipe.kept_ids_  # cleaning left it out of fitting, not of the output
    assert isinstance(x, np.ndarray) and x.shape == (len(data), 30, 6)
    np.testing.assert_array_equal(x, small_pipeline().fit(data).transform(data))
    kept, y = small_pipeline().fit_select(data)
    assert len(kept) == len(y) == len(pipe.kept_ids_) < len(data)


def test_scikit_learn_clone_and_set_params():
    data = contact_dataset()
    pipe = small_pipeline(channels=("fz", "mz"), length=np.int64(300), clean=False).fit(data)
    copy = clone(pipe)
    assert copy.get_params() == pipe.get_params() and not copy.fitted
    assert copy.get_params()["channels"] == ("fz", "mz") and copy.length == 300  # as given
    assert json.loads(json.dumps(pipe.to_dict()))["params"]["channels"] == ["fz", "mz"]
    assert (
        Pipeline.from_dict(pipe.to_dict()).transform(data).tobytes()
        == pipe.transform(data).tobytes()
    )
    clone(clone(pipe).set_params(channels=("fx", "mz"), segments=np.int64(10)))  # no "modifies"
    with pytest.raises(NotFittedError):
        check_is_fitted(copy)
    with pytest.raises(ValueError, match="segments must be an integer, got 2.5"):
        small_pipeline(segments=2.5)
    with pytest.raises(ValueError, match="length must be an integer, got True"):
        small_pipeline(length=True)
    np.testing.assert_array_equal(copy.fit(data).transform(data), pipe.transform(data))
    assert copy.set_params(segments=10) is copy and copy.get_params()["segments"] == 10
    assert copy.fit(data).transform(data).shape == (len(data), 10, 2)
    with pytest.raises(ValueError, match="segments must be at least 1"):
        copy.set_params(segments=0).fit(data)
    with pytest.raises(ValueError, match="Invalid parameter 'segmnets'"):
        copy.set_params(segmnets=5)


def test_normaliser_is_fitted_on_the_training_part_only():
    data = contact_dataset()
    train, test = data.subset(range(0, 24, 2)), data.subset(range(1, 24, 2))
    pipe = small_pipeline(clean=False).fit(train)
    before = pipe.normaliser_.to_dict()
    pipe.transform(test)
    assert pipe.normaliser_.to_dict() == before
    other = small_pipeline(clean=False).fit(test)
    assert not np.allclose(other.normaliser_.mean_, pipe.normaliser_.mean_)


def test_synchronisation_aligns_episodes_whatever_the_pre_contact_time():
    ep = contact_episode("a", contact=60, length=400, seed=1)
    longer_wait = np.concatenate([ep.signals[:40], ep.signals])  # 40 more free-air samples
    ep2 = replace(ep, id="b", signals=longer_wait, time=np.arange(440) * ep.period, phases=None)
    pipe = small_pipeline(clean=False).fit(contact_dataset())
    np.testing.assert_allclose(pipe.transform_episode(ep2), pipe.transform_episode(ep), atol=1e-6)
    unsynced = small_pipeline(clean=False, sync=False).fit(contact_dataset())
    assert not np.allclose(unsynced.transform_episode(ep2), unsynced.transform_episode(ep))


def test_variable_lengths_without_length_or_paa():
    data = contact_dataset(6)
    pipe = Pipeline(length=None, segments=None, clean=False)
    with pytest.raises(ValueError, match="outputs differ in shape"):
        pipe.fit_select(data)
    assert pipe.output_shape is None
    assert len(pipe.transform_episode(data[0])) == len(data[0]) - 40  # cut at contact only
    assert pipe.transform(data.subset([])).shape == (0, 0, 6)


def test_constant_channel_gives_no_nan():
    data = contact_dataset()
    for e in data:
        e.signals[:, CHANNELS.index("mz")] = 3.0
    x, _ = small_pipeline().fit_select(data)
    assert np.isfinite(x).all() and np.all(x[..., 5] == 0)


def test_fit_names_the_episodes_that_never_touch():
    data = Dataset(list(contact_dataset(6)) + [contact_episode("air", contact=None)])
    with pytest.raises(
        ValueError,
        match=r"(?s)1 of 7 training episodes cannot be synchronised.*episode air: no first contact",
    ):
        small_pipeline().fit(data)
    with pytest.raises(NotFittedError, match="not fitted"):
        small_pipeline().transform(data)


@pytest.mark.parametrize("normalise", [True, False])
def test_save_load_round_trip_gives_identical_output(tmp_path, normalise):
    data = contact_dataset()
    pipe = small_pipeline(channels=["fz", "mz", "rotz"], normalise=normalise, pad="zero")
    pipe.fit(data.subset(range(18)))
    path = pipe.save(tmp_path / "sub" / "pipe.json")
    loaded = Pipeline.load(path)
    test = data.subset(range(18, 24))
    np.testing.assert_array_equal(loaded.transform(test), pipe.transform(test))
    assert loaded.get_params() == pipe.get_params() and loaded.kept_ids_ == pipe.kept_ids_
    assert loaded.report_.to_dict() == pipe.report_.to_dict()
    assert Pipeline.from_dict(json.loads(json.dumps(pipe.to_dict()))).to_dict() == pipe.to_dict()
    sig = test[0].signals[:200]
    np.testing.assert_array_equal(loaded.transform_prefix(sig), pipe.transform_prefix(sig))


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(DataError, match="no such pipeline file"):
        Pipeline.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format_version": 99}')
    with pytest.raises(DataError, match=r"bad.json: not a saved collar-gym pipeline.*version 99"):
        Pipeline.load(bad)
    assert not Pipeline.from_dict(Pipeline().to_dict()).fitted  # an unfitted pipeline round-trips


def test_prefixes_for_online_scoring():
    data = contact_dataset()
    pipe = small_pipeline(clean=False).fit(data)
    ep = contact_episode("online", "jammed", contact=50, length=400, seed=9)
    full = pipe.transform_episode(ep)
    # the whole stream as a prefix is the episode itself
    np.testing.assert_array_equal(pipe.transform_prefix(ep.signals), full)
    for t in (52, 53, 60, 151, 349, 400):
        causal = pipe.transform_prefix(ep.signals[:t], pad=False)
        seen = max(0, min(t - 50, 300)) if t >= 53 else 0  # contact confirmed 3 samples in
        assert causal.shape == (seen * 30 // 300, 6)
        np.testing.assert_allclose(causal, full[: len(causal)], atol=1e-6)
        padded = pipe.transform_prefix(ep.signals[:t])
        assert padded.shape == (30, 6) and padded.dtype == np.float32
    # before contact: the training mean (zeros once normalised)
    assert np.all(pipe.transform_prefix(ep.signals[:40]) == 0)
    assert pipe.transform_prefix(ep.signals[:40], pad=False).shape == (0, 6)
    # a prefix given with only some columns, named
    cols = ["fx", "fy", "fz", "mx", "my", "mz"]
    sub = ep.select(cols).signals[:200]
    np.testing.assert_array_equal(
        pipe.transform_prefix(sub, channels=cols), pipe.transform_prefix(ep.signals[:200])
    )
    with pytest.raises(ValueError, match="lacks channels"):
        pipe.transform_prefix(sub[:, :3], channels=cols[:3])


def test_fit_refuses_non_finite_training_values_and_names_them():
    train = list(contact_dataset(8))
    bad = train[3]
    bad.signals[200, CHANNELS.index("my")] = np.nan
    before = bad.signals.copy()
    with pytest.raises(
        DataError,
        match=r"(?s)1 of 8 training episodes have NaN or infinite values.*"
        rf"episode {bad.id}: 1 NaN or infinite values, the first at sample 200 of channel my",
    ):
        small_pipeline(clean=False).fit(Dataset(train))
    assert np.array_equal(bad.signals, before, equal_nan=True)  # the input is left as given
    # a channel the pipeline does not read may hold anything
    pipe = small_pipeline(clean=False, channels=["fx", "fy", "fz", "mz"]).fit(Dataset(train))
    assert np.isfinite(pipe.normaliser_.mean_).all()


def test_load_refuses_a_damaged_normaliser_state(tmp_path):
    pipe = small_pipeline(clean=False).fit(contact_dataset(8))
    for std in ([1.0], [0.0] * 6):  # a short list broadcasts; std 0 divides by zero
        state = pipe.to_dict()
        state["state"]["normaliser"]["std"] = std
        path = tmp_path / "damaged.json"
        path.write_text(json.dumps(state))
        with pytest.raises(DataError, match="damaged.json: not a saved collar-gym pipeline"):
            Pipeline.load(path)
    state = pipe.to_dict()
    state["state"]["channels"] = ["fx"]
    with pytest.raises(ValueError, match=r"the normaliser has 6 channels, the pipeline 1"):
        Pipeline.from_dict(state)
    state["state"]["normaliser"] = {"mean": None, "std": None}
    with pytest.raises(ValueError, match=r"the normaliser has 0 channels, the pipeline 1"):
        Pipeline.from_dict(state)
