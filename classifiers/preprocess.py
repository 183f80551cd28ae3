"""The study's pre-processing, fitted to the data at hand before any trial starts.

The paper's pipeline (:class:`~collar_gym.preprocessing.Pipeline`) is tuned to the
collar recordings: synchronise at the first contact, fix the length to 5000 samples
(60 s at 12 ms), PAA to 200 segments, clean outliers. Other recordings may not take those
values (a series that starts in contact has no free-air baseline to find the contact in;
15 samples padded to 5000 are mostly padding). :func:`resolve_preprocessing` checks
each step against the training part and either

- keeps the value (asked for, or the default when the data takes it),
- chooses one automatically where a default does not fit, and says so in
  :attr:`Preprocessing.notes` (the study prints them and writes them to the report):
  ``length`` becomes the shortest training episode when the median training episode is
  under half the default length, and a default number of PAA segments larger than the
  length becomes the length;
- or refuses with a one-line :class:`ConfigError` naming the option to change (the
  command line's ``--no-sync``, ``--length``, ``--no-clean``...), before anything trains.

Values asked for explicitly are never changed: ``length="auto"`` asks for the shortest
training episode.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from collar_gym.data import Dataset, resolve_channels
from collar_gym.preprocessing import (
    DEFAULT_LENGTH,
    DEFAULT_SEGMENTS,
    Pipeline,
    clean_outliers,
    synchronise,
)

#: The steps the study resolves, as the paper runs them (sync, cleaning), with the Pipeline's
#: default numbers where the paper gives none (length, segments).
PAPER_PREPROCESSING: dict[str, Any] = {
    "sync": True,
    "length": DEFAULT_LENGTH,
    "segments": DEFAULT_SEGMENTS,
    "clean": True,
}
#: The default length is kept while the median training episode is at least this share of it.
AUTO_LENGTH_SHARE = 0.5


class ConfigError(ValueError):
    """A study configuration the data cannot take; the one-line message names the option."""


@dataclass(frozen=True)
class Preprocessing:
    """The pre-processing a study uses.

    :param params: :class:`~collar_gym.preprocessing.Pipeline` keyword arguments, every
        resolved step included (JSON-ready; the studies record them).
    :param notes: each automatic choice, said in words.
    """

    params: dict[str, Any]
    notes: tuple[str, ...] = field(default_factory=tuple)

    def describe(self) -> str:
        """One line: every step and every automatic choice."""
        p = self.params
        length = "each episode's own length" if p["length"] is None else f"length {p['length']}"
        segments = "no PAA" if p["segments"] is None else f"PAA to {p['segments']} segments"
        steps = [
            f"sync {'on' if p['sync'] else 'off'}",
            length,
            segments,
            f"outlier cleaning {'on' if p['clean'] else 'off'}",
        ]
        steps += [f"{k}={v!r}" for k, v in p.items() if k not in PAPER_PREPROCESSING]
        line = ", ".join(steps)
        return line + (f" ({'; '.join(self.notes)})" if self.notes else "")


def resolve_preprocessing(
    train: Dataset,
    requested: dict[str, Any] | None = None,
    defaults: dict[str, Any] | None = None,
    inputs: Sequence[str] = ("ft",),
) -> Preprocessing:
    """The pre-processing for ``train``: the requested values, else defaults fitted to the data.

    :param train: the training part.
    :param requested: Pipeline keywords asked for explicitly (kept as they are);
        ``length`` may be ``"auto"`` (the shortest training episode).
    :param defaults: the profile's defaults over the paper's (adapted when the data needs it).
    :param inputs: the input sets the study runs; the pipeline is fitted once on each.
    :raises ConfigError: one line naming the option, when the data cannot take the choice.
    """
    requested = dict(requested or {})
    params = {**PAPER_PREPROCESSING, **(defaults or {}), **requested}
    if len(train) == 0:
        raise ConfigError("the training part has no episodes")
    length, segments = params["length"], params["segments"]
    if not (length is None or length == "auto" or (isinstance(length, int) and length >= 1)):
        raise ConfigError(f"--length {length!r}: expected a positive number of samples or 'auto'")
    if not (segments is None or (isinstance(segments, int) and segments >= 1)):
        raise ConfigError(f"--segments {segments!r}: expected a positive number of segments")
    try:  # the other keywords, checked as the Pipeline checks them
        probe = Pipeline(**{**params, "length": None})
    except (TypeError, ValueError) as error:
        raise ConfigError(f"pre-processing {params}: {error}") from None
    lengths = _lengths(train, probe, asked="sync" in requested)
    notes: list[str] = []
    shortest, median = int(lengths.min()), float(np.median(lengths))
    which = "the shortest training episode" + (" after synchronisation" if params["sync"] else "")
    which += " that outlier cleaning keeps" if params["clean"] else ""
    if length == "auto":
        params["length"] = shortest
        notes.append(f"length auto: {shortest}, {which}")
    elif "length" not in requested and length is not None and median < AUTO_LENGTH_SHARE * length:
        params["length"] = shortest
        notes.append(
            f"length {shortest} chosen automatically, {which}: "
            f"the default {length} would be mostly padding (median episode {median:.0f} samples); "
            "--length sets it"
        )
    length, segments = params["length"], params["segments"]
    if segments is not None and length is not None and segments > length:
        if "segments" in requested:
            notes.append(f"{segments} PAA segments of {length} samples repeat samples (as asked)")
        else:
            params["segments"] = length
            notes.append(
                f"PAA to {length} segments chosen automatically: the default {segments} is more "
                f"than the {length} samples; --segments sets it"
            )
    resolved = Preprocessing(params, tuple(notes))
    for channels in inputs:  # the whole fit once, so that no trial fails on the data
        try:
            Pipeline(channels=channels, **params).fit(train)
        except ValueError as error:
            first = str(error).splitlines()[0]
            hint = "; --no-clean turns outlier cleaning off" if "outlier" in first else ""
            raise ConfigError(
                f"the pre-processing ({resolved.describe()}) cannot be fitted on the training "
                f"part with inputs {channels!r}: {first}{hint}"
            ) from None
    return resolved


def _lengths(train: Dataset, probe: Pipeline, asked: bool) -> np.ndarray:
    """Training episodes' lengths after synchronisation (when on), of those outlier cleaning
    keeps (when on: a recording cut short that cleaning removes must not set the length of
    all); a clear error when synchronisation fails."""
    if not probe.sync:
        return _kept_lengths(train, probe)
    synced, failures = [], []
    for e in train:
        try:
            synced.append(
                synchronise(
                    e,
                    probe.contact_threshold,
                    probe.contact_k,
                    probe.baseline_samples,
                    probe.min_contact_samples,
                )
            )
        except ValueError as error:
            failures.append(str(error).splitlines()[0])
    if failures:
        why = "--sync was asked, but " if asked else "synchronisation is on by default, but "
        raise ConfigError(
            f"{why}{len(failures)} of {len(train)} training episodes have no detectable first "
            f"contact (e.g. {failures[0]}); recordings that start in contact or never touch "
            "cannot be synchronised: pass --no-sync (sync=False), or remove those episodes"
        )
    return _kept_lengths(Dataset(synced, train.root), probe)


def _kept_lengths(episodes: Dataset, probe: Pipeline) -> np.ndarray:
    if probe.clean:
        try:
            channels = resolve_channels(probe.channels, episodes.channels)
        except ValueError as error:
            raise ConfigError(f"channels {probe.channels!r}: {error}") from None
        kept, _ = clean_outliers(
            episodes, channels, probe.outlier_threshold, probe.outlier_by_class
        )
        episodes = kept if len(kept) else episodes  # none kept: the fit says so, naming why
    return np.array([len(e) for e in episodes])
