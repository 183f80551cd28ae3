import numpy as np
import pytest

from collar_gym.data import CHANNEL_GROUPS, Dataset, Outcome
from tests.conftest import make_episode


def test_class_counts_and_labels(small_dataset):
    assert small_dataset.class_counts() == {"mounted": 18, "not_mounted": 8, "jammed": 4}
    assert list(np.bincount(small_dataset.labels)) == [18, 8, 4]
    assert small_dataset.by_id("x0020").outcome is Outcome.NOT_MOUNTED


def test_split_is_stratified_fixed_and_disjoint(small_dataset):
    train, test = small_dataset.train_test_split(seed=0)
    again, _ = small_dataset.train_test_split(seed=0)
    assert train.ids == again.ids
    assert set(train.ids).isdisjoint(test.ids) and len(train) + len(test) == 30
    for name, n in small_dataset.class_counts().items():
        assert abs(test.class_counts()[name] - 0.2 * n) <= 1  # stratified
    other, _ = small_dataset.train_test_split(seed=1)
    assert other.ids != train.ids
    assert small_dataset.split("all") is small_dataset
    with pytest.raises(ValueError, match="unknown split"):
        small_dataset.split("validation")


def test_kfold_covers_every_episode_once(small_dataset):
    seen = []
    for train, val in small_dataset.kfold(k=4, seed=0):
        assert set(train).isdisjoint(val)
        seen.extend(val)
    assert sorted(seen) == list(range(30))


def test_channel_selection_by_group_and_name(small_dataset):
    ft = small_dataset.select_channels("ft")
    assert ft.channels == CHANNEL_GROUPS["ft"]
    assert ft[0].signals.shape[1] == 6
    np.testing.assert_array_equal(ft[0].channel("fz"), small_dataset[0].channel("fz"))
    assert small_dataset.select_channels("ft+rot").channels[-1] == "rotz"
    assert small_dataset.select_channels(["mz", "fx"]).channels == ("mz", "fx")
    with pytest.raises(ValueError, match="not in the data"):
        small_dataset.select_channels(["torque"])
    with pytest.raises(ValueError, match="unknown channel group"):
        small_dataset.select_channels("forces")


def test_duplicate_ids_refused():
    with pytest.raises(ValueError, match="duplicate episode ids"):
        Dataset([make_episode("a", "mounted"), make_episode("a", "jammed")])


def test_an_unknown_id_is_named():
    ds = Dataset([make_episode("a", "mounted")], root="/data/collars")
    assert ds.by_id("a").id == "a"
    with pytest.raises(
        KeyError, match=r"no episode 'b' in the dataset at /data/collars \(1 episodes\)"
    ):
        ds.by_id("b")


def test_episode_shape_checks():
    ep = make_episode("a", "mounted", length=50)
    assert len(ep) == 50 and ep.label == 0 and ep.phase_at(0) == "alignment"
    with pytest.raises(ValueError, match="do not match"):
        type(ep)(id="b", outcome="mounted", signals=ep.signals[:, :3], time=ep.time)
    with pytest.raises(ValueError):
        type(ep)(id="b", outcome="broken", signals=ep.signals, time=ep.time)
