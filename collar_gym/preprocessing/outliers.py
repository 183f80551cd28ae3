"""Outlier cleaning of a training set, with a report of every episode removed and why.

The rule (Iglewicz and Hoaglin's modified z-score, threshold 3.5): for each feature,
``z = 0.6745 * (value - median) / MAD``; an episode whose ``|z|`` exceeds the threshold
for any feature is removed. The features are

- ``length``: ``log10`` of the number of samples of the episode (after synchronisation,
  when the pipeline synchronises), catching recordings cut short or left running. A ratio
  too: a class whose recordings end anywhere within a spread of lengths (attempts that
  never seat stop at various points) keeps its shorter ones, where a difference in samples
  against a tight cluster of full-length recordings cut a quarter of the default data's
  not-mounted training episodes;
- ``range:<channel>``: ``log10`` of the channel's range (max - min), for each chosen
  channel, catching dead, saturated or spiking sensors. Ranges are scale quantities,
  so they are compared as ratios (log): twice as large and half as large are as unusual.

Statistics are taken within each class by default (``by_class=True``): a jam's large
torque range is normal for a jam, and comparing it with mounted episodes would remove
the rare class the task cares most about. A group of fewer than ``min_group`` (default
10) episodes is not tested, and the report says so: with a handful of values the median
and MAD are too unstable (with 3 values the MAD is the smaller of two gaps, and the
other episode gets an arbitrarily large z). When the MAD is 0, the mean absolute
deviation (times 1.2533) stands in for it; when both are 0 the feature is constant and
flags nothing. The scale never goes below a floor (:data:`MIN_SCALE_LOG`, in log10), so
that when nearly every episode has the same length an episode a few samples longer is not
an outlier: with the floor a length or a range must be off by more than a factor
10**(3.5 * 0.05), about 1.5, from its group's median. The report gives lengths
in samples. Cleaning is for training data: fit the statistics on what is given,
never on test data, and never drop test episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from collar_gym.data import CLASSES, Dataset, resolve_channels

#: The modified z-score above which a value is an outlier (Iglewicz and Hoaglin, 1993).
OUTLIER_THRESHOLD = 3.5
#: The fewest episodes of a reference group for its outliers to be tested.
MIN_GROUP_SIZE = 10
#: Floor of a feature's robust scale (each is a log10: of the length, of a range).
MIN_SCALE_LOG = 0.05


@dataclass(frozen=True)
class OutlierRecord:
    """One reason an episode was removed.

    :param episode_id: the episode removed.
    :param feature: ``"length"`` or ``"range:<channel>"``.
    :param value: the episode's value of the feature (samples, or log10 of the range).
    :param median: the median of the feature over its reference group.
    :param z: the modified z-score.
    :param group: the reference group: a class name, or ``"all"``.
    """

    episode_id: str
    feature: str
    value: float
    median: float
    z: float
    group: str

    @property
    def reason(self) -> str:
        what = "length (samples)" if self.feature == "length" else f"log10 {self.feature}"
        return (
            f"{what} = {self.value:.4g} against median {self.median:.4g} of {self.group}: "
            f"|z| = {abs(self.z):.2f}"
        )


@dataclass
class OutlierReport:
    """What :func:`clean_outliers` removed, and why.

    :param n_input: episodes given.
    :param threshold: the modified z-score threshold used.
    :param features: the features tested.
    :param records: one record per (episode, feature) beyond the threshold.
    :param untested: groups too small to be tested, with their number of episodes.
    """

    n_input: int
    threshold: float
    features: list[str]
    records: list[OutlierRecord] = field(default_factory=list)
    untested: dict[str, int] = field(default_factory=dict)

    @property
    def removed_ids(self) -> list[str]:
        """The ids of the removed episodes, each once, in the order they were found."""
        return list(dict.fromkeys(r.episode_id for r in self.records))

    @property
    def n_removed(self) -> int:
        return len(self.removed_ids)

    def __str__(self) -> str:
        lines = [
            f"outlier cleaning (|z| > {self.threshold} on {', '.join(self.features)}): "
            f"removed {self.n_removed} of {self.n_input} episodes"
        ]
        lines += [f"  {r.episode_id}: {r.reason}" for r in self.records]
        lines += [
            f"  not tested: {group} ({n} episodes, fewer than needed for robust statistics)"
            for group, n in self.untested.items()
        ]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_input": self.n_input,
            "threshold": self.threshold,
            "features": list(self.features),
            "records": [asdict(r) for r in self.records],
            "untested": dict(self.untested),
        }

    @classmethod
    def from_dict(cls, state: dict[str, Any]) -> OutlierReport:
        return cls(
            n_input=state["n_input"],
            threshold=state["threshold"],
            features=list(state["features"]),
            records=[OutlierRecord(**r) for r in state["records"]],
            untested=dict(state["untested"]),
        )


def robust_z(values: np.ndarray, min_scale: float | np.ndarray = 0.0) -> np.ndarray:
    """Modified z-scores ``0.6745 * (x - median) / MAD`` (zeros for a constant feature).

    :param values: array of shape (N,) or (N, F); scores are per column.
    :param min_scale: floor of the scale ``MAD / 0.6745`` (per column when an array);
        a column whose spread is 0 is still constant and scores 0.
    :return: float64 array of the same shape.
    """
    x = np.asarray(values, dtype=np.float64)
    med = np.median(x, axis=0)
    dev = np.abs(x - med)
    mad = np.median(dev, axis=0)
    # MAD 0 (more than half the values equal): the mean absolute deviation, scaled to
    # estimate the same sigma (0.6745 / 1.2533 = 0.7979), stands in for it.
    mean_ad = dev.mean(axis=0)
    scale = np.where(mad > 0, mad / 0.6745, mean_ad * 1.2533)
    scale = np.where(scale > 0, np.maximum(scale, min_scale), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(scale > 0, (x - med) / np.where(scale > 0, scale, 1.0), 0.0)
    return z


def _features(dataset: Dataset, channels: Sequence[str]) -> np.ndarray:
    """Per-episode feature matrix (N, 1 + C): log10 length, then log10 range per channel."""
    idx = [dataset.channels.index(c) for c in channels]
    rows = []
    for ep in dataset:
        if len(ep) == 0:
            raise ValueError(f"episode {ep.id}: has no samples")
        s = np.asarray(ep.signals[:, idx], dtype=np.float64)
        spread = s.max(axis=0) - s.min(axis=0)
        # A flat channel (range 0) gets a very small log range, so it stands out unless
        # it is flat in most episodes, where the MAD fallback makes it a constant feature.
        rows.append(np.concatenate([[np.log10(len(ep))], np.log10(np.maximum(spread, 1e-12))]))
    return np.array(rows, dtype=np.float64)


def clean_outliers(
    dataset: Dataset,
    channels: str | Sequence[str] | None = None,
    threshold: float = OUTLIER_THRESHOLD,
    by_class: bool = True,
    min_group: int = MIN_GROUP_SIZE,
) -> tuple[Dataset, OutlierReport]:
    """The episodes that are not outliers, and a report of those removed.

    :param dataset: training episodes (statistics are fitted on these alone).
    :param channels: channels whose range is tested (a group or names); None: all of
        the dataset's channels.
    :param threshold: the modified z-score beyond which a value is an outlier.
    :param by_class: compare each episode with its own class (default) or with all.
    :param min_group: groups with fewer episodes are not tested (listed in the report).
    :return: ``(kept, report)``; ``kept`` keeps the input order.
    """
    if threshold <= 0:
        raise ValueError(f"threshold must be positive, got {threshold}")
    names = (
        tuple(dataset.channels)
        if channels is None
        else resolve_channels(channels, dataset.channels)
    )
    features = ["length"] + [f"range:{c}" for c in names]
    report = OutlierReport(n_input=len(dataset), threshold=float(threshold), features=features)
    if len(dataset) == 0:
        return dataset, report
    values = _features(dataset, names)
    floors = np.full(1 + len(names), MIN_SCALE_LOG)
    labels = dataset.labels
    groups = (
        [(CLASSES[c], np.flatnonzero(labels == c)) for c in range(len(CLASSES))]
        if by_class
        else [("all", np.arange(len(dataset)))]
    )
    flagged: dict[int, list[OutlierRecord]] = {}
    for group, members in groups:
        if len(members) == 0:
            continue
        if len(members) < min_group:
            report.untested[group] = len(members)
            continue
        sub = values[members]
        z = robust_z(sub, floors)
        med = np.median(sub, axis=0)
        for row, col in zip(*np.nonzero(np.abs(z) > threshold), strict=True):
            i = int(members[row])
            # lengths reported in samples, ranges as their log10
            shown = (lambda v: 10.0**v) if col == 0 else (lambda v: v)
            flagged.setdefault(i, []).append(
                OutlierRecord(
                    episode_id=dataset[i].id,
                    feature=features[col],
                    value=float(shown(sub[row, col])),
                    median=float(shown(med[col])),
                    z=float(z[row, col]),
                    group=group,
                )
            )
    report.records = [r for i in sorted(flagged) for r in flagged[i]]
    kept = dataset.subset([i for i in range(len(dataset)) if i not in flagged])
    return kept, report
