"""The paper's pre-processing as one object fitted on training data, saved and reloaded.

Steps, in order, for every episode:

1. **synchronise** at the detected first contact (:func:`~.sync.synchronise`);
2. **select channels** (default ``"ft"``, the paper's force/torque input set; ``"ft+rot"``
   adds the screwing rotation angle);
3. **fix the length** to ``length`` samples (:func:`~.length.fix_length`, edge padding);
4. **PAA** to ``segments`` segments (:func:`~.paa.paa`);
5. **normalise** each channel with statistics of the training episodes (:class:`~.normalise.Normaliser`).

Outlier cleaning (:func:`~.outliers.clean_outliers`) runs in :meth:`Pipeline.fit` only,
on the synchronised training episodes, before the normaliser is fitted: it chooses what
to learn from and never drops an episode given to :meth:`Pipeline.transform`.

The scikit-learn transformer contract holds: ``get_params``/``set_params``, ``clone``,
``fit`` then ``transform``, and ``fit_transform(d)`` equal to ``fit(d).transform(d)`` (one
row per episode given). The training input with the labels of the episodes cleaning kept
comes from :meth:`Pipeline.fit_select`, the one method that returns labels.

Default length: ``length = 5000`` samples (60 s at 12 ms) from the first contact (the
paper truncates to "a fixed number of time steps" and applies PAA without giving either
number; 5000 and 200 are the defaults here). After it the simulator's protocol
(:class:`~collar_gym.simulation.SimParams`) runs the rest of the approach, the
``alignment_duration`` ("adjust") phase, a backspin until the thread start drops (up to
``backspin_max_angle`` at ``backspin_speed``), the ``pause``, ``screw_angle`` of screwing at
``screw_speed`` and the ``settle``: on the default data that is longer than 60 s for most
episodes, so the fixed length cuts the last seconds of screwing off them (the README's
"Pre-processing" gives the measured spread). Episodes that end earlier (a robot stopping on
a jam) are padded with their last sample. PAA to 200 segments of 25 samples (300 ms each)
smooths sensor noise and gives the models a short input.

Online use: :meth:`Pipeline.transform_prefix` maps the stream seen so far to the model
input (see there); :class:`~collar_gym.preprocessing.streaming.StreamingTransform` keeps
its ``pad=False`` rows up to date sample by sample, at the cost of the new samples only.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.exceptions import NotFittedError

from collar_gym.data import DataError, Dataset, Episode, resolve_channels
from collar_gym.data.value_checks import non_finite, real_number
from collar_gym.preprocessing.length import Pad, fix_length
from collar_gym.preprocessing.normalise import Normaliser
from collar_gym.preprocessing.outliers import OUTLIER_THRESHOLD, OutlierReport, clean_outliers
from collar_gym.preprocessing.paa import paa
from collar_gym.preprocessing.streaming import complete_rows
from collar_gym.preprocessing.sync import (
    BASELINE_SAMPLES,
    CONTACT_K,
    CONTACT_THRESHOLD_N,
    FORCE_CHANNELS,
    MIN_CONTACT_SAMPLES,
    first_contact_index,
    synchronise,
)

#: Default input channels: force/torque, the paper's first input set.
DEFAULT_CHANNELS = "ft"
#: Default fixed length in samples: 60 s at 12 ms (see the module docstring).
DEFAULT_LENGTH = 5000
#: Default number of PAA segments.
DEFAULT_SEGMENTS = 200
#: Version of the saved format; bumped when :meth:`Pipeline.to_dict` changes.
FORMAT_VERSION = 1


class Pipeline(TransformerMixin, BaseEstimator):
    """Synchronise, select channels, fix the length, PAA and normalise; fitted on training data.

    :param channels: channel group (``"ft"``, ``"ft+rot"``, ``"all"``) or names.
    :param sync: synchronise every episode at its detected first contact.
    :param clean: remove outliers from the training episodes in :meth:`fit`.
    :param length: fixed number of samples after synchronisation; None keeps each length.
    :param segments: number of PAA segments; None skips PAA.
    :param pad: padding of short episodes, ``"edge"`` (last value) or ``"zero"``.
    :param normalise: apply the per-channel normalisation fitted on training data.
    :param contact_threshold: absolute floor of the contact threshold, in N.
    :param contact_k: multiplier of the free-air baseline's robust spread.
    :param baseline_samples: free-air samples that define the baseline.
    :param min_contact_samples: consecutive samples above the threshold that make a contact.
    :param outlier_threshold: modified z-score beyond which a training episode is removed.
    :param outlier_by_class: compare training episodes with their own class.
    """

    def __init__(
        self,
        channels: str | Sequence[str] = DEFAULT_CHANNELS,
        sync: bool = True,
        clean: bool = True,
        length: int | None = DEFAULT_LENGTH,
        segments: int | None = DEFAULT_SEGMENTS,
        pad: Pad = "edge",
        normalise: bool = True,
        contact_threshold: float = CONTACT_THRESHOLD_N,
        contact_k: float = CONTACT_K,
        baseline_samples: int = BASELINE_SAMPLES,
        min_contact_samples: int = MIN_CONTACT_SAMPLES,
        outlier_threshold: float = OUTLIER_THRESHOLD,
        outlier_by_class: bool = True,
    ) -> None:
        # stored as given (scikit-learn's clone and set_params), checked here and in fit
        self.channels = channels
        self.sync = sync
        self.clean = clean
        self.length = length
        self.segments = segments
        self.pad: Pad = pad
        self.normalise = normalise
        self.contact_threshold = contact_threshold
        self.contact_k = contact_k
        self.baseline_samples = baseline_samples
        self.min_contact_samples = min_contact_samples
        self.outlier_threshold = outlier_threshold
        self.outlier_by_class = outlier_by_class
        self._check_params()

    # ------------------------------------- parameters (get_params, set_params, repr: BaseEstimator's)
    def _check_params(self) -> None:
        """The checks of the constructor, run again by :meth:`fit` after ``set_params``."""
        for name in ("length", "segments", "baseline_samples", "min_contact_samples"):
            value = getattr(self, name)
            if value is None and name in ("length", "segments"):
                continue
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"{name} must be an integer, got {value!r}")
            if value < 1:
                raise ValueError(f"{name} must be at least 1, got {value!r}")
        for name in ("contact_threshold", "contact_k", "outlier_threshold"):
            if not real_number(getattr(self, name)):
                raise ValueError(f"{name} must be a finite number, got {getattr(self, name)!r}")
        for name in ("sync", "clean", "normalise", "outlier_by_class"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.pad not in ("edge", "zero"):
            raise ValueError(f"unknown pad mode {self.pad!r}: expected 'edge' or 'zero'")

    @property
    def fitted(self) -> bool:
        return hasattr(self, "channels_")

    def __sklearn_is_fitted__(self) -> bool:
        return self.fitted

    @property
    def steps(self) -> int | None:
        """Time steps of the output: ``segments`` with PAA, else ``length``; None while lengths vary."""
        return self.segments if self.segments is not None else self.length

    @property
    def output_shape(self) -> tuple[int, int] | None:
        """(L, C) of :meth:`transform_episode`, or None while lengths vary (no length, no PAA)."""
        self._check_fitted()
        return None if self.steps is None else (self.steps, len(self.channels_))

    def _check_fitted(self) -> None:
        if not self.fitted:
            raise NotFittedError("the pipeline is not fitted: call fit() on training data first")

    # ----------------------------------------------------------------- steps
    def _sync(self, episode: Episode) -> Episode:
        return synchronise(
            episode,
            self.contact_threshold,
            self.contact_k,
            self.baseline_samples,
            self.min_contact_samples,
        )

    def _shape(self, x: np.ndarray) -> np.ndarray:
        """Fixed length then PAA of a (T, C) array of the chosen channels; float64."""
        if self.length is not None:
            x = fix_length(x, self.length, self.pad)
        if self.segments is not None:
            return paa(x, self.segments)
        return np.asarray(x, dtype=np.float64)

    def _finish(self, x: np.ndarray) -> np.ndarray:
        return (self.normaliser_.transform(x) if self.normalise else x).astype(np.float32)

    def _shaped_episode(self, episode: Episode) -> np.ndarray:
        missing = [c for c in self.channels_ if c not in episode.channels]
        if missing:
            raise ValueError(f"episode {episode.id}: missing channels {missing}")
        if self.sync:
            episode = self._sync(episode)
        return self._shape(episode.select(self.channels_).signals)

    # ----------------------------------------------------------------- fit / transform
    def fit(self, dataset: Dataset, y: None = None) -> Pipeline:
        """Fit on training episodes: clean outliers (if ``clean``), then the normaliser.

        Every training episode must hold finite values in the channels read, and come into
        contact when ``sync`` is on; those that do not are named in the error (a
        :class:`~collar_gym.data.DataError` for values, a ValueError for contact).
        :attr:`report_` holds the outlier report, :attr:`kept_ids_` the ids the normaliser
        was fitted on.

        :param dataset: the training part only.
        :param y: unused (scikit-learn's signature): the labels come with the episodes.
        :return: self.
        """
        self._fit(dataset)
        return self

    def fit_transform(self, dataset: Dataset, y: None = None) -> np.ndarray:
        """``fit(dataset).transform(dataset)``: every episode, none removed, float32 (N, L, C).

        For the training input, which leaves out the episodes outlier cleaning removed,
        use :meth:`fit_select`.

        :param y: unused (scikit-learn's signature).
        """
        return self.fit(dataset).transform(dataset)

    def fit_select(self, dataset: Dataset) -> tuple[np.ndarray, np.ndarray]:
        """Fit on ``dataset`` and transform the episodes kept by outlier cleaning.

        :return: ``(X, y)``: float32 (N_kept, L, C) and the class indices of the kept
            episodes (outlier cleaning may remove some, so ``y`` comes with ``X``).
        """
        kept, shaped = self._fit(dataset)
        return self._stack([self._finish(s) for s in shaped]), kept.labels

    def _stack(self, out: list[np.ndarray]) -> np.ndarray:
        shapes = {o.shape for o in out}
        if len(shapes) > 1:
            raise ValueError(f"outputs differ in shape {sorted(shapes)}: set length or segments")
        if not out:
            shape = self.output_shape or (0, len(self.channels_))
            return np.zeros((0, *shape), dtype=np.float32)
        return np.stack(out)

    def _fit(self, dataset: Dataset) -> tuple[Dataset, list[np.ndarray]]:
        """Fit, and return the kept episodes with their shaped (un-normalised) arrays."""
        self._check_params()
        if len(dataset) == 0:
            raise ValueError("cannot fit the pipeline on an empty dataset")
        channel_sets = {e.channels for e in dataset}
        if len(channel_sets) != 1:
            raise ValueError(f"episodes have different channels: {sorted(channel_sets)}")
        input_channels = dataset.channels
        channels = resolve_channels(self.channels, input_channels)
        self._check_finite(dataset, channels)
        if self.sync:
            synced, failures = [], []
            for e in dataset:
                try:
                    synced.append(self._sync(e))
                except ValueError as err:
                    failures.append(str(err))
            if failures:
                raise ValueError(
                    f"{len(failures)} of {len(dataset)} training episodes cannot be synchronised (remove them, "
                    "lower contact_threshold, or use sync=False):\n" + "\n".join(failures)
                )
            dataset = Dataset(synced, dataset.root)
        report = None
        if self.clean:
            dataset, report = clean_outliers(
                dataset, channels, self.outlier_threshold, self.outlier_by_class
            )
            if len(dataset) == 0:
                raise ValueError(f"outlier cleaning removed every training episode:\n{report}")
        shaped = [self._shape(e.select(channels).signals) for e in dataset]
        self.normaliser_ = Normaliser().fit(shaped)
        self.input_channels_, self.channels_ = tuple(input_channels), tuple(channels)
        self.report_, self.kept_ids_ = report, dataset.ids
        return dataset, shaped

    @staticmethod
    def _check_finite(dataset: Dataset, channels: Sequence[str]) -> None:
        """Refuse training episodes with NaN or infinite values in the channels read: one such
        value would make the channel's statistics NaN, and with them every output."""
        idx = [dataset.channels.index(c) for c in channels]
        bad = []
        for e in dataset:
            found = non_finite(e.signals[:, idx])
            if found is not None:
                count, row, col = found
                bad.append(
                    f"episode {e.id}: {count} NaN or infinite values, the first at sample "
                    f"{row} of channel {channels[col]}"
                )
        if bad:
            raise DataError(
                f"{len(bad)} of {len(dataset)} training episodes have NaN or infinite values:\n"
                + "\n".join(bad),
                path=dataset.root,
            )

    def transform_episode(self, episode: Episode) -> np.ndarray:
        """One episode as the models see it: float32 (L, C)."""
        self._check_fitted()
        return self._finish(self._shaped_episode(episode))

    def transform(self, dataset: Dataset | Sequence[Episode]) -> np.ndarray:
        """Every episode, none removed: float32 (N, L, C), in the dataset's order.

        :raises ValueError: when the outputs differ in length (no ``length`` and no PAA),
            or an episode cannot be synchronised (named in the error).
        """
        self._check_fitted()
        return self._stack([self.transform_episode(e) for e in dataset])

    def _stream_channels(self, channels: Sequence[str] | None) -> tuple[str, ...]:
        """The names of a stream's columns (None: the fitted input channels), refused when
        they lack a channel the pipeline reads (and the forces, when it synchronises)."""
        self._check_fitted()
        names = tuple(self.input_channels_ if channels is None else channels)
        needed = self.channels_ + (FORCE_CHANNELS if self.sync else ())
        missing = sorted({c for c in needed if c not in names})
        if missing:
            raise ValueError(f"the stream lacks channels {missing}")
        return names

    def _contact(self, signals: np.ndarray, channels: Sequence[str]) -> int | None:
        idx = [list(channels).index(c) for c in FORCE_CHANNELS]
        return first_contact_index(
            signals[:, idx],
            self.contact_threshold,
            self.contact_k,
            self.baseline_samples,
            self.min_contact_samples,
        )

    def transform_prefix(
        self, signals: np.ndarray, channels: Sequence[str] | None = None, pad: bool = True
    ) -> np.ndarray:
        """The model input for the stream seen so far (the first ``t`` samples of an episode).

        The prefix is synchronised like a whole episode (the contact detector is causal,
        so it finds the same contact once it has been passed by ``min_contact_samples``).

        - ``pad=True`` (for fixed-input models: MLP, CNN, Transformer, ViT): the prefix is
          treated as a short episode, padded to ``length`` as the pipeline's ``pad`` says
          (its last sample by default), so the output has the shape of
          :meth:`transform_episode`; the partial segment at its end averages the samples it
          holds with that padding. Before contact the output is the training mean of every
          channel (zeros when normalised). Not what the online scorer and prefix
          augmentation feed a model: they hold the last complete row
          (:func:`classifiers.estimator.hold_after`), the rows of ``pad=False``.
        - ``pad=False`` (for causal models: LSTM, causal convolutions): only the segments
          whose span has been fully seen, ``L' = floor(min(t', length) * segments / length)``
          rows for ``t'`` samples after contact; they equal the first ``L'`` rows of
          :meth:`transform_episode` of the whole episode. Before contact, ``(0, C)``.

        :param signals: (t, C_in) samples since the start of the recording.
        :param channels: the names of the columns of ``signals``; None: the channels the
            pipeline was fitted on (:attr:`input_channels_`).
        :param pad: see above.
        :return: float32 array (L, C) with ``pad=True``, (L', C) with ``pad=False``.
        """
        names = self._stream_channels(channels)
        signals = np.asarray(signals)
        if signals.ndim != 2 or signals.shape[1] != len(names):
            raise ValueError(
                f"expected signals of shape (t, {len(names)}) for {list(names)}, got {signals.shape}"
            )
        start = self._contact(signals, names) if self.sync else 0
        x = signals[:, [names.index(c) for c in self.channels_]]
        if start is None or len(x) == 0:
            if not pad:
                return np.zeros((0, len(self.channels_)), dtype=np.float32)
            mean = np.broadcast_to(self.normaliser_.mean_, (self.steps or 0, len(self.channels_)))
            return self._finish(mean)
        x = x[start:]
        if pad:
            return self._finish(self._shape(x))
        if self.segments is None:
            seen = x if self.length is None else x[: self.length]
            return self._finish(np.asarray(seen, dtype=np.float64))
        if self.length is None:
            raise ValueError("pad=False with PAA needs a fixed length to know the segment width")
        return self._finish(self._shape(x)[: complete_rows(self, len(x))])

    # ----------------------------------------------------------------- persistence
    def to_dict(self) -> dict[str, Any]:
        """Parameters and fitted state, JSON-ready; :meth:`from_dict` restores it exactly."""
        state = None
        if self.fitted:
            state = {
                "input_channels": list(self.input_channels_),
                "channels": list(self.channels_),
                "normaliser": self.normaliser_.to_dict(),
                "report": None if self.report_ is None else self.report_.to_dict(),
                "kept_ids": list(self.kept_ids_),
            }
        return {"format_version": FORMAT_VERSION, "params": self._json_params(), "state": state}

    def _json_params(self) -> dict[str, Any]:
        """:meth:`get_params` in JSON types (numpy numbers and tuples as given are allowed)."""
        params = self.get_params()
        for name, value in params.items():
            if isinstance(value, np.generic):
                params[name] = value.item()
        if not isinstance(params["channels"], str):
            params["channels"] = list(params["channels"])
        return params

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Pipeline:
        """A pipeline restored from :meth:`to_dict`.

        :raises ValueError: for another format version, bad parameters, or a fitted state
            whose normaliser does not hold one finite mean and positive std per channel.
        """
        version = data.get("format_version")
        if version != FORMAT_VERSION:
            raise ValueError(
                f"unsupported pipeline format version {version!r}: expected {FORMAT_VERSION}"
            )
        pipe = cls(**data["params"])
        state = data["state"]
        if state is not None:
            pipe.input_channels_ = tuple(state["input_channels"])
            pipe.channels_ = tuple(state["channels"])
            pipe.normaliser_ = Normaliser.from_dict(state["normaliser"])
            width = len(pipe.normaliser_.mean_) if pipe.normaliser_.fitted else 0
            if width != len(pipe.channels_):
                raise ValueError(
                    f"the normaliser has {width} channels, the pipeline "
                    f"{len(pipe.channels_)} ({list(pipe.channels_)})"
                )
            pipe.report_ = (
                None if state["report"] is None else OutlierReport.from_dict(state["report"])
            )
            pipe.kept_ids_ = list(state["kept_ids"])
        return pipe

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON (floats are written so that they read back exactly)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=1))
        return path

    @classmethod
    def load(cls, path: str | Path) -> Pipeline:
        """Read a pipeline written by :meth:`save`.

        :raises DataError: naming the file when it is missing or not a saved pipeline.
        """
        path = Path(path)
        try:
            data = json.loads(path.read_text())
            return cls.from_dict(data)
        except FileNotFoundError:
            raise DataError("no such pipeline file", path=path) from None
        except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as err:
            raise DataError(f"not a saved collar-gym pipeline ({err})", path=path) from None
