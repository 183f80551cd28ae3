"""Outlier cleaning: the rule, the report, and that nothing goes silently."""

import numpy as np
import pytest

from collar_gym.data import CHANNELS, SAMPLE_PERIOD, Dataset, Episode
from collar_gym.preprocessing import OutlierReport, clean_outliers, robust_z


def make_episode(episode_id: str, outcome: str, length: int = 200, seed: int = 0) -> Episode:
    """Stationary signals: a slow profile of episode-specific amplitude (+-10 %) plus noise."""
    rng = np.random.default_rng(seed)
    profile = np.sin(np.linspace(0, 3 * np.pi, length))[:, None] * rng.uniform(9, 11, len(CHANNELS))
    signals = profile + rng.normal(scale=0.3, size=(length, len(CHANNELS)))
    time = np.arange(length) * SAMPLE_PERIOD
    return Episode(episode_id, outcome, signals.astype(np.float32), time)


def dataset_with(n: int = 24, outcome: str = "mounted", length: int = 200) -> list:
    return [make_episode(f"e{i:03d}", outcome, length=length + (i % 5), seed=i) for i in range(n)]


def test_robust_z_matches_the_formula_and_survives_constant_features():
    x = np.array([1.0, 2.0, 3.0, 4.0, 100.0])
    med, mad = 3.0, 1.0
    np.testing.assert_allclose(robust_z(x), 0.6745 * (x - med) / mad)
    assert robust_z(np.full(6, 4.0)).tolist() == [0.0] * 6
    z = robust_z(np.array([5.0, 5.0, 5.0, 5.0, 9.0]))  # MAD 0: mean absolute deviation
    assert z[-1] == pytest.approx(4.0 / (1.2533 * 0.8)) and np.all(z[:-1] == 0)


def test_scale_floor_keeps_near_identical_lengths():
    assert robust_z(np.array([1.0, 1.0, 1.0, 1.0, 2.0]), min_scale=1.0)[-1] == pytest.approx(1.0)
    eps = [make_episode(f"e{i:03d}", "mounted", length=400, seed=i) for i in range(20)]
    eps.append(make_episode("a_bit_longer", "mounted", length=420, seed=50))  # 0.24 s more
    assert clean_outliers(Dataset(eps), channels="ft")[1].n_removed == 0
    eps.append(make_episode("much_longer", "mounted", length=800, seed=51))  # 4.8 s more
    assert clean_outliers(Dataset(eps), channels="ft")[1].removed_ids == ["much_longer"]


def test_a_class_whose_recordings_end_early_keeps_its_short_ones():
    """Attempts that never seat stop anywhere in a spread of lengths below a tight cluster of
    full-length ones: a ratio, not a count of samples, tells a recording cut short."""
    rng = np.random.default_rng(0)
    lengths = [int(n) for n in rng.integers(5577, 5677, 30)] + list(range(4600, 5500, 90))
    eps = [
        make_episode(f"n{i:02d}", "not_mounted", length=n, seed=i) for i, n in enumerate(lengths)
    ]
    assert clean_outliers(Dataset(eps), channels="ft")[1].n_removed == 0
    eps.append(make_episode("cut", "not_mounted", length=2000, seed=99))  # cut to a third
    assert clean_outliers(Dataset(eps), channels="ft")[1].removed_ids == ["cut"]


def test_report_lists_the_injected_length_outlier():
    eps = dataset_with()
    eps[7] = make_episode("long", "mounted", length=900, seed=99)
    kept, report = clean_outliers(Dataset(eps), channels="ft")
    assert report.removed_ids == ["long"]
    (rec,) = report.records
    assert rec.feature == "length" and rec.value == pytest.approx(900) and rec.z > 3.5
    assert rec.group == "mounted" and rec.median == pytest.approx(202)
    assert "length (samples) = 900" in rec.reason
    assert "long" not in kept.ids and len(kept) == len(eps) - 1
    assert kept.ids == [e.id for e in eps if e.id != "long"]  # order kept
    assert "removed 1 of 24 episodes" in str(report) and "long:" in str(report)


def test_report_lists_a_spiking_channel_with_its_value():
    eps = dataset_with()
    spiky = make_episode("spike", "mounted", length=201, seed=123)
    spiky.signals[50, CHANNELS.index("fz")] += 5000.0  # a sensor glitch
    eps[3] = spiky
    _, report = clean_outliers(Dataset(eps), channels="ft")
    assert report.removed_ids == ["spike"]
    rec = report.records[0]
    assert rec.feature == "range:fz" and rec.value > np.log10(5000) - 0.1


def test_statistics_are_per_class_by_default():
    # jams with a torque range 30x that of mounted episodes are normal among jams
    eps = dataset_with(20)
    for i in range(12):
        jam = make_episode(f"j{i}", "jammed", length=200 + i, seed=500 + i)
        jam.signals[:, CHANNELS.index("mz")] *= 30.0
        eps.append(jam)
    _, per_class = clean_outliers(Dataset(eps), channels=["mz"])
    assert per_class.n_removed == 0
    _, pooled = clean_outliers(Dataset(eps), channels=["mz"], by_class=False)
    assert {f"j{i}" for i in range(12)} <= set(pooled.removed_ids)


def test_groups_too_small_for_robust_statistics_are_not_tested_and_said_so():
    eps = dataset_with(12) + [make_episode(f"j{i}", "jammed", seed=40 + i) for i in range(3)]
    eps[-1].signals[:, CHANNELS.index("fz")] *= 50.0  # would be an outlier among 3 jams
    kept, report = clean_outliers(Dataset(eps), channels="ft")
    assert report.untested == {"jammed": 3} and len(kept) == 15
    assert "not tested: jammed (3 episodes" in str(report)
    _, tested = clean_outliers(Dataset(eps), channels="ft", min_group=3)
    assert "j2" in tested.removed_ids


def test_clean_data_keeps_everything_and_report_round_trips():
    data = Dataset(dataset_with(30))
    kept, report = clean_outliers(data, channels="ft+rot")
    assert report.n_removed == 0 and len(kept) == len(data) == report.n_input
    assert report.features == ["length"] + [
        f"range:{c}" for c in ("fx", "fy", "fz", "mx", "my", "mz", "rotz")
    ]
    again = OutlierReport.from_dict(report.to_dict())
    assert again.to_dict() == report.to_dict()


def test_bad_arguments():
    with pytest.raises(ValueError, match="threshold must be positive"):
        clean_outliers(Dataset(dataset_with(4)), threshold=0)
    with pytest.raises(ValueError, match="not in the data"):
        clean_outliers(Dataset(dataset_with(4)), channels=["torque"])
