"""A trained classifier saved and loaded together with everything needed to apply it.

An artifact is one folder:

- ``artifact.json``: format version, model name and hyperparameters, the estimator's
  settings, the fitted input shape, class labels, class names, the input channels, the
  sample period and the training class priors;
- ``model.pt``: the PyTorch ``state_dict`` of the fitted model;
- ``pipeline.json``: the fitted pre-processing (:class:`collar_gym.preprocessing.Pipeline`).

``artifact.json`` records the SHA-256 of ``model.pt``, of ``pipeline.json`` and of its own
fields (format 3); loading checks them before reading either, that no field is missing and
that every weight is finite, so a truncated, emptied, overwritten, edited or corrupted file
is an :class:`ArtifactError` naming it, never a model that loads and predicts wrong numbers.

A save writes the folder whole beside its place and renames it there, so a save that stops
midway (killed, disk full) leaves the earlier artifact, or none, never a mix of two.

Applying an artifact to episodes checks that they carry the channels it needs and were
sampled at its period; a mismatch is an error that names it.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from classifiers.estimator import TimeSeriesClassifier, resolve_device
from classifiers.models import build_model
from collar_gym.data import CLASSES, DataError, Dataset, Episode
from collar_gym.preprocessing.pipeline import Pipeline
from collar_gym.preprocessing.sync import FORCE_CHANNELS

#: Version of the saved layout; bumped when it changes (2: the files' SHA-256 recorded;
#: 3: that of ``artifact.json``'s own fields too).
FORMAT_VERSION = 3
#: Older layouts that still load (1: without checksums; 2: without the fields' checksum).
READABLE_VERSIONS = (1, 2, 3)
#: The files whose SHA-256 ``artifact.json`` records.
CHECKED_FILES = ("model.pt", "pipeline.json")
#: The files of an artifact's folder.
ARTIFACT_FILES = ("artifact.json", *CHECKED_FILES)
#: The key of ``artifact.json``'s ``sha256`` that holds the hash of its other fields.
FIELDS_KEY = "fields"
#: What ``artifact.json`` must hold for the artifact to be rebuilt.
REQUIRED_FIELDS = (
    "model", "params", "settings", "length", "n_channels", "classes", "class_names",
    "period", "priors", "meta",
)  # fmt: skip
#: Relative tolerance on the sample period (1 %): a 12 ms recording is not a 10 ms one.
PERIOD_RTOL = 0.01
_SETTINGS = (
    "epochs",
    "batch_size",
    "lr",
    "patience",
    "val_fraction",
    "treatment",
    "prefix_augmentation",
    "seed",
)


class ArtifactError(DataError):
    """A saved artifact that cannot be used as it is: the message names the file and why."""


def _fields_sha256(info: dict[str, Any]) -> str:
    """SHA-256 of ``artifact.json``'s fields but its checksums, in a canonical JSON text."""
    fields = {k: v for k, v in info.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes, hex."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def _check_file(path: Path, expected: str | None) -> None:
    """Refuse a missing, empty or changed file (``expected``: its recorded SHA-256, if any)."""
    if not path.is_file():
        raise ArtifactError("missing: the artifact is incomplete", path=path)
    if path.stat().st_size == 0:
        raise ArtifactError("the file is empty: the artifact was not written completely", path=path)
    if expected is not None and file_sha256(path) != expected:
        raise ArtifactError(
            "its SHA-256 differs from the one recorded in artifact.json: the file was truncated, "
            "overwritten or corrupted after it was saved (save or copy the artifact again)",
            path=path,
        )


def _json_weights(clf: TimeSeriesClassifier) -> None | str | list[float]:
    """The classifier's ``class_weight`` as JSON: None, a name, or one weight per class."""
    cw = clf.class_weight
    if cw is None or isinstance(cw, str):
        return cw
    if isinstance(cw, dict):
        return [float(cw.get(c, 1.0)) for c in clf.classes_.tolist()]
    return np.asarray(cw, dtype=np.float64).tolist()


class Artifact:
    """A fitted classifier with its fitted pre-processing, channels, period and class names.

    :param classifier: a fitted :class:`~classifiers.TimeSeriesClassifier` whose input shape
        is the pipeline's output shape.
    :param pipeline: the fitted pre-processing the classifier was trained behind.
    :param period: the sample period of the training data, in seconds.
    :param priors: training class frequencies, one per name of ``class_names`` (the online
        scorer's belief before any input); None: uniform.
    :param class_names: names of the class codes, :data:`~collar_gym.data.CLASSES` by default.
    :param meta: free JSON-ready metadata (data source, study run...).
    """

    def __init__(
        self,
        classifier: TimeSeriesClassifier,
        pipeline: Pipeline,
        period: float,
        priors: Sequence[float] | None = None,
        class_names: Sequence[str] = CLASSES,
        meta: dict[str, Any] | None = None,
    ) -> None:
        if not hasattr(classifier, "model_"):
            raise ValueError("the classifier is not fitted: fit it before making an artifact")
        if not pipeline.fitted:
            raise ValueError("the pipeline is not fitted: fit it on the training data first")
        shape = pipeline.output_shape
        if shape != (classifier.length_, classifier.n_channels_):
            raise ValueError(
                f"the pipeline gives inputs of shape {shape}, the classifier was fitted on "
                f"{(classifier.length_, classifier.n_channels_)}"
            )
        self.class_names = tuple(class_names)
        codes = [int(c) for c in classifier.classes_]
        if any(c not in range(len(self.class_names)) for c in codes):
            raise ValueError(
                f"classifier labels {codes} are not codes of the classes {list(self.class_names)}"
            )
        if period <= 0:
            raise ValueError(f"sample period must be positive, got {period}")
        k = len(self.class_names)
        p = np.full(k, 1.0 / k) if priors is None else np.asarray(priors, dtype=np.float64)
        if p.shape != (k,) or np.any(p < 0) or not np.isclose(p.sum(), 1.0):
            raise ValueError(f"priors must be {k} non-negative numbers summing to 1, got {p}")
        self.classifier = classifier
        self.pipeline = pipeline
        self.period = float(period)
        self.priors = p
        self.meta = dict(meta or {})

    # -- what it needs ---------------------------------------------------------------
    @property
    def channels(self) -> tuple[str, ...]:
        """The channels the model reads, in order."""
        return self.pipeline.channels_

    @property
    def required_channels(self) -> tuple[str, ...]:
        """The channels an episode must carry: the model's, plus the forces synchronisation reads."""
        extra = [c for c in FORCE_CHANNELS if self.pipeline.sync and c not in self.channels]
        return self.channels + tuple(extra)

    @property
    def model_name(self) -> str:
        return self.classifier.model

    @property
    def n_params(self) -> int:
        return self.classifier.n_params_

    def check_episode(self, episode: Episode) -> None:
        """Raise a ValueError naming the mismatch if ``episode`` lacks a channel or has another period."""
        missing = [c for c in self.required_channels if c not in episode.channels]
        if missing:
            raise ValueError(
                f"episode {episode.id}: channels {missing} missing; the classifier needs "
                f"{list(self.required_channels)}, the episode has {list(episode.channels)}"
            )
        steps = np.diff(episode.time)
        measured = float(np.median(steps)) if len(steps) else episode.period
        for what, value in (("nominal", episode.period), ("measured", measured)):
            if abs(value - self.period) > PERIOD_RTOL * self.period:
                raise ValueError(
                    f"episode {episode.id}: {what} sample period {value * 1000:.4g} ms; the classifier "
                    f"was trained on data sampled every {self.period * 1000:.4g} ms"
                )

    # -- scoring ---------------------------------------------------------------------
    def expand(self, proba: np.ndarray) -> np.ndarray:
        """Classifier probabilities (columns ``classes_``) as one column per class name (0 for unseen)."""
        out = np.zeros((len(proba), len(self.class_names)))
        out[:, self.classifier.classes_.astype(int)] = proba
        return out

    def transform(self, data: Dataset | Sequence[Episode] | Episode) -> np.ndarray:
        """Episodes checked and pre-processed into model inputs, float32 (N, L, C)."""
        episodes = [data] if isinstance(data, Episode) else list(data)
        for e in episodes:
            self.check_episode(e)
        return self.pipeline.transform(episodes)

    def predict_proba(self, data: Dataset | Sequence[Episode] | Episode) -> np.ndarray:
        """Probabilities (N, n_classes) of whole episodes, columns in ``class_names`` order."""
        return self.expand(self.classifier.predict_proba(self.transform(data)))

    def predict(self, data: Dataset | Sequence[Episode] | Episode) -> np.ndarray:
        """The most probable class code of each episode."""
        return self.predict_proba(data).argmax(axis=1)

    def fingerprint(self) -> str:
        """SHA-256 of what the artifact computes: its weights, its pre-processing, its period
        and priors (the same for a saved artifact and the one loaded from it)."""
        h = hashlib.sha256()
        for name, tensor in self.classifier.model_.state_dict().items():
            h.update(name.encode())
            h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
        fixed = {"pipeline": self.pipeline.to_dict(), "period": self.period,
                 "priors": np.asarray(self.priors).tolist(), "channels": list(self.channels)}  # fmt: skip
        h.update(json.dumps(fixed, sort_keys=True, default=str).encode())
        return h.hexdigest()

    # -- persistence -------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the artifact folder; returns its path.

        The files are written into a temporary folder beside ``path``, which is then renamed
        into place: a save that stops midway leaves ``path`` as it was. An earlier artifact
        there is replaced whole.

        :param path: the artifact's folder: new, empty, or holding an earlier artifact.
        :raises FileExistsError: when ``path`` is a file, or a folder holding other files
            than an artifact's (named), which the replacement would delete.
        """
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise FileExistsError(f"{path} is a file: an artifact is a folder")
        held = sorted(p.name for p in path.iterdir()) if path.is_dir() else []
        other = [name for name in held if name not in ARTIFACT_FILES]
        if other:
            raise FileExistsError(
                f"{path} holds {other}: expected a new or empty folder, or one of an earlier "
                f"artifact ({', '.join(ARTIFACT_FILES)}), which the save replaces"
            )
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)  # left by a killed process of this pid
        tmp.mkdir(parents=True)
        try:
            self._write(tmp)
            if path.is_dir() and any(path.iterdir()):
                aside = tmp.with_name(f"{tmp.name}-earlier")
                path.rename(aside)  # the earlier artifact out of the way, whole
                tmp.rename(path)
                shutil.rmtree(aside)
            else:
                tmp.replace(path)  # replaces an empty folder too
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        return path

    def _write(self, path: Path) -> None:
        """Write the artifact's files into the folder ``path``, ``artifact.json`` last."""
        clf = self.classifier
        info = {
            "format_version": FORMAT_VERSION,
            "model": clf.model,
            "params": dict(clf.params or {}),
            "settings": {k: getattr(clf, k) for k in _SETTINGS}
            | {"class_weight": _json_weights(clf)},
            "length": int(clf.length_),
            "n_channels": int(clf.n_channels_),
            "classes": [int(c) for c in clf.classes_],
            "class_names": list(self.class_names),
            "channels": list(self.channels),
            "period": self.period,
            "priors": self.priors.tolist(),
            "n_params": int(clf.n_params_),
            "meta": self.meta,
        }
        torch.save({k: v.cpu() for k, v in clf.model_.state_dict().items()}, path / "model.pt")
        self.pipeline.save(path / "pipeline.json")
        info["sha256"] = {name: file_sha256(path / name) for name in CHECKED_FILES}
        info["sha256"][FIELDS_KEY] = _fields_sha256(info)
        (path / "artifact.json").write_text(json.dumps(info, indent=1))

    @classmethod
    def load(cls, path: str | Path, device: str = "cpu") -> Artifact:
        """Read an artifact folder written by :meth:`save`.

        :param device: where the model runs (``"cpu"`` by default: online scoring is batch 1).
        :raises ArtifactError: (a :class:`DataError`) naming the file when the folder is not
            a saved artifact or a file of it is missing, empty, changed since it was saved
            (its SHA-256; ``artifact.json``'s own fields too), unreadable, lacks a field, or
            holds non-finite weights.
        """
        path = Path(path)
        info_path = path / "artifact.json"
        try:
            info = json.loads(info_path.read_text())
        except FileNotFoundError:
            raise ArtifactError(
                "no artifact.json: not a saved classifier artifact", path=path
            ) from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise ArtifactError(f"not valid JSON ({err})", path=info_path) from None
        version = info.get("format_version") if isinstance(info, dict) else None
        if version not in READABLE_VERSIONS:
            raise ArtifactError(
                f"unsupported artifact format {version!r}: expected one of {list(READABLE_VERSIONS)}",
                path=info_path,
            )
        missing = [k for k in REQUIRED_FIELDS if k not in info]
        if missing:
            raise ArtifactError(
                f"no {', '.join(missing)}: expected the fields {list(REQUIRED_FIELDS)}",
                path=info_path,
            )
        recorded = info.get("sha256", {}) if version >= 2 else {}
        if version >= 3 and recorded.get(FIELDS_KEY) != _fields_sha256(info):
            raise ArtifactError(
                "its fields (priors, period, channels...) differ from those saved (their "
                "SHA-256 recorded in it): the file was edited or damaged; save the artifact again",
                path=info_path,
            )
        for name in CHECKED_FILES:
            _check_file(path / name, recorded.get(name))
        pipeline = Pipeline.load(path / "pipeline.json")
        dev = resolve_device(device)
        clf = TimeSeriesClassifier(
            model=info["model"], params=info["params"], device=device, **info["settings"]
        )
        model = build_model(
            info["model"], info["params"], info["n_channels"], info["length"], len(info["classes"])
        )
        weights = path / "model.pt"
        try:
            state = torch.load(weights, map_location=dev, weights_only=True)
        except Exception as err:  # noqa: BLE001 - a damaged file fails in many ways (EOFError...)
            raise ArtifactError(
                f"not a readable PyTorch weights file ({type(err).__name__}: {err})", path=weights
            ) from None
        if not isinstance(state, dict):
            raise ArtifactError("not a state_dict of model weights", path=weights)
        bad = [k for k, v in state.items() if not torch.is_tensor(v) or not torch.isfinite(v).all()]
        if bad:
            raise ArtifactError(f"weights {bad} are not finite (NaN or infinite)", path=weights)
        try:
            model.load_state_dict(state)
        except (RuntimeError, KeyError) as err:
            raise ArtifactError(
                f"weights do not fit the saved model ({err})", path=weights
            ) from None
        clf.model_ = model.to(dev).eval()
        clf.classes_ = np.asarray(info["classes"])
        clf.length_, clf.n_channels_ = info["length"], info["n_channels"]
        return cls(clf, pipeline, info["period"], info["priors"], info["class_names"], info["meta"])


def train_artifact(
    train: Dataset,
    classifier: TimeSeriesClassifier,
    pipeline: Pipeline | None = None,
    meta: dict[str, Any] | None = None,
) -> Artifact:
    """Fit ``pipeline`` (default :class:`Pipeline()`) and ``classifier`` on training episodes.

    :param train: the training episodes only (one sample period).
    :return: the artifact, its priors the class frequencies of the episodes kept by the pipeline.
    """
    pipeline = pipeline or Pipeline()
    period = training_period(train)
    X, y = pipeline.fit_select(train)
    classifier.fit(X, y)
    return Artifact(classifier, pipeline, period, class_priors(y), CLASSES, meta)


def training_period(train: Dataset) -> float:
    """The sample period of the training episodes, which an artifact keeps: their median,
    with every episode's within :data:`PERIOD_RTOL` of it (what :meth:`Artifact.check_episode`
    accepts of an episode to score).

    :raises ValueError: when some stray further (a model learns one sampling rate).
    """
    periods = np.array([e.period for e in train])
    period = float(np.median(periods))
    off = sorted({float(p) for p in periods if abs(p - period) > PERIOD_RTOL * period})
    if off:
        raise ValueError(
            f"training episodes have sample periods {[round(p * 1000, 4) for p in off]} ms beside "
            f"the median {period * 1000:.4g} ms: resample them to one period first"
        )
    return period


def class_priors(labels: np.ndarray) -> np.ndarray:
    """The frequency of each class of :data:`~collar_gym.data.CLASSES` among ``labels``."""
    labels = np.asarray(labels, dtype=np.int64)
    if labels.size == 0:
        raise ValueError("class priors of no labels: expected at least one training episode")
    return np.bincount(labels, minlength=len(CLASSES)) / labels.size
