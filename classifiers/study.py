"""The paper's study from one call: search every (model, treatment, inputs), retrain, report.

For each combination of the grid, :func:`run_study` runs (or resumes) its Optuna study on
the training part of the fixed stratified 80/20 split, takes the best complete trial,
retrains that configuration on the whole training part and scores it once on the test
part. It writes to the output folder:

- ``results.json``: ``{"runs": [{"model", "treatment", "inputs", "params", "n_params",
  "cv": {metric: [per-fold values]}, "test": {metric: value}}]}``, metrics as in
  :func:`classifiers.metrics.task_metrics` (``confusion`` included, as lists);
- ``report.md`` with the paper's tables, paired t-tests and the difficulty check, the bar
  plot ``mounted_precision.png`` and ``confusion/<run>.png`` (:mod:`classifiers.report`);
- ``models/<run>/``: each retrained classifier as an :class:`~classifiers.artifacts.Artifact`;
- ``optuna.db``: the studies, unless another ``storage`` is given.

With ``workers > 1`` the searches run in that many worker processes
(:mod:`classifiers.workers`); the retraining and the report run once, in the calling
process, after every study holds its target (``run_study(..., search=False)`` runs them alone).

Profiles
--------
``paper``: the full grid, 5 models x 4 treatments x 2 input sets, 100 trials of 10 folds,
the estimator's default training (up to 100 epochs, early stopping) and the pipeline's
default pre-processing (synchronised, 5000 samples, PAA to 200 segments, outliers cleaned),
adapted where the data cannot take it (:mod:`classifiers.preprocess`: the choice is printed
and written to the report).

``quick``: a look at the whole pipeline on 2 CPU cores in well under an hour: the 5 models
x {original, balanced} x F/T, 3 trials of 3 folds each, at most 10 epochs, PAA to 50
segments, and a budget of 100 k parameters per configuration (Table 1 reaches tens of
millions: a 10 x 2048 MLP alone trains for minutes per fold on a shared CPU; larger draws
are redrawn untrained). Of the 3 trials the first is the model's default configuration and
the others are random draws from Table 1 (TPE starts after 10), so ``quick`` shows the
pipeline and the data's difficulty, not tuned models.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from classifiers.artifacts import Artifact, class_priors, training_period
from classifiers.cv import RunSpec, train_and_score
from classifiers.metrics import JAMMED_RECALL, MOUNTED_PRECISION, undefined_metrics
from classifiers.models import MODELS
from classifiers.preprocess import ConfigError, Preprocessing, resolve_preprocessing
from classifiers.report import CONFUSION_DIR, write_report
from classifiers.report_findings import too_easy
from classifiers.report_runs import run_key
from classifiers.search import (
    OBJECTIVES,
    SearchSettings,
    best_trial,
    n_finished,
    recorded_settings,
    refuse_other_settings,
)
from classifiers.storage import Heartbeat, open_storage, shown_url
from classifiers.treatments import TREATMENTS
from classifiers.workers import Source, WorkerJob, grid_studies, run_workers
from collar_gym.data import CHANNEL_GROUPS, Dataset

INPUT_SETS: tuple[str, ...] = ("ft", "ft+rot")


@dataclass(frozen=True)
class StudyConfig:
    """What a study runs.

    :param models: model names.
    :param treatments: imbalance treatments.
    :param inputs: channel groups (``ft``, ``ft+rot``).
    :param trials: finished trials per study (resumed studies only run the missing ones).
    :param folds: cross-validation folds per trial.
    :param epochs: the most training epochs; None keeps the estimator's default (100).
    :param preprocessing: :class:`~collar_gym.preprocessing.Pipeline` keyword arguments asked
        for (kept as they are; ``length`` may be ``"auto"``, the shortest training episode).
    :param preprocessing_defaults: the profile's defaults over
        :data:`~classifiers.preprocess.PAPER_PREPROCESSING`, adapted to the data where it
        cannot take them (:func:`~classifiers.preprocess.resolve_preprocessing`).
    :param objective: ``mounted_precision`` (the paper's) or ``task_cost``.
    :param seed: seed of the samplers, treatments and estimators.
    :param max_params: parameter budget of a configuration (None: none, the paper's);
        configurations over it are drawn again untrained (:class:`~classifiers.search.SearchSettings`).
    """

    models: tuple[str, ...] = tuple(MODELS)
    treatments: tuple[str, ...] = TREATMENTS
    inputs: tuple[str, ...] = INPUT_SETS
    trials: int = 100
    folds: int = 10
    epochs: int | None = None
    preprocessing: dict[str, Any] = field(default_factory=dict)
    preprocessing_defaults: dict[str, Any] = field(default_factory=dict)
    objective: str = "mounted_precision"
    seed: int = 0
    max_params: int | None = None

    def __post_init__(self) -> None:
        for name, values, known in (
            ("model", self.models, MODELS),
            ("treatment", self.treatments, TREATMENTS),
            ("inputs", self.inputs, CHANNEL_GROUPS),
        ):
            if not values:
                raise ValueError(f"no {name} chosen: expected at least one of {list(known)}")
            unknown = [v for v in values if v not in known]
            if unknown:
                raise ValueError(f"unknown {name} {unknown}: expected some of {list(known)}")
            # a repeated run would be searched, retrained and t-tested against itself
            repeated = sorted({v for v in values if values.count(v) > 1})
            if repeated:
                raise ValueError(
                    f"{name} {repeated} given more than once in {list(values)}: name each once"
                )
        if self.objective not in OBJECTIVES:
            raise ValueError(
                f"unknown objective {self.objective!r}: expected one of {list(OBJECTIVES)}"
            )
        if self.trials < 1 or self.folds < 2:
            raise ValueError(f"need trials >= 1 and folds >= 2, got {self.trials} and {self.folds}")
        if self.epochs is not None and self.epochs < 1:
            raise ValueError(f"epochs must be at least 1, got {self.epochs}")

    @property
    def settings(self) -> SearchSettings:
        return SearchSettings(
            self.folds,
            self.epochs,
            dict(self.preprocessing),
            self.seed,
            self.objective,
            self.max_params,
        )

    @property
    def grid(self) -> list[tuple[str, str, str]]:
        """(model, treatment, inputs) of every run, inputs outermost as in the paper's tables."""
        return [
            (m, t, i) for i, m, t in itertools.product(self.inputs, self.models, self.treatments)
        ]


PROFILES: dict[str, StudyConfig] = {
    "paper": StudyConfig(),
    "quick": StudyConfig(
        treatments=("original", "balanced"),
        inputs=("ft",),
        trials=3,
        folds=3,
        epochs=10,
        preprocessing_defaults={"segments": 50},
        max_params=100_000,
    ),
}


def profile_config(profile: str, **overrides: Any) -> StudyConfig:
    """A profile's configuration with some fields replaced (None values keep the profile's).

    :raises ValueError: for an unknown profile or a bad value.
    """
    if profile not in PROFILES:
        raise ValueError(f"unknown profile {profile!r}: expected one of {list(PROFILES)}")
    return replace(PROFILES[profile], **{k: v for k, v in overrides.items() if v is not None})


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def run_study(
    dataset: Dataset,
    config: StudyConfig,
    out: str | Path,
    storage: str | None = None,
    progress: Callable[[str], None] | None = print,
    meta: dict[str, Any] | None = None,
    workers: int = 1,
    device: str = "auto",
    heartbeat: Heartbeat | None = None,
    source: Source | None = None,
    search: bool = True,
    report: bool = True,
) -> dict[str, list[dict[str, Any]]] | None:
    """Run the grid, retrain the chosen configurations, write results, report and figures.

    :param dataset: all episodes (the study splits them 80/20 itself).
    :param config: what to run (see :data:`PROFILES`).
    :param out: the output folder (created).
    :param storage: an Optuna storage URL or ``journal:PATH``; None: ``out/optuna.db``
        (one worker only).
    :param progress: called with one line per trial and per retrained run (None: silent).
    :param meta: extra lines for the report's header (profile, data source...).
    :param workers: search worker processes on this machine (:mod:`classifiers.workers`).
    :param device: ``auto``, ``cpu``, ``cuda`` (one device per worker) or ``cuda:N``; the
        retraining runs on it too.
    :param heartbeat: heartbeat settings of database servers (SQLite has none) (None: :class:`Heartbeat`'s defaults).
    :param source: where worker processes load the episodes from (a folder or
        ``default``: it must give ``dataset``); None sends them ``dataset`` itself.
    :param search: False: no search, report only (every study in ``storage`` must already
        hold its trials).
    :param report: False: search only (a later run with ``search=False`` collects the report).
    :return: the content of ``results.json`` (None when ``report`` is False).
    :raises ValueError: when ``storage`` cannot be opened; when a study of the grid in it
        was run with other settings or data (searching or not); when ``report`` is set and a
        study lacks trials (or does not exist); when ``search`` and ``report`` are both False.
    """
    if not (search or report):
        raise ValueError("run_study: search=False and report=False leave nothing to do")
    out = Path(out)
    started = time.perf_counter()
    config, chosen = prepare(dataset, config, progress)  # before any file is written
    store = open_storage(storage, out)  # a storage that cannot work, before any training
    out.mkdir(parents=True, exist_ok=True)
    # a report of studies run with other settings or data would describe other runs
    _refuse_held_studies(config, dataset, store)
    if search:
        job = WorkerJob(
            dataset if source is None or workers == 1 else source, tuple(config.grid), config.trials,
            config.settings, storage, str(out), heartbeat or Heartbeat(), device,
        )  # fmt: skip
        run_workers(job, workers, progress)
    if not report:
        return None
    say = progress or (lambda _line: None)
    studies = _held_studies(config, store)
    train, test = dataset.train_test_split()
    runs = [
        _retrain_best(study, entry, config, train, test, device, out, say)
        for entry, study in zip(config.grid, studies, strict=True)
    ]
    results = {"runs": runs}
    (out / "results.json").write_text(json.dumps(results, indent=1), encoding="utf-8")
    current = {run_key(run) for run in runs}
    earlier = sorted(
        p.name for p in (out / "models").iterdir() if p.is_dir() and p.name not in current
    )
    # their confusion matrices, written beside this report's, stay too
    figures = [f"{name}.png" for name in earlier if (out / CONFUSION_DIR / f"{name}.png").exists()]
    if earlier:  # kept: they are a run's models, but this report no longer shows them
        say(
            f"note: {out / 'models'} also holds {', '.join(earlier)}, from an earlier run of "
            "another grid"
            + (
                f" (their confusion matrices in {out / CONFUSION_DIR}: {', '.join(figures)})"
                if figures
                else ""
            )
            + ": left as they are, not in this report"
        )
    wall = time.perf_counter() - started
    header = {
        **(meta or {}),
        "episodes": f"{len(dataset)} {dataset.class_counts()}; train {len(train)}, test {len(test)}",
        "pre-processing used": chosen.describe(),
        **{k: v for k, v in asdict(config).items()},
        "storage": shown_url(storage or f"sqlite:///{(out / 'optuna.db').resolve()}"),
        "wall time": f"{wall:.0f} s (this run; trials already in the storage are not re-run)",
        **({"models of earlier runs, not in this report": ", ".join(earlier)} if earlier else {}),
        **({f"{CONFUSION_DIR}/ of earlier runs": ", ".join(figures)} if figures else {}),
    }
    written = write_report(runs, out, header)
    say(f"wrote {written}, {out / 'results.json'} and figures in {wall:.0f}s")
    if too_easy(runs):
        say(
            "warning: simulated task too easy (CNN / original / ft reaches both thresholds); see the report"
        )
    return results


def prepare(
    dataset: Dataset, config: StudyConfig, progress: Callable[[str], None] | None = print
) -> tuple[StudyConfig, Preprocessing]:
    """The configuration with its pre-processing resolved on the training part, and that choice.

    :raises ConfigError: when the data cannot take the pre-processing or the folds.
    """
    train = dataset.train_test_split()[0]
    _check_folds(train, config.folds)
    chosen = resolve_preprocessing(
        train, config.preprocessing, config.preprocessing_defaults, config.inputs
    )
    if progress is not None:
        progress(f"pre-processing: {chosen.describe()}")
    return replace(config, preprocessing=chosen.params, preprocessing_defaults={}), chosen


def _refuse_held_studies(config: StudyConfig, dataset: Dataset, store: Any) -> None:
    """Refuse, before any progress line counts their trials, studies of the grid already in
    ``store`` with other settings (those still being created are left to the workers)."""
    train = dataset.train_test_split()[0]
    held = grid_studies(config.grid, config.objective, store)
    for combo, (_, study) in zip(config.grid, held, strict=True):
        recorded = recorded_settings(*combo, config.settings, train)
        if study is not None and recorded.keys() <= study.user_attrs.keys():
            refuse_other_settings(study, recorded)


def _held_studies(config: StudyConfig, store: Any) -> list[Any]:
    """Every study of the grid from ``store``, each holding its trials, in grid order.

    :raises ValueError: naming the studies that lack trials (or do not exist).
    """
    studies, missing = [], []
    for name, study in grid_studies(config.grid, config.objective, store):
        if study is None:
            missing.append(f"{name} (not in the storage)")
            continue
        if n_finished(study) < config.trials:
            missing.append(f"{name} ({n_finished(study)} of {config.trials} finished trials)")
        studies.append(study)
    if missing:
        raise ValueError(
            "cannot report before every study holds its trials: "
            + "; ".join(missing)
            + ". Run (or wait for) the search on this storage first"
        )
    return studies


def _retrain_best(
    study: Any,
    entry: tuple[str, str, str],
    config: StudyConfig,
    train: Dataset,
    test: Dataset,
    device: str,
    out: Path,
    say: Callable[[str], None],
) -> dict[str, Any]:
    """Retrain a study's best configuration on ``train``, score it on ``test``, save it.

    :return: the run's entry of ``results.json``.
    """
    model, treatment, inputs = entry
    best = best_trial(study, config.trials)
    spec = RunSpec(
        model,
        treatment,
        inputs,
        best.user_attrs["params"],
        config.epochs,
        config.preprocessing,
        config.seed,
        device,
    )
    scored = train_and_score(train, test, spec)
    run = {
        "model": model,
        "treatment": treatment,
        "inputs": inputs,
        "params": _jsonable(spec.params),
        "n_params": int(scored.estimator.n_params_),
        "cv": _jsonable(best.user_attrs["cv"]),
        "test": _jsonable(scored.metrics),
    }
    priors = class_priors(scored.train_labels)  # of the episodes it learned from, as train_artifact
    Artifact(
        scored.estimator,
        scored.pipeline,
        training_period(train),
        priors,
        meta={"run": run_key(run)},
    ).save(out / "models" / run_key(run))
    undefined = undefined_metrics(scored.metrics["confusion"])
    test = ", ".join(
        f"{m} {run['test'][m]:.3f}" + (" (undefined, 0/0: counted as 0)" if m in undefined else "")
        for m in (MOUNTED_PRECISION, JAMMED_RECALL)
    )
    say(
        f"[{run_key(run)}] best trial {best.number} (mean {best.value:.4f}) retrained on {len(train)} "
        f"episodes in {scored.train_seconds:.1f}s: test {test}"
    )
    return run


def _check_folds(train: Dataset, folds: int) -> None:
    """Refuse, in one line, more folds than a class of the training part has episodes."""
    short = {c: n for c, n in train.class_counts().items() if 0 < n < folds}
    if short:
        counts = ", ".join(f"{c!r} {n}" for c, n in short.items())
        fewest = min(short.values())
        fix = f"pass --folds {fewest} or fewer" if fewest >= 2 else "add episodes of that class"
        raise ConfigError(
            f"--folds {folds}: the training part has only {counts} episode(s); stratified "
            f"cross-validation needs at least --folds episodes of every class: {fix}"
        )


def parse_list(value: str | Sequence[str] | None) -> tuple[str, ...] | None:
    """``"mlp,cnn"`` -> ``("mlp", "cnn")``; None stays None."""
    if value is None:
        return None
    items = value.split(",") if isinstance(value, str) else list(value)
    return tuple(v.strip() for v in items if v.strip())
